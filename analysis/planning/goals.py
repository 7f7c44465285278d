"""Planning goal files: a mission file with boundary conditions instead of paths.

A goal file is a mission file (docs/mission-format.md) in which each ``[[vehicles]]`` entry has
a ``[vehicles.boundary]`` table instead of ``[vehicles.path]`` and ``[vehicles.speed]``, plus a
top-level ``[planning]`` table. Everything else ([mission], [limits], [approach], [network],
[gains], [design], ...) has the mission-file meaning and is copied unchanged to the planned
mission. Numbers are SI; strings with units ("85 s", "20 m/s", "90 deg") are accepted.

The keys of [planning] and [vehicles.boundary] are part of the mission schema
(``analysis.missions.SCHEMA``, docs/mission-format.md); a goal file is validated by the same
loader as any mission file, so errors name the file and the key path. For a sequential mission
the final state defaults to the start of the [approach] path and the approach speed.
"""

from __future__ import annotations

import copy
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path as FilePath
from typing import Any

import numpy as np

from analysis.errors import MissionError
from analysis.planning.bezier import ControlPoints

Array = np.ndarray

LIMIT_NAMES = (
    "vd_min",
    "vd_max",
    "a_max",
    "kappa_max",
    "tau_max",
    "gamma_min",
    "gamma_max",
    "roll_rate_max",
)


@dataclass(frozen=True)
class Boundary:
    """Boundary conditions of one path: positions (NED, m), unit tangents, speeds (m/s)."""

    p0: Array
    t0: Array
    v0: float | None
    pf: Array
    tf: Array
    vf: float


@dataclass(frozen=True)
class VehicleGoal:
    """One vehicle to plan for: boundary conditions, bounds (2.3) and arrival time t_di*."""

    name: str
    boundary: Boundary
    limits: dict[str, float]
    arrival_time: float


@dataclass(frozen=True)
class Approach:
    """The common final path of a sequential mission, flown at constant ``speed``."""

    path: Any
    speed: float


@dataclass(frozen=True)
class Goal:
    """A parsed goal file."""

    file: FilePath
    name: str
    kind: str  # "simultaneous" or "sequential"
    deconfliction: str  # "space" or "time"
    vehicles: tuple[VehicleGoal, ...]
    clearance: float
    arrival_margin: float
    degree: int = 8
    smoothness_weight: float = 1.0
    transition: float = 10.0
    initial_transition: float = 10.0
    grid: int = 100
    max_iterations: int = 400
    design_margin: float = 0.01
    torsion_floor: float = 0.001
    approach: Approach | None = None
    family: str = "auto"

    @property
    def n(self) -> int:
        return len(self.vehicles)


def tangent(heading: float, gamma: float) -> Array:
    """Unit tangent of heading psi (from North, positive East) and flight-path angle gamma (NED)."""
    cg = math.cos(gamma)
    return np.array([cg * math.cos(heading), cg * math.sin(heading), -math.sin(gamma)])


def _fail(file: FilePath, where: str, message: str) -> MissionError:
    return MissionError(f"{file}: {where}: {message}")


def goal_from_mission(mission: Any) -> Goal:
    """The planning goal of a validated goal file (``analysis.missions.Mission`` with
    [vehicles.boundary] tables); defaults of the final state come from [approach]."""
    from analysis.missions import Planning, build_path

    file = mission.file
    opts = mission.planning if mission.planning is not None else Planning()
    clearance = opts.clearance
    if clearance is None and mission.design is not None:
        clearance = mission.design.E
    if clearance is None:
        raise _fail(
            file, "planning.clearance", "missing: give the clearance E here or as [design].E"
        )
    approach = None
    if mission.approach is not None:
        approach = Approach(build_path(mission.approach.path, "approach"), mission.approach.speed)
    vehicles = []
    for v in mission.vehicles:
        w = f"vehicles[{v.index + 1}]"
        b = v.boundary
        if b is None:
            raise _fail(
                file,
                f"{w}.boundary",
                "missing: a planning goal gives [vehicles.boundary] for every vehicle",
            )
        lim = {k: float(getattr(v.limits, k)) for k in LIMIT_NAMES}
        if not 0 < lim["vd_min"] < lim["vd_max"]:
            raise _fail(
                file,
                f"{w}.vd_min",
                f"need 0 < vd_min < vd_max, got {lim['vd_min']:g}, {lim['vd_max']:g}",
            )
        bw = f"{w}.boundary"
        t0 = tangent(b.initial_heading, b.initial_flight_path_angle)
        final = {
            "final_position": b.final_position,
            "final_heading": b.final_heading,
            "final_flight_path_angle": b.final_flight_path_angle,
            "final_speed": b.final_speed,
        }
        if approach is not None:
            a_t = approach.path.tangent(0.0)
            defaults = {
                "final_position": tuple(approach.path.position(0.0)),
                "final_heading": math.atan2(a_t[1], a_t[0]),
                "final_flight_path_angle": math.asin(-a_t[2]),
                "final_speed": approach.speed,
            }
        else:
            defaults = {"final_flight_path_angle": 0.0}
        for key, value in final.items():
            if value is None:
                if key not in defaults:
                    raise _fail(
                        file,
                        f"{bw}.{key}",
                        "missing required key (no [approach] path to take it from)",
                    )
                final[key] = defaults[key]
        for nm, sp in (("initial_speed", b.initial_speed), ("final_speed", final["final_speed"])):
            if sp is not None and not lim["vd_min"] <= sp <= lim["vd_max"]:
                raise _fail(
                    file,
                    f"{bw}.{nm}",
                    f"= {sp:g} m/s, outside [vd_min, vd_max] = [{lim['vd_min']:g}, "
                    f"{lim['vd_max']:g}] m/s (2.3a)",
                )
        bd = Boundary(
            np.asarray(b.initial_position, float),
            t0,
            b.initial_speed,
            np.asarray(final["final_position"], float),
            tangent(final["final_heading"], final["final_flight_path_angle"]),
            float(final["final_speed"]),
        )
        vehicles.append(VehicleGoal(v.name, bd, lim, float(v.arrival_time)))
    return Goal(
        file=file,
        name=mission.info.name,
        kind=mission.info.kind,
        deconfliction=mission.info.deconfliction,
        vehicles=tuple(vehicles),
        clearance=float(clearance),
        arrival_margin=opts.arrival_margin,
        degree=opts.degree,
        smoothness_weight=opts.smoothness_weight,
        transition=opts.transition,
        initial_transition=opts.initial_transition,
        grid=opts.grid,
        max_iterations=opts.max_iterations,
        design_margin=opts.design_margin,
        torsion_floor=opts.torsion_floor,
        approach=approach,
        family=opts.family,
    )


def parse_goal(data: dict[str, Any], file: FilePath | str = "<goal>") -> Goal:
    """Validate a parsed TOML goal document with the mission schema
    (``analysis.missions.parse_mission``) and return its planning goal."""
    from analysis.missions import parse_mission

    return goal_from_mission(parse_mission(data, file))


def load_goal(file: FilePath | str) -> tuple[Goal, dict[str, Any]]:
    """Read a goal file; returns the goal and the raw TOML document (for the planned mission)."""
    from analysis.missions import read_toml

    raw = read_toml(file)
    return parse_goal(raw, file), raw


def planned_mission(
    raw: dict[str, Any],
    control_points: Sequence[ControlPoints],
    profiles: Sequence[Any],
    source: str = "",
) -> dict[str, Any]:
    """The complete mission document: the goal file without [planning] and the boundary
    tables, with each vehicle's path (Bézier control points) and speed profile (breakpoints of
    a C2 smoothstep profile, kind 'smooth')."""
    out = copy.deepcopy(raw)
    out.pop("planning", None)
    if source:
        m = out.setdefault("mission", {})
        desc = m.get("description", "")
        m["description"] = (desc + " " if desc else "") + f"(planned by fleetcert plan {source})"
    for v, P, prof in zip(out["vehicles"], control_points, profiles, strict=True):
        v.pop("boundary", None)
        if isinstance(P, list | tuple) and np.ndim(P[0]) == 2:  # a chain of pieces
            v["path"] = {
                "kind": "bezier_chain",
                "pieces": [{"control_points": [[float(c) for c in row] for row in Q]} for Q in P],
            }
        else:
            v["path"] = {
                "kind": "bezier",
                "control_points": [[float(c) for c in row] for row in P],
            }
        v["speed"] = {
            "kind": "smooth",
            "times": [float(t) for t in prof.times],
            "speeds": [float(s) for s in prof.speed(prof.times)],
            "continuity": 2,
        }
    return out


_VEC3 = re.compile(r"\[\n[ ]+([^\[\]\n,]+),\n[ ]+([^\[\]\n,]+),\n[ ]+([^\[\]\n,]+),\n[ ]+\]")


def mission_toml(doc: dict[str, Any]) -> str:
    """The planned mission as TOML (``tomli_w``), with every three-number array, e.g. each
    control point [x, y, z], on one line."""
    import tomli_w

    return _VEC3.sub(r"[\1, \2, \3]", tomli_w.dumps(doc))

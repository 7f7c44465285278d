"""Planning goal files: a mission file with boundary conditions instead of paths.

A goal file is a mission file (docs/mission-format.md) in which each ``[[vehicles]]`` entry has
a ``[vehicles.boundary]`` table instead of ``[vehicles.path]`` and ``[vehicles.speed]``, plus a
top-level ``[planning]`` table. Everything else ([mission], [limits], [approach], [network],
[gains], [design], ...) has the mission-file meaning and is copied unchanged to the planned
mission. Numbers are SI; strings with units ("85 s", "20 m/s", "90 deg") are accepted.

[planning] (all optional)
    degree             int, Bézier degree of every path (6..12), default 8
    arrival_margin     time, required arrival margin delta W_am of (2.4)/(2.5), default 10 s
    clearance          length, E of (2.4)/(2.5), default [design].E (one of them is required)
    smoothness_weight  weight w of the smoothness term of the cost, default 1
    transition         time, duration of the final speed transition, default 10 s
    initial_transition time, duration of the initial speed transition, default 10 s
    grid               int, constraint grid points per path (>= 20), default 100
    max_iterations     int, SLSQP iteration limit, default 400
    design_margin      fraction by which the optimizer tightens every bound, default 0.01
    torsion_floor      fraction f of kappa_max below which torsion is checked as
                       kappa |tau| <= f kappa_max tau_max (see optimize.effective_torsion),
                       default 0.05

[vehicles.boundary]
    initial_position          vec3 (NED, m), required
    initial_heading           angle, required
    initial_flight_path_angle angle, default 0
    initial_speed             speed, default: the profile starts at its cruise speed
    final_position            vec3; default the start of the [approach] path (sequential)
    final_heading             angle; default the heading of the [approach] path at its start
    final_flight_path_angle   angle; default that of the [approach] path, else 0
    final_speed               speed; default the [approach] speed; otherwise required
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from pathlib import Path as FilePath
from typing import Any

import numpy as np

from analysis.errors import MissionError
from analysis.units import UnitError, to_si

Array = np.ndarray

LIMIT_NAMES = ("vd_min", "vd_max", "a_max", "kappa_max", "tau_max", "gamma_min", "gamma_max")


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
    torsion_floor: float = 0.05
    approach: Approach | None = None

    @property
    def n(self) -> int:
        return len(self.vehicles)


def tangent(heading: float, gamma: float) -> Array:
    """Unit tangent of heading psi (from North, positive East) and flight-path angle gamma (NED)."""
    cg = math.cos(gamma)
    return np.array([cg * math.cos(heading), cg * math.sin(heading), -math.sin(gamma)])


class _Reader:
    def __init__(self, file: FilePath) -> None:
        self.file = file

    def fail(self, where: str, message: str) -> MissionError:
        return MissionError(f"{self.file}: {where}: {message}")

    def number(self, table: dict, key: str, where: str, dim: str, default: Any = ...) -> Any:
        if key not in table:
            if default is ...:
                raise self.fail(f"{where}.{key}", "missing required key")
            return default
        value = table[key]
        if isinstance(value, str):
            try:
                return to_si(value, dim)
            except UnitError as exc:
                raise self.fail(f"{where}.{key}", str(exc)) from None
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(f"{where}.{key}", f"got {value!r}, expected a number")
        if not math.isfinite(value):
            raise self.fail(f"{where}.{key}", f"got {value!r}, expected a finite number")
        return float(value)

    def positive(self, table: dict, key: str, where: str, dim: str, default: Any = ...) -> Any:
        x = self.number(table, key, where, dim, default)
        if x is not None and not x > 0:
            raise self.fail(f"{where}.{key}", f"= {x:g}, expected a positive value")
        return x

    def integer(self, table: dict, key: str, where: str, default: int, lo: int, hi: int) -> int:
        value = table.get(key, default)
        if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
            raise self.fail(f"{where}.{key}", f"got {value!r}, expected an integer in [{lo}, {hi}]")
        return value

    def vec3(self, table: dict, key: str, where: str, default: Any = ...) -> Any:
        if key not in table:
            if default is ...:
                raise self.fail(f"{where}.{key}", "missing required key ([x, y, z], NED, m)")
            return default
        value = table[key]
        if not isinstance(value, list) or len(value) != 3:
            raise self.fail(f"{where}.{key}", f"got {value!r}, expected three numbers [x, y, z]")
        return np.array(
            [
                self.number({"c": v}, "c", f"{where}.{key}[{i + 1}]", "length")
                for i, v in enumerate(value)
            ]
        )

    def table(self, data: dict, key: str, where: str, required: bool = False) -> dict:
        if key not in data:
            if required:
                raise self.fail(where, f"missing required table [{where}]")
            return {}
        value = data[key]
        if not isinstance(value, dict):
            raise self.fail(where, f"got {value!r}, expected a table")
        return value

    def known(self, table: dict, keys: set[str], where: str) -> None:
        extra = sorted(set(table) - keys)
        if extra:
            raise self.fail(
                f"{where}.{extra[0]}", f"unknown key (expected one of: {', '.join(sorted(keys))})"
            )


_PLANNING_KEYS = {
    "degree",
    "arrival_margin",
    "clearance",
    "smoothness_weight",
    "transition",
    "initial_transition",
    "grid",
    "max_iterations",
    "design_margin",
    "torsion_floor",
}
_BOUNDARY_KEYS = {
    "initial_position",
    "initial_heading",
    "initial_flight_path_angle",
    "initial_speed",
    "final_position",
    "final_heading",
    "final_flight_path_angle",
    "final_speed",
}
_LIMIT_DIMS = {
    "v_min": "speed",
    "v_max": "speed",
    "vd_min": "speed",
    "vd_max": "speed",
    "a_max": "acceleration",
    "kappa_max": "curvature",
    "tau_max": "curvature",
    "gamma_min": "angle",
    "gamma_max": "angle",
}


def _approach(r: _Reader, data: dict) -> Approach | None:
    if "approach" not in data:
        return None
    from analysis import paths

    a = r.table(data, "approach", "approach")
    speed = r.positive(a, "speed", "approach", "speed")
    p = r.table(a, "path", "approach.path", required=True)
    kind = p.get("kind")
    key = {"bezier": "control_points", "waypoints": "points"}.get(kind)
    if key is None:
        raise r.fail(
            "approach.path.kind",
            f"got {kind!r}; planning needs an approach path of kind 'bezier' or 'waypoints'",
        )
    pts = p.get(key)
    if not isinstance(pts, list) or len(pts) < 2:
        raise r.fail(f"approach.path.{key}", "expected an array of at least two [x, y, z]")
    pts_a = np.array(
        [r.vec3({"p": q}, "p", f"approach.path.{key}[{i + 1}]") for i, q in enumerate(pts)]
    )
    make = paths.path_from_bezier if kind == "bezier" else paths.path_from_waypoints
    return Approach(make(pts_a, name="approach"), speed)


def parse_goal(data: dict[str, Any], file: FilePath | str = "<goal>") -> Goal:
    """Read the planning goal from a parsed TOML document (see the module docstring)."""
    file = FilePath(file)
    r = _Reader(file)
    mission = r.table(data, "mission", "mission", required=True)
    name = mission.get("name")
    if not isinstance(name, str):
        raise r.fail("mission.name", f"got {name!r}, expected a string")
    kind = mission.get("kind", "simultaneous")
    if kind not in ("simultaneous", "sequential"):
        raise r.fail("mission.kind", f"got {kind!r}, expected 'simultaneous' or 'sequential'")
    deconf = mission.get("deconfliction", "space")
    if deconf not in ("space", "time"):
        raise r.fail("mission.deconfliction", f"got {deconf!r}, expected 'space' or 'time'")
    t_first = r.positive(mission, "t_d_final", "mission", "time")
    vehicles_raw = data.get("vehicles")
    if not isinstance(vehicles_raw, list) or not vehicles_raw:
        raise r.fail("vehicles", "expected one or more [[vehicles]] tables")
    n = len(vehicles_raw)
    if kind == "simultaneous":
        times = [t_first] * n
    elif "arrival_times" in mission:
        at = mission["arrival_times"]
        if not isinstance(at, list) or len(at) != n:
            raise r.fail("mission.arrival_times", f"expected one arrival time per vehicle ({n})")
        times = [
            r.positive({"t": t}, "t", f"mission.arrival_times[{i + 1}]", "time")
            for i, t in enumerate(at)
        ]
    else:
        dt = r.positive(mission, "arrival_interval", "mission", "time")
        times = [t_first + k * dt for k in range(n)]

    plan = r.table(data, "planning", "planning")
    r.known(plan, _PLANNING_KEYS, "planning")
    design = r.table(data, "design", "design")
    clearance = r.positive(plan, "clearance", "planning", "length", None)
    if clearance is None:
        clearance = r.positive(design, "E", "design", "length", None)
    if clearance is None:
        raise r.fail("planning.clearance", "missing: give the clearance E here or as [design].E")
    margin = r.number(plan, "arrival_margin", "planning", "time", 10.0)
    if margin < 0:
        raise r.fail("planning.arrival_margin", f"= {margin:g} s, expected >= 0")
    design_margin = r.number(plan, "design_margin", "planning", "dimensionless", 0.01)
    if not 0 <= design_margin <= 0.2:
        raise r.fail("planning.design_margin", f"= {design_margin:g}, expected in [0, 0.2]")
    torsion_floor = r.number(plan, "torsion_floor", "planning", "dimensionless", 0.05)
    if not 0 < torsion_floor <= 1:
        raise r.fail("planning.torsion_floor", f"= {torsion_floor:g}, expected in (0, 1]")
    approach = _approach(r, data)

    limits_raw = r.table(data, "limits", "limits")
    vehicles = []
    for i, v in enumerate(vehicles_raw):
        w = f"vehicles[{i + 1}]"
        if not isinstance(v, dict):
            raise r.fail(w, "expected a table")
        vname = v.get("name")
        if not isinstance(vname, str):
            raise r.fail(f"{w}.name", f"got {vname!r}, expected a string")
        for key in ("path", "speed"):
            if key in v:
                raise r.fail(
                    f"{w}.{key}",
                    f"a goal file gives [vehicles.boundary]; the planner writes [vehicles.{key}]",
                )
        lim: dict[str, float] = {}
        for key, dim in _LIMIT_DIMS.items():
            src, where = (v, w) if key in v else (limits_raw, "limits")
            lim[key] = r.number(src, key, where, dim, None)
        lim["vd_min"] = lim["vd_min"] if lim["vd_min"] is not None else lim["v_min"]
        lim["vd_max"] = lim["vd_max"] if lim["vd_max"] is not None else lim["v_max"]
        for key in LIMIT_NAMES:
            if lim[key] is None:
                raise r.fail(f"{w}.{key}", "missing: planning needs it here or in [limits]")
        if not 0 < lim["vd_min"] < lim["vd_max"]:
            raise r.fail(
                f"{w}.vd_min", f"need 0 < vd_min < vd_max, got {lim['vd_min']:g}, {lim['vd_max']:g}"
            )
        b = r.table(v, "boundary", f"{w}.boundary", required=True)
        bw = f"{w}.boundary"
        r.known(b, _BOUNDARY_KEYS, bw)
        p0 = r.vec3(b, "initial_position", bw)
        t0 = tangent(
            r.number(b, "initial_heading", bw, "angle"),
            r.number(b, "initial_flight_path_angle", bw, "angle", 0.0),
        )
        v0 = r.positive(b, "initial_speed", bw, "speed", None)
        if approach is not None:
            a_p = approach.path.position(0.0)
            a_t = approach.path.tangent(0.0)
            a_psi = math.atan2(a_t[1], a_t[0])
            a_g = math.asin(-a_t[2])
            pf = r.vec3(b, "final_position", bw, a_p)
            psi_f = r.number(b, "final_heading", bw, "angle", a_psi)
            g_f = r.number(b, "final_flight_path_angle", bw, "angle", a_g)
            vf = r.positive(b, "final_speed", bw, "speed", approach.speed)
        else:
            pf = r.vec3(b, "final_position", bw)
            psi_f = r.number(b, "final_heading", bw, "angle")
            g_f = r.number(b, "final_flight_path_angle", bw, "angle", 0.0)
            vf = r.positive(b, "final_speed", bw, "speed")
        for nm, sp in (("initial_speed", v0), ("final_speed", vf)):
            if sp is not None and not lim["vd_min"] <= sp <= lim["vd_max"]:
                raise r.fail(
                    f"{bw}.{nm}",
                    f"= {sp:g} m/s, outside [vd_min, vd_max] = [{lim['vd_min']:g}, "
                    f"{lim['vd_max']:g}] m/s (2.3a)",
                )
        bd = Boundary(p0, t0, v0, np.asarray(pf, float), tangent(psi_f, g_f), vf)
        vehicles.append(VehicleGoal(vname, bd, {k: lim[k] for k in LIMIT_NAMES}, times[i]))
    return Goal(
        file=file,
        name=name,
        kind=kind,
        deconfliction=deconf,
        vehicles=tuple(vehicles),
        clearance=clearance,
        arrival_margin=margin,
        degree=r.integer(plan, "degree", "planning", 8, 6, 12),
        smoothness_weight=r.number(plan, "smoothness_weight", "planning", "dimensionless", 1.0),
        transition=r.positive(plan, "transition", "planning", "time", 10.0),
        initial_transition=r.positive(plan, "initial_transition", "planning", "time", 10.0),
        grid=r.integer(plan, "grid", "planning", 100, 20, 2000),
        max_iterations=r.integer(plan, "max_iterations", "planning", 400, 1, 100_000),
        design_margin=design_margin,
        torsion_floor=torsion_floor,
        approach=approach,
    )


def load_goal(file: FilePath | str) -> tuple[Goal, dict[str, Any]]:
    """Read a goal file; returns the goal and the raw TOML document (for the planned mission)."""
    from analysis.missions import read_toml

    raw = read_toml(file)
    return parse_goal(raw, file), raw


def _round(x: float, digits: int = 6) -> float:
    return float(round(float(x), digits))


def planned_mission(
    raw: dict[str, Any], control_points: list[Array], profiles: list[Any], source: str = ""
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
        v["path"] = {"kind": "bezier", "control_points": [[float(c) for c in row] for row in P]}
        v["speed"] = {
            "kind": "smooth",
            "times": [float(t) for t in prof.times],
            "speeds": [float(s) for s in prof.speed(prof.times)],
            "continuity": 2,
        }
    return out

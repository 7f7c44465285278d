"""Feasibility of a whole mission: (2.3) per vehicle, the common approach path, the arrival
margin of Sec. 2.2.1 and the deconfliction distances (2.4)/(2.5) against the clearance E."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from analysis import timing
from analysis.feasibility import BoundCheck
from analysis.memory_budget import (
    SEPARATION_SPACING,
    SEPARATION_STEP,
    check_memory,
    separation_bytes,
)
from analysis.missions import Mission
from analysis.paths import path_feasibility
from analysis.roll_rate import roll_rate_check

ARRIVAL_SPEED_CHECKS = ("arrival speed ell_f/t_d* (min)", "arrival speed ell_f/t_d* (max)")
"""Names of the two checks of ``arrival_speed_checks``."""


def arrival_speed_checks(
    ell_f: float, arrival_time: float, vd_min: float, vd_max: float
) -> list[BoundCheck]:
    """The mean speed ell_f / t_d* at which the virtual target covers its path by its desired
    arrival time, against vd_min and vd_max: t_d* inside the arrival window [ell_f/vd_max,
    ell_f/vd_min] of Sec. 2.2.1, necessary for (2.3a)."""
    v = ell_f / arrival_time
    lo, hi = ARRIVAL_SPEED_CHECKS
    return [
        BoundCheck(lo, "(2.3a)", v, float(vd_min), "lower", arrival_time, "t_d"),
        BoundCheck(hi, "(2.3a)", v, float(vd_max), "upper", arrival_time, "t_d"),
    ]


@dataclass(frozen=True)
class VehicleReport:
    """Feasibility of one vehicle's path and desired speed profile."""

    name: str
    length: float
    checks: tuple[BoundCheck, ...]
    window: tuple[float, float]
    arrival_time: float


@dataclass(frozen=True)
class PathsReport:
    """Everything `fleetcert paths` prints; ``ok`` decides the exit status."""

    vehicles: tuple[VehicleReport, ...]
    approach: tuple[BoundCheck, ...]
    arrival_margin: float | None
    space: BoundCheck | None
    time: BoundCheck | None
    mode: str
    clearance: float | None

    @property
    def clearance_check(self) -> BoundCheck | None:
        return self.space if self.mode == "space" else self.time

    @property
    def ok(self) -> bool:
        checks = [c for v in self.vehicles for c in v.checks] + list(self.approach)
        cc = self.clearance_check
        return all(c.ok for c in checks) and (cc is None or cc.ok)


def mission_chains(mission: Mission) -> tuple[list[Any], list[timing.SpeedProfile]]:
    """Path and profile of each vehicle over the whole mission: for a sequential mission with
    an [approach], the transition path followed by the common approach path (Sec. 4.4.2)."""
    if mission.approach_path is None:
        return list(mission.paths), list(mission.profiles)
    glide = mission.approach_path
    speed = mission.approach.speed  # type: ignore[union-attr]
    tail = timing.SpeedProfile.constant(speed, glide.length / speed)
    paths = [timing.ChainedPath((p, glide), name=p.name) for p in mission.paths]
    return paths, [q.then(tail) for q in mission.profiles]


def check_resources(mission: Mission, max_memory: int | None = None) -> None:
    """A ResourceError, before any sampling, when the deconfliction samples of
    ``mission_feasibility`` (a point every 5 m of each path, every 0.1 s of each profile)
    exceed the memory cap (``max_memory`` bytes, default half the available memory)."""
    idx = [v.index for v in mission.vehicles if not v.virtual]
    if len(idx) < 2:
        return
    chains, profiles = mission_chains(mission)
    lengths = [float(mission.paths[i].length) for i in idx]
    longest = max(idx, key=lambda i: float(mission.paths[i].length))
    check_memory(
        separation_bytes(lengths, None),
        f"the path of {mission.vehicles[longest].name} ({lengths[idx.index(longest)]:.4g} m) "
        f"sampled every {SEPARATION_SPACING:g} m for the spatial clearance (2.4)",
        "shorten the paths",
        max_memory,
    )
    t_finals = [float(profiles[i].t_final) for i in idx]
    check_memory(
        separation_bytes([float(chains[i].length) for i in idx], t_finals),
        f"the desired arrival time {max(t_finals):.4g} s sampled every {SEPARATION_STEP:g} s "
        f"for the clearance in time (2.5) of {len(idx)} vehicles",
        "shorten the mission (t_d_final, the path lengths)",
        max_memory,
    )


def mission_feasibility(mission: Mission) -> PathsReport:
    """Feasibility (2.3) of every path and profile, the approach path, the arrival margin and the
    clearance in space (2.4) and time (2.5) of a built mission (what `fleetcert paths` prints)."""
    reports = []
    for v, path, prof in zip(mission.vehicles, mission.paths, mission.profiles, strict=True):
        lim = v.limits
        checks = path_feasibility(
            path, kappa_max=lim.kappa_max, tau_max=lim.tau_max, gamma_min=lim.gamma_min,
            gamma_max=lim.gamma_max,
        )  # fmt: skip
        checks += arrival_speed_checks(path.length, v.arrival_time, lim.vd_min, lim.vd_max)
        checks += timing.speed_feasibility(
            prof, vd_min=lim.vd_min, vd_max=lim.vd_max, a_max=lim.a_max
        )
        checks.append(roll_rate_check(path, prof, lim.roll_rate_max))
        lo, hi = timing.arrival_window(path.length, lim.vd_min, lim.vd_max)
        reports.append(VehicleReport(v.name, path.length, tuple(checks), (float(lo), float(hi)),
                                     v.arrival_time))  # fmt: skip
    approach: list[BoundCheck] = []
    real = [v for v in mission.vehicles if not v.virtual]
    if mission.approach_path is not None and real:
        lims = [v.limits for v in real]
        approach = path_feasibility(
            mission.approach_path,
            kappa_max=min(x.kappa_max for x in lims), tau_max=min(x.tau_max for x in lims),
            gamma_min=max(x.gamma_min for x in lims), gamma_max=min(x.gamma_max for x in lims),
        )  # fmt: skip
        glide_profile = timing.SpeedProfile.constant(
            mission.approach.speed,  # type: ignore[union-attr]
            mission.approach_path.length / mission.approach.speed,  # type: ignore[union-attr]
        )
        approach += timing.speed_feasibility(
            glide_profile, vd_min=max(x.vd_min for x in lims), vd_max=min(x.vd_max for x in lims),
            a_max=min(x.a_max for x in lims),
        )  # fmt: skip
        approach.append(roll_rate_check(mission.approach_path, mission.approach.speed,  # type: ignore[union-attr]
                                        min(x.roll_rate_max for x in lims)))  # fmt: skip
    margin = None
    if mission.info.kind == "simultaneous" and mission.n >= 2:
        margin = timing.arrival_margin(
            [r.length for r in reports], [v.limits.vd_min for v in mission.vehicles],
            [v.limits.vd_max for v in mission.vehicles],
        )  # fmt: skip
    space = time = None
    E = mission.design.E if mission.design is not None else None
    idx = [v.index for v in real]
    if len(idx) >= 2:
        names = [mission.vehicles[i].name for i in idx]
        chains, profiles = mission_chains(mission)
        bound = E if E is not None else 0.0
        s = timing.min_separation_pruned([mission.paths[i] for i in idx])
        space = timing.clearance_check(s, bound, names)
        t = timing.min_separation_pruned([chains[i] for i in idx], [profiles[i] for i in idx])
        time = timing.clearance_check(t, bound, names)
    return PathsReport(tuple(reports), tuple(approach), margin, space, time,
                       mission.info.deconfliction, E)  # fmt: skip

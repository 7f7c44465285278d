"""The feasibility report of ``fleetcert paths`` as text (Sec. 2.2: (2.3)-(2.5))."""

from __future__ import annotations

import math

from analysis.feasibility import BoundCheck, check_unit
from analysis.mission_feasibility import PathsReport
from analysis.missions import Mission


def check_line(c: BoundCheck) -> str:
    """One feasibility check: verdict, name, equation, worst value against its bound, where."""
    unit = check_unit(c)
    scale = 180.0 / math.pi if unit in ("deg", "deg/s") else 1.0
    op = "<=" if c.kind == "upper" else ">="
    where_unit = "s" if c.where_name == "t_d" else "m"
    verdict = "PASS" if c.ok else "FAIL"
    return (
        f"    {verdict}  {c.name:32s} {c.equation:7s} worst {c.worst * scale:11.5g} {op} "
        f"{c.bound * scale:<9.5g} {unit:6s} at {c.where_name} = {c.where:.1f} {where_unit}"
    )


def paths_text(mission: Mission, rep: PathsReport) -> str:
    """The text `fleetcert paths` prints: per vehicle its path, arrival window and the checks of
    (2.3); the approach path; the arrival margin; deconfliction (2.4)/(2.5) against E."""
    out = [f"mission {mission.info.name!r} ({mission.file}): {mission.info.kind} arrival, "
           f"{mission.n} vehicle(s)"]  # fmt: skip
    for v, r in zip(mission.vehicles, rep.vehicles, strict=True):
        by = {c.name: c for c in r.checks}
        kappa = by["curvature |kappa|"].worst
        tau = by["torsion |tau|"].worst
        gmin, gmax = (
            by["flight-path angle gamma (min)"].worst,
            by["flight-path angle gamma (max)"].worst,
        )
        tag = " (virtual)" if v.virtual else ""
        out.append(
            f"\n{r.name}{tag}: length ell_f = {r.length:.1f} m, max kappa = {kappa:.5g} 1/m, "
            f"max |tau| = {tau:.5g} 1/m, gamma in [{math.degrees(gmin) + 0.0:.2f}, "
            f"{math.degrees(gmax) + 0.0:.2f}] deg"
        )
        inside = "inside" if r.window[0] <= r.arrival_time <= r.window[1] else "OUTSIDE"
        out.append(
            f"  arrival window [ell_f/vd_max, ell_f/vd_min] = [{r.window[0]:.1f}, "
            f"{r.window[1]:.1f}] s; desired arrival t_d* = {r.arrival_time:g} s ({inside})"
        )
        out.append("  feasibility (2.3):")
        out += [check_line(c) for c in r.checks]
    if rep.approach:
        out.append(f"\napproach path: length {mission.approach_path.length:.1f} m at "  # type: ignore[union-attr]
                   f"{mission.approach.speed:g} m/s (bounds: the tightest of the fleet)")  # type: ignore[union-attr]  # fmt: skip
        out += [check_line(c) for c in rep.approach]
    if rep.arrival_margin is not None:
        verdict = (
            "a common arrival time exists" if rep.arrival_margin > 0 else "NO common arrival time"
        )
        out.append(f"\narrival margin delta_w_am = {rep.arrival_margin:.1f} s ({verdict})")
    if rep.space is not None:
        E = "not given ([design].E)" if rep.clearance is None else f"{rep.clearance:g} m"
        out.append(f"\ndeconfliction (mode: {rep.mode}; clearance E = {E}):")
        for c, label in ((rep.space, "space"), (rep.time, "time")):
            assert c is not None
            used = c is rep.clearance_check
            verdict = ("PASS" if c.ok else "FAIL") if used and rep.clearance is not None else "info"
            where = (f"at ell = {c.where:.1f} m ({c.where_name})" if label == "space"
                     else f"at t_d = {c.where:.2f} s")  # fmt: skip
            out.append(
                f"    {verdict}  {label:5s} min distance {c.worst:9.2f} m  {c.name}, {where}"
            )
    overall = "all checks pass" if rep.ok else "some checks FAIL"
    out.append(f"\nresult: {overall}")
    return "\n".join(out)

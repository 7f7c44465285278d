"""Exact verification of a candidate plan with the independent checks of ``analysis.paths``,
``analysis.timing`` and ``analysis.roll_rate`` (the ones `fleetcert paths` runs on the written
mission), plus the Bézier-exact torsion check of non-planar pieces."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from analysis.feasibility import BoundCheck, check_unit
from analysis.planning.bezier import ControlPoints, derivative_matrices
from analysis.planning.bezier import torsion as bezier_torsion
from analysis.planning.goals import Goal
from analysis.planning.kernels import effective_torsion
from analysis.planning.result import Plan, PlanInfeasible
from analysis.planning.speeds import (
    profile_knots,
    speed_transitions,
)
from analysis.roll_rate import roll_rate_check

Array = np.ndarray


FAMILIES = ("curvature", "torsion", "gamma", "speed", "clearance", "margin", "roll")
"""The families of checks (and of the optimizer's constraint margins)."""

Checked = tuple[BoundCheck, tuple[int, ...], str]
"""One check, the indices of the vehicles it concerns and its family."""


@dataclass(frozen=True)
class Verification:
    paths: tuple[Any, ...]
    profiles: tuple[Any, ...]
    checks: tuple[Checked, ...]
    separation: Any
    arrival_margin: float

    @property
    def failed(self) -> list[Checked]:
        return [c for c in self.checks if not c[0].ok]

    def plan(
        self,
        goal: Goal,
        ctrl: Sequence[ControlPoints],
        res: Any,
        iterations: int,
        seconds: float,
        **info: Any,
    ) -> Plan:
        """The ``Plan`` of control points ``ctrl`` that passed these checks, found by the
        optimizer result ``res``; ``info``: ``rounds``, ``message``, ``family``."""
        names = tuple(vg.name for vg in goal.vehicles)
        return Plan(
            goal=goal,
            control_points=tuple(ctrl),
            paths=self.paths,
            profiles=self.profiles,
            checks=tuple(c for c, _, _ in self.checks),
            separation=self.separation,
            arrival_margin=self.arrival_margin,
            objective=float(res.fun),
            iterations=iterations,
            converged=bool(res.success),
            seconds=seconds,
            names=names,
            check_vehicles=tuple(tuple(names[j] for j in v) for _, v, _ in self.checks),
            **{"message": str(res.message), **info},
        )


def relative_violation(c: BoundCheck) -> float:
    """How far a check misses its bound, relative to the bound (> 0: violated)."""
    scale = max(abs(c.bound), 1e-12)
    return (c.worst - c.bound) / scale if c.kind == "upper" else (c.bound - c.worst) / scale


def tighten(
    margins: dict[str, float], pairs: set[tuple[int, int]], failed: list[Checked]
) -> list[str]:
    """After failed exact checks: add each pair found too close to ``pairs``, and tighten the
    margin of each failed check's family (the arrival margin by its shortfall + 0.1 s, any
    other by its relative violation + 1 %, to at most 50 %). Returns the failed families."""
    for c, veh, fam in failed:
        if fam == "clearance" and len(veh) == 2:
            pairs.add((min(veh), max(veh)))
        if fam == "margin":
            margins[fam] += (c.bound - c.worst) + 0.1
        else:
            margins[fam] = min(margins[fam] + max(relative_violation(c), 0.0) + 0.01, 0.5)
    return [fam for _, _, fam in failed]


def unmet(goal: Goal, checked: Checked, detail: str) -> PlanInfeasible:
    """``PlanInfeasible(proven=False)`` of a failed check, in its physical unit."""
    c, vehicles, _ = checked
    who = tuple(goal.vehicles[i].name for i in vehicles)
    return PlanInfeasible(
        c.name, who, c.worst, c.bound, c.equation, detail, proven=False, unit=check_unit(c)
    )


def torsion_check(ctrl: Array, tau_max: float, kappa_floor: float, m: int = 4001) -> BoundCheck:
    """Torsion bound of (2.3b) on ``effective_torsion`` (|tau| where kappa >= kappa_floor),
    from the exact Bézier formula (``bezier.torsion``) on m points of u, the worst refined by
    bounded scalar search; the location is reported in arc length."""
    from scipy.optimize import minimize_scalar

    P = np.asarray(ctrl, dtype=float)
    u = np.linspace(0.0, 1.0, m)

    def eff(uu: Array) -> Array:
        k, t = bezier_torsion(P, uu)
        return effective_torsion(k, t, kappa_floor)

    vals = eff(u)
    i = int(np.argmax(vals))
    res = minimize_scalar(
        lambda x: -float(eff(np.array([x]))[0]),
        bounds=(u[max(i - 1, 0)], u[min(i + 1, m - 1)]),
        method="bounded",
        options={"xatol": 1e-12},
    )
    worst, u_w = (float(-res.fun), float(res.x)) if -res.fun > vals[i] else (vals[i], u[i])
    speed = np.linalg.norm(derivative_matrices(P.shape[0] - 1, u, 1)[1] @ P, axis=1)
    ell = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(u))])
    return BoundCheck(
        f"torsion |tau| (where kappa >= {kappa_floor:.3g} 1/m; kappa |tau| / kappa_floor below)",
        "(2.3b)",
        float(worst),
        float(tau_max),
        "upper",
        float(np.interp(u_w, u, ell)),
        "ell",
    )


def _planar(ctrl: Array, scale: float) -> bool:
    """All control points in one plane (to 1e-6 of the path length): tau = 0 identically."""
    q = ctrl - ctrl.mean(axis=0)
    if len(ctrl) < 3:
        return True
    return bool(np.linalg.svd(q, compute_uv=False)[-1] <= 1e-6 * max(1.0, scale))


def verify(goal: Goal, control_points: Sequence[ControlPoints]) -> Verification:
    """Build the paths and speed profiles of ``control_points`` and run the independent checks
    of (2.3), the clearance of (2.4)/(2.5) and the arrival margin."""
    from analysis import paths as P
    from analysis import timing as T

    built: list[Any] = []
    profiles: list[Any] = []
    checks: list[Checked] = []
    for i, (vg, ctrl) in enumerate(zip(goal.vehicles, control_points, strict=True)):
        lim = vg.limits
        path = P.path_from_bezier(ctrl, name=vg.name)
        v0, T0, vf, T1 = speed_transitions(goal, vg)
        kt, kv = profile_knots(goal, vg, path.length)
        if kv.min() <= 0:
            raise PlanInfeasible(
                "minimum desired speed",
                (vg.name,),
                float(kv.min()),
                lim["vd_min"],
                "(2.3a)",
                f"the candidate path of {vg.name} needs a desired speed <= 0",
                proven=False,
            )
        prof = T.SpeedProfile.smoothstep(kt, kv, continuity=2)
        built.append(path)
        profiles.append(prof)
        pieces = [np.asarray(c) for c in ctrl] if isinstance(ctrl, list) else [np.asarray(ctrl)]
        bent = [c for c in pieces if not _planar(c, path.length)]
        if not bent:
            # All control points in one plane: tau = 0 identically (recorded in addition to
            # path_feasibility's torsion check below, which reports 0 on planar pieces).
            checks.append(
                (
                    BoundCheck(
                        "torsion |tau| (planar path)"
                        if len(pieces) == 1
                        else f"torsion |tau| ({len(pieces)} planar pieces)",
                        "(2.3b)",
                        0.0,
                        lim["tau_max"],
                        "upper",
                        0.0,
                        "ell",
                    ),
                    (i,),
                    "torsion",
                )
            )
        for ctrl_a in bent:
            checks.append(
                (
                    torsion_check(ctrl_a, lim["tau_max"], goal.torsion_floor * lim["kappa_max"]),
                    (i,),
                    "torsion",
                )
            )
        # The authoritative (2.3b) checks: those `fleetcert paths` and `certify` run on the
        # written mission (the same control points, the same Path), torsion included with the
        # foundation's rule (tau counts as 0 only where kappa < TORSION_KAPPA_FLOOR x max
        # kappa; the mission file carries no other floor). The Bézier-exact check above is an
        # extra, never a replacement.
        for c in P.path_feasibility(
            path,
            kappa_max=lim["kappa_max"],
            tau_max=lim["tau_max"],
            gamma_min=lim["gamma_min"],
            gamma_max=lim["gamma_max"],
            torsion_kappa_floor=P.TORSION_KAPPA_FLOOR,
        ):
            fam = (
                "curvature"
                if "curvature" in c.name
                else "torsion"
                if "torsion" in c.name
                else "gamma"
            )
            checks.append((c, (i,), fam))
        for c in T.speed_feasibility(
            prof, vd_min=lim["vd_min"], vd_max=lim["vd_max"], a_max=lim["a_max"]
        ):
            checks.append((c, (i,), "speed"))
        checks.append((roll_rate_check(path, prof, lim["roll_rate_max"]), (i,), "roll"))
    lengths = np.array([p.length for p in built])
    vmin = np.array([vg.limits["vd_min"] for vg in goal.vehicles])
    vmax = np.array([vg.limits["vd_max"] for vg in goal.vehicles])
    offs = np.array([vg.arrival_time for vg in goal.vehicles]) - goal.vehicles[0].arrival_time
    if goal.kind == "simultaneous":
        margin = T.arrival_margin(lengths, vmin, vmax)
    else:
        lo, hi = T.arrival_window(lengths, vmin, vmax)
        margin = float(np.min(hi - offs) - np.max(lo - offs))
    eq = "(2.4)" if goal.deconfliction == "space" else "(2.5)"
    checks.append(
        (
            BoundCheck(
                "arrival margin delta w_am", eq, margin, goal.arrival_margin, "lower", 0.0, "t_d"
            ),
            tuple(range(goal.n)),
            "margin",
        )
    )
    sep = None
    names = [vg.name for vg in goal.vehicles]
    if goal.n >= 2:
        if goal.deconfliction == "space":
            sep = T.min_separation_pruned(built)
        else:
            if goal.approach is not None:
                ap = goal.approach
                glide = T.SpeedProfile.constant(ap.speed, ap.path.length / ap.speed)
                chained = [T.ChainedPath((p, ap.path), name=p.name) for p in built]
                sep = T.min_separation_pruned(chained, [pr.then(glide) for pr in profiles])
            else:
                sep = T.min_separation_pruned(built, profiles)
        checks.append((T.clearance_check(sep, goal.clearance, names), sep.pair, "clearance"))
    return Verification(tuple(built), tuple(profiles), tuple(checks), sep, margin)

"""Infeasibility that needs no optimization: goals rejected before planning with
``PlanInfeasible(proven=True)``."""

from __future__ import annotations

from itertools import combinations

import numpy as np

from analysis.planning.goals import Goal
from analysis.planning.result import PlanInfeasible
from analysis.planning.speeds import (
    SMOOTHSTEP_PEAK,
    cruise_interval,
    length_of_cruise,
    speed_transitions,
)


def precheck(goal: Goal) -> None:
    """Raise ``PlanInfeasible`` for goals that are provably infeasible (see module docstring)."""
    names = [vg.name for vg in goal.vehicles]
    ell_lo, ell_hi, chords = [], [], []
    for vg in goal.vehicles:
        b = vg.boundary
        v0, T0, vf, T1 = speed_transitions(goal, vg)
        if T0 + T1 >= vg.arrival_time:
            raise PlanInfeasible(
                "duration of the speed transitions",
                (vg.name,),
                T0 + T1,
                vg.arrival_time,
                "(2.3a)",
                "initial_transition + transition must be shorter than t_di*",
            )
        lo, hi = cruise_interval(goal, vg)
        if lo > hi:
            need = SMOOTHSTEP_PEAK * abs(v0 - vf) / (T0 + T1)
            raise PlanInfeasible(
                "maximum |desired acceleration|",
                (vg.name,),
                need,
                vg.limits["a_max"],
                "(2.3a)",
                f"no cruise speed joins v_0 = {v0:g} m/s and v_f = {vf:g} m/s within the "
                "transitions; lengthen them",
            )
        chord = float(np.linalg.norm(b.pf - b.p0))
        l_hi = length_of_cruise(goal, vg, hi)
        if chord > l_hi:
            t_min = (chord - 0.5 * (v0 * T0 + vf * T1)) / hi + 0.5 * (T0 + T1)
            raise PlanInfeasible(
                "arrival window (Sec. 2.2.1): earliest arrival",
                (vg.name,),
                t_min,
                vg.arrival_time,
                "(2.3a)",
                f"even the straight line ({chord:.1f} m) at the highest admissible cruise speed "
                f"{hi:g} m/s arrives after t_d* = {vg.arrival_time:g} s; the arrival windows "
                "cannot contain the desired arrival time",
            )
        ell_lo.append(max(length_of_cruise(goal, vg, lo), chord))
        ell_hi.append(l_hi)
        chords.append(chord)
    t1 = goal.vehicles[0].arrival_time
    for j, vj in enumerate(goal.vehicles):
        for k, vk in enumerate(goal.vehicles):
            best = (ell_hi[j] / vj.limits["vd_min"] - (vj.arrival_time - t1)) - (
                ell_lo[k] / vk.limits["vd_max"] - (vk.arrival_time - t1)
            )
            if best < goal.arrival_margin:
                who = (names[j],) if j == k else (names[j], names[k])
                raise PlanInfeasible(
                    "arrival margin delta w_am",
                    who,
                    best,
                    goal.arrival_margin,
                    "(2.4)" if goal.deconfliction == "space" else "(2.5)",
                    f"the longest admissible path of {names[j]} and the shortest of {names[k]} "
                    "leave at most this margin between their arrival windows",
                )
    E = goal.clearance
    for j, k in combinations(range(goal.n), 2):
        bj, bk = goal.vehicles[j].boundary, goal.vehicles[k].boundary
        if goal.deconfliction == "space":
            pairs = [
                (bj.p0, bk.p0, "initial points"),
                (bj.pf, bk.pf, "final points"),
                (bj.p0, bk.pf, "initial/final points"),
                (bj.pf, bk.p0, "final/initial points"),
            ]
            eq, what = "(2.4)", "spatial clearance"
        else:
            pairs = [(bj.p0, bk.p0, "initial points (t_d = 0)")]
            if goal.kind == "simultaneous":
                pairs.append((bj.pf, bk.pf, "final points (t_d = t_d*)"))
            eq, what = "(2.5)", "clearance in time"
        for pa, pb, where in pairs:
            dist = float(np.linalg.norm(pa - pb))
            if dist < E:
                raise PlanInfeasible(
                    what,
                    (names[j], names[k]),
                    dist,
                    E,
                    eq,
                    f"their {where} are fixed by the boundary conditions",
                )


# --------------------------------------------------------------------------------------------

"""Speed-profile algebra of the planner: closed forms of ``timing.profile_for_arrival``.

The profile of a path of length ell_f is an optional C2 transition from the initial speed, a
constant cruise v_c and a C2 transition to the final speed; covering ell_f in t_di* fixes v_c
as an affine function of ell_f, so (2.3a) becomes an interval of path lengths.
"""

from __future__ import annotations

import numpy as np

from analysis.planning.goals import Goal, VehicleGoal

Array = np.ndarray
SMOOTHSTEP_PEAK = 1.875  # max of d/dx (10x^3 - 15x^4 + 6x^5)


def speed_transitions(goal: Goal, vg: VehicleGoal) -> tuple[float, float, float, float]:
    """(v0, T0, vf, T1): initial speed and transition (0, 0 without one), final ones."""
    b = vg.boundary
    if b.v0 is None:
        return 0.0, 0.0, b.vf, goal.transition
    return b.v0, goal.initial_transition, b.vf, goal.transition


def cruise_interval(goal: Goal, vg: VehicleGoal, margin: float = 0.0) -> tuple[float, float]:
    """Admissible cruise speeds [v_lo, v_hi]: (2.3a) speed bounds and the acceleration of both
    C2 transitions (peak 1.875 |dv| / T), each tightened by the fraction ``margin``."""
    lim = vg.limits
    v0, T0, vf, T1 = speed_transitions(goal, vg)
    span = lim["vd_max"] - lim["vd_min"]
    lo, hi = lim["vd_min"] + margin * span / 2, lim["vd_max"] - margin * span / 2
    dv1 = lim["a_max"] * (1 - margin) * T1 / SMOOTHSTEP_PEAK
    lo, hi = max(lo, vf - dv1), min(hi, vf + dv1)
    if T0 > 0:
        dv0 = lim["a_max"] * (1 - margin) * T0 / SMOOTHSTEP_PEAK
        lo, hi = max(lo, v0 - dv0), min(hi, v0 + dv0)
    return lo, hi


def length_of_cruise(goal: Goal, vg: VehicleGoal, v_c: float) -> float:
    """ell_f covered in t_di* at cruise speed v_c (the inverse of the v_c formula of
    ``profile_for_arrival``)."""
    v0, T0, vf, T1 = speed_transitions(goal, vg)
    return v_c * (vg.arrival_time - 0.5 * (T0 + T1)) + 0.5 * (v0 * T0 + vf * T1)


def profile_knots(goal: Goal, vg: VehicleGoal, ell_f: float) -> tuple[Array, Array]:
    v0, T0, vf, T1 = speed_transitions(goal, vg)
    t = vg.arrival_time
    v_c = (ell_f - 0.5 * (v0 * T0 + vf * T1)) / (t - 0.5 * (T0 + T1))
    if T0 > 0:
        return np.array([0.0, T0, t - T1, t]), np.array([v0, v_c, v_c, vf])
    return np.array([0.0, t - T1, t]), np.array([v_c, v_c, vf])


def smoothstep_abscissa(t: Array, kt: Array, kv: Array) -> Array:
    """int_0^t v_d of the C2 smoothstep profile through the knots (kt, kv)."""
    h = np.diff(kt)
    k = np.clip(np.searchsorted(kt, t, side="right") - 1, 0, len(h) - 1)
    x = np.clip((t - kt[k]) / h[k], 0.0, 1.0)
    cum = np.concatenate([[0.0], np.cumsum(h * 0.5 * (kv[:-1] + kv[1:]))])
    integ = x**4 * (2.5 - 3.0 * x + x * x)
    return cum[k] + kv[k] * x * h[k] + (kv[k + 1] - kv[k]) * h[k] * integ

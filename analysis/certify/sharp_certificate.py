"""The sharp route of a mission's certificate: Lemmas 1-2 and Theorems 1-2 with computed constants.

The route runs the Lyapunov arguments of Appendix C with constants computed on the closed loop
and verified (``docs/sharp-certificate.md``):

- Lemmas 1-2: the verified rate of ``sharp_path_following`` for each vehicle's speed range,
  the admissible gamma_omega = 2 c lambda_pf and the verified c2 of (4.1), at design constants
  (c, c1) chosen for the mission (``choose_design``);
- Theorem 2: (4.23) and the speed range (3.3) with the e_v -> u_coord - 1 gain of the schedule
  flown (``flown_speed_command``) in place of kappa_1 kappa_zeta1, the e_v -> zeta gain
  (``flown_schedule.speed_error_gain``) for Remark 14, and the sharp c2.

zeta(0) = 0 as on the thesis route (targets at ell = 0, chi_I(0) = 1), so kappa_zeta0 does not
enter. Every row of this route carries route = "sharp" and an id ending in "_sharp".
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from analysis.certify import coordination as cd
from analysis.certify import sharp_path_following as spf
from analysis.certify.conditions import SHARP, Condition, Status, check, unknown
from analysis.certify.coordination_certificate import flying
from analysis.certify.verified_cache import cached
from analysis.missions import Mission, Vehicle

#: grid of the design search: c from 0.01 to just below 1/sqrt(2), c1 as multiples of d
C_GRID = np.geomspace(0.01, 0.69, 25)
C1_FACTORS = np.geomspace(0.1, 20.0, 25)


@dataclass(frozen=True)
class InitialError:
    """Psi(R~(0)) and |p_F(0)| of one flying vehicle (Section 2.2.2) against its target."""

    name: str
    psi: float
    p_norm: float

    def V(self, c1: float) -> float:
        """V_pf(0) = Psi + |p_F|^2 / c1^2."""
        return self.psi + (self.p_norm / c1) ** 2


@dataclass(frozen=True)
class SharpDesign:
    """Design constants (c, c1) of the sharp route and the objective they maximize."""

    c: float
    c1: float
    objective: float
    how: str


STATUSES = (Status.PASS, Status.FAIL, Status.UNKNOWN)


def _rate_record(*args: float) -> list[float]:
    r = spf.verified_path_following_rate(*args)
    return [r.lower, r.sampled, float(r.boxes), r.seconds, float(STATUSES.index(r.status))]


@lru_cache(maxsize=256)
def verified_rate(
    k_ell: float, k_R: float, d: float, c: float, c1: float, v_min: float, v_max: float
) -> spf.SharpRate:
    """``verified_path_following_rate``, kept (``verified_cache``) for the arguments it depends
    on; a result whose budget ran out (UNKNOWN) is not kept."""
    lower, sampled, boxes, seconds, status = cached(
        "verified_path_following_rate", _rate_record, k_ell, k_R, d, c, c1, v_min, v_max,
        keep=lambda rec: STATUSES[int(rec[4])] is not Status.UNKNOWN,
    )  # fmt: skip
    st = STATUSES[int(status)]
    if st is Status.UNKNOWN:
        return spf.SharpRate(lower, sampled, int(boxes), seconds, st,
                             f"budget exhausted ({int(boxes)} boxes, {seconds:.1f} s); best "
                             f"sample {sampled:.6g}")  # fmt: skip
    note = (
        f"proven by {int(boxes)} interval boxes in {seconds:.2f} s; best sample {sampled:.6g} 1/s"
    )
    return spf.SharpRate(lower, sampled, int(boxes), seconds, st, note)


@lru_cache(maxsize=256)
def verified_c2(d: float, c: float, c1: float) -> float:
    """``alignment_bound_sharp``, kept (``verified_cache``) for its arguments."""
    return float(cached("alignment_bound_sharp", spf.alignment_bound_sharp, d, c, c1))


def _c2_estimate(d: float, c: float, c1: float) -> float:
    # the quantity of alignment_bound_sharp on a float grid (design search only)
    s = np.linspace(0.0, c * c, 400)
    return float(
        np.cos(np.max(2.0 * np.arcsin(np.sqrt(s)) + np.arctan(c1 * np.sqrt(c * c - s) / d)))
    )


def _speed_range(v: Vehicle) -> tuple[float, float]:
    return v.limits.v_min, v.limits.v_max


def gamma_v_admissible(mission: Mission, c: float, c1: float, c2: float, k_u: float) -> float:
    """(4.23) with the sharp constants, worst vehicle (m/s); -inf when c2 <= 0.

    ``k_u`` (s/m) bounds sup|u_coord,i - 1| / sup|e_v| / n^(1/2): it takes the place of
    kappa_1 kappa_zeta1 (``speed_command_gain`` / v_d,min).
    """
    if not (c2 > 0 and math.isfinite(k_u)):
        return -math.inf
    g = mission.gains
    return min(
        cd.max_speed_tracking_error(
            1.0, k_u, mission.n, g.k_ell, c, c1, c2,
            v.limits.v_min, v.limits.v_max, v.limits.vd_min, v.limits.vd_max,
        )
        for v in flying(mission)
    )  # fmt: skip


def choose_design(
    mission: Mission,
    initial: Sequence[InitialError],
    coordinated: bool,
    k_u: float,
    c_grid: np.ndarray = C_GRID,
    c1_factors: np.ndarray = C1_FACTORS,
    samples: int = 60,
) -> SharpDesign:
    """(c, c1) on a grid maximizing the smallest margin of the sharp rate rows.

    Candidates keep every vehicle's initial state in Omega_pf (3.7), c1 < E/(2c) for spatially
    deconflicted paths and, with coordination, the sampled c2 > 0. The objective is the
    smallest of gamma_omega,adm / gamma_omega and (with coordination) gamma_v,adm / gamma_v for
    the bounds the mission gives, or gamma_omega,adm (rad/s) when it gives none. The rates are
    sampled here (``samples`` x ``samples`` points of (r, theta)); the chosen point is then
    verified.
    """
    g, ap, design = mission.gains, mission.autopilot, mission.design
    assert design is not None
    gamma_omega = (
        math.hypot(ap.gamma_q, ap.gamma_r)
        if ap.gamma_q is not None and ap.gamma_r is not None
        else None
    )
    speeds = sorted({_speed_range(v) for v in flying(mission)})
    best: SharpDesign | None = None
    for c in c_grid:
        for c1 in c1_factors * g.d:
            c, c1 = float(c), float(c1)
            if any(e.V(c1) > c * c for e in initial):
                continue
            if mission.info.deconfliction == "space" and c1 >= design.E / (2.0 * c):
                continue
            c2 = _c2_estimate(g.d, c, c1) if coordinated else 1.0
            if coordinated and c2 <= 0:
                continue
            lam = min(
                spf.sampled_path_following_rate(g.k_ell, g.k_R, g.d, c, c1, lo, hi, samples)
                for lo, hi in speeds
            )
            g_om = 2.0 * c * lam
            terms = [g_om / gamma_omega if gamma_omega else g_om]
            if coordinated and ap.gamma_v:
                terms.append(gamma_v_admissible(mission, c, c1, c2, k_u) / ap.gamma_v)
            value = min(terms)
            if best is None or value > best.objective:
                best = SharpDesign(c, c1, value, "")
    if best is None:
        worst = max(initial, key=lambda e: e.p_norm, default=None)
        why = "no grid point keeps every initial state in Omega_pf"
        if worst is not None and mission.info.deconfliction == "space":
            why += (
                f" with c c1 < E/2 = {design.E / 2:.4g} m (Theorem 1; {worst.name} starts"
                f" {worst.p_norm:.4g} m from its target)"
            )
        return SharpDesign(design.c, design.c1, -math.inf, why + "; the mission's c, c1 are shown")
    what = "min(gamma_omega,adm / gamma_omega" + (
        ", gamma_v,adm / gamma_v)" if coordinated and ap.gamma_v else ")"
    )
    if gamma_omega is None:
        what = "gamma_omega,adm"
    how = (
        f"c = {best.c:.4g}, c1 = {best.c1:.4g} m chosen on a {c_grid.size} x {c1_factors.size}"
        f" grid (c in [{c_grid[0]:g}, {c_grid[-1]:g}], c1 in [{c1_factors[0]:g}, "
        f"{c1_factors[-1]:g}] d) maximizing {what}, every initial state in Omega_pf"
    )
    return SharpDesign(best.c, best.c1, best.objective, how)


def path_following_sharp(
    mission: Mission,
    initial: Sequence[InitialError],
    design: SharpDesign,
    coordinated: bool,
    q: dict[str, float],
) -> tuple[list[Condition], float, float]:
    """Rows of the sharp Lemmas 1-2 (and (4.1) with coordination); returns (rows, lambda, c2).

    lambda is the fleet's smallest verified rate (nan if one is not verified), c2 the verified
    lower bound on w1 . t over Omega_pf.
    """
    g, ap = mission.gains, mission.autopilot
    c, c1 = design.c, design.c1
    rows: list[Condition] = []
    lams, sampled = [], []
    for v in flying(mission):
        res = verified_rate(g.k_ell, g.k_R, g.d, c, c1, v.limits.v_min, v.limits.v_max)
        sampled.append(res.sampled)
        desc = "verified rate inf -V_pf'/(2 V_pf) over Omega_pf > 0 (ideal rate tracking)"
        if res.status is Status.UNKNOWN:
            rows.append(
                unknown(
                    f"rate_verified_sharp[{v.name}]",
                    desc,
                    "(C.8), Lemma 1",
                    ">",
                    res.note,
                    route=SHARP,
                )
            )
            lams.append(math.nan)
        else:
            rows.append(
                check(f"rate_verified_sharp[{v.name}]", desc, "(C.8), Lemma 1", res.lower, ">",
                      0.0, res.note, route=SHARP)
            )  # fmt: skip
            lams.append(res.lower)
    lam = min(lams) if all(math.isfinite(x) for x in lams) else math.nan
    q["lambda_pf_sharp"] = lam
    q["lambda_pf_sampled_sharp"] = min(sampled)
    q["c_sharp"], q["c1_sharp"] = c, c1
    q["lyapunov_weight_a_sharp"], q["lyapunov_weight_b_sharp"] = 1.0, 1.0
    if mission.info.deconfliction == "space" and mission.design is not None:
        rows.append(
            check("c1_upper_bound_sharp", "c1 < E / (2c) (spatially deconflicted paths)",
                  "Theorem 1", c1, "<", mission.design.E / (2.0 * c), route=SHARP)
        )  # fmt: skip
    c2 = verified_c2(g.d, c, c1)
    q["c2_sharp"] = c2
    if coordinated:
        rows.append(
            check("c2_positive_sharp", "verified w1 . t >= c2 > 0 inside Omega_pf", "(4.1)",
                  c2, ">", 0.0, route=SHARP)
        )  # fmt: skip
    for e in initial:
        rows.append(
            check(f"initial_domain_sharp[{e.name}]",
                  f"{e.name} starts in Omega_pf: Psi + |p_F|^2/c1^2 <= c^2", "(3.7), (4.18)",
                  e.V(c1), "<=", c * c, f"|p_F(0)| = {e.p_norm:.3g} m, c1 = {c1:.4g} m",
                  route=SHARP)
        )  # fmt: skip
    gamma_adm = spf.max_rate_tracking_error_sharp(lam, c) if lam > 0 else math.nan
    q["gamma_omega_admissible_sharp"] = gamma_adm
    desc = "gamma_omega = (gamma_q^2 + gamma_r^2)^(1/2) < 2 c lambda_pf"
    if ap.gamma_q is None or ap.gamma_r is None:
        rows.append(unknown("rate_tracking_sharp", desc, "(3.8)", "<",
                            "autopilot gamma_q, gamma_r not given", route=SHARP))  # fmt: skip
    else:
        gamma = math.hypot(ap.gamma_q, ap.gamma_r)
        rows.append(check("rate_tracking_sharp", desc, "(3.8)", gamma, "<", gamma_adm,
                          route=SHARP))  # fmt: skip
        if lam > 0:
            q["delta_lambda_sharp"] = gamma / gamma_adm
            level = spf.pf_ultimate_level_sharp(gamma, lam)
            q["ultimate_e_R_sharp"] = math.sqrt(level)
            q["ultimate_p_F_sharp"] = c1 * math.sqrt(level)
    return rows, lam, c2


def coordination_sharp(
    mission: Mission,
    design: SharpDesign,
    c2: float,
    k_u: float,
    kz1: float,
    why_not: str,
    q: dict[str, float],
    command_ranges: dict[str, tuple[float, float]],
) -> list[Condition]:
    """(4.23) and the Remark 14 row with the flown schedule's own constants.

    ``k_u`` (s/m): the e_v -> u_coord - 1 gain per n^(1/2) (``gamma_v_admissible``); ``kz1``
    (s/m): the e_v -> zeta gain; nan with ``why_not`` when the schedule gives none.
    ``command_ranges`` receives each flying vehicle's bounds on v_c.
    """
    g, gv = mission.gains, mission.autopilot.gamma_v
    n = mission.n
    c, c1 = design.c, design.c1
    desc = "speed tracking bound gamma_v (flown-schedule constants)"
    if not math.isfinite(k_u):
        return [unknown("speed_tracking_sharp", desc, "(4.23)", "<", why_not, route=SHARP)]
    q["kappa_u_sharp"], q["kappa_zeta1_sharp"] = k_u, kz1
    gv_adm = gamma_v_admissible(mission, c, c1, c2, k_u)
    q["gamma_v_admissible_sharp"] = gv_adm
    if gv is None:
        return [
            unknown("speed_tracking_sharp", desc, "(4.23)", "<", "autopilot gamma_v not given",
                    route=SHARP)
        ]  # fmt: skip
    rows = [
        check("speed_tracking_sharp", desc, "(4.23)", gv, "<", gv_adm,
              f"kappa_1 kappa_zeta1 -> {k_u:.4g} s/m (e_v -> u_coord - 1, flown schedule), "
              f"c2 = {c2:.4g}", route=SHARP)
    ]  # fmt: skip
    if c2 > 0:
        for v in flying(mission):
            command_ranges[v.name] = cd.speed_command_range(
                1.0, 1.0, k_u, n, 0.0, gv, g.k_ell, c, c1, c2, v.limits.vd_min, v.limits.vd_max
            )
        lo = min(r[0] for r in command_ranges.values()) - gv
        hi = max(r[1] for r in command_ranges.values()) + gv
        q["speed_range_sharp_lo"], q["speed_range_sharp_hi"] = lo, hi
    if mission.info.deconfliction == "time" and mission.design is not None:
        vd_max = max(v.limits.vd_max for v in flying(mission))
        # |xi_i - xi_j| <= |Q(e_i - e_j)| |zeta| = 2^(1/2) |zeta| <= 2^(1/2) kz1 n^(1/2) gamma_v
        spread = math.sqrt(2.0) * kz1 * math.sqrt(n) * gv
        rows.append(
            check("time_deconfliction_sharp",
                  "2 c c1 + v_d,max |xi_i - xi_j| < E: vehicles apart in time", "Remark 14",
                  2.0 * c * c1 + vd_max * spread, "<", mission.design.E,
                  f"|xi_i - xi_j| <= {spread:.4g} s", route=SHARP)
        )  # fmt: skip
    return rows

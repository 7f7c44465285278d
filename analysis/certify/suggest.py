"""Gain suggestions: coordination gains of Remark 10 and (4.17), path-following gains of (4.16),
and path-following gains for the sharp route.

The thesis's path-following search maximizes the smallest lambda_bar_pf (3.6) over the fleet's
speed ranges subject to (3.4)/(4.16), on a bounded logarithmic grid refined around its best
point. The sharp search maximizes the smallest margin of the sharp route's rate rows
(``sharp_certificate.choose_design``) over (k_ell, k_R, d) the same way, keeping the mission's
coordination gains (the sharp route certifies the flown k_P, k_I by the schedule's own gains).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from analysis.certify import coordination as cd
from analysis.certify import path_following as pf
from analysis.certify import sharp_certificate as sharp
from analysis.certify.coordination_certificate import flying
from analysis.errors import MissionError

if TYPE_CHECKING:
    from analysis.certify.certificate import Certificate
    from analysis.missions import Mission


@dataclass(frozen=True)
class PathFollowingGains:
    k_ell: float
    k_R: float
    d: float
    lambda_pf: float


def round_up(x: float, digits: int) -> float:
    """x > 0 rounded up to ``digits`` significant digits."""
    scale = 10.0 ** (digits - 1 - math.floor(math.log10(x)))
    up = math.ceil(x * scale) / scale
    return up if up >= x else math.nextafter(up, math.inf)


def suggest_coordination_gains(
    n: int, n_leaders: int, mu: float, T: float, rho_k: float = 2.0
) -> tuple[float, float | None]:
    """(k_P, k_I): k_P = 1/(nT) maximizes (4.9) (Remark 10); k_I from (4.17).

    k_I is rounded up to the fewest significant digits (4 or more) that keep its rho_k'
    (``coordination.effective_rho_k``) within [rho_k, 1.001 rho_k]: a value that can be typed
    into a mission file and is still admissible (rounding down would give rho_k' < rho_k, and
    below 2 a failing k_I_admissible row). None when n_leaders = n: no integral states.
    """
    k_P = cd.optimal_k_P(n, T)
    if n_leaders == n:
        return k_P, None
    exact = cd.prescribed_k_I(k_P, n, n_leaders, mu, T, rho_k)
    for digits in range(4, 17):
        k_I = round_up(exact, digits)
        rho = cd.effective_rho_k(k_P, k_I, n, n_leaders, mu, T)
        if rho_k <= rho <= 1.001 * rho_k:
            return k_P, k_I
    return k_P, exact


def _fleet_rate(
    k_ell: float, k_R: float, d: float, c: float, c1: float, speeds: list[tuple[float, float]]
) -> float:
    """Smallest lambda_bar_pf over the vehicles, or -inf where (3.4)/(4.16) fail for one."""
    if d <= pf.theorem1_d_lower_bound(c, c1):
        return -math.inf
    rates = []
    for v_min, v_max in speeds:
        lhs, rhs = pf.path_following_design_margin(k_ell, k_R, d, c, c1, v_min, v_max)
        if not lhs > rhs:
            return -math.inf
        rates.append(pf.path_following_rate(k_ell, k_R, d, c, c1, v_min, v_max))
    return min(rates)


def suggest_path_following_gains(
    c: float,
    c1: float,
    speeds: list[tuple[float, float]],
    k_ell_range: tuple[float, float] = (0.01, 2.0),
    k_R_range: tuple[float, float] = (0.05, 5.0),
    d_range: tuple[float, float] = (10.0, 1000.0),
    points: int = 21,
    refinements: int = 3,
) -> PathFollowingGains | None:
    """Gains within the ranges with the largest fleet lambda_bar_pf meeting (3.4)/(4.16).

    ``speeds`` lists (v_min, v_max) per vehicle; ``None`` when no grid point is admissible.
    """
    lo = np.log(np.array([k_ell_range[0], k_R_range[0], d_range[0]]))
    hi = np.log(np.array([k_ell_range[1], k_R_range[1], d_range[1]]))
    best, best_x = -math.inf, None
    for _ in range(refinements + 1):
        axes = [np.exp(np.linspace(lo[i], hi[i], points)) for i in range(3)]
        for k_ell in axes[0]:
            for k_R in axes[1]:
                for d in axes[2]:
                    rate = _fleet_rate(k_ell, k_R, d, c, c1, speeds)
                    if rate > best:
                        best, best_x = rate, (k_ell, k_R, d)
        if best_x is None:
            break
        step = (hi - lo) / (points - 1)
        x = np.log(np.array(best_x))
        lo = np.maximum(lo, x - 2 * step)
        hi = np.minimum(hi, x + 2 * step)
    if best_x is None:
        return None
    k_ell, k_R, d = (float(v) for v in best_x)
    return PathFollowingGains(k_ell, k_R, d, best)


def suggested_mission(mission: Mission, cert: Certificate) -> tuple[Mission, list[str]]:
    """The mission with suggested gains ((4.16) for path following, Remark 10 and (4.17) for
    coordination), and one line describing each suggestion."""
    q, design = cert.values, mission.design
    if design is None:  # certify_mission has already refused such a mission
        raise MissionError(f"{mission.file}: [design] is needed to suggest gains")
    lines = []
    gains = mission.gains
    speeds = [(v.limits.v_min, v.limits.v_max) for v in flying(mission)]
    pfg = suggest_path_following_gains(design.c, design.c1, speeds)
    if pfg is None:
        lines.append("no path-following gains in the search box satisfy (3.4)/(4.16)")
    else:
        gains = dataclasses.replace(gains, k_ell=pfg.k_ell, k_R=pfg.k_R, d=pfg.d)
        lines.append(
            f"path following: k_ell = {pfg.k_ell:.4g}, k_R = {pfg.k_R:.4g}, d = {pfg.d:.4g} m"
            f" -> lambda_bar_pf = {pfg.lambda_pf:.4g} 1/s (3.6)"
        )
    if q.get("mu", 0.0) > 0:
        k_P, k_I = suggest_coordination_gains(
            mission.n, len(mission.leaders), q["mu"], q["T"], gains.rho_k
        )
        if k_I is None:
            gains = dataclasses.replace(gains, k_P=k_P)
            lines.append(
                f"coordination: k_P = {k_P:.4g} (Remark 10); k_I is not used: every vehicle"
                " is a leader (no integral states)"
            )
        else:
            gains = dataclasses.replace(gains, k_P=k_P, k_I=k_I)
            lines.append(
                f"coordination: k_P = {k_P:.4g} (Remark 10), k_I = {k_I:.10g} ((4.17) at"
                f" rho_k = {gains.rho_k:g}, rounded up: admissible)"
            )
    elif "mu" in q:
        lines.append("no coordination gains: (2.14) fails (mu = 0), so (4.17) is undefined")
    return dataclasses.replace(mission, gains=gains), lines


#: the sharp gain search: factors about the mission's gains, points per axis, the design grid
SHARP_FACTORS = (0.25, 4.0)
SHARP_POINTS = 7
SHARP_DESIGN_GRID = (np.geomspace(0.01, 0.69, 9), np.geomspace(0.1, 20.0, 9), 24)


@dataclass(frozen=True)
class SharpSuggestion:
    """Path-following gains for the sharp route and what a nominal flight with them measured."""

    k_ell: float
    k_R: float
    d: float
    margin: float
    gamma_q: float
    gamma_r: float
    gamma_v: float


def _flown_margin(
    mission: Mission, k_ell: float, k_R: float, d: float, k_u: float
) -> tuple[float, tuple[float, float, float]]:
    """(smallest sharp margin, measured (gamma_q, gamma_r, gamma_v)) of a nominal batch flight
    with these gains, its bounds measured over all t taken as the autopilot's."""
    from analysis.certify.certificate import initial_errors_sharp
    from analysis.engines.simulate import simulate

    gains = dataclasses.replace(mission.gains, k_ell=k_ell, k_R=k_R, d=d)
    m = dataclasses.replace(mission, gains=gains)
    run = simulate(m, engine="batch")
    s = run.summary()
    if not run.result.completed:
        return -math.inf, (math.nan, math.nan, math.nan)
    gq, gr, gv = (float(s[g]["all_t"] or 0.0) for g in ("gamma_q", "gamma_r", "gamma_v"))
    ap = dataclasses.replace(mission.autopilot, gamma_q=gq, gamma_r=gr, gamma_v=gv)
    m = dataclasses.replace(m, autopilot=ap)
    coordinated = mission.network is not None and mission.n >= 2
    c_grid, c1_factors, samples = SHARP_DESIGN_GRID
    design = sharp.choose_design(m, initial_errors_sharp(m), coordinated, k_u, c_grid,
                                 c1_factors, samples)  # fmt: skip
    return design.objective, (gq, gr, gv)


def suggest_sharp_gains(mission: Mission, k_u: float) -> SharpSuggestion | None:
    """(k_ell, k_R, d) maximizing the smallest margin of the sharp rate rows with the tracking
    bounds measured over all t in a nominal flight with those gains (batch engine, built-in
    model): a log grid of factors ``SHARP_FACTORS`` about the mission's gains, refined once
    around its best point. The autopilot's lag decides: gains the kinematic certificate favours
    (large k_R, small d) raise the measured gamma's. None when no flight keeps the initial
    states in a domain."""
    g = mission.gains
    x0 = np.log([g.k_ell, g.k_R, g.d])
    lo, hi = x0 + math.log(SHARP_FACTORS[0]), x0 + math.log(SHARP_FACTORS[1])
    best: SharpSuggestion | None = None
    for points in (SHARP_POINTS, 5):
        axes = [np.linspace(lo[i], hi[i], points) for i in range(3)]
        for x in np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3):
            k_ell, k_R, d = (float(v) for v in np.exp(x))
            margin, (gq, gr, gv) = _flown_margin(mission, k_ell, k_R, d, k_u)
            if math.isfinite(margin) and (best is None or margin > best.margin):
                best = SharpSuggestion(k_ell, k_R, d, margin, gq, gr, gv)
        if best is None:
            return None
        step = (hi - lo) / (points - 1)
        x = np.log([best.k_ell, best.k_R, best.d])
        lo, hi = x - step, x + step
    return best


def suggested_mission_sharp(mission: Mission, cert: Certificate) -> tuple[Mission, list[str]]:
    """The mission with ``suggest_sharp_gains`` and the bounds its flight measured, and the
    lines describing them."""
    coordinated = mission.network is not None and mission.n >= 2
    k_u = cert.values.get("kappa_u_sharp", math.nan)
    if coordinated and not math.isfinite(k_u):
        return mission, ["sharp route: no suggestion, the flown schedule gives no e_v gain"]
    s = suggest_sharp_gains(mission, k_u)
    if s is None:
        return mission, ["sharp route: no gains in the search box keep the initial states in a"
                         " domain"]  # fmt: skip
    g = mission.gains
    now, _ = _flown_margin(mission, g.k_ell, g.k_R, g.d, k_u)
    lines = [
        f"sharp route: k_ell = {s.k_ell:.4g}, k_R = {s.k_R:.4g}, d = {s.d:.4g} m -> smallest"
        f" sharp margin {s.margin:.4g} with the bounds a nominal flight measured over all t"
        f" (the mission's gains: {now:.4g}; batch engine, sampled rates, coarse design grid)",
        f"  measured with these gains: gamma_q = {s.gamma_q:.3g}, gamma_r = {s.gamma_r:.3g}"
        f" rad/s, gamma_v = {s.gamma_v:.3g} m/s (the certificate below uses them)",
        "  coordination gains kept: the sharp route certifies the flown k_P, k_I",
    ]
    gains = dataclasses.replace(g, k_ell=s.k_ell, k_R=s.k_R, d=s.d)
    ap = dataclasses.replace(mission.autopilot, gamma_q=s.gamma_q, gamma_r=s.gamma_r,
                             gamma_v=s.gamma_v)  # fmt: skip
    return dataclasses.replace(mission, gains=gains, autopilot=ap), lines

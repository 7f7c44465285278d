"""Gain suggestions: coordination gains of Remark 10 and (4.17), path-following gains of (4.16).

The path-following search maximizes the smallest lambda_bar_pf (3.6) over the fleet's speed
ranges subject to (3.4)/(4.16), on a bounded logarithmic grid refined around its best point.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from analysis.certify import coordination as cd
from analysis.certify import path_following as pf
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

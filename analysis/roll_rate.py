"""Roll rate asked for by a path flown at its desired speed (a check beyond the thesis).

In a coordinated turn the bank angle phi satisfies tan(phi) = v^2 kappa_h / g, so following a
path whose curvature vector changes needs a roll rate of about phi_dot ~ (v^2 / g) d kappa/dt =
(v^3 / g) |d(k1, k2)/d ell| (small bank angles; (k1, k2) is the normal development of Sec.
2.2.2, whose rate also counts the pitch-plane curvature, so the estimate is conservative). The
path conditions (2.3b) bound kappa and tau but not this rate: a path may be within kappa_max
and still ask for a bank change faster than the airframe can roll. ``roll_rate_check`` bounds
it by [limits].roll_rate_max (default ``analysis.missions.schema.ROLL_RATE_DEFAULT``).

The rate d(k1, k2)/d ell comes from the Path's cubic Hermite interpolant of (k1, k2) (exact
values and derivatives at the nodes, which ``analysis.paths`` places densely where the
curvature varies fast), sampled on every cell and refined at the worst; v_d(ell) from the
speed profile. A jump of the curvature at a piece junction (a line joined to an arc, as in
hand-built 'segments' paths) asks for a bank step, i.e. an unbounded roll rate over zero
length: such jumps are not in the sampled rate and are counted in the check's equation
field (shown by `fleetcert paths` and the certificate), so the check never passes them
silently.
"""

from __future__ import annotations

import numpy as np

from analysis.feasibility import BoundCheck

G = 9.80665  # m/s^2


def curvature_rate(path, ell=None, m: int = 16) -> tuple[np.ndarray, np.ndarray]:
    """|d(k1, k2)/d ell| (1/m^2) on every cell of positive length of ``path`` at m + 1 points
    (or at the given ``ell``); returns (ell, rate)."""
    h = path._h
    ck = path._ck  # (4, 2, ncell) monomial coefficients in s = (ell - ell_i) / h_i
    nodes = path.ell_nodes
    if ell is None:
        cells = np.flatnonzero(np.diff(nodes) > 0)
        ii = np.repeat(cells, m + 1)
        ss = np.tile(np.linspace(0.0, 1.0, m + 1), len(cells))
    else:
        ell = np.asarray(ell, dtype=float)
        ii = np.clip(np.searchsorted(nodes, ell, side="right") - 1, 0, len(nodes) - 2)
        ss = np.clip((ell - nodes[ii]) / h[ii], 0.0, 1.0)
    d = ck[1][:, ii] + ss * (2.0 * ck[2][:, ii] + 3.0 * ss * ck[3][:, ii])
    rate = np.hypot(d[0], d[1]) / h[ii]
    return nodes[ii] + ss * h[ii], rate


def curvature_jumps(path) -> tuple[int, float]:
    """Number of piece junctions where (k1, k2) jumps (more than 1e-6 of the maximum
    curvature) and the largest jump (1/m)."""
    nodes = path.ell_nodes
    k = np.stack([path.k1, path.k2], axis=1)
    kmax = float(np.hypot(path.k1, path.k2).max())
    zero = np.flatnonzero(np.diff(nodes) == 0)
    if zero.size == 0:
        return 0, 0.0
    jump = np.linalg.norm(k[zero + 1] - k[zero], axis=1)
    big = jump > 1e-6 * kmax + 1e-12
    return int(big.sum()), float(jump.max()) if big.any() else 0.0


def roll_rate_check(path, speed, roll_rate_max: float, *, m: int = 16) -> BoundCheck:
    """Roll rate (v_d^3 / g) |d(k1, k2)/d ell| <= roll_rate_max (rad/s) along ``path``;
    ``speed`` is the desired speed profile (a ``timing.SpeedProfile`` covering the path) or a
    constant speed (m/s). Worst value, where (ell) it occurs."""

    def v_at(ell: np.ndarray) -> np.ndarray:
        if isinstance(speed, int | float):
            return np.full(len(ell), float(speed))
        e = np.clip(ell, 0.0, speed.distance)
        return speed.speed(speed.time_at_abscissa(e))

    ell, rate = curvature_rate(path, m=m)
    val = v_at(ell) ** 3 / G * rate
    i = int(np.argmax(val))
    # refine around the worst sample
    h = path.length / max(len(ell), 1)
    fine = np.clip(ell[i] + np.linspace(-2 * h, 2 * h, 201), 0.0, path.length)
    fe, fr = curvature_rate(path, fine)
    fv = v_at(fe) ** 3 / G * fr
    j = int(np.argmax(fv))
    worst, where = (
        (float(fv[j]), float(fe[j])) if fv[j] > val[i] else (float(val[i]), float(ell[i]))
    )
    n_jump, big = curvature_jumps(path)
    eq = "(beyond 2.3)"
    if n_jump:
        eq = f"(beyond 2.3; excludes {n_jump} curvature jump(s) at junctions, up to {big:.3g} 1/m)"
    name = "roll rate (v_d^3/g)|d(k1,k2)/dl|"
    return BoundCheck(name, eq, worst, float(roll_rate_max), "upper", where, "ell")

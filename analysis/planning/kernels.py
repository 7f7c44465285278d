"""Pointwise constraint kernels of the single-Bézier planner, with gradients with respect to
r', r'' and r''' on a grid (curvature, smooth torsion bound, curvature rate, flight-path angle,
smoothness integrand), and the bounded form of a ratio bound used by the chain family."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

Array = np.ndarray
_EZ = np.array([0.0, 0.0, 1.0])


def effective_torsion(kappa: ArrayLike, tau: ArrayLike, kappa_floor: float) -> Array:
    """min(kappa, kappa_floor) |tau| / kappa_floor: |tau| where kappa >= kappa_floor, and
    kappa |tau| / kappa_floor below it (0 where kappa = 0).

    This is the quantity the torsion bound of (2.3b) is checked on. Torsion is the rate at
    which the osculating plane turns, and it is undefined where kappa vanishes (an inflection
    of a climbing turn, a straight leg); there tau can be arbitrarily large while the path is
    harmless. What the vehicle feels is the turn-rate command v (k1, k2), of magnitude v kappa,
    whose direction turns at the rate v tau, so its rate of change has the component
    v^2 kappa tau. Below the floor the check therefore bounds kappa |tau| <= kappa_floor
    tau_max, the value it has at the floor; above it, it is |tau| <= tau_max unchanged."""
    kappa, tau = np.asarray(kappa, dtype=float), np.asarray(tau, dtype=float)
    return np.minimum(kappa, kappa_floor) * np.abs(tau) / kappa_floor


def bounded(r: Array) -> Array:
    """(1 - r^2) / (1 + r^2): >= 0 exactly where |r| <= 1, and within [-1, 1]. A bound
    written as bounded(value / bound) >= 0 has the feasible set of value <= bound, but a trial
    step through a cusp (a curvature or its rate -> infinity) cannot throw SLSQP's
    linearization far off."""
    r2 = r * r
    return (1.0 - r2) / (1.0 + r2)


def cross3(a: Array, b: Array) -> Array:
    """a x b over the last axis: ``np.cross`` (the same products, the same bits) without its
    axis handling, which dominates on the small grids of the planner."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def _soft_min(k: Array, kf: float) -> tuple[Array, Array]:
    """s(k) = k kf (k + kf) / (k^2 + kf^2) >= min(k, kf) (equal at 0, kf and infinity), and
    s'(k): a smooth, conservative stand-in for min(k, kf)."""
    q = k * k + kf * kf
    return k * kf * (k + kf) / q, kf * kf * (kf * kf + 2 * k * kf - k * k) / q**2


def curvature_torsion_rows(v: Array, a: Array, j: Array, kmax: float, tmax: float, kfloor: float):
    """Constraints at each point, with gradients wrt v = r', a = r'', j = r''':
    (1 - r)/(1 + r) >= 0 with r = kappa^2/kmax^2 (same sign as kmax - kappa), and
    1 -+ s(kappa) tau / (kfloor tmax) >= 0, the smooth conservative form of
    ``effective_torsion`` <= tmax (s of ``_soft_min``; tau = (r' x r'') . r''' / |r' x r''|^2).
    """
    c = cross3(v, a)
    C = np.einsum("mi,mi->m", c, c)
    s2 = np.einsum("mi,mi->m", v, v)
    s6, s8 = s2**3, s2**4
    dC_dv = 2 * cross3(a, c)
    dC_da = 2 * cross3(c, v)
    N = np.einsum("mi,mi->m", c, j)
    dN_dv, dN_da, dN_dj = cross3(a, j), cross3(j, v), c
    k2 = kmax**2
    r = C / (k2 * s6)
    dr_v = (dC_dv / s6[:, None] - 6 * (C / s8)[:, None] * v) / k2
    dr_a = dC_da / (k2 * s6[:, None])
    g_k = (1 - r) / (1 + r)
    dg = (-2 / (1 + r) ** 2)[:, None]
    gk_v, gk_a = dg * dr_v, dg * dr_a
    out = [(g_k, gk_v, gk_a, np.zeros_like(v))]
    Cs = np.maximum(C, 1e-300)  # C = 0 only at the end points, which get no torsion rows
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        tau = N / Cs
        dtau_v = (dN_dv - tau[:, None] * dC_dv) / Cs[:, None]
        dtau_a = (dN_da - tau[:, None] * dC_da) / Cs[:, None]
        dtau_j = dN_dj / Cs[:, None]
        kap = np.sqrt(Cs / s6)
        # d kappa = d(kappa^2) / (2 kappa), kappa^2 = C / |r'|^6
        dk_v = (dC_dv / s6[:, None] - 6 * (C / s8)[:, None] * v) / (2 * kap[:, None])
        dk_a = dC_da / (s6 * 2 * kap)[:, None]
    sk, dsk = _soft_min(kap, kfloor)
    scale = 1.0 / (kfloor * tmax)
    for sgn in (1.0, -1.0):
        g = 1.0 - sgn * scale * sk * tau
        g_v = -sgn * scale * (sk[:, None] * dtau_v + (tau * dsk)[:, None] * dk_v)
        g_a = -sgn * scale * (sk[:, None] * dtau_a + (tau * dsk)[:, None] * dk_a)
        g_j = -sgn * scale * sk[:, None] * dtau_j
        out.append((g, g_v, g_a, g_j))
    return out


def curvature_rate(d1: Array, d2: Array, d3: Array) -> Array:
    """|d(k1, k2)/d ell| from the first three u-derivatives of r (..., 3): the part of
    d^2t/dell^2 normal to t (k1' = t'' . n1, k2' = t'' . n2 in the parallel transport frame)."""
    vn = np.sqrt((d1 * d1).sum(axis=-1))[..., None]
    t = d1 / vn
    ta = (t * d2).sum(axis=-1)[..., None]
    Pv = d2 - ta * t
    dPv = d3 - ((Pv / vn * d2).sum(axis=-1) + (t * d3).sum(axis=-1))[..., None] * t - ta * Pv / vn
    tpp = (dPv / vn**2 - 2.0 * Pv * ta / vn**3) / vn
    tpp = tpp - (tpp * t).sum(axis=-1)[..., None] * t
    return np.sqrt((tpp * tpp).sum(axis=-1))


def sin_gamma(v: Array) -> tuple[Array, Array]:
    s = np.linalg.norm(v, axis=1)
    sg = -v[:, 2] / s
    d = -_EZ[None, :] / s[:, None] + (v[:, 2] / s**3)[:, None] * v
    return sg, d


def smoothness_integrand(v: Array, a: Array) -> tuple[Array, Array, Array]:
    """kappa^2 |r'| = |r' x r''|^2 / |r'|^5 and its gradients."""
    c = cross3(v, a)
    C = np.einsum("mi,mi->m", c, c)
    s2 = np.einsum("mi,mi->m", v, v)
    s5, s7 = s2**2.5, s2**3.5
    f = C / s5
    f_v = 2 * cross3(a, c) / s5[:, None] - 5 * (C / s7)[:, None] * v
    f_a = 2 * cross3(c, v) / s5[:, None]
    return f, f_v, f_a


def control_point_rows(g_v: Array, Mv: Array, g_a=None, Ma=None, g_j=None, Mj=None) -> Array:
    """Jacobian rows (m, (d+1)*3) of pointwise constraints with gradients wrt r', r'', r'''."""
    J = np.einsum("mx,mk->mkx", g_v, Mv)
    if g_a is not None:
        J += np.einsum("mx,mk->mkx", g_a, Ma)
    if g_j is not None:
        J += np.einsum("mx,mk->mkx", g_j, Mj)
    return J.reshape(J.shape[0], -1)


# --------------------------------------------------------------------------------------------

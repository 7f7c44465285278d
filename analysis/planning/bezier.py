"""Bézier curves in Bernstein form: evaluation matrices, exact products and certified bounds.

A curve of degree d is r(u) = sum_k B_k^d(u) P_k, u in [0, 1], with B_k^d(u) = C(d, k) u^k
(1 - u)^(d - k). Its derivatives are Bézier curves of the forward differences of the control
points (the hodographs), so on a fixed grid of u every derivative is a *linear* map of the
control points: ``derivative_matrices`` returns those maps, which is what makes the planner's
constraint Jacobians exact and cheap.

Products of Bernstein polynomials are again in Bernstein form (``bernstein_product``), and a
polynomial lies in the convex hull of its Bernstein coefficients; subdividing (de Casteljau)
tightens that hull. ``curvature_bound`` uses both to give a certified upper bound of the
curvature kappa = |r' x r''| / |r'|^3 over the whole curve, not only on samples.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import comb

Array = NDArray[np.float64]
ControlPoints = np.ndarray | list[np.ndarray]
"""The control points (d+1, 3) of one Bézier curve, or those of each piece of a chain."""


def bernstein_matrix(degree: int, u: ArrayLike) -> Array:
    """B[m, k] = B_k^degree(u_m), shape (len(u), degree + 1)."""
    u = np.atleast_1d(np.asarray(u, dtype=float))
    if degree < 0:
        raise ValueError(f"degree must be >= 0, got {degree}")
    # u^k and (1 - u)^(d - k) as Vandermonde matrices (products, not float powers)
    powers = np.vander(u, degree + 1, increasing=True) * np.vander(1.0 - u, degree + 1)
    return comb(degree, np.arange(degree + 1)) * powers


def difference_matrix(degree: int, order: int) -> Array:
    """D with (D @ P) = control points of the order-th derivative (hodograph) of a degree-d
    curve with control points P (d + 1 rows): d!/(d - order)! times the forward differences."""
    if order > degree:
        return np.zeros((1, degree + 1))
    D = np.eye(degree + 1)
    for j in range(order):
        m = degree - j
        D = m * (D[1:] - D[:-1])
    return D


def derivative_matrices(degree: int, u: ArrayLike, orders: int = 3) -> list[Array]:
    """[M_0, ..., M_orders] with M_j @ P = d^j r / du^j at the points u, each (len(u), d + 1)."""
    out = []
    for j in range(orders + 1):
        D = difference_matrix(degree, j)
        out.append(bernstein_matrix(max(degree - j, 0), u) @ D)
    return out


def evaluate(control_points: ArrayLike, u: ArrayLike, order: int = 0) -> Array:
    """The order-th u-derivative of the curve at u, shape (len(u), dim)."""
    P = np.asarray(control_points, dtype=float)
    return derivative_matrices(P.shape[0] - 1, u, order)[order] @ P


def bernstein_product(a: ArrayLike, b: ArrayLike) -> Array:
    """Bernstein coefficients (degree m + n) of the product of two Bernstein polynomials with
    coefficients a (m + 1, ...) and b (n + 1, ...); trailing axes multiply elementwise."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    m, n = a.shape[0] - 1, b.shape[0] - 1
    out = np.zeros((m + n + 1,) + np.broadcast_shapes(a.shape[1:], b.shape[1:]))
    for i in range(m + 1):
        for j in range(n + 1):
            out[i + j] += comb(m, i) * comb(n, j) / comb(m + n, i + j) * a[i] * b[j]
    return out


def split_half(coeffs: Array) -> tuple[Array, Array]:
    """De Casteljau subdivision at u = 1/2 of Bernstein coefficients (batch, d + 1, ...)."""
    d = coeffs.shape[1] - 1
    left, right = [coeffs[:, 0]], [coeffs[:, -1]]
    c = coeffs
    for _ in range(d):
        c = 0.5 * (c[:, :-1] + c[:, 1:])
        left.append(c[:, 0])
        right.append(c[:, -1])
    return np.stack(left, axis=1), np.stack(right[::-1], axis=1)


def curvature_bound(control_points: ArrayLike, depth: int = 6) -> float:
    """Certified upper bound of kappa = |r' x r''| / |r'|^3 over u in [0, 1].

    r' x r'' and |r'|^2 are polynomials whose Bernstein coefficients follow exactly from the
    hodographs (``bernstein_product``); on each of the 2**depth subintervals (de Casteljau),
    |r' x r''| <= max |coefficient| and |r'|^2 >= min coefficient (convex hull property).
    Returns inf when the bound on |r'|^2 is not positive somewhere (a possible cusp).
    """
    P = np.asarray(control_points, dtype=float)
    d = P.shape[0] - 1
    if d < 2:
        return 0.0
    h1 = difference_matrix(d, 1) @ P  # degree d - 1
    h2 = difference_matrix(d, 2) @ P  # degree d - 2
    # Cross product componentwise: (a x b)_x = a_y b_z - a_z b_y, etc.
    cross = np.stack(
        [
            bernstein_product(h1[:, 1], h2[:, 2]) - bernstein_product(h1[:, 2], h2[:, 1]),
            bernstein_product(h1[:, 2], h2[:, 0]) - bernstein_product(h1[:, 0], h2[:, 2]),
            bernstein_product(h1[:, 0], h2[:, 1]) - bernstein_product(h1[:, 1], h2[:, 0]),
        ],
        axis=-1,
    )
    speed2 = bernstein_product(h1, h1).sum(axis=-1)
    cross_b, speed_b = cross[None], speed2[None]
    for _ in range(depth):
        l1, r1 = split_half(cross_b)
        l2, r2 = split_half(speed_b)
        cross_b, speed_b = np.concatenate([l1, r1]), np.concatenate([l2, r2])
    num = np.linalg.norm(cross_b, axis=-1).max(axis=1)
    den = speed_b.min(axis=1)
    if np.any(den <= 0.0):
        return float("inf")
    return float(np.max(num / den**1.5))


def curvature(control_points: ArrayLike, u: ArrayLike) -> Array:
    """Curvature |r' x r''| / |r'|^3 at the points u (for tests and plots)."""
    P = np.asarray(control_points, dtype=float)
    M = derivative_matrices(P.shape[0] - 1, u, 2)
    v, a = M[1] @ P, M[2] @ P
    return np.linalg.norm(np.cross(v, a), axis=1) / np.linalg.norm(v, axis=1) ** 3


def torsion(control_points: ArrayLike, u: ArrayLike) -> tuple[Array, Array]:
    """Curvature and signed Frenet torsion tau = (r' x r'') . r''' / |r' x r''|^2 at the
    points u (the sign of analysis.paths, positive for a right-handed helix; thesis-errata E7).

    tau is reported as 0 where |r' x r''| <= 1e-9 |r'| (|r''| + |r'''|): there r' x r'' is at
    the level of its rounding error (e.g. at an end point with zero curvature), so neither its
    direction nor tau is computable; the curvature returned there is ~0."""
    P = np.asarray(control_points, dtype=float)
    M = derivative_matrices(P.shape[0] - 1, u, 3)
    v, a, j = M[1] @ P, M[2] @ P, M[3] @ P
    c = np.cross(v, a)
    C = np.einsum("mi,mi->m", c, c)
    sv = np.linalg.norm(v, axis=1)
    kappa = np.sqrt(C) / sv**3
    N = np.einsum("mi,mi->m", c, j)
    noise = 1e-9 * sv * (np.linalg.norm(a, axis=1) + np.linalg.norm(j, axis=1))
    ok = np.sqrt(C) > noise
    return kappa, np.where(ok, N / np.where(ok, C, 1.0), 0.0)

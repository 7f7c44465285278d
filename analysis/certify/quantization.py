"""Coordination with quantized information (Chapter 5, Appendix C.7, C.8, C.10).

The quantizer is uniform with step ``Delta`` (s): q_Delta(phi) = sgn(phi) Delta floor(|phi|/Delta
+ 1/2). The partially quantized law (5.1) uses each vehicle's own xi_i and its neighbours'
quantized states; the fully quantized law (5.9) uses quantized states only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from analysis.certify.arguments import fleet, positive
from analysis.certify.conditions import Condition, check
from analysis.certify.coordination import follower_selector

Law = Literal["partial", "full"]


def quantizer(phi: ArrayLike, Delta: float) -> NDArray[np.float64]:
    """q_Delta(phi) = sgn(phi) Delta floor(|phi|/Delta + 1/2) (Chapter 5, below (5.1)).

    Rounds to the nearest multiple of Delta, halves away from zero; elementwise on arrays.
    """
    Delta = positive("Delta", Delta)
    phi = np.asarray(phi, dtype=float)
    return np.sign(phi) * Delta * np.floor(np.abs(phi) / Delta + 0.5)


def quantizer_bounds(n: int, n_leaders: int, k_P: float) -> tuple[float, float]:
    """Largest admissible quantizer steps (s): (Delta of (5.5), Delta of (5.12)); strict bounds.

    (5.5), Lemma 5, partially quantized law: Delta < 2 n_l / ((3n - 2n_l)(n-1)) / k_P.
    (5.12), Lemma 6, fully quantized law:    Delta < 1 / (2 (n - n_l)) / k_P (inf if n_l = n).
    """
    n, n_leaders = fleet(n, n_leaders)
    k_P = positive("k_P", k_P)
    partial = 2.0 * n_leaders / ((3 * n - 2 * n_leaders) * (n - 1)) / k_P
    full = math.inf if n_leaders == n else 1.0 / (2.0 * (n - n_leaders)) / k_P
    return partial, full


def quantizer_conditions(n: int, n_leaders: int, k_P: float, Delta: float) -> list[Condition]:
    """The conditions (5.5) and (5.12) on the quantizer step Delta, as Condition records."""
    partial, full = quantizer_bounds(n, n_leaders, k_P)
    Delta = positive("Delta", Delta)
    return [
        check(
            "quantizer_partial",
            "no Krasovskii equilibria of the partially quantized law (Lemma 5)",
            "(5.5)",
            Delta,
            "<",
            partial,
        ),
        check(
            "quantizer_full",
            "zeta = 0 the only equilibrium of the fully quantized law (Lemma 6)",
            "(5.12)",
            Delta,
            "<",
            full,
        ),
    ]


# --- closed loops (5.2) and (5.10) on a static graph ------------------------------------------


def _laplacian(L: ArrayLike) -> NDArray[np.float64]:
    L = np.asarray(L, dtype=float)
    if L.ndim != 2 or L.shape[0] != L.shape[1] or L.shape[0] < 2:
        raise ValueError(f"L has shape {L.shape}, but a static (n, n) Laplacian with n >= 2")
    off = L - np.diag(np.diag(L))
    if not (np.allclose(L, L.T) and np.allclose(L.sum(axis=1), 0.0) and np.all(off <= 1e-12)):
        raise ValueError("L must be an undirected Laplacian: symmetric, zero row sums, A >= 0")
    return L


def quantized_closed_loop(
    L: ArrayLike, n_leaders: int, k_P: float, k_I: float, law: Law = "partial"
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """(A, B_q, b) with x = [xi; chi_I] and dx/dt = A x + B_q q(xi) + b on a static graph.

    law "partial", Eq. (5.2): xi' = -k_P (D xi - Adj q) + [1; chi], chi' = -k_I C^T (D xi - Adj q).
    law "full", Eq. (5.10): xi' = -k_P L q + [1; chi], chi' = -k_I C^T L q.
    """
    L = _laplacian(L)
    n = L.shape[0]
    n, n_leaders = fleet(n, n_leaders)
    k_P, k_I = positive("k_P", k_P), positive("k_I", k_I)
    C = follower_selector(n, n_leaders)
    m = n - n_leaders
    D = np.diag(np.diag(L))
    Adj = D - L
    A = np.zeros((n + m, n + m))
    A[:n, n:] = C
    if law == "partial":
        A[:n, :n] = -k_P * D
        A[n:, :n] = -k_I * C.T @ D
        Bq = np.vstack([k_P * Adj, k_I * C.T @ Adj])
    elif law == "full":
        Bq = np.vstack([-k_P * L, -k_I * C.T @ L])
    else:
        raise ValueError(f"law = {law!r}, but 'partial' (5.1) or 'full' (5.9) was expected")
    b = np.zeros(n + m)
    b[:n_leaders] = 1.0
    return A, Bq, b


@dataclass(frozen=True)
class QuantizedTrajectory:
    """A solution of (5.2) or (5.10): times t (K,), xi (K, n), chi_I (K, n - n_l)."""

    t: NDArray[np.float64]
    xi: NDArray[np.float64]
    chi: NDArray[np.float64]
    n_jumps: int  # quantization jumps located on the way


def _flow(A: NDArray[np.float64], h: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    # exp(A h) and int_0^h exp(A s) ds from one exponential of [[A, I], [0, 0]] h
    N = A.shape[0]
    M = np.zeros((2 * N, 2 * N))
    M[:N, :N] = A
    M[:N, N:] = np.eye(N)
    E = scipy.linalg.expm(M * h)
    return E[:N, :N], E[:N, N:]


def _taylor(
    A: NDArray[np.float64], u: NDArray[np.float64], x: NDArray[np.float64], h: float
) -> NDArray[np.float64] | None:
    # Taylor coefficients c_k of x(s) = sum_k c_k s^k for dx/dt = A x + u (u constant), accurate
    # to rounding on [0, h]; None when the series converges too slowly there (|A| h large)
    scale = 1.0 + float(np.max(np.abs(x)))
    coeffs, v = [x], A @ x + u
    for k in range(1, 40):
        v_k = v / math.factorial(k)
        coeffs.append(v_k)
        if float(np.max(np.abs(v_k))) * h**k <= 1e-17 * scale:
            return np.array(coeffs)
        v = A @ v
    return None


def _flow_point(
    A: NDArray[np.float64], u: NDArray[np.float64], x: NDArray[np.float64], s: float
) -> NDArray[np.float64]:
    # x(s) for dx/dt = A x + u with u constant
    c = _taylor(A, u, x, s)
    if c is not None:
        return np.asarray(np.polynomial.polynomial.polyval(s, c), dtype=np.float64)
    N = A.shape[0]
    M = np.zeros((N + 1, N + 1))
    M[:N, :N] = A
    M[:N, N] = u
    E = scipy.linalg.expm(M * s)
    return E[:N, :N] @ x + E[:N, N]


def _crossing_time(
    A: NDArray[np.float64],
    u: NDArray[np.float64],
    x: NDArray[np.float64],
    j: int,
    theta: float,
    direction: float,
    h: float,
) -> float:
    # first s in (0, h] with x_j(s) = theta, where g(s) = direction (x_j(s) - theta) goes from
    # < 0 at s = 0 to >= 0 at s = h: Newton steps kept inside a shrinking bracket
    c = _taylor(A, u, x, h)
    if c is not None:
        cj = c[:, j]
        dcj = cj[1:] * np.arange(1, len(cj))

        def xj(s: float) -> float:
            return float(np.polynomial.polynomial.polyval(s, cj))

        def xj_dot(s: float) -> float:
            return float(np.polynomial.polynomial.polyval(s, dcj))
    else:

        def xj(s: float) -> float:
            return float(_flow_point(A, u, x, s)[j])

        def xj_dot(s: float) -> float:
            return float(A[j] @ _flow_point(A, u, x, s) + u[j])

    lo, hi = 0.0, h
    g_lo = direction * (x[j] - theta)
    g_hi = direction * (xj(h) - theta)
    s = h * min(max(-g_lo / (g_hi - g_lo), 0.0), 1.0) if g_hi > g_lo else 0.5 * h
    for _ in range(100):
        g = direction * (xj(s) - theta)
        if g < 0.0:
            lo = s
        else:
            hi = s
        if hi - lo <= 1e-12 * h or abs(g) <= 1e-13 * max(1.0, abs(theta)):
            break
        gdot = direction * xj_dot(s)
        s_new = s - g / gdot if gdot != 0.0 else 0.5 * (lo + hi)
        s = s_new if lo < s_new < hi else 0.5 * (lo + hi)
    return s


def simulate_quantized_coordination(
    L: ArrayLike,
    n_leaders: int,
    k_P: float,
    k_I: float,
    Delta: float,
    xi0: ArrayLike,
    chi0: ArrayLike,
    t_final: float,
    law: Law = "partial",
    dt: float | None = None,
    max_jumps: int = 100_000,
) -> QuantizedTrajectory:
    """Integrate (5.2) or (5.10) on a static graph, exactly between quantization jumps.

    Between jumps q(xi) is constant and the loop is linear, so each step of length dt is the
    exact flow exp(A s) x + int exp(A s) ds (B_q q + b). A step in which q(xi) changes is cut at
    the first jump (the root of xi_i(s) = level boundary, by safeguarded Newton to 1e-12 dt), and
    the integration resumes from there with the level being entered. Jumps that undo themselves
    within one step are not seen: choose dt small against the time between jumps (default: 0.05
    over the fastest rate of the loop, at most 0.1 s).
    """
    A, Bq, b = quantized_closed_loop(L, n_leaders, k_P, k_I, law)
    Delta, t_final = positive("Delta", Delta), positive("t_final", t_final)
    n = Bq.shape[1]
    xi0, chi0 = np.asarray(xi0, dtype=float), np.asarray(chi0, dtype=float)
    if xi0.shape != (n,) or chi0.shape != (A.shape[0] - n,):
        raise ValueError(
            f"xi0 has shape {xi0.shape} and chi0 {chi0.shape}, expected ({n},) and "
            f"({A.shape[0] - n},)"
        )
    if dt is None:
        deg = float(np.max(np.diag(np.asarray(L, dtype=float))))
        dt = min(0.1, 0.05 / (k_P * deg + math.sqrt(k_I * deg)))
    dt = positive("dt", dt)
    steps = max(1, math.ceil(t_final / dt))
    dt = t_final / steps
    Phi, Gam = _flow(A, dt)
    x = np.concatenate([xi0, chi0])
    out_t, out_x = [0.0], [x.copy()]
    t, jumps, k = 0.0, 0, 0
    q = quantizer(x[:n], Delta)
    while k < steps:
        t_next = (k + 1) * dt
        h = t_next - t
        if abs(h - dt) < 1e-12 * dt:
            x_new = Phi @ x + Gam @ (Bq @ q + b)
        else:
            x_new = _flow_point(A, Bq @ q + b, x, h)
        q_new = quantizer(x_new[:n], Delta)
        if np.array_equal(q_new, q):
            x, t, k = x_new, t_next, k + 1
            out_t.append(t)
            out_x.append(x.copy())
            continue
        u = Bq @ q + b
        changed = np.flatnonzero(q_new != q)
        direction = np.sign(q_new[changed] - q[changed])
        times = np.array(
            [
                _crossing_time(A, u, x, int(j), q[j] + 0.5 * Delta * sj, sj, h)
                for j, sj in zip(changed, direction, strict=True)
            ]
        )
        s_cross = float(times.min())
        x = _flow_point(A, u, x, s_cross)
        t += s_cross
        first = times <= s_cross + 1e-12 * dt  # all components on a boundary now
        q = q.copy()
        q[changed[first]] += Delta * direction[first]  # the levels being entered
        jumps += 1
        if jumps > max_jumps:
            raise RuntimeError(
                f"more than max_jumps = {max_jumps} quantization jumps by t = {t:.6g} s "
                "(a sliding or Zeno solution); raise max_jumps or shorten t_final"
            )
        if t >= t_next - 1e-12 * dt:
            k += 1
            out_t.append(t)
            out_x.append(x.copy())
    X = np.array(out_x)
    return QuantizedTrajectory(np.array(out_t), X[:, :n], X[:, n:], jumps)


# --- zero-speed equilibria (Corollary 1, Proposition 1) ---------------------------------------


@dataclass(frozen=True)
class ZeroSpeedEquilibrium:
    """Condition (5.6) on a static connected graph and, when it holds, the equilibrium (5.7).

    ``value``/``threshold``: ``|D^-1 [1; 0]|_inf / k_P`` and Delta/2; (5.6) holds if
    value < threshold.
    ``xi``/``chi``: the equilibrium (5.7) for quantization level ``level`` (None if (5.6) fails).
    ``residual``: ``max |right side of (5.2)|`` at the equilibrium (0 up to rounding).
    ``max_real_eig``: largest real part of the eigenvalues of A_eta (proof of Proposition 1),
    None without k_I.
    ``initial_distance``/``final_distance``: ``|x - x_eq|`` at the start and at the end of a
    simulation of (5.2) from a nearby point, and ``attracted`` whether it came back (final
    distance below 1e-3 of the initial one); None when no simulation was asked for (k_I None).
    """

    holds: bool
    value: float
    threshold: float
    level: int
    xi: NDArray[np.float64] | None
    chi: NDArray[np.float64] | None
    residual: float | None
    max_real_eig: float | None
    initial_distance: float | None = None
    final_distance: float | None = None
    attracted: bool | None = None


def zero_speed_equilibria(
    L: ArrayLike,
    n_leaders: int,
    k_P: float,
    Delta: float,
    k_I: float | None = None,
    level: int = 0,
    perturbation: float = 0.1,
) -> ZeroSpeedEquilibrium:
    """Whether (5.6) holds for the static connected graph L and, if so, the equilibrium (5.7).

    (5.6): ``|(1/k_P) D^-1 [1_{n_l}; 0]|_inf < Delta/2``, i.e. ``1/(k_P min_{leaders} d_i) <
    Delta/2``.
    (5.7): xi = level Delta 1 + (1/k_P) D^-1 [1_{n_l}; 0], chi_I = 0 (all vehicles at rest).
    With k_I given, Proposition 1 is checked by simulating (5.2) from a point displaced by
    ``perturbation`` times the distance of the equilibrium to the edge of its quantization cell.
    """
    L = _laplacian(L)
    n = L.shape[0]
    n, n_leaders = fleet(n, n_leaders)
    k_P, Delta = positive("k_P", k_P), positive("Delta", Delta)
    if np.linalg.eigvalsh(L)[1] <= 1e-9 * max(1.0, float(np.max(np.diag(L)))):
        raise ValueError("L is not connected; Corollary 1 needs a static connected graph")
    deg = np.diag(L).copy()
    offset = np.zeros(n)
    offset[:n_leaders] = 1.0 / (k_P * deg[:n_leaders])
    value, threshold = float(np.max(np.abs(offset))), 0.5 * Delta
    holds = value < threshold
    m = n - n_leaders
    max_real = None
    if k_I is not None:  # eigenvalues of A_eta = [[-k_P D, C], [-k_I C^T D, 0]] (C.8)
        A, _, _ = quantized_closed_loop(L, n_leaders, k_P, k_I, "partial")
        max_real = float(np.max(np.linalg.eigvals(A).real))
    if not holds:
        return ZeroSpeedEquilibrium(False, value, threshold, level, None, None, None, max_real)
    xi = level * Delta * np.ones(n) + offset
    chi = np.zeros(m)
    A, Bq, b = quantized_closed_loop(L, n_leaders, k_P, 1.0 if k_I is None else k_I, "partial")
    x_eq = np.concatenate([xi, chi])
    residual = float(np.max(np.abs(A @ x_eq + Bq @ quantizer(xi, Delta) + b)))
    if k_I is None:
        return ZeroSpeedEquilibrium(True, value, threshold, level, xi, chi, residual, max_real)
    assert max_real is not None  # computed with k_I
    margin = threshold - value  # distance of the leaders to the edge of their cell
    eps = positive("perturbation", perturbation) * margin
    signs = np.where(np.arange(n + m) % 2 == 0, 1.0, -1.0)
    dx = eps * signs
    dx[n:] *= k_P * float(np.min(deg))  # chi perturbation with a comparable effect on xi
    x0 = x_eq + dx
    if max_real >= 0.0:
        raise ValueError(f"A_eta has an eigenvalue with real part {max_real} >= 0 (k_I = {k_I})")
    t_final = 12.0 / -max_real
    traj = simulate_quantized_coordination(
        L, n_leaders, k_P, k_I, Delta, x0[:n], x0[n:], t_final, law="partial"
    )
    x_end = np.concatenate([traj.xi[-1], traj.chi[-1]])
    d0, d1 = float(np.linalg.norm(dx)), float(np.linalg.norm(x_end - x_eq))
    return ZeroSpeedEquilibrium(
        True, value, threshold, level, xi, chi, residual, max_real, d0, d1, d1 < 1e-3 * d0
    )

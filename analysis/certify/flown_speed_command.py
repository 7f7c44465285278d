"""The e'_v -> u_coord - 1 gain of the periodic schedule flown: a sharp kappa_1 kappa_zeta1 (4.23).

The proof of Theorem 2 (Appendix C.6) bounds the coordination input by |u_coord,i - 1| <=
kappa_1 |zeta| and |zeta| <= kappa_zeta1 sup|e_v| (4.13). Both steps are norm bounds. For one
periodic schedule, u_coord - 1 = M(t) zeta with M = [-k_P L(t) Q^T, C] ((4.4), (4.6)) is an
output of the periodic linear system (4.12), and with zeta(0) = 0

    u_coord,i(theta) - 1 = int_{-inf}^{theta} M_i(theta) Phi(theta, s) B_zeta e'_v(s) ds,

so |u_coord,i - 1| <= g_i sup|e'_v| with g_i = sup_theta int ||M_i(theta) Phi(theta, s) B_zeta||
ds. ``speed_command_gain`` bounds g = max_i g_i from above in the manner of
``flown_schedule.speed_error_gain`` (per-phase route): sub-steps of at most ``max_step``, the
within-step variation bounded by the logarithmic norm, every period summed to
||Phi_theta^K|| <= ``tail`` and the rest closed geometrically by the state sums.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg as sla
from numpy.typing import ArrayLike

from analysis.certify.coordination import coordination_error_matrix, projection_or_default


def _log_norm_plus(A: np.ndarray) -> np.ndarray:
    return np.maximum(np.linalg.eigvalsh(0.5 * (A + np.swapaxes(A, -1, -2)))[..., -1], 0.0)


def output_matrix(L: np.ndarray, k_P: float, n_leaders: int) -> np.ndarray:
    """M = [-k_P L Q^T, C] of u_coord - 1 = M zeta, for Laplacians (m, n, n); (m, n, N)."""
    n = L.shape[-1]
    Q = projection_or_default(n, None)
    m = n - n_leaders
    M = np.zeros(L.shape[:-2] + (n, n - 1 + m))
    M[..., : n - 1] = -k_P * L @ Q.T
    M[..., n_leaders:, n - 1 :] += np.eye(m)
    return M


def speed_command_gain(
    L: ArrayLike,
    dt: ArrayLike,
    n_leaders: int,
    k_P: float,
    k_I: float,
    state_gain: float,
    max_step: float = 0.01,
    tail: float = 1e-4,
    max_periods: int = 20_000,
) -> float:
    """Upper bound on sup_t max_i |u_coord,i(t) - 1| / sup_t |e'_v(t)| for (4.12), zeta(0) = 0.

    Laplacians ``L`` (m, n, n) ordered leaders first, held for ``dt`` (m,) and repeated;
    ``state_gain`` bounds sup|zeta| / sup|e'_v| (``SpeedErrorGain.gain``). Returns inf when
    ||Phi_theta^K|| does not reach ``tail`` within ``max_periods`` periods. Per phase theta_j
    (the sub-step starts) and vehicle i, over the sub-steps [s-, s+] going back:
    h ||M_i Phi(theta, s+) B|| + h^2 e^(mu+ h) ||A B|| ||M_i Phi(theta, s+)|| (Phi(theta, s) =
    Phi(theta, s+) e^(A (s+ - s))); the periods from K on add at most q/(1-q) ||M_i||
    state_gain (q = ||Phi_theta^K||); phases inside a sub-step add h e^(mu+ h) ||M_i|| (||A||
    state_gain + 1); at a switching instant both graphs' M are taken.
    """
    L, dt = np.asarray(L, dtype=float), np.asarray(dt, dtype=float)
    n = L.shape[-1]
    A = coordination_error_matrix(L, k_P, k_I, n_leaders)
    M_dwell = output_matrix(L, k_P, n_leaders)
    N = A.shape[-1]
    steps = np.maximum(1, np.ceil(dt / max_step).astype(int))
    h_dwell = dt / steps
    E_dwell = sla.expm(A * h_dwell[:, None, None])
    mu = _log_norm_plus(A)
    norm_A = np.linalg.norm(A, 2, axis=(1, 2))
    norm_AB = np.linalg.norm(A[:, :, : n - 1], 2, axis=(1, 2))
    dwell = np.repeat(np.arange(L.shape[0]), steps)
    G = dwell.size
    E, h = E_dwell[dwell], h_dwell[dwell]
    rem = h * h * np.exp(mu[dwell] * h) * norm_AB[dwell]
    idx = np.arange(G)
    order = (idx[:, None] - 1 - idx[None, :]) % G  # sub-steps going back from theta_j
    X = np.empty((G, G, N, N))  # X[j, r] = Phi(theta_j, later end of sub-step order[j, r])
    cur = np.broadcast_to(np.eye(N), (G, N, N)).copy()
    for r in range(G):
        X[:, r] = cur
        cur = cur @ E[order[:, r]]
    Phi = cur  # the monodromy matrix from each phase
    hs, rs = h[order][:, :, None], rem[order][:, :, None]
    # the rows of M at theta_j: of the dwell starting there and of the one ending there
    Z = np.concatenate([M_dwell[dwell], M_dwell[dwell[(idx - 1) % G]]], axis=1)  # (G, 2n, N)
    norm_M = np.linalg.norm(Z, axis=-1)
    out = np.zeros((G, 2 * n))
    Pk = np.broadcast_to(np.eye(N), (G, N, N)).copy()
    for _ in range(max_periods):
        q = np.linalg.norm(Pk, 2, axis=(1, 2))
        if np.all(q <= tail):
            break
        ZX = Z[:, None] @ X  # M_i Phi_theta^k Phi(theta_j, s+): (G, G, 2n, N)
        out += np.sum(hs * np.linalg.norm(ZX[..., : n - 1], axis=-1), axis=1)
        out += np.sum(rs * np.linalg.norm(ZX, axis=-1), axis=1)
        Z = Z @ Phi
        Pk = Phi @ Pk
    else:
        return math.inf
    closure = (q / (1.0 - q))[:, None] * norm_M * state_gain
    cover = (
        (h * np.exp(mu[dwell] * h))[:, None] * norm_M * (norm_A[dwell][:, None] * state_gain + 1.0)
    )
    return float(np.max(out + closure + cover))

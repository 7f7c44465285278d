"""Time-critical coordination of one vehicle: the speed command (4.2), the anti-windup filter of
Section 4.3, the consensus terms of (4.4), (5.1) and (5.9), the Chapter 6 estimators and link
weights, and the norm of the coordination error state zeta (4.6), compiled (numba) for the
100 Hz loop; the PI consensus (4.4) over the fleet is
``analysis.engines.controller.control_tick``'s."""

from __future__ import annotations

import math

from analysis.kernels import kernel

W1T_MIN = 0.1
"""Lower saturation of w1 . t in (4.2) (Sec. 4.3: "saturated below a certain (small) positive
value"); 0.1 keeps v_c finite for heading errors up to about 84 deg, beyond which the speed
saturation [v_min, v_max] governs anyway."""


@kernel(inline="always")
def speed_command(
    u_coord: float, v_d: float, x_F: float, w1_t: float, k_ell: float, w1t_min: float
) -> float:
    """v_c = (u_coord v_d(xi) - k_ell p_F . t) / max(w1 . t, w1t_min), Eq. (4.2) and Sec. 4.3;
    x_F = p_F . t is the along-track error."""
    return (u_coord * v_d - k_ell * x_F) / max(w1_t, w1t_min)


@kernel(inline="always")
def anti_windup_step(z: float, error: float, bandwidth: float, dt: float) -> float:
    """One step of G_aw(s) = a / (s + a) driven by sat(v_c) - v_c held over dt (Sec. 4.3).

    Exact for a held input: z+ = e^(-a dt) z + (1 - e^(-a dt)) error; the integral state
    receives k_aw z (the Sec. 4.4 choice G_aw = 1/(s + 1) is a = 1).
    """
    phi = math.exp(-bandwidth * dt)
    return phi * z + (1.0 - phi) * error


QUANTIZERS = {"none": 0, "partial": 1, "full": 2}
"""Coordination laws with quantized information: none (4.4), partially quantized (5.1), fully
quantized (5.9)."""


@kernel(inline="always")
def quantize(phi: float, Delta: float) -> float:
    """q_Delta(phi) = sgn(phi) Delta floor(|phi| / Delta + 1/2), the uniform quantizer of Ch. 5."""
    q = Delta * math.floor(abs(phi) / Delta + 0.5)
    return q if phi >= 0.0 else -q


@kernel(inline="always")
def consensus_term(L_row, xi, i: int, quantizer: int, Delta: float) -> float:
    """The disagreement of vehicle i that the PI law (4.4) feeds back, for the Laplacian row
    L_row = L(t)[i] (degree d_i = L_ii, adjacency a_ij = -L_ij):

    - (4.4): sum_j L_ij xi_j = sum_{j in N_i} (xi_i - xi_j);
    - (5.1), partially quantized: d_i xi_i - sum_j a_ij q(xi_j) (own state exact);
    - (5.9), fully quantized: sum_j L_ij q(xi_j).
    """
    e = 0.0
    for j in range(xi.shape[0]):
        if quantizer == 0 or (quantizer == 1 and j == i):
            e += L_row[j] * xi[j]
        else:
            e += L_row[j] * quantize(xi[j], Delta)
    return e


ESTIMATORS = {"none": 0, "hybrid": 1, "edge": 2}
"""Chapter 6 laws: none (the basic PI law), estimators with hybrid link weights, estimators with
edge snapping (Sec. 6.1.2)."""


@kernel(inline="always")
def two_well_slope(sigma: float) -> float:
    """dU/dsigma of U(sigma) = 0.01 (sigma - 1)^2 (15 sigma^2 + 2 sigma + 1) (Sec. 6.2)."""
    s1 = sigma - 1.0
    return 0.01 * (2.0 * s1 * (15.0 * sigma * sigma + 2.0 * sigma + 1.0)
                   + s1 * s1 * (30.0 * sigma + 2.0))  # fmt: skip


@kernel(inline="always")
def estimator_step(xi_i, xi_j, a_ij, mu_ij, state, p, mode: int, dt: float) -> tuple[float, float]:
    """One tick of vehicle i's estimator of vehicle j (6.1a)/(6.1b) and its link weight; returns
    (alpha_ij (xi_i - xi_hat_j^i), alpha_ij): the estimator's term in the modified law of Sec.
    6.1.2 and the link weight.

    ``state`` = [xi_hat, chi_hat, sigma, sigma_dot] is advanced in place by forward Euler;
    ``p`` = [k_P_hat, k_I_hat, l_P_hat, l_I_hat, mu_min, mu_max, d_sigma]; ``mu_ij`` is the
    link quality (1/T_mu) int a_ij over the last T_mu. Hybrid: alpha = 1 for mu_min <= mu <=
    mu_max, else 0. Edge snapping: alpha = sigma^2, sigma'' + d_sigma sigma' + U'(sigma) = g
    with g = 4 (mu_max - mu)(mu - mu_min) |xi_hat - xi_i| (Sec. 6.2).
    """
    xh, chih, sg, sgd = state[0], state[1], state[2], state[3]
    kP, kI, lP, lI, mu_min, mu_max, d_sigma = p[0], p[1], p[2], p[3], p[4], p[5], p[6]
    if mode == 1:
        alpha = 1.0 if mu_min <= mu_ij <= mu_max else 0.0
    else:
        alpha = sg * sg
        g = 4.0 * (mu_max - mu_ij) * (mu_ij - mu_min) * abs(xh - xi_i)
        state[2] = sg + dt * sgd
        state[3] = sgd + dt * (g - d_sigma * sgd - two_well_slope(sg))
    state[0] = xh + dt * (-kP * (xh - xi_i) - a_ij * lP * (xh - xi_j) + chih)  # (6.1a)
    state[1] = chih + dt * (-kI * (xh - xi_i) - a_ij * lI * (xh - xi_j))  # (6.1b)
    return alpha * (xi_i - xh), alpha


@kernel(inline="always")
def estimator_terms(L_row, xi, i: int, est, links, link_sum, alpha, k: int, p, mode: int,
                    dt: float) -> float:  # fmt: skip
    """Vehicle i's sum over S_i of alpha_ij (xi_i - xi_hat_j^i) in the modified law of Sec.
    6.1.2, advancing its estimators one tick (:func:`estimator_step`, S_i = all j != i).

    ``L_row`` = L(t)[i] (a_ij = -L_ij); ``est`` (n, 4), ``links`` (n, W) the record of a_ij
    over the last T_mu = W dt as a ring written at position ``k``, ``link_sum`` (n,) its sums
    (mu_ij = link_sum / W), ``alpha`` (n,) the link weights; all of vehicle i, in place.
    """
    W = links.shape[1]
    ext = 0.0
    for j in range(xi.shape[0]):
        if j == i:
            continue
        a_ij = -L_row[j]
        link_sum[j] += a_ij - links[j, k]
        links[j, k] = a_ij
        term, alpha[j] = estimator_step(xi[i], xi[j], a_ij, link_sum[j] / W, est[j], p, mode, dt)
        ext += term
    return ext


@kernel(inline="always")
def coordination_error_norm(xi, chi_I, leader) -> float:
    """||zeta|| of (4.6): zeta_1 = Q xi, zeta_2 = chi_I - 1 over the followers. For any Q with
    Q 1 = 0 and Q Q^T = I, |Q xi| = |xi - mean(xi) 1|, so no Q is needed; xi in s, chi_I in 1.
    """
    n = xi.shape[0]
    mean = 0.0
    for i in range(n):
        mean += xi[i] / n
    z2 = 0.0
    for i in range(n):
        z2 += (xi[i] - mean) ** 2 + (0.0 if leader[i] else (chi_I[i] - 1.0) ** 2)
    return math.sqrt(z2)

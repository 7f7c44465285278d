"""Closed-form certificates of the coordination loop (Section 4.1-4.2, Appendix C.3-C.6).

Notation follows the thesis: ``n`` vehicles, the first ``n_leaders`` of which are leaders,
gains ``k_P``, ``k_I``, PE parameters ``mu`` and ``T`` (2.14), ``rho_k >= 2`` (4.9),
``theta_lambda`` (Lemma 4). The coordination error zeta = [Q xi; chi_I - 1] of (4.6) uses any
Q with Q 1 = 0, Q Q^T = I; every number here is independent of that choice.

Erratum used throughout (docs/thesis-errata.md, E1): the lower-right block of P_cd in the proof
of Lemma 3 is (k_P^3/k_I^3)(C^T Q^T Q C)^(-1). The thesis prints k_P^3/k_I^2 in (C.17), (C.19)
and (C.25), but only k_I^3 makes the off-diagonal block of dV_cd/dt equal (P_cd0 - k_P/k_I I) Q C
and the lower-right block equal -2 k_P^2/k_I^2 I, as (C.19) requires; (C.20) uses k_I^3. In
(C.15), "k_L" means k_I.

A flown k_I is read through (4.17): it corresponds to the rho_k' of ``effective_rho_k``, and the
constants of Lemmas 3-4 are those at rho_k' (which must be >= 2). With n_l = n there are no
integral states: (4.7) is the proportional-only system (C.13), whose rate is lambda_bar_cd^p.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from analysis.certify.arguments import (
    check_rho_k,
    design_c,
    finite,
    fleet,
    nonneg,
    positive,
    unit_open,
)
from analysis.network import projection_or_default

# --- rates and gains (Lemma 3, Remark 10, Theorem 1) ------------------------------------------


def coordination_rate_nominal(k_P: float, n: int, mu: float, T: float) -> float:
    """lambda_bar_cd^p = k_P n mu / (1 + k_P n T)^2 (Remark 10, Appendix C.3), in 1/s.

    The guaranteed rate of the proportional-only law, i.e. of (C.13).
    """
    k_P, mu, T = positive("k_P", k_P), positive("mu", mu), positive("T", T)
    n, _ = fleet(n, 1)
    return k_P * n * mu / (1.0 + k_P * n * T) ** 2


def coordination_rate(
    k_P: float, n: int, n_leaders: int, mu: float, T: float, rho_k: float = 2.0
) -> float:
    """Guaranteed rate lambda_bar_cd of Eq. (4.9) (Lemma 3), in 1/s.

    lambda_bar_cd = k_P n mu / (1 + k_P n T)^2 (1 + rho_k n / n_leaders)^(-1), valid for the k_I
    of (4.17)/(C.18) (see ``prescribed_k_I``; for a given k_I, ``effective_rho_k``). With
    n_leaders = n there are no integral states and (4.7) is the proportional-only system (C.13):
    the rate is lambda_bar_cd^p of Remark 10 (Appendix C.3), whatever rho_k (docs/thesis-errata.md,
    R2; (4.9) would be valid but conservative by 1 + rho_k).
    """
    n, n_leaders = fleet(n, n_leaders)
    rho_k = check_rho_k(rho_k)
    lam_p = coordination_rate_nominal(k_P, n, mu, T)
    return lam_p if n_leaders == n else lam_p / (1.0 + rho_k * n / n_leaders)


def _followers(n: int, n_leaders: int) -> tuple[int, int]:
    n, n_leaders = fleet(n, n_leaders)
    if n_leaders == n:
        raise ValueError(
            f"n_leaders = n = {n}: every vehicle is a leader, there are no integral states and k_I"
            " does not enter (4.4)-(4.8), so (4.17) does not apply"
        )
    return n, n_leaders


def prescribed_k_I(
    k_P: float, n: int, n_leaders: int, mu: float, T: float, rho_k: float = 2.0
) -> float:
    """Integral gain of Eq. (4.17) / (C.18): k_I = k_P lambda_bar_cd rho_k n / n_leaders.

    Equivalently k_I/k_P = k_P n mu/(1+k_P n T)^2 (rho_k n/n_l)/(1 + rho_k n/n_l). Needs
    n_leaders < n (followers with integral states).
    """
    n, n_leaders = _followers(n, n_leaders)
    lam = coordination_rate(k_P, n, n_leaders, mu, T, rho_k)
    return float(k_P) * lam * check_rho_k(rho_k) * n / n_leaders


def effective_rho_k(k_P: float, k_I: float, n: int, n_leaders: int, mu: float, T: float) -> float:
    """rho_k' for which the flown k_I satisfies (4.17) exactly: (4.17) solved for rho_k.

    With lambda^p = k_P n mu/(1 + k_P n T)^2, r = k_I/(k_P lambda^p) and Y = rho_k n/n_l, (4.17)
    reads r = Y/(1 + Y), so rho_k' = (n_l/n) r/(1 - r) for 0 < r < 1. Y/(1 + Y) < 1 for every
    rho_k > 0: for k_I/k_P >= lambda^p no rho_k solves (4.17), and nan is returned. Lemma 3
    (and Theorems 1-2) need rho_k' >= 2, i.e. prescribed_k_I(rho_k = 2) <= k_I < k_P lambda^p
    (docs/thesis-errata.md, R1).
    """
    n, n_leaders = _followers(n, n_leaders)
    k_P, k_I = positive("k_P", k_P), positive("k_I", k_I)
    r = k_I / (k_P * coordination_rate_nominal(k_P, n, mu, T))
    if r >= 1.0:
        return math.nan
    return n_leaders / n * r / (1.0 - r)


def optimal_k_P(n: int, T: float) -> float:
    """k_P = 1/(n T), the maximizer of (4.9) over k_P (Remark 10)."""
    n, _ = fleet(n, 1)
    return 1.0 / (n * positive("T", T))


def optimal_coordination_rate(
    n: int, n_leaders: int, mu: float, T: float, rho_k: float = 2.0
) -> float:
    """lambda_bar_cd^* = mu/(4T) (1 + rho_k n/n_leaders)^(-1) of Remark 10 (at k_P = 1/(nT)).

    With n_leaders = n (no integral states) it is mu/(4T), the maximum of lambda_bar_cd^p.
    """
    n, n_leaders = fleet(n, n_leaders)
    mu, T, rho_k = positive("mu", mu), positive("T", T), check_rho_k(rho_k)
    return mu / (4.0 * T) / (1.0 if n_leaders == n else 1.0 + rho_k * n / n_leaders)


# --- matrices of (4.8), (4.12), (C.15), (C.17) ------------------------------------------------


def follower_selector(n: int, n_leaders: int) -> NDArray[np.float64]:
    """C in R^{n x (n - n_l)} with C^T = [0  I_{n-n_l}] (Section 4.1.1)."""
    n, n_leaders = fleet(n, n_leaders)
    C = np.zeros((n, n - n_leaders))
    C[n_leaders:, :] = np.eye(n - n_leaders)
    return C


def coordination_error_matrix(
    L: ArrayLike, k_P: float, k_I: float, n_leaders: int, Q: ArrayLike | None = None
) -> NDArray[np.float64]:
    """A_zeta of Eq. (4.8) for Laplacians L of shape (..., n, n); returns (..., N, N).

    A_zeta = [[-k_P Lbar, Q C], [-k_I C^T Q^T Lbar, 0]], Lbar = Q L Q^T, N = 2n - n_l - 1.
    """
    L = np.asarray(L, dtype=float)
    if L.ndim < 2 or L.shape[-1] != L.shape[-2]:
        raise ValueError(f"L has shape {L.shape}, but (..., n, n) was expected")
    n = L.shape[-1]
    n, n_leaders = fleet(n, n_leaders)
    k_P, k_I = positive("k_P", k_P), positive("k_I", k_I)
    Q = projection_or_default(n, Q)
    QC = Q @ follower_selector(n, n_leaders)
    Lbar = Q @ L @ Q.T
    m = n - n_leaders
    A = np.zeros(L.shape[:-2] + (n - 1 + m, n - 1 + m))
    A[..., : n - 1, : n - 1] = -k_P * Lbar
    A[..., : n - 1, n - 1 :] = QC
    A[..., n - 1 :, : n - 1] = -k_I * QC.T @ Lbar
    return A


def coordination_input_matrix(
    n: int, n_leaders: int, Q: ArrayLike | None = None
) -> NDArray[np.float64]:
    """B_zeta = [Q; 0] of Eq. (4.12), shape (2n - n_l - 1, n)."""
    n, n_leaders = fleet(n, n_leaders)
    Q = projection_or_default(n, Q)
    return np.vstack([Q, np.zeros((n - n_leaders, n))])


def similarity_transform(
    k_P: float, k_I: float, n_leaders: int, Q: ArrayLike
) -> NDArray[np.float64]:
    """S_zeta of Eq. (C.15): [[I, 0], [-(k_I/k_P) C^T Q^T, I]] ("k_L" in (C.15) reads k_I)."""
    Q = np.asarray(Q, dtype=float)
    n = Q.shape[1]
    Q = projection_or_default(n, Q)
    k_P, k_I = positive("k_P", k_P), positive("k_I", k_I)
    QC = Q @ follower_selector(n, n_leaders)
    m = QC.shape[1]
    S = np.eye(n - 1 + m)
    S[n - 1 :, : n - 1] = -(k_I / k_P) * QC.T
    return S


def lyapunov_integral_block(
    k_P: float, k_I: float, n_leaders: int, Q: ArrayLike
) -> NDArray[np.float64]:
    """Lower-right block of P_cd in (C.17), corrected: (k_P^3/k_I^3) (C^T Q^T Q C)^(-1)."""
    Q = np.asarray(Q, dtype=float)
    n = Q.shape[1]
    Q = projection_or_default(n, Q)
    k_P, k_I = positive("k_P", k_P), positive("k_I", k_I)
    QC = Q @ follower_selector(n, n_leaders)
    return (k_P / k_I) ** 3 * np.linalg.inv(QC.T @ QC).astype(np.float64, copy=False)


def _norm_QC(n: int, n_leaders: int) -> float:
    # (QC)^T (QC) = C^T Pi C = I - 1 1^T / n on the m = n - n_l followers: eigenvalues 1
    # (m - 1 times) and n_l/n, so |QC| = 1 for m >= 2 and (n_l/n)^(1/2) for m = 1.
    m = n - n_leaders
    if m == 0:
        return 0.0
    return 1.0 if m >= 2 else math.sqrt(n_leaders / n)


def similarity_norm(k_P: float, k_I: float, n: int, n_leaders: int) -> float:
    """Spectral norm of S_zeta in (C.15); equal to that of S_zeta^(-1) (independent of Q).

    Derivation: S = [[I, 0], [a M, I]] with a = k_I/k_P, M = C^T Q^T; for each singular value s
    of M, S^T S has the 2x2 block [[1 + a^2 s^2, a s], [a s, 1]], whose largest eigenvalue is
    ((a s + (a^2 s^2 + 4)^(1/2)) / 2)^2. S^(-1) = [[I, 0], [-a M, I]] has the same norm.
    """
    n, n_leaders = fleet(n, n_leaders)
    a = positive("k_I", k_I) / positive("k_P", k_P)
    s = a * _norm_QC(n, n_leaders)
    return 0.5 * (s + math.sqrt(s * s + 4.0))


# --- constants of Lemmas 3 and 4 ---------------------------------------------------------------


@dataclass(frozen=True)
class Lemma3Constants:
    """The constructive choices of the proof of Lemma 3 (C.14), (C.18), (C.20) and the bounds."""

    k_P: float
    k_I: float  # (4.17) / (C.18); nan when n_leaders = n (no integral states)
    n: int
    n_leaders: int
    mu: float
    T: float
    rho_k: float
    lambda_cd_p: float  # lambda_bar_cd^p (Remark 10)
    lambda_cd: float  # lambda_bar_cd (4.9); lambda_bar_cd^p when n_leaders = n
    c3: float  # c_bar_3 = c_bar_4 (C.18); 1 when n_leaders = n
    c1_bar: float  # c_bar_3 / (2 k_P n)   (C.14a)
    c2_bar: float  # c_bar_4 / (2 lambda_bar_cd^p)   (C.14a)
    integral_weight: float  # (k_P/k_I)^3, lower-right block of P_cd (corrected); nan if n_l = n
    p_min: float  # min{c_bar_1, (k_P/k_I)^3}: lower bound of P_cd
    p_max: float  # max{c_bar_2, (k_P/k_I)^3 n/n_l}: upper bound of P_cd
    norm_S: float  # |S_zeta| = |S_zeta^-1|
    kappa_zeta0: float  # (C.20)
    kappa_xi0: float  # 2 (1 - 1/n)^(1/2) kappa_zeta0, (4.10) with (C.23)
    kappa_xidot0: float  # (k_P n + 1) kappa_zeta0, (4.11) with (C.24)


def lemma3_constants(
    k_P: float, n: int, n_leaders: int, mu: float, T: float, rho_k: float = 2.0
) -> Lemma3Constants:
    """Every constant of the proof of Lemma 3 for these gains and this QoS (Appendix C.3).

    c_bar_3 = c_bar_4 = (lambda^p/lambda) 2 n_l/(rho_k n) (C.18); c_bar_1 = c_bar_3/(2 k_P n),
    c_bar_2 = c_bar_4/(2 lambda^p) (C.14a); kappa_zeta0 = |S^-1| (p_max/p_min)^(1/2) |S| (C.20).

    With n_l = n there are no integral states: zeta = Q xi obeys the proportional-only system
    (C.13), S = I and P_cd = P_cd0, and (C.14) with c_bar_3 = c_bar_4 (taken = 1; the constants
    do not depend on the scale) gives dV/dt <= -c_bar_3 |zeta|^2 <= -2 lambda^p V: the rate is
    lambda_bar_cd = lambda^p and kappa_zeta0 = (c_bar_2/c_bar_1)^(1/2) = (k_P n/lambda^p)^(1/2);
    k_I and rho_k do not enter (docs/thesis-errata.md, R2). The printed kappa_phi = 1 of the bound
    after (C.13) is not used (E5).
    """
    n, n_leaders = fleet(n, n_leaders)
    rho_k = check_rho_k(rho_k)
    lam_p = coordination_rate_nominal(k_P, n, mu, T)
    lam = coordination_rate(k_P, n, n_leaders, mu, T, rho_k)
    if n_leaders < n:
        k_I = prescribed_k_I(k_P, n, n_leaders, mu, T, rho_k)
        c3 = (lam_p / lam) * 2.0 * n_leaders / (rho_k * n)
    else:
        k_I, c3 = math.nan, 1.0
    c1_bar = c3 / (2.0 * k_P * n)
    c2_bar = c3 / (2.0 * lam_p)
    if n_leaders < n:
        w = (k_P / k_I) ** 3
        p_min, p_max = min(c1_bar, w), max(c2_bar, w * n / n_leaders)
        norm_S = similarity_norm(k_P, k_I, n, n_leaders)
    else:
        w = math.nan
        p_min, p_max, norm_S = c1_bar, c2_bar, 1.0
    kz0 = norm_S * math.sqrt(p_max / p_min) * norm_S
    return Lemma3Constants(
        k_P=float(k_P),
        k_I=k_I,
        n=n,
        n_leaders=n_leaders,
        mu=float(mu),
        T=float(T),
        rho_k=rho_k,
        lambda_cd_p=lam_p,
        lambda_cd=lam,
        c3=c3,
        c1_bar=c1_bar,
        c2_bar=c2_bar,
        integral_weight=w,
        p_min=p_min,
        p_max=p_max,
        norm_S=norm_S,
        kappa_zeta0=kz0,
        kappa_xi0=2.0 * math.sqrt(1.0 - 1.0 / n) * kz0,
        kappa_xidot0=(k_P * n + 1.0) * kz0,
    )


def kappa_zeta0(
    k_P: float, n: int, n_leaders: int, mu: float, T: float, rho_k: float = 2.0
) -> float:
    """kappa_zeta0 of Eq. (C.20) (Lemma 3), with the k_I of (4.17).

    kappa_zeta0 = |S^-1| (max{c_bar_2, w n/n_l} / min{c_bar_1, w})^(1/2) |S|, w = (k_P/k_I)^3.
    """
    return lemma3_constants(k_P, n, n_leaders, mu, T, rho_k).kappa_zeta0


def kappa_zeta1(
    k_P: float,
    n: int,
    n_leaders: int,
    mu: float,
    T: float,
    v_d_min: float,
    theta_lambda: float,
    rho_k: float = 2.0,
) -> float:
    """ISS gain kappa_zeta1 of Eq. (4.13) (proof of Lemma 4, Appendix C.4), in s/m.

    kappa_zeta1 = |S^-1| (p_max/p_min)^(3/2) |S| / (v_d_min lambda_bar_cd theta_lambda).
    Derivation: V = z^T P z with p_min|z|^2 <= V <= p_max|z|^2, dV/dt <= -2 lam V + 2 p_max |S| |z|
    |e_v'| and |e_v'| <= |e_v|/v_d_min; splitting -2 lam = -2 lam (1-theta) - 2 lam theta gives
    decay outside |z| = p_max |S| |e_v| / (v_d_min lam theta p_min), and the ultimate bound on
    |z| gains a further (p_max/p_min)^(1/2); |zeta| <= |S^-1| |z|.
    """
    k = lemma3_constants(k_P, n, n_leaders, mu, T, rho_k)
    v_d_min, th = positive("v_d_min", v_d_min), unit_open("theta_lambda", theta_lambda)
    ratio = k.p_max / k.p_min
    return k.norm_S * ratio**1.5 * k.norm_S / (v_d_min * k.lambda_cd * th)


def kappa_xi1(kappa_zeta1_: float, n: int) -> float:
    """kappa_xi1 = 2 (1 - 1/n)^(1/2) kappa_zeta1, Eq. (4.14) with (C.31)."""
    n, _ = fleet(n, 1)
    return 2.0 * math.sqrt(1.0 - 1.0 / n) * nonneg("kappa_zeta1", kappa_zeta1_)


def kappa_xidot1(kappa_zeta1_: float, k_P: float, n: int, v_d_min: float) -> float:
    """kappa_xidot1 = (k_P n + 1) kappa_zeta1 + 1/v_d_min, Eq. (4.15) with (C.32)."""
    n, _ = fleet(n, 1)
    k_P, v_d_min = positive("k_P", k_P), positive("v_d_min", v_d_min)
    return (k_P * n + 1.0) * nonneg("kappa_zeta1", kappa_zeta1_) + 1.0 / v_d_min


def kappa_1(k_P: float, n: int) -> float:
    """kappa_1 = 2 k_P ((n-1)^3/n)^(1/2) + 1 (Theorem 1, proof in C.5): |u_coord,i - 1| <= k1|zeta|.

    From (C.23): |k_P sum_j (xi_i - xi_j)| <= k_P (n-1) 2 (1-1/n)^(1/2) |zeta|, plus |zeta_2,i|.
    """
    n, _ = fleet(n, 1)
    return 2.0 * positive("k_P", k_P) * math.sqrt((n - 1) ** 3 / n) + 1.0


# --- Theorems 1 and 2: initial conditions, speed tracking, deconfliction ----------------------


def _speed_limits(v_min, v_max, v_d_min, v_d_max) -> tuple[float, float, float, float]:
    v = [
        positive(k, x)
        for k, x in zip(
            ("v_min", "v_max", "v_d_min", "v_d_max"), (v_min, v_max, v_d_min, v_d_max), strict=True
        )
    ]
    if not (v[0] <= v[2] <= v[3] <= v[1]):
        raise ValueError(
            f"speeds must satisfy v_min <= v_d_min <= v_d_max <= v_max (2.12), got v_min = {v[0]},"
            f" v_d_min = {v[2]}, v_d_max = {v[3]}, v_max = {v[1]}"
        )
    return v[0], v[1], v[2], v[3]


def max_initial_coordination_error_kinematic(
    kappa_zeta0_: float,
    kappa_1_: float,
    k_ell: float,
    c: float,
    c1: float,
    c2: float,
    v_min: float,
    v_max: float,
    v_d_min: float,
    v_d_max: float,
) -> float:
    """Right side of Eq. (4.19) (Theorem 1): the admissible |zeta(0)|.

    min{1 - (v_min + k_l c c1)/v_d_min, (v_max c2 - k_l c c1)/v_d_max - 1} / (kappa_zeta0 kappa_1);
    a value <= 0 means that no initial coordination error is admissible.
    """
    kz0, k1 = positive("kappa_zeta0", kappa_zeta0_), positive("kappa_1", kappa_1_)
    return _speed_margin(k_ell, c, c1, c2, v_min, v_max, v_d_min, v_d_max, 0.0) / (kz0 * k1)


def max_speed_tracking_error(
    kappa_1_: float,
    kappa_zeta1_: float,
    n: int,
    k_ell: float,
    c: float,
    c1: float,
    c2: float,
    v_min: float,
    v_max: float,
    v_d_min: float,
    v_d_max: float,
) -> float:
    """Right side of Eq. (4.23) (Theorem 2): the admissible speed-tracking bound gamma_v (m/s).

    min{(v_d_min - (v_min + k_l c c1)) / (1 + kappa_1 kappa_zeta1 n^(1/2) v_d_min),
        ((v_max c2 - k_l c c1) - v_d_max) / (c2 + kappa_1 kappa_zeta1 n^(1/2) v_d_max)}.
    """
    v_min, v_max, v_d_min, v_d_max = _speed_limits(v_min, v_max, v_d_min, v_d_max)
    n, _ = fleet(n, 1)
    k1, kz1 = positive("kappa_1", kappa_1_), nonneg("kappa_zeta1", kappa_zeta1_)
    e = positive("k_ell", k_ell) * design_c(c) * positive("c1", c1)
    c2 = finite("c2", c2)
    g = k1 * kz1 * math.sqrt(n)
    lower = (v_d_min - (v_min + e)) / (1.0 + g * v_d_min)
    den = c2 + g * v_d_max
    upper = ((v_max * c2 - e) - v_d_max) / den if den > 0.0 else -math.inf
    return min(lower, upper)


def max_initial_coordination_error(
    kappa_zeta0_: float,
    kappa_1_: float,
    kappa_zeta1_: float,
    n: int,
    k_ell: float,
    c: float,
    c1: float,
    c2: float,
    v_min: float,
    v_max: float,
    v_d_min: float,
    v_d_max: float,
    gamma_v: float,
) -> float:
    """Right side of Eq. (4.25) (Theorem 2); v_cmin = v_min + gamma_v, v_cmax = v_max - gamma_v.

    min{1 - (v_cmin + k_l c c1)/v_d_min, (v_cmax c2 - k_l c c1)/v_d_max - 1} / (kz0 k1)
    - (kappa_zeta1/kappa_zeta0) n^(1/2) gamma_v. With gamma_v = 0 this is (4.19).
    """
    n, _ = fleet(n, 1)
    kz0, k1 = positive("kappa_zeta0", kappa_zeta0_), positive("kappa_1", kappa_1_)
    kz1, gv = nonneg("kappa_zeta1", kappa_zeta1_), nonneg("gamma_v", gamma_v)
    m = _speed_margin(k_ell, c, c1, c2, v_min, v_max, v_d_min, v_d_max, gv)
    return m / (kz0 * k1) - kz1 / kz0 * math.sqrt(n) * gv


def _speed_margin(k_ell, c, c1, c2, v_min, v_max, v_d_min, v_d_max, gamma_v) -> float:
    # min{1 - (v_cmin + k_l c c1)/v_d_min, (v_cmax c2 - k_l c c1)/v_d_max - 1} of (4.19)/(4.25)
    v_min, v_max, v_d_min, v_d_max = _speed_limits(v_min, v_max, v_d_min, v_d_max)
    e = positive("k_ell", k_ell) * design_c(c) * positive("c1", c1)
    c2 = finite("c2", c2)  # c2 <= 0 (no alignment guarantee) gives a negative bound
    v_cmin, v_cmax = v_min + gamma_v, v_max - gamma_v
    return min(1.0 - (v_cmin + e) / v_d_min, (v_cmax * c2 - e) / v_d_max - 1.0)


def speed_command_range(
    kappa_1_: float,
    kappa_zeta0_: float,
    kappa_zeta1_: float,
    n: int,
    zeta0_norm: float,
    gamma_v: float,
    k_ell: float,
    c: float,
    c1: float,
    c2: float,
    v_d_min: float,
    v_d_max: float,
) -> tuple[float, float]:
    """Bounds (lo, hi) on the speed command v_c,i of (4.2) in the proofs of Theorems 1-2 (C.5-C.6).

    lo = v_d,min (1 - kappa_1 s) - k_l c c1 and hi = (v_d,max (1 + kappa_1 s) + k_l c c1) / c2,
    s = kappa_zeta0 |zeta(0)| + kappa_zeta1 n^(1/2) gamma_v (|u_coord,i - 1| <= kappa_1 |zeta|,
    |zeta| <= s by (4.13) while (4.21) holds, |k_l p_F . t| <= k_l c c1 and w1 . t >= c2 (4.1)).
    The speed then stays in [lo - gamma_v, hi + gamma_v]; within [v_min, v_max] exactly when
    (4.25) admits |zeta(0)| (with gamma_v = 0, the bounds of the proof of Theorem 1 and (4.19)).
    """
    n, _ = fleet(n, 1)
    k1, kz0 = positive("kappa_1", kappa_1_), positive("kappa_zeta0", kappa_zeta0_)
    kz1, z0 = nonneg("kappa_zeta1", kappa_zeta1_), nonneg("zeta0_norm", zeta0_norm)
    gv, e = nonneg("gamma_v", gamma_v), positive("k_ell", k_ell) * design_c(c) * positive("c1", c1)
    c2 = positive("c2 (w1 . t >= c2 > 0, (4.1))", c2)
    vd_min, vd_max = positive("v_d_min", v_d_min), positive("v_d_max", v_d_max)
    s = kz0 * z0 + kz1 * math.sqrt(n) * gv
    return vd_min * (1.0 - k1 * s) - e, (vd_max * (1.0 + k1 * s) + e) / c2


def max_initial_coordination_error_time_deconflicted(
    E: float,
    c: float,
    c1: float,
    kappa_xi0_: float,
    v_d_max: float,
    kappa_zeta0_: float | None = None,
    kappa_zeta1_: float = 0.0,
    n: int = 2,
    gamma_v: float = 0.0,
) -> float:
    """Time-deconfliction bound on |zeta(0)| of Remarks 13 (gamma_v = 0) and 14.

    |zeta(0)| < (E - 2 c c1)/(kappa_xi0 v_d_max) - (kappa_zeta1/kappa_zeta0) n^(1/2) gamma_v.
    Derivation: the targets are >= E - v_d_max |xi_i - xi_j| apart, each vehicle within c c1 of
    its target, and |xi_i - xi_j| <= kappa_xi0 |zeta(0)| + kappa_xi1 n^(1/2) gamma_v (4.14) with
    kappa_xi1/kappa_xi0 = kappa_zeta1/kappa_zeta0. Remark 14 prints this with kappa_xi0;
    Remark 13 prints kappa_zeta0, which drops the factor 2(1-1/n)^(1/2) >= 2^(1/2) of (C.23)
    and is not sufficient: kappa_xi0 is used for both (docs/thesis-errata.md, E4).
    """
    E, c, c1 = positive("E", E), design_c(c), positive("c1", c1)
    kx0, vd = positive("kappa_xi0", kappa_xi0_), positive("v_d_max", v_d_max)
    gv = nonneg("gamma_v", gamma_v)
    bound = (E - 2.0 * c * c1) / (kx0 * vd)
    if gv > 0.0:
        if kappa_zeta0_ is None:
            raise ValueError("kappa_zeta0 is needed for Remark 14 (gamma_v > 0)")
        n, _ = fleet(n, 1)
        kz0 = positive("kappa_zeta0", kappa_zeta0_)
        bound -= nonneg("kappa_zeta1", kappa_zeta1_) / kz0 * math.sqrt(n) * gv
    return bound


def speed_command_jump_bound(
    k_P: float,
    n: int,
    kappa_xi0_: float,
    kappa_xi1_: float,
    zeta0_norm: float,
    gamma_v: float,
    v_d_max: float,
    c2: float,
) -> float:
    """Bound Delta v_c,i on jumps of the speed command (4.2) at topology switches (Sec. 4.2.2).

    Delta v_c = k_P (n-1) (kappa_xi0 |zeta(0)| + kappa_xi1 n^(1/2) gamma_v) v_d_max / c2. The
    thesis calls Delta v_c < gamma_v necessary for (4.21); it is not (an upper bound on the jump,
    and (4.21) only forces jumps <= 2 gamma_v): docs/thesis-errata.md, E6.
    """
    n, _ = fleet(n, 1)
    k_P, vd, c2 = positive("k_P", k_P), positive("v_d_max", v_d_max), finite("c2", c2)
    kx0, kx1 = nonneg("kappa_xi0", kappa_xi0_), nonneg("kappa_xi1", kappa_xi1_)
    z0, gv = nonneg("zeta0_norm", zeta0_norm), nonneg("gamma_v", gamma_v)
    if c2 <= 0.0:  # w1 . t not bounded away from zero: (4.2) gives no bound on the jumps
        return math.inf
    return k_P * (n - 1) * (kx0 * z0 + kx1 * math.sqrt(n) * gv) * vd / c2


def speed_jump_gain_condition(
    k_P: float, n: int, kappa_xi1_: float, v_d_max: float, c2: float
) -> tuple[float, float]:
    """Both sides of the gain condition of Sec. 4.2.2: k_P (n-1) kappa_xi1 n^(1/2) v_d_max < c2.

    Returns (lhs, rhs) = (k_P (n-1) kappa_xi1 n^(1/2) v_d_max, c2). It fails for every fleet of
    n >= 2 (docs/thesis-errata.md, E6).
    """
    n, _ = fleet(n, 1)
    k_P, vd, c2 = positive("k_P", k_P), positive("v_d_max", v_d_max), finite("c2", c2)
    return k_P * (n - 1) * nonneg("kappa_xi1", kappa_xi1_) * math.sqrt(n) * vd, c2

"""Closed-form certificates of the path-following loop (Chapter 3, Theorem 1 and Appendix C.1-C.5).

Notation follows the thesis: ``k_ell`` (k_l), ``k_R`` (k_R~), ``d`` (characteristic distance of
the frame {D}, Eq. (2.7)), ``c`` and ``c1`` (size of the domain Omega_pf, Eq. (3.7)), speed limits
``v_min``/``v_max`` (3.3), ``delta_lambda`` (Lemma 2). Units: m, s, rad.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from analysis.certify.arguments import design_c, positive, unit_open


def speed_bounds(v_min: float, v_max: float) -> tuple[float, float]:
    """(v_min, v_max) of (3.3), checked: positive and v_min <= v_max."""
    v_min, v_max = positive("v_min", v_min), positive("v_max", v_max)
    if v_min > v_max:
        raise ValueError(f"v_min = {v_min} > v_max = {v_max}; (3.3) needs v_min <= v_max")
    return v_min, v_max


def k_ell_tilde(k_ell: float, d: float, c: float, c1: float, v_min: float) -> float:
    """k~_l = min{k_l, v_min / (d^2 + c^2 c1^2)^(1/2)} of Eq. (3.5)."""
    k_ell, d, c1 = positive("k_ell", k_ell), positive("d", d), positive("c1", c1)
    c, v_min = design_c(c), positive("v_min", v_min)
    return min(k_ell, v_min / math.sqrt(d * d + (c * c1) ** 2))


def lemma1_matrices(
    k_ell: float, k_R: float, d: float, c: float, c1: float, v_min: float, v_max: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The pair (M, W) of the proof of Lemma 1 (Appendix C.1): M >= lambda_pf W certifies (3.6).

    M = [[k_R, -v_max/(c1^2 (1-2c^2))], [-v_max/(c1^2 (1-2c^2)), k~_l/c1^2]] and
    W = diag(1/(1-c^2), 1/c1^2), so that V_pf' <= -2 [|e_R|, |p_F|] M [|e_R|, |p_F|]^T.
    """
    k_R = positive("k_R", k_R)
    kt = k_ell_tilde(k_ell, d, c, c1, v_min)
    _, v_max = speed_bounds(v_min, v_max)
    off = -v_max / (c1 * c1 * (1.0 - 2.0 * c * c))
    M = np.array([[k_R, off], [off, kt / (c1 * c1)]])
    W = np.diag([1.0 / (1.0 - c * c), 1.0 / (c1 * c1)])
    return M, W


def path_following_rate(
    k_ell: float, k_R: float, d: float, c: float, c1: float, v_min: float, v_max: float
) -> float:
    """Guaranteed rate lambda_bar_pf of Eq. (3.6) (Lemma 1), in 1/s.

    ``lambda_bar_pf = (k~_l + k_R(1-c^2))/2
    - 1/2 ((k~_l - k_R(1-c^2))^2 + 4(1-c^2) v_max^2 / (c1^2 (1-2c^2)^2))^(1/2)``,
    the smallest eigenvalue of W^(-1/2) M W^(-1/2) (see ``lemma1_matrices``). It is positive
    exactly when the design constraint (3.4) holds; otherwise no rate is guaranteed and the
    returned value is <= 0.
    """
    k_R = positive("k_R", k_R)
    kt = k_ell_tilde(k_ell, d, c, c1, v_min)
    _, v_max = speed_bounds(v_min, v_max)
    a = k_R * (1.0 - c * c)
    cross = 4.0 * (1.0 - c * c) * v_max**2 / (c1 * c1 * (1.0 - 2.0 * c * c) ** 2)
    return 0.5 * (kt + a) - 0.5 * math.sqrt((kt - a) ** 2 + cross)


def path_following_design_margin(
    k_ell: float, k_R: float, d: float, c: float, c1: float, v_min: float, v_max: float
) -> tuple[float, float]:
    """Both sides of the design constraint (3.4) (also the second half of (4.16)).

    Returns (k_R k~_l, v_max^2 / (c1^2 (1-2c^2)^2)); the constraint holds when lhs > rhs.
    """
    k_R = positive("k_R", k_R)
    kt = k_ell_tilde(k_ell, d, c, c1, v_min)
    _, v_max = speed_bounds(v_min, v_max)
    return k_R * kt, v_max**2 / (c1 * c1 * (1.0 - 2.0 * c * c) ** 2)


def psi(R_tilde: ArrayLike) -> NDArray[np.float64]:
    """Attitude error function Psi(R~) = (1 - R~_11)/2 of Eq. (2.8); R~ has shape (..., 3, 3)."""
    R = np.asarray(R_tilde, dtype=float)
    if R.shape[-2:] != (3, 3):
        raise ValueError(f"R_tilde has shape {R.shape}, but (..., 3, 3) was expected")
    return 0.5 * (1.0 - R[..., 0, 0])


def pf_lyapunov(p_F: ArrayLike, R_tilde: ArrayLike, c1: float) -> NDArray[np.float64]:
    """V_pf = Psi(R~) + |p_F|^2 / c1^2 (Appendix C.1); p_F (..., 3), R~ (..., 3, 3)."""
    c1 = positive("c1", c1)
    p = np.asarray(p_F, dtype=float)
    if p.shape[-1:] != (3,):
        raise ValueError(f"p_F has shape {p.shape}, but (..., 3) was expected")
    return psi(R_tilde) + np.sum(p * p, axis=-1) / (c1 * c1)


def in_domain_pf(p_F: ArrayLike, R_tilde: ArrayLike, c: float, c1: float) -> NDArray[np.bool_]:
    """Membership of (p_F, R~) in Omega_pf of Eq. (3.7): Psi(R~) + |p_F|^2/c1^2 <= c^2 < 1/2.

    Vectorized over leading axes; returns a boolean array (a numpy bool for single points).
    """
    c = design_c(c)
    return pf_lyapunov(p_F, R_tilde, c1) <= c * c


def theorem1_d_lower_bound(c: float, c1: float) -> float:
    """Lower bound on d in Theorem 1, Eq. (4.16) as printed: d > 2 (1-c^2)^(1/2) c c1 / (1-2c^2).

    Note: c2 > 0 in (C.37) only needs d > 2 c^2 c1 (1-c^2)^(1/2) / (1-2c^2), which is smaller by
    the factor c; the printed (4.16) is therefore sufficient for (4.1) with margin 1/c.
    """
    c, c1 = design_c(c), positive("c1", c1)
    return 2.0 * math.sqrt(1.0 - c * c) * c * c1 / (1.0 - 2.0 * c * c)


def theorem1_c1_upper_bound(E: float, c: float) -> float:
    """Upper bound on c1 in Theorems 1/2 for spatially deconflicted paths: c1 < E/(2c)."""
    return positive("E", E) / (2.0 * design_c(c))


def alignment_bound_c2(d: float, c: float, c1: float) -> float:
    """c2 of Eq. (C.37) (Theorem 1): a lower bound on w1 . t inside Omega_pf, condition (4.1).

    c2 = ((1-2c^2) d - 2c(1-c^2)^(1/2) c c1) / (d^2 + (c c1)^2)^(1/2).
    Derivation: cos(angle(w1, b1D)) = 1-2Psi >= 1-2c^2 and |sin| = 2|e_R| <= 2c(1-c^2)^(1/2)
    (|e_R|^2 = Psi (1 - Psi); the proof of Lemma 2 prints |e_R| <= Psi: docs/thesis-errata.md, E2);
    cos(angle(b1D, t)) >= d/(d^2+(c c1)^2)^(1/2), |sin| <= c c1/(d^2+(c c1)^2)^(1/2); the cosine of
    the sum of the two angles is bounded below by the product formula. May be <= 0 when d is
    too small, in which case (4.1) is not guaranteed.
    """
    d, c, c1 = positive("d", d), design_c(c), positive("c1", c1)
    cc1 = c * c1
    return ((1.0 - 2.0 * c * c) * d - 2.0 * c * math.sqrt(1.0 - c * c) * cc1) / math.hypot(d, cc1)


def rate_tracking_error(gamma_q: float, gamma_r: float) -> float:
    """gamma_omega = (gamma_q^2 + gamma_r^2)^(1/2), left side of (3.8)/(4.22)."""
    gq, gr = float(gamma_q), float(gamma_r)
    if not (gq >= 0.0 and gr >= 0.0 and math.isfinite(gq) and math.isfinite(gr)):
        raise ValueError(f"gamma_q = {gq!r}, gamma_r = {gr!r}, but finite values >= 0 expected")
    return math.hypot(gq, gr)


def max_rate_tracking_error(lambda_pf_bar: float, c: float, delta_lambda: float) -> float:
    """Admissible rate-tracking bound of Eq. (3.8) (Lemma 2), identical to (4.22) (Theorem 2).

    gamma_omega must be < 2c/(1-c^2)^(1/2) lambda_bar_pf delta_lambda.
    """
    lam = positive("lambda_pf_bar", lambda_pf_bar)
    c, dl = design_c(c), unit_open("delta_lambda", delta_lambda)
    return 2.0 * c / math.sqrt(1.0 - c * c) * lam * dl


def pf_ultimate_level(
    gamma_omega: float, lambda_pf_bar: float, c: float, delta_lambda: float
) -> float:
    """Ultimate level of |e_R|^2 + |p_F|^2/c1^2 in Eq. (3.9b): (1-c^2) g^2 / (4 lam^2 delta^2)."""
    lam = positive("lambda_pf_bar", lambda_pf_bar)
    c, dl = design_c(c), unit_open("delta_lambda", delta_lambda)
    g = float(gamma_omega)
    if not (g >= 0.0 and math.isfinite(g)):
        raise ValueError(f"gamma_omega = {g!r}, but a finite value >= 0 was expected")
    return (1.0 - c * c) * g * g / (4.0 * lam * lam * dl * dl)


def pf_ultimate_bounds(
    gamma_omega: float, lambda_pf_bar: float, c: float, c1: float, delta_lambda: float
) -> tuple[float, float]:
    """Ultimate bounds of Remark 7: (|e_R|_max, |p_F|_max) for t >= T_b.

    |e_R| <= (1-c^2)^(1/2) gamma_omega / (2 lam delta), |p_F| <= c1 times that (m).
    """
    c1 = positive("c1", c1)
    e_R = math.sqrt(pf_ultimate_level(gamma_omega, lambda_pf_bar, c, delta_lambda))
    return e_R, c1 * e_R


def lambda_pf(lambda_pf_bar: float, delta_lambda: float) -> float:
    """lambda_pf = lambda_bar_pf (1 - delta_lambda), the rate of (3.9a) (Lemma 2)."""
    return float(lambda_pf_bar) * (1.0 - unit_open("delta_lambda", delta_lambda))

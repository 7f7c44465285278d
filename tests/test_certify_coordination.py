"""Closed forms of Lemma 3/4 and Theorems 1/2 against independent computations (App. C.3-C.6)."""

import math

import numpy as np
import pytest
import scipy.linalg

from analysis.certify.coordination import (
    coordination_error_matrix,
    coordination_input_matrix,
    coordination_rate,
    coordination_rate_nominal,
    effective_rho_k,
    kappa_1,
    kappa_xi1,
    kappa_xidot1,
    kappa_zeta0,
    kappa_zeta1,
    lemma3_constants,
    lyapunov_integral_block,
    max_initial_coordination_error,
    max_initial_coordination_error_kinematic,
    max_initial_coordination_error_time_deconflicted,
    max_speed_tracking_error,
    optimal_coordination_rate,
    optimal_k_P,
    prescribed_k_I,
    similarity_norm,
    similarity_transform,
    speed_command_jump_bound,
    speed_command_range,
    speed_jump_gain_condition,
)
from analysis.network import coordination_projection, laplacian


def _random_rotation(rng, m):
    q, r = np.linalg.qr(rng.normal(size=(m, m)))
    return q * np.sign(np.diag(r))


def _random_laplacian(rng, n):
    edges = [(i, j) for i in range(n) for j in range(i + 1, n) if rng.uniform() < 0.5]
    return laplacian(n, edges)


def _a_zeta(L, k_P, k_I, n_leaders, Q):
    # Eq. (4.8), written out independently of the module
    n = L.shape[0]
    C = np.vstack([np.zeros((n_leaders, n - n_leaders)), np.eye(n - n_leaders)])
    Lb = Q @ L @ Q.T
    top = np.hstack([-k_P * Lb, Q @ C])
    bottom = np.hstack([-k_I * C.T @ Q.T @ Lb, np.zeros((n - n_leaders, n - n_leaders))])
    return np.vstack([top, bottom]), Q @ C


def test_design_example_k_I_and_rate():
    """docs/reference-results.md: n = 3, one leader, k_P = 0.1, mu = 0.3, T = 5 s -> k_I ~ 1.2e-3,
    rate ~ 2.1e-3."""
    lam_p = 0.1 * 3 * 0.3 / (1 + 0.1 * 3 * 5) ** 2  # 0.0144
    assert coordination_rate_nominal(0.1, 3, 0.3, 5.0) == pytest.approx(lam_p)
    lam = coordination_rate(0.1, 3, 1, 0.3, 5.0)
    assert lam == pytest.approx(lam_p / 7.0)
    assert lam == pytest.approx(2.1e-3, abs=0.05e-3)
    k_I = prescribed_k_I(0.1, 3, 1, 0.3, 5.0)
    assert k_I == pytest.approx(0.1 * lam_p * 6 / 7)
    assert k_I == pytest.approx(1.2e-3, abs=0.05e-3)
    assert k_I < 0.01  # the k_I flown in Section 4.4 is not the one (4.17) prescribes


def test_eq_4_17_ratio_form_matches_C18():
    for k_P, n, nl, mu, T, rho in [(0.1, 3, 1, 0.3, 5.0, 2.0), (0.5, 6, 2, 0.1, 2.0, 3.5)]:
        lam_p = k_P * n * mu / (1 + k_P * n * T) ** 2
        ratio = lam_p * (rho * n / nl) / (1 + rho * n / nl)  # (4.17)
        assert prescribed_k_I(k_P, n, nl, mu, T, rho) / k_P == pytest.approx(ratio)


def test_remark10_optimal_k_P_maximizes_eq_4_9():
    n, nl, mu, T = 4, 1, 0.2, 3.0
    grid = np.linspace(1e-3, 1.0, 20001)
    rates = [coordination_rate(k, n, nl, mu, T) for k in grid]
    assert grid[int(np.argmax(rates))] == pytest.approx(optimal_k_P(n, T), abs=1e-4)
    assert max(rates) == pytest.approx(optimal_coordination_rate(n, nl, mu, T), rel=1e-8)
    assert optimal_coordination_rate(n, nl, mu, T) == pytest.approx(mu / (4 * T) / 9)
    # Remark 10: the PI rate is below the proportional one
    assert coordination_rate(0.3, n, nl, mu, T) < coordination_rate_nominal(0.3, n, mu, T)


def test_similarity_norm_matches_numpy_for_any_Q():
    rng = np.random.default_rng(5)
    for n, nl in [(2, 1), (3, 1), (3, 2), (5, 2), (7, 1)]:
        k_P, k_I = rng.uniform(0.05, 1.0), rng.uniform(0.01, 2.0)
        for _ in range(3):
            Q = coordination_projection(n, _random_rotation(rng, n - 1))
            S = similarity_transform(k_P, k_I, nl, Q)
            expected = similarity_norm(k_P, k_I, n, nl)
            assert np.linalg.norm(S, 2) == pytest.approx(expected, rel=1e-10)
            assert np.linalg.norm(np.linalg.inv(S), 2) == pytest.approx(expected, rel=1e-10)


def test_C16_similarity_with_k_I_reading_of_C15():
    """S A_zeta S^-1 equals the matrix printed in (C.16) when "k_L" in (C.15) is read as k_I."""
    rng = np.random.default_rng(8)
    n, nl, k_P, k_I = 5, 2, 0.3, 0.07
    Q = coordination_projection(n, _random_rotation(rng, n - 1))
    L = _random_laplacian(rng, n)
    A, QC = _a_zeta(L, k_P, k_I, nl, Q)
    np.testing.assert_allclose(coordination_error_matrix(L, k_P, k_I, nl, Q), A, atol=1e-14)
    S = similarity_transform(k_P, k_I, nl, Q)
    a, Lb = k_I / k_P, Q @ L @ Q.T
    G = QC.T @ QC
    C16 = np.block([[-k_P * Lb + a * QC @ QC.T, QC], [-(a**2) * G @ QC.T, -a * G]])
    np.testing.assert_allclose(S @ A @ np.linalg.inv(S), C16, atol=1e-12)


def _lyapunov_residual(rng, k, L, Q, block_power=3):
    """max eig of P^-1/2 (dP/dt + A^T P + P A + 2 lam P) P^-1/2 in zeta coordinates.

    P_cd = diag(P_cd0, (k_P^3/k_I^power) (C^T Q^T Q C)^-1) with P_cd0 random in [c1_bar, c2_bar]
    and dP_cd0/dt chosen so that (C.14b) holds; the proof of Lemma 3 claims <= 0.
    """
    n, nl, k_P, k_I = k.n, k.n_leaders, k.k_P, k.k_I
    A, QC = _a_zeta(L, k_P, k_I, nl, Q)
    m = n - nl
    U = _random_rotation(rng, n - 1)
    extremes = rng.choice([k.c1_bar, k.c2_bar], size=n - 1)
    inner = rng.uniform(k.c1_bar, k.c2_bar, size=n - 1)
    eig = np.where(rng.uniform(size=n - 1) < 0.5, extremes, inner)
    P0 = U @ np.diag(eig) @ U.T
    Lb = Q @ L @ Q.T
    N = rng.uniform() * k.c3 * np.diag(rng.uniform(size=n - 1))
    P0dot = k_P * (Lb @ P0 + P0 @ Lb) - k.c3 * np.eye(n - 1) - N  # (C.14b) holds
    lower = k_P**3 / k_I**block_power * np.linalg.inv(QC.T @ QC)
    Pz = scipy.linalg.block_diag(P0, lower)
    Pzdot = scipy.linalg.block_diag(P0dot, np.zeros((m, m)))
    S = np.block([[np.eye(n - 1), np.zeros((n - 1, m))], [-(k_I / k_P) * QC.T, np.eye(m)]])
    P, Pdot = S.T @ Pz @ S, S.T @ Pzdot @ S  # V = zeta^T S^T P_cd S zeta
    M = Pdot + A.T @ P + P @ A + 2 * k.lambda_cd * P
    Li = np.linalg.inv(np.linalg.cholesky(P))
    X = Li @ M @ Li.T
    return np.linalg.eigvalsh(0.5 * (X + X.T))[-1], np.linalg.eigvalsh(Pz)


def test_lemma3_lyapunov_inequality_with_corrected_P_cd_for_random_laplacians():
    """dV/dt <= -2 lambda_bar_cd V with P_cd of (C.17) (k_P^3/k_I^3 block), for any Laplacian."""
    rng = np.random.default_rng(2024)
    worst = -np.inf
    for _ in range(300):
        n = int(rng.integers(2, 7))
        nl = int(rng.integers(1, n + 1))  # n_l = n: no integral states
        k = lemma3_constants(
            rng.uniform(0.01, 1.0),
            n,
            nl,
            rng.uniform(0.01, 0.6),
            rng.uniform(0.2, 10.0),
            rng.uniform(2.0, 5.0),
        )
        Q = coordination_projection(n, _random_rotation(rng, n - 1))
        L = _random_laplacian(rng, n)
        r, eig_P = _lyapunov_residual(rng, k, L, Q)
        worst = max(worst, r)
        # the bounds of P_cd used in (C.20)
        assert eig_P[0] >= k.p_min * (1 - 1e-9)
        assert eig_P[-1] <= k.p_max * (1 + 1e-9)
    assert worst <= 1e-7


def test_lemma3_printed_k_I_squared_block_breaks_the_inequality():
    """The erratum: with k_P^3/k_I^2 as printed in (C.17), dV/dt <= -2 lambda V fails."""
    rng = np.random.default_rng(99)
    k = lemma3_constants(0.1, 3, 1, 0.3, 5.0)
    Q = coordination_projection(3)
    residuals = [
        _lyapunov_residual(rng, k, _random_laplacian(rng, 3), Q, block_power=2)[0]
        for _ in range(50)
    ]
    assert max(residuals) > 1e-2


def test_kappa_zeta0_hand_value_for_design_example():
    k_P, n, nl, mu, T = 0.1, 3, 1, 0.3, 5.0
    lam_p = 0.0144
    lam = lam_p / 7
    k_I = 0.1 * lam * 6
    c3 = (lam_p / lam) * 2 / 6
    c1b, c2b = c3 / (2 * k_P * n), c3 / (2 * lam_p)
    w = (k_P / k_I) ** 3
    a = k_I / k_P
    nS = 0.5 * (a + math.sqrt(a * a + 4))  # |QC| = 1 for two followers
    expected = nS * math.sqrt(max(c2b, 3 * w) / min(c1b, w)) * nS
    assert kappa_zeta0(k_P, n, nl, mu, T) == pytest.approx(expected, rel=1e-12)
    kz1 = kappa_zeta1(k_P, n, nl, mu, T, 20.0, 0.5)
    assert kz1 == pytest.approx(
        nS**2 * (max(c2b, 3 * w) / min(c1b, w)) ** 1.5 / (20.0 * lam * 0.5), rel=1e-12
    )
    k = lemma3_constants(k_P, n, nl, mu, T)
    assert k.kappa_xi0 == pytest.approx(2 * math.sqrt(2 / 3) * expected)
    assert k.kappa_xidot0 == pytest.approx(1.3 * expected)
    assert kappa_xi1(kz1, n) == pytest.approx(2 * math.sqrt(2 / 3) * kz1)
    assert kappa_xidot1(kz1, k_P, n, 20.0) == pytest.approx(1.3 * kz1 + 1 / 20.0)


def _window_mu(Ls, dts, T, n):
    """Exact PE level (2.14) of a periodic schedule: minimum over breakpoints of the window."""
    Q = coordination_projection(n)
    Lb = np.array([Q @ L @ Q.T for L in Ls])
    period = float(np.sum(dts))
    starts = np.concatenate([[0.0], np.cumsum(dts)[:-1]])

    def integral(a, b):  # int_a^b of the periodic Lbar, b >= a
        total = np.zeros((n - 1, n - 1))
        t = a
        while t < b - 1e-12:
            tm = t % period
            idx = int(np.searchsorted(starts, tm, side="right") - 1)
            end = min(b, t + starts[idx] + dts[idx] - tm)
            total += (end - t) * Lb[idx]
            t = end
        return total

    cand = np.concatenate([starts, (starts - T) % period])
    return min(np.linalg.eigvalsh(integral(t, t + T))[0] for t in cand) / (n * T)


def test_kappa_zeta0_bounds_transition_matrix_of_static_and_switching_graphs():
    """|Phi(t, 0)| <= kappa_zeta0 exp(-lambda_bar_cd t) (C.20) for schedules with exact mu."""
    k_P, n, nl, T = 0.1, 3, 1, 5.0
    # static complete graph: mu = lambda_2(L)/n
    L = laplacian(3, [(0, 1), (1, 2), (0, 2)])
    mu = np.linalg.eigvalsh(L)[1] / n
    assert _window_mu([L], np.array([1.0]), T, n) == pytest.approx(mu)
    k = lemma3_constants(k_P, n, nl, mu, T)
    A = coordination_error_matrix(L, k_P, k.k_I, nl)
    for t in np.linspace(0.0, 5.0 / k.lambda_cd, 60):
        assert np.linalg.norm(scipy.linalg.expm(A * t), 2) <= k.kappa_zeta0 * math.exp(
            -k.lambda_cd * t
        )
    # single edges cycled every 0.5 s
    Ls = [laplacian(3, [e]) for e in [(0, 1), (1, 2), (0, 2)]]
    dts = np.array([0.5, 0.5, 0.5])
    mu = _window_mu(Ls, dts, T, n)
    assert 0.25 < mu < 0.35
    k = lemma3_constants(k_P, n, nl, mu, T)
    steps = [scipy.linalg.expm(coordination_error_matrix(Lk, k_P, k.k_I, nl) * 0.5) for Lk in Ls]
    Phi, t = np.eye(2 * n - nl - 1), 0.0
    for i in range(3 * 800):
        Phi = steps[i % 3] @ Phi
        t += 0.5
        assert np.linalg.norm(Phi, 2) <= k.kappa_zeta0 * math.exp(-k.lambda_cd * t)


def test_kappa_1_bounds_coordination_input_deviation():
    """|u_coord,i - 1| <= kappa_1 |zeta| (proof of Theorem 1) for random states and graphs."""
    rng = np.random.default_rng(1)
    for _ in range(300):
        n = int(rng.integers(2, 8))
        nl = int(rng.integers(1, n + 1))
        k_P = rng.uniform(0.01, 2.0)
        L = _random_laplacian(rng, n)
        Q = coordination_projection(n, _random_rotation(rng, n - 1))
        xi = rng.normal(size=n) * rng.uniform(0.01, 10)
        chi = 1 + rng.normal(size=n - nl) * rng.uniform(0, 1)
        u = -k_P * L @ xi + np.concatenate([np.ones(nl), chi])
        zeta = np.concatenate([Q @ xi, chi - 1])
        assert np.max(np.abs(u - 1)) <= kappa_1(k_P, n) * np.linalg.norm(zeta) + 1e-12
    assert kappa_1(0.1, 3) == pytest.approx(2 * 0.1 * math.sqrt(8 / 3) + 1)


def test_results_do_not_depend_on_Q():
    rng = np.random.default_rng(4)
    n, nl = 5, 2
    L = _random_laplacian(rng, n)
    spectra = []
    for _ in range(3):
        Q = coordination_projection(n, _random_rotation(rng, n - 1))
        A = coordination_error_matrix(L, 0.2, 0.05, nl, Q)
        spectra.append(np.sort_complex(np.linalg.eigvals(A)))
        B = coordination_input_matrix(n, nl, Q)
        assert np.linalg.norm(B, 2) == pytest.approx(1.0)
        block = lyapunov_integral_block(0.2, 0.05, nl, Q)
        np.testing.assert_allclose(
            np.linalg.eigvalsh(block), 64.0 * np.array([1.0, 1.0, n / nl]), rtol=1e-10
        )
    np.testing.assert_allclose(spectra[0], spectra[1], atol=1e-10)
    np.testing.assert_allclose(spectra[0], spectra[2], atol=1e-10)


SPEEDS = dict(k_ell=0.2, c=0.3, c1=30.0, v_min=18.0, v_max=32.0, v_d_min=20.0, v_d_max=24.0)


def test_eq_4_19_hand_case_and_eq_4_25_reduces_to_it():
    c2 = 0.9
    kz0, k1 = 2.0, 1.5
    e = 0.2 * 0.3 * 30.0  # k_l c c1 = 1.8 m/s
    lower = 1 - (18.0 + e) / 20.0  # 0.01
    upper = (32.0 * c2 - e) / 24.0 - 1  # 0.125
    expected = min(lower, upper) / (kz0 * k1)
    got = max_initial_coordination_error_kinematic(kz0, k1, c2=c2, **SPEEDS)
    assert got == pytest.approx(expected)
    same = max_initial_coordination_error(kz0, k1, 0.3, 3, c2=c2, gamma_v=0.0, **SPEEDS)
    assert same == pytest.approx(expected)


def test_eq_4_23_is_where_eq_4_25_reaches_zero():
    """At gamma_v equal to (4.23), the admissible |zeta(0)| of (4.25) is exactly zero."""
    c2, kz0, k1, kz1, n = 0.9, 2.0, 1.5, 0.01, 3
    g = max_speed_tracking_error(k1, kz1, n, c2=c2, **SPEEDS)
    assert g > 0
    at = max_initial_coordination_error(kz0, k1, kz1, n, c2=c2, gamma_v=g, **SPEEDS)
    assert at == pytest.approx(0.0, abs=1e-12)
    below = max_initial_coordination_error(kz0, k1, kz1, n, c2=c2, gamma_v=0.9 * g, **SPEEDS)
    above = max_initial_coordination_error(kz0, k1, kz1, n, c2=c2, gamma_v=1.1 * g, **SPEEDS)
    assert below > 0 > above


def test_remarks_13_14_time_deconfliction_hand_case():
    E, c, c1, kx0, vd = 125.0, 0.3, 30.0, 4.0, 24.0
    r13 = max_initial_coordination_error_time_deconflicted(E, c, c1, kx0, vd)
    assert r13 == pytest.approx((125.0 - 18.0) / (4.0 * 24.0))
    r14 = max_initial_coordination_error_time_deconflicted(
        E, c, c1, kx0, vd, kappa_zeta0_=2.0, kappa_zeta1_=0.5, n=4, gamma_v=0.2
    )
    assert r14 == pytest.approx(r13 - 0.25 * 2.0 * 0.2)
    with pytest.raises(ValueError, match="kappa_zeta0"):
        max_initial_coordination_error_time_deconflicted(E, c, c1, kx0, vd, gamma_v=0.1)


def test_section_4_2_2_jump_condition_equivalent_to_gain_condition():
    k_P, n, kx0, kx1, vd, c2 = 0.05, 3, 3.0, 0.02, 24.0, 0.9
    jump = speed_command_jump_bound(k_P, n, kx0, kx1, 0.1, 0.5, vd, c2)
    assert jump == pytest.approx(0.05 * 2 * (0.3 + 0.02 * math.sqrt(3) * 0.5) * 24.0 / 0.9)
    lhs, rhs = speed_jump_gain_condition(k_P, n, kx1, vd, c2)
    for gv in (0.1, 1.0, 3.0):
        # with zeta(0) = 0, Delta v_c < gamma_v exactly when the gain condition holds
        assert (speed_command_jump_bound(k_P, n, kx0, kx1, 0.0, gv, vd, c2) < gv) == (lhs < rhs)
    lhs2, _ = speed_jump_gain_condition(k_P, n, 1.0, vd, c2)
    assert lhs2 > rhs


@pytest.mark.parametrize(
    "args, name",
    [
        ((0.1, 3, 1, 0.3, 5.0, 1.5), "rho_k"),
        ((0.1, 3, 0, 0.3, 5.0, 2.0), "n_leaders"),
        ((0.1, 1, 1, 0.3, 5.0, 2.0), "n"),
        ((-0.1, 3, 1, 0.3, 5.0, 2.0), "k_P"),
        ((0.1, 3, 1, 0.0, 5.0, 2.0), "mu"),
    ],
)
def test_bad_input_names_the_variable(args, name):
    with pytest.raises(ValueError, match=name):
        coordination_rate(*args)


def test_all_leaders_has_no_integral_block():
    """n_l = n: zeta = Q xi obeys (C.13), P_cd = P_cd0, the rate is lambda_bar_cd^p and
    kappa_zeta0 = (c2_bar/c1_bar)^(1/2) (C.14a); k_I and rho_k do not enter."""
    lam_p = 0.2 * 4 * 0.1 / (1 + 0.2 * 4 * 2.0) ** 2
    for rho in (2.0, 5.0):
        k = lemma3_constants(0.2, 4, 4, 0.1, 2.0, rho)
        assert k.lambda_cd == pytest.approx(lam_p, rel=1e-12)  # not lam_p / (1 + rho_k)
        assert k.kappa_zeta0 == pytest.approx(math.sqrt(k.c2_bar / k.c1_bar))
        assert k.kappa_zeta0 == pytest.approx(math.sqrt(0.2 * 4 / lam_p))
        assert math.isnan(k.k_I)
    assert coordination_rate(0.2, 4, 4, 0.1, 2.0, 3.0) == pytest.approx(lam_p, rel=1e-12)
    assert optimal_coordination_rate(4, 4, 0.1, 2.0) == pytest.approx(0.1 / 8.0, rel=1e-12)
    kz1 = kappa_zeta1(0.2, 4, 4, 0.1, 2.0, 20.0, 0.5)
    assert kz1 == pytest.approx((0.2 * 4 / lam_p) ** 1.5 / (20.0 * lam_p * 0.5), rel=1e-12)
    for f in (prescribed_k_I, lambda *a: effective_rho_k(a[0], 1e-3, *a[1:5])):
        with pytest.raises(ValueError, match="no integral states"):
            f(0.2, 4, 4, 0.1, 2.0)
    L = laplacian(4, [(0, 1), (1, 2), (2, 3)])
    A = coordination_error_matrix(L, 0.2, 0.05, 4)  # k_I does not enter
    Q = coordination_projection(4)
    np.testing.assert_allclose(A, -0.2 * Q @ L @ Q.T, atol=1e-15)


def test_all_leaders_kappa_zeta0_bounds_the_transition_matrix_of_C13():
    """|Phi(t, 0)| <= kappa_zeta0 exp(-lambda_bar_cd^p t) under the single-edge schedule."""
    k_P, n, T = 0.1, 3, 5.0
    Ls = [laplacian(3, [e]) for e in [(0, 1), (1, 2), (0, 2)]]
    mu = _window_mu(Ls, np.array([0.5, 0.5, 0.5]), T, n)
    k = lemma3_constants(k_P, n, n, mu, T)
    lam_p = k_P * n * mu / (1 + k_P * n * T) ** 2
    assert k.lambda_cd == pytest.approx(lam_p)
    Q = coordination_projection(n)
    steps = [scipy.linalg.expm(-k_P * Q @ L @ Q.T * 0.5) for L in Ls]
    Phi, t, worst = np.eye(n - 1), 0.0, 0.0
    for i in range(3 * 2000):
        Phi = steps[i % 3] @ Phi
        t += 0.5
        worst = max(worst, np.linalg.norm(Phi, 2) * math.exp(lam_p * t))
    assert worst <= k.kappa_zeta0
    # docs/thesis-errata.md: the printed kappa_phi = 1 of the bound after (C.13) does not hold
    # here; one edge leaves a direction of Q xi unchanged for a whole dwell
    first = np.linalg.norm(steps[0], 2)
    assert first == pytest.approx(1.0, abs=1e-12) and first > math.exp(-lam_p * 0.5)
    assert worst > 1.0


def test_effective_rho_k_solves_4_17_for_the_flown_k_I():
    # round trip: (4.17) at rho_k, solved back for rho_k
    for k_P, n, nl, mu, T, rho in [(0.1, 3, 1, 0.3, 5.0, 2.0), (0.5, 6, 2, 0.1, 2.0, 3.5)]:
        k_I = prescribed_k_I(k_P, n, nl, mu, T, rho)
        assert effective_rho_k(k_P, k_I, n, nl, mu, T) == pytest.approx(rho, rel=1e-9)
    # above the prescription: n = 10, one leader, rho_k = 10, k_P = 0.05, mu = 0.2, T = 5 s,
    # k_I 0.1 % high. By hand: lam_p = 0.05*10*0.2/3.5^2, Y = 100, k_I/k_P = lam_p Y/(1+Y)
    lam_p = 0.05 * 10 * 0.2 / 3.5**2
    k_I = 1.001 * 0.05 * lam_p * 100 / 101
    r = k_I / (0.05 * lam_p)
    Y = r / (1 - r)
    rho = effective_rho_k(0.05, k_I, 10, 1, 0.2, 5.0)
    assert rho == pytest.approx(Y / 10, rel=1e-9) and rho > 10
    lam_true = lam_p / (1 + Y)
    assert coordination_rate(0.05, 10, 1, 0.2, 5.0, rho) == pytest.approx(lam_true, rel=1e-9)
    # the rate at the prescribed rho_k = 10 overstates the flown gain's by 11 %
    assert coordination_rate(0.05, 10, 1, 0.2, 5.0, 10.0) / lam_true == pytest.approx(
        1.111, abs=1e-3
    )
    # below: n = 3, one leader, rho_k = 2, k_I 0.09 % low -> rho_k' = 1.9875 < 2
    lam_p = 0.1 * 3 * 0.3 / 2.5**2
    k_I = 0.9991 * 0.1 * lam_p * 6 / 7
    r = 0.9991 * 6 / 7
    rho = effective_rho_k(0.1, k_I, 3, 1, 0.3, 5.0)
    assert rho == pytest.approx(r / (1 - r) / 3, rel=1e-9)
    assert rho == pytest.approx(1.9875, abs=5e-5)
    # no solution: k_I/k_P >= lambda^p (the Sec. 4.4 gains, k_I/k_P = 0.1 > 0.0144)
    assert math.isnan(effective_rho_k(0.1, 0.01, 3, 1, 0.3, 5.0))
    assert math.isnan(effective_rho_k(0.1, 0.1 * lam_p, 3, 1, 0.3, 5.0))


def test_speed_command_range_is_admissible_exactly_when_4_25_is():
    """[lo - gamma_v, hi + gamma_v] within [v_min, v_max] <=> (4.25) admits |zeta(0)|."""
    rng = np.random.default_rng(11)
    c2, n = 0.9, 3
    for _ in range(500):
        kz0, k1 = rng.uniform(1.0, 5.0), rng.uniform(1.0, 3.0)
        kz1, gv, z0 = rng.uniform(0.0, 0.02), rng.uniform(0.0, 1.0), rng.uniform(0.0, 0.01)
        lo, hi = speed_command_range(
            k1, kz0, kz1, n, z0, gv, 0.2, 0.3, 30.0, c2, SPEEDS["v_d_min"], SPEEDS["v_d_max"]
        )
        s = kz0 * z0 + kz1 * math.sqrt(n) * gv
        assert lo == pytest.approx(20.0 * (1 - k1 * s) - 1.8, rel=1e-12)
        assert hi == pytest.approx((24.0 * (1 + k1 * s) + 1.8) / c2, rel=1e-12)
        inside = lo - gv >= 18.0 and hi + gv <= 32.0
        bound = max_initial_coordination_error(kz0, k1, kz1, n, c2=c2, gamma_v=gv, **SPEEDS)
        assert inside == (z0 <= bound + 1e-12)


def test_section_4_2_2_gain_condition_fails_for_every_fleet():
    """k_P (n-1) kappa_xi1 n^(1/2) v_d,max >= 6 (n-1)^(3/2)/(n theta) c2 > c2 (issue 14)."""
    rng = np.random.default_rng(3)
    for _ in range(300):
        n = int(rng.integers(2, 12))
        nl = int(rng.integers(1, n + 1))
        k_P, mu, T = rng.uniform(0.01, 2.0), rng.uniform(0.01, 1.0), rng.uniform(0.1, 10.0)
        rho, th = rng.uniform(2.0, 10.0), rng.uniform(0.05, 0.95)
        vd_min = rng.uniform(10.0, 30.0)
        vd_max = vd_min * rng.uniform(1.0, 1.5)
        kz1 = kappa_zeta1(k_P, n, nl, mu, T, vd_min, th, rho)
        c2 = rng.uniform(0.05, 1.0)
        lhs, rhs = speed_jump_gain_condition(k_P, n, kappa_xi1(kz1, n), vd_max, c2)
        assert lhs > rhs
        factor = 6.0 if nl < n else 2.0  # k_P / lambda_bar_cd >= 3/(n mu), resp. 1/(n mu)
        assert lhs >= factor * (n - 1) ** 1.5 / (n * th) * (1 - 1e-12)


def test_no_alignment_guarantee_gives_no_admissible_set():
    # c2 <= 0 (d below (C.37)'s root): (4.19) is negative and the jump of (4.2) unbounded
    bound = max_initial_coordination_error_kinematic(2.0, 1.5, c2=-0.1, **SPEEDS)
    assert bound < 0
    assert speed_command_jump_bound(0.1, 3, 1.0, 1.0, 0.0, 0.5, 24.0, -0.1) == math.inf
    assert max_speed_tracking_error(1.5, 0.0, 3, c2=-0.1, **SPEEDS) < 0

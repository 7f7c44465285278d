"""Flown-schedule certificates of the coordination error dynamics (4.7)/(4.8), (4.12)."""

import math

import numpy as np
import pytest
import scipy.linalg as sla
from scipy.integrate import solve_ivp
from scipy.stats import ortho_group

from analysis.certify import coordination
from analysis.certify.conditions import Status
from analysis.certify.coordination import coordination_error_matrix, coordination_input_matrix
from analysis.certify.flown_schedule import (
    exact_certificate,
    flown_schedule_certificate,
    flown_schedule_rate,
    lyapunov_certificate,
    monodromy,
    sdp_certificate,
    spectral_radius,
    speed_error_gain,
)
from analysis.network import coordination_projection, laplacian, pe_mu

K_P, K_I = 0.1, 0.01


def _design_schedule():
    """docs/reference-results.md: n = 3, edges {1,2}, {2,3}, {1,3} cycled every 0.5 s."""
    L = np.stack([laplacian(3, [e]) for e in [(0, 1), (1, 2), (0, 2)]])
    return L, np.full(3, 0.5)


def _random_schedule(rng, n, m):
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
    Ls = []
    for _ in range(m):
        k = rng.integers(1, len(pairs) + 1)
        chosen = rng.choice(len(pairs), size=k, replace=False)
        Ls.append(laplacian(n, [pairs[c] for c in chosen]))
    return np.stack(Ls), rng.uniform(0.2, 1.0, size=m)


def _simulate_eq_4_5(L, dt, n_leaders, xi0, chi0):
    """(4.5) in xi/chi coordinates, integrated dwell by dwell; states at the switching instants."""
    n = L.shape[-1]
    states = [np.concatenate([xi0, chi0])]
    for Lk, dk in zip(L, dt, strict=True):

        def f(t, y, Lk=Lk):
            xi, chi = y[:n], y[n:]
            xi_dot = -K_P * Lk @ xi + np.concatenate([np.ones(n_leaders), chi])
            chi_dot = -K_I * (Lk @ xi)[n_leaders:]
            return np.concatenate([xi_dot, chi_dot])

        sol = solve_ivp(f, (0.0, dk), states[-1], rtol=1e-11, atol=1e-12, method="DOP853")
        states.append(sol.y[:, -1])
    return np.array(states)


@pytest.mark.parametrize("n, n_leaders", [(4, 1), (5, 2), (3, 3)])
def test_A_zeta_matches_simulation_of_eq_4_5(n, n_leaders):
    rng = np.random.default_rng(n + 10 * n_leaders)
    L, dt = _random_schedule(rng, n, 4)
    Q = coordination_projection(n)
    xi0 = rng.normal(size=n)
    chi0 = 1.0 + rng.normal(size=n - n_leaders)  # generic zeta_2(0) excites every mode
    traj = _simulate_eq_4_5(L, dt, n_leaders, xi0, chi0)
    zeta_sim = np.hstack([traj[:, :n] @ Q.T, traj[:, n:] - 1.0])  # (4.6)
    A = coordination_error_matrix(L, K_P, K_I, n_leaders, Q)
    zeta = zeta_sim[0]
    for k in range(len(dt)):
        zeta = sla.expm(A[k] * dt[k]) @ zeta
        np.testing.assert_allclose(zeta, zeta_sim[k + 1], rtol=0, atol=1e-8)
    np.testing.assert_allclose(
        monodromy(L, dt, n_leaders, K_P, K_I, Q) @ zeta_sim[0], zeta, atol=1e-12
    )


def test_A_zeta_is_vectorized():
    rng = np.random.default_rng(3)
    L, _ = _random_schedule(rng, 5, 6)
    A = coordination_error_matrix(L, K_P, K_I, 2)
    assert A.shape == (6, 2 * 5 - 2 - 1, 7)
    for k in range(6):
        np.testing.assert_array_equal(A[k], coordination_error_matrix(L[k], K_P, K_I, 2))


def _simulate_eq_4_7(L, dt, zeta0, periods):
    """||zeta|| at the period ends of (4.7), by adaptive RK integration (no matrix exponential)."""
    A = coordination_error_matrix(L, K_P, K_I, 1)
    z, norms = zeta0.copy(), [np.linalg.norm(zeta0)]
    for _ in range(periods):
        for Ak, dk in zip(A, dt, strict=True):
            sol = solve_ivp(lambda t, y, Ak=Ak: Ak @ y, (0, dk), z, rtol=1e-10, atol=1e-14)
            z = sol.y[:, -1]
        norms.append(np.linalg.norm(z))
    return np.array(norms)


@pytest.mark.parametrize("case", ["design", "random"])
def test_monodromy_rate_matches_long_simulation_of_eq_4_7(case):
    rng = np.random.default_rng(11)
    L, dt = _design_schedule() if case == "design" else _random_schedule(rng, 4, 3)
    rate = flown_schedule_rate(L, dt, 1, K_P, K_I)
    P = dt.sum()
    periods = int(math.ceil(12.0 / (rate * P)))  # ~12 e-folds
    norms = _simulate_eq_4_7(L, dt, rng.normal(size=L.shape[-1] * 2 - 2), periods)
    k = np.arange(periods + 1)
    tail = k >= periods // 4  # past the transient of the sub-dominant modes
    slope = np.polyfit(k[tail] * P, np.log(norms[tail]), 1)[0]
    assert -slope == pytest.approx(rate, rel=0.03)


def test_design_md_flown_rate_5e_2_beside_guarantee_2_1e_3():
    L, dt = _design_schedule()
    rate = flown_schedule_rate(L, dt, 1, K_P, K_I)
    assert rate == pytest.approx(5.0e-2, abs=5e-4)
    mu = pe_mu(L, dt, 5.0)
    assert mu == pytest.approx(0.3, abs=1e-9)
    guarantee = coordination.coordination_rate(K_P, 3, 1, mu, 5.0)
    assert guarantee == pytest.approx(2.1e-3, abs=5e-5)
    assert rate / guarantee > 10.0  # (4.9) is conservative by more than 10x here
    cert = flown_schedule_certificate(L, dt, 1, K_P, K_I)
    assert cert.status is Status.PASS
    assert cert.certified_rate == pytest.approx(rate, rel=1e-3)
    assert cert.certified_rate <= rate
    assert "lambda_cd" in cert.condition(guarantee).note


def test_lyapunov_certificate_bounds_simulated_decay():
    rng = np.random.default_rng(5)
    L, dt = _random_schedule(rng, 5, 4)
    Phi = monodromy(L, dt, 1, K_P, K_I)
    cert = exact_certificate(Phi, dt.sum())
    assert cert.status is Status.PASS
    assert spectral_radius(Phi) < cert.rho < 1.0
    X = cert.X
    assert np.linalg.eigvalsh(X)[0] >= 1.0 - 1e-9
    # what the certificate claims: ||zeta(kP)||_X <= rho^k ||zeta(0)||_X, for any zeta(0)
    for _ in range(5):
        z = rng.normal(size=Phi.shape[0])
        v0 = math.sqrt(z @ X @ z)
        for k in range(1, 60):
            z = Phi @ z
            assert math.sqrt(z @ X @ z) <= cert.rho**k * v0 * (1 + 1e-9)


def test_lyapunov_certificate_below_spectral_radius_is_never_pass():
    L, dt = _design_schedule()
    Phi = monodromy(L, dt, 1, K_P, K_I)
    r = spectral_radius(Phi)
    for rho in (0.5 * r, r * (1 - 1e-6)):
        assert lyapunov_certificate(Phi, rho, dt.sum()).status is Status.UNKNOWN
    assert lyapunov_certificate(Phi, r * 1.01, dt.sum()).status is Status.PASS


@pytest.mark.parametrize("seed, n", [(1, 3), (2, 4), (3, 4)])
def test_sdp_and_exact_certificates_agree_on_random_schedules(seed, n):
    rng = np.random.default_rng(seed)
    L, dt = _random_schedule(rng, n, 3)
    Phi = monodromy(L, dt, 1, K_P, K_I)
    r = spectral_radius(Phi)
    sdp = sdp_certificate(Phi, dt.sum(), rho_tol=1e-4)
    exact = exact_certificate(Phi, dt.sum())
    assert sdp.status is Status.PASS and exact.status is Status.PASS
    assert r <= sdp.rho <= r + 1e-3  # bisection never used the eigenvalues
    assert sdp.certified_rate == pytest.approx(exact.certified_rate, rel=0.05, abs=1e-3)


def test_results_do_not_depend_on_Q():
    rng = np.random.default_rng(9)
    L, dt = _random_schedule(rng, 4, 3)
    Q0 = coordination_projection(4)
    Q1 = coordination_projection(4, rotation=ortho_group.rvs(3, random_state=4))
    assert not np.allclose(Q0, Q1)
    r0 = flown_schedule_rate(L, dt, 2, K_P, K_I, Q0)
    r1 = flown_schedule_rate(L, dt, 2, K_P, K_I, Q1)
    assert r1 == pytest.approx(r0, rel=1e-9)
    c0 = flown_schedule_certificate(L, dt, 2, K_P, K_I, Q0)
    c1 = flown_schedule_certificate(L, dt, 2, K_P, K_I, Q1)
    # the certified rates are lower bounds at the smallest verified gap, and which gap verifies
    # depends on rounding (with scipy 1.17 one Q verifies at gap 1e-3, the other at 1e-6): both
    # are below the exact rate and within that gap of it
    for c in (c0, c1):
        assert c.certified_rate <= r0 * (1 + 1e-12)
        assert c.certified_rate == pytest.approx(r0, rel=1e-3)
    g0 = speed_error_gain(L, dt, 2, K_P, K_I, Q0, max_step=0.1)
    g1 = speed_error_gain(L, dt, 2, K_P, K_I, Q1, max_step=0.1)
    assert g1.gain == pytest.approx(g0.gain, rel=1e-8)


def test_schedule_that_never_connects_vehicle_3_fails():
    L = np.stack([laplacian(3, [(0, 1)]), laplacian(3, [])])
    dt = np.array([0.5, 0.5])
    cert = flown_schedule_certificate(L, dt, 1, K_P, K_I)
    assert cert.status is Status.FAIL
    assert cert.condition().status is Status.FAIL
    assert math.isnan(cert.certified_rate)
    sdp = flown_schedule_certificate(L, dt, 1, K_P, K_I, method="sdp")
    assert sdp.status is Status.FAIL


def test_forced_sdp_solver_failure_is_unknown():
    L, dt = _design_schedule()
    Phi = monodromy(L, dt, 1, K_P, K_I)
    cert = sdp_certificate(Phi, dt.sum(), solver_options={"max_iters": 1})
    assert cert.status is Status.UNKNOWN
    assert cert.condition().status is Status.UNKNOWN
    assert math.isnan(cert.certified_rate)


def _worst_case_response(L, dt, h=0.005, periods=150, iterations=30):
    return _worst_case_response_n(L, dt, 3, h, periods, iterations)


def _worst_case_response_n(L, dt, n, h, periods, iterations):
    """Lower bound on the e'_v -> zeta peak gain of (4.12): the exact response at a period end to
    the piecewise-constant input aligned with B^T Phi(t, s)^T v, v from a power iteration."""
    A = coordination_error_matrix(L, K_P, K_I, 1)
    B = coordination_input_matrix(n, 1)
    N = A.shape[-1]
    steps = []  # (Phi over the step, input-to-state map over the step), in time order
    for Ak, dk in zip(A, dt, strict=True):
        r = int(round(dk / h))
        aug = np.zeros((N + n, N + n))
        aug[:N, :N], aug[:N, N:] = Ak, B
        F = sla.expm(aug * h)
        steps += [(F[:N, :N], F[:N, N:])] * r
    back, X = [], np.eye(N)  # Phi(t, s_{i+1}) Gamma_i, going back from t
    for _ in range(periods):
        for Fk, Gk in reversed(steps):
            back.append(X @ Gk)
            X = X @ Fk
    back = np.array(back)
    v = np.ones(N) / math.sqrt(N)
    for _ in range(iterations):
        w = np.einsum("kij,i->kj", back, v)
        u = w / np.linalg.norm(w, axis=1, keepdims=True)  # ||u(s)|| = 1
        z = np.einsum("kij,kj->i", back, u)
        v = z / np.linalg.norm(z)
    return float(np.linalg.norm(z))


def test_speed_error_gain_bounds_the_worst_case_response():
    L, dt = _design_schedule()
    gain = speed_error_gain(L, dt, 1, K_P, K_I, max_step=0.02).gain
    response = _worst_case_response(L, dt)
    assert response <= gain
    assert response >= 0.7 * gain  # the bound is not vacuous: within 30 % of a realized peak
    coarse = speed_error_gain(L, dt, 1, K_P, K_I, max_step=0.1).gain
    assert coarse >= gain  # a coarser grid only loosens the bound


def test_speed_error_gain_bounds_constant_speed_errors():
    L, dt = _design_schedule()
    g = speed_error_gain(L, dt, 1, K_P, K_I, max_step=0.05)
    A = coordination_error_matrix(L, K_P, K_I, 1)
    B = coordination_input_matrix(3, 1)
    for ev in np.eye(3):
        z, peak = np.zeros(A.shape[-1]), 0.0
        for _ in range(80):
            for Ak, dk in zip(A, dt, strict=True):
                sol = solve_ivp(lambda t, y, Ak=Ak, ev=ev: Ak @ y + B @ ev, (0, dk), z, rtol=1e-9)
                z = sol.y[:, -1]
                peak = max(peak, np.linalg.norm(sol.y, axis=0).max())
        assert peak <= g.gain
    assert g.gain_ev(18.0) == pytest.approx(g.gain / 18.0)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"L": np.ones((2, 3, 3))}, "Laplacian"),
        ({"L": np.zeros((3, 3))}, "shape"),
        ({"dt": [0.5, -0.5, 0.5]}, "dt"),
        ({"dt": [0.5, 0.5]}, "dt"),
        ({"n_leaders": 0}, "n_leaders"),
        ({"k_I": 0.0}, "k_I"),
    ],
)
def test_monodromy_rejects_bad_input(kwargs, match):
    L, dt = _design_schedule()
    args = dict(L=L, dt=dt, n_leaders=1, k_P=K_P, k_I=K_I)
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        monodromy(**args)


def test_sdp_infeasible_claim_on_a_stable_schedule_is_unknown():
    from analysis.certify.flown_schedule import judge_sdp_infeasible

    L, dt = _design_schedule()
    r = spectral_radius(monodromy(L, dt, 1, K_P, K_I))
    assert r < 0.95
    cert = judge_sdp_infeasible(dt.sum(), r, "infeasible")
    assert cert.status is Status.UNKNOWN  # the solver's word alone never gives FAIL
    assert "infeasible" in cert.note
    assert judge_sdp_infeasible(dt.sum(), 1.0, "infeasible").status is Status.FAIL


def test_sdp_wrong_infeasible_claim_through_the_solve_is_unknown(monkeypatch):
    from analysis.certify import flown_schedule

    monkeypatch.setattr(
        flown_schedule.SDPCertifier, "solve", lambda self, rho: ("infeasible", None)
    )
    L, dt = _design_schedule()
    cert = flown_schedule_certificate(L, dt, 1, K_P, K_I, method="sdp")
    assert cert.status is Status.UNKNOWN
    assert cert.condition().status is Status.UNKNOWN


def test_inaccurate_sdp_solves_do_not_warn_and_are_noted():
    import warnings

    L, dt = _design_schedule()
    Phi = monodromy(L, dt, 1, K_P, K_I)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # any leaked solver warning fails the test
        cert = sdp_certificate(Phi, dt.sum(), solver_options={"max_iters": 1})
    assert cert.status is Status.UNKNOWN
    assert "optimal_inaccurate" in cert.note


def test_speed_error_gain_bounds_brute_force_peak_on_ring_of_10():
    n = 10
    L = np.stack([laplacian(n, [(i, (i + 1) % n)]) for i in range(n)])
    dt = np.full(n, 0.5)
    gain = speed_error_gain(L, dt, 1, K_P, K_I, max_step=0.1).gain
    # worst-case-aligned input over 30 periods (150 s): a lower bound on the true peak gain
    response = _worst_case_response_n(L, dt, n, h=0.05, periods=30, iterations=15)
    assert 0 < response <= gain


def test_two_vehicle_lyapunov_route_keeps_scipy_conditioning_warnings_in_the_note():
    """n = 2: Phi is a 2x2 near-Jordan block, so the solves at rho just above rho(Phi) are
    ill-conditioned (scipy's LinAlgWarning, rcond ~ 1e-18); they must not reach stderr."""
    import warnings

    L, dt = np.stack([laplacian(2, [(0, 1)])]), np.array([0.5])
    Phi = monodromy(L, dt, 1, K_P, K_I)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a leaked LinAlgWarning fails the test
        cert = exact_certificate(Phi, dt.sum())
        single = lyapunov_certificate(Phi, spectral_radius(Phi) * (1 + 1e-10), dt.sum())
    assert cert.status is Status.PASS
    assert "ill-conditioned Lyapunov solve (smallest rcond = " in cert.note
    assert "ill-conditioned Lyapunov solve" in cert.condition().note
    assert single.status is Status.UNKNOWN and "ill-conditioned, rcond = " in single.note
    # independent re-check of the certificate and of its rate against the eigenvalues of Phi
    X, rho = cert.X, cert.rho
    assert np.linalg.eigvalsh(rho**2 * X - Phi.T @ X @ Phi)[0] > 0
    exact = -math.log(np.abs(np.linalg.eigvals(Phi)).max()) / dt.sum()
    assert 0.99 * exact < cert.certified_rate <= exact


def test_anchored_gain_route_alone_bounds_worst_case_peak_on_ring_of_10():
    """The route without G^2 products (both budgets 0) stays an upper bound on a worst-case-aligned
    response and within 3x of the default (last-period) bound."""
    n = 10
    L = np.stack([laplacian(n, [(i, (i + 1) % n)]) for i in range(n)])
    dt = np.full(n, 0.5)
    alone = speed_error_gain(L, dt, 1, K_P, K_I, max_step=0.1, exact_budget=0, last_period_budget=0)
    default = speed_error_gain(L, dt, 1, K_P, K_I, max_step=0.1)
    response = _worst_case_response_n(L, dt, n, h=0.05, periods=30, iterations=15)
    assert alone.periods_summed == 0 and default.periods_summed > 0
    assert 0 < response <= alone.gain
    assert default.gain <= alone.gain <= 3.0 * default.gain


def test_anchored_gain_route_alone_bounds_the_design_worst_case_response():
    L, dt = _design_schedule()
    alone = speed_error_gain(
        L, dt, 1, K_P, K_I, max_step=0.02, exact_budget=0, last_period_budget=0
    )
    assert _worst_case_response(L, dt) <= alone.gain


def test_weighted_norm_bounds_powers_of_the_monodromy_matrix():
    """||Phi^j M|| <= c rho^j ||R M|| checked against explicit powers for j up to 400."""
    from analysis.certify.flown_schedule import _GAIN_GAPS, _weighted_norm

    L, dt = _design_schedule()
    Phi = monodromy(L, dt, 1, K_P, K_I)
    R, c, rho = _weighted_norm(Phi, _GAIN_GAPS, 2)
    assert spectral_radius(Phi) < rho < 1
    assert c == pytest.approx(1.0 / np.linalg.eigvalsh(R.T @ R)[0] ** 0.5)
    M = np.random.default_rng(0).standard_normal((Phi.shape[0], 2))
    P = M.copy()
    RM = np.linalg.norm(R @ M, 2)
    for j in range(401):
        assert np.linalg.norm(P, 2) <= c * rho**j * RM * (1 + 1e-9)
        P = Phi @ P

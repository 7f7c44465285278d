"""Chapter 5 (quantized coordination) against hand cases, the proofs' bounds and simulation."""

import math

import numpy as np
import pytest

from analysis.certify.conditions import Status
from analysis.certify.quantization import (
    quantized_closed_loop,
    quantizer,
    quantizer_bounds,
    quantizer_conditions,
    simulate_quantized_coordination,
    zero_speed_equilibria,
)
from analysis.network import laplacian

TRIANGLE = laplacian(3, [(0, 1), (1, 2), (0, 2)])


def test_quantizer_hand_values_and_error_bound():
    phi = np.array([0.49, 0.5, -0.5, -1.49, 1.51, 0.0, 2.6])
    np.testing.assert_array_equal(quantizer(phi, 1.0), [0, 1, -1, -1, 2, 0, 3])
    assert quantizer(2.6, 0.5) == 2.5
    rng = np.random.default_rng(0)
    x = rng.normal(scale=20, size=10_000)
    q = quantizer(x, 0.7)
    assert np.all(np.abs(q - x) <= 0.35 + 1e-12)
    np.testing.assert_allclose(q / 0.7, np.round(q / 0.7), atol=1e-9)


def test_chapter5_delta_bounds_n3_one_leader():
    """Chapter 5 (docs/reference-results.md): (5.5) admits Delta < 1.43 s, (5.12) Delta < 2.5 s."""
    partial, full = quantizer_bounds(3, 1, 0.1)
    assert partial == pytest.approx(1.43, abs=0.005)
    assert partial == pytest.approx(10.0 / 7.0)
    assert full == pytest.approx(2.5)
    assert quantizer_bounds(4, 4, 0.1)[1] == np.inf


def test_delta_1_passes_both_and_delta_5_fails_both():
    assert [c.status for c in quantizer_conditions(3, 1, 0.1, 1.0)] == [Status.PASS] * 2
    assert [c.status for c in quantizer_conditions(3, 1, 0.1, 5.0)] == [Status.FAIL] * 2
    mixed = quantizer_conditions(3, 1, 0.1, 2.0)  # between the two bounds
    assert [c.status for c in mixed] == [Status.FAIL, Status.PASS]
    assert mixed[0].equation == "(5.5)" and mixed[1].equation == "(5.12)"


def test_eq_5_5_excludes_the_zero_speed_equilibria_of_corollary_1():
    """Below (5.5) condition (5.6) can never hold, for any connected graph (Lemma 5 vs Cor. 1)."""
    rng = np.random.default_rng(3)
    for _ in range(200):
        n = int(rng.integers(2, 8))
        nl = int(rng.integers(1, n + 1))
        edges = [(i, i + 1) for i in range(n - 1)]
        edges += [(i, j) for i in range(n) for j in range(i + 2, n) if rng.uniform() < 0.4]
        L = laplacian(n, edges)
        k_P = rng.uniform(0.01, 1.0)
        bound, _ = quantizer_bounds(n, nl, k_P)
        r = zero_speed_equilibria(L, nl, k_P, bound * rng.uniform(0.01, 0.999))
        assert not r.holds
        assert r.xi is None


def _rhs_5_2(L, nl, k_P, k_I, Delta, xi, chi):
    D = np.diag(np.diag(L))
    A = D - L
    u = D @ xi - A @ quantizer(xi, Delta)
    xidot = -k_P * u + np.concatenate([np.ones(nl), chi])
    return xidot, -k_I * u[nl:]


def test_corollary1_equilibrium_eq_5_7_and_proposition1_by_simulation():
    # triangle, vehicle 1 leader, degree 2: 1/(k_P d) = 5 < Delta/2 needs Delta > 10
    k_P, k_I, Delta = 0.1, 0.01, 12.0
    r = zero_speed_equilibria(TRIANGLE, 1, k_P, Delta, k_I=k_I, level=2)
    assert r.holds and r.value == pytest.approx(5.0) and r.threshold == 6.0
    np.testing.assert_allclose(r.xi, [29.0, 24.0, 24.0])
    np.testing.assert_array_equal(r.chi, [0.0, 0.0])
    xidot, chidot = _rhs_5_2(TRIANGLE, 1, k_P, k_I, Delta, r.xi, r.chi)
    np.testing.assert_allclose(xidot, 0.0, atol=1e-14)  # zero speed
    np.testing.assert_allclose(chidot, 0.0, atol=1e-14)
    assert r.residual == pytest.approx(0.0, abs=1e-14)
    assert r.attracted and r.final_distance < 1e-3 * r.initial_distance
    assert r.max_real_eig == pytest.approx(-0.1)  # roots of s^2 + 0.2 s + 0.02
    # Delta = 5 s: (5.6) fails, no such equilibrium
    r5 = zero_speed_equilibria(TRIANGLE, 1, k_P, 5.0, k_I=k_I)
    assert not r5.holds and r5.xi is None


def test_proposition1_path_graph_with_end_leader():
    L = laplacian(4, [(0, 1), (1, 2), (2, 3)])
    # leader 0 has degree 1: (5.6) needs 1/k_P = 4 < Delta/2
    assert not zero_speed_equilibria(L, 1, 0.25, 7.9).holds
    r = zero_speed_equilibria(L, 1, 0.25, 8.5, k_I=0.02, level=-1)
    assert r.holds and r.attracted
    np.testing.assert_allclose(r.xi, [-8.5 + 4.0, -8.5, -8.5, -8.5])


def test_C8_characteristic_polynomial_of_A_eta():
    L = laplacian(4, [(0, 1), (1, 2), (2, 3), (0, 3), (0, 2)])
    k_P, k_I, nl = 0.3, 0.05, 2
    A, _, _ = quantized_closed_loop(L, nl, k_P, k_I, "partial")
    d = np.diag(L)
    poly = np.array([1.0])
    for i in range(nl):
        poly = np.polymul(poly, [1.0, k_P * d[i]])
    for i in range(nl, 4):
        poly = np.polymul(poly, [1.0, k_P * d[i], k_I * d[i]])
    np.testing.assert_allclose(
        np.sort_complex(np.linalg.eigvals(A)), np.sort_complex(np.roots(poly)), atol=1e-10
    )


def _q(v, Delta):
    return math.copysign(Delta * math.floor(abs(v) / Delta + 0.5), v)


def _euler(L, nl, k_P, k_I, Delta, xi, chi, t_final, h, law):
    # forward Euler on (5.2)/(5.10) with the right side written out per vehicle, plain floats
    n = len(xi)
    nbrs = [[j for j in range(n) if j != i and L[i][j] != 0.0] for i in range(n)]
    xi, chi = [float(v) for v in xi], [float(v) for v in chi]
    for _ in range(round(t_final / h)):
        q = [_q(v, Delta) for v in xi]
        own = q if law == "full" else xi
        u = [sum(own[i] - q[j] for j in nbrs[i]) for i in range(n)]
        new_xi = [xi[i] + h * (-k_P * u[i] + (1.0 if i < nl else chi[i - nl])) for i in range(n)]
        chi = [chi[i - nl] - h * k_I * u[i] for i in range(nl, n)]
        xi = new_xi
    return np.array(xi), np.array(chi)


@pytest.mark.parametrize("law", ["partial", "full"])
def test_event_exact_integration_matches_fine_euler(law):
    xi0, chi0 = [0.0, 3.0, -2.0], [1.2, 0.9]
    traj = simulate_quantized_coordination(TRIANGLE, 1, 0.1, 0.01, 1.0, xi0, chi0, 20.0, law=law)
    assert traj.n_jumps > 20
    assert traj.t[-1] == pytest.approx(20.0)
    xi_e, chi_e = _euler(TRIANGLE, 1, 0.1, 0.01, 1.0, xi0, chi0, 20.0, 2.5e-4, law)
    # Euler is first order across the jumps: about 1e-4 at this step
    np.testing.assert_allclose(traj.xi[-1], xi_e, atol=5e-4)
    np.testing.assert_allclose(traj.chi[-1], chi_e, atol=5e-5)
    # the exact integration does not depend on its output step
    fine = simulate_quantized_coordination(
        TRIANGLE, 1, 0.1, 0.01, 1.0, xi0, chi0, 20.0, law=law, dt=0.005
    )
    assert fine.n_jumps == traj.n_jumps
    np.testing.assert_allclose(fine.xi[-1], traj.xi[-1], atol=1e-10)


def test_lemma6_zero_is_an_equilibrium_of_the_fully_quantized_law():
    # xi = (xi0 + t) 1, chi = 1 solves (5.10) for any Delta and graph
    traj = simulate_quantized_coordination(
        TRIANGLE, 1, 0.1, 0.01, 5.0, [1.3] * 3, [1.0, 1.0], 40.0, law="full"
    )
    np.testing.assert_allclose(traj.xi, (1.3 + traj.t)[:, None] * np.ones(3), atol=1e-9)
    np.testing.assert_allclose(traj.chi, 1.0, atol=1e-12)


def test_bad_input_names_the_variable():
    with pytest.raises(ValueError, match="Delta"):
        quantizer(1.0, 0.0)
    with pytest.raises(ValueError, match="connected"):
        zero_speed_equilibria(laplacian(3, [(0, 1)]), 1, 0.1, 12.0)
    with pytest.raises(ValueError, match="law"):
        quantized_closed_loop(TRIANGLE, 1, 0.1, 0.01, "half")

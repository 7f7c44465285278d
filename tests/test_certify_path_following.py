"""Closed forms of Chapter 3 / Theorem 1 against independent computations (Appendix C.1, C.5)."""

import math

import numpy as np
import pytest
import scipy.linalg

from analysis.certify.path_following import (
    alignment_bound_c2,
    in_domain_pf,
    k_ell_tilde,
    lambda_pf,
    lemma1_matrices,
    max_rate_tracking_error,
    path_following_design_margin,
    path_following_rate,
    pf_ultimate_bounds,
    pf_ultimate_level,
    psi,
    rate_tracking_error,
    theorem1_c1_upper_bound,
    theorem1_d_lower_bound,
)


def _random_params(rng, n):
    for _ in range(n):
        c = rng.uniform(0.05, 0.7)
        c1 = rng.uniform(5.0, 200.0)
        d = rng.uniform(10.0, 400.0)
        v_min = rng.uniform(5.0, 25.0)
        v_max = v_min + rng.uniform(0.0, 20.0)
        k_ell = rng.uniform(0.01, 2.0)
        k_R = rng.uniform(0.01, 5.0)
        yield k_ell, k_R, d, c, c1, v_min, v_max


def _rot_z(angle):
    ca, sa = np.cos(angle), np.sin(angle)
    return np.array([[ca, -sa, 0.0], [sa, ca, 0.0], [0.0, 0.0, 1.0]])


def test_eq_3_5_large_k_ell_gives_speed_term():
    d, c, c1, v_min = 125.0, 0.5, 40.0, 18.0
    assert k_ell_tilde(1e3, d, c, c1, v_min) == pytest.approx(v_min / math.sqrt(125**2 + 20**2))
    assert k_ell_tilde(0.01, d, c, c1, v_min) == 0.01


def test_eq_3_6_large_gains_hand_case():
    # k_ell large: k~ = v_min/(d^2+c^2c1^2)^(1/2) = 18/sqrt(125^2+20^2); then (3.6) by hand
    k_ell, k_R, d, c, c1, v_min, v_max = 1e3, 0.5, 125.0, 0.5, 40.0, 18.0, 32.0
    kt = 18.0 / math.sqrt(125.0**2 + 20.0**2)
    a = 0.5 * 0.75
    cross = 4 * 0.75 * 32.0**2 / (40.0**2 * 0.5**2)
    expected = 0.5 * (kt + a) - 0.5 * math.sqrt((kt - a) ** 2 + cross)
    assert path_following_rate(k_ell, k_R, d, c, c1, v_min, v_max) == pytest.approx(expected)


def test_lemma1_matrix_smallest_generalized_eigenvalue_is_eq_3_6():
    """(3.6) is the largest lambda with M >= lambda W for the 2x2 matrices of Appendix C.1."""
    rng = np.random.default_rng(7)
    for k_ell, k_R, d, c, c1, v_min, v_max in _random_params(rng, 200):
        kt = min(k_ell, v_min / math.sqrt(d * d + c * c * c1 * c1))
        off = -v_max / (c1**2 * (1 - 2 * c * c))
        M = np.array([[k_R, off], [off, kt / c1**2]])
        W = np.diag([1 / (1 - c * c), 1 / c1**2])
        w_half = np.diag(1 / np.sqrt(np.diag(W)))
        lam_eigh = np.linalg.eigvalsh(w_half @ M @ w_half)[0]
        lam_gen = scipy.linalg.eigh(M, W, eigvals_only=True)[0]
        lam = path_following_rate(k_ell, k_R, d, c, c1, v_min, v_max)
        scale = max(abs(lam_eigh), k_R, kt)
        assert lam == pytest.approx(lam_eigh, abs=1e-10 * scale)
        assert lam == pytest.approx(lam_gen, abs=1e-8 * scale)
        M2, W2 = lemma1_matrices(k_ell, k_R, d, c, c1, v_min, v_max)
        np.testing.assert_allclose(M2, M)
        np.testing.assert_allclose(W2, W)
        # M - lam W is positive semidefinite and singular
        assert np.linalg.eigvalsh(M - lam * W)[0] == pytest.approx(0.0, abs=1e-9 * scale / c1**2)


def test_eq_3_4_holds_exactly_when_rate_is_positive():
    rng = np.random.default_rng(11)
    seen = set()
    for p in _random_params(rng, 400):
        lhs, rhs = path_following_design_margin(*p)
        lam = path_following_rate(*p)
        if abs(lhs - rhs) > 1e-9 * rhs:
            assert (lhs > rhs) == (lam > 0)
            seen.add(lhs > rhs)
    assert seen == {True, False}


def test_chapter3_gains_rate_hand_value():
    # Section 3.3 gains with v in 18..32 m/s; c = 0.3, c1 = 300 m (a design choice, not thesis)
    lam = path_following_rate(0.2, 0.5, 125.0, 0.3, 300.0, 18.0, 32.0)
    kt = min(0.2, 18.0 / math.sqrt(125**2 + 90**2))
    a = 0.5 * 0.91
    expected = 0.5 * (kt + a) - 0.5 * math.sqrt(
        (kt - a) ** 2 + 4 * 0.91 * 32**2 / (300**2 * 0.82**2)
    )
    assert lam == pytest.approx(expected)
    assert lam > 0
    # with c = 0.5, c1 = 100 m the same gains violate (3.4) and no rate is guaranteed
    lhs, rhs = path_following_design_margin(0.2, 0.5, 125.0, 0.5, 100.0, 18.0, 32.0)
    assert lhs < rhs
    assert path_following_rate(0.2, 0.5, 125.0, 0.5, 100.0, 18.0, 32.0) < 0


def test_domain_eq_3_7_with_rotations_and_offsets():
    c, c1 = 0.5, 40.0
    # Psi(rot_z(a)) = (1 - cos a)/2 = sin^2(a/2)
    a = 2 * math.asin(0.3)  # Psi = 0.09
    R = _rot_z(a)
    assert psi(R) == pytest.approx(0.09)
    # Psi + |p|^2/c1^2 <= 0.25 -> |p| <= 40 sqrt(0.16) = 16
    assert in_domain_pf([0.0, 15.9, 0.0], R, c, c1)
    assert not in_domain_pf([0.0, 0.0, 16.1], R, c, c1)
    P = np.array([[0.0, 15.9, 0.0], [0.0, 0.0, 16.1], [0.0, 0.0, 0.0]])
    Rs = np.stack([R, R, _rot_z(2 * math.asin(0.51))])
    np.testing.assert_array_equal(in_domain_pf(P, Rs, c, c1), [True, False, False])


def _b1D(pF, d):
    # Eq. (2.7) in frame {F}: t = e1, n1 = e2, n2 = e3
    y, z = pF[1], pF[2]
    return np.array([d, -y, -z]) / math.sqrt(d * d + y * y + z * z)


def test_c2_eq_C37_bounds_w1_dot_t_in_domain():
    """Sample (p_F, w1) in Omega_pf; w1 . t never drops below c2, and the bound is attained."""
    rng = np.random.default_rng(3)
    for _ in range(20):
        c = rng.uniform(0.1, 0.65)
        c1 = rng.uniform(5.0, 100.0)
        d = theorem1_d_lower_bound(c, c1) * rng.uniform(1.0, 3.0)
        c2 = alignment_bound_c2(d, c, c1)
        worst = np.inf
        for _ in range(300):
            # split the level c^2 between Psi and |p_F|^2/c1^2
            s = rng.uniform()
            r = c1 * math.sqrt(s) * c
            Psi = (1 - s) * c * c
            u = rng.normal(size=3)
            pF = r * u / np.linalg.norm(u)
            b1 = _b1D(pF, d)
            # w1 at angle psi_e from b1D with cos psi_e = 1 - 2 Psi
            ang = math.acos(1 - 2 * Psi)
            v = rng.normal(size=3)
            v -= v @ b1 * b1
            v /= np.linalg.norm(v)
            w1 = math.cos(ang) * b1 + math.sin(ang) * v
            worst = min(worst, w1[0])
        assert worst >= c2 - 1e-12
        # corner of the box |p_F| = c c1, Psi = c^2, coplanar and turning away: equals c2
        th = math.atan2(c * c1, d)
        ps = math.acos(1 - 2 * c * c)
        assert math.cos(th + ps) == pytest.approx(c2, rel=1e-12, abs=1e-12)


def test_eq_4_16_d_bound_is_sufficient_for_c2_positive():
    c, c1 = 0.5, 40.0
    d416 = theorem1_d_lower_bound(c, c1)
    assert d416 == pytest.approx(2 * math.sqrt(0.75) * 20.0 / 0.5)
    assert alignment_bound_c2(d416 * 1.0001, c, c1) > 0
    # c2 = 0 exactly at d* = 2 c^2 c1 (1-c^2)^(1/2) / (1-2c^2) = c d416
    assert alignment_bound_c2(c * d416, c, c1) == pytest.approx(0.0, abs=1e-12)
    assert theorem1_c1_upper_bound(125.0, 0.5) == 125.0


def test_eq_3_8_bound_puts_ultimate_set_on_domain_boundary():
    c, c1, dl = 0.3, 300.0, 0.3
    lam = path_following_rate(0.2, 0.5, 125.0, c, c1, 18.0, 22.0)
    assert lam > 0
    g_max = max_rate_tracking_error(lam, c, dl)
    # Omega_b of Appendix C.2 touches Omega_pf exactly when gamma_omega equals (3.8)
    assert pf_ultimate_level(g_max, lam, c, dl) == pytest.approx(c * c)
    assert pf_ultimate_level(0.5 * g_max, lam, c, dl) == pytest.approx(0.25 * c * c)


def test_remark7_ultimate_bounds_hand_case():
    gq, gr = 0.03, 0.04
    g = rate_tracking_error(gq, gr)
    assert g == pytest.approx(0.05)
    lam, c, c1, dl = 0.02, 0.6, 50.0, 0.5
    e_R, p_F = pf_ultimate_bounds(g, lam, c, c1, dl)
    assert e_R == pytest.approx(0.8 * 0.05 / (2 * 0.02 * 0.5))
    assert p_F == pytest.approx(50.0 * e_R)
    assert lambda_pf(lam, dl) == pytest.approx(0.01)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(c=0.75), "c"),
        (dict(k_R=-1.0), "k_R"),
        (dict(v_min=30.0, v_max=20.0), "v_min"),
        (dict(c1=0.0), "c1"),
    ],
)
def test_bad_input_names_the_variable(kwargs, name):
    p = dict(k_ell=0.2, k_R=0.5, d=125.0, c=0.5, c1=40.0, v_min=18.0, v_max=32.0)
    p.update(kwargs)
    with pytest.raises(ValueError, match=name):
        path_following_rate(**p)

"""Guidance laws: (3.1)-(3.2) on SO(3), the speed command (4.2), PI consensus (4.4), anti-windup."""

from __future__ import annotations

import math

import numpy as np
import pytest

from analysis.geometry import exp_so3, hat
from analysis.guidance.coordination import anti_windup_step, speed_command
from analysis.guidance.path_following import (
    approach_frame,
    attitude_error,
    path_following_errors,
    path_following_law,
)
from analysis.paths import path_from_segments

D = 125.0


@pytest.fixture(scope="module")
def helix():
    # climbing helix: k1 and k2 both non-zero in the parallel-transport frame
    return path_from_segments(
        [0.0, 0.0, -300.0],
        0.0,
        math.atan2(150.0, 400.0 * math.pi),
        [{"kind": "helix", "radius": 200.0, "turns": 1.0, "climb": 150.0}],
    )


def _errors(path, ell, pos, R):
    return path_following_errors(pos, R, path.position(ell), path.frame(ell), D)


# -- independent reference forms of (2.6), the derivative of (2.7) and (3.1)-(3.2) ------------


def approach_frame_rate(p_F, p_F_dot, d):
    """{omega_D/F}_D by differentiating R_D^F (2.7) numerically along p_F_dot."""
    h = 1e-6
    Rp, Rm = approach_frame(p_F + h * p_F_dot, d), approach_frame(p_F - h * p_F_dot, d)
    W = approach_frame(p_F, d).T @ (Rp - Rm) / (2 * h)
    return np.array([W[2, 1], W[0, 2], W[1, 0]])


def position_error_rate(ell_dot, k1, k2, p_F, v, R_W_F):
    """(2.6) with numpy's cross product: -ell_dot t - omega_F/I x p_F + v w1."""
    w = np.array([0.0, -k2 * ell_dot, k1 * ell_dot])
    return -ell_dot * np.array([1.0, 0, 0]) - np.cross(w, p_F) + v * R_W_F[:, 0]


def reference_commands(path, ell, pos, R, v, k_ell=0.2, k_R=0.5):
    """(ell_dot, [q_c, r_c]) of (3.1)-(3.2) written with matrices, as printed in the thesis."""
    R_F = path.frame(ell)
    p_F, R_t = _errors(path, ell, pos, R)
    R_W_F = R_F.T @ R
    ld = (v * R_W_F[:, 0] + k_ell * p_F) @ np.array([1.0, 0, 0])
    k1, k2 = path.k1k2(ell)
    pd = position_error_rate(ld, k1, k2, p_F, v, R_W_F)
    w_FI = np.array([0.0, -k2 * ld, k1 * ld])
    w_DF = approach_frame_rate(p_F, pd, D)
    R_DF = approach_frame(p_F, D)
    ff = (R_t.T @ (R_DF.T @ w_FI + w_DF))[1:]
    return ld, ff - 2 * k_R * attitude_error(R_t)


def _commands(path, ell, pos, R, v, k_ell=0.2, k_R=0.5):
    """(ell_dot, [q_c, r_c]) of the compiled law."""
    p_F, _ = _errors(path, ell, pos, R)
    k1, k2 = path.k1k2(ell)
    out = path_following_law(p_F, path.frame(ell).T @ R, v, float(k1), float(k2), k_ell, k_R, D)
    return out[0], np.array(out[1:3])


def test_compiled_law_matches_the_matrix_form_of_eqs_3_1_and_3_2(helix):
    rng = np.random.default_rng(1)
    for _ in range(20):
        ell = rng.uniform(50, helix.length - 50)
        pos = helix.position(ell) + rng.normal(0, 60, 3)
        R = exp_so3(rng.normal(0, 0.8, 3)) @ helix.frame(ell)
        ld, qr = _commands(helix, ell, pos, R, 23.0)
        ld_ref, qr_ref = reference_commands(helix, ell, pos, R, 23.0)
        assert ld == pytest.approx(ld_ref, rel=1e-12)
        np.testing.assert_allclose(qr, qr_ref, rtol=1e-6, atol=1e-9)
        p_F, R_t = _errors(helix, ell, pos, R)
        k1, k2 = helix.k1k2(ell)
        out = path_following_law(
            p_F, helix.frame(ell).T @ R, 23.0, float(k1), float(k2), 0.2, 0.5, D
        )
        np.testing.assert_allclose(out[3:5], attitude_error(R_t), atol=1e-15)
        assert out[5] == pytest.approx(0.5 * (1 - R_t[0, 0]), abs=1e-15)


def test_position_error_rate_matches_eq_2_6_by_differentiation(helix):
    """p_F(t) = R_F^T (p_I - p_d(ell)) differentiated along a straight flight with ell_dot."""
    rng = np.random.default_rng(2)
    for _ in range(10):
        ell = rng.uniform(100, helix.length - 100)
        pos = helix.position(ell) + rng.normal(0, 40, 3)
        R = exp_so3(rng.normal(0, 1, 3))
        v, ld, h = 22.0, 19.0, 1e-4

        def p_F(s, ell=ell, ld=ld, pos=pos, R=R, v=v):
            return _errors(helix, ell + ld * s, pos + v * R[:, 0] * s, R)[0]

        k1, k2 = helix.k1k2(ell)
        R_W_F = helix.frame(ell).T @ R
        got = position_error_rate(ld, k1, k2, p_F(0.0), v, R_W_F)
        np.testing.assert_allclose(got, (p_F(h) - p_F(-h)) / (2 * h), rtol=1e-6, atol=1e-6)


def test_psi_dot_is_minus_2_k_R_e_R_squared_under_ideal_rate_tracking(helix):
    """docs/thesis-errata.md R4: with (3.1) and (3.2) flown exactly, dPsi/dt = -2 k_R |e_R|^2."""
    rng = np.random.default_rng(3)
    k_R = 0.5
    checked = 0
    for _ in range(20):
        ell = rng.uniform(100, helix.length - 100)
        pos = helix.position(ell) + rng.normal(0, 50, 3)
        R = exp_so3(rng.normal(0, 0.6, 3)) @ helix.frame(ell)
        v, p_roll = 21.0, rng.normal(0, 0.2)  # the roll rate is free: it does not move w1
        ld, qr = _commands(helix, ell, pos, R, v, k_R=k_R)
        omega = np.array([p_roll, qr[0], qr[1]])
        h = 1e-4

        def psi(s, ell=ell, ld=ld, pos=pos, R=R, omega=omega, v=v):
            Rs = R @ exp_so3(omega * s)
            # position to second order: v int_0^s R exp(tau hat w) e1 dtau
            ps = pos + v * (R @ (np.eye(3) * s + 0.5 * s * s * hat(omega)))[:, 0]
            return 0.5 * (1.0 - _errors(helix, ell + ld * s, ps, Rs)[1][0, 0])  # Psi (2.8)

        e = attitude_error(_errors(helix, ell, pos, R)[1])
        expected = -2.0 * k_R * float(e @ e)
        got = (psi(h) - psi(-h)) / (2 * h)
        assert got == pytest.approx(expected, rel=1e-5, abs=1e-10)
        checked += expected < -1e-4
    assert checked >= 10  # most draws have a real attitude error


def test_rate_commands_vanish_on_the_path_of_a_straight_line():
    path = path_from_segments([0.0, 0.0, -100.0], 0.0, 0.0, [{"kind": "line", "length": 500.0}])
    ld, qr = _commands(path, 200.0, path.position(200.0), path.frame(200.0), 20.0)
    assert ld == pytest.approx(20.0)
    np.testing.assert_allclose(qr, 0.0, atol=1e-15)


def test_rate_commands_on_an_arc_are_the_turn_rate_feedforward():
    """On a level arc of radius R flown at v on the path, r_c = v / R (coordinated turn)."""
    path = path_from_segments(
        [0.0, 0.0, -100.0], 0.0, 0.0, [{"kind": "arc", "radius": 250.0, "angle": math.pi}]
    )
    ell = 300.0
    ld, qr = _commands(path, ell, path.position(ell), path.frame(ell), 25.0)
    assert ld == pytest.approx(25.0)
    np.testing.assert_allclose(qr, [0.0, 25.0 / 250.0], atol=1e-9)


def test_speed_command_inverts_the_coordination_dynamics():
    """(4.2) makes xi_dot = ell_dot / v_d = u_coord at the kinematic level (4.3)."""
    rng = np.random.default_rng(4)
    for _ in range(20):
        u, vd = rng.uniform(0.8, 1.2), rng.uniform(18, 30)
        x_F, w1t = rng.normal(0, 30), rng.uniform(0.3, 1.0)
        v_c = speed_command(u, vd, x_F, w1t, 0.2, 0.1)
        ell_dot = v_c * w1t + 0.2 * x_F  # (3.1) with v = v_c
        assert ell_dot / vd == pytest.approx(u, rel=1e-13)
    # w1 . t saturated below (Sec. 4.3)
    assert speed_command(1.0, 20.0, 0.0, -0.5, 0.2, 0.1) == pytest.approx(20.0 / 0.1)


def test_anti_windup_filter_is_the_exact_step_of_a_over_s_plus_a():
    z, a, dt = 0.0, 1.0, 0.01
    for _ in range(100):
        z = anti_windup_step(z, 2.0, a, dt)
    assert z == pytest.approx(2.0 * (1 - math.exp(-1.0)), rel=1e-12)

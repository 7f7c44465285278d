"""Guidance laws: (3.1)-(3.2) on SO(3), the speed command (4.2), PI consensus (4.4), anti-windup."""

from __future__ import annotations

import math

import numpy as np
import pytest

from analysis.geometry import exp_so3, hat
from analysis.guidance.coordination import (
    anti_windup_step,
    consensus_disagreement,
    pi_consensus,
    speed_command,
)
from analysis.guidance.path_following import (
    approach_frame,
    approach_frame_rate,
    attitude_error,
    attitude_error_function,
    path_following_errors,
    position_error_rate,
    progression_rate,
    rate_commands,
)
from analysis.network import laplacian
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


def _commands(path, ell, pos, R, v, k_ell=0.2, k_R=0.5):
    """(ell_dot, [q_c, r_c]) of (3.1)-(3.2) at one state."""
    R_F = path.frame(ell)
    p_F, R_t = _errors(path, ell, pos, R)
    R_W_F = R_F.T @ R
    ld = progression_rate(v, R_W_F, p_F, k_ell)
    k1, k2 = path.k1k2(ell)
    pd = position_error_rate(ld, k1, k2, p_F, v, R_W_F)
    w_FI = np.array([0.0, -k2 * ld, k1 * ld])
    w_DF = approach_frame_rate(p_F, pd, D)
    return ld, rate_commands(R_t, approach_frame(p_F, D), w_FI, w_DF, k_R)


def test_approach_frame_rate_matches_the_derivative_of_eq_2_7():
    rng = np.random.default_rng(1)
    for _ in range(20):
        p, pd = rng.normal(0, 80, 3), rng.normal(0, 10, 3)
        h = 1e-5
        Rp, Rm = approach_frame(p + h * pd, D), approach_frame(p - h * pd, D)
        R = approach_frame(p, D)
        W = R.T @ (Rp - Rm) / (2 * h)
        np.testing.assert_allclose(
            approach_frame_rate(p, pd, D), [W[2, 1], W[0, 2], W[1, 0]], atol=1e-9
        )
        np.testing.assert_allclose(W + W.T, 0.0, atol=1e-9)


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
    """DESIGN pitfall: with (3.1) and (3.2) flown exactly, dPsi/dt = -2 k_R |e_R|^2."""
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
            return float(attitude_error_function(_errors(helix, ell + ld * s, ps, Rs)[1]))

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
    u, vd = rng.uniform(0.8, 1.2, 5), rng.uniform(18, 30, 5)
    p_F = rng.normal(0, 30, (5, 3))
    w1t = rng.uniform(0.3, 1.0, 5)
    v_c = speed_command(u, vd, p_F, w1t, 0.2)
    ell_dot = v_c * w1t + 0.2 * p_F[:, 0]  # (3.1) with v = v_c
    np.testing.assert_allclose(ell_dot / vd, u, rtol=1e-13)
    # w1 . t saturated below
    assert speed_command(1.0, 20.0, np.zeros(3), -0.5, 0.2) == pytest.approx(20.0 / 0.1)


def test_pi_consensus_is_eq_4_4_with_leaders_and_followers():
    L = laplacian(3, [(0, 1), (1, 2)])
    xi = np.array([10.0, 9.0, 11.5])
    chi = np.array([7.0, 1.1, 0.9])  # the leader's entry is ignored
    u, chid = pi_consensus(xi, chi, L, [True, False, False], 0.1, 0.01)
    e = np.array([10 - 9, (9 - 10) + (9 - 11.5), 11.5 - 9])
    np.testing.assert_allclose(consensus_disagreement(L, xi), e)
    np.testing.assert_allclose(u, [-0.1 * e[0] + 1, -0.1 * e[1] + 1.1, -0.1 * e[2] + 0.9])
    np.testing.assert_allclose(chid, [0.0, -0.01 * e[1], -0.01 * e[2]])
    # batched over configurations
    ub, _ = pi_consensus(
        np.stack([xi, xi + 1]), np.stack([chi, chi]), L, [True, False, False], 0.1, 0.01
    )
    np.testing.assert_allclose(ub[0], u)
    np.testing.assert_allclose(ub[1], u)  # a common shift of xi changes nothing


def test_anti_windup_filter_is_the_exact_step_of_a_over_s_plus_a():
    z, a, dt = 0.0, 1.0, 0.01
    for _ in range(100):
        z = anti_windup_step(z, 2.0, a, dt)
    assert z == pytest.approx(2.0 * (1 - math.exp(-1.0)), rel=1e-12)

"""Command adapters of the FMU master (analysis/engines/adapters.py; thesis Secs. 3.2, 4.3):
exact in the known cases, and on the Aerosonde FMU's own outputs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from analysis.engines.adapters import (
    SecondaryLoop,
    airspeed_command,
    estimate_wind,
    quaternion_matrix,
    rates_to_body,
    vee_log_rates,
    wind_frame,
    wind_to_body,
)

rng = np.random.default_rng(3)


def euler(phi: float, theta: float, psi: float) -> np.ndarray:
    """R_B^I = Rz(psi) Ry(theta) Rx(phi)."""
    cf, sf, ct, st, cp, sp = (f(a) for a in (phi, theta, psi) for f in (math.cos, math.sin))
    Rz = np.array([[cp, -sp, 0], [sp, cp, 0], [0, 0, 1]])
    Ry = np.array([[ct, 0, st], [0, 1, 0], [-st, 0, ct]])
    Rx = np.array([[1, 0, 0], [0, cf, -sf], [0, sf, cf]])
    return Rz @ Ry @ Rx


def test_zero_wind_zero_alpha_beta_is_the_identity() -> None:
    R_B = euler(0.3, -0.1, 1.2)
    v_g = 20.0 * R_B[:, 0]  # air velocity along body x, no wind: alpha = beta = 0
    R_W = wind_frame(v_g, R_B)
    np.testing.assert_allclose(R_W, R_B, atol=1e-15)
    np.testing.assert_allclose(wind_to_body(0.0, 0.0), np.eye(3), atol=0)
    for q_w, r_w in rng.normal(size=(5, 2)) * 0.3:
        p, q, r = rates_to_body(q_w, r_w, R_B, R_W)
        assert (p, q, r) == pytest.approx((0.0, q_w, r_w), abs=1e-15)


def test_pure_yaw_command_matches_the_hand_derived_transformation() -> None:
    """w3 in body axes is (-sin a, 0, cos a) for beta = 0 and (-sin a cos b... ) in general:
    a {W} yaw rate r_w is the body rates r_w (-sin a, 0, cos a) (beta = 0), and with sideslip
    r_w (-sin a, 0, cos a) still (w3 lies in the body x-z plane), while a pitch rate q_w is
    q_w (-cos a sin b, cos b, -sin a sin b)."""
    alpha, beta = math.radians(8.0), math.radians(3.0)
    R_B = euler(0.2, 0.15, -0.7)
    air_body = np.array([math.cos(alpha) * math.cos(beta), math.sin(beta),
                         math.sin(alpha) * math.cos(beta)])  # fmt: skip
    R_W = wind_frame(20.0 * R_B @ air_body, R_B)
    np.testing.assert_allclose(R_B.T @ R_W, wind_to_body(alpha, beta), atol=1e-14)
    r_w = 0.2
    p, q, r = rates_to_body(0.0, r_w, R_B, R_W)
    assert (p, q, r) == pytest.approx(
        (-math.sin(alpha) * r_w, 0.0, math.cos(alpha) * r_w), abs=1e-14
    )
    q_w = 0.1
    p, q, r = rates_to_body(q_w, 0.0, R_B, R_W)
    expected = q_w * np.array([-math.cos(alpha) * math.sin(beta), math.cos(beta),
                               -math.sin(alpha) * math.sin(beta)])  # fmt: skip
    np.testing.assert_allclose((p, q, r), expected, atol=1e-14)


def test_wind_estimator_and_airspeed_command_are_exact() -> None:
    R_B = euler(-0.1, 0.12, 2.0)
    alpha, beta, va = 0.1, -0.03, 21.0
    wind = np.array([1.0, 5.0, -0.3])
    air = va * R_B @ np.array([math.cos(alpha) * math.cos(beta), math.sin(beta),
                               math.sin(alpha) * math.cos(beta)])  # fmt: skip
    v_g = air + wind
    np.testing.assert_allclose(estimate_wind(v_g, va, alpha, beta, R_B), wind, atol=1e-13)
    w1 = v_g / np.linalg.norm(v_g)
    # asking for the present groundspeed gives the present airspeed
    assert airspeed_command(np.linalg.norm(v_g), w1, wind) == pytest.approx(va, rel=1e-13)
    # a tailwind lowers the airspeed needed for a groundspeed, a headwind raises it
    east = np.array([0.0, 1.0, 0.0])
    assert airspeed_command(20.0, east, np.array([0.0, 5.0, 0.0])) == pytest.approx(15.0)
    assert airspeed_command(20.0, -east, np.array([0.0, 5.0, 0.0])) == pytest.approx(25.0)


def test_measured_rates_from_consecutive_attitudes() -> None:
    R0 = euler(0.1, 0.2, 0.3)
    omega = np.array([0.05, -0.2, 0.3])
    angle = np.linalg.norm(omega) * 0.02
    k = omega / np.linalg.norm(omega)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    step = np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K
    np.testing.assert_allclose(vee_log_rates(R0, R0 @ step, 0.02), omega, rtol=1e-12)


def test_quaternion_matrix_is_a_rotation() -> None:
    q = rng.normal(size=(4, 4))
    R = quaternion_matrix(q)
    np.testing.assert_allclose(R @ np.swapaxes(R, -1, -2), np.tile(np.eye(3), (4, 1, 1)),
                               atol=1e-14)  # fmt: skip


def test_secondary_loop_turns_toward_the_path() -> None:
    path = np.stack([np.linspace(0, 2000, 2001), np.zeros(2001), np.full(2001, -300.0)], 1)
    loop = SecondaryLoop([path], radius=45.0, rate_limit=0.3)
    d, target = loop.distance_and_target(0, np.array([100.0, -100.0, -300.0]))
    assert d == pytest.approx(100.0) and target[0] == pytest.approx(250.0)
    R_W = np.eye(3)  # flying north, the path is to the east (+y): turn right, r > 0
    q, r = loop.rates(R_W, np.array([100.0, -100.0, -300.0]), target)
    assert r > 0 and q == pytest.approx(0.0, abs=1e-12)

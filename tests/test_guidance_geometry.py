"""Approach frame (2.7), attitude error e_R and the velocity frame of Section 2.2.2."""

from __future__ import annotations

import numpy as np
import pytest

from analysis.guidance.path_following import (
    approach_frame,
    attitude_error,
    path_following_errors,
    velocity_frame,
)


def _b_vectors(y, z, d):
    # (2.7) written with the basis vectors t, n1, n2 = e1, e2, e3 of {F}
    t, n1, n2 = np.eye(3)
    b1 = (d * t - y * n1 - z * n2) / np.sqrt(d * d + y * y + z * z)
    b2 = (y * t + d * n1) / np.sqrt(d * d + y * y)
    return np.stack([b1, b2, np.cross(b1, b2)], axis=-1)


@pytest.mark.parametrize("y,z", [(0.0, 0.0), (30.0, -12.0), (-400.0, 250.0)])
def test_approach_frame_matches_eq_2_7(y, z):
    R = approach_frame([5.0, y, z], 125.0)
    np.testing.assert_allclose(R, _b_vectors(y, z, 125.0), atol=1e-15)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-14)
    assert np.linalg.det(R) == pytest.approx(1.0)


def test_approach_direction_turns_towards_the_path():
    far = approach_frame([0.0, 1e6, 0.0], 50.0)[:, 0]
    assert abs(far[0]) < 1e-4 and far[1] < 0  # perpendicular to t, pointing back to the path
    np.testing.assert_allclose(approach_frame([0.0, 0.0, 0.0], 50.0), np.eye(3))


def test_attitude_error_is_zero_when_aligned_and_matches_entries():
    rng = np.random.default_rng(3)
    A = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    e = attitude_error(A)
    np.testing.assert_allclose(e, 0.5 * np.array([A[0, 2], -A[0, 1]]))
    np.testing.assert_allclose(attitude_error(np.eye(3)), 0.0)


def test_velocity_frame_is_a_rotation_with_w1_along_the_velocity():
    R = velocity_frame(np.deg2rad(90.0), np.deg2rad(10.0))
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-15)
    np.testing.assert_allclose(R[:, 0], [0.0, np.cos(0.1745329), -np.sin(0.1745329)], atol=1e-7)


def test_vehicle_on_path_and_aligned_has_zero_errors():
    R_F = velocity_frame(0.3, -0.1)  # any rotation serves as {F}
    p_F, R_t = path_following_errors([1.0, 2.0, 3.0], R_F, [1.0, 2.0, 3.0], R_F, 100.0)
    np.testing.assert_allclose(p_F, 0.0)
    np.testing.assert_allclose(R_t, np.eye(3), atol=1e-15)

"""Hat/vee maps (Appendix A), rotations and quaternions against independent computations."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from analysis.geometry import (
    exp_so3,
    hat,
    is_rotation,
    quaternion_to_rotation,
    rotation_about,
    rotation_to_quaternion,
    vee,
)

rng = np.random.default_rng(7)


def test_hat_is_cross_product_matrix_appendix_a():
    x, y = rng.normal(size=(2, 50, 3))
    np.testing.assert_allclose(hat(x) @ y[..., None], np.cross(x, y)[..., None], atol=1e-14)
    np.testing.assert_array_equal(hat(x), -np.swapaxes(hat(x), -1, -2))


def test_vee_inverts_hat_vectorized_over_leading_axes():
    x = rng.normal(size=(4, 5, 3))
    np.testing.assert_array_equal(vee(hat(x)), x)


def test_identity_a1_trace_of_m_hat_x():
    M = rng.normal(size=(20, 3, 3))
    x = rng.normal(size=(20, 3))
    lhs = np.trace(M @ hat(x), axis1=-2, axis2=-1)
    rhs = -np.sum(x * vee(M - np.swapaxes(M, -1, -2)), axis=-1)
    np.testing.assert_allclose(lhs, rhs, atol=1e-12)


def test_exp_so3_matches_scipy_rotvec_small_and_large_angles():
    phi = rng.normal(size=(100, 3)) * np.logspace(-9, 0.5, 100)[:, None]
    np.testing.assert_allclose(exp_so3(phi), Rotation.from_rotvec(phi).as_matrix(), atol=1e-14)


def test_rotation_about_z_quarter_turn_maps_north_to_east():
    R = rotation_about([0, 0, 2.0], np.pi / 2)
    np.testing.assert_allclose(R @ [1, 0, 0], [0, 1, 0], atol=1e-15)


def test_quaternion_of_axis_angle_is_cos_half_sin_half_axis():
    axis = np.array([1.0, -2.0, 0.5]) / np.linalg.norm([1.0, -2.0, 0.5])
    a = 1.234
    q = rotation_to_quaternion(rotation_about(axis, a))
    np.testing.assert_allclose(q, np.r_[np.cos(a / 2), np.sin(a / 2) * axis], atol=1e-15)


def test_quaternion_matrix_matches_scipy_scalar_last_convention():
    q = rng.normal(size=(200, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    R_ref = Rotation.from_quat(q[:, [1, 2, 3, 0]]).as_matrix()
    np.testing.assert_allclose(quaternion_to_rotation(q), R_ref, atol=1e-14)


def test_quaternion_round_trip_including_half_turns():
    R = Rotation.random(300, random_state=3).as_matrix()
    half = rotation_about(rng.normal(size=(50, 3)), np.pi)  # trace -1: the hard case
    R = np.concatenate([R, half])
    q = rotation_to_quaternion(R)
    assert np.all(q[:, 0] >= 0)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-15)
    np.testing.assert_allclose(quaternion_to_rotation(q), R, atol=1e-14)


def test_is_rotation_rejects_reflection_and_scaling():
    R = Rotation.random(10, random_state=1).as_matrix()
    assert np.all(is_rotation(R))
    assert is_rotation(np.eye(3)) is True
    assert not is_rotation(np.diag([1.0, 1.0, -1.0]))
    assert not is_rotation(1.001 * np.eye(3))


def test_bad_shapes_name_the_argument():
    with pytest.raises(ValueError, match="x must have shape"):
        hat([1.0, 2.0])
    with pytest.raises(ValueError, match=r"q must have shape"):
        quaternion_to_rotation([1.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="axis"):
        rotation_about([0.0, 0.0, 0.0], 1.0)

"""Path-following geometry of Section 2.2.2: the approach frame {D} (2.7) and attitude errors."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]


def approach_frame(p_F: ArrayLike, d: float) -> Array:
    """R_D^F of Eq. (2.7) for cross-track errors p_F = [x_F, y_F, z_F] (..., 3) in {F}.

    The columns are b1D, b2D, b3D resolved in {F}; b1D is the desired velocity direction.
    """
    if not d > 0:
        raise ValueError(f"d = {d!r}, but the characteristic distance must be > 0 (2.7)")
    p = np.asarray(p_F, dtype=float)
    y, z = p[..., 1], p[..., 2]
    r3 = np.sqrt(d * d + y * y + z * z)
    r2 = np.sqrt(d * d + y * y)
    R = np.empty(p.shape[:-1] + (3, 3))
    R[..., 0, 0], R[..., 0, 1], R[..., 0, 2] = d / r3, y / r2, z * d / (r3 * r2)
    R[..., 1, 0], R[..., 1, 1], R[..., 1, 2] = -y / r3, d / r2, -y * z / (r3 * r2)
    R[..., 2, 0], R[..., 2, 1], R[..., 2, 2] = -z / r3, 0.0, r2 / r3
    return R


def attitude_error(R_tilde: ArrayLike) -> Array:
    """e_R = 1/2 [R~13, -R~12] (Section 2.2.2), R~ = (R_D^F)^T R_W^F of shape (..., 3, 3)."""
    R = np.asarray(R_tilde, dtype=float)
    return 0.5 * np.stack([R[..., 0, 2], -R[..., 0, 1]], axis=-1)


def velocity_frame(heading: ArrayLike, flight_path_angle: ArrayLike) -> Array:
    """R_W^I of a wings-level velocity frame {W} in NED: w1 along the velocity, w2 horizontal.

    Heading psi is measured from North towards East; gamma > 0 climbs (altitude h = -z).
    """
    psi = np.asarray(heading, dtype=float)
    gam = np.asarray(flight_path_angle, dtype=float)
    cp, sp, cg, sg = np.cos(psi), np.sin(psi), np.cos(gam), np.sin(gam)
    w1 = np.stack([cg * cp, cg * sp, -sg], axis=-1)
    w2 = np.stack([-sp, cp, np.zeros_like(cp)], axis=-1)
    w3 = np.cross(w1, w2)
    return np.stack([w1, w2, w3], axis=-1)


def path_following_errors(
    position: ArrayLike, R_W_I: ArrayLike, p_target: ArrayLike, R_F_I: ArrayLike, d: float
) -> tuple[Array, Array]:
    """(p_F in {F}, R~ = (R_D^F)^T R_W^F) for a vehicle and its virtual target (Section 2.2.2)."""
    R_F_I = np.asarray(R_F_I, dtype=float)
    R_FT = np.swapaxes(R_F_I, -1, -2)
    diff = np.asarray(position, dtype=float) - np.asarray(p_target, dtype=float)
    p_F = np.einsum("...ij,...j->...i", R_FT, diff)
    R_W_F = R_FT @ np.asarray(R_W_I, dtype=float)
    R_tilde = np.swapaxes(approach_frame(p_F, d), -1, -2) @ R_W_F
    return p_F, R_tilde


def attitude_error_function(R_tilde: ArrayLike) -> Array:
    """Psi(R~) = 1/2 (1 - R~11), Eq. (2.8) in terms of the entries of R~."""
    return 0.5 * (1.0 - np.asarray(R_tilde, dtype=float)[..., 0, 0])


def progression_rate(v: ArrayLike, R_W_F: ArrayLike, p_F: ArrayLike, k_ell: float) -> Array:
    """ell_dot = (v w1 + k_ell p_F) . t, Eq. (3.1), with w1 = R_W^F e1 and t = e1 in {F}."""
    R = np.asarray(R_W_F, dtype=float)
    return np.asarray(v, dtype=float) * R[..., 0, 0] + k_ell * np.asarray(p_F, dtype=float)[..., 0]


def position_error_rate(
    ell_dot: ArrayLike, k1: ArrayLike, k2: ArrayLike, p_F: ArrayLike, v: ArrayLike, R_W_F: ArrayLike
) -> Array:
    """p_F_dot]_F = -ell_dot t - omega_F/I x p_F + v w1, Eq. (2.6), resolved in {F}.

    With {omega_F/I}_F = [0, -k2, k1] ell_dot (Sec. 2.2.2).
    """
    ld = np.asarray(ell_dot, dtype=float)
    p = np.asarray(p_F, dtype=float)
    w1 = np.asarray(R_W_F, dtype=float)[..., :, 0] * np.asarray(v, dtype=float)[..., None]
    a2, a3 = -np.asarray(k2) * ld, np.asarray(k1) * ld  # omega = [0, a2, a3]
    out = np.empty(np.broadcast_shapes(p.shape, w1.shape))
    out[..., 0] = w1[..., 0] - ld - (a2 * p[..., 2] - a3 * p[..., 1])
    out[..., 1] = w1[..., 1] - a3 * p[..., 0]
    out[..., 2] = w1[..., 2] + a2 * p[..., 0]
    return out


def approach_frame_rate(p_F: ArrayLike, p_F_dot: ArrayLike, d: float) -> Array:
    """{omega_D/F}_D, the angular velocity of {D} (2.7) relative to {F}, from (y_F_dot, z_F_dot).

    Differentiating (2.7) with r2 = (d^2 + y^2)^1/2, r3 = (d^2 + y^2 + z^2)^1/2 gives
    omega = [d z y_dot / (r2^2 r3), (r2^2 z_dot - y z y_dot) / (r2 r3^2), -d y_dot / (r2 r3)]
    (hat(omega) = (R_D^F)^T dR_D^F/dt; the components are b3.b2_dot, b1.b3_dot, b2.b1_dot).
    """
    p = np.asarray(p_F, dtype=float)
    pd = np.asarray(p_F_dot, dtype=float)
    y, z, yd, zd = p[..., 1], p[..., 2], pd[..., 1], pd[..., 2]
    r2sq = d * d + y * y
    r3sq = r2sq + z * z
    r2, r3 = np.sqrt(r2sq), np.sqrt(r3sq)
    out = np.empty(np.broadcast_shapes(p.shape, pd.shape))
    out[..., 0] = d * z * yd / (r2sq * r3)
    out[..., 1] = (r2sq * zd - y * z * yd) / (r2 * r3sq)
    out[..., 2] = -d * yd / (r2 * r3)
    return out


def rate_commands(
    R_tilde: ArrayLike,
    R_D_F: ArrayLike,
    omega_F_I: ArrayLike,
    omega_D_F: ArrayLike,
    k_R: float,
) -> Array:
    """[q_c, r_c] = Pi_R R~^T (R_F^D {omega_F/I}_F + {omega_D/F}_D) - 2 k_R e_R, Eq. (3.2).

    ``R_D_F`` is R_D^F of (2.7) (so R_F^D is its transpose), ``omega_F_I`` is resolved in {F}
    and ``omega_D_F`` in {D}; returns (..., 2).
    """
    Rt = np.asarray(R_tilde, dtype=float)
    w_D = np.einsum("...ji,...j->...i", np.asarray(R_D_F, dtype=float), omega_F_I)
    w_D = w_D + omega_D_F
    ff = np.einsum("...ji,...j->...i", Rt, w_D)[..., 1:]
    return ff - 2.0 * k_R * attitude_error(Rt)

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

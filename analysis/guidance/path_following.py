"""Path following on SO(3): the geometry of Section 2.2.2 (approach frame {D} (2.7), attitude
errors) and the control law (3.1)-(3.2) of one vehicle, compiled (numba) for the 100 Hz loop."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from analysis.kernels import kernel
from analysis.lanes import sqrt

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


@kernel(inline="always")
def path_following_law(
    p_F: NDArray[np.float64],
    R_W_F: NDArray[np.float64],
    v: float,
    k1: float,
    k2: float,
    k_ell: float,
    k_R: float,
    d: float,
) -> tuple[float, float, float, float, float, float]:
    """(ell_dot, q_c, r_c, e_R1, e_R2, Psi) of one vehicle: progression (3.1), rate commands
    (3.2), attitude error e_R = 1/2 [R~13, -R~12] and Psi = 1/2 (1 - R~11) (2.8).

    ``p_F`` (3,) is the position error in {F}, ``R_W_F`` (3, 3) = R_W^F, v the speed and k1, k2
    the path's normal development at ell. R_D^F is (2.7); {omega_D/F}_D comes from differentiating
    (2.7) along y_F_dot, z_F_dot of (2.6): with r2 = (d^2 + y^2)^1/2, r3 = (d^2 + y^2 + z^2)^1/2,
    omega_D/F = [d z y' / (r2^2 r3), (r2^2 z' - y z y') / (r2 r3^2), -d y' / (r2 r3)].

    The formula also runs on lanes (``path_following_law.py_func`` with indexable p_F, R_W_F of
    :class:`analysis.lanes.Lanes`), giving each lane the bits of the scalar kernel.
    """
    x, y, z = p_F[0], p_F[1], p_F[2]
    r2sq = d * d + y * y
    r3sq = r2sq + z * z
    r2, r3 = sqrt(r2sq), sqrt(r3sq)
    # R_D^F (2.7): D[k, a] is component k (in {F}) of b_aD; D[2, 1] = 0
    D00, D10, D20 = d / r3, -y / r3, -z / r3
    D01, D11 = y / r2, d / r2
    D02, D12, D22 = z * d / (r3 * r2), -y * z / (r3 * r2), r2 / r3
    R = R_W_F
    # the entries of R~ = (R_D^F)^T R_W^F that (2.8)-(3.2) use
    Rt00 = D00 * R[0, 0] + D10 * R[1, 0] + D20 * R[2, 0]
    Rt01 = D00 * R[0, 1] + D10 * R[1, 1] + D20 * R[2, 1]
    Rt02 = D00 * R[0, 2] + D10 * R[1, 2] + D20 * R[2, 2]
    Rt11 = D01 * R[0, 1] + D11 * R[1, 1]
    Rt12 = D01 * R[0, 2] + D11 * R[1, 2]
    Rt21 = D02 * R[0, 1] + D12 * R[1, 1] + D22 * R[2, 1]
    Rt22 = D02 * R[0, 2] + D12 * R[1, 2] + D22 * R[2, 2]
    ell_dot = v * R[0, 0] + k_ell * x  # (3.1): (v w1 + k_ell p_F) . t, t = e1 in {F}
    # (2.6): p_F_dot = -ell_dot t - omega_F/I x p_F + v w1, omega_F/I = [0, -k2, k1] ell_dot
    w2, w3 = -k2 * ell_dot, k1 * ell_dot
    yd = v * R[1, 0] - w3 * x
    zd = v * R[2, 0] + w2 * x
    # {omega_D/F}_D from the derivative of (2.7)
    om0 = d * z * yd / (r2sq * r3)
    om1 = (r2sq * zd - y * z * yd) / (r2 * r3sq)
    om2 = -d * yd / (r2 * r3)
    # R_F^D {omega_F/I}_F + {omega_D/F}_D, resolved in {D}
    wD0 = D10 * w2 + D20 * w3 + om0
    wD1 = D11 * w2 + om1
    wD2 = D12 * w2 + D22 * w3 + om2
    e1, e2 = 0.5 * Rt02, -0.5 * Rt01
    # (3.2): Pi_R R~^T (...) - 2 k_R e_R
    q_c = Rt01 * wD0 + Rt11 * wD1 + Rt21 * wD2 - 2.0 * k_R * e1
    r_c = Rt02 * wD0 + Rt12 * wD1 + Rt22 * wD2 - 2.0 * k_R * e2
    return ell_dot, q_c, r_c, e1, e2, 0.5 * (1.0 - Rt00)

"""SO(3) and so(3) helpers: hat/vee maps (Appendix A), rotations and unit quaternions.

All functions are vectorized over leading axes: a vector argument has shape (..., 3), a matrix
(..., 3, 3), a quaternion (..., 4). Quaternions are scalar-first ``[w, x, y, z]`` (Hamilton
convention); ``quaternion_to_rotation(q)`` returns the matrix R that maps components in the
rotated frame to components in the reference frame (e.g. R_W^I from the attitude quaternion of
{W} with respect to {I}, as in the FMU interface convention, docs/fmu-interface.md).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]


def _vec3(x: ArrayLike, name: str) -> Array:
    a = np.asarray(x, dtype=float)
    if a.ndim == 0 or a.shape[-1] != 3:
        raise ValueError(f"{name} must have shape (..., 3), got shape {a.shape}")
    return a


def _mat3(m: ArrayLike, name: str) -> Array:
    a = np.asarray(m, dtype=float)
    if a.ndim < 2 or a.shape[-2:] != (3, 3):
        raise ValueError(f"{name} must have shape (..., 3, 3), got shape {a.shape}")
    return a


def hat(x: ArrayLike) -> Array:
    """Skew-symmetric matrix of x, so that hat(x) @ y == cross(x, y) (Appendix A)."""
    v = _vec3(x, "x")
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1] = -v[..., 2]
    out[..., 0, 2] = v[..., 1]
    out[..., 1, 0] = v[..., 2]
    out[..., 1, 2] = -v[..., 0]
    out[..., 2, 0] = -v[..., 1]
    out[..., 2, 1] = v[..., 0]
    return out


def vee(M: ArrayLike) -> Array:
    """Inverse of the hat map (Appendix A): [M32, M13, M21] of a skew-symmetric M.

    M is not checked for skew symmetry; for a general matrix use ``vee(M - M^T) / 2`` (the
    vector of its skew part), as in identity (A.1).
    """
    m = _mat3(M, "M")
    return np.stack([m[..., 2, 1], m[..., 0, 2], m[..., 1, 0]], axis=-1)


def is_rotation(R: ArrayLike, tol: float = 1e-9) -> bool | NDArray[np.bool_]:
    """True where R is in SO(3): ||R^T R - I||_max <= tol and |det R - 1| <= tol."""
    m = _mat3(R, "R")
    err = np.abs(np.swapaxes(m, -1, -2) @ m - np.eye(3)).max(axis=(-2, -1))
    ok = (err <= tol) & (np.abs(np.linalg.det(m) - 1.0) <= tol)
    return bool(ok) if np.ndim(ok) == 0 else ok


def exp_so3(phi: ArrayLike) -> Array:
    """Rotation exp(hat(phi)) by angle |phi| about phi/|phi| (Rodrigues' formula).

    Uses Taylor series for small angles so that the result is accurate to rounding for any phi.
    """
    p = _vec3(phi, "phi")
    th2 = np.sum(p * p, axis=-1)
    th = np.sqrt(th2)
    small = th < 1e-4
    ths = np.where(small, 1.0, th)
    a = np.where(small, 1.0 - th2 / 6.0 + th2 * th2 / 120.0, np.sin(ths) / ths)
    b = np.where(small, 0.5 - th2 / 24.0 + th2 * th2 / 720.0, (1.0 - np.cos(ths)) / ths**2)
    K = hat(p)
    return np.eye(3) + a[..., None, None] * K + b[..., None, None] * (K @ K)


def rotation_about(axis: ArrayLike, angle: ArrayLike) -> Array:
    """Right-handed rotation by ``angle`` (rad) about ``axis`` (any nonzero length).

    ``axis`` (..., 3) and ``angle`` (...) broadcast against each other.
    """
    ax = _vec3(axis, "axis")
    n = np.linalg.norm(ax, axis=-1, keepdims=True)
    if np.any(n == 0.0) or not np.all(np.isfinite(n)):
        raise ValueError("axis must be a finite nonzero vector")
    ang = np.asarray(angle, dtype=float)
    return exp_so3((ax / n) * ang[..., None])


def quaternion_to_rotation(q: ArrayLike) -> Array:
    """Rotation matrix of the unit quaternion q = [w, x, y, z] (q is normalized first).

    For the attitude quaternion of a frame {B} with respect to {I}, the result is R_B^I
    (columns: the axes of {B} resolved in {I}).
    """
    qa = np.asarray(q, dtype=float)
    if qa.ndim == 0 or qa.shape[-1] != 4:
        raise ValueError(f"q must have shape (..., 4) [w, x, y, z], got shape {qa.shape}")
    n = np.linalg.norm(qa, axis=-1, keepdims=True)
    if np.any(~np.isfinite(n)) or np.any(n < 1e-12):
        raise ValueError("q must be a finite nonzero quaternion [w, x, y, z]")
    w, x, y, z = np.moveaxis(qa / n, -1, 0)
    R = np.empty(qa.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - w * z)
    R[..., 0, 2] = 2 * (x * z + w * y)
    R[..., 1, 0] = 2 * (x * y + w * z)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - w * x)
    R[..., 2, 0] = 2 * (x * z - w * y)
    R[..., 2, 1] = 2 * (y * z + w * x)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def rotation_to_quaternion(R: ArrayLike) -> Array:
    """Unit quaternion [w, x, y, z] with w >= 0 of the rotation matrix R (Shepperd's method).

    The inverse of ``quaternion_to_rotation`` up to the sign of q (q and -q are the same
    rotation; the representative with w >= 0 is returned).
    """
    m = _mat3(R, "R")
    tr = m[..., 0, 0] + m[..., 1, 1] + m[..., 2, 2]
    diag = np.stack([tr, m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]], axis=-1)
    k = np.argmax(diag, axis=-1)
    # Four candidate formulas; each is well conditioned when its pivot is the largest.
    c0 = np.stack(
        [
            1 + tr,
            m[..., 2, 1] - m[..., 1, 2],
            m[..., 0, 2] - m[..., 2, 0],
            m[..., 1, 0] - m[..., 0, 1],
        ],
        axis=-1,
    )
    c1 = np.stack(
        [
            m[..., 2, 1] - m[..., 1, 2],
            1 + 2 * m[..., 0, 0] - tr,
            m[..., 0, 1] + m[..., 1, 0],
            m[..., 0, 2] + m[..., 2, 0],
        ],
        axis=-1,
    )
    c2 = np.stack(
        [
            m[..., 0, 2] - m[..., 2, 0],
            m[..., 0, 1] + m[..., 1, 0],
            1 + 2 * m[..., 1, 1] - tr,
            m[..., 1, 2] + m[..., 2, 1],
        ],
        axis=-1,
    )
    c3 = np.stack(
        [
            m[..., 1, 0] - m[..., 0, 1],
            m[..., 0, 2] + m[..., 2, 0],
            m[..., 1, 2] + m[..., 2, 1],
            1 + 2 * m[..., 2, 2] - tr,
        ],
        axis=-1,
    )
    cands = np.stack([c0, c1, c2, c3], axis=-2)
    q = np.take_along_axis(cands, k[..., None, None], axis=-2)[..., 0, :]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., :1] < 0, -q, q)

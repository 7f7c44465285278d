"""Time-critical coordination: speed command (4.2), PI consensus (4.4) and the anti-windup of
Section 4.3, vectorized over leading batch axes (configurations, vehicles last)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]

W1T_MIN = 0.1
"""Lower saturation of w1 . t in (4.2) (Sec. 4.3: "saturated below a certain (small) positive
value"); 0.1 keeps v_c finite for heading errors up to about 84 deg, beyond which the speed
saturation [v_min, v_max] governs anyway."""


def speed_command(
    u_coord: ArrayLike,
    v_d: ArrayLike,
    p_F: ArrayLike,
    w1_t: ArrayLike,
    k_ell: float,
    w1t_min: float = W1T_MIN,
) -> Array:
    """v_c = (u_coord v_d(xi) - k_ell p_F . t) / max(w1 . t, w1t_min), Eq. (4.2) and Sec. 4.3.

    ``p_F`` is (..., 3) in {F} (so p_F . t is its first component), ``w1_t`` = w1 . t.
    """
    den = np.maximum(np.asarray(w1_t, dtype=float), w1t_min)
    num = np.asarray(u_coord) * np.asarray(v_d) - k_ell * np.asarray(p_F, dtype=float)[..., 0]
    return num / den


def consensus_disagreement(L: ArrayLike, xi: ArrayLike) -> Array:
    """sum_{j in N_i} (xi_i - xi_j) = (L xi)_i for the Laplacian L (..., n, n) of the graph."""
    return np.einsum("...ij,...j->...i", np.asarray(L, dtype=float), np.asarray(xi, dtype=float))


def pi_consensus(
    xi: ArrayLike,
    chi_I: ArrayLike,
    L: ArrayLike,
    leader: ArrayLike,
    k_P: float,
    k_I: float,
) -> tuple[Array, Array]:
    """(u_coord, chi_I_dot) of the PI coordination law (4.4) for leaders and followers.

    Leaders (``leader`` True, real or virtual) get u = -k_P (L xi)_i + 1 and no integral state
    (chi_I_dot = 0); followers u = -k_P (L xi)_i + chi_I,i and chi_I_dot = -k_I (L xi)_i. The
    anti-windup term of Sec. 4.3 is added by the caller (see :func:`anti_windup_step`).
    """
    lead = np.asarray(leader, dtype=bool)
    e = consensus_disagreement(L, xi)
    u = -k_P * e + np.where(lead, 1.0, np.asarray(chi_I, dtype=float))
    return u, np.where(lead, 0.0, -k_I * e)


def anti_windup_step(z: ArrayLike, error: ArrayLike, bandwidth: float, dt: float) -> Array:
    """One step of G_aw(s) = a / (s + a) driven by sat(v_c) - v_c held over dt (Sec. 4.3).

    Exact for a held input: z+ = e^(-a dt) z + (1 - e^(-a dt)) error; the integral state
    receives k_aw z (the Sec. 4.4 choice G_aw = 1/(s + 1) is a = 1).
    """
    phi = math.exp(-bandwidth * dt)
    return phi * np.asarray(z, dtype=float) + (1.0 - phi) * np.asarray(error, dtype=float)

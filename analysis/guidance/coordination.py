"""Time-critical coordination of one vehicle: the speed command (4.2) and the anti-windup
filter of Section 4.3, compiled (numba) for the 100 Hz loop; the PI consensus (4.4) over the
fleet is :func:`analysis.engines.controller.control_tick`'s."""

from __future__ import annotations

import math

from numba import njit

W1T_MIN = 0.1
"""Lower saturation of w1 . t in (4.2) (Sec. 4.3: "saturated below a certain (small) positive
value"); 0.1 keeps v_c finite for heading errors up to about 84 deg, beyond which the speed
saturation [v_min, v_max] governs anyway."""


@njit(cache=True)
def speed_command(
    u_coord: float, v_d: float, x_F: float, w1_t: float, k_ell: float, w1t_min: float
) -> float:
    """v_c = (u_coord v_d(xi) - k_ell p_F . t) / max(w1 . t, w1t_min), Eq. (4.2) and Sec. 4.3;
    x_F = p_F . t is the along-track error."""
    return (u_coord * v_d - k_ell * x_F) / max(w1_t, w1t_min)


@njit(cache=True)
def anti_windup_step(z: float, error: float, bandwidth: float, dt: float) -> float:
    """One step of G_aw(s) = a / (s + a) driven by sat(v_c) - v_c held over dt (Sec. 4.3).

    Exact for a held input: z+ = e^(-a dt) z + (1 - e^(-a dt)) error; the integral state
    receives k_aw z (the Sec. 4.4 choice G_aw = 1/(s + 1) is a = 1).
    """
    phi = math.exp(-bandwidth * dt)
    return phi * z + (1.0 - phi) * error

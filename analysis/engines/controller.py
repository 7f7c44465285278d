"""One tick of the cooperative path-following controller for the whole fleet, as the 100 Hz
flight code runs it: measurements in, saturated commands and the next controller state out.

Both engines call :func:`control_tick` once per communication step with arrays of shape
(..., n) (leading axes: configurations). The controller states are discrete: the virtual-target
abscissa ell (3.1), the integral states chi_I (4.4) and the virtual vehicles' coordination
states are advanced by forward Euler over the tick, the anti-windup filter G_aw exactly for the
held input (Sec. 4.3); the commands are held over the tick by the plant (zero-order hold).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from analysis.engines.tables import (
    FleetTables,
    abscissa_of,
    coordination_states,
    desired_speed,
    sample_paths,
)
from analysis.guidance.coordination import anti_windup_step, pi_consensus, speed_command
from analysis.guidance.path_following import (
    approach_frame,
    approach_frame_rate,
    attitude_error,
    position_error_rate,
    progression_rate,
    rate_commands,
)

Array = NDArray[np.float64]


@dataclass(frozen=True)
class ControllerSetup:
    """Gains and limits of the fleet (per-vehicle arrays have shape (n,))."""

    tables: FleetTables
    k_ell: float
    k_R: float
    d: float
    k_P: float
    k_I: float
    k_aw: float
    aw_bandwidth: float
    rate_limit: float
    v_min: Array
    v_max: Array
    leader: NDArray[np.bool_]
    virtual: NDArray[np.bool_]
    coordinated: bool  # False: no network, each vehicle flies v_c = v_d(xi) (Chapter 3)


@dataclass
class ControllerState:
    """ell (virtual-target abscissa), chi_I, anti-windup filter output z and, for virtual
    vehicles, xi; arrays of shape (..., n)."""

    ell: Array
    chi_I: Array
    aw: Array
    xi_virtual: Array


def initial_controller_state(setup: ControllerSetup, shape: tuple[int, ...]) -> ControllerState:
    """Targets at the path starts (ell = 0, xi = 0), chi_I(0) = 1 (4.4), z = 0."""
    zeros = np.zeros(shape)
    return ControllerState(zeros.copy(), np.ones(shape), zeros.copy(), zeros.copy())


@dataclass(frozen=True)
class Measurement:
    """Plant outputs: position (..., n, 3) NED, R_W^I (..., n, 3, 3), speed v (..., n)."""

    position: Array
    R_W_I: Array
    v: Array


def control_tick(
    setup: ControllerSetup,
    state: ControllerState,
    meas: Measurement,
    L: Array,
    dt: float,
) -> tuple[Array, ControllerState, dict[str, Array]]:
    """Commands [q_cmd, r_cmd, v_cmd] (..., n, 3), the state after dt, and the tick's signals.

    ``L`` is the Laplacian (n, n) or (..., n, n) of the graph active at this tick: each
    vehicle's consensus term uses only its neighbours' xi (4.4). Virtual vehicles (Remark 12)
    get no plant commands (their rows are zero); their xi evolves as xi_dot = u_coord (4.3).
    """
    tab = setup.tables
    real = ~setup.virtual
    xi_real = coordination_states(tab, state.ell)
    xi = np.where(setup.virtual, state.xi_virtual, xi_real)
    path = sample_paths(tab, state.ell)
    R_FT = np.swapaxes(path.frame, -1, -2)
    p_F = np.einsum("...ij,...j->...i", R_FT, meas.position - path.position)
    R_W_F = R_FT @ meas.R_W_I
    R_D_F = approach_frame(p_F, setup.d)
    R_tilde = np.swapaxes(R_D_F, -1, -2) @ R_W_F
    ell_dot = progression_rate(meas.v, R_W_F, p_F, setup.k_ell)
    k1, k2 = path.k[..., 0], path.k[..., 1]
    p_F_dot = position_error_rate(ell_dot, k1, k2, p_F, meas.v, R_W_F)
    omega_F_I = np.stack([np.zeros_like(k1), -k2 * ell_dot, k1 * ell_dot], axis=-1)
    omega_D_F = approach_frame_rate(p_F, p_F_dot, setup.d)
    qr_c = rate_commands(R_tilde, R_D_F, omega_F_I, omega_D_F, setup.k_R)
    qr_cmd = np.clip(qr_c, -setup.rate_limit, setup.rate_limit)

    v_d = desired_speed(tab, xi)
    if setup.coordinated:
        u, chi_dot = pi_consensus(xi, state.chi_I, L, setup.leader, setup.k_P, setup.k_I)
        v_c = speed_command(u, v_d, p_F, R_W_F[..., 0, 0], setup.k_ell)
    else:
        u, chi_dot = np.ones_like(xi), np.zeros_like(xi)
        v_c = v_d
    v_cmd = np.clip(v_c, setup.v_min, setup.v_max)
    follower = ~setup.leader
    chi_dot = chi_dot + np.where(follower, setup.k_aw * state.aw, 0.0)
    aw = anti_windup_step(state.aw, v_cmd - v_c, setup.aw_bandwidth, dt)
    xi_dot = np.where(setup.virtual, u, ell_dot / v_d)
    ell_dot = np.where(setup.virtual, v_d * u, ell_dot)

    new = ControllerState(
        ell=np.where(real, state.ell + dt * ell_dot, state.ell),
        chi_I=state.chi_I + dt * chi_dot,
        aw=aw,
        xi_virtual=np.where(setup.virtual, state.xi_virtual + dt * u, state.xi_virtual),
    )
    if setup.virtual.any():  # a virtual vehicle's target sits where its xi puts it
        new.ell = np.where(setup.virtual, abscissa_of(tab, new.xi_virtual), new.ell)
    commands = np.concatenate([qr_cmd, v_cmd[..., None]], axis=-1)
    commands = np.where(setup.virtual[:, None], 0.0, commands)
    signals = {
        "ell": state.ell,
        "ell_dot": ell_dot,
        "p_F": p_F,
        "e_R": attitude_error(R_tilde),
        "Psi": 0.5 * (1.0 - R_tilde[..., 0, 0]),
        "xi": xi,
        "xi_dot": xi_dot,
        "chi_I": state.chi_I,
        "u_coord": u,
        "v_d": v_d,
        "q_c": qr_c[..., 0],
        "r_c": qr_c[..., 1],
        "v_c": v_c,
        "q_cmd": qr_cmd[..., 0],
        "r_cmd": qr_cmd[..., 1],
        "v_cmd": v_cmd,
        "target": path.position,
    }
    return commands, new, signals

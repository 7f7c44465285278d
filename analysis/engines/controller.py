"""One tick of the cooperative path-following controller for the whole fleet, as the 100 Hz
flight code runs it: measurements in, saturated commands and the next controller state out.

Both engines call ``control_tick`` (or ``control_tick_estimating``) once per communication step
with arrays of shape (B, n) (B configurations, n vehicles). The controller states are
discrete: the virtual-target abscissa ell (3.1), the integral states chi_I (4.4) and the
virtual vehicles' coordination states advance by forward Euler over the tick, the anti-windup
filter G_aw exactly for the held input (Sec. 4.3); the plant holds the commands over the tick
(zero-order hold). The per-vehicle laws are
:func:`analysis.guidance.path_following.path_following_law`, evaluated for every configuration
of a vehicle at once (:func:`analysis.engines.follow.follow`), and
:func:`analysis.guidance.coordination.speed_command`; the loop is compiled (numba).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import NDArray

from analysis.engines.follow import XI, follow
from analysis.engines.tables import FleetTables, abscissa, desired_speed
from analysis.guidance.coordination import (
    W1T_MIN,
    anti_windup_step,
    consensus_term,
    estimator_terms,
    speed_command,
)
from analysis.kernels import kernel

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
    quantizer: int = 0  # QUANTIZERS: 0 (4.4), 1 partially (5.1), 2 fully quantized (5.9)
    Delta: float = 1.0  # quantizer step (s)
    estimator: int = 0  # ESTIMATORS: 0 none, 1 hybrid, 2 edge snapping (Chapter 6)
    estimator_gains: Array = field(default_factory=lambda: np.zeros(7))  # see estimator_step
    T_mu: float = 5.0  # characteristic time of the link quality mu_ij (Sec. 6.1.2)

    def gains(self, dt: float) -> Array:
        """The scalar gains in the order the compiled tick reads them."""
        g = (self.k_ell, self.k_R, self.d, self.k_P, self.k_I, self.k_aw, self.aw_bandwidth)
        return np.array([*g, self.rate_limit, dt, W1T_MIN])

    @cached_property
    def tables_tuple(self) -> tuple:
        """The tables as the compiled lookups take them (built once)."""
        return self.tables.arrays()

    def compiled(self, dt: float) -> tuple:
        """The setup as ``control_tick`` (or ``control_tick_estimating``) takes it."""
        return (self.tables_tuple, self.gains(dt), self.v_min, self.v_max, self.leader,
                self.virtual, self.coordinated, self.quantizer, self.Delta, self.estimator,
                self.estimator_gains)  # fmt: skip


@dataclass
class ControllerState:
    """ell (virtual-target abscissa), chi_I, anti-windup filter output z and, for virtual
    vehicles, xi; arrays of shape (B, n), advanced in place by ``control_tick``. The Chapter 6
    estimators of vehicle i for vehicle j: ``estimators`` (B, n, n, 4) = [xi_hat, chi_hat,
    sigma, sigma_dot], the link record a_ij of the last T_mu (B, n, n, W) as a ring
    (``links``, ``link_sum``, position ``ring[0]``) and the link weights ``alpha`` (B, n, n)."""

    ell: Array
    chi_I: Array
    aw: Array
    xi_virtual: Array
    estimators: Array
    links: Array
    link_sum: Array
    ring: NDArray[np.intp]
    alpha: Array

    def arrays(self) -> tuple:
        """The state as ``control_tick`` (or ``control_tick_estimating``) takes it."""
        return (self.ell, self.chi_I, self.aw, self.xi_virtual, self.estimators, self.links,
                self.link_sum, self.ring, self.alpha)  # fmt: skip


def initial_controller_state(
    setup: ControllerSetup, shape: tuple[int, int], dt: float
) -> ControllerState:
    """Targets at the path starts (ell = 0, xi = 0), chi_I(0) = 1 (4.4), z = 0; estimators at
    xi_hat(0) = xi_i(0) = 0, chi_hat(0) = 1 (6.1), sigma = 0 (link off), no link record."""
    B, n = shape
    zeros = np.zeros(shape)
    m = B * n * n if setup.estimator else 0
    W = max(1, int(round(setup.T_mu / dt))) if setup.estimator else 1
    est = np.zeros((B, n, n, 4)) if m else np.zeros((0, 0, 0, 4))
    if m:
        est[..., 1] = 1.0
    links = np.zeros((B, n, n, W)) if m else np.zeros((0, 0, 0, 1))
    return ControllerState(zeros.copy(), np.ones(shape), zeros.copy(), zeros.copy(), est, links,
                           np.zeros((B, n, n)) if m else np.zeros((0, 0, 0)),
                           np.zeros(1, dtype=np.intp), np.zeros((B, n, n)) if m else
                           np.zeros((0, 0, 0)))  # fmt: skip


def _tick_loop_for(estimating: bool) -> Any:
    """The fleet's tick with or without the Chapter 6 estimators, ``estimating`` a constant of
    the function (a closure over a bool: numba caches each variant apart and compiles only the
    branch it takes)."""

    def _tick_loop(T, g, v_min, v_max, leader, virtual, coordinated, quantizer, Delta,
                   estimator, ep, ell, chi, aw, xiv, est, links, link_sum, ring, alpha, pos, R, v,
                   Ls, gidx, cmd, sig):  # fmt: skip
        k_ell, k_P, k_I, k_aw, a_aw, dt, w1t_min = g[0], g[3], g[4], g[5], g[6], g[8], g[9]
        B, n = ell.shape
        for i in range(n):  # (2.13), (3.1)-(3.2): every configuration of vehicle i
            follow(T, i, virtual[i], g, ell, xiv, chi, pos, R, v, sig)
        for b in range(B):
            L = Ls[gidx[b]]
            xi = sig[b, :, XI]  # the configuration's coordination states (2.13)
            for i in range(n):
                s = sig[b, i]
                v_d = desired_speed(T, i, xi[i])
                if coordinated:  # (4.4), or (5.1)/(5.9) with quantized neighbours' states
                    e = consensus_term(L[i], xi, i, quantizer, Delta)
                    ext = 0.0  # Sec. 6.1.2: sum over S_i of alpha_ij (xi_i - xi_hat_j^i)
                    if estimating:
                        ext = estimator_terms(L[i], xi, i, est[b, i], links[b, i], link_sum[b, i],
                                              alpha[b, i], ring[0], ep, estimator, dt)  # fmt: skip
                    u = -k_P * e - ep[0] * ext + (1.0 if leader[i] else chi[b, i])
                    chi_dot = 0.0 if leader[i] else -k_I * e - ep[1] * ext + k_aw * aw[b, i]
                    v_c = speed_command(u, v_d, s[5], s[18], k_ell, w1t_min)  # (4.2)
                else:  # Chapter 3: no coordination, the vehicle flies its desired speed
                    u, chi_dot, v_c = 1.0, 0.0, v_d
                v_cmd = min(max(v_c, v_min[i]), v_max[i])
                if not leader[i]:
                    aw[b, i] = anti_windup_step(aw[b, i], v_cmd - v_c, a_aw, dt)
                chi[b, i] += dt * chi_dot
                s[14], s[15], s[18], s[21] = u, v_d, v_c, v_cmd
                if virtual[i]:  # Remark 12: xi_dot = u_coord, the target sits where xi puts it
                    s[1], s[12] = v_d * u, u
                    xiv[b, i] += dt * u
                    ell[b, i] = abscissa(T, i, xiv[b, i])
                    cmd[b, i, 0] = cmd[b, i, 1] = cmd[b, i, 2] = 0.0
                else:
                    s[12] = s[1] / v_d
                    ell[b, i] += dt * s[1]
                    cmd[b, i, 0], cmd[b, i, 1], cmd[b, i, 2] = s[19], s[20], v_cmd
        if estimating:
            ring[0] = (ring[0] + 1) % links.shape[3]

    return _tick_loop


_tick = kernel(_tick_loop_for(False), refcounts=False)
_tick_estimating = kernel(_tick_loop_for(True), refcounts=False)


def _control_tick_for(estimating: bool) -> Any:
    @kernel
    def control_tick(guidance, state, meas, Ls, gidx, cmd, sig):  # pragma: no cover - compiled
        """One tick for the fleet: commands [q_cmd, r_cmd, v_cmd] into ``cmd`` (B, n, 3) and the
        tick's signals into ``sig`` (B, n, len(SIGNALS)), at the state before the tick; ``state``
        (:meth:`ControllerState.arrays`) advances by dt in place. ``guidance`` is
        :meth:`ControllerSetup.compiled`, ``meas`` the plant outputs (position (B, n, 3) NED,
        R_W^I (B, n, 3, 3), v (B, n), ...). Configuration b's consensus term uses the
        Laplacian ``Ls[gidx[b]]`` of its graph active at this tick: each vehicle only its
        neighbours' xi (4.4). Virtual vehicles (Remark 12) get zero plant commands."""
        T, g, v_min, v_max, leader, virtual, coordinated, quantizer, Delta, estimator, ep = guidance
        ell, chi, aw, xiv, est, links, link_sum, ring, alpha = state
        pos, R, v = meas[0], meas[1], meas[2]
        if estimating:
            _tick_estimating(T, g, v_min, v_max, leader, virtual, coordinated, quantizer, Delta,
                             estimator, ep, ell, chi, aw, xiv, est, links, link_sum, ring, alpha,
                             pos, R, v, Ls, gidx, cmd, sig)  # fmt: skip
        else:
            _tick(T, g, v_min, v_max, leader, virtual, coordinated, quantizer, Delta, estimator,
                  ep, ell, chi, aw, xiv, est, links, link_sum, ring, alpha, pos, R, v, Ls, gidx,
                  cmd, sig)  # fmt: skip

    return control_tick


#: the tick of a run without and with the Chapter 6 estimators (``ControllerSetup.estimator``)
control_tick = _control_tick_for(False)
control_tick_estimating = _control_tick_for(True)

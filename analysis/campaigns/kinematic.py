"""The coordination dynamics of a campaign at the kinematic level: every vehicle follows its
path ideally (p_F = 0, w1 . t = 1) and tracks its speed command exactly, so (3.1) gives
ell_dot = v_cmd and xi_dot = v_cmd / v_d(xi); v_cmd is the speed command (4.2) of the law flown,
saturated to [v_min, v_max], with the anti-windup of Sec. 4.3 (a virtual vehicle, Remark 12,
flies xi_dot = u_coord unsaturated, as in the engines). This is the closed loop (4.5)/(4.7)
whose state zeta (4.6) Sec. 6.2 times into its 0.1 band, driven by the same laws
(4.4), (5.1)/(5.9) and Sec. 6.1.2, schedules and dispersed initial conditions as the batch
engine's flights, without the speed-tracking error e_v that (4.13) adds to it.

Initial coordination states: each virtual target starts at the projection of its vehicle's
dispersed initial position on the path's tangent at the start (x_F(0) = 0),
ell_i(0) = (p_i(0) - p_d,i(0)) . t_i(0), and xi_i(0) = eta_i(ell_i(0) / ell_f,i) (2.13);
chi_I(0) = 1 (4.4), xi_hat_j^i(0) = xi_i(0), chi_hat_j^i(0) = 1 (6.1).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from analysis.engines.dispersions import Configurations
from analysis.engines.fleet import Fleet
from analysis.engines.summary import ZETA_BAND
from analysis.engines.tables import coordination_state, desired_speed
from analysis.guidance.coordination import (
    W1T_MIN,
    anti_windup_step,
    consensus_term,
    coordination_error_norm,
    estimator_terms,
    speed_command,
)
from analysis.kernels import kernel

Array = NDArray[np.float64]


def initial_coordination_states(fleet: Fleet, cfg: Configurations) -> Array:
    """xi_i(0) (count, n) of the virtual targets at the projections of the initial positions on
    the tangent of each path at its start (the path itself where it starts straight, as the
    bundled missions do; the tables continue it before ell = 0); 0 for a virtual vehicle
    (Remark 12), which has no airframe to project."""
    tables = fleet.setup.tables
    T = fleet.setup.tables_tuple
    xi0 = np.zeros((cfg.count, fleet.n))
    for i in np.flatnonzero(~fleet.setup.virtual):
        tangent = tables.frame[i, 0, :, 0]
        ell0 = (cfg.position[:, i] - tables.pos[i, 0]) @ tangent
        for b in range(cfg.count):
            xi0[b, i] = coordination_state(T, int(i), float(ell0[b]))
    return xi0


def coordination_convergence(fleet: Fleet, cfg: Configurations) -> Array:
    """For each configuration, the last time t in [0, t_final] with ||zeta(t)|| > ZETA_BAND
    (0 if never), for the coordination dynamics at the kinematic level under the fleet's law."""
    s = fleet.setup
    if cfg.laplacians is None:
        raise ValueError("the kinematic coordination dynamics need a communication schedule")
    W = max(1, int(round(s.T_mu / fleet.dt)))
    g = np.array([s.k_ell, s.k_P, s.k_I, s.k_aw, s.aw_bandwidth, fleet.dt, W1T_MIN])
    graphs = np.ascontiguousarray(cfg.graph_index.T)  # (count, ticks + 1): the loop's order
    return _convergence(s.tables_tuple, cfg.laplacians, graphs,
                        initial_coordination_states(fleet, cfg), s.leader, s.virtual, g,
                        s.v_min, s.v_max, s.quantizer, s.Delta, s.estimator, s.estimator_gains,
                        W, fleet.ticks, ZETA_BAND)  # fmt: skip


@kernel
def _convergence(T, Ls, graphs, xi0, leader, virtual, g, v_min, v_max, quantizer, Delta,
                 estimator, ep, W, K, band):  # fmt: skip
    k_ell, k_P, k_I, k_aw, a_aw, dt, w1t_min = g[0], g[1], g[2], g[3], g[4], g[5], g[6]
    B, n = xi0.shape
    out = np.zeros(B)
    xi_dot = np.empty(n)
    for b in range(B):
        xi = xi0[b].copy()
        chi = np.ones(n)
        aw = np.zeros(n)
        est = np.zeros((n, n, 4))
        for i in range(n):
            est[i, :, 0] = xi[i]
            est[i, :, 1] = 1.0
        links = np.zeros((n, n, W))
        link_sum = np.zeros((n, n))
        alpha = np.zeros((n, n))
        for k in range(K + 1):
            if coordination_error_norm(xi, chi, leader) > band:
                out[b] = k * dt
            if k == K:
                break
            L = Ls[graphs[b, k]]
            for i in range(n):
                e = consensus_term(L[i], xi, i, quantizer, Delta)
                ext = 0.0
                if estimator != 0:
                    ext = estimator_terms(L[i], xi, i, est[i], links[i], link_sum[i], alpha[i],
                                          k % W, ep, estimator, dt)  # fmt: skip
                u = -k_P * e - ep[0] * ext + (1.0 if leader[i] else chi[i])
                v_d = desired_speed(T, i, xi[i])
                v_c = speed_command(u, v_d, 0.0, 1.0, k_ell, w1t_min)  # (4.2), p_F = 0
                v_cmd = min(max(v_c, v_min[i]), v_max[i])
                if not leader[i]:
                    chi[i] += dt * (-k_I * e - ep[1] * ext + k_aw * aw[i])
                    aw[i] = anti_windup_step(aw[i], v_cmd - v_c, a_aw, dt)
                xi_dot[i] = u if virtual[i] else v_cmd / v_d
            for i in range(n):  # element by element: no temporary array per tick
                xi[i] += dt * xi_dot[i]
    return out

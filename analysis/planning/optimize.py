"""Cooperative trajectory generation, problems (2.4) (space) and (2.5) (time) of Section 2.2.1.

Representation
--------------
Each path is one Bézier curve of degree d (default 8) in Bernstein form. The boundary conditions
fix five of the d + 1 control points up to four scalars: P0 = p0 and P_d = p_f (positions); P1 =
p0 + a0 t0, P2 = p0 + c0 t0 and P_{d-1} = p_f - a_f t_f, P_{d-2} = p_f - c_f t_f (direction t =
heading/flight-path angle, and zero curvature at both ends, since r'' is parallel to r' there).
The decision variables of a vehicle are (a0, c0, a_f, c_f), kept balanced (1.5 a <= c <= 3 a, so
|r'| varies slowly near the ends and the arc-length reparameterization of ``analysis.paths``
stays accurate there), and the d - 5 interior points. Coplanar boundary data (p0, t0, p_f, t_f
in one plane) keep every control point in that plane: the path is planar and its torsion
vanishes identically. Other boundary data (turning while climbing) give non-planar paths, whose
torsion is constrained. Why Bézier: every derivative on a fixed grid is a linear map of the
control points (``bezier.derivative_matrices``), so curvature, torsion and flight-path angle on
the grid have exact, cheap Jacobians; the boundary conditions are affine in the variables; the
result is written to the mission file as exact control points (kind 'bezier'); zero end
curvature joins a straight glide slope with continuous curvature; and the Bernstein coefficients
give certified bounds (``bezier.curvature_bound``).

Speed profiles are those of ``timing.profile_for_arrival``: an optional C2 transition from the
initial speed, constant cruise v_c, a C2 transition to the final speed. Covering ell_f in t_di*
((2.4)/(2.5): ell_f = int v_d) fixes v_c as an affine function of ell_f, so the speed and
acceleration bounds of (2.3a) become an interval [ell_lo, ell_hi] on each path length, and the
arrival windows delta w_i = [ell_fi / vd_max, ell_fi / vd_min] and the margin delta w_am are
functions of the lengths only.

Optimization
------------
min  J = sum_i (ell_fi + w R_i^2 int kappa_i^2 d ell) / sum_i S_i, R_i = 1 / kappa_max,i, (total
length plus w times a smoothness term; S_i is a length scale) with SLSQP, subject to: (2.3b) on
a grid of u (curvature; flight-path angle; torsion, on a finer grid clustered towards the ends,
as 1 -+ s(kappa) tau / (kappa_floor tau_max) >= 0 with tau = (r' x r'') . r''' / |r' x r''|^2
and s a smooth upper bound of min(kappa, kappa_floor), the conservative smooth form of
``effective_torsion`` <= tau_max, which has no 1/kappa^2 singularity); (2.3a) through ell_lo <=
ell_fi <= ell_hi; delta w_am >= delta W_am (for a schedule, on the windows shifted by the
scheduled offsets t_di* - t_d1*); and clearance E: in space (2.4), for each grid point of path j
the distance to the nearest grid point of path k; in time (2.5), the distance between desired
positions on a grid of t_d (analytic Jacobian through the arc length and the coordination of the
profile; for a sequential mission the vehicles continue along the approach path after their
arrival). Every bound is tightened by ``design_margin``.

Verification
------------
The optimizer works on grids, so its answer is never trusted: the result (control points
exactly as written, repr floats) is checked with the independent functions of
``analysis.paths`` and ``analysis.timing`` (``path_feasibility`` for curvature, torsion and
flight-path angle with the foundation's torsion rule, the one ``fleetcert paths`` applies to the
written mission: tau counts as 0 only where kappa < ``paths.TORSION_KAPPA_FLOOR`` x max kappa;
``speed_feasibility``, ``min_separation_space``/``min_separation_time``, ``arrival_margin``).
As an extra, never a replacement, torsion is also checked on ``effective_torsion`` (kappa_floor =
torsion_floor kappa_max) with the exact Bézier formula on 4001 points of u plus a local
refinement (``torsion_check``); a planar path is recorded with tau = 0. A failed
check tightens that family of constraints (by at most half the bound; torsion also refines
its grid) and re-solves (at most three times); if it still fails, or SLSQP stops on an
infeasible point, ``PlanInfeasible(proven=False)`` ("no feasible plan found") names the binding
constraint: a local failure, no proof. Goals that are infeasible for a reason that can be
proven without optimizing (a vehicle that cannot reach its final point by its arrival time even
in a straight line, an arrival margin larger than any pair of windows allows, two end points
closer than E, incompatible speed transitions) are rejected before optimizing by ``precheck``
with ``PlanInfeasible(proven=True)`` ("infeasible plan").

All initial guesses are fixed functions of the goal (no randomness): two runs give identical
control points.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from itertools import combinations
from typing import Any

import numpy as np
from numpy.polynomial.legendre import leggauss
from numpy.typing import ArrayLike
from scipy.optimize import minimize

from analysis.errors import FleetcertError
from analysis.feasibility import BoundCheck
from analysis.planning.bezier import bernstein_matrix, derivative_matrices
from analysis.planning.bezier import torsion as bezier_torsion
from analysis.planning.goals import Goal, VehicleGoal
from analysis.planning.speeds import (
    _SMOOTHSTEP_PEAK,
    _abscissa,
    _knots,
    _transitions,
    cruise_interval,
    length_of_cruise,
)
from analysis.roll_rate import roll_rate_check

Array = np.ndarray
_EZ = np.array([0.0, 0.0, 1.0])


class PlanInfeasible(FleetcertError):
    """No plan for a goal; names the binding constraint, the vehicle(s), the worst value and the
    bound.

    ``proven`` is True when the goal is proven infeasible (``precheck``: message "infeasible
    plan: ..."), False when the optimizer merely found no feasible point (message "no feasible
    plan found (<why>): ..."), which proves nothing about the goal.
    """

    def __init__(
        self,
        constraint: str,
        vehicles: tuple[str, ...],
        worst: float,
        bound: float,
        equation: str,
        detail: str = "",
        *,
        proven: bool = True,
        unit: str = "",
    ) -> None:
        self.constraint = constraint
        self.unit = unit
        self.vehicles = vehicles
        self.worst = worst
        self.bound = bound
        self.equation = equation
        self.proven = proven
        who = ", ".join(vehicles)
        what = f"{constraint} {equation}" if equation else constraint
        scale = 180.0 / math.pi if unit in ("deg", "deg/s") else 1.0
        u = f" {unit}" if unit else ""
        body = f"{what} for {who}: worst value {worst * scale:.6g}{u}, bound {bound * scale:.6g}{u}"
        if proven:
            msg = f"infeasible plan: {body}" + (f"; {detail}" if detail else "")
        else:
            msg = "no feasible plan found" + (f" ({detail})" if detail else "") + f": {body}"
        super().__init__(msg)


@dataclass(frozen=True)
class Plan:
    """A verified plan: per vehicle control points, Path and SpeedProfile; the independent
    checks (all passed), the worst separation and the arrival margin delta w_am."""

    goal: Goal
    control_points: tuple[Array, ...]
    paths: tuple[Any, ...]
    profiles: tuple[Any, ...]
    checks: tuple[BoundCheck, ...]
    separation: Any
    arrival_margin: float
    objective: float
    iterations: int
    converged: bool
    message: str
    seconds: float
    rounds: int = 1
    names: tuple[str, ...] = field(default=())
    check_vehicles: tuple[tuple[str, ...], ...] = field(default=())  # per check
    family: str = "bezier"


# --------------------------------------------------------------------------------------------
# Parameterization of one vehicle's control points
# --------------------------------------------------------------------------------------------


class _Vehicle:
    """Affine map z -> control points (flattened (d+1)*3), grids and initial guess."""

    def __init__(self, goal: Goal, vg: VehicleGoal, grid_u: Array, gl_u: Array, gl_w: Array):
        d = goal.degree
        b = vg.boundary
        self.vg, self.d = vg, d
        self.chord = float(np.linalg.norm(b.pf - b.p0))
        v_lo, v_hi = cruise_interval(goal, vg, goal.design_margin)
        self.v_lo, self.v_hi = v_lo, v_hi
        self.ell_lo = length_of_cruise(goal, vg, v_lo)
        self.ell_hi = length_of_cruise(goal, vg, v_hi)
        v0, _, vf, _ = _transitions(goal, vg)
        self.v_roll = max(v_hi, v0, vf)  # the highest desired speed a plan can have
        self.S = max(self.chord, 0.5 * self.ell_hi)
        S = self.S
        # Coplanar boundary data (p0, t0, p_f, t_f in one plane): keep every control point in
        # that plane, so the path is planar and its torsion vanishes identically.
        basis = np.eye(3)
        chord_v = b.pf - b.p0
        nrm = np.cross(b.t0, chord_v if self.chord > 0 else b.tf)
        if np.linalg.norm(nrm) < 1e-9 * max(1.0, self.chord):
            nrm = np.cross(b.t0, b.tf)
        if np.linalg.norm(nrm) < 1e-9:
            # t0, t_f and the chord collinear (a straight leg): any plane through them; the
            # vertical one if t0 is not vertical, else the North-Down plane
            nrm = np.cross(b.t0, _EZ)
            if np.linalg.norm(nrm) < 1e-9:
                nrm = np.cross(b.t0, np.array([1.0, 0.0, 0.0]))
        if np.linalg.norm(nrm) > 1e-12:
            nrm = nrm / np.linalg.norm(nrm)
            tol = 1e-9 * max(1.0, self.chord)
            if abs(nrm @ b.tf) < 1e-9 and abs(nrm @ chord_v) < tol:
                e1 = b.t0
                basis = np.stack([e1, np.cross(nrm, e1)], axis=1)
        self.planar = basis.shape[1] == 2
        self.level = self.planar and abs(np.cross(basis[:, 0], basis[:, 1])[2]) > 1 - 1e-12
        dim = basis.shape[1]
        nz = 4 + dim * (d - 5)
        M = np.zeros(((d + 1) * 3, nz))
        m = np.zeros((d + 1) * 3)
        mid = 0.5 * (b.p0 + b.pf)
        m[0:3] = b.p0
        m[3:6] = b.p0
        M[3:6, 0] = S * b.t0
        m[6:9] = b.p0
        M[6:9, 1] = S * b.t0
        for k in range(3, d - 2):
            j = 4 + dim * (k - 3)
            m[3 * k : 3 * k + 3] = mid
            M[3 * k : 3 * k + 3, j : j + dim] = S * basis
        self.basis = basis
        m[3 * (d - 2) : 3 * (d - 1)] = b.pf
        M[3 * (d - 2) : 3 * (d - 1), 3] = -S * b.tf
        m[3 * (d - 1) : 3 * d] = b.pf
        M[3 * (d - 1) : 3 * d, 2] = -S * b.tf
        m[3 * d :] = b.pf
        self.M, self.m, self.nz = M, m, nz
        self.D = derivative_matrices(d, grid_u, 3)
        self.G = derivative_matrices(d, gl_u, 2)
        self.gl_w = gl_w

    def ctrl(self, z: Array) -> Array:
        return (self.M @ z + self.m).reshape(self.d + 1, 3)

    def length(self, P: Array) -> float:
        return float(self.gl_w @ np.linalg.norm(self.G[1] @ P, axis=1))

    def initial_guess(self, target: float, side: Array) -> Array:
        """Handles for a nearly uniform parameterization; interior points on the chord from P2
        to P_{d-2}, bulged sideways by the amount (bisection) that gives the target length."""
        d, S, b = self.d, self.S, self.vg.boundary
        h = target / (d * S)
        z = np.zeros(self.nz)
        z[:4] = [h, 2 * h, h, 2 * h]
        P = self.ctrl(z)
        P2, Pd2 = P[2], P[d - 2]
        mid = 0.5 * (b.p0 + b.pf)
        ks = np.arange(3, d - 2)
        frac = (ks - 2) / (d - 4)

        def with_bulge(beta: float) -> Array:
            zz = z.copy()
            if self.planar:  # bulge within the plane, to the side of ``side``
                e2 = self.basis[:, 1] - (self.basis[:, 1] @ b.t0) * 0
                side_p = e2 if float(e2 @ side) >= 0 else -e2
            else:
                side_p = side
            pts = P2 + frac[:, None] * (Pd2 - P2) + beta * np.sin(np.pi * frac)[:, None] * side_p
            zz[4:] = ((pts - mid) @ self.basis / S).ravel()
            return zz

        lo, hi = 0.0, 2.0 * target
        if self.length(self.ctrl(with_bulge(lo))) >= target:
            return with_bulge(lo)
        for _ in range(60):
            mid_b = 0.5 * (lo + hi)
            if self.length(self.ctrl(with_bulge(mid_b))) < target:
                lo = mid_b
            else:
                hi = mid_b
        return with_bulge(0.5 * (lo + hi))


# --------------------------------------------------------------------------------------------
# Pointwise kernels with gradients with respect to r', r'', r'''
# --------------------------------------------------------------------------------------------


def effective_torsion(kappa: ArrayLike, tau: ArrayLike, kappa_floor: float) -> Array:
    """min(kappa, kappa_floor) |tau| / kappa_floor: |tau| where kappa >= kappa_floor, and
    kappa |tau| / kappa_floor below it (0 where kappa = 0).

    This is the quantity the torsion bound of (2.3b) is checked on. Torsion is the rate at
    which the osculating plane turns, and it is undefined where kappa vanishes (an inflection
    of a climbing turn, a straight leg); there tau can be arbitrarily large while the path is
    harmless. What the vehicle feels is the turn-rate command v (k1, k2), of magnitude v kappa,
    whose direction turns at the rate v tau, so its rate of change has the component
    v^2 kappa tau. Below the floor the check therefore bounds kappa |tau| <= kappa_floor
    tau_max, the value it has at the floor; above it, it is |tau| <= tau_max unchanged."""
    kappa, tau = np.asarray(kappa, dtype=float), np.asarray(tau, dtype=float)
    return np.minimum(kappa, kappa_floor) * np.abs(tau) / kappa_floor


def _soft_min(k: Array, kf: float) -> tuple[Array, Array]:
    """s(k) = k kf (k + kf) / (k^2 + kf^2) >= min(k, kf) (equal at 0, kf and infinity), and
    s'(k): a smooth, conservative stand-in for min(k, kf)."""
    q = k * k + kf * kf
    return k * kf * (k + kf) / q, kf * kf * (kf * kf + 2 * k * kf - k * k) / q**2


def _curv_torsion(v: Array, a: Array, j: Array, kmax: float, tmax: float, kfloor: float):
    """Constraints at each point, with gradients wrt v = r', a = r'', j = r''':
    (1 - r)/(1 + r) >= 0 with r = kappa^2/kmax^2 (same sign as kmax - kappa), and
    1 -+ s(kappa) tau / (kfloor tmax) >= 0, the smooth conservative form of
    ``effective_torsion`` <= tmax (s of ``_soft_min``; tau = (r' x r'') . r''' / |r' x r''|^2).
    """
    c = np.cross(v, a)
    C = np.einsum("mi,mi->m", c, c)
    s2 = np.einsum("mi,mi->m", v, v)
    s6, s8 = s2**3, s2**4
    dC_dv = 2 * np.cross(a, c)
    dC_da = 2 * np.cross(c, v)
    N = np.einsum("mi,mi->m", c, j)
    dN_dv, dN_da, dN_dj = np.cross(a, j), np.cross(j, v), c
    k2 = kmax**2
    r = C / (k2 * s6)
    dr_v = (dC_dv / s6[:, None] - 6 * (C / s8)[:, None] * v) / k2
    dr_a = dC_da / (k2 * s6[:, None])
    g_k = (1 - r) / (1 + r)
    dg = (-2 / (1 + r) ** 2)[:, None]
    gk_v, gk_a = dg * dr_v, dg * dr_a
    out = [(g_k, gk_v, gk_a, np.zeros_like(v))]
    Cs = np.maximum(C, 1e-300)  # C = 0 only at the end points, which get no torsion rows
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        tau = N / Cs
        dtau_v = (dN_dv - tau[:, None] * dC_dv) / Cs[:, None]
        dtau_a = (dN_da - tau[:, None] * dC_da) / Cs[:, None]
        dtau_j = dN_dj / Cs[:, None]
        kap = np.sqrt(Cs / s6)
        # d kappa = d(kappa^2) / (2 kappa), kappa^2 = C / |r'|^6
        dk_v = (dC_dv / s6[:, None] - 6 * (C / s8)[:, None] * v) / (2 * kap[:, None])
        dk_a = dC_da / (s6 * 2 * kap)[:, None]
    sk, dsk = _soft_min(kap, kfloor)
    scale = 1.0 / (kfloor * tmax)
    for sgn in (1.0, -1.0):
        g = 1.0 - sgn * scale * sk * tau
        g_v = -sgn * scale * (sk[:, None] * dtau_v + (tau * dsk)[:, None] * dk_v)
        g_a = -sgn * scale * (sk[:, None] * dtau_a + (tau * dsk)[:, None] * dk_a)
        g_j = -sgn * scale * sk[:, None] * dtau_j
        out.append((g, g_v, g_a, g_j))
    return out


def _curvature_rate(d1: Array, d2: Array, d3: Array) -> Array:
    """|d(k1, k2)/d ell| from the first three u-derivatives of r (..., 3): the part of
    d^2t/dell^2 normal to t (k1' = t'' . n1, k2' = t'' . n2 in the parallel transport frame)."""
    vn = np.sqrt((d1 * d1).sum(axis=-1))[..., None]
    t = d1 / vn
    ta = (t * d2).sum(axis=-1)[..., None]
    Pv = d2 - ta * t
    dPv = d3 - ((Pv / vn * d2).sum(axis=-1) + (t * d3).sum(axis=-1))[..., None] * t - ta * Pv / vn
    tpp = (dPv / vn**2 - 2.0 * Pv * ta / vn**3) / vn
    tpp = tpp - (tpp * t).sum(axis=-1)[..., None] * t
    return np.sqrt((tpp * tpp).sum(axis=-1))


def _sin_gamma(v: Array) -> tuple[Array, Array]:
    s = np.linalg.norm(v, axis=1)
    sg = -v[:, 2] / s
    d = -_EZ[None, :] / s[:, None] + (v[:, 2] / s**3)[:, None] * v
    return sg, d


def _smooth_integrand(v: Array, a: Array) -> tuple[Array, Array, Array]:
    """kappa^2 |r'| = |r' x r''|^2 / |r'|^5 and its gradients."""
    c = np.cross(v, a)
    C = np.einsum("mi,mi->m", c, c)
    s2 = np.einsum("mi,mi->m", v, v)
    s5, s7 = s2**2.5, s2**3.5
    f = C / s5
    f_v = 2 * np.cross(a, c) / s5[:, None] - 5 * (C / s7)[:, None] * v
    f_a = 2 * np.cross(c, v) / s5[:, None]
    return f, f_v, f_a


def _to_ctrl(g_v: Array, Mv: Array, g_a=None, Ma=None, g_j=None, Mj=None) -> Array:
    """Jacobian rows (m, (d+1)*3) of pointwise constraints with gradients wrt r', r'', r'''."""
    J = np.einsum("mx,mk->mkx", g_v, Mv)
    if g_a is not None:
        J += np.einsum("mx,mk->mkx", g_a, Ma)
    if g_j is not None:
        J += np.einsum("mx,mk->mkx", g_j, Mj)
    return J.reshape(J.shape[0], -1)


# --------------------------------------------------------------------------------------------
# The problem
# --------------------------------------------------------------------------------------------


class _Problem:
    def __init__(
        self,
        goal: Goal,
        margins: dict[str, float],
        skip: frozenset[str] = frozenset(),
        refine: int = 2,
    ):
        self.goal = goal
        self.refine = refine
        self.skip = skip
        self.margins = margins
        m = goal.grid
        u = np.linspace(0.0, 1.0, m)
        xg, wg = leggauss(4)
        edges = np.linspace(0.0, 1.0, 33)
        gl_u = (
            0.5 * (edges[:-1, None] + edges[1:, None]) + 0.5 * np.diff(edges)[:, None] * xg
        ).ravel()
        gl_w = (0.5 * np.diff(edges)[:, None] * wg).ravel()
        self.veh = [_Vehicle(goal, vg, u, gl_u, gl_w) for vg in goal.vehicles]
        self.offsets = np.cumsum([0] + [v.nz for v in self.veh])
        self.S_tot = sum(v.S for v in self.veh)
        self.nx = int(self.offsets[-1])
        self._cache: tuple[bytes, Any] | None = None
        self.labels: list[tuple[str, tuple[int, ...], int]] = []  # family, vehicles, count
        if goal.deconfliction == "time":
            self._setup_time()

    # -- time-mode machinery ---------------------------------------------------------------
    def _setup_time(self) -> None:
        goal = self.goal
        t_arr = [vg.arrival_time for vg in goal.vehicles]
        horizon = min(t_arr)
        if goal.approach is not None:
            t_gs = goal.approach.path.length / goal.approach.speed
            horizon = min(max(t_arr), min(t_arr) + t_gs)
        self.t_grid = np.linspace(0.0, horizon, goal.grid)
        uf = np.linspace(0.0, 1.0, 8 * goal.grid + 1)
        xg, wg = leggauss(3)
        nodes = (0.5 * (uf[:-1, None] + uf[1:, None]) + 0.5 * np.diff(uf)[:, None] * xg).ravel()
        self.uf = uf
        self.uf_w = 0.5 * np.diff(uf)[0] * wg
        for v in self.veh:
            v.F1 = derivative_matrices(v.d, nodes, 1)[1]

    def _time_positions(self, k: int, z: Array) -> tuple[Array, Array]:
        """Desired positions p_d(t_d) on the time grid and their Jacobian wrt z (analytic:
        p = r(u(t)), with u from arc length s(u) = sigma(t; ell_f), so
        du/dz = (d sigma/d ell_f  d ell_f/dz - ds(u)/dz) / |r'(u)|)."""
        v = self.veh[k]
        P = v.ctrl(z)
        R1 = v.F1 @ P  # r' at the quadrature nodes, (cells * 3, 3)
        nrm = np.linalg.norm(R1, axis=1)
        speed = nrm.reshape(-1, 3) @ self.uf_w
        s = np.concatenate([[0.0], np.cumsum(speed)])
        # d|r'|/dP at each node, integrated per cell and accumulated: ds(u_grid)/dz
        g_node = np.einsum("nx,nk->nkx", R1 / nrm[:, None], v.F1).reshape(len(nrm), -1)
        g_cell = np.einsum(
            "cq,cqm->cm",
            np.broadcast_to(self.uf_w, (len(speed), 3)),
            g_node.reshape(len(speed), 3, -1),
        )
        ds_dz = np.vstack([np.zeros((1, g_cell.shape[1])), np.cumsum(g_cell, axis=0)]) @ v.M
        L = s[-1]
        t_i = v.vg.arrival_time
        t = np.minimum(self.t_grid, t_i)
        kt, kv = _knots(self.goal, v.vg, L)
        sigma = _abscissa(t, kt, kv)
        hL = 1e-6 * max(L, 1.0)
        kt2, kv2 = _knots(self.goal, v.vg, L + hL)
        dsig_dL = (_abscissa(t, kt2, kv2) - sigma) / hL  # sigma is affine in ell_f
        sigma = np.clip(sigma, 0.0, L)
        uu = np.interp(sigma, s, self.uf)
        cell = np.clip(np.searchsorted(s, sigma, side="right") - 1, 0, len(speed) - 1)
        frac = (sigma - s[cell]) / np.maximum(s[cell + 1] - s[cell], 1e-300)
        ds_u = ds_dz[cell] + frac[:, None] * (ds_dz[cell + 1] - ds_dz[cell])
        B = bernstein_matrix(v.d, uu)
        D1 = derivative_matrices(v.d, uu, 1)[1]
        pos = B @ P
        rp = D1 @ P
        du = (dsig_dL[:, None] * ds_dz[-1][None, :] - ds_u) / np.linalg.norm(rp, axis=1)[:, None]
        Mz = v.M.reshape(v.d + 1, 3, -1)
        J = np.einsum("tk,kxq->txq", B, Mz) + rp[:, :, None] * du[:, None, :]
        after = self.t_grid > t_i
        if np.any(after):
            ap = self.goal.approach
            ta = self.t_grid[after]
            if ap is not None:
                ell = np.clip(ap.speed * (ta - t_i), 0.0, ap.path.length)
                pos[after] = ap.path.position(ell)
            else:
                b = v.vg.boundary
                pos[after] = b.pf + (ta - t_i)[:, None] * b.vf * b.tf
            J[after] = 0.0  # fixed by the boundary conditions
        return pos, J

    def _roll_D(self, v: _Vehicle) -> list[Array]:
        """Derivative matrices on the roll-rate grid: the constraint grid plus points
        clustered towards both ends."""
        if getattr(v, "Droll", None) is None:
            ends = np.array([1e-3, 3e-3, 1e-2, 2e-2, 3e-2, 5e-2])
            u = np.unique(np.concatenate([np.linspace(0, 1, self.goal.grid), ends, 1 - ends]))
            v.Droll = derivative_matrices(v.d, u, 3)
        return v.Droll

    def _torsion_D(self, v: _Vehicle) -> list[Array]:
        """Derivative matrices on the torsion grid: ``refine`` times the grid density, without
        the end points (where r' x r'' = 0 exactly) but with points clustered towards them,
        where the curvature grows from zero and torsion is ill-conditioned."""
        if getattr(v, "Dtor", None) is None or v.Dtor_refine != self.refine:
            m = self.goal.grid * self.refine
            ends = np.array([1e-4, 3e-4, 1e-3, 3e-3])
            u = np.unique(np.concatenate([np.linspace(0, 1, m)[1:-1], ends, 1 - ends]))
            v.Dtor = derivative_matrices(v.d, u, 3)
            v.Dtor_refine = self.refine
        return v.Dtor

    # -- evaluation ------------------------------------------------------------------------
    def _length_rows(self, i, v, ell, dell, sl, rows, jac, labels, x, nx) -> None:
        """(2.3a) as bounds on ell_f, and the end-handle balance of vehicle i."""
        # (2.3a) as bounds on ell_f
        for sign, b in ((1.0, v.ell_lo), (-1.0, v.ell_hi)):
            rows.append(np.array([sign * (ell - b) / v.S]))
            jf = np.zeros((1, nx))
            jf[0, sl] = sign * dell / v.S
            jac.append(jf)
            labels.append(("desired speed", (i,), 1))
        # Near-uniform parameterization at both ends: the handles satisfy
        # 1.5 a <= c <= 3 a (c = 2 a gives r'' = 0 there), so |r'| varies slowly near the
        # end points and the arc-length reparameterization of analysis.paths stays accurate.
        for ia, ic in ((0, 1), (2, 3)):
            for row in (
                -1.5 * np.eye(1, nx, self.offsets[i] + ia) + np.eye(1, nx, self.offsets[i] + ic),
                3.0 * np.eye(1, nx, self.offsets[i] + ia) - np.eye(1, nx, self.offsets[i] + ic),
            ):
                rows.append(row @ x)
                jac.append(row)
                labels.append(("end parameterization", (i,), 1))

    def evaluate(self, x: Array) -> tuple[float, Array, Array, Array]:
        key = x.tobytes()
        if self._cache is not None and self._cache[0] == key:
            return self._cache[1]
        goal, mg = self.goal, self.margins
        nx = self.nx
        f, df = 0.0, np.zeros(nx)
        rows: list[Array] = []
        jac: list[Array] = []
        labels: list[tuple[str, tuple[int, ...], int]] = []
        lengths, dlen = [], []
        grid_pos = []
        for i, v in enumerate(self.veh):
            sl = slice(self.offsets[i], self.offsets[i + 1])
            z = x[sl]
            P = v.ctrl(z)
            lim = v.vg.limits
            # length and smoothness (Gauss-Legendre)
            vg_ = v.G[1] @ P
            ag_ = v.G[2] @ P
            sp = np.linalg.norm(vg_, axis=1)
            ell = float(v.gl_w @ sp)
            dell_P = np.einsum("g,gx,gk->kx", v.gl_w, vg_ / sp[:, None], v.G[1]).ravel()
            dell = dell_P @ v.M
            fs, fs_v, fs_a = _smooth_integrand(vg_, ag_)
            R2 = 1.0 / lim["kappa_max"] ** 2
            wsm = goal.smoothness_weight * R2
            dsm_P = (
                np.einsum("g,gx,gk->kx", v.gl_w, fs_v, v.G[1])
                + np.einsum("g,gx,gk->kx", v.gl_w, fs_a, v.G[2])
            ).ravel()
            f += (ell + wsm * float(v.gl_w @ fs)) / self.S_tot
            df[sl] += (dell + wsm * (dsm_P @ v.M)) / self.S_tot
            lengths.append(ell)
            dlen.append(dell)
            # (2.3b) on the grid
            V, A, Jr = v.D[1] @ P, v.D[2] @ P, v.D[3] @ P
            kmax = lim["kappa_max"] * (1 - mg["curvature"])
            tmax = lim["tau_max"] * (1 - mg["torsion"])
            kfl = goal.torsion_floor * lim["kappa_max"]
            ct = _curv_torsion(V, A, Jr, kmax, tmax, kfl)[:1]
            if not (v.planar or "torsion" in self.skip):
                # torsion on its own, finer grid (``_torsion_grid``)
                Dtor = self._torsion_D(v)
                ct += _curv_torsion(Dtor[1] @ P, Dtor[2] @ P, Dtor[3] @ P, kmax, tmax, kfl)[1:]
            for fam, (g, gv, ga, gj) in zip(("curvature", "torsion", "torsion"), ct, strict=False):
                Dt = v.D if fam == "curvature" else Dtor
                rows.append(g)
                jac_full = np.zeros((len(g), nx))
                jac_full[:, sl] = _to_ctrl(gv, Dt[1], ga, Dt[2], gj, Dt[3]) @ v.M
                jac.append(jac_full)
                labels.append((fam, (i,), len(g)))
            # roll rate (v^3/g) |d(k1, k2)/d ell| (analysis.roll_rate) on a grid with points
            # clustered at the ends, where the curvature grows from zero; forward-difference
            # Jacobian (the map z -> P is affine, so all columns come in one batch)
            Dr = self._roll_D(v)
            rmax = lim["roll_rate_max"] * (1 - mg["roll"])
            rscale = v.v_roll**3 / 9.80665 / rmax
            g_r = 1.0 - rscale * _curvature_rate(Dr[1] @ P, Dr[2] @ P, Dr[3] @ P)
            hz = 1e-7
            dP = (v.M * hz).T.reshape(-1, v.d + 1, 3)  # (nz, d+1, 3)
            Pk = P[None] + dP
            g_k = 1.0 - rscale * _curvature_rate(
                np.einsum("md,kdx->kmx", Dr[1], Pk),
                np.einsum("md,kdx->kmx", Dr[2], Pk),
                np.einsum("md,kdx->kmx", Dr[3], Pk),
            )
            rows.append(g_r)
            jf = np.zeros((len(g_r), nx))
            jf[:, sl] = ((g_k - g_r[None]) / hz).T
            jac.append(jf)
            labels.append(("roll rate", (i,), len(g_r)))
            if v.level and lim["gamma_min"] < 0 < lim["gamma_max"]:
                # every control point in one horizontal plane: gamma = 0 identically
                grid_pos.append((v.D[0] @ P, sl, v))
                self._length_rows(i, v, ell, dell, sl, rows, jac, labels, x, nx)
                continue
            sg, dsg = _sin_gamma(V)
            gspan = lim["gamma_max"] - lim["gamma_min"]
            gm = mg["gamma"] * gspan / 2
            Jg = _to_ctrl(dsg, v.D[1]) @ v.M
            for sign, bound in (
                (-1.0, math.sin(lim["gamma_max"] - gm)),
                (1.0, -math.sin(lim["gamma_min"] + gm)),
            ):
                rows.append(sign * sg + bound if sign < 0 else sg + bound)
                jf = np.zeros((len(sg), nx))
                jf[:, sl] = sign * Jg
                jac.append(jf)
                labels.append(("flight-path angle", (i,), len(sg)))
            self._length_rows(i, v, ell, dell, sl, rows, jac, labels, x, nx)
            grid_pos.append((v.D[0] @ P, sl, v))
        # arrival margin on the (schedule-shifted) windows
        n = len(self.veh)
        t1 = self.veh[0].vg.arrival_time
        target = goal.arrival_margin + mg["margin"]
        for j in range(n):
            for k in range(n):
                vj, vk = self.veh[j].vg, self.veh[k].vg
                oj, ok = vj.arrival_time - t1, vk.arrival_time - t1
                val = (
                    (lengths[j] / vj.limits["vd_min"] - oj)
                    - (lengths[k] / vk.limits["vd_max"] - ok)
                    - target
                )
                jf = np.zeros((1, nx))
                jf[0, self.offsets[j] : self.offsets[j + 1]] += dlen[j] / vj.limits["vd_min"]
                jf[0, self.offsets[k] : self.offsets[k + 1]] -= dlen[k] / vk.limits["vd_max"]
                rows.append(np.array([val / 10.0]))
                jac.append(jf / 10.0)
                labels.append(("arrival margin", (j, k), 1))
        # clearance
        E = goal.clearance * (1 + mg["clearance"])
        if n >= 2:
            if goal.deconfliction == "space":
                for j, k in combinations(range(n), 2):
                    pj, slj, vj = grid_pos[j]
                    pk, slk, vk = grid_pos[k]
                    diff = pj[:, None, :] - pk[None, :, :]
                    d2 = np.einsum("abx,abx->ab", diff, diff)
                    b = np.argmin(d2, axis=1)
                    r = pj - pk[b]
                    rows.append(np.einsum("ax,ax->a", r, r) / E**2 - 1.0)
                    jf = np.zeros((len(b), nx))
                    jf[:, slj] = (
                        2 * np.einsum("ax,ak->akx", r, vj.D[0]).reshape(len(b), -1) @ vj.M
                    ) / E**2
                    jf[:, slk] = (
                        -2 * np.einsum("ax,ak->akx", r, vk.D[0][b]).reshape(len(b), -1) @ vk.M
                    ) / E**2
                    jac.append(jf)
                    labels.append(("spatial clearance", (j, k), len(b)))
            else:
                pos, dpos = [], []
                for i in range(n):
                    sl = slice(self.offsets[i], self.offsets[i + 1])
                    z = x[sl]
                    p, J = self._time_positions(i, z)
                    pos.append(p)
                    dpos.append(J)
                for j, k in combinations(range(n), 2):
                    r = pos[j] - pos[k]
                    rows.append(np.einsum("ax,ax->a", r, r) / E**2 - 1.0)
                    jf = np.zeros((len(r), nx))
                    jf[:, self.offsets[j] : self.offsets[j + 1]] = (
                        2 * np.einsum("ax,axq->aq", r, dpos[j]) / E**2
                    )
                    jf[:, self.offsets[k] : self.offsets[k + 1]] = (
                        -2 * np.einsum("ax,axq->aq", r, dpos[k]) / E**2
                    )
                    # t_d = 0 is fixed by the boundary conditions (checked before optimizing)
                    rows[-1] = rows[-1][1:]
                    jac.append(jf[1:])
                    labels.append(("clearance in time", (j, k), len(r) - 1))
        c = np.concatenate(rows)
        Jc = np.vstack(jac)
        self.labels = labels
        out = (f, df, c, Jc)
        self._cache = (key, out)
        return out

    def worst_group(self, x: Array) -> tuple[str, tuple[int, ...], float]:
        """The constraint family, vehicles and normalized value of the most violated one."""
        _, _, c, _ = self.evaluate(x)
        best = ("", (), np.inf)
        start = 0
        for fam, veh, cnt in self.labels:
            val = float(np.min(c[start : start + cnt])) if cnt else np.inf
            if val < best[2]:
                best = (fam, veh, val)
            start += cnt
        return best

    def x0(self) -> Array:
        goal = self.goal
        mids = np.array([0.5 * (v.vg.boundary.p0 + v.vg.boundary.pf) for v in self.veh])
        centre = mids.mean(axis=0)
        xs = []
        for v, mid in zip(self.veh, mids, strict=True):
            b = v.vg.boundary
            chord = b.pf - b.p0
            lateral = np.cross(_EZ, chord)  # to the left of the chord seen from above (NED)
            nrm = np.linalg.norm(lateral)
            lateral = lateral / nrm if nrm > 0 else np.array([0.0, 1.0, 0.0])
            away = mid - centre
            away[2] = 0.0
            if float(away @ lateral) < 0:
                lateral = -lateral
            if np.linalg.norm(away) < 1e-6 * max(1.0, v.chord):
                lateral = -np.abs(lateral) if lateral[1] < 0 else lateral
            target = min(max(v.ell_lo + 0.1 * (v.ell_hi - v.ell_lo), 1.02 * v.chord), v.ell_hi)
            xs.append(v.initial_guess(target, lateral))
        del goal
        return np.concatenate(xs)

    def bounds(self) -> list[tuple[float | None, float | None]]:
        out: list[tuple[float | None, float | None]] = []
        for v in self.veh:
            hmin = 0.02 * v.chord / (v.d * v.S) if v.chord > 0 else 1e-3
            hmax = 2.0 * v.ell_hi / (v.d * v.S)
            box = 2.0 * v.ell_hi / v.S
            out += [(hmin, hmax)] * 4 + [(-box, box)] * (v.nz - 4)
        return out


# --------------------------------------------------------------------------------------------
# Infeasibility that needs no optimization
# --------------------------------------------------------------------------------------------


def precheck(goal: Goal) -> None:
    """Raise ``PlanInfeasible`` for goals that are provably infeasible (see module docstring)."""
    names = [vg.name for vg in goal.vehicles]
    ell_lo, ell_hi, chords = [], [], []
    for vg in goal.vehicles:
        b = vg.boundary
        v0, T0, vf, T1 = _transitions(goal, vg)
        if T0 + T1 >= vg.arrival_time:
            raise PlanInfeasible(
                "duration of the speed transitions",
                (vg.name,),
                T0 + T1,
                vg.arrival_time,
                "(2.3a)",
                "initial_transition + transition must be shorter than t_di*",
            )
        lo, hi = cruise_interval(goal, vg)
        if lo > hi:
            need = _SMOOTHSTEP_PEAK * abs(v0 - vf) / (T0 + T1)
            raise PlanInfeasible(
                "maximum |desired acceleration|",
                (vg.name,),
                need,
                vg.limits["a_max"],
                "(2.3a)",
                f"no cruise speed joins v_0 = {v0:g} m/s and v_f = {vf:g} m/s within the "
                "transitions; lengthen them",
            )
        chord = float(np.linalg.norm(b.pf - b.p0))
        l_hi = length_of_cruise(goal, vg, hi)
        if chord > l_hi:
            t_min = (chord - 0.5 * (v0 * T0 + vf * T1)) / hi + 0.5 * (T0 + T1)
            raise PlanInfeasible(
                "arrival window (Sec. 2.2.1): earliest arrival",
                (vg.name,),
                t_min,
                vg.arrival_time,
                "(2.3a)",
                f"even the straight line ({chord:.1f} m) at the highest admissible cruise speed "
                f"{hi:g} m/s arrives after t_d* = {vg.arrival_time:g} s; the arrival windows "
                "cannot contain the desired arrival time",
            )
        ell_lo.append(max(length_of_cruise(goal, vg, lo), chord))
        ell_hi.append(l_hi)
        chords.append(chord)
    t1 = goal.vehicles[0].arrival_time
    for j, vj in enumerate(goal.vehicles):
        for k, vk in enumerate(goal.vehicles):
            best = (ell_hi[j] / vj.limits["vd_min"] - (vj.arrival_time - t1)) - (
                ell_lo[k] / vk.limits["vd_max"] - (vk.arrival_time - t1)
            )
            if best < goal.arrival_margin:
                who = (names[j],) if j == k else (names[j], names[k])
                raise PlanInfeasible(
                    "arrival margin delta w_am",
                    who,
                    best,
                    goal.arrival_margin,
                    "(2.4)" if goal.deconfliction == "space" else "(2.5)",
                    f"the longest admissible path of {names[j]} and the shortest of {names[k]} "
                    "leave at most this margin between their arrival windows",
                )
    E = goal.clearance
    for j, k in combinations(range(goal.n), 2):
        bj, bk = goal.vehicles[j].boundary, goal.vehicles[k].boundary
        if goal.deconfliction == "space":
            pairs = [
                (bj.p0, bk.p0, "initial points"),
                (bj.pf, bk.pf, "final points"),
                (bj.p0, bk.pf, "initial/final points"),
                (bj.pf, bk.p0, "final/initial points"),
            ]
            eq, what = "(2.4)", "spatial clearance"
        else:
            pairs = [(bj.p0, bk.p0, "initial points (t_d = 0)")]
            if goal.kind == "simultaneous":
                pairs.append((bj.pf, bk.pf, "final points (t_d = t_d*)"))
            eq, what = "(2.5)", "clearance in time"
        for a, b, where in pairs:
            dist = float(np.linalg.norm(a - b))
            if dist < E:
                raise PlanInfeasible(
                    what,
                    (names[j], names[k]),
                    dist,
                    E,
                    eq,
                    f"their {where} are fixed by the boundary conditions",
                )


# --------------------------------------------------------------------------------------------
# Exact verification with the foundation's checks
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Verification:
    paths: tuple[Any, ...]
    profiles: tuple[Any, ...]
    checks: tuple[tuple[BoundCheck, tuple[int, ...], str], ...]  # check, vehicles, family
    separation: Any
    arrival_margin: float

    @property
    def failed(self) -> list[tuple[BoundCheck, tuple[int, ...], str]]:
        return [c for c in self.checks if not c[0].ok]


def check_unit(c: BoundCheck) -> str:
    """The physical unit a check's values are shown in (angles in rad are shown in deg)."""
    name = c.name
    if "roll rate" in name:
        return "deg/s"
    if "flight-path" in name:
        return "deg"
    if "curvature" in name or "torsion" in name:
        return "1/m"
    if "acceleration" in name:
        return "m/s^2"
    if "speed" in name:
        return "m/s"
    if "margin" in name:
        return "s"
    return "m"


def _relative_violation(c: BoundCheck) -> float:
    scale = max(abs(c.bound), 1e-12)
    return (c.worst - c.bound) / scale if c.kind == "upper" else (c.bound - c.worst) / scale


def torsion_check(ctrl: Array, tau_max: float, kappa_floor: float, m: int = 4001) -> BoundCheck:
    """Torsion bound of (2.3b) on ``effective_torsion`` (|tau| where kappa >= kappa_floor),
    from the exact Bézier formula (``bezier.torsion``) on m points of u, the worst refined by
    bounded scalar search; the location is reported in arc length."""
    from scipy.optimize import minimize_scalar

    P = np.asarray(ctrl, dtype=float)
    u = np.linspace(0.0, 1.0, m)

    def eff(uu: Array) -> Array:
        k, t = bezier_torsion(P, uu)
        return effective_torsion(k, t, kappa_floor)

    vals = eff(u)
    i = int(np.argmax(vals))
    res = minimize_scalar(
        lambda x: -float(eff(np.array([x]))[0]),
        bounds=(u[max(i - 1, 0)], u[min(i + 1, m - 1)]),
        method="bounded",
        options={"xatol": 1e-12},
    )
    worst, u_w = (float(-res.fun), float(res.x)) if -res.fun > vals[i] else (vals[i], u[i])
    speed = np.linalg.norm(derivative_matrices(P.shape[0] - 1, u, 1)[1] @ P, axis=1)
    ell = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(u))])
    return BoundCheck(
        f"torsion |tau| (where kappa >= {kappa_floor:.3g} 1/m; kappa |tau| / kappa_floor below)",
        "(2.3b)",
        float(worst),
        float(tau_max),
        "upper",
        float(np.interp(u_w, u, ell)),
        "ell",
    )


def _planar(ctrl: Array, scale: float) -> bool:
    """All control points in one plane (to 1e-6 of the path length): tau = 0 identically."""
    q = ctrl - ctrl.mean(axis=0)
    if len(ctrl) < 3:
        return True
    return bool(np.linalg.svd(q, compute_uv=False)[-1] <= 1e-6 * max(1.0, scale))


def verify(goal: Goal, control_points: list[Any]) -> Verification:
    """Build the paths and speed profiles of ``control_points`` and run the independent checks
    of (2.3), the clearance of (2.4)/(2.5) and the arrival margin."""
    from analysis import paths as P
    from analysis import timing as T

    built, profiles, checks = [], [], []
    for i, (vg, ctrl) in enumerate(zip(goal.vehicles, control_points, strict=True)):
        lim = vg.limits
        path = P.path_from_bezier(ctrl, name=vg.name)
        v0, T0, vf, T1 = _transitions(goal, vg)
        kt, kv = _knots(goal, vg, path.length)
        if kv.min() <= 0:
            raise PlanInfeasible(
                "minimum desired speed",
                (vg.name,),
                float(kv.min()),
                lim["vd_min"],
                "(2.3a)",
                f"the candidate path of {vg.name} needs a desired speed <= 0",
                proven=False,
            )
        prof = T.SpeedProfile.smoothstep(kt, kv, continuity=2)
        built.append(path)
        profiles.append(prof)
        pieces = [np.asarray(c) for c in ctrl] if isinstance(ctrl, list) else [np.asarray(ctrl)]
        bent = [c for c in pieces if not _planar(c, path.length)]
        if not bent:
            # All control points in one plane: tau = 0 identically (recorded in addition to
            # path_feasibility's torsion check below, which reports 0 on planar pieces).
            checks.append(
                (
                    BoundCheck(
                        "torsion |tau| (planar path)"
                        if len(pieces) == 1
                        else f"torsion |tau| ({len(pieces)} planar pieces)",
                        "(2.3b)",
                        0.0,
                        lim["tau_max"],
                        "upper",
                        0.0,
                        "ell",
                    ),
                    (i,),
                    "torsion",
                )
            )
        for ctrl_a in bent:
            checks.append(
                (
                    torsion_check(ctrl_a, lim["tau_max"], goal.torsion_floor * lim["kappa_max"]),
                    (i,),
                    "torsion",
                )
            )
        # The authoritative (2.3b) checks: those `fleetcert paths` and `certify` run on the
        # written mission (the same control points, the same Path), torsion included with the
        # foundation's rule (tau counts as 0 only where kappa < TORSION_KAPPA_FLOOR x max
        # kappa; the mission file carries no other floor). The Bézier-exact check above is an
        # extra, never a replacement.
        for c in P.path_feasibility(
            path,
            kappa_max=lim["kappa_max"],
            tau_max=lim["tau_max"],
            gamma_min=lim["gamma_min"],
            gamma_max=lim["gamma_max"],
            torsion_kappa_floor=P.TORSION_KAPPA_FLOOR,
        ):
            fam = (
                "curvature"
                if "curvature" in c.name
                else "torsion"
                if "torsion" in c.name
                else "gamma"
            )
            checks.append((c, (i,), fam))
        for c in T.speed_feasibility(
            prof, vd_min=lim["vd_min"], vd_max=lim["vd_max"], a_max=lim["a_max"]
        ):
            checks.append((c, (i,), "speed"))
        checks.append((roll_rate_check(path, prof, lim["roll_rate_max"]), (i,), "roll"))
    lengths = np.array([p.length for p in built])
    vmin = np.array([vg.limits["vd_min"] for vg in goal.vehicles])
    vmax = np.array([vg.limits["vd_max"] for vg in goal.vehicles])
    offs = np.array([vg.arrival_time for vg in goal.vehicles]) - goal.vehicles[0].arrival_time
    if goal.kind == "simultaneous":
        margin = T.arrival_margin(lengths, vmin, vmax)
    else:
        lo, hi = T.arrival_window(lengths, vmin, vmax)
        margin = float(np.min(hi - offs) - np.max(lo - offs))
    eq = "(2.4)" if goal.deconfliction == "space" else "(2.5)"
    checks.append(
        (
            BoundCheck(
                "arrival margin delta w_am", eq, margin, goal.arrival_margin, "lower", 0.0, "t_d"
            ),
            tuple(range(goal.n)),
            "margin",
        )
    )
    sep = None
    names = [vg.name for vg in goal.vehicles]
    if goal.n >= 2:
        if goal.deconfliction == "space":
            sep = T.min_separation_space(built)
        else:
            if goal.approach is not None:
                ap = goal.approach
                glide = T.SpeedProfile.constant(ap.speed, ap.path.length / ap.speed)
                chained = [T.ChainedPath((p, ap.path), name=p.name) for p in built]
                sep = T.min_separation_time(chained, [pr.then(glide) for pr in profiles])
            else:
                sep = T.min_separation_time(built, profiles)
        checks.append((T.clearance_check(sep, goal.clearance, names), sep.pair, "clearance"))
    return Verification(tuple(built), tuple(profiles), tuple(checks), sep, margin)


# --------------------------------------------------------------------------------------------
# Driver
# --------------------------------------------------------------------------------------------

_FAMILIES = ("curvature", "torsion", "gamma", "speed", "clearance", "margin", "roll")


def _solve(problem: _Problem, x0: Array, max_iter: int):
    def fun(x):
        f, df, _, _ = problem.evaluate(x)
        return f, df

    cons = {
        "type": "ineq",
        "fun": lambda x: problem.evaluate(x)[2],
        "jac": lambda x: problem.evaluate(x)[3],
    }
    return minimize(
        fun,
        x0,
        jac=True,
        method="SLSQP",
        bounds=problem.bounds(),
        constraints=[cons],
        options={"maxiter": max_iter, "ftol": 1e-8},
    )


def family(goal: Goal) -> str:
    """'chain' (``analysis.planning.chain``: planar turn-climb-turn pieces) for goals that
    change altitude between level end tangents, else 'bezier' (one curve per vehicle)."""
    from analysis.planning import chain

    if goal.family != "auto":
        return goal.family
    level = all(chain.applies(vg) for vg in goal.vehicles)
    climbs = any(abs(vg.boundary.pf[2] - vg.boundary.p0[2]) > 1e-6 for vg in goal.vehicles)
    return "chain" if level and climbs else "bezier"


def plan(goal: Goal, *, rounds: int = 4) -> Plan:
    """Solve (2.4) or (2.5) for ``goal`` and return a plan that passed every independent check,
    or raise ``PlanInfeasible`` naming the binding constraint. Goals of the 'chain'
    ``family`` are planned with planar pieces first and, failing that, with one Bézier curve
    per vehicle; the first failure is reported."""
    start = time.perf_counter()
    precheck(goal)
    if family(goal) == "chain":
        from analysis.planning.chain import plan_chain

        try:
            return plan_chain(goal, start)
        except PlanInfeasible as first:
            if goal.family == "chain":
                raise
            try:
                return _plan_bezier(goal, start, rounds)
            except PlanInfeasible:
                raise first from None
    return _plan_bezier(goal, start, rounds)


def _plan_bezier(goal: Goal, start: float, rounds: int) -> Plan:
    base = goal.design_margin
    margins = {fam: base for fam in _FAMILIES}
    margins["margin"] = 0.05  # s
    x = None
    refine = 2
    names = tuple(vg.name for vg in goal.vehicles)
    res = None
    iterations = 0
    for rnd in range(1, rounds + 1):
        problem = _Problem(goal, margins, refine=refine)
        if x is None:
            # Phase 1 without the torsion constraints, whose linearization is poor far from a
            # solution; phase 2 (below) adds them, starting from the phase-1 optimum.
            x = problem.x0()
            if not all(v.planar for v in problem.veh):
                phase1 = _Problem(goal, margins, frozenset({"torsion"}))
                first = _solve(phase1, x, goal.max_iterations)
                iterations += int(first.nit)
                x = first.x
        res = _solve(problem, x, goal.max_iterations)
        iterations += int(res.nit)
        x = res.x
        ctrl = [
            v.ctrl(x[problem.offsets[i] : problem.offsets[i + 1]])
            for i, v in enumerate(problem.veh)
        ]
        ver = verify(goal, ctrl)
        failed = ver.failed
        if not failed:
            return Plan(
                goal=goal,
                control_points=tuple(ctrl),
                paths=ver.paths,
                profiles=ver.profiles,
                checks=tuple(c for c, _, _ in ver.checks),
                separation=ver.separation,
                arrival_margin=ver.arrival_margin,
                objective=float(res.fun),
                iterations=iterations,
                converged=bool(res.success),
                message=str(res.message),
                seconds=time.perf_counter() - start,
                rounds=rnd,
                names=names,
                check_vehicles=tuple(tuple(names[j] for j in v) for _, v, _ in ver.checks),
            )
        worst = max(failed, key=lambda c: _relative_violation(c[0]))
        fam_g, veh_g, val_g = problem.worst_group(x)
        if not res.success and val_g < -1e-6:
            # SLSQP stopped on an infeasible point: a local failure, not a proof. Report the
            # optimizer's most violated constraint group as the binding one.
            raise _optimizer_stopped(
                goal, names, failed, fam_g, veh_g, val_g, str(res.message), problem, x
            )
        for c, _, fam in failed:
            if fam == "margin":
                margins[fam] += (c.bound - c.worst) + 0.1
            else:
                # a violation between grid points: tighten the bound (at most by half) and,
                # for torsion, refine its grid
                margins[fam] = min(margins[fam] + max(_relative_violation(c), 0.0) + 0.01, 0.5)
                if fam == "torsion":
                    refine = min(2 * refine, 16)
    assert res is not None
    c, veh, _ = worst
    raise PlanInfeasible(
        c.name,
        tuple(names[i] for i in veh),
        c.worst,
        c.bound,
        c.equation,
        f"still violated after {rounds} rounds of tightening the grid constraints",
        proven=False,
        unit=check_unit(c),
    )


# optimizer constraint group -> (family of the verification checks, equation)
_GROUPS = {
    "curvature": ("curvature", "(2.3b)"),
    "torsion": ("torsion", "(2.3b)"),
    "flight-path angle": ("gamma", "(2.3b)"),
    "desired speed": ("speed", "(2.3a)"),
    "end parameterization": ("", ""),
    "arrival margin": ("margin", ""),
    "roll rate": ("roll", "(beyond 2.3)"),
    "spatial clearance": ("clearance", "(2.4)"),
    "clearance in time": ("clearance", "(2.5)"),
}


def _optimizer_stopped(
    goal: Goal,
    names: tuple[str, ...],
    failed: list[tuple[BoundCheck, tuple[int, ...], str]],
    group: str,
    vehicles: tuple[int, ...],
    value: float,
    message: str,
    problem: Any = None,
    x: Array | None = None,
) -> PlanInfeasible:
    """``PlanInfeasible(proven=False)`` naming the optimizer's most violated constraint group;
    worst value and bound come from the exact check of that family when it failed too, else the
    group's normalized grid value (>= 0 required) is reported."""
    family, eq = _GROUPS.get(group, ("", ""))
    if group == "arrival margin":
        eq = "(2.4)" if goal.deconfliction == "space" else "(2.5)"
    why = f"optimizer stopped: {message}"
    same = [f for f in failed if f[2] == family and set(f[1]) & set(vehicles)]
    same = same or [f for f in failed if f[2] == family]
    who = tuple(names[i] for i in vehicles)
    if same:
        c, _, _ = max(same, key=lambda f: _relative_violation(f[0]))
        return PlanInfeasible(
            group, who, c.worst, c.bound, c.equation, why, proven=False, unit=check_unit(c)
        )
    if group == "desired speed" and problem is not None and x is not None and vehicles:
        # the length rows of (2.3a): report the cruise speed the path length asks for
        i = vehicles[0]
        v = problem.veh[i]
        ell = v.length(v.ctrl(x[problem.offsets[i] : problem.offsets[i + 1]]))
        vg = goal.vehicles[i]
        v0, T0, vf, T1 = _transitions(goal, vg)
        v_c = (ell - 0.5 * (v0 * T0 + vf * T1)) / (vg.arrival_time - 0.5 * (T0 + T1))
        lo, hi = cruise_interval(goal, vg)
        low = v_c < lo
        return PlanInfeasible(
            "minimum desired speed" if low else "maximum desired speed",
            who,
            v_c,
            lo if low else hi,
            "(2.3a)",
            f"{why}; the path of {ell:.1f} m asks for this cruise speed",
            proven=False,
            unit="m/s",
        )
    return PlanInfeasible(
        f"{group} (normalized grid constraint)", who, value, 0.0, eq, why, proven=False
    )

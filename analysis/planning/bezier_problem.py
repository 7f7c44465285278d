"""The single-Bézier family: one curve of degree d per vehicle (``BezierVehicle``: the affine map
from decision variables to control points, and the initial guess) and the grid constraints of
(2.3)-(2.5) with exact Jacobians (``BezierProblem``); see ``analysis.planning.optimize``."""

from __future__ import annotations

import math
from collections.abc import Iterable
from itertools import combinations
from typing import Any

import numpy as np
from numpy.polynomial.legendre import leggauss

from analysis.planning.bezier import derivative_matrices
from analysis.planning.goals import Goal, VehicleGoal
from analysis.planning.kernels import (
    control_point_rows,
    curvature_rate,
    curvature_torsion_rows,
    sin_gamma,
    smoothness_integrand,
)
from analysis.planning.speeds import (
    cruise_interval,
    length_of_cruise,
    profile_knots,
    smoothstep_abscissa,
    speed_transitions,
)

Array = np.ndarray
_EZ = np.array([0.0, 0.0, 1.0])


class BezierVehicle:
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
        v0, _, vf, _ = speed_transitions(goal, vg)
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
        # derivative matrices of the roll-rate and torsion grids, built by ``BezierProblem``
        self.Droll: list[Array] | None = None
        self.Dtor: list[Array] | None = None
        self.Dtor_refine = 0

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


class BezierProblem:
    def __init__(
        self,
        goal: Goal,
        margins: dict[str, float],
        skip: frozenset[str] = frozenset(),
        refine: int = 2,
        pairs: Iterable[tuple[int, int]] | None = None,
    ):
        """``pairs``: the vehicle pairs that get clearance rows (default all)."""
        self.goal = goal
        self.pairs = sorted(pairs) if pairs is not None else list(combinations(range(goal.n), 2))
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
        self.veh = [BezierVehicle(goal, vg, u, gl_u, gl_w) for vg in goal.vehicles]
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
        self.F1 = [derivative_matrices(v.d, nodes, 1)[1] for v in self.veh]
        # dr'/dz at the nodes times the quadrature weights, (nodes, 3, nz): |r'| integrated
        # per cell has the gradient sum_nodes (r' / |r'|) . FM
        w = np.tile(self.uf_w, len(uf) - 1)
        self.FM = [
            np.einsum("nk,kxq->nxq", F1, v.M.reshape(v.d + 1, 3, -1)) * w[:, None, None]
            for F1, v in zip(self.F1, self.veh, strict=True)
        ]

    def _time_positions(self, k: int, z: Array) -> tuple[Array, Array]:
        """Desired positions p_d(t_d) on the time grid and their Jacobian wrt z (analytic:
        p = r(u(t)), with u from arc length s(u) = sigma(t; ell_f), so
        du/dz = (d sigma/d ell_f  d ell_f/dz - ds(u)/dz) / |r'(u)|)."""
        v = self.veh[k]
        P = v.ctrl(z)
        F1 = self.F1[k]
        R1 = F1 @ P  # r' at the quadrature nodes, (cells * 3, 3)
        nrm = np.linalg.norm(R1, axis=1)
        speed = nrm.reshape(-1, 3) @ self.uf_w
        s = np.concatenate([[0.0], np.cumsum(speed)])
        # d|r'|/dz at each node, integrated per cell and accumulated: ds(u_grid)/dz
        g_node = np.einsum("nx,nxq->nq", R1 / nrm[:, None], self.FM[k])
        g_cell = g_node.reshape(len(speed), 3, -1).sum(axis=1)
        ds_dz = np.zeros((len(speed) + 1, v.nz))
        np.cumsum(g_cell, axis=0, out=ds_dz[1:])
        L = s[-1]
        t_i = v.vg.arrival_time
        t = np.minimum(self.t_grid, t_i)
        kt, kv = profile_knots(self.goal, v.vg, L)
        sigma = smoothstep_abscissa(t, kt, kv)
        hL = 1e-6 * max(L, 1.0)
        kt2, kv2 = profile_knots(self.goal, v.vg, L + hL)
        dsig_dL = (smoothstep_abscissa(t, kt2, kv2) - sigma) / hL  # sigma is affine in ell_f
        sigma = np.clip(sigma, 0.0, L)
        uu = np.interp(sigma, s, self.uf)
        cell = np.clip(np.searchsorted(s, sigma, side="right") - 1, 0, len(speed) - 1)
        frac = (sigma - s[cell]) / np.maximum(s[cell + 1] - s[cell], 1e-300)
        ds_u = ds_dz[cell] + frac[:, None] * (ds_dz[cell + 1] - ds_dz[cell])
        B, D1 = derivative_matrices(v.d, uu, 1)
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

    def _roll_D(self, v: BezierVehicle) -> list[Array]:
        """Derivative matrices on the roll-rate grid: the constraint grid plus points
        clustered towards both ends."""
        if v.Droll is None:
            ends = np.array([1e-3, 3e-3, 1e-2, 2e-2, 3e-2, 5e-2])
            u = np.unique(np.concatenate([np.linspace(0, 1, self.goal.grid), ends, 1 - ends]))
            v.Droll = derivative_matrices(v.d, u, 3)
        return v.Droll

    def _torsion_D(self, v: BezierVehicle) -> list[Array]:
        """Derivative matrices on the torsion grid: ``refine`` times the grid density, without
        the end points (where r' x r'' = 0 exactly) but with points clustered towards them,
        where the curvature grows from zero and torsion is ill-conditioned."""
        if v.Dtor is None or v.Dtor_refine != self.refine:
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
            fs, fs_v, fs_a = smoothness_integrand(vg_, ag_)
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
            ct = curvature_torsion_rows(V, A, Jr, kmax, tmax, kfl)[:1]
            if not (v.planar or "torsion" in self.skip):
                # torsion on its own, finer grid (``_torsion_grid``)
                Dtor = self._torsion_D(v)
                ct += curvature_torsion_rows(
                    Dtor[1] @ P, Dtor[2] @ P, Dtor[3] @ P, kmax, tmax, kfl
                )[1:]
            for fam, (g, gv, ga, gj) in zip(("curvature", "torsion", "torsion"), ct, strict=False):
                Dt = v.D if fam == "curvature" else Dtor
                rows.append(g)
                jac_full = np.zeros((len(g), nx))
                jac_full[:, sl] = control_point_rows(gv, Dt[1], ga, Dt[2], gj, Dt[3]) @ v.M
                jac.append(jac_full)
                labels.append((fam, (i,), len(g)))
            # roll rate (v^3/g) |d(k1, k2)/d ell| (analysis.roll_rate) on a grid with points
            # clustered at the ends, where the curvature grows from zero; forward-difference
            # Jacobian (the map z -> P is affine, so all columns come in one batch)
            Dr = self._roll_D(v)
            rmax = lim["roll_rate_max"] * (1 - mg["roll"])
            rscale = v.v_roll**3 / 9.80665 / rmax
            g_r = 1.0 - rscale * curvature_rate(Dr[1] @ P, Dr[2] @ P, Dr[3] @ P)
            hz = 1e-7
            dP = (v.M * hz).T.reshape(-1, v.d + 1, 3)  # (nz, d+1, 3)
            Pk = P[None] + dP
            g_k = 1.0 - rscale * curvature_rate(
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
            sg, dsg = sin_gamma(V)
            gspan = lim["gamma_max"] - lim["gamma_min"]
            gm = mg["gamma"] * gspan / 2
            Jg = control_point_rows(dsg, v.D[1]) @ v.M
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
                for j, k in self.pairs:
                    pj, slj, wj = grid_pos[j]
                    pk, slk, wk = grid_pos[k]
                    diff = pj[:, None, :] - pk[None, :, :]
                    d2 = np.einsum("abx,abx->ab", diff, diff)
                    b = np.argmin(d2, axis=1)
                    r = pj - pk[b]
                    rows.append(np.einsum("ax,ax->a", r, r) / E**2 - 1.0)
                    jf = np.zeros((len(b), nx))
                    jf[:, slj] = (
                        2 * np.einsum("ax,ak->akx", r, wj.D[0]).reshape(len(b), -1) @ wj.M
                    ) / E**2
                    jf[:, slk] = (
                        -2 * np.einsum("ax,ak->akx", r, wk.D[0][b]).reshape(len(b), -1) @ wk.M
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
                for j, k in self.pairs:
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

    def close_pairs(self, x: Array, within: float = 5.0) -> set[tuple[int, int]]:
        """The pairs of vehicles that come closer than ``within`` x E at x: at equal t_d on
        the time grid (2.5), or anywhere on the constraint grids (2.4)."""
        time_mode = self.goal.deconfliction == "time"
        pos = []
        for i, v in enumerate(self.veh):
            z = x[self.offsets[i] : self.offsets[i + 1]]
            pos.append(self._time_positions(i, z)[0] if time_mode else v.D[0] @ v.ctrl(z))
        out = set()
        for j, k in combinations(range(self.goal.n), 2):
            if time_mode:
                d = float(np.linalg.norm(pos[j] - pos[k], axis=1).min())
            else:
                d = float(np.linalg.norm(pos[j][:, None, :] - pos[k][None, :, :], axis=2).min())
            if d < within * self.goal.clearance:
                out.add((j, k))
        return out

    def worst_group(self, x: Array) -> tuple[str, tuple[int, ...], float]:
        """The constraint family, vehicles and normalized value of the most violated one."""
        _, _, c, _ = self.evaluate(x)
        best: tuple[str, tuple[int, ...], float] = ("", (), np.inf)
        start = 0
        for fam, veh, cnt in self.labels:
            val = float(np.min(c[start : start + cnt])) if cnt else np.inf
            if val < best[2]:
                best = (fam, veh, val)
            start += cnt
        return best

    def x0(self) -> Array:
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

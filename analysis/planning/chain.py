"""Planar-piece chains for goals that change altitude: turn, climb, turn (Sec. 2.2.1).

Why
---
One Bézier curve with straight (zero-curvature) ends that must both turn and climb passes
through near-zero curvature while its osculating plane rotates; there the Frenet torsion of
(2.3b), tau = (r' x r'') . r''' / |r' x r''|^2, is huge although the flight is benign. This
family avoids it by construction: every piece is a *planar* Bézier curve, so tau = 0
identically on every piece (``analysis.paths`` records w = kappa^2 tau = 0 on pieces with
coplanar control points), and pieces in different planes meet only where the curvature is
zero (a tangent-continuous join of two planar curves with nonzero curvature would need the
curvature vector in both planes, i.e. along the tangent). The idea is that of the
"turn-straight-turn" paths of Dubins (1957) and of their 3D extension by climbing on the
straight stretch (Chitsaz & LaValle, "Time-optimal paths for a Dubins airplane", CDC 2007),
with the circular arcs replaced by Bézier turns whose curvature grows from zero, so that the
curvature is continuous (G2) and its rate, hence the roll rate (``analysis.roll_rate``), is
bounded.

Pieces of vehicle i (NED, level end tangents t0, t_f):

1. a horizontal turn at the initial altitude, a Bézier curve of degree d: P0 = p0, P1 = p0 +
   a0 t0, P2 = p0 + 2 a0 t0 (zero curvature and r'' = 0 at p0), d - 5 free points in the
   horizontal plane, P_{d-2} = A - 2 a1 s, P_{d-1} = A - a1 s, P_d = A;
2. a climb in the vertical plane through A along the horizontal direction s = (B - A)_h /
   |(B - A)_h|: the quintic Q_k = A + (k/5) L s + (0 for k < 3, else dz) e_z, k = 0..5, whose
   altitude is the C2 smoothstep h(x) = dz (10x^3 - 15x^4 + 6x^5) of the horizontal fraction x
   (level, zero-curvature ends; steepest slope 1.875 dz / L; a straight line when dz = 0);
3. a horizontal turn at the final altitude from B (direction s) to p_f (direction t_f), as 1.

Decision variables (scaled by the chord S): A and B in plan view, the handles a0, a1, b0, b1
and the free points of both turns. The constraints of ``optimize`` are applied on grids:
curvature, flight-path angle, the roll rate (v^3/g)|d kappa/d ell| (exact for a planar piece:
d kappa_s/du = ((r' x r''') . n |r'|^2 - 3 ((r' x r'') . n)(r' . r'')) / |r'|^5), the length
interval of (2.3a), the arrival margin, and the clearance in space (2.4) or in time (2.5).
Curvature and roll rate enter as ``kernels.bounded`` of their ratio to the bound.
Jacobians are forward differences per vehicle (a vehicle's variables move only its own rows,
the margin rows and the clearance rows of its pairs). The result is verified by
``optimize.verify`` with the independent checks, exactly as a single-Bézier plan.

Initial guesses (multi-start, ``initial_guesses``): a Dubins-like construction with the
straight stretch along the chord (start and end of the climb at fractions (0.25, 0.75),
(0.15, 0.85), (0.35, 0.65) of it), handles a tenth of the turn chords; the first that verifies
is returned.
"""

from __future__ import annotations

import math
import time
from itertools import combinations
from typing import Any

import numpy as np
from numpy.polynomial.legendre import leggauss
from scipy.optimize import minimize

from analysis.planning.bezier import bernstein_matrix, derivative_matrices
from analysis.planning.goals import Goal, VehicleGoal
from analysis.planning.kernels import bounded
from analysis.planning.result import PlanInfeasible
from analysis.planning.speeds import (
    SMOOTHSTEP_PEAK,
    cruise_interval,
    length_of_cruise,
    profile_knots,
    smoothstep_abscissa,
    speed_transitions,
)
from analysis.planning.verify import FAMILIES, relative_violation, tighten, unmet, verify

Array = np.ndarray
G = 9.80665
_EZ = np.array([0.0, 0.0, 1.0])


def _triple(v: Array, a: Array, n: Array) -> Array:
    """(v x a) . n over the last axis (n: (3,) or broadcastable to v)."""
    return (
        (v[..., 1] * a[..., 2] - v[..., 2] * a[..., 1]) * n[..., 0]
        + (v[..., 2] * a[..., 0] - v[..., 0] * a[..., 2]) * n[..., 1]
        + (v[..., 0] * a[..., 1] - v[..., 1] * a[..., 0]) * n[..., 2]
    )


def applies(vg: VehicleGoal) -> bool:
    """The chain family needs level end tangents (turns in horizontal planes)."""
    b = vg.boundary
    return abs(b.t0[2]) < 1e-9 and abs(b.tf[2]) < 1e-9


class ChainVehicle:
    """Map z -> three pieces of control points, grids and per-vehicle constraint rows."""

    def __init__(self, goal: Goal, vg: VehicleGoal, degree: int = 7, m: int = 30):
        b = vg.boundary
        self.goal, self.vg, self.d = goal, vg, degree
        self.margins: dict[str, float] = {}
        self._flown_at: tuple[Array, tuple[float, Array, Array]] | None = None
        self.p0, self.t0, self.pf, self.tf = b.p0, b.t0, b.pf, b.tf
        self.dz = float(b.pf[2] - b.p0[2])
        self.chord = float(np.linalg.norm((b.pf - b.p0)[:2]))
        self.S = max(self.chord, 1.0)
        v_lo, v_hi = cruise_interval(goal, vg, goal.design_margin)
        self.ell_lo = length_of_cruise(goal, vg, v_lo)
        self.ell_hi = length_of_cruise(goal, vg, v_hi)
        v0, _, vf, _ = speed_transitions(goal, vg)
        self.v_roll = max(v_hi, v0, vf)
        self.nf = degree - 5
        self.nz = 8 + 4 * self.nf
        u = np.linspace(0.0, 1.0, m)
        self.Dt = derivative_matrices(degree, u, 3)
        self.Dc = derivative_matrices(5, u, 3)
        xg, wg = leggauss(4)
        edges = np.linspace(0.0, 1.0, 17)
        gl_u = 0.5 * (edges[:-1, None] + edges[1:, None]) + 0.5 * np.diff(edges)[:, None] * xg
        self.gl_w = (0.5 * np.diff(edges)[:, None] * wg).ravel()
        self.Gt = derivative_matrices(degree, gl_u.ravel(), 2)
        self.Gc = derivative_matrices(5, gl_u.ravel(), 2)
        # cumulative arc length on a fine grid (time clearance)
        self.uf = np.linspace(0.0, 1.0, 129)
        self.Ft = derivative_matrices(degree, self.uf, 1)[1]
        self.Fc = derivative_matrices(5, self.uf, 1)[1]
        lim = vg.limits
        gmax = min(abs(lim["gamma_max"]) if self.dz < 0 else abs(lim["gamma_min"]), 1.4)
        self.L_min = SMOOTHSTEP_PEAK * abs(self.dz) / max(math.tan(gmax * 0.9), 1e-6)

    # -- geometry --------------------------------------------------------------------------
    def pieces(self, z: Array) -> list[Array]:
        """The control points of the three pieces (turn, climb, turn) of ``z``."""
        return [P[0] for P in self.pieces_batch(z[None])]

    def pieces_batch(self, Z: Array) -> tuple[Array, Array, Array]:
        """``pieces`` of each row of Z (K, nz): arrays (K, d+1, 3), (K, 6, 3), (K, d+1, 3)."""
        S, d, nf, K = self.S, self.d, self.nf, Z.shape[0]
        p0, t0, pf, tf = self.p0, self.t0, self.pf, self.tf
        z0, zf = p0[2], pf[2]
        A = np.empty((K, 3))
        A[:, :2], A[:, 2] = p0[:2] + Z[:, 0:2] * S, z0
        B = np.empty((K, 3))
        B[:, :2], B[:, 2] = p0[:2] + Z[:, 2:4] * S, zf
        a0, a1, b0, b1 = (Z[:, 4:8] * S).T[:, :, None]
        hv = (B - A)[:, :2]
        L = np.hypot(hv[:, 0], hv[:, 1])
        s = np.tile(t0, (K, 1))
        ok = L > 0
        s[ok, :2] = hv[ok] / L[ok, None]
        s[ok, 2] = 0.0
        T1 = np.empty((K, d + 1, 3))
        T1[:, 0], T1[:, 1], T1[:, 2] = p0, p0 + a0 * t0, p0 + 2 * a0 * t0
        T1[:, 3 : 3 + nf, :2] = p0[:2] + Z[:, 8 : 8 + 2 * nf].reshape(K, nf, 2) * S
        T1[:, 3 : 3 + nf, 2] = z0
        T1[:, d - 2], T1[:, d - 1], T1[:, d] = A - 2 * a1 * s, A - a1 * s, A
        C = A[:, None, :] + (np.arange(6) / 5.0)[None, :, None] * (L[:, None] * s)[:, None, :]
        C[:, :3, 2], C[:, 3:, 2] = z0, zf
        T2 = np.empty((K, d + 1, 3))
        T2[:, 0], T2[:, 1], T2[:, 2] = B, B + b0 * s, B + 2 * b0 * s
        T2[:, 3 : 3 + nf, :2] = p0[:2] + Z[:, 8 + 2 * nf :].reshape(K, nf, 2) * S
        T2[:, 3 : 3 + nf, 2] = zf
        T2[:, d - 2], T2[:, d - 1], T2[:, d] = pf - 2 * b1 * tf, pf - b1 * tf, pf
        return T1, C, T2

    def _geom(self, k: int, P: Array) -> tuple[Array, ...]:
        """Grid values of piece k (0, 2: turns, 1: climb) for control points P (K, n, 3):
        signed curvature and its arc-length rate in the piece's plane, sin gamma, positions,
        length, bending energy, and the cumulative arc length on ``uf``."""
        D, Gm, F = (self.Dt, self.Gt, self.Ft) if k != 1 else (self.Dc, self.Gc, self.Fc)
        if k == 1:  # the normal of the climb's vertical plane
            hv = P[:, -1, :2] - P[:, 0, :2]
            hn = np.maximum(np.hypot(hv[:, 0], hv[:, 1]), 1e-300)
            n = np.zeros((P.shape[0], 1, 3))
            n[:, 0, 0], n[:, 0, 1] = hv[:, 1] / hn, -hv[:, 0] / hn
        else:
            n = _EZ
        v, a, j = D[1] @ P, D[2] @ P, D[3] @ P
        sp2 = (v * v).sum(axis=-1)
        sp = np.sqrt(sp2)
        ca = _triple(v, a, n)
        cj = _triple(v, j, n)
        kap = ca / (sp2 * sp)
        rate = (cj * sp2 - 3.0 * ca * (v * a).sum(axis=-1)) / sp2**3
        sg = -v[..., 2] / sp
        pos = D[0] @ P
        gv, ga = Gm[1] @ P, Gm[2] @ P
        gs2 = (gv * gv).sum(axis=-1)
        gs = np.sqrt(gs2)
        ell = gs @ self.gl_w
        cg = _triple(gv, ga, n)
        bend = (cg * cg / (gs2 * gs2 * gs)) @ self.gl_w
        fs = np.linalg.norm(F @ P, axis=-1)
        steps = 0.5 * (fs[:, 1:] + fs[:, :-1]) * np.diff(self.uf)
        cum = np.concatenate([np.zeros((P.shape[0], 1)), np.cumsum(steps, axis=1)], axis=1)
        return kap, rate, sg, pos, ell, bend, cum

    def state(self, Z: Array, t_grid: Array | None) -> dict[str, Any]:
        """Everything the constraints need from one vehicle, for each row of Z (K, nz)."""
        lim = self.vg.limits
        pieces = self.pieces_batch(Z)
        C = pieces[1]
        L = np.hypot(*(C[:, -1, :2] - C[:, 0, :2]).T)
        geo = [self._geom(k, P) for k, P in enumerate(pieces)]
        kap_a = np.concatenate([g[0] for g in geo], axis=1)
        rate_a = np.concatenate([g[1] for g in geo], axis=1)
        sg = geo[1][2]
        ell = geo[0][4] + geo[1][4] + geo[2][4]
        mg = self.margins
        kmax = lim["kappa_max"] * (1 - mg["curvature"])
        roll = self.v_roll**3 / G * np.abs(rate_a) / (lim["roll_rate_max"] * (1 - mg["roll"]))
        gspan = lim["gamma_max"] - lim["gamma_min"]
        gm = mg["gamma"] * gspan / 2
        rows = [
            bounded(kap_a / kmax),
            bounded(roll),
            math.sin(lim["gamma_max"] - gm) - sg,  # the turns are level: gamma = 0
            sg - math.sin(lim["gamma_min"] + gm),
            np.stack([(ell - self.ell_lo) / self.S, (self.ell_hi - ell) / self.S], axis=1),
            (L - self.L_min)[:, None] / self.S,
            Z[:, 4:8] - 0.01,
        ]
        out = {
            "rows": np.concatenate(rows, axis=1),
            "ell": ell,
            "bend": geo[0][5] + geo[1][5] + geo[2][5],
            "pos": np.concatenate([g[3] for g in geo], axis=1),
        }
        if t_grid is not None:
            out["tpos"] = self._time_positions(pieces, [g[6] for g in geo], ell, t_grid)
        return out

    def _flown(self, t_grid: Array) -> tuple[float, Array, Array]:
        """(e0, sigma0, dsigma/dell_f): the arc length flown by each t_d of ``t_grid`` on a
        path of length e0, and its derivative in the path length (the profile of Sec. 2.2.1
        is affine in ell_f), computed once per grid."""
        if self._flown_at is None or self._flown_at[0] is not t_grid:
            t = np.minimum(t_grid, self.vg.arrival_time)
            e0, e1 = self.ell_lo, self.ell_lo + self.S
            s0 = smoothstep_abscissa(t, *profile_knots(self.goal, self.vg, e0))
            s1 = smoothstep_abscissa(t, *profile_knots(self.goal, self.vg, e1))
            self._flown_at = (t_grid, (e0, s0, (s1 - s0) / (e1 - e0)))
        return self._flown_at[1]

    def _time_positions(
        self, pieces: tuple[Array, ...], cums: list[Array], ell: Array, t_grid: Array
    ) -> Array:
        """p_d(t_d) on ``t_grid`` (K, T, 3): the arc length flown by t_d (affine in ell_f,
        Sec. 2.2.1) located on the pieces through their cumulative arc lengths ``cums``."""
        starts = [np.zeros(len(ell)), cums[0][:, -1]]
        starts.append(starts[1] + cums[1][:, -1])
        total = starts[2] + cums[2][:, -1]
        vg = self.vg
        t_i = vg.arrival_time
        e0, s0, slope = self._flown(t_grid)
        sigma = s0 + (ell - e0)[:, None] * slope
        sigma = np.clip(sigma * (total / ell)[:, None], 0.0, total[:, None])
        piece = (sigma >= starts[1][:, None]).astype(int) + (sigma >= starts[2][:, None])
        out = np.empty(sigma.shape + (3,))
        for k, P in enumerate(pieces):
            local = sigma - starts[k][:, None]
            u = np.stack(
                [np.interp(lr, cr, self.uf) for lr, cr in zip(local, cums[k], strict=True)]
            )
            B = bernstein_matrix(P.shape[1] - 1, u.ravel()).reshape(u.shape + (-1,))
            sel = piece == k
            out[sel] = (B @ P)[sel]
        after = t_grid > t_i
        if np.any(after):
            ap = self.goal.approach
            ta = t_grid[after]
            if ap is not None:
                e = np.clip(ap.speed * (ta - t_i), 0.0, ap.path.length)
                out[:, after] = ap.path.position(e)
            else:
                b = vg.boundary
                out[:, after] = b.pf + (ta - t_i)[:, None] * b.vf * b.tf
        return out

    # -- initial guesses -------------------------------------------------------------------
    def guess(self, fa: float, fb: float, bulge: float = 0.0) -> Array:
        """Dubins-like start: the climb on the chord between fractions fa and fb, turns with
        handles a tenth of their chords and free points on the turn chords (shifted sideways
        by ``bulge`` x S, to lengthen the path)."""
        S, nf = self.S, self.nf
        p0, pf = self.p0[:2], self.pf[:2]
        ch = pf - p0
        A = p0 + fa * ch
        B = p0 + fb * ch
        lat = np.array([-ch[1], ch[0]]) / max(np.hypot(*ch), 1e-300)
        z = np.zeros(self.nz)
        z[0:2] = (A - p0) / S
        z[2:4] = (B - p0) / S
        c1 = float(np.hypot(*(A - p0)))
        c2 = float(np.hypot(*(pf - B)))
        z[4:8] = [0.1 * c1 / S, 0.1 * c1 / S, 0.1 * c2 / S, 0.1 * c2 / S]
        s = (B - A) / max(np.hypot(*(B - A)), 1e-300)
        q1a = p0 + 0.2 * c1 * self.t0[:2]
        q1b = A - 0.2 * c1 * s
        q2a = B + 0.2 * c2 * s
        q2b = pf - 0.2 * c2 * self.tf[:2]
        for k in range(nf):
            f = (k + 1) / (nf + 1)
            w = math.sin(math.pi * f) * bulge * S
            z[8 + 2 * k : 10 + 2 * k] = (q1a + f * (q1b - q1a) + w * lat - p0) / S
            z[8 + 2 * nf + 2 * k : 10 + 2 * nf + 2 * k] = (q2a + f * (q2b - q2a) + w * lat - p0) / S
        return z


class ChainProblem:
    """The chain-family version of (2.4)/(2.5) with forward-difference Jacobians."""

    def __init__(
        self,
        goal: Goal,
        margins: dict[str, float],
        degree: int = 7,
        near: list[Array] | None = None,
        pairs: set[tuple[int, int]] | None = None,
    ):
        self.goal, self.margins = goal, margins
        self.veh = [ChainVehicle(goal, vg, degree) for vg in goal.vehicles]
        for v in self.veh:
            v.margins = margins
        self.off = np.cumsum([0] + [v.nz for v in self.veh])
        self.nx = int(self.off[-1])
        self.S_tot = sum(v.S for v in self.veh)
        self.t_grid = None
        if goal.deconfliction == "time" and goal.n >= 2:
            t_arr = [vg.arrival_time for vg in goal.vehicles]
            horizon = min(t_arr)
            if goal.approach is not None:
                t_gs = goal.approach.path.length / goal.approach.speed
                horizon = min(max(t_arr), min(t_arr) + t_gs)
            self.t_grid = np.linspace(0.0, horizon, goal.grid)[1:]
        self._cache: tuple[bytes, Any] | None = None
        self._vcache: tuple[bytes, Any] | None = None
        # Clearance rows only for the pairs that come within 5 E at one of the points ``near``
        # (e.g. the initial guess) or are given in ``pairs``; the exact verification checks
        # every pair, and a pair it finds too close is added for the next round.
        self.pairs = list(combinations(range(goal.n), 2))
        if near is not None:
            keep = set(pairs or ())
            for xr in near:
                st = self._states(xr)
                keep |= {
                    (j, k)
                    for j, k in self.pairs
                    if float(self._pair_rows(st[j], st[k]).min()) < 24.0
                }
            self.pairs = sorted(keep)

    def _states(self, x: Array) -> list[dict[str, Any]]:
        """Each vehicle's ``state`` at x, with a batch axis of length 1."""
        return [v.state(x[None, self.off[i] : self.off[i + 1]], self.t_grid)
                for i, v in enumerate(self.veh)]  # fmt: skip

    def _f(self, st: dict[str, Any], v: ChainVehicle) -> Array:
        R2 = 1.0 / v.vg.limits["kappa_max"] ** 2
        return (st["ell"] + self.goal.smoothness_weight * R2 * st["bend"]) / self.S_tot

    def _margin_rows(self, ells: Array) -> Array:
        """The arrival-margin rows of (2.4)/(2.5) for path lengths ``ells`` (..., n)."""
        goal = self.goal
        t1 = goal.vehicles[0].arrival_time
        target = goal.arrival_margin + self.margins["margin"]
        off = np.array([vg.arrival_time - t1 for vg in goal.vehicles])
        early = ells / np.array([vg.limits["vd_min"] for vg in goal.vehicles]) - off
        late = ells / np.array([vg.limits["vd_max"] for vg in goal.vehicles]) - off
        val = early[..., :, None] - late[..., None, :] - target
        return val.reshape(val.shape[:-2] + (-1,)) / 10.0

    def _pair_rows(self, a: dict[str, Any], b: dict[str, Any]) -> Array:
        """Clearance rows of one pair (batch axes broadcast): in time, on ``t_grid``; in
        space, the closest approach of each run of 6 grid points to the other path."""
        E = self.goal.clearance * (1 + self.margins["clearance"])
        if self.t_grid is not None:
            r = a["tpos"] - b["tpos"]
            return np.einsum("...x,...x->...", r, r) / E**2 - 1.0
        mu = b["pos"].mean(axis=-2, keepdims=True)
        pa, pb = a["pos"] - mu, b["pos"] - mu
        d2 = (
            (pa * pa).sum(axis=-1)[..., :, None]
            + (pb * pb).sum(axis=-1)[..., None, :]
            - 2.0 * pa @ np.swapaxes(pb, -1, -2)
        )
        rows = np.concatenate([d2.min(axis=-1), d2.min(axis=-2)], axis=-1)
        return rows.reshape(rows.shape[:-1] + (-1, 6)).min(axis=-1) / E**2 - 1.0

    def values(self, x: Array) -> tuple[float, Array, Any]:
        """Objective, constraint rows and the pieces of information the Jacobian reuses."""
        key = x.tobytes()
        if self._vcache is not None and self._vcache[0] == key:
            return self._vcache[1]
        st = self._states(x)
        f = float(sum(self._f(s, v)[0] for s, v in zip(st, self.veh, strict=True)))
        own = [s["rows"][0] for s in st]
        ells = np.array([s["ell"][0] for s in st])
        marg = self._margin_rows(ells)
        pair = [self._pair_rows(st[j], st[k])[0] for j, k in self.pairs]
        c = np.concatenate(own + [marg] + pair)
        out = (f, c, (st, own, ells, marg, pair))
        self._vcache = (key, out)
        return out

    def evaluate(self, x: Array) -> tuple[float, Array, Array, Array]:
        key = x.tobytes()
        if self._cache is not None and self._cache[0] == key:
            return self._cache[1]
        f, c, (st, own, ells, marg, pair) = self.values(x)
        # Jacobian by forward differences, vehicle by vehicle: one batch of the vehicle's
        # state at z and at its nz steps
        n_own = np.cumsum([0] + [len(r) for r in own])
        base_m = int(n_own[-1])
        n_pair = np.cumsum([0] + [len(r) for r in pair]) + base_m + len(marg)
        J = np.zeros((len(c), self.nx))
        df = np.zeros(self.nx)
        h = 1e-7
        # pairs farther apart than 3 E everywhere get no Jacobian rows (they cannot become
        # active within one step of the optimizer; their values are still constraints)
        far = [float(r.min()) > 8.0 for r in pair]

        def slope(rows: Array) -> Array:
            return ((rows[1:] - rows[0]) / h).T

        for i, v in enumerate(self.veh):
            cols = slice(self.off[i], self.off[i + 1])
            Z = x[cols] + h * np.eye(v.nz + 1, v.nz, -1)  # row 0: z itself
            s2 = v.state(Z, self.t_grid)
            df[cols] = slope(self._f(s2, v))
            J[n_own[i] : n_own[i + 1], cols] = slope(s2["rows"])
            e2 = np.tile(ells, (v.nz + 1, 1))
            e2[:, i] = s2["ell"]
            J[base_m : base_m + len(marg), cols] = slope(self._margin_rows(e2))
            for p, (a, b) in enumerate(self.pairs):
                if far[p] or i not in (a, b):
                    continue  # inactive (every row well above the clearance) or not i's
                r2 = self._pair_rows(s2, st[b]) if i == a else self._pair_rows(st[a], s2)
                J[n_pair[p] : n_pair[p + 1], cols] = slope(r2)
        out = (f, df, c, J)
        self._cache = (key, out)
        return out

    def ctrl(self, x: Array) -> list[list[Array]]:
        return [v.pieces(x[self.off[i] : self.off[i + 1]]) for i, v in enumerate(self.veh)]

    def guesses(self) -> list[Array]:
        out = []
        for fa, fb in ((0.25, 0.75), (0.15, 0.85), (0.35, 0.65)):
            out.append(np.concatenate([v.guess(fa, fb) for v in self.veh]))
        return out

    def solve(self, x0: Array, max_iter: int):
        cons = {
            "type": "ineq",
            "fun": lambda x: self.values(x)[1],
            "jac": lambda x: self.evaluate(x)[3],
        }
        return minimize(
            lambda x: self.values(x)[0],
            x0,
            jac=lambda x: self.evaluate(x)[1],
            method="SLSQP",
            bounds=self.bounds(),
            constraints=[cons],
            options={"maxiter": max_iter, "ftol": 1e-5},
        )

    def bounds(self) -> list[tuple[float, float]]:
        """A box on the scaled variables that keeps SLSQP's trial steps near the goal: every
        point within 2 chords of p0 in each horizontal coordinate, handles of 0.01-1 chord (a
        start without it can wander to paths kilometres long and not come back)."""
        out: list[tuple[float, float]] = []
        for v in self.veh:
            out += [(-2.0, 2.0)] * 4 + [(0.01, 1.0)] * 4 + [(-2.0, 2.0)] * (v.nz - 8)
        return out


START_ITERATIONS = 150
"""SLSQP iterations allowed to each solve of a start that is not the last: on the random goals
of ``samples`` the starts that converge do so in under 100, and one still running at 150 is
better abandoned for the next start (the last start has the full ``max_iterations``)."""


def plan_chain(goal: Goal, start: float):
    """Plan ``goal`` with the chain family: each initial guess of ``ChainProblem.guesses``
    in turn, up to three rounds of tightening the constraint families whose exact check
    failed; returns the first plan that passes ``optimize.verify``, or raises the
    ``PlanInfeasible`` of the best attempt (proven=False)."""
    iterations = 0
    best: tuple[float, Any] | None = None
    guesses = ChainProblem(goal, {f: goal.design_margin for f in FAMILIES}).guesses()
    for g, x in enumerate(guesses):
        last = g == len(guesses) - 1
        budget = goal.max_iterations if last else min(goal.max_iterations, START_ITERATIONS)
        margins = {f: goal.design_margin for f in FAMILIES}
        margins["margin"] = 0.05
        pairs: set[tuple[int, int]] = set()
        for rnd in range(1, 4):
            problem = ChainProblem(goal, margins, near=[x], pairs=pairs)
            pairs = set(problem.pairs)
            res = problem.solve(x, budget)
            iterations += int(res.nit)
            x = res.x
            if not last and float(problem.values(x)[1].min()) < -1.0 / 3.0:
                # a row violated by a third of its scale (e.g. kappa > sqrt(2) kappa_max):
                # an exact check fails too, and on such a path it is slow; next start
                break
            try:
                ver = verify(goal, problem.ctrl(x))
            except PlanInfeasible as e:
                if best is None:
                    best = (np.inf, e)
                break
            failed = ver.failed
            if not failed:
                seconds = time.perf_counter() - start
                return ver.plan(
                    goal, problem.ctrl(x), res, iterations, seconds, rounds=rnd, family="chain",
                    message=f"{res.message} (chain family, start {g + 1})",
                )  # fmt: skip
            worst = max(failed, key=lambda c: relative_violation(c[0]))
            viol = relative_violation(worst[0])
            if best is None or viol < best[0]:
                best = (
                    viol,
                    unmet(goal, worst, f"chain family, {len(guesses)} starts: {res.message}"),
                )
            if not res.success and float(problem.values(x)[1].min()) < -1e-3:
                break  # the optimizer stopped on an infeasible point: next start
            tighten(margins, pairs, failed)
    assert best is not None
    raise best[1]

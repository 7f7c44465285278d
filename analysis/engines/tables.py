"""The fleet's paths and timing laws sampled on uniform grids and stacked, so that one
vectorized lookup serves every vehicle (and every configuration) at a guidance tick.

A vehicle flies its path (for a sequential mission, the transition path then the approach path,
Sec. 4.4.2), extended by straight lines before ell = 0 and after ell_f so that a virtual target
that overshoots keeps a well defined frame (k1 = k2 = 0 there). Positions and frame vectors are
cubic Hermite interpolants of the exact values and their exact arc-length derivatives
(dp/dell = t, dt/dell = k1 n1 + k2 n2, dn1/dell = -k1 t, Sec. 2.2.2) at spacing ``h``; k1, k2 are
linear between nodes, so a curvature jump at a G1 junction is spread over one cell. The
coordination state xi = eta(ell / ell_f) (2.13) is a Hermite interpolant with d xi/d ell =
1/v_d(xi) (Appendix B.1), continued at the end speeds outside [0, ell_f].
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from analysis.kernels import kernel
from analysis.paths import Path
from analysis.timing import SpeedProfile

Array = NDArray[np.float64]

DEFAULT_SPACING = 0.5
"""Arc-length spacing (m) of the path tables; Hermite position error ~ h^4 kappa^3 / 384."""

NODE_WIDTH = 23
"""Values per node of the lookup rows of :meth:`FleetTables.arrays`."""

TIME_SPACING = 0.02
"""Spacing (s) of the desired-speed tables v_d(xi)."""


@dataclass(frozen=True)
class FleetTables:
    """Stacked tables of n vehicles: node k of vehicle i is at ell = k h[i], k < count[i]."""

    h: Array  # (n,) arc-length spacing
    count: NDArray[np.intp]  # (n,) nodes per vehicle
    length: Array  # (n,) ell_f of the flown path
    pos: Array  # (n, N, 3)
    frame: Array  # (n, N, 3, 3) columns t, n1, n2 in {I}
    dframe: Array  # (n, N, 3, 3) d frame / d ell
    k: Array  # (n, N, 2) k1, k2
    xi: Array  # (n, N) coordination state at the nodes
    end_speed: Array  # (n, 2) v_d at t_d = 0 and at the end of the profile
    t_final: Array  # (n,) duration of the (chained) speed profile
    vd_step: Array  # (n,) spacing of the v_d tables in t_d
    vd: Array  # (n, M) v_d(t_d) at t_d = m vd_step[i]

    @property
    def n(self) -> int:
        return int(self.h.size)

    def arrays(self) -> tuple:
        """The tables as the tuple the compiled lookups take (field order), then the nodes of
        :func:`path_point`: per node [p (3), R_F^I (9), d R_F^I / d ell (9), k1, k2] in one
        row (n, N, 23), so that a lookup reads two contiguous rows, and the slopes
        d xi / d ell = 1 / v_d(xi) at the nodes (n, N) of :func:`coordination_state`."""
        n, N = self.pos.shape[:2]
        nodes = np.concatenate(
            [self.pos, self.frame.reshape(n, N, 9), self.dframe.reshape(n, N, 9), self.k], axis=2
        )
        T = (
            self.h,
            self.count,
            self.length,
            self.pos,
            self.frame,
            self.dframe,
            self.k,
            self.xi,
            self.end_speed,
            self.t_final,
            self.vd_step,
            self.vd,
            np.ascontiguousarray(nodes),
        )
        return (*T, _node_slopes(T))


def _chain_samples(parts: Sequence[Path], ell: Array) -> tuple[Array, Array, Array]:
    """(position, frame, (k1, k2)) of the pieces flown one after the other at ``ell``.

    Each later piece's parallel-transport frame is turned about its tangent so that n1, n2 are
    continuous at the junction (the frame of a path is defined up to that rotation).
    """
    pos = np.empty(ell.shape + (3,))
    frame = np.empty(ell.shape + (3, 3))
    kk = np.empty(ell.shape + (2,))
    start, prev_end = 0.0, None
    for j, part in enumerate(parts):
        last = j == len(parts) - 1
        m = (ell >= start) & ((ell < start + part.length) | last)
        if j == 0:
            m |= ell < start
        s = np.clip(ell[m] - start, 0.0, part.length)
        F = part.frame(np.append(s, part.length))
        k1, k2 = part.k1k2(s)
        if prev_end is not None:
            phi = math.atan2(
                float(prev_end[:, 1] @ part.frame(0.0)[:, 2]),
                float(prev_end[:, 1] @ part.frame(0.0)[:, 1]),
            )
            c, sn = math.cos(phi), math.sin(phi)
            n1, n2 = c * F[..., 1] + sn * F[..., 2], -sn * F[..., 1] + c * F[..., 2]
            F = np.stack([F[..., 0], n1, n2], axis=-1)
            k1, k2 = c * k1 + sn * k2, -sn * k1 + c * k2
        pos[m], frame[m] = part.position(s), F[:-1]
        kk[m, 0], kk[m, 1] = k1, k2
        prev_end = F[-1]
        start += part.length
    return pos, frame, kk


def build_tables(
    paths: Sequence[Sequence[Path]],
    profiles: Sequence[SpeedProfile],
    spacing: float = DEFAULT_SPACING,
) -> FleetTables:
    """Tables of the vehicles flying ``paths[i]`` (pieces in order) with ``profiles[i]``."""
    if not (math.isfinite(spacing) and spacing > 0):
        raise ValueError(f"spacing = {spacing!r} m, expected a positive arc length")
    lengths = np.array([sum(p.length for p in parts) for parts in paths])
    count = np.ceil(lengths / spacing).astype(np.intp) + 1
    h = lengths / (count - 1)
    n, N = len(paths), int(count.max())
    pos = np.zeros((n, N, 3))
    frame = np.tile(np.eye(3), (n, N, 1, 1))
    dframe = np.zeros((n, N, 3, 3))
    kk = np.zeros((n, N, 2))
    xi = np.zeros((n, N))
    t_final = np.array([p.t_final for p in profiles])
    vd_step = t_final / np.ceil(t_final / TIME_SPACING)
    M = int(np.max(np.round(t_final / vd_step))) + 1
    vd = np.zeros((n, M))
    ends = np.zeros((n, 2))
    for i, (parts, prof) in enumerate(zip(paths, profiles, strict=True)):
        c = int(count[i])
        ell = np.arange(c) * h[i]
        ell[-1] = lengths[i]
        p, F, k = _chain_samples(parts, ell)
        pos[i, :c], frame[i, :c], kk[i, :c] = p, F, k
        t, n1, n2 = F[..., 0], F[..., 1], F[..., 2]
        k1, k2 = k[:, :1], k[:, 1:]
        dframe[i, :c, :, 0] = k1 * n1 + k2 * n2
        dframe[i, :c, :, 1] = -k1 * t
        dframe[i, :c, :, 2] = -k2 * t
        scale = lengths[i] / prof.distance  # ell_f and int v_d agree to the mission's rtol
        xi[i, :c] = prof.time_at_abscissa(np.minimum(ell / scale, prof.distance))
        m = int(round(t_final[i] / vd_step[i])) + 1
        vd[i, :m] = prof.speed(np.minimum(np.arange(m) * vd_step[i], t_final[i]))
        vd[i, m:] = vd[i, m - 1]
        ends[i] = prof.speed(0.0), prof.speed(prof.t_final)
        # pad beyond the last node with the straight extension (never read, kept finite)
        pos[i, c:], frame[i, c:], xi[i, c:] = p[-1], F[-1], xi[i, c - 1]
    return FleetTables(h, count, lengths, pos, frame, dframe, kk, xi, ends, t_final, vd_step, vd)


@kernel(inline="always")
def _cell(h: float, count: int, ell: float) -> tuple[int, float]:
    x = ell / h
    j = min(max(int(math.floor(x)), 0), count - 2)
    return j, min(max(x - j, 0.0), 1.0)


@kernel(inline="always")
def hermite_weights(s, h):
    """The weights (c0, c1, c2, c3) of y0, d0, y1, d1 in the cubic Hermite interpolant on a cell
    of length h at s in [0, 1] (values y, arc-length slopes d); scalars or lanes."""
    s2 = s * s
    s3 = s2 * s
    return 2 * s3 - 3 * s2 + 1, (s3 - 2 * s2 + s) * h, 3 * s2 - 2 * s3, (s3 - s2) * h


@kernel(inline="always")
def _hermite(y0: float, d0: float, y1: float, d1: float, s: float, h: float) -> float:
    """Cubic Hermite on a cell of length h at s in [0, 1] (values y, arc-length slopes d)."""
    c0, c1, c2, c3 = hermite_weights(s, h)
    return c0 * y0 + c1 * d0 + c2 * y1 + c3 * d1


@kernel(inline="always")
def path_point(T: tuple, i: int, ell: float, p: Array, F: Array) -> tuple[float, float]:
    """p_d(ell) into p (3,), R_F^I(ell) into F (3, 3) for vehicle i; returns (k1, k2)."""
    h, count, length, nodes = T[0][i], T[1][i], T[2][i], T[12]
    j, s = _cell(h, count, ell)
    a0, a1 = nodes[i, j], nodes[i, j + 1]
    c0, c1, c2, c3 = hermite_weights(s, h)
    for a in range(3):
        for b in range(3):
            m = 3 + 3 * a + b  # R_F^I[a, b]; its derivative at m + 9
            F[a, b] = c0 * a0[m] + c1 * a0[m + 9] + c2 * a1[m] + c3 * a1[m + 9]
        p[a] = c0 * a0[a] + c1 * a0[3 + 3 * a] + c2 * a1[a] + c3 * a1[3 + 3 * a]  # dp/dell = t
    if ell < 0.0 or ell > length:  # straight extension beyond the ends
        end = length if ell > length else 0.0
        for a in range(3):
            p[a] += (ell - end) * F[a, 0]
        return 0.0, 0.0
    return a0[21] * (1.0 - s) + a1[21] * s, a0[22] * (1.0 - s) + a1[22] * s


@kernel(inline="always")
def desired_speed(T: tuple, i: int, xi: float) -> float:
    """v_d(xi) of vehicle i, the end speeds held outside [0, t_d*] (linear in the table)."""
    t_final, step, vd = T[9][i], T[10][i], T[11]
    x = min(max(xi / step, 0.0), round(t_final / step))
    j = min(int(math.floor(x)), vd.shape[1] - 2)
    s = x - j
    return vd[i, j] * (1.0 - s) + vd[i, j + 1] * s


@kernel
def _node_slopes(T: tuple) -> Array:
    """d xi / d ell = 1 / v_d(xi) at the nodes of the xi tables (Appendix B.1)."""
    xit = T[7]
    out = np.empty_like(xit)
    for i in range(xit.shape[0]):
        for j in range(xit.shape[1]):
            out[i, j] = 1.0 / desired_speed(T, i, xit[i, j])
    return out


@kernel(inline="always")
def coordination_state(T: tuple, i: int, ell: float) -> float:
    """xi = eta(ell / ell_f) (2.13) of vehicle i, continued at the end speeds outside."""
    h, count, length, xit, ends, t_final = T[0][i], T[1][i], T[2][i], T[7], T[8], T[9][i]
    if ell < 0.0:
        return ell / ends[i, 0]
    if ell > length:
        return t_final + (ell - length) / ends[i, 1]
    j, s = _cell(h, count, ell)
    slope = T[13]
    return _hermite(xit[i, j], slope[i, j], xit[i, j + 1], slope[i, j + 1], s, h)


@kernel(inline="always")
def abscissa(T: tuple, i: int, xi: float) -> float:
    """ell at which eta(ell / ell_f) = xi for vehicle i (inverse of coordination_state; linear
    between nodes, error below 1e-4 m at the default spacing), continued at the end speeds."""
    h, count, length, xit, ends, t_final = T[0][i], T[1][i], T[2][i], T[7], T[8], T[9][i]
    if xi <= 0.0:
        return xi * ends[i, 0]
    if xi >= t_final:
        return length + (xi - t_final) * ends[i, 1]
    lo, hi = 0, count - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if xit[i, mid] <= xi:
            lo = mid
        else:
            hi = mid
    f = (xi - xit[i, lo]) / (xit[i, hi] - xit[i, lo])
    return min((lo + f) * h, length)


@kernel
def sample_paths(T: tuple, ell: Array) -> tuple[Array, Array, Array, Array]:
    """(p_d (M, n, 3), R_F^I (M, n, 3, 3), k (M, n, 2), xi (M, n)) at ell (M, n)."""
    M, n = ell.shape
    P = np.empty((M, n, 3))
    F = np.empty((M, n, 3, 3))
    K = np.empty((M, n, 2))
    X = np.empty((M, n))
    for m in range(M):
        for i in range(n):
            K[m, i, 0], K[m, i, 1] = path_point(T, i, ell[m, i], P[m, i], F[m, i])
            X[m, i] = coordination_state(T, i, ell[m, i])
    return P, F, K, X

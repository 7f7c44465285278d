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

from analysis.paths import Path
from analysis.timing import SpeedProfile

Array = NDArray[np.float64]

DEFAULT_SPACING = 0.5
"""Arc-length spacing (m) of the path tables; Hermite position error ~ h^4 kappa^3 / 384."""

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


def _hermite(y0: Array, d0: Array, y1: Array, d1: Array, s: Array, h: Array) -> Array:
    """Cubic Hermite on [0, 1] with values y and arc-length derivatives d (times h)."""
    s2 = s * s
    s3 = s2 * s
    a, b = 2 * s3 - 3 * s2 + 1, s3 - 2 * s2 + s
    c, e = -2 * s3 + 3 * s2, s3 - s2
    return a * y0 + (b * h) * d0 + c * y1 + (e * h) * d1


@dataclass(frozen=True)
class PathSample:
    """The flown paths at ell (shape S = (..., n)): p_d (S, 3), R_F^I (S, 3, 3), k1/k2 (S, 2)."""

    position: Array
    frame: Array
    k: Array


def sample_paths(tab: FleetTables, ell: Array) -> PathSample:
    """p_d(ell), R_F^I(ell), (k1, k2) for every vehicle (last axis of ``ell`` is the vehicle)."""
    i = np.arange(tab.n)
    x = ell / tab.h
    j = np.clip(np.floor(x).astype(np.intp), 0, tab.count - 2)
    s = np.clip(x - j, 0.0, 1.0)
    before, after = ell < 0.0, ell > tab.length
    hs, ss = tab.h[..., None], s[..., None]
    P0, P1 = tab.pos[i, j], tab.pos[i, j + 1]
    F0, F1 = tab.frame[i, j], tab.frame[i, j + 1]
    pos = _hermite(P0, F0[..., 0], P1, F1[..., 0], ss, hs)
    frame = _hermite(F0, tab.dframe[i, j], F1, tab.dframe[i, j + 1], ss[..., None], hs[..., None])
    k = tab.k[i, j] * (1.0 - ss) + tab.k[i, j + 1] * ss
    if before.any() or after.any():
        end = np.where(after, tab.length, 0.0)
        out = before | after
        pos = np.where(out[..., None], pos + (ell - end)[..., None] * frame[..., 0], pos)
        k = np.where(out[..., None], 0.0, k)
    return PathSample(pos, frame, k)


def coordination_states(tab: FleetTables, ell: Array) -> Array:
    """xi = eta(ell / ell_f) (2.13) at ell (..., n), continued at the end speeds outside."""
    i = np.arange(tab.n)
    x = ell / tab.h
    j = np.clip(np.floor(x).astype(np.intp), 0, tab.count - 2)
    s = np.clip(x - j, 0.0, 1.0)
    x0, x1 = tab.xi[i, j], tab.xi[i, j + 1]
    d0, d1 = 1.0 / desired_speed(tab, x0), 1.0 / desired_speed(tab, x1)
    xi = _hermite(x0, d0, x1, d1, s, tab.h)
    xi = np.where(ell < 0.0, ell / tab.end_speed[:, 0], xi)
    return np.where(ell > tab.length, tab.t_final + (ell - tab.length) / tab.end_speed[:, 1], xi)


def desired_speed(tab: FleetTables, xi: Array) -> Array:
    """v_d(xi) of every vehicle (last axis), the end speeds held outside [0, t_d*]."""
    i = np.arange(tab.n)
    x = np.clip(xi / tab.vd_step, 0.0, np.round(tab.t_final / tab.vd_step))
    j = np.minimum(np.floor(x).astype(np.intp), tab.vd.shape[1] - 2)
    s = x - j
    return tab.vd[i, j] * (1.0 - s) + tab.vd[i, j + 1] * s


def abscissa_of(tab: FleetTables, xi: Array) -> Array:
    """ell at which eta(ell / ell_f) = xi (the inverse of :func:`coordination_states`).

    Linear between nodes (error below 1e-4 m at the default spacing); continued at the end
    speeds outside [0, t_d*]. Used for virtual vehicles, whose state is xi itself.
    """
    out = np.empty(np.shape(xi))
    for i in range(tab.n):
        c = int(tab.count[i])
        nodes = np.linspace(0.0, tab.length[i], c)
        x = xi[..., i]
        li = np.interp(x, tab.xi[i, :c], nodes)
        li = np.where(x < 0.0, x * tab.end_speed[i, 0], li)
        out[..., i] = np.where(
            x > tab.t_final[i], tab.length[i] + (x - tab.t_final[i]) * tab.end_speed[i, 1], li
        )
    return out

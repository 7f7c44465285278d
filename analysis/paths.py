"""Framed 3D paths: arc length, parallel transport frame, normal development (Sec. 2.2.2, 3.2).

A path p_d(ell), ell in [0, ell_f], is built from an underlying curve r(u) made of smooth pieces
(Bézier polynomials, or helical/circular arcs and lines) with analytic derivatives. Building a
``Path`` precomputes, on a grid of nodes (uniform in each piece's parameter, dense enough that
the tangent turns by at most ``dtheta`` between nodes, then cells split where the curvature
varies fast relative to the cell, until the cubic Hermite interpolant of the curvature vector
matches its exact value at every cell midpoint to ``ktol`` = 1e-7 of the maximum curvature;
with duplicated nodes at piece junctions so that one-sided values are kept where the curvature
jumps):

* the arc length of every grid cell by adaptive quadrature (``scipy.integrate.quad_vec``);
* the exact position p, tangent t, curvature vector dt/dell and its derivative d^2t/dell^2;
* the parallel transport (rotation-minimizing) frame {F} = (t, n1, n2) of Section 2.2.2,
  propagated with a fourth-order Magnus integrator of dF/du = hat(omega) F, whose inertial angular
  velocity omega = r' x r'' / |r'|^2 has no component along t (no twist);
* the normal development k1 = (dt/dell) . n1, k2 = (dt/dell) . n2 and their derivatives;
* the torsion numerator w = kappa^2 tau = (r' x r'') . r''' / |r'|^6 and dw/dell, from the
  curve's own derivatives in u (parameterization invariant), set to exactly zero on planar
  pieces (lines, circular arcs, Bézier pieces with coplanar control points); at piece ends
  whose first/last three control points are collinear (zero end curvature, as on planned
  paths) kappa, w and dw/dell are set to their exact value 0, so that tau = w / kappa^2 next
  to the end is not rounding noise of the control points amplified by 1 / kappa^2.

Evaluation at any ell interpolates between nodes with quintic Hermite polynomials (exact values,
first and second derivatives at both ends) for p, t and n1, followed by re-orthonormalization,
and cubic Hermite polynomials for k1, k2 and w (torsion tau = w / kappa^2). Array arguments
are evaluated vectorized (uniform bin table plus a few forward steps to find the cells, then
Horner's rule over the whole array).
A plain Python number ``ell`` takes a scalar fast path (``bisect`` on the node list and Horner's
rule in Python floats on one cell's coefficients, a few microseconds) that performs the same
floating-point operations, so both paths return the same values.

Conventions
-----------
* {I} is North-East-Down; altitude h = -z; heading 0 = North, pi/2 = East; a positive turn angle
  turns right (clockwise seen from above).
* Initial normal: n1(0) is horizontal and to the right of t(0) (n1 = e_z x t / |e_z x t|), so
  n2 = t x n1 points down for level flight. If t(0) is vertical, n1(0) is East.
* Frame equations (Sec. 2.2.2): t' = k1 n1 + k2 n2, n1' = -k1 t, n2' = -k2 t, and
  {omega_F/I}_F = [0, -k2 ell_dot, k1 ell_dot].
* Curvature kappa = sqrt(k1^2 + k2^2). Torsion is the usual signed torsion of the Frenet frame,
  tau = +d/dell atan2(k2, k1) (Section 2.2.2 prints a minus sign; docs/thesis-errata.md, E7), so a
  right-handed helix has tau > 0. Where kappa is below ``Path.torsion_kappa_min`` torsion is
  not meaningful (0/0 up to rounding, e.g. at the inflection of a planar S-curve) and is
  reported as 0.
* Flight-path angle gamma = asin(-t_z), positive when climbing.
"""

from __future__ import annotations

import csv
import io
import math
from bisect import bisect_right
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from os import PathLike
from typing import cast

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import quad_vec
from scipy.interpolate import CubicSpline
from scipy.optimize import minimize_scalar
from scipy.special import comb

from analysis.errors import PathError
from analysis.feasibility import BoundCheck
from analysis.geometry import exp_so3
from analysis.text_files import DATA_MAX_BYTES, read_text

Array = NDArray[np.float64]

#: caps of a path CSV (``path_from_csv``): waypoint rows (a path of 10,000 waypoints builds
#: in a few seconds), the magnitude of a coordinate (that of a mission's numbers,
#: ``analysis.missions.schema.MAX_MAGNITUDE``) and the characters of a field (``csv``'s limit)
CSV_MAX_WAYPOINTS = 10_000
CSV_MAX_MAGNITUDE = 1e12
CSV_MAX_FIELD = csv.field_size_limit()

_E_DOWN = np.array([0.0, 0.0, 1.0])
_E_EAST = np.array([0.0, 1.0, 0.0])
# Torsion is reported as 0 where kappa < max(_TAU_KAPPA_REL * max kappa of the path,
# _TAU_KAPPA_ABS): there it is 0/0 up to rounding and not meaningful (see Path.torsion).
_TAU_KAPPA_REL = 1e-6
_TAU_KAPPA_ABS = 1e-9  # 1/m
TORSION_KAPPA_FLOOR = _TAU_KAPPA_REL  # default of path_feasibility(torsion_kappa_floor=...)


# --------------------------------------------------------------------------------------------
# Underlying curves: batches of pieces, each with parameter u in [0, 1] and analytic derivatives
# --------------------------------------------------------------------------------------------


class _BezierPieces:
    """Bézier pieces of a common degree; ``ctrl`` has shape (P, d+1, 3)."""

    def __init__(self, ctrl: Array) -> None:
        self.ctrl = ctrl
        self.n = ctrl.shape[0]
        d = ctrl.shape[1] - 1
        self._hodo = [ctrl]
        for _ in range(1, 5):
            prev = self._hodo[-1]
            m = prev.shape[1] - 1
            if m < 1:
                self._hodo.append(np.zeros((self.n, 1, 3)))
            else:
                self._hodo.append(m * np.diff(prev, axis=1))
        self.degree = d

    def planar(self) -> NDArray[np.bool_]:
        """Pieces whose control points lie in a plane (to 1e-10 of their extent): tau = 0."""
        sv = np.linalg.svd(self.ctrl - self.ctrl.mean(axis=1, keepdims=True), compute_uv=False)
        if sv.shape[1] < 3:  # two control points: a line
            return np.ones(self.n, dtype=bool)
        return sv[:, 2] <= 1e-10 * sv[:, 0]

    def straight_ends(self) -> NDArray[np.bool_]:
        """(P, 2): whether the first / last three control points are collinear (to 1e-10 of
        their extent), i.e. r'' is parallel to r' and the curvature is exactly 0 at that end."""
        if self.degree < 2:
            return np.ones((self.n, 2), dtype=bool)
        out = np.empty((self.n, 2), dtype=bool)
        for j, (a, b, c) in enumerate(((0, 1, 2), (-1, -2, -3))):
            e1 = self.ctrl[:, b] - self.ctrl[:, a]
            e2 = self.ctrl[:, c] - self.ctrl[:, a]
            ext = np.maximum(np.linalg.norm(e1, axis=1), np.linalg.norm(e2, axis=1))
            out[:, j] = np.linalg.norm(_cross(e1, e2), axis=1) <= 1e-10 * ext**2
        return out

    def deriv(self, idx: NDArray[np.intp], u: Array, k: int) -> Array:
        cp = self._hodo[k]
        m = cp.shape[1] - 1
        i = np.arange(m + 1)
        basis = comb(m, i) * u[:, None] ** i * (1.0 - u[:, None]) ** (m - i)
        return np.einsum("mi,mij->mj", basis, cp[idx])


class _HelixPieces:
    """Pieces r(u) = c + rho (cos(phi0 + omega u) e1 + sin(phi0 + omega u) e2) + beta u a.

    Lines (rho = 0), circular arcs (beta = 0) and helical arcs about the axis a.
    """

    def __init__(self, c, e1, e2, a, rho, omega, phi0, beta) -> None:
        self.c, self.e1, self.e2, self.a = (np.asarray(x, float) for x in (c, e1, e2, a))
        self.rho, self.omega, self.phi0, self.beta = (
            np.asarray(x, float) for x in (rho, omega, phi0, beta)
        )
        self.n = self.c.shape[0]

    def planar(self) -> NDArray[np.bool_]:
        """Lines and circular arcs (no climb along the axis): tau = 0."""
        return (self.beta == 0.0) | (self.rho == 0.0) | (self.omega == 0.0)

    def straight_ends(self) -> NDArray[np.bool_]:
        """(P, 2): pieces with zero curvature at their start / end (lines)."""
        return np.repeat(((self.rho == 0.0) | (self.omega == 0.0))[:, None], 2, axis=1)

    def deriv(self, idx: NDArray[np.intp], u: Array, k: int) -> Array:
        phi = self.phi0[idx] + self.omega[idx] * u + k * (np.pi / 2)
        amp = (self.rho[idx] * self.omega[idx] ** k)[:, None]
        out = amp * (np.cos(phi)[:, None] * self.e1[idx] + np.sin(phi)[:, None] * self.e2[idx])
        if k == 0:
            out = out + self.c[idx] + (self.beta[idx] * u)[:, None] * self.a[idx]
        elif k == 1:
            out = out + self.beta[idx][:, None] * self.a[idx]
        return out


def _cross(a: Array, b: Array) -> Array:
    return np.stack(
        [
            a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
            a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
            a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0],
        ],
        axis=-1,
    )


def _dot(a: Array, b: Array) -> Array:
    return np.einsum("...i,...i->...", a, b)


def _unit(a: Array) -> Array:
    return a / np.linalg.norm(a, axis=-1, keepdims=True)


# --------------------------------------------------------------------------------------------
# Hermite interpolation on a cell, stored as monomial coefficients in s = (ell - ell_i) / h
# --------------------------------------------------------------------------------------------

# Rows: basis polynomials H0..H5 (value, h*slope, h^2*second derivative at s = 0, then at s = 1)
# as coefficients of 1, s, ..., s^5.
_Q5 = np.array(
    [
        [1, 0, 0, -10, 15, -6],
        [0, 1, 0, -6, 8, -3],
        [0, 0, 0.5, -1.5, 1.5, -0.5],
        [0, 0, 0, 10, -15, 6],
        [0, 0, 0, -4, 7, -3],
        [0, 0, 0, 0.5, -1, 0.5],
    ]
)
_Q3 = np.array([[1, 0, -3, 2], [0, 1, -2, 1], [0, 0, 3, -2], [0, 0, -1, 1]], dtype=float)


def _quintic_coef(h: Array, f: Array, d: Array, dd: Array) -> Array:
    """Monomial coefficients (6, k, ncell) of the per-cell quintic Hermite interpolant of node
    values f, first derivatives d and second derivatives dd (N, k) with respect to ell."""
    hh = h[:, None]
    w = np.stack([f[:-1], hh * d[:-1], hh**2 * dd[:-1], f[1:], hh * d[1:], hh**2 * dd[1:]], axis=1)
    return np.ascontiguousarray(np.einsum("kj,ckn->jnc", _Q5, w))


def _cubic_coef(h: Array, f: Array, d: Array) -> Array:
    """Monomial coefficients (4, k, ncell) of the per-cell cubic Hermite interpolant."""
    hh = h[:, None]
    w = np.stack([f[:-1], hh * d[:-1], f[1:], hh * d[1:]], axis=1)
    return np.ascontiguousarray(np.einsum("kj,ckn->jnc", _Q3, w))


def _horner(c: Array, i: NDArray[np.intp], s: Array) -> Array:
    """Evaluate coefficients c (deg+1, k, ncell) of cells i at s (M,); returns (k, M)."""
    deg, k = c.shape[0] - 1, c.shape[1]
    out = np.empty((k, len(s)))
    for m in range(k):
        y = c[deg, m].take(i)
        for j in range(deg - 1, -1, -1):
            y *= s
            y += c[j, m].take(i)
        out[m] = y
    return out


def _normalize_rows(x: Array) -> Array:
    """x (3, M) with each column scaled to unit length."""
    return x / np.sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2])


def _q5(c: list[float], k: int, s: float) -> float:
    """Quintic c[k] + c[k+1] s + ... + c[k+5] s^5 by Horner's rule (operation order of
    ``_horner``)."""
    return ((((c[k + 5] * s + c[k + 4]) * s + c[k + 3]) * s + c[k + 2]) * s + c[k + 1]) * s + c[k]


def _q3(c: list[float], k: int, s: float) -> float:
    """Cubic c[k] + ... + c[k+3] s^3 by Horner's rule."""
    return ((c[k + 3] * s + c[k + 2]) * s + c[k + 1]) * s + c[k]


class _ScalarTables:
    """Per-cell tables for the scalar fast path of ``Path``.

    ``pos`` (ncell, 18): position coefficients, component-major (6 per component); ``frame``
    (ncell, 36): tangent then n1 coefficients; ``k`` (ncell, 12): k1, k2, then the torsion
    numerator w (4 each).
    """

    __slots__ = ("nodes", "h", "lo", "hi", "last", "pos", "frame", "k", "kcut2")

    def __init__(
        self, ell: Array, h: Array, cpos: Array, ct: Array, cn1: Array, ck: Array, kcut: float
    ) -> None:
        L = float(ell[-1])
        tol = 1e-9 + 1e-12 * L
        self.nodes: list[float] = ell.tolist()
        self.h: list[float] = h.tolist()
        self.lo, self.hi, self.last = -tol, L + tol, len(ell) - 2

        def flat(c: Array) -> Array:  # (deg+1, k, ncell) -> (ncell, k * (deg+1))
            a = np.ascontiguousarray(c.transpose(2, 1, 0).reshape(c.shape[2], -1))
            a.setflags(write=False)
            return a

        self.pos = flat(cpos)
        self.frame = flat(np.concatenate([ct, cn1], axis=1))
        self.k = flat(ck)
        self.kcut2 = kcut * kcut


# --------------------------------------------------------------------------------------------
# The Path object
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Path:
    """A framed path p_d(ell), ell in [0, ell_f], sampled on precomputed nodes (Sec. 2.2.2).

    Construct with ``path_from_waypoints``, ``path_from_bezier``, ``path_from_segments`` or
    ``path_from_csv``. All evaluation methods accept a scalar or an array ``ell`` (m) in
    [0, length] and return arrays with ``ell``'s shape in front. A Python ``int``/``float``
    (or ``np.float64``) ``ell`` takes the scalar fast path: vectors and matrices come back as
    arrays of shape (3,) and (3, 3), scalar quantities as ``np.float64``. Nodes at piece
    junctions are duplicated: evaluating exactly at a junction returns the value of the
    following piece.

    Node arrays (exact values from the underlying curve, shape (N, ...)): ``ell_nodes``, ``p``,
    ``t``, ``kv`` (= dt/dell), ``n1``, ``k1``, ``k2``, ``k1p``, ``k2p`` (= dk/dell); the
    ``_c*`` arrays are the per-cell interpolation coefficients.
    """

    name: str
    ell_nodes: Array
    p: Array
    t: Array
    kv: Array
    n1: Array
    k1: Array
    k2: Array
    k1p: Array
    k2p: Array
    junctions: Array  # (J,) ell of the interior piece junctions (G1; curvature may jump)
    _cpos: Array  # (6, 3, ncell) position
    _ct: Array  # (6, 3, ncell) tangent (before normalization)
    _cn1: Array  # (6, 3, ncell) n1 (before re-orthonormalization)
    _ck: Array  # (4, 2, ncell) k1 and k2
    _h: Array  # (ncell,) cell lengths (1 for the zero-length cells at junctions)
    _lookup: NDArray[np.intp]  # (nb + 1,) lower bound of the cell index for each uniform bin
    _lookup_steps: int  # forward steps that complete the lookup
    _cw: Array  # (4, 1, ncell) torsion numerator w = kappa^2 tau
    _kappa_cut: float  # 1/m; torsion is reported as 0 where kappa is below this
    _fast: _ScalarTables = field(repr=False)  # per-cell tables of the scalar fast path

    @property
    def length(self) -> float:
        """Total path length ell_f (m)."""
        return float(self.ell_nodes[-1])

    @property
    def torsion_kappa_min(self) -> float:
        """Curvature (1/m) below which torsion is reported as 0: max(1e-6 max kappa, 1e-9)."""
        return self._kappa_cut

    def sample(self, n: int) -> Array:
        """n equally spaced arc lengths from 0 to ell_f."""
        if n < 2:
            raise ValueError(f"sample needs n >= 2 points, got n = {n}")
        return np.linspace(0.0, self.length, n)

    # -- locating ell ------------------------------------------------------------------------

    def _range_error(self, v: float) -> ValueError:
        L = self.length
        return ValueError(f"ell = {v!r} m is outside the range [0, {L!r}] m of path {self.name!r}")

    def _cell(self, ell: float) -> tuple[int, float]:
        """Cell index and local coordinate s in [0, 1] of one arc length (scalar fast path)."""
        fast = self._fast
        x = float(ell)
        if not fast.lo <= x <= fast.hi:  # also rejects nan
            raise self._range_error(x)
        nodes = fast.nodes
        i = bisect_right(nodes, x) - 1
        if i > fast.last:
            i = fast.last
        elif i < 0:
            i = 0
        s = (x - nodes[i]) / fast.h[i]
        return i, (0.0 if s < 0.0 else 1.0 if s > 1.0 else s)

    def _locate(self, ell: ArrayLike) -> tuple[tuple[int, ...], NDArray[np.intp], Array]:
        x = np.asarray(ell, dtype=float)
        shape = x.shape
        x = x.ravel()
        L = self.length
        tol = 1e-9 + 1e-12 * L
        bad = ~np.isfinite(x) | (x < -tol) | (x > L + tol)
        if np.any(bad):
            raise self._range_error(float(x[np.argmax(bad)]))
        nodes = self.ell_nodes
        if self._lookup_steps == 0:
            i = np.searchsorted(nodes, x, side="right") - 1
            np.clip(i, 0, len(nodes) - 2, out=i)
            s = np.clip((x - np.take(nodes, i)) / np.take(self._h, i), 0.0, 1.0)
            return shape, i, s
        # Cell lookup: a uniform bin table gives a lower bound of the cell index, then at most
        # ``_lookup_steps`` forward steps (np.searchsorted is slow for unsorted queries).
        nb = len(self._lookup) - 1
        b = (x * (nb / L)).astype(np.intp) if L > 0 else np.zeros(len(x), np.intp)
        np.clip(b, 0, nb - 1, out=b)
        i = np.take(self._lookup, b)
        last = len(nodes) - 2
        for _ in range(self._lookup_steps):
            i += (np.take(nodes, i + 1) <= x) & (i < last)
        s = (x - np.take(nodes, i)) / np.take(self._h, i)
        np.clip(s, 0.0, 1.0, out=s)
        return shape, i, s

    # -- kernels on (cell, s) ----------------------------------------------------------------

    def _position(self, i: NDArray[np.intp], s: Array) -> Array:
        return _horner(self._cpos, i, s).T

    def _tangent(self, i: NDArray[np.intp], s: Array) -> Array:
        return _normalize_rows(_horner(self._ct, i, s)).T

    def _frame(self, i: NDArray[np.intp], s: Array) -> Array:
        # Built column by column in a (3, 3, M) buffer (contiguous rows for every operation),
        # returned as a contiguous (M, 3, 3) array.
        out = np.empty((3, 3, len(s)))
        t, n, b = out[:, 0], out[:, 1], out[:, 2]
        x = _horner(self._ct, i, s)
        np.divide(x, np.sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2]), out=t)
        x = _horner(self._cn1, i, s)
        x -= (x[0] * t[0] + x[1] * t[1] + x[2] * t[2]) * t
        np.divide(x, np.sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2]), out=n)
        np.subtract(t[1] * n[2], t[2] * n[1], out=b[0])
        np.subtract(t[2] * n[0], t[0] * n[2], out=b[1])
        np.subtract(t[0] * n[1], t[1] * n[0], out=b[2])
        return out.transpose(2, 0, 1).copy()

    def _k(self, i: NDArray[np.intp], s: Array) -> Array:
        return _horner(self._ck, i, s)

    def _torsion(self, i: NDArray[np.intp], s: Array) -> Array:
        k = _horner(self._ck, i, s)
        w = _horner(self._cw, i, s)[0]
        kap2 = k[0] * k[0] + k[1] * k[1]
        ok = kap2 >= self._kappa_cut**2
        return np.where(ok, w / np.where(ok, kap2, 1.0), 0.0)

    def _gamma(self, i: NDArray[np.intp], s: Array) -> Array:
        t = _normalize_rows(_horner(self._ct, i, s))
        return np.arcsin(np.clip(-t[2], -1.0, 1.0))

    def _curvature(self, i: NDArray[np.intp], s: Array) -> Array:
        k = self._k(i, s)
        return np.hypot(k[0], k[1])

    # -- scalar fast path (one cell, Python floats; same operations as the kernels above) ----

    def _tangent1(self, ell: float) -> list[float]:
        i, s = self._cell(ell)
        c = self._fast.frame[i].tolist()
        x, y, z = _q5(c, 0, s), _q5(c, 6, s), _q5(c, 12, s)
        r = math.sqrt(x * x + y * y + z * z)
        return [x / r, y / r, z / r]

    def _frame1(self, ell: float) -> Array:
        i, s = self._cell(ell)
        c = self._fast.frame[i].tolist()
        t0, t1, t2 = _q5(c, 0, s), _q5(c, 6, s), _q5(c, 12, s)
        r = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
        t0, t1, t2 = t0 / r, t1 / r, t2 / r
        n0, n1, n2 = _q5(c, 18, s), _q5(c, 24, s), _q5(c, 30, s)
        d = n0 * t0 + n1 * t1 + n2 * t2
        n0, n1, n2 = n0 - d * t0, n1 - d * t1, n2 - d * t2
        r = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
        n0, n1, n2 = n0 / r, n1 / r, n2 / r
        b0, b1, b2 = t1 * n2 - t2 * n1, t2 * n0 - t0 * n2, t0 * n1 - t1 * n0
        return np.array([t0, n0, b0, t1, n1, b1, t2, n2, b2]).reshape(3, 3)

    def _k1(self, ell: float) -> tuple[float, float]:
        i, s = self._cell(ell)
        c = self._fast.k[i].tolist()
        return _q3(c, 0, s), _q3(c, 4, s)

    # -- public evaluation -------------------------------------------------------------------

    def position(self, ell: ArrayLike) -> Array:
        """Position p_d(ell) in {I} (NED, m); shape (..., 3)."""
        if isinstance(ell, int | float):
            i, s = self._cell(ell)
            c = self._fast.pos[i].tolist()
            return np.array([_q5(c, 0, s), _q5(c, 6, s), _q5(c, 12, s)])
        shape, i, s = self._locate(ell)
        return self._position(i, s).reshape(shape + (3,))

    def tangent(self, ell: ArrayLike) -> Array:
        """Unit tangent t(ell) = dp_d/dell in {I}; shape (..., 3)."""
        if isinstance(ell, int | float):
            return np.array(self._tangent1(ell))
        shape, i, s = self._locate(ell)
        return self._tangent(i, s).reshape(shape + (3,))

    def frame(self, ell: ArrayLike) -> Array:
        """R_F^I(ell) = [t, n1, n2] (columns), the parallel transport frame (Sec. 2.2.2)."""
        if isinstance(ell, int | float):
            return self._frame1(ell)
        shape, i, s = self._locate(ell)
        return self._frame(i, s).reshape(shape + (3, 3))

    def k1k2(self, ell: ArrayLike) -> tuple[Array, Array]:
        """Normal development (k1, k2) (1/m): dt/dell = k1 n1 + k2 n2 (Sec. 2.2.2)."""
        if isinstance(ell, int | float):
            k1, k2 = self._k1(ell)
            return np.float64(k1), np.float64(k2)
        shape, i, s = self._locate(ell)
        k = self._k(i, s)
        return k[0].reshape(shape), k[1].reshape(shape)

    def curvature(self, ell: ArrayLike) -> Array:
        """Curvature kappa = sqrt(k1^2 + k2^2) (1/m)."""
        if isinstance(ell, int | float):
            return np.hypot(*self._k1(ell))
        shape, i, s = self._locate(ell)
        return self._curvature(i, s).reshape(shape)

    def torsion(self, ell: ArrayLike) -> Array:
        """Signed torsion tau = +d/dell atan2(k2, k1) (1/m); 0 where kappa is too small.

        Computed as tau = w / kappa^2 with w = (r' x r'') . r''' / |r'|^6 interpolated from the
        underlying curve's derivatives (the Frenet formula tau = (r' x r'') . r''' /
        |r' x r''|^2), not by differentiating k1, k2; w is exactly zero on planar pieces
        (lines, circular arcs, Bézier pieces with coplanar control points). Where kappa <
        ``torsion_kappa_min`` = max(1e-6 x the path's maximum kappa, 1e-9 1/m) the Frenet frame
        is undefined or its rotation is rounding noise, and tau is reported as 0 (the parallel
        transport frame and k1, k2 stay well defined there).

        Sign: the usual Frenet torsion, positive for a right-handed helix; Section 2.2.2 prints
        the opposite sign (docs/thesis-errata.md, E7). In NED a right turn (clockwise seen from
        above) while climbing is a left-handed helix.
        """
        if isinstance(ell, int | float):
            i, s = self._cell(ell)
            c = self._fast.k[i].tolist()
            k1, k2, w = _q3(c, 0, s), _q3(c, 4, s), _q3(c, 8, s)
            kap2 = k1 * k1 + k2 * k2
            return np.float64(w / kap2 if kap2 >= self._fast.kcut2 else 0.0)
        shape, i, s = self._locate(ell)
        return self._torsion(i, s).reshape(shape)

    def flight_path_angle(self, ell: ArrayLike) -> Array:
        """Flight-path angle gamma = asin(-t_z) (rad), positive when climbing (NED)."""
        if isinstance(ell, int | float):
            tz = self._tangent1(ell)[2]
            return np.float64(math.asin(min(1.0, max(-1.0, -tz))))
        shape, i, s = self._locate(ell)
        return self._gamma(i, s).reshape(shape)

    def omega_F_I(self, ell: ArrayLike, ell_dot: ArrayLike) -> Array:
        """{omega_F/I}_F at ell for the rate ell_dot (Sec. 2.2.2); shape (..., 3)."""
        if isinstance(ell, int | float) and isinstance(ell_dot, int | float):
            k1, k2 = self._k1(ell)
            ld = float(ell_dot)
            return np.array([0.0, -k2 * ld, k1 * ld])
        k1, k2 = self.k1k2(ell)
        return omega_F_I(k1, k2, ell_dot)


def omega_F_I(k1: ArrayLike, k2: ArrayLike, ell_dot: ArrayLike) -> Array:
    """{omega_F/I}_F = [0, -k2 ell_dot, k1 ell_dot] (Sec. 2.2.2); shape (..., 3)."""
    k1a, k2a, ld = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (k1, k2, ell_dot)))
    return np.stack([np.zeros_like(k1a), -k2a * ld, k1a * ld], axis=-1)


# --------------------------------------------------------------------------------------------
# Building a Path from pieces
# --------------------------------------------------------------------------------------------

_GL = (0.5 - math.sqrt(3.0) / 6.0, 0.5 + math.sqrt(3.0) / 6.0)


def _initial_normal(t0: Array) -> Array:
    n = np.cross(_E_DOWN, t0)
    if np.linalg.norm(n) < 1e-9:
        n = _E_EAST - np.dot(_E_EAST, t0) * t0
    return n / np.linalg.norm(n)


def _curvature_vector(
    pieces: _BezierPieces | _HelixPieces, piece: NDArray[np.intp], u: Array
) -> tuple[Array, Array]:
    """Exact curvature vector dt/dell and its derivative d^2t/dell^2, (M, 3) each."""
    d1 = pieces.deriv(piece, u, 1)
    d2 = pieces.deriv(piece, u, 2)
    d3 = pieces.deriv(piece, u, 3)
    vn = np.linalg.norm(d1, axis=1)[:, None]
    t = d1 / vn
    ta = _dot(t, d2)[:, None]
    Pv = d2 - ta * t
    dPv = d3 - (_dot(Pv / vn, d2) + _dot(t, d3))[:, None] * t - ta * Pv / vn
    return Pv / vn**2, (dPv / vn**2 - 2.0 * Pv * ta / vn**3) / vn


def _refine(
    pieces: _BezierPieces | _HelixPieces,
    u: Array,
    piece: NDArray[np.intp],
    kscale: float,
    lscale: float,
    ktol: float,
    max_rounds: int = 40,
) -> tuple[Array, NDArray[np.intp]]:
    """Split cells (at their midpoint in u) until the cubic Hermite interpolant in ell of the
    curvature vector dt/dell (values and d/dell at the cell ends, as for k1, k2) matches its
    exact value at the cell's midpoint in u to within ``ktol`` x the path's maximum curvature
    ``kscale`` (plus 1e-12 / ``lscale``, the rounding level of a straight piece). The error of
    a cubic Hermite interpolant peaks near the middle of the cell, so this bounds the error of
    k1, k2 over the cell; it clusters nodes where the curvature varies fast relative to the
    cell (e.g. where it rises from zero at Bézier end points). Arc lengths within a cell come
    from 5-point Gauss-Legendre quadrature of |r'|."""
    tol = ktol * kscale + 1e-12 / max(lscale, 1e-300)
    x5, w5 = np.polynomial.legendre.leggauss(5)
    x5, w5 = 0.5 * (x5 + 1.0), 0.5 * w5

    def arc(pc: NDArray[np.intp], a: Array, b: Array) -> Array:
        uu = a[:, None] + (b - a)[:, None] * x5
        sp = np.linalg.norm(pieces.deriv(np.repeat(pc, 5), uu.ravel(), 1), axis=1)
        return (b - a) * (sp.reshape(-1, 5) @ w5)

    kv, dkv = _curvature_vector(pieces, piece, u)
    for _ in range(max_rounds):
        cell = np.flatnonzero(piece[1:] == piece[:-1])
        pc, u0, u1 = piece[cell], u[cell], u[cell + 1]
        um = 0.5 * (u0 + u1)
        km, _ = _curvature_vector(pieces, pc, um)
        h = arc(pc, u0, u1)
        s = (arc(pc, u0, um) / h)[:, None]
        hh = h[:, None]
        herm = (
            (1.0 - s * s * (3.0 - 2.0 * s)) * kv[cell]
            + s * s * (3.0 - 2.0 * s) * kv[cell + 1]
            + hh * s * (1.0 - s) ** 2 * dkv[cell]
            - hh * s * s * (1.0 - s) * dkv[cell + 1]
        )
        bad = np.linalg.norm(herm - km, axis=1) > tol
        if not np.any(bad):
            break
        ub, pb = um[bad], pc[bad]
        kb, dkb = _curvature_vector(pieces, pb, ub)
        order = np.lexsort((np.concatenate([u, ub]), np.concatenate([piece, pb])))
        u = np.concatenate([u, ub])[order]
        piece = np.concatenate([piece, pb])[order]
        kv = np.concatenate([kv, kb])[order]
        dkv = np.concatenate([dkv, dkb])[order]
    return u, piece


def _build(
    pieces: _BezierPieces | _HelixPieces, name: str, dtheta: float = 0.02, ktol: float = 1e-7
) -> Path:
    P = pieces.n
    # 1. Preliminary sampling: cusps, speed, and the node count of each piece.
    m = 257
    us = np.tile(np.linspace(0.0, 1.0, m), P)
    ids = np.repeat(np.arange(P), m)
    r1 = pieces.deriv(ids, us, 1)
    r2 = pieces.deriv(ids, us, 2)
    v = np.linalg.norm(r1, axis=1).reshape(P, m)
    vmax = v.max(axis=1)
    if np.any(vmax == 0.0):
        raise PathError(f"path {name!r}: piece {int(np.argmin(vmax))} has zero length")
    vmin_rel = v.min(axis=1) / vmax
    if np.any(vmin_rel < 1e-9):
        p_bad = int(np.argmin(vmin_rel))
        raise PathError(
            f"path {name!r}: piece {p_bad} has a cusp (zero velocity, tangent undefined); "
            "remove repeated control points or waypoints"
        )
    turn_rate = (
        np.linalg.norm(np.cross(r1, r2), axis=1) / np.linalg.norm(r1, axis=1) ** 2
    ).reshape(P, m)  # |dt/du|
    # Node density in u: the tangent turns by at most about dtheta per cell, with a floor of
    # 0.3 x the peak density of the piece (curvature variation) and at least 2 cells a piece.
    ug = np.linspace(0.0, 1.0, m)
    g = (1.1 * turn_rate + 0.3 * turn_rate.max(axis=1, keepdims=True)) / dtheta + 2.0
    G = np.concatenate(
        [np.zeros((P, 1)), np.cumsum(0.5 * (g[:, 1:] + g[:, :-1]), axis=1) / (m - 1)], axis=1
    )
    n_cells = np.ceil(G[:, -1]).astype(int)

    # 2. Nodes: equidistributed in G within each piece, junction nodes duplicated, then cells
    # split where the curvature vector varies too fast for the cubic Hermite interpolant.
    piece = np.repeat(np.arange(P), n_cells + 1)
    u = np.concatenate(
        [np.interp(np.linspace(0.0, G[k, -1], n + 1), G[k], ug) for k, n in enumerate(n_cells)]
    )
    u[np.cumsum(n_cells + 1) - 1] = 1.0  # exact piece ends
    kscale = float((turn_rate / v).max())  # max kappa on the preliminary samples
    lscale = float((v.mean(axis=1)).sum())  # approximate length
    u, piece = _refine(pieces, u, piece, kscale, lscale, ktol)
    N = len(u)
    last_of_piece = np.append(np.flatnonzero(np.diff(piece)), N - 1)
    is_cell = np.ones(N - 1, dtype=bool)
    is_cell[last_of_piece[:-1]] = False  # pairs (end of piece p, start of piece p+1)
    c_piece = piece[:-1][is_cell]
    c_u0 = u[:-1][is_cell]
    c_du = u[1:][is_cell] - c_u0

    # 3. Arc length of every cell by adaptive quadrature (vectorized over cells).
    def speed(x: float) -> Array:
        return np.linalg.norm(pieces.deriv(c_piece, c_u0 + x * c_du, 1), axis=1) * c_du

    cell_len, _ = quad_vec(speed, 0.0, 1.0, epsabs=1e-15, epsrel=1e-14, norm="max", limit=200)
    seg = np.zeros(N - 1)
    seg[is_cell] = cell_len
    ell = np.concatenate([[0.0], np.cumsum(seg)])

    # 4. Exact geometry at nodes (derivatives with respect to ell from those in u).
    d1 = pieces.deriv(piece, u, 1)
    d2 = pieces.deriv(piece, u, 2)
    d3 = pieces.deriv(piece, u, 3)
    d4 = pieces.deriv(piece, u, 4)
    p = pieces.deriv(piece, u, 0)
    vn = np.linalg.norm(d1, axis=1)[:, None]
    t = d1 / vn
    ta = _dot(t, d2)[:, None]
    Pv = d2 - ta * t
    kv = Pv / vn**2
    dPv = d3 - (_dot(Pv / vn, d2) + _dot(t, d3))[:, None] * t - ta * Pv / vn
    tpp = (dPv / vn**2 - 2.0 * Pv * ta / vn**3) / vn

    # G1 check at junctions.
    a, b = last_of_piece[:-1], last_of_piece[:-1] + 1
    scale = max(1.0, float(np.abs(p).max()))
    gap = np.linalg.norm(p[a] - p[b], axis=1)
    ang = np.arccos(np.clip(_dot(t[a], t[b]), -1.0, 1.0))
    if gap.size and gap.max() > 1e-9 * scale:
        k = int(np.argmax(gap))
        raise PathError(f"path {name!r}: pieces {k} and {k + 1} do not meet (gap {gap[k]:.3g} m)")
    if ang.size and ang.max() > 1e-6:
        k = int(np.argmax(ang))
        raise PathError(
            f"path {name!r}: the tangent turns by {math.degrees(ang[k]):.4g} deg between pieces "
            f"{k} and {k + 1}; a path must be G1 (continuous tangent)"
        )

    # 5. Parallel transport: Magnus (order 4, two substeps) for dF/du = hat(r' x r''/|r'|^2) F.
    def omega_u(x: Array) -> Array:
        q1 = pieces.deriv(c_piece, x, 1)
        q2 = pieces.deriv(c_piece, x, 2)
        return np.cross(q1, q2) / np.sum(q1 * q1, axis=1)[:, None]

    nsub = 2
    Rc = np.broadcast_to(np.eye(3), (len(c_piece), 3, 3)).copy()
    hs = c_du / nsub
    for k in range(nsub):
        base = c_u0 + k * hs
        w1 = omega_u(base + _GL[0] * hs)
        w2 = omega_u(base + _GL[1] * hs)
        theta = 0.5 * hs[:, None] * (w1 + w2) + (math.sqrt(3.0) / 12.0) * hs[
            :, None
        ] ** 2 * np.cross(w2, w1)
        Rc = exp_so3(theta) @ Rc
    R_all = np.broadcast_to(np.eye(3), (N - 1, 3, 3)).copy()
    R_all[is_cell] = Rc
    n1 = np.empty((N, 3))
    n1[0] = _initial_normal(t[0])
    for j in range(N - 1):
        x = R_all[j] @ n1[j]
        x -= np.dot(x, t[j + 1]) * t[j + 1]
        n1[j + 1] = x / math.sqrt(np.dot(x, x))
    n2 = np.cross(t, n1)

    k1 = _dot(kv, n1)
    k2 = _dot(kv, n2)
    # Torsion numerator w = kappa^2 tau = (d1 x d2) . d3 / |d1|^6 and dw/dell, from the curve's
    # derivatives in u: d/du [(d1 x d2) . d3] = (d1 x d2) . d4. On planar pieces w = 0 exactly
    # (in a tilted plane the triple product is rounding noise, which tau = w / kappa^2 would
    # amplify near an inflection).
    c12 = np.cross(d1, d2)
    v2 = vn[:, 0] ** 2
    trip = _dot(c12, d3)
    w = trip / v2**3
    wp = (_dot(c12, d4) / v2**3 - 6.0 * trip * _dot(d1, d2) / v2**4) / vn[:, 0]
    flat = pieces.planar()[piece]
    w[flat] = 0.0
    wp[flat] = 0.0
    # Piece ends whose first/last three control points are collinear (e.g. planned Bézier
    # paths, natural-spline ends) have exactly zero curvature; there kv, w and dw/dell = 0
    # (w = kappa^2 tau = O(ell^2)), and the values computed from the rounded control points
    # would be rounding noise, which tau = w / kappa^2 amplifies next to the end.
    straight = pieces.straight_ends()
    ends = np.concatenate([np.append(0, last_of_piece[:-1] + 1)[straight[:, 0]],
                           last_of_piece[straight[:, 1]]])  # fmt: skip
    kv[ends] = 0.0
    k1[ends] = 0.0
    k2[ends] = 0.0
    w[ends] = 0.0
    wp[ends] = 0.0
    k1p = _dot(tpp, n1)
    k2p = _dot(tpp, n2)
    h = np.diff(ell)
    h = np.where(h > 0, h, 1.0)
    n1p = -k1[:, None] * t
    n1pp = -(k1p[:, None] * t + k1[:, None] * kv)
    # Zero-length junction cells are never evaluated; give them finite coefficients.
    cpos = _quintic_coef(h, p, t, kv)
    ct = _quintic_coef(h, t, kv, tpp)
    cn1 = _quintic_coef(h, n1, n1p, n1pp)
    kk = np.stack([k1, k2], axis=1)
    ck = _cubic_coef(h, kk, np.stack([k1p, k2p], axis=1))
    cw = _cubic_coef(h, w[:, None], wp[:, None])
    kcut = max(_TAU_KAPPA_REL * float(np.hypot(k1, k2).max()), _TAU_KAPPA_ABS)
    lookup, steps = _lookup_table(ell)
    junctions = ell[b]
    for x in (ell, p, t, kv, n1, k1, k2, k1p, k2p, junctions, cpos, ct, cn1, ck, h, lookup, cw):
        x.setflags(write=False)
    fast = _ScalarTables(ell, h, cpos, ct, cn1, np.concatenate([ck, cw], axis=1), kcut)
    return Path(
        name, ell, p, t, kv, n1, k1, k2, k1p, k2p, junctions, cpos, ct, cn1, ck, h, lookup, steps,
        cw, kcut, fast,
    )  # fmt: skip


def _lookup_table(ell: Array) -> tuple[NDArray[np.intp], int]:
    """Uniform-bin table of cell-index lower bounds for the nondecreasing nodes ``ell``."""
    L = float(ell[-1])
    N = len(ell)
    nb = 4 * N
    while True:
        edges = np.arange(nb + 1) * (L / nb)
        edges = edges * (1.0 - 1e-12) - 1e-300  # conservative: never past the true cell
        table = np.clip(np.searchsorted(ell, edges, side="right") - 1, 0, N - 2)
        steps = int(np.max(np.diff(table))) + 1
        if steps <= 4:
            return table.astype(np.intp), steps
        if nb >= 2**21:  # strongly clustered nodes: binary search instead (steps = 0)
            return np.zeros(2, dtype=np.intp), 0
        nb *= 2


# --------------------------------------------------------------------------------------------
# Constructors
# --------------------------------------------------------------------------------------------


def _points(points: ArrayLike, what: str, min_n: int) -> Array:
    try:
        a = np.asarray(points, dtype=float)
    except (TypeError, ValueError) as exc:
        raise PathError(f"{what} must be an (n, 3) array of numbers: {exc}") from None
    if a.ndim != 2 or a.shape[1] != 3 or a.shape[0] < min_n:
        raise PathError(f"{what} must have shape (n, 3) with n >= {min_n}, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        row = int(np.argmax(~np.all(np.isfinite(a), axis=1)))
        raise PathError(f"{what}[{row}] = {a[row].tolist()} is not finite")
    return a


def _elevate(ctrl: Array, degree: int) -> Array:
    """Raise the degree of a Bézier curve (exact: the curve is unchanged)."""
    while ctrl.shape[0] - 1 < degree:
        n = ctrl.shape[0] - 1
        i = np.arange(1, n + 1)[:, None] / (n + 1)
        mid = i * ctrl[:-1] + (1 - i) * ctrl[1:]
        ctrl = np.vstack([ctrl[:1], mid, ctrl[-1:]])
    return ctrl


def path_from_bezier(control_points: ArrayLike | Sequence[ArrayLike], *, name: str = "") -> Path:
    """Path along one Bézier curve of any degree ((d+1, 3) control points, NED m), or along a
    G1 chain of Bézier segments given as a list of such arrays."""
    a = None
    try:
        a = np.asarray(control_points, dtype=float)
    except (TypeError, ValueError):
        a = None
    if a is not None and a.ndim == 2:
        segs = [_points(a, "control_points", 2)]
    else:
        pieces = cast("Sequence[ArrayLike]", control_points)
        segs = [_points(c, f"control_points[{k}]", 2) for k, c in enumerate(pieces)]
        if not segs:
            raise PathError("control_points: an empty list of Bézier segments")
    deg = max(s.shape[0] - 1 for s in segs)
    ctrl = np.stack([_elevate(s, deg) for s in segs])
    return _build(_BezierPieces(ctrl), name)


def path_from_waypoints(points: ArrayLike, *, name: str = "") -> Path:
    """C2 path through 3D waypoints (n, 3) (NED, m): a natural cubic spline in the chord-length
    parameter (zero curvature at both ends); two waypoints give a straight line."""
    pts = _points(points, "points", 2)
    chord = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    if np.any(chord <= 1e-9 * max(1.0, float(np.abs(pts).max()))):
        k = int(np.argmin(chord))
        raise PathError(f"points[{k}] and points[{k + 1}] coincide; waypoints must be distinct")
    if len(pts) == 2:
        return _build(_BezierPieces(pts[None]), name)
    x = np.concatenate([[0.0], np.cumsum(chord)])
    cs = CubicSpline(x, pts, bc_type="natural")
    c = cs.c  # (4, n-1, 3): coefficients of (x - x_i)^3, ^2, ^1, ^0
    dx = np.diff(x)[:, None]
    a3, a2, a1, a0 = c[0] * dx**3, c[1] * dx**2, c[2] * dx, c[3]
    ctrl = np.stack([a0, a0 + a1 / 3, a0 + 2 * a1 / 3 + a2 / 3, a0 + a1 + a2 + a3], axis=1)
    return _build(_BezierPieces(ctrl), name)


def _tangent_of(heading: float, gamma: float) -> Array:
    cg = math.cos(gamma)
    return np.array([cg * math.cos(heading), cg * math.sin(heading), -math.sin(gamma)])


def _number(seg: Mapping, key: str, where: str, *, positive: bool = False, default=None) -> float:
    if key not in seg:
        if default is not None:
            return default
        raise PathError(f"{where}: missing key {key!r}")
    val = seg[key]
    if isinstance(val, bool) or not isinstance(val, int | float) or not math.isfinite(val):
        raise PathError(f"{where}.{key} = {val!r}, expected a finite number")
    if positive and val <= 0:
        raise PathError(f"{where}.{key} = {val!r}, expected a positive number")
    return float(val)


_SEGMENT_KEYS = {
    "line": {"length"},
    "arc": {"radius", "angle", "climb"},
    "helix": {"radius", "turns", "climb"},
    "pullup": {"radius", "gamma"},
}


def path_from_segments(
    start: ArrayLike,
    heading: float,
    gamma: float,
    segments: Sequence[Mapping],
    *,
    name: str = "",
) -> Path:
    """G1 path of lines, turns and helices from ``start`` (NED, m) with initial heading and
    flight-path angle (rad). Segments (dicts; lengths in m, angles in rad):

    * ``{"kind": "line", "length": L}`` straight along the current tangent;
    * ``{"kind": "arc", "radius": R, "angle": a, "climb": dh}`` turn about the vertical by the
      signed angle a (+ turns right, clockwise seen from above) on a circle of horizontal radius
      R; ``climb`` (altitude gain over the arc) makes it a helical arc and defaults to keeping
      the current flight-path angle (dh = R |a| tan gamma);
    * ``{"kind": "helix", "radius": R, "turns": n, "climb": dh}`` the same with a = 2 pi n;
    * ``{"kind": "pullup", "radius": R, "gamma": g}`` circular arc in the vertical plane that
      changes the flight-path angle to g (|g| < pi/2) at constant heading.

    The tangent is continuous (G1); the curvature jumps where segments meet. A turn whose climb
    implies a flight-path angle different from the current one is rejected (it would break G1):
    insert a pullup.
    """
    p0 = _points(np.asarray(start, dtype=float)[None], "start", 1)[0]
    for val, nm in ((heading, "heading"), (gamma, "gamma")):
        if not isinstance(val, int | float) or not math.isfinite(val):
            raise PathError(f"{nm} = {val!r}, expected a finite number (rad)")
    if not abs(gamma) < math.pi / 2:
        raise PathError(f"gamma = {gamma!r} rad, expected |gamma| < pi/2")
    if len(segments) == 0:
        raise PathError("segments: expected at least one segment")
    psi, gam, pos = float(heading), float(gamma), p0.copy()
    cols: dict[str, list] = {k: [] for k in ("c", "e1", "e2", "a", "rho", "omega", "phi0", "beta")}
    up = np.array([0.0, 0.0, -1.0])

    def add(c, e1, e2, a, rho, omega, phi0, beta) -> Array:
        """Append one piece and return its end point."""
        for key, val in zip(cols, (c, e1, e2, a, rho, omega, phi0, beta), strict=True):
            cols[key].append(val)
        end = c + rho * (math.cos(phi0 + omega) * e1 + math.sin(phi0 + omega) * e2) + beta * a
        return np.asarray(end, dtype=float)

    for k, seg in enumerate(segments):
        where = f"segments[{k}]"
        if not isinstance(seg, Mapping) or "kind" not in seg:
            raise PathError(f"{where}: expected a dict with a 'kind' key, got {seg!r}")
        kind = seg["kind"]
        if kind not in _SEGMENT_KEYS:
            raise PathError(f"{where}.kind = {kind!r}, expected one of {sorted(_SEGMENT_KEYS)}")
        extra = set(seg) - _SEGMENT_KEYS[kind] - {"kind"}
        if extra:
            raise PathError(f"{where}: unknown key(s) {sorted(extra)} for a {kind!r} segment")
        tan = _tangent_of(psi, gam)
        if kind == "line":
            L = _number(seg, "length", where, positive=True)
            pos = add(pos, _E_DOWN, _E_EAST, tan, 0.0, 0.0, 0.0, L)
        elif kind in ("arc", "helix"):
            R = _number(seg, "radius", where, positive=True)
            if kind == "arc":
                ang = _number(seg, "angle", where)
                if ang == 0.0:
                    raise PathError(f"{where}.angle = 0, expected a nonzero turn angle (rad)")
            else:
                ang = 2 * math.pi * _number(seg, "turns", where)
                if ang == 0.0:
                    raise PathError(f"{where}.turns = 0, expected a nonzero number of turns")
            s_ = math.copysign(1.0, ang)
            keep = R * abs(ang) * math.tan(gam)
            dh = (
                _number(seg, "climb", where, default=keep)
                if kind == "arc"
                else _number(seg, "climb", where)
            )
            g_seg = math.atan2(dh, R * abs(ang))
            if abs(g_seg - gam) > 1e-9:
                raise PathError(
                    f"{where}: climb {dh!r} m over this {kind} means a flight-path angle of "
                    f"{math.degrees(g_seg):.6g} deg, but the path arrives at "
                    f"{math.degrees(gam):.6g} deg; G1 continuity needs them equal (use "
                    f"climb = {keep:.10g} or insert a pullup segment)"
                )
            ex, ey = np.array([1.0, 0.0, 0.0]), _E_EAST
            centre = pos - s_ * R * np.array([math.sin(psi), -math.cos(psi), 0.0])
            pos = add(centre, ex, ey, up, R, ang, psi - s_ * math.pi / 2, dh)
            psi += ang
        else:  # pullup
            R = _number(seg, "radius", where, positive=True)
            g1 = _number(seg, "gamma", where)
            if not abs(g1) < math.pi / 2:
                raise PathError(f"{where}.gamma = {g1!r} rad, expected |gamma| < pi/2")
            if g1 == gam:
                raise PathError(f"{where}.gamma = {g1!r} equals the current flight-path angle")
            s_ = math.copysign(1.0, g1 - gam)
            hz = np.array([math.cos(psi), math.sin(psi), 0.0])
            centre = pos - s_ * R * (math.sin(gam) * hz - math.cos(gam) * up)
            pos = add(centre, hz, up, up, R, g1 - gam, gam - s_ * math.pi / 2, 0.0)
            gam = g1
    pieces = _HelixPieces(*(np.array(cols[k], dtype=float) for k in cols))
    return _build(pieces, name)


def path_from_csv(file: str | PathLike[str], *, name: str = "") -> Path:
    """Path through waypoints read from a CSV file with a header naming columns x, y, z (NED, m;
    other columns are ignored), interpolated as in ``path_from_waypoints``. At most
    ``CSV_MAX_WAYPOINTS`` rows, coordinates up to ``CSV_MAX_MAGNITUDE`` m (the caps of a
    mission's own numbers), fields up to ``CSV_MAX_FIELD`` characters."""
    fname = str(file)
    text = read_text(fname, "path file", DATA_MAX_BYTES, PathError)
    reader = csv.reader(io.StringIO(text, newline=""))
    try:
        rows = list(reader)
    except csv.Error as exc:
        why = (
            f"a field longer than {CSV_MAX_FIELD} characters (an unclosed quote?)"
            if "field limit" in str(exc)
            else f"not CSV ({exc})"
        )
        raise PathError(f"{fname}:{reader.line_num}: {why}") from None
    rows_n = [(n, r) for n, r in enumerate(rows, start=1) if any(c.strip() for c in r)]
    if not rows_n:
        raise PathError(f"{fname}: empty file, expected a header 'x,y,z' and waypoint rows")
    hline, header = rows_n[0]
    cols = [c.strip().lower() for c in header]
    missing = [c for c in ("x", "y", "z") if c not in cols]
    if missing:
        raise PathError(
            f"{fname}:{hline}: header {header!r} lacks column(s) {missing}; "
            "expected x, y, z (m, NED)"
        )
    ix = [cols.index(c) for c in ("x", "y", "z")]
    if len(rows_n) - 1 > CSV_MAX_WAYPOINTS:
        raise PathError(
            f"{fname}: {len(rows_n) - 1} waypoint rows, at most {CSV_MAX_WAYPOINTS} are "
            "accepted; thin the waypoints (e.g. one every few metres)"
        )
    pts: list[tuple[int, list[float]]] = []
    for n, r in rows_n[1:]:
        if len(r) != len(cols):
            raise PathError(f"{fname}:{n}: {len(r)} fields, the header has {len(cols)}")
        try:
            xyz = [float(r[i]) for i in ix]
        except ValueError:
            raise PathError(
                f"{fname}:{n}: x, y, z = {[r[i] for i in ix]} are not all numbers"
            ) from None
        if not all(math.isfinite(v) for v in xyz):
            raise PathError(f"{fname}:{n}: x, y, z = {xyz} are not all finite")
        if max(abs(v) for v in xyz) > CSV_MAX_MAGNITUDE:
            raise PathError(
                f"{fname}:{n}: x, y, z = {xyz}, expected magnitudes up to {CSV_MAX_MAGNITUDE:g} m"
            )
        if pts and np.allclose(xyz, pts[-1][1], rtol=0, atol=1e-9):
            raise PathError(f"{fname}:{n}: waypoint repeats the one on line {pts[-1][0]}")
        pts.append((n, xyz))
    if len(pts) < 2:
        raise PathError(f"{fname}: {len(pts)} waypoint row(s), a path needs at least 2")
    return path_from_waypoints(np.array([q for _, q in pts]), name=name or fname)


# --------------------------------------------------------------------------------------------
# Feasibility (2.3b)
# --------------------------------------------------------------------------------------------


def _worst(path: Path, f, m: int = 16, n_refine: int = 3) -> tuple[float, float]:
    """Maximum of f(cells, s) over the path and the ell where it occurs.

    Every cell is sampled at m + 1 points (cells turn the tangent by at most ``dtheta``); the
    cells of the n_refine best distinct samples are then refined by bounded scalar search.
    """
    h_all = path._h
    cells = np.flatnonzero(np.diff(path.ell_nodes) > 0)
    ii = np.repeat(cells, m + 1)
    ss = np.tile(np.linspace(0.0, 1.0, m + 1), len(cells))
    vals = f(ii, ss)
    order = np.argsort(vals)[::-1]
    best, i_best, s_best = -np.inf, int(ii[order[0]]), float(ss[order[0]])
    tried: set[int] = set()
    for k in order:
        if len(tried) >= n_refine:
            break
        i0 = int(ii[k])
        if i0 in tried:
            continue
        tried.add(i0)
        s0 = float(ss[k])
        one = np.array([i0])
        lo, hi = max(0.0, s0 - 1.0 / m), min(1.0, s0 + 1.0 / m)
        res = minimize_scalar(
            lambda s, one=one: -float(f(one, np.array([s]))[0]),
            bounds=(lo, hi),
            method="bounded",
            options={"xatol": 1e-12},
        )
        for val, s_ in ((float(vals[k]), s0), (float(-res.fun), float(res.x))):
            if val > best:
                best, i_best, s_best = val, i0, s_
    return best, float(path.ell_nodes[i_best] + s_best * h_all[i_best])


def path_feasibility(
    path: Path,
    *,
    kappa_max: float | None = None,
    tau_max: float | None = None,
    gamma_min: float | None = None,
    gamma_max: float | None = None,
    torsion_kappa_floor: float = TORSION_KAPPA_FLOOR,
) -> list[BoundCheck]:
    """Path conditions of (2.3b): |kappa| <= kappa_max, |tau| <= tau_max (1/m) and
    gamma_min <= gamma <= gamma_max (rad), each with its worst value and the ell where it
    occurs (at a junction where the curvature jumps, the larger one-sided value counts).

    Torsion rule: |tau| is checked wherever kappa >= torsion_kappa_floor x the path's maximum
    kappa (and >= 1e-9 1/m); below that curvature the osculating plane, hence tau, is not
    meaningful (0/0 at an inflection, rounding of the control points next to a zero-curvature
    end) and tau counts as 0. The default ``TORSION_KAPPA_FLOOR`` = 1e-6 is the threshold of
    ``Path.torsion``; a larger floor exempts more of the low-curvature region, and is then
    stated in the check's name ("torsion |tau|" is kept as its prefix). A planar path gives
    worst |tau| = 0 up to rounding.
    A bound given as None is not checked; the list keeps the order kappa, tau, gamma_min,
    gamma_max."""
    f_tau = torsion_kappa_floor
    if isinstance(f_tau, bool) or not (
        isinstance(f_tau, int | float) and TORSION_KAPPA_FLOOR <= f_tau <= 1.0
    ):
        raise ValueError(
            f"torsion_kappa_floor = {f_tau!r}, expected a number in [{TORSION_KAPPA_FLOOR:g}, 1] "
            "(a fraction of the path's maximum curvature)"
        )
    kmax_nodes = float(np.hypot(path.k1, path.k2).max())
    kcut = max(float(f_tau) * kmax_nodes, path._kappa_cut)
    tau_label = "torsion |tau|"
    if f_tau != TORSION_KAPPA_FLOOR:
        tau_label += f" (where kappa >= {f_tau:.3g} max kappa = {kcut:.3g} 1/m)"

    def tau_abs(i: NDArray[np.intp], s: Array) -> Array:
        tau = np.abs(path._torsion(i, s))
        if kcut > path._kappa_cut:
            tau = np.where(path._curvature(i, s) >= kcut, tau, 0.0)
        return tau

    out: list[BoundCheck] = []
    specs = [
        ("curvature |kappa|", kappa_max, "upper", path._curvature, 1.0),
        (tau_label, tau_max, "upper", tau_abs, 1.0),
        (
            "flight-path angle gamma (min)",
            gamma_min,
            "lower",
            lambda i, s: -path._gamma(i, s),
            -1.0,
        ),
        ("flight-path angle gamma (max)", gamma_max, "upper", path._gamma, 1.0),
    ]
    for label, bound, kind, f, sign in specs:
        if bound is None:
            continue
        val, where = _worst(path, f)
        out.append(BoundCheck(label, "(2.3b)", sign * val, float(bound), kind, where, "ell"))
    return out

"""Desired speed profiles, coordination maps, arrival windows and deconfliction.

Section 2.2.1 (trajectory generation: (2.3a), arrival windows, margin delta_w_am, the space and
time clearance constraints of (2.4) and (2.5)), Section 2.2.3 (normalized abscissa ell'_d,
coordination map eta and coordination state (2.13)), Appendix B.1 (d eta / d ell' =
ell_f / v_d(eta)), Remark 2 and Section 4.4.2 (coordination states for sequential arrival).

A desired speed profile v_d(t_d), t_d in [0, t_d*], is a piecewise polynomial; its abscissa
int_0^t_d v_d is integrated exactly per piece and inverted per piece by safeguarded Newton.
Paths are any objects with ``length`` (ell_f, m) and a vectorized ``position(ell) -> (..., 3)``.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from itertools import combinations
from typing import Protocol

import numpy as np
from numpy.polynomial import polynomial as npoly
from numpy.typing import ArrayLike, NDArray
from scipy import optimize
from scipy.spatial import cKDTree

from analysis.errors import MissionError
from analysis.feasibility import BoundCheck

FloatArray = NDArray[np.float64]


class PathLike(Protocol):
    @property
    def length(self) -> float: ...

    def position(self, ell: ArrayLike) -> FloatArray: ...


def _horner(c: FloatArray, k: NDArray[np.intp], s: FloatArray) -> FloatArray:
    """sum_m c[k, m] s**m for each entry (c holds ascending coefficients, one row per piece)."""
    out = np.zeros_like(s) + c[k, -1]
    for m in range(c.shape[1] - 2, -1, -1):
        out = out * s + c[k, m]
    return out


def _extremes(c: FloatArray, times: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Values and times of every candidate extremum of a piecewise polynomial: piece ends and
    the real roots of its derivative inside each piece (exact, no sampling)."""
    vals, where = [], []
    for k, (t0, t1) in enumerate(zip(times[:-1], times[1:], strict=True)):
        h = t1 - t0
        s = [0.0, h]
        dc = npoly.polyder(np.trim_zeros(c[k], "b") if np.any(c[k]) else [0.0])
        if len(dc) > 1 and np.any(dc):
            r = npoly.polyroots(np.trim_zeros(dc, "b"))
            r = r.real[(np.abs(r.imag) <= 1e-9 * max(h, 1.0)) & (r.real > 0) & (r.real < h)]
            s.extend(r.tolist())
        s_arr = np.asarray(s)
        vals.append(npoly.polyval(s_arr, c[k]))
        where.append(t0 + s_arr)
    return np.concatenate(vals), np.concatenate(where)


@dataclass(frozen=True, eq=False)
class SpeedProfile:
    """Desired speed v_d(t_d) on [0, t_d*] (Sec. 2.2.1): on [times[k], times[k+1]] the speed is
    sum_m coeffs[k, m] (t_d - times[k])**m. Build with the class methods."""

    times: FloatArray
    coeffs: FloatArray
    _acc: FloatArray = field(init=False, repr=False)
    _vext: tuple[FloatArray, FloatArray] = field(init=False, repr=False)
    _int: FloatArray = field(init=False, repr=False)
    _cum: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        t = np.asarray(self.times, dtype=float)
        c = np.asarray(self.coeffs, dtype=float)
        if t.ndim != 1 or t.size < 2 or not np.all(np.isfinite(t)):
            raise MissionError(f"speed profile: times must be >= 2 finite values, got {t!r}")
        if t[0] != 0.0:
            raise MissionError(f"speed profile: times[0] must be 0 (t_d starts at 0), got {t[0]}")
        _check_increasing(t)
        if c.ndim == 1:
            c = c[:, None]
        if c.ndim != 2 or c.shape[0] != t.size - 1 or not np.all(np.isfinite(c)):
            raise MissionError(
                f"speed profile: coeffs must be finite with shape ({t.size - 1}, degree + 1) "
                f"for {t.size} times, got shape {c.shape}"
            )
        h = np.diff(t)
        acc = c[:, 1:] * np.arange(1, c.shape[1]) if c.shape[1] > 1 else np.zeros((len(h), 1))
        integ = np.hstack([np.zeros((len(h), 1)), c / np.arange(1, c.shape[1] + 1)])
        pieces = np.array([npoly.polyval(hk, row) for hk, row in zip(h, integ, strict=True)])
        for arr in (t, c, acc, integ):
            arr.flags.writeable = False
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "coeffs", c)
        object.__setattr__(self, "_acc", acc)
        object.__setattr__(self, "_int", integ)
        object.__setattr__(self, "_cum", np.concatenate([[0.0], np.cumsum(pieces)]))
        v, tv = _extremes(c, t)
        object.__setattr__(self, "_vext", (v, tv))
        if v.min() < -1e-12 * max(1.0, np.abs(v).max()):
            k = int(np.argmin(v))
            raise MissionError(
                f"speed profile: desired speed must be nonnegative, but v_d({tv[k]:.6g} s) = "
                f"{v[k]:.6g} m/s"
            )

    # --- constructors -----------------------------------------------------------------------
    @classmethod
    def constant(cls, speed: float, t_final: float) -> SpeedProfile:
        """v_d(t_d) = speed on [0, t_final]."""
        return cls(np.array([0.0, _positive("t_final", t_final)]), np.array([[float(speed)]]))

    @classmethod
    def piecewise_linear(cls, times: ArrayLike, speeds: ArrayLike) -> SpeedProfile:
        """Linear interpolation of the knots (times[k], speeds[k]); times[0] = 0."""
        t, v = _knots(times, speeds)
        return cls(t, np.column_stack([v[:-1], np.diff(v) / np.diff(t)]))

    @classmethod
    def smoothstep(cls, times: ArrayLike, speeds: ArrayLike, continuity: int = 2) -> SpeedProfile:
        """Through the knots with zero acceleration at every knot: on each interval
        v = v_k + (v_{k+1} - v_k) S(s/h), S = 3x^2 - 2x^3 (continuity=1, C1 speed) or
        10x^3 - 15x^4 + 6x^5 (continuity=2, C2 speed). Equal consecutive speeds give holds.

        Peak |acceleration| on an interval: 1.5 |dv|/h (C1) or 1.875 |dv|/h (C2)."""
        t, v = _knots(times, speeds)
        h, dv = np.diff(t), np.diff(v)
        c = np.zeros((h.size, 6))
        c[:, 0] = v[:-1]
        if continuity == 1:
            c[:, 2], c[:, 3] = 3 * dv / h**2, -2 * dv / h**3
        elif continuity == 2:
            c[:, 3], c[:, 4], c[:, 5] = 10 * dv / h**3, -15 * dv / h**4, 6 * dv / h**5
        else:
            raise MissionError(f"smoothstep: continuity must be 1 or 2, got {continuity!r}")
        return cls(t, c)

    def then(self, other: SpeedProfile) -> SpeedProfile:
        """This profile followed by ``other`` (shifted by t_final): a two-phase mission."""
        m = max(self.coeffs.shape[1], other.coeffs.shape[1])
        pad = [np.pad(p.coeffs, ((0, 0), (0, m - p.coeffs.shape[1]))) for p in (self, other)]
        return SpeedProfile(
            np.concatenate([self.times, other.times[1:] + self.t_final]), np.vstack(pad)
        )

    # --- evaluation -------------------------------------------------------------------------
    @property
    def t_final(self) -> float:
        """Desired mission duration t_d* (s)."""
        return float(self.times[-1])

    @property
    def distance(self) -> float:
        """int_0^{t_d*} v_d(t_d) dt_d (m); must equal ell_f ((2.4), (2.5))."""
        return float(self._cum[-1])

    def _locate(self, t_d: ArrayLike, extrapolate: bool) -> tuple[FloatArray, NDArray, FloatArray]:
        t = np.asarray(t_d, dtype=float)
        if not extrapolate and (np.any(t < 0.0) or np.any(t > self.t_final) or np.any(t != t)):
            raise MissionError(
                f"t_d must lie in [0, t_d*] = [0, {self.t_final:g}] s, got values in "
                f"[{np.nanmin(t):g}, {np.nanmax(t):g}]"
            )
        tc = np.clip(t, 0.0, self.t_final)
        k = np.clip(np.searchsorted(self.times, tc, side="right") - 1, 0, self.times.size - 2)
        return t, k, tc - self.times[k]

    def speed(self, t_d: ArrayLike, *, extrapolate: bool = False) -> FloatArray:
        """v_d(t_d); with ``extrapolate`` the end speeds are held outside [0, t_d*]."""
        _, k, s = self._locate(t_d, extrapolate)
        return _horner(self.coeffs, k, s)

    def acceleration(self, t_d: ArrayLike, *, extrapolate: bool = False) -> FloatArray:
        """a_d(t_d) = dv_d/dt_d (right derivative at knots; zero outside when extrapolating)."""
        t, k, s = self._locate(t_d, extrapolate)
        a = _horner(self._acc, k, s)
        return np.where((t < 0.0) | (t > self.t_final), 0.0, a)

    def abscissa(self, t_d: ArrayLike, *, extrapolate: bool = False) -> FloatArray:
        """int_0^{t_d} v_d (m), exact per piece; linear with the end speeds outside [0, t_d*]."""
        t, k, s = self._locate(t_d, extrapolate)
        out = self._cum[k] + _horner(self._int, k, s)
        if extrapolate:
            v0, v1 = self.speed(0.0), self.speed(self.t_final)
            out = np.where(t < 0.0, v0 * t, out)
            out = np.where(t > self.t_final, self.distance + v1 * (t - self.t_final), out)
        return out

    def time_at_abscissa(self, s: ArrayLike, *, extrapolate: bool = False) -> FloatArray:
        """Inverse of ``abscissa``: the t_d at which int_0^{t_d} v_d = s (needs v_d > 0)."""
        vmin, tmin = self.speed_extremes()[0]
        if vmin <= 0.0:
            raise MissionError(
                f"the abscissa of a speed profile is invertible only if v_d > 0, but "
                f"v_d({tmin:.6g} s) = {vmin:.6g} m/s"
            )
        s = np.asarray(s, dtype=float)
        total = self.distance
        if not extrapolate and (np.any(s < 0.0) or np.any(s > total) or np.any(s != s)):
            raise MissionError(
                f"abscissa must lie in [0, {total:.6g}] m, got [{np.nanmin(s):g}, {np.nanmax(s):g}]"
            )
        sc = np.clip(s, 0.0, total)
        k = np.clip(np.searchsorted(self._cum, sc, side="right") - 1, 0, self.times.size - 2)
        h = np.diff(self.times)[k]
        target = sc - self._cum[k]
        lo, hi = np.zeros_like(h), h.copy()
        x = h * target / (self._cum[k + 1] - self._cum[k])
        for _ in range(200):
            f = _horner(self._int, k, x) - target
            hi, lo = np.where(f > 0, x, hi), np.where(f < 0, x, lo)
            x_new = x - f / _horner(self.coeffs, k, x)
            x_new = np.where((x_new >= lo) & (x_new <= hi), x_new, 0.5 * (lo + hi))
            x_new = np.where(f == 0.0, x, x_new)
            done = np.all(np.abs(x_new - x) <= 4 * np.finfo(float).eps * np.maximum(h, 1.0))
            x = x_new
            if done:
                break
        t = self.times[k] + x
        if extrapolate:
            t = np.where(s < 0.0, s / self.speed(0.0), t)
            t = np.where(s > total, self.t_final + (s - total) / self.speed(self.t_final), t)
        return t

    def speed_extremes(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """((min v_d, t_d at min), (max v_d, t_d at max)), exact."""
        v, t = self._vext
        i, j = int(np.argmin(v)), int(np.argmax(v))
        return (float(v[i]), float(t[i])), (float(v[j]), float(t[j]))

    def acceleration_extreme(self) -> tuple[float, float]:
        """(max |a_d|, t_d where it occurs), exact (both one-sided values at knots count)."""
        a, t = _extremes(np.asarray(self._acc), np.asarray(self.times))
        i = int(np.argmax(np.abs(a)))
        return float(abs(a[i])), float(t[i])


def _check_increasing(t: FloatArray) -> None:
    bad = np.flatnonzero(np.diff(t) <= 0.0)
    if bad.size:
        k = int(bad[0])
        raise MissionError(
            f"speed profile: times must be strictly increasing, but times[{k + 1}] = "
            f"{t[k + 1]} <= times[{k}] = {t[k]}"
        )


def _knots(times: ArrayLike, speeds: ArrayLike) -> tuple[FloatArray, FloatArray]:
    t, v = np.asarray(times, dtype=float), np.asarray(speeds, dtype=float)
    if t.ndim != 1 or v.shape != t.shape:
        raise MissionError(
            f"speed profile: times and speeds must be 1-D of equal length, got shapes "
            f"{t.shape} and {v.shape}"
        )
    _check_increasing(t)
    return t, v


def _positive(name: str, value: float) -> float:
    value = float(value)
    if not (np.isfinite(value) and value > 0.0):
        raise MissionError(f"{name} must be a positive finite number, got {value!r}")
    return value


# --- speed feasibility (2.3a) and the arrival generator -------------------------------------
def speed_feasibility(
    profile: SpeedProfile, *, vd_min: float, vd_max: float, a_max: float
) -> list[BoundCheck]:
    """The three bounds of (2.3a): 0 < vd_min <= v_d(t_d) <= vd_max and |a_d(t_d)| <= a_max."""
    _positive("vd_min", vd_min)
    if not vd_max >= vd_min:
        raise MissionError(f"vd_max must be >= vd_min = {vd_min}, got {vd_max}")
    (vlo, tlo), (vhi, thi) = profile.speed_extremes()
    amax, ta = profile.acceleration_extreme()
    return [
        BoundCheck("minimum desired speed", "(2.3a)", vlo, float(vd_min), "lower", tlo, "t_d"),
        BoundCheck("maximum desired speed", "(2.3a)", vhi, float(vd_max), "upper", thi, "t_d"),
        BoundCheck(
            "maximum |desired acceleration|", "(2.3a)", amax, float(a_max), "upper", ta, "t_d"
        ),
    ]


def profile_for_arrival(
    ell_f: float,
    t_d_final: float,
    v_final: float,
    *,
    transition: float,
    v_initial: float | None = None,
    initial_transition: float = 0.0,
    continuity: int = 2,
    vd_min: float | None = None,
    vd_max: float | None = None,
    a_max: float | None = None,
) -> SpeedProfile:
    """A profile covering exactly ell_f in t_d_final that ends at v_final ((2.4): ell_f =
    int v_d): [optional smooth transition from v_initial,] constant cruise speed v_c, then a
    smooth transition (``smoothstep``) to v_final over ``transition`` seconds. A smoothstep
    covers the mean of its end speeds, so v_c = (ell_f - (v_0 T_0 + v_f T_1)/2) /
    (t_d* - (T_0 + T_1)/2) in closed form. Bounds given are enforced (MissionError if not met).
    """
    ell_f, t_f = _positive("ell_f", ell_f), _positive("t_d_final", t_d_final)
    v_f, t1 = _positive("v_final", v_final), _positive("transition", transition)
    if v_initial is None:
        v0, t0 = 0.0, 0.0
    else:
        v0, t0 = (
            _positive("v_initial", v_initial),
            _positive("initial_transition", initial_transition),
        )
    if t0 + t1 > t_f:
        raise MissionError(
            f"initial_transition + transition = {t0 + t1:g} s must not exceed t_d_final = {t_f:g} s"
        )
    v_c = (ell_f - 0.5 * (v0 * t0 + v_f * t1)) / (t_f - 0.5 * (t0 + t1))
    where = f"ell_f = {ell_f:g} m in t_d_final = {t_f:g} s ending at v_final = {v_f:g} m/s"
    if v_c <= 0.0:
        raise MissionError(f"no positive cruise speed covers {where} (v_c = {v_c:.4g} m/s)")
    knots = ([(0.0, v0)] if v_initial is not None else []) + [(t0, v_c), (t_f - t1, v_c)]
    knots.append((t_f, v_f))
    dedup = [knots[0]] + [kn for prev, kn in zip(knots, knots[1:], strict=False) if kn[0] > prev[0]]
    t_k, v_k = zip(*dedup, strict=True)
    profile = SpeedProfile.smoothstep(t_k, v_k, continuity=continuity)
    (vlo, _), (vhi, _) = profile.speed_extremes()
    amax, _ = profile.acceleration_extreme()
    lo_t = f"{ell_f / vd_max:.4g}" if vd_max else "0"
    window = f"arrival window [{lo_t}, {ell_f / vd_min if vd_min else np.inf:.4g}] s"
    if vd_min is not None and vlo < vd_min:
        raise MissionError(
            f"covering {where} needs v_d = {vlo:.4g} m/s < vd_min = {vd_min:g} m/s ({window})"
        )
    if vd_max is not None and vhi > vd_max:
        raise MissionError(
            f"covering {where} needs v_d = {vhi:.4g} m/s > vd_max = {vd_max:g} m/s ({window})"
        )
    if a_max is not None and amax > a_max:
        raise MissionError(
            f"covering {where} needs |a_d| = {amax:.4g} m/s^2 > a_max = "
            f"{a_max:g} m/s^2; lengthen the transitions"
        )
    return profile


# --- normalized abscissa, coordination maps and states (2.13), Appendix B.1 -----------------
def _check_length(profile: SpeedProfile, ell_f: float, rtol: float = 1e-6) -> float:
    ell_f = _positive("ell_f", ell_f)
    if abs(profile.distance - ell_f) > rtol * ell_f:
        raise MissionError(
            f"ell_f = {ell_f:.6g} m but the speed profile covers int v_d = "
            f"{profile.distance:.6g} m; (2.4)/(2.5) require them equal"
        )
    return ell_f


def normalized_abscissa(profile: SpeedProfile, ell_f: float, t_d: ArrayLike) -> FloatArray:
    """ell'_d(t_d) = (1/ell_f) int_0^{t_d} v_d (Sec. 2.2.3), in [0, 1]."""
    return profile.abscissa(t_d) / _check_length(profile, ell_f)


def coordination_map(
    profile: SpeedProfile, ell_f: float, ell_prime: ArrayLike, *, extrapolate: bool = False
) -> FloatArray:
    """eta(ell') = the inverse of ell'_d (Sec. 2.2.3), [0, 1] -> [0, t_d*]; d eta/d ell' =
    ell_f / v_d(eta) (Appendix B.1). With ``extrapolate`` it continues at the end speeds."""
    ell_f = _check_length(profile, ell_f)
    x = np.asarray(ell_prime, dtype=float)
    if not extrapolate and (np.any(x < 0.0) or np.any(x > 1.0) or np.any(x != x)):
        raise MissionError(
            f"ell' must lie in [0, 1], got values in [{np.nanmin(x):g}, {np.nanmax(x):g}]"
        )
    s = x * ell_f
    if not extrapolate:
        s = np.minimum(s, profile.distance)  # ell_f and int v_d agree to rtol
    return profile.time_at_abscissa(s, extrapolate=extrapolate)


def coordination_state(
    profile: SpeedProfile, ell_f: float, ell: ArrayLike, *, extrapolate: bool = False
) -> FloatArray:
    """xi = eta(ell / ell_f), Eq. (2.13), for a virtual target at arc length ell (m)."""
    return coordination_map(
        profile,
        ell_f,
        np.asarray(ell, dtype=float) / _positive("ell_f", ell_f),
        extrapolate=extrapolate,
    )


def coordination_state_rate(profile: SpeedProfile, xi: ArrayLike, ell_dot: ArrayLike) -> FloatArray:
    """xi_dot = ell_dot / v_d(xi) (Appendix B.1, the equation before (4.3))."""
    return np.asarray(ell_dot, dtype=float) / profile.speed(xi, extrapolate=True)


def arrival_schedule(first_arrival: float, interval: float, n: int) -> FloatArray:
    """Desired arrival times t_di* = first + (i-1) interval, i = 1..n (Sec. 4.4.2: 65/95/125 s)."""
    if not interval >= 0.0:
        raise MissionError(f"interval must be >= 0 s, got {interval!r}")
    return _positive("first_arrival", first_arrival) + interval * np.arange(int(n), dtype=float)


def sequential_coordination_state(
    transition: SpeedProfile,
    transition_length: float,
    glide: SpeedProfile,
    glide_length: float,
    ell: ArrayLike,
    *,
    arrival_time: float | None = None,
) -> FloatArray:
    """Coordination state of a two-phase mission (Remark 2, Section 4.4.2).

    ``ell`` is the arc length along transition path then glide path, in [0, ell_fi + ell_gs].
    On the transition xi = eta_i(ell / ell_fi); on the glide path xi = eta_gs((ell - ell_fi) /
    ell_gs) + t_di*, continuous at the switch since eta_i(1) = t_di* and eta_gs(0) = 0. The
    arrival time t_di* is the transition profile's t_d*; ``arrival_time`` (the schedule) is
    checked against it.
    """
    l_i, l_gs = _check_length(transition, transition_length), _check_length(glide, glide_length)
    t_arr = transition.t_final
    if arrival_time is not None and abs(arrival_time - t_arr) > 1e-9 * max(1.0, t_arr):
        raise MissionError(
            f"arrival_time = {arrival_time:g} s but the transition profile lasts t_d* = "
            f"{t_arr:g} s; the coordination state would jump at the glide path"
        )
    ell = np.asarray(ell, dtype=float)
    if np.any(ell < 0.0) or np.any(ell > l_i + l_gs) or np.any(ell != ell):
        raise MissionError(f"ell must lie in [0, ell_fi + ell_gs] = [0, {l_i + l_gs:.6g}] m")
    xi_tr = coordination_map(transition, l_i, np.minimum(ell, l_i) / l_i)
    xi_gs = coordination_map(glide, l_gs, np.clip(ell - l_i, 0.0, l_gs) / l_gs) + t_arr
    return np.where(ell <= l_i, xi_tr, xi_gs)


# --- arrival windows (Sec. 2.2.1) ------------------------------------------------------------
def arrival_window(
    ell_f: ArrayLike, vd_min: ArrayLike, vd_max: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """delta w_i = [ell_fi / vd_max, ell_fi / vd_min] (Sec. 2.2.1); broadcasts over vehicles."""
    ell_f, lo, hi = (np.asarray(a, dtype=float) for a in (ell_f, vd_min, vd_max))
    if np.any(~(ell_f > 0)):
        raise MissionError(f"ell_f must be > 0 m, got {ell_f}")
    if np.any(~(lo > 0)) or np.any(~(hi >= lo)):
        raise MissionError(f"need 0 < vd_min <= vd_max, got vd_min = {lo}, vd_max = {hi}")
    return ell_f / hi, ell_f / lo


def arrival_margin(lengths: ArrayLike, vd_min: ArrayLike, vd_max: ArrayLike) -> float:
    """delta w_am = min_i t*_dmax,i - max_i t*_dmin,i (Sec. 2.2.1); > 0 => common arrival time."""
    t_min, t_max = arrival_window(lengths, vd_min, vd_max)
    return float(np.min(t_max) - np.max(t_min))


# --- deconfliction in space (2.4) and in time (2.5) ------------------------------------------
@dataclass(frozen=True)
class ChainedPath:
    """Paths flown one after the other (e.g. transition path then glide path, Sec. 4.4.2)."""

    parts: tuple[PathLike, ...]
    name: str = "chained path"

    @property
    def length(self) -> float:
        return float(sum(p.length for p in self.parts))

    def position(self, ell: ArrayLike) -> FloatArray:
        ell = np.asarray(ell, dtype=float)
        starts = np.cumsum([0.0] + [p.length for p in self.parts])
        k = np.clip(np.searchsorted(starts, ell, side="right") - 1, 0, len(self.parts) - 1)
        out = np.empty(ell.shape + (3,))
        for i, p in enumerate(self.parts):
            m = k == i
            if np.any(m):
                out[m] = p.position(np.clip(ell[m] - starts[i], 0.0, p.length))
        return out


def _local_minima(d: FloatArray, keep: int) -> NDArray[np.intp]:
    """Indices of the ``keep`` smallest local minima of a sampled curve (ends included)."""
    pad = np.concatenate([[np.inf], d, [np.inf]])
    idx = np.flatnonzero((pad[1:-1] <= pad[:-2]) & (pad[1:-1] <= pad[2:]))
    return idx[np.argsort(d[idx])[:keep]]


def space_separation(
    path_a: PathLike, path_b: PathLike, *, spacing: float | None = None, candidates: int = 8
) -> tuple[float, float, float]:
    """min ||p_a(ell_a) - p_b(ell_b)|| over both arc lengths (the space constraint of (2.4)).

    Dense sampling (``spacing`` m, default max length / 2000) with a KD-tree, then bounded
    quasi-Newton refinement of the best ``candidates`` local minima. Returns (distance, ell_a,
    ell_b)."""
    la, lb = float(path_a.length), float(path_b.length)
    ds = _positive("spacing", spacing if spacing is not None else max(la, lb) / 2000.0)
    sa = np.linspace(0.0, la, max(int(np.ceil(la / ds)), 2) + 1)
    sb = np.linspace(0.0, lb, max(int(np.ceil(lb / ds)), 2) + 1)
    d, j = cKDTree(path_b.position(sb)).query(path_a.position(sa))
    h = 1e-6 * max(la, lb)

    def tangent(path: PathLike, ell: float, length: float) -> FloatArray:
        lo, hi = max(ell - h, 0.0), min(ell + h, length)
        p = path.position(np.array([lo, hi]))
        return (p[1] - p[0]) / (hi - lo)

    def f(x: FloatArray) -> tuple[float, FloatArray]:
        r = path_a.position(np.array([x[0]]))[0] - path_b.position(np.array([x[1]]))[0]
        g = 2.0 * np.array([r @ tangent(path_a, x[0], la), -r @ tangent(path_b, x[1], lb)])
        return float(r @ r), g

    best = (np.inf, 0.0, 0.0)
    for i in _local_minima(d, candidates):
        x0 = np.array([sa[i], sb[j[i]]])
        res = optimize.minimize(
            f,
            x0,
            jac=True,
            method="L-BFGS-B",
            bounds=[(0, la), (0, lb)],
            options={"ftol": 1e-15, "gtol": 1e-12},
        )
        for x in (res.x, x0):
            d2 = f(x)[0]
            if np.sqrt(d2) < best[0]:
                best = (float(np.sqrt(d2)), float(x[0]), float(x[1]))
    return best


def desired_position(path: PathLike, profile: SpeedProfile, t_d: ArrayLike) -> FloatArray:
    """p_d(t_d) = p_d(tau_ell(t_d)), tau_ell = int_0^{t_d} v_d (Sec. 2.2.1)."""
    ell = profile.abscissa(t_d)
    return path.position(np.clip(ell, 0.0, path.length))


def time_separation(
    path_a: PathLike,
    profile_a: SpeedProfile,
    path_b: PathLike,
    profile_b: SpeedProfile,
    *,
    samples: int = 4001,
    candidates: int = 8,
) -> tuple[float, float]:
    """min over t_d of ||p_a(t_d) - p_b(t_d)|| (the time constraint of (2.5)), on the common
    interval [0, min t_d*]. Sampled, then refined by bounded scalar minimization around the
    best local minima. Returns (distance, t_d)."""
    _check_length(profile_a, path_a.length)
    _check_length(profile_b, path_b.length)
    t_end = min(profile_a.t_final, profile_b.t_final)
    t = np.linspace(0.0, t_end, max(int(samples), 3))

    def dist(tt: ArrayLike) -> FloatArray:
        diff = desired_position(path_a, profile_a, tt) - desired_position(path_b, profile_b, tt)
        return np.linalg.norm(diff, axis=-1)

    d = dist(t)
    best = (np.inf, 0.0)
    for i in _local_minima(d, candidates):
        lo, hi = t[max(i - 1, 0)], t[min(i + 1, t.size - 1)]
        res = optimize.minimize_scalar(
            lambda x: float(dist(np.array([x]))[0]),
            bounds=(lo, hi),
            method="bounded",
            options={"xatol": 1e-10 * t_end},
        )
        for x in (float(res.x), float(t[i])):
            dx = float(dist(np.array([x]))[0])
            if dx < best[0]:
                best = (dx, x)
    return best


@dataclass(frozen=True)
class Separation:
    """Worst pair of a fleet: ``pair`` = (i, j), 0-based; ``where`` = (ell_i, ell_j) in space
    or (t_d,) in time."""

    distance: float
    pair: tuple[int, int]
    where: tuple[float, ...]


def min_separation_space(paths: Sequence[PathLike], **kwargs: float) -> Separation:
    """The worst pair of the space clearance constraint of (2.4)."""
    if len(paths) < 2:
        raise MissionError(f"deconfliction needs >= 2 paths, got {len(paths)}")
    best = Separation(np.inf, (0, 1), (0.0, 0.0))
    for i, j in combinations(range(len(paths)), 2):
        dist, la, lb = space_separation(paths[i], paths[j], **kwargs)  # type: ignore[arg-type]
        if dist < best.distance:
            best = Separation(dist, (i, j), (la, lb))
    return best


def min_separation_time(
    paths: Sequence[PathLike], profiles: Sequence[SpeedProfile], **kwargs: int
) -> Separation:
    """The worst pair of the time clearance constraint of (2.5)."""
    if len(paths) < 2 or len(paths) != len(profiles):
        raise MissionError(
            f"deconfliction needs >= 2 paths and one profile per path, got {len(paths)} paths "
            f"and {len(profiles)} profiles"
        )
    best = Separation(np.inf, (0, 1), (0.0,))
    for i, j in combinations(range(len(paths)), 2):
        dist, t = time_separation(paths[i], profiles[i], paths[j], profiles[j], **kwargs)
        if dist < best.distance:
            best = Separation(dist, (i, j), (t,))
    return best


DISTANCE_ROWS = 1024
"""Samples of one path whose distances to all of another's are computed at once."""


def _min_squared_distance(a: FloatArray, b: FloatArray, rows: int = DISTANCE_ROWS) -> float:
    """min over i, j of |a_i - b_j|^2 (clipped at 0) of two point sets, ``rows`` points of
    ``a`` at a time (memory rows x len(b), not len(a) x len(b))."""
    bb = (b * b).sum(1)
    best = math.inf
    for i in range(0, len(a), rows):
        blk = a[i : i + rows]
        best = min(best, float(((blk * blk).sum(1)[:, None] + bb - 2.0 * blk @ b.T).min()))
    return max(best, 0.0)


def _box_bounds(
    samples: Sequence[FloatArray], slack: FloatArray
) -> tuple[NDArray[np.intp], NDArray[np.intp], FloatArray]:
    """(j, k, bound) of every pair j < k: the distance between the boxes of the samples of j and
    k, each widened by its ``slack`` (the farthest a point between samples can be from one)."""
    lo = np.array([a.min(axis=0) for a in samples]) - slack[:, None]
    hi = np.array([a.max(axis=0) for a in samples]) + slack[:, None]
    j, k = np.triu_indices(len(samples), 1)
    gap = np.maximum(0.0, np.maximum(lo[j] - hi[k], lo[k] - hi[j]))
    return j, k, np.sqrt((gap * gap).sum(axis=1))


def min_separation_pruned(
    paths: Sequence[PathLike], profiles: Sequence[SpeedProfile] | None = None
) -> Separation:
    """The worst pair of :func:`min_separation_space` (``profiles`` None) or
    :func:`min_separation_time`, the same exact per-pair routines, run only on the pairs
    that can be the worst one.

    A certified lower bound of each pair's separation comes from samples: positions are
    1-Lipschitz in arc length, so with samples every h_j, h_k metres min over the path pair is
    >= (min sample distance) - (h_j + h_k)/2; in time, |p_j(t) - p_k(t)| changes at most at
    (v_j + v_k), so it is >= (min sample distance) - (v_j + v_k) dt. A cheaper bound, the
    distance between the boxes of the two vehicles' samples widened by h/2 (v dt in time), is
    computed for every pair at once; the sample bound only for the pairs whose box bound does
    not rule them out. Pairs are run in increasing order of the larger bound until it
    exceeds the worst separation found, so the result is that of checking every pair."""
    if len(paths) < 2:
        raise ValueError(f"min_separation_pruned: {len(paths)} path(s), expected at least two")
    if profiles is None:
        samp = []
        for p in paths:
            m = max(int(np.ceil(p.length / 5.0)), 2) + 1
            samp.append((p.position(np.linspace(0.0, p.length, m)), p.length / (m - 1)))
        pts = [a for a, _ in samp]
        slack = 0.5 * np.array([h for _, h in samp])

        def sample_bound(j: int, k: int) -> float:
            (a, ha), (b, hb) = samp[j], samp[k]
            return math.sqrt(_min_squared_distance(a, b)) - 0.5 * (ha + hb) - 1e-6
    else:
        t_all = max(pr.t_final for pr in profiles)
        tt = np.linspace(0.0, t_all, max(int(np.ceil(t_all / 0.1)), 2) + 1)
        dt = float(tt[1] - tt[0])
        pts = [
            p.position(np.clip(pr.abscissa(np.minimum(tt, pr.t_final)), 0.0, p.length))
            for p, pr in zip(paths, profiles, strict=True)
        ]
        vmax = [float(pr.speed_extremes()[1][0]) for pr in profiles]
        slack = np.array(vmax) * dt

        def sample_bound(j: int, k: int) -> float:
            # the pair's common interval [0, min t_d*] (that of timing.time_separation): every
            # t in it is within dt of a sample in it
            sel = tt <= min(profiles[j].t_final, profiles[k].t_final)
            dist = np.linalg.norm(pts[j][sel] - pts[k][sel], axis=1)
            return float(dist.min()) - (vmax[j] + vmax[k]) * dt - 1e-6

    pj, pk, box = _box_bounds(pts, slack)
    box = box - 1e-6
    order = np.argsort(box, kind="stable")
    heap: list[tuple[float, int]] = []
    best: Separation | None = None
    pulled = 0
    while True:
        # every pair not pulled yet has a bound >= box[order[pulled]]: pull pairs until the
        # heap's smallest bound is below that (or the next box bound rules out the rest)
        while pulled < len(order) and (not heap or box[order[pulled]] < heap[0][0]):
            q = int(order[pulled])
            if best is not None and box[q] >= best.distance:
                pulled = len(order)
                break
            lb = max(sample_bound(int(pj[q]), int(pk[q])), float(box[q]))
            heapq.heappush(heap, (lb, q))
            pulled += 1
        if not heap:
            break
        lb, q = heapq.heappop(heap)
        if best is not None and lb >= best.distance:
            break
        j, k = int(pj[q]), int(pk[q])
        if profiles is None:
            sep = min_separation_space([paths[j], paths[k]])
        else:
            sep = min_separation_time([paths[j], paths[k]], [profiles[j], profiles[k]])
        if best is None or sep.distance < best.distance:
            best = Separation(sep.distance, (j, k), sep.where)
    assert best is not None  # the first pair is always run
    return best


def clearance_check(
    sep: Separation, clearance: float, names: Sequence[str] | None = None
) -> BoundCheck:
    """The separation of the worst pair against the clearance E of (2.4) (space) or (2.5) (time)."""
    i, j = sep.pair
    ni, nj = (names[i], names[j]) if names is not None else (f"vehicle {i + 1}", f"vehicle {j + 1}")
    if len(sep.where) == 2:
        name, eq, where = f"spatial clearance {ni}-{nj}", "(2.4)", f"ell on {ni} (m)"
        where += f", ell = {sep.where[1]:.1f} m on {nj}"
    else:
        name, eq, where = f"clearance in time {ni}-{nj}", "(2.5)", "t_d"
    return BoundCheck(name, eq, sep.distance, float(clearance), "lower", sep.where[0], where)

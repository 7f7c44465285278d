"""Figures of a flown mission, drawn from its results file (``fleetcert simulate --plot``).

Like Figs. 3.5-3.11, 4.5-4.8 and 4.11-4.14 of the thesis: 3D trajectories with the virtual
targets and {W} frames, path-following errors, rate commands against rates, rate of progression
and speeds, coordination errors, and the network (active graph, QoS estimate (4.29)).

One function per figure takes the :class:`SimulationResults` of ``read_results`` and returns a
:class:`matplotlib.figure.Figure` (no pyplot state, no backend switch), or ``None`` when the
flight has nothing to show in it (the coordination and network figures of a single vehicle, a
file with fewer than two samples). A file with configurations is drawn for configuration 0 (the
titles say so).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, replace
from itertools import combinations
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.ticker import MaxNLocator

from analysis.engines.results import SimulationResults, read_results
from analysis.report.axes import log_scale

DPI = 120
#: line plots are thinned to about this many samples (step plots keep every switch)
_MAX_POINTS = 6000
#: above this many pairs, coordination errors are grey lines plus their pointwise extreme
_MAX_PAIRS = 6
#: up to this many airframes, the rate figure has one row per vehicle; more share one row
_MAX_ROWS = 4
_TRIADS = 6
_WIDTH = 11.0


@dataclass(frozen=True)
class _Flight:
    """Configuration 0 of a results file and what every figure needs from it."""

    res: SimulationResults  # no configuration axis
    name: str
    notes: str  # "configuration 0 of 8; stopped at t = 12 s", or ""
    colour: dict[str, Any]
    width: dict[str, float]  # wider for earlier vehicles, so that identical curves all show
    flying: tuple[str, ...]  # vehicles with an airframe (finite speed)
    virtual: tuple[str, ...]
    transient: float
    arrivals: dict[str, float]
    every: slice  # thinning of line plots

    @property
    def t(self) -> np.ndarray:
        return self.res.time

    def sig(self, vehicle: str, signal: str) -> np.ndarray | None:
        """The signal of one vehicle, or None when it is missing or never finite."""
        x = self.res.vehicle[vehicle].get(signal)
        if x is None or x.size == 0 or not np.isfinite(x).any():
            return None
        return x

    def title(self, what: str) -> str:
        return f"{self.name}: {what}" + (f"\n({self.notes})" if self.notes else "")

    def unit(self, signal: str, default: str = "-") -> str:
        u = self.res.units.get(signal, default)
        return "-" if u in ("1", "") else u

    def label(self, name: str) -> str:
        return f"{name} (virtual)" if name in self.virtual else name


def _flight(results: SimulationResults) -> _Flight:
    res, notes = results, []
    configs = results.attrs.get("configs")
    if configs:
        vehicle = {v: {k: a[0] for k, a in s.items()} for v, s in results.vehicle.items()}
        fleet = {k: a[0] for k, a in results.fleet.items()}
        per = results.summary.get("per_config") or [{}]
        res = replace(results, vehicle=vehicle, fleet=fleet, summary={**results.summary, **per[0]})
        notes.append(f"configuration 0 of {configs}")
    attrs = results.attrs
    if not attrs.get("completed", True):
        reason = str(attrs.get("reason", ""))
        reason = reason if len(reason) <= 60 else reason[:57] + "..."
        notes.append(f"stopped at t = {attrs.get('t_stop', math.nan):.4g} s: {reason}")
    names = res.vehicles
    cmap = matplotlib.colormaps["tab10" if len(names) <= 10 else "tab20"]
    colour = {v: cmap(i % cmap.N) for i, v in enumerate(names)}
    n = len(names)
    width = {v: 1.0 + 0.6 * (n - 1 - i) if n <= _MAX_ROWS else 1.2 for i, v in enumerate(names)}

    def finite(v: str, s: str) -> bool:
        x = res.vehicle[v].get(s)
        return x is not None and x.size > 0 and bool(np.isfinite(x).any())

    flying = tuple(v for v in names if finite(v, "v"))
    virtual = tuple(v for v in names if v not in flying)
    arrivals = {
        k: float(t)
        for k, t in (res.summary.get("arrival_times") or {}).items()
        if t is not None and k in colour
    }
    transient = float(attrs.get("transient", 0.0) or 0.0)
    step = max(1, math.ceil(len(res.time) / _MAX_POINTS))
    name = str(attrs.get("mission", "") or "flight")
    return _Flight(res, name, "; ".join(notes), colour, width, flying, virtual, transient, arrivals,
                   slice(None, None, step))  # fmt: skip


def _mark_transient(fl: _Flight, axes: Iterable[Any]) -> list[Any]:
    """The transient [0, transient] shaded grey on every axes; its legend handle."""
    if not (0.0 < fl.transient < fl.t[-1]):
        return []
    for ax in axes:
        ax.axvspan(fl.t[0], fl.transient, color="0.5", alpha=0.12, linewidth=0)
    return [Patch(color="0.5", alpha=0.25, label=f"transient (t < {fl.transient:g} s)")]


def _log_floor(ax: Any, decades: float = 8.0) -> None:
    """Keep a log axis to ``decades`` below its top: round-off floors say nothing."""
    bottom, top = ax.get_ylim()
    ax.set_ylim(max(bottom, top * 10.0**-decades), top)


def _vehicle_handles(fl: _Flight, names: Sequence[str], **style: Any) -> list[Line2D]:
    return [Line2D([], [], color=fl.colour[v], label=fl.label(v), **style) for v in names]


def _legend(fig: Figure, handles: Sequence[Any]) -> None:
    """The figure's legend, right of the axes (constrained layout makes room for it)."""
    fig.legend(handles=list(handles), loc="outside right upper", fontsize=8, frameon=False)


def _style(ax: Any) -> None:
    """A light grid; plain tick labels (no '+1' offsets: xi_dot and chi_I sit near 1)."""
    ax.grid(True, linewidth=0.4, alpha=0.5)
    for axis, scale in (("x", ax.get_xscale()), ("y", ax.get_yscale())):
        if scale == "linear":
            ax.ticklabel_format(axis=axis, useOffset=False)


def _new(height: float, width: float = _WIDTH) -> Figure:
    return Figure(figsize=(width, height), layout="constrained")


# --- 1. trajectories -------------------------------------------------------------------------


def _enu(p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """East, North, altitude of NED positions (..., 3)."""
    return p[..., 1], p[..., 0], -p[..., 2]


def _equal_scale(ax: Any, points: np.ndarray) -> float:
    """Same scale for East and North on a 3D axes, altitude stretched to at least 30 % of the
    horizontal span (as ``fleetcert paths --plot`` does); returns the altitude stretch."""
    e, n, h = _enu(points)
    span = max(float(np.ptp(e)), float(np.ptp(n)), 1.0)
    # nearly straight or level flights: bands of 5 % of the span, not degenerate axes
    de, dn, dh = (max(float(np.ptp(x)), 0.05 * span) for x in (e, n, h))
    stretch = max(1.0, 0.3 * span / dh)
    for setter, x, width in ((ax.set_xlim, e, de), (ax.set_ylim, n, dn), (ax.set_zlim, h, dh)):
        mid = 0.5 * (float(np.min(x)) + float(np.max(x)))
        setter(mid - 0.55 * width, mid + 0.55 * width)
    ax.set_box_aspect((de, dn, dh * stretch), zoom=1.15)
    ax.set_zlabel("altitude [m]" + (f" (scale x{stretch:.3g})" if stretch > 1.0 else ""))
    return stretch


def trajectories_figure(results: SimulationResults) -> Figure | None:
    """Figs. 3.5/4.5/4.11: the vehicles (solid) and their virtual targets (dashed) in 3D and in
    plan view, a few {W} frames (w1 red, w2 green, w3 blue) along the way, start markers."""
    fl = _flight(results)
    if len(fl.t) < 2:
        return None
    tracks = {v: (fl.sig(v, "position"), fl.sig(v, "target")) for v in fl.res.vehicles}
    drawn = [p for pair in tracks.values() for p in pair if p is not None]
    finite = [p[np.isfinite(p).all(axis=-1)] for p in drawn]
    points = np.concatenate(finite) if finite else np.zeros((0, 3))
    if len(points) < 2:
        return None
    fig = _new(6.0, 13.0)
    grid = fig.add_gridspec(1, 2, width_ratios=(1.45, 1.0))
    ax = fig.add_subplot(grid[0], projection="3d")
    top = fig.add_subplot(grid[1])
    stretch = _equal_scale(ax, points)
    e, n, _ = _enu(points)
    scale = 0.05 * max(float(np.ptp(e)), float(np.ptp(n)), 1.0)
    s = fl.every
    for v, (pos, target) in tracks.items():
        c = fl.colour[v]
        if target is not None:
            te, tn, th = _enu(target[s])
            width = 1.5 if v in fl.virtual else 0.9
            ax.plot(te, tn, th, color=c, linestyle="--", linewidth=width)
            top.plot(te, tn, color=c, linestyle="--", linewidth=width)
            ax.scatter(te[:1], tn[:1], th[:1], marker="^", color=c, s=30)
            top.scatter(te[:1], tn[:1], marker="^", color=c, s=30)
        if v in fl.virtual or pos is None:
            continue
        pe, pn, ph = _enu(pos[s])
        ax.plot(pe, pn, ph, color=c, linewidth=1.4)
        top.plot(pe, pn, color=c, linewidth=1.4)
        ax.scatter(pe[:1], pn[:1], ph[:1], marker="o", facecolors="none", edgecolors=c, s=45,
                   linewidths=1.3)  # fmt: skip
        top.scatter(pe[:1], pn[:1], marker="o", facecolors="none", edgecolors=c, s=45,
                    linewidths=1.3)  # fmt: skip
        R = fl.sig(v, "R_W_I")
        if R is None:
            continue
        k = np.linspace(0, len(fl.t) - 1, _TRIADS).round().astype(int)
        k = k[np.isfinite(R[k]).all(axis=(1, 2)) & np.isfinite(pos[k]).all(axis=1)]
        for col, colour in zip(range(3), ("r", "g", "b"), strict=True):
            d = R[k, :, col]
            ax.quiver(pos[k, 1], pos[k, 0], -pos[k, 2], d[:, 1], d[:, 0], -d[:, 2] / stretch,
                      length=scale, color=colour, linewidth=0.9)  # fmt: skip
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(MaxNLocator(5))
    ax.tick_params(labelsize=8)
    ax.set_xlabel("East [m]")
    ax.set_ylabel("North [m]")
    ax.set_title("3D ({W} frames: w1 red, w2 green, w3 blue)", fontsize=10)
    top.set_aspect("equal", adjustable="datalim")
    top.xaxis.set_major_locator(MaxNLocator(6))
    top.set_xlabel("East [m]")
    top.set_ylabel("North [m]")
    top.set_title("plan view", fontsize=10)
    _style(top)
    fig.suptitle(fl.title("trajectories and virtual targets"))
    style = [
        Line2D([], [], color="0.3", label="vehicle"),
        Line2D([], [], color="0.3", linestyle="--", label="virtual target"),
        Line2D([], [], color="0.3", marker="o", mfc="none", linestyle="", label="start"),
        Line2D([], [], color="0.3", marker="^", linestyle="", label="target start"),
    ]
    _legend(fig, _vehicle_handles(fl, fl.res.vehicles) + style)
    return fig


# --- 2. path-following errors ----------------------------------------------------------------


def _tangent_projection(fl: _Flight, v: str) -> np.ndarray | None:
    """w1 . t (Fig. 3.11), t the path tangent at the virtual target (d target / d ell)."""
    target, ell, R = fl.sig(v, "target"), fl.sig(v, "ell"), fl.sig(v, "R_W_I")
    if target is None or ell is None or R is None:
        return None
    dl = np.gradient(ell)
    with np.errstate(invalid="ignore", divide="ignore"):
        tangent = np.gradient(target, axis=0) / dl[:, None]
        tangent /= np.linalg.norm(tangent, axis=-1, keepdims=True)
    tangent[np.abs(dl) < 1e-9] = np.nan
    return np.einsum("ki,ki->k", R[:, :, 0], tangent)


def path_following_figure(results: SimulationResults) -> Figure | None:
    """Figs. 3.6/4.6/4.12 and 3.11: |p_F| and Psi (log scale), the components x_F, y_F, z_F of
    p_F in {F}, and w1 . t per vehicle with an airframe; the transient marked."""
    fl = _flight(results)
    names = [v for v in fl.flying if fl.sig(v, "p_F") is not None]
    if len(fl.t) < 2 or not names:
        return None
    fig = _new(8.5)
    axes = fig.subplots(3, 2, sharex=True)
    u = fl.unit("p_F", "m")
    s, t = fl.every, fl.t[fl.every]
    lowest = 1.0
    for v in names:
        c, w = fl.colour[v], fl.width[v]
        p_F = fl.res.vehicle[v]["p_F"][s]
        axes[0, 0].plot(t, np.linalg.norm(p_F, axis=-1), color=c, linewidth=w)
        psi = fl.sig(v, "Psi")
        if psi is not None:
            axes[0, 1].plot(t, psi[s], color=c, linewidth=w)
        for ax, i in ((axes[1, 0], 0), (axes[1, 1], 1), (axes[2, 0], 2)):
            ax.plot(t, p_F[:, i], color=c, linewidth=w)
        proj = _tangent_projection(fl, v)
        if proj is not None and np.isfinite(proj).any():
            axes[2, 1].plot(t, proj[s], color=c, linewidth=w)
            lowest = min(lowest, float(np.nanmin(proj)))
    for ax in (axes[0, 0], axes[0, 1]):
        log_scale(ax, "y")
        _log_floor(ax)
    worst = fl.res.summary.get("max_p_F_after_transient")
    after = f"; max after the transient {worst:.3g} {u}" if worst is not None else ""
    axes[0, 0].set_title(f"position error |p_F|{after}", fontsize=9)
    axes[0, 0].set_ylabel(f"|p_F| [{u}]")
    axes[0, 1].set_title("attitude error Psi(R~) (2.8)", fontsize=9)
    axes[0, 1].set_ylabel("Psi [-]")
    for ax, comp in ((axes[1, 0], "x_F"), (axes[1, 1], "y_F"), (axes[2, 0], "z_F")):
        ax.set_ylabel(f"{comp} [{u}]")
        ax.axhline(0.0, color="0.6", linewidth=0.6)
        low, high = ax.get_ylim()
        if high - low < 0.02:  # round-off (1e-13 m) is zero: show +-1 cm, not its noise
            mid = 0.5 * (low + high)
            ax.set_ylim(mid - 0.01, mid + 0.01)
    axes[1, 0].set_title("along-track error x_F", fontsize=9)
    axes[1, 1].set_title("cross-track error y_F", fontsize=9)
    axes[2, 0].set_title("cross-track error z_F (down)", fontsize=9)
    axes[2, 1].set_title("projection of w1 onto the path tangent t (Fig. 3.11)", fontsize=9)
    axes[2, 1].set_ylabel("w1 . t [-]")
    gap = max(1.0 - lowest, 1e-3)  # 1 (aligned) stays in view, a little below the top
    axes[2, 1].set_ylim(max(lowest, -1.0) - 0.05 * gap, 1.0 + 0.05 * gap)
    for ax in axes.flat:
        _style(ax)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    extra = _mark_transient(fl, axes.flat)
    fig.suptitle(fl.title("path-following errors"))
    _legend(fig, _vehicle_handles(fl, names) + extra)
    return fig


# --- 3. rate commands ------------------------------------------------------------------------


def _tracking_gap(fl: _Flight, v: str, rate: str) -> float | None:
    """max |x_cmd - x| over t >= transient (the gamma of (2.15) the flight measured)."""
    x, cmd = fl.sig(v, rate), fl.sig(v, f"{rate}_cmd")
    if x is None or cmd is None:
        return None
    gap = np.abs(cmd - x)[(fl.t >= fl.transient) & np.isfinite(cmd - x)]
    return float(gap.max()) if gap.size else None


def rate_commands_figure(results: SimulationResults) -> Figure | None:
    """Figs. 3.6/4.6/4.12: pitch- and yaw-rate commands sent (dashed) against the rates of the
    airframe (solid), with the rate limit; one row per vehicle for small fleets."""
    fl = _flight(results)
    names = [v for v in fl.flying if fl.sig(v, "q") is not None or fl.sig(v, "q_cmd") is not None]
    if len(fl.t) < 2 or not names:
        return None
    rows = [[v] for v in names] if len(names) <= _MAX_ROWS else [names]
    fig = _new(max(4.2, 1.0 + 2.2 * len(rows)))
    axes = np.atleast_2d(fig.subplots(len(rows), 2, sharex=True, squeeze=False))
    limit = float(results.attrs.get("rate_limit", math.nan))
    s, t = fl.every, fl.t[fl.every]
    for row, group in zip(axes, rows, strict=True):
        for ax, rate, axis in ((row[0], "q", "pitch"), (row[1], "r", "yaw")):
            for v in group:
                c = fl.colour[v]
                for signal, dash in ((rate, "-"), (f"{rate}_cmd", "--")):
                    x = fl.sig(v, signal)
                    if x is not None:
                        ax.plot(t, x[s], color=c, linestyle=dash, linewidth=1.0)
            if math.isfinite(limit):
                for sign in (1.0, -1.0):
                    ax.axhline(sign * limit, color="k", linestyle=":", linewidth=0.9)
            ax.set_ylabel(f"{rate} [{fl.unit(rate, 'rad/s')}]")
            _style(ax)
            if len(group) == 1:
                gap = _tracking_gap(fl, group[0], rate)
                after = (
                    ""
                    if gap is None
                    else f"; max |{rate}_cmd - {rate}| after the transient {gap:.3g}"
                )
                ax.set_title(f"{group[0]}: {axis} rate{after}", fontsize=9)
            else:
                ax.set_title(f"{axis} rate", fontsize=9)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    extra = _mark_transient(fl, axes.flat)
    style = [
        Line2D([], [], color="0.3", label="rate (airframe)"),
        Line2D([], [], color="0.3", linestyle="--", label="command sent"),
    ]
    if math.isfinite(limit):
        style.append(Line2D([], [], color="k", linestyle=":", label=f"rate limit +-{limit:g}"))
    fig.suptitle(fl.title("rate commands and rates"))
    _legend(fig, _vehicle_handles(fl, names) + style + extra)
    return fig


# --- 4. progression and speeds ---------------------------------------------------------------


def speeds_figure(results: SimulationResults) -> Figure | None:
    """Figs. 3.6/4.7b/4.13b: the rate of progression ell_dot (3.1) of every virtual target, and
    the speed v (solid), the speed command sent v_cmd (dashed) and the desired speed v_d(xi)
    (dotted) of every vehicle."""
    fl = _flight(results)
    names = [v for v in fl.res.vehicles if fl.sig(v, "ell_dot") is not None]
    if len(fl.t) < 2 or not names:
        return None
    fig = _new(6.5)
    axes = fig.subplots(2, 1, sharex=True)
    s, t = fl.every, fl.t[fl.every]
    for v in names:
        c = fl.colour[v]
        axes[0].plot(t, fl.res.vehicle[v]["ell_dot"][s], color=c, linewidth=fl.width[v])
        for signal, dash in (("v", "-"), ("v_cmd", "--"), ("v_d", ":")):
            x = fl.sig(v, signal)
            if x is not None:
                axes[1].plot(t, x[s], color=c, linestyle=dash, linewidth=1.0)
    axes[0].set_ylabel(f"ell_dot [{fl.unit('ell_dot', 'm/s')}]")
    axes[0].set_title("rate of progression of the virtual targets (3.1)", fontsize=9)
    axes[1].set_ylabel(f"speed [{fl.unit('v', 'm/s')}]")
    speeds = fl.res.summary.get("speed_range")
    span = f"; flown {speeds[0]:.4g} - {speeds[1]:.4g} m/s" if speeds and None not in speeds else ""
    axes[1].set_title(f"speeds{span}", fontsize=9)
    axes[1].set_xlabel("t [s]")
    for ax in axes:
        _style(ax)
    extra = _mark_transient(fl, axes)
    style = [
        Line2D([], [], color="0.3", label="v"),
        Line2D([], [], color="0.3", linestyle="--", label="v_cmd (sent)"),
        Line2D([], [], color="0.3", linestyle=":", label="v_d(xi)"),
    ]
    fig.suptitle(fl.title("rate of progression and speeds"))
    _legend(fig, _vehicle_handles(fl, names) + style + extra)
    return fig


# --- 5. coordination -------------------------------------------------------------------------


def coordination_figure(results: SimulationResults) -> Figure | None:
    """Figs. 4.7/4.13: coordination errors xi_i - xi_j of every pair, the rates xi_dot (desired
    1 s/s) and the integral states chi_I of the followers (4.4); arrival times marked. ``None``
    for fewer than two coordinated vehicles."""
    fl = _flight(results)
    names = [v for v in fl.res.vehicles if fl.sig(v, "xi") is not None]
    if len(fl.t) < 2 or len(names) < 2:
        return None
    fig = _new(8.5)
    axes = fig.subplots(3, 1, sharex=True)
    s, t = fl.every, fl.t[fl.every]
    xi = {v: fl.res.vehicle[v]["xi"] for v in names}
    pairs = {f"{a} - {b}": (xi[a] - xi[b])[s] for a, b in combinations(names, 2)}
    if len(pairs) <= _MAX_PAIRS:
        # tab10 from 4 on: at most 4 vehicles make 6 pairs, and they are drawn in tab10 0-3
        cmap = matplotlib.colormaps["tab10"]
        for k, (label, y) in enumerate(pairs.items()):
            axes[0].plot(t, y, color=cmap(4 + k), label=label)
    else:
        stack = np.vstack(list(pairs.values()))
        for y in stack:
            axes[0].plot(t, y, color="0.75", linewidth=0.6)
        worst = np.nanmax(np.abs(stack), axis=0)
        axes[0].plot(t, worst, color="k", label=f"max |xi_i - xi_j| over {len(pairs)} pairs")
        axes[0].plot(t, -worst, color="k")
        axes[0].plot([], [], color="0.75", label="each pair")
    axes[0].axhline(0.0, color="0.6", linewidth=0.6)
    axes[0].legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    summary = fl.res.summary
    spread, final = summary.get("arrival_spread"), summary.get("final_coordination_error")
    end = "" if spread is None else f"; arrival spread {spread:.3g} s"
    end += "" if final is None else f"; final max |xi_i - xi_j| {final:.3g} s"
    axes[0].set_title(f"coordination errors{end}", fontsize=9)
    axes[0].set_ylabel(f"xi_i - xi_j [{fl.unit('xi', 's')}]")
    for v in names:
        x = fl.sig(v, "xi_dot")
        if x is not None:
            axes[1].plot(t, x[s], color=fl.colour[v], linewidth=fl.width[v])
    axes[1].axhline(1.0, color="k", linestyle=":", linewidth=0.9)
    axes[1].set_title("rate of the coordination states (desired 1 s/s, dotted)", fontsize=9)
    axes[1].set_ylabel("xi_dot [s/s]")
    followers = []
    for v in names:
        chi = fl.sig(v, "chi_I")
        if chi is not None and np.nanmax(chi) - np.nanmin(chi) > 0.0:  # leaders stay at 1
            followers.append(v)
            axes[2].plot(t, chi[s], color=fl.colour[v], linewidth=fl.width[v])
    if not followers:
        axes[2].text(0.5, 0.5, "no follower integral states", transform=axes[2].transAxes,
                     ha="center", va="center", color="0.4")  # fmt: skip
    axes[2].set_title("integral states of the followers (4.4)", fontsize=9)
    axes[2].set_ylabel(f"chi_I [{fl.unit('chi_I')}]")
    axes[2].set_xlabel("t [s]")
    for v, ta in fl.arrivals.items():
        for ax in axes:
            ax.axvline(ta, color=fl.colour[v], linestyle="-.", linewidth=0.9)
    for ax in axes:
        _style(ax)
    extra = _mark_transient(fl, axes)
    arrive = {v: f" (arrival {t:.2f} s)" for v, t in fl.arrivals.items()}
    handles = [
        Line2D([], [], color=fl.colour[v], label=fl.label(v) + arrive.get(v, "")) for v in names
    ]
    if fl.arrivals:
        handles.append(Line2D([], [], color="0.3", linestyle="-.", label="arrival"))
    fig.suptitle(fl.title("coordination"))
    _legend(fig, handles + extra)
    return fig


# --- 6. network ------------------------------------------------------------------------------


def network_figure(results: SimulationResults) -> Figure | None:
    """Figs. 4.8/4.14: index of the active graph of the flown schedule (step plot) and the QoS
    estimate mu_hat(t) (4.29). ``None`` for a single vehicle or without a graph record."""
    fl = _flight(results)
    graph = fl.res.fleet.get("graph")
    if len(fl.t) < 2 or len(fl.res.vehicles) < 2 or graph is None or graph.size == 0:
        return None
    fig = _new(5.5)
    axes = fig.subplots(2, 1, sharex=True)
    switch = np.flatnonzero(np.diff(graph)) + 1
    keep = np.unique(np.concatenate([[0], switch - 1, switch, [len(graph) - 1]]))
    axes[0].plot(fl.t[keep], graph[keep], drawstyle="steps-post", color="tab:blue", linewidth=0.9)
    used = np.unique(graph)
    if len(used) <= 12:
        axes[0].set_yticks(used)
    else:
        axes[0].yaxis.set_major_locator(MaxNLocator(integer=True))
    axes[0].set_ylim(float(used.min()) - 0.5, float(used.max()) + 0.5)
    axes[0].set_ylabel("active graph [index]")
    axes[0].set_title(f"active graph of the flown schedule ({len(switch)} switches)", fontsize=9)
    mu = fl.res.fleet.get("mu_hat")
    if mu is not None and np.isfinite(mu).any():
        axes[1].plot(fl.t[fl.every], mu[fl.every], color="tab:green")
        axes[1].set_ylim(0.0, 1.1 * max(float(np.nanmax(mu)), 1e-3))
    else:
        axes[1].text(0.5, 0.5, "mu_hat not recorded", transform=axes[1].transAxes,
                     ha="center", va="center", color="0.4")  # fmt: skip
    axes[1].set_title("QoS estimate (4.29) over the trailing window T (none before T)", fontsize=9)
    axes[1].set_ylabel(f"mu_hat [{fl.unit('mu_hat')}]")
    axes[1].set_xlabel("t [s]")
    for ax in axes:
        _style(ax)
    fig.suptitle(fl.title("network"))
    return fig


#: file stem -> figure function, in the order they are written
FIGURES: dict[str, Callable[[SimulationResults], Figure | None]] = {
    "trajectories": trajectories_figure,
    "path_following": path_following_figure,
    "rate_commands": rate_commands_figure,
    "speeds": speeds_figure,
    "coordination": coordination_figure,
    "network": network_figure,
}


def write_flight_figures(results_path: str | Path, out_dir: str | Path) -> list[Path]:
    """Read a results file and write its figures ``<name>.png`` (see ``FIGURES``) to
    ``out_dir``; figures without content are skipped. Returns the files written."""
    results = read_results(results_path)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = []
    for name, draw in FIGURES.items():
        fig = draw(results)
        if fig is None:
            continue
        path = out / f"{name}.png"
        fig.savefig(path, dpi=DPI)
        files.append(path)
    return files

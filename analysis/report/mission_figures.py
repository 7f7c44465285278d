"""Figures of a mission's paths and timing, like Figs. 3.4, 4.3, 4.4 and 4.9-4.10.

Framed 3D paths with a few parallel-transport frames {F} (t red, n1 green, n2 blue), the normal
development k1, k2 and the flight-path angle against ell, desired speed profiles v_d(t_d),
coordination maps eta(ell'), and path separations in space and in time. Each figure is one
function returning a :class:`matplotlib.figure.Figure` (object-oriented API, no pyplot state);
the report writes them as SVG, ``write_mission_figures`` as PNG for ``--plot``.
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import combinations
from pathlib import Path as FilePath
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator
from scipy.spatial import cKDTree

from analysis import timing
from analysis.mission_feasibility import mission_chains
from analysis.missions import Mission
from analysis.paths import Path

_SAMPLES = 600


def _enu(p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """East, North, altitude of NED positions (..., 3)."""
    return p[..., 1], p[..., 0], -p[..., 2]


def plot_framed_paths(
    ax: Any, paths: Sequence[Path], frames: int = 8, approach: Path | None = None
) -> None:
    """Framed 3D paths: each path, its start (circle) and ``frames`` {F} frames along it."""
    span = max(p.length for p in paths)
    scale = 0.04 * span
    shown = [*paths, *([approach] if approach is not None else [])]
    # shrink the vertical part of each arrow by the altitude stretch so frames look orthogonal
    squash = 1.0 / _vertical_stretch(shown)
    for p in paths:
        ell = np.linspace(0.0, p.length, _SAMPLES)
        e, n, h = _enu(p.position(ell))
        (line,) = ax.plot(e, n, h, label=p.name or "path")
        ax.scatter([e[0]], [n[0]], [h[0]], marker="o", facecolors="none",
                   edgecolors=line.get_color(), s=40)  # fmt: skip
        ef = np.linspace(0.0, p.length, frames)
        pos, R = p.position(ef), p.frame(ef)
        for col, colour in zip(range(3), ("r", "g", "b"), strict=True):
            d = R[:, :, col]
            ax.quiver(pos[:, 1], pos[:, 0], -pos[:, 2], d[:, 1], d[:, 0], -d[:, 2] * squash,
                      length=scale, color=colour, linewidth=0.8)  # fmt: skip
    if approach is not None:
        ell = np.linspace(0.0, approach.length, _SAMPLES)
        e, n, h = _enu(approach.position(ell))
        ax.plot(e, n, h, "k--", label="approach path")
        ax.scatter([e[0]], [n[0]], [h[0]], marker="^", color="k", s=40)
    _equal_horizontal_scale(ax, shown)
    ax.set_xlabel("East [m]")
    ax.set_ylabel("North [m]")
    for axis in (ax.xaxis, ax.yaxis):  # a narrow span must not crowd its tick labels
        axis.set_major_locator(MaxNLocator(5))
    _legend(ax, len(paths), loc="upper left")


def _enu_samples(paths: Sequence[Any]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    pts = np.concatenate([p.position(np.linspace(0.0, p.length, _SAMPLES)) for p in paths])
    return _enu(pts)


def _spans(paths: Sequence[Any]) -> tuple[float, float, float]:
    e, n, h = _enu_samples(paths)
    de, dn = float(np.ptp(e)) or 1.0, float(np.ptp(n)) or 1.0
    # level paths: show an altitude band of 5 % of the span rather than a degenerate axis
    return de, dn, max(float(np.ptp(h)), 0.05 * max(de, dn))


def _vertical_stretch(paths: Sequence[Any]) -> float:
    """Factor by which altitude is magnified against East/North in the 3D figure (>= 1)."""
    de, dn, dh = _spans(paths)
    return max(1.0, 0.3 * max(de, dn) / dh)


def _equal_horizontal_scale(ax: Any, paths: Sequence[Any]) -> None:
    """Same scale for East and North; altitude stretched to at least 30 % of the span."""
    de, dn, dh = _spans(paths)
    stretch = _vertical_stretch(paths)
    e, n, h = _enu_samples(paths)
    for setter, x, span in ((ax.set_xlim, e, de), (ax.set_ylim, n, dn), (ax.set_zlim, h, dh)):
        mid = 0.5 * (float(np.min(x)) + float(np.max(x)))
        setter(mid - 0.5 * span, mid + 0.5 * span)
    ax.set_box_aspect((de, dn, dh * stretch))
    ax.set_zlabel("altitude [m]" + (f" (scale x{stretch:.3g})" if stretch > 1.0 else ""))


#: above this many curves, pairs are drawn as a grey band with their minimum highlighted
_MAX_LABELLED = 6


def _legend(ax: Any, count: int, **kwargs: Any) -> None:
    """A legend that stays inside the axes for fleets of any size."""
    ax.legend(fontsize=7 if count > _MAX_LABELLED else 8, ncol=1 + count // 8, **kwargs)


def _plot_pairs(ax: Any, x: np.ndarray, curves: dict[str, np.ndarray]) -> None:
    """One curve per pair; many pairs become grey lines plus their pointwise minimum."""
    if len(curves) <= _MAX_LABELLED:
        for label, y in curves.items():
            ax.plot(x, y, label=label)
        return
    for y in curves.values():
        ax.plot(x, y, color="0.75", linewidth=0.6)
    stack = np.vstack(list(curves.values()))
    worst = list(curves)[int(np.argmin(stack.min(axis=1)))]
    ax.plot(x, stack.min(axis=0), color="tab:red", label=f"minimum over {len(curves)} pairs")
    ax.plot([], [], color="0.75", label=f"each pair (closest: {worst})")


def paths_3d_figure(mission: Mission) -> Figure:
    """Framed 3D paths ({F}: t red, n1 green, n2 blue) and the approach path."""
    fig = Figure(figsize=(8, 6.5), layout="tight")
    ax = fig.add_subplot(projection="3d")
    plot_framed_paths(ax, list(mission.paths), approach=mission.approach_path)
    ax.set_title(f"{mission.info.name}: framed 3D paths ({{F}}: t red, n1 green, n2 blue)")
    return fig


def normal_development_figure(mission: Mission) -> Figure:
    """k1 and k2 of each path against ell (Sec. 2.2.2)."""
    paths = list(mission.paths)
    fig = Figure(figsize=(8, 6), layout="tight")
    axes = fig.subplots(2, 1, sharex=True)
    for p in paths:
        ell = np.linspace(0.0, p.length, _SAMPLES)
        k1, k2 = p.k1k2(ell)
        axes[0].plot(ell, k1, label=p.name)
        axes[1].plot(ell, k2, label=p.name)
    axes[0].set_ylabel("k1 [1/m]")
    axes[1].set_ylabel("k2 [1/m]")
    axes[1].set_xlabel("ell [m]")
    _legend(axes[0], len(paths))
    axes[0].set_title("normal development of the paths (Sec. 2.2.2)")
    return fig


def flight_path_angle_figure(mission: Mission) -> Figure:
    """The flight-path angle gamma of each path against ell (at least 2 deg of axis, so that a
    constant angle is a line, not rounding noise)."""
    paths = list(mission.paths)
    fig = Figure(figsize=(8, 3.5), layout="tight")
    ax = fig.subplots()
    lo, hi = np.inf, -np.inf
    for p in paths:
        ell = np.linspace(0.0, p.length, _SAMPLES)
        gamma = np.degrees(p.flight_path_angle(ell))
        lo, hi = min(lo, float(gamma.min())), max(hi, float(gamma.max()))
        ax.plot(ell, gamma, label=p.name)
    if hi - lo < 2.0:
        mid = 0.5 * (lo + hi)
        ax.set_ylim(mid - 1.0, mid + 1.0)
    ax.set_xlabel("ell [m]")
    ax.set_ylabel("gamma [deg]")
    ax.set_title("flight-path angle")
    _legend(ax, len(paths))
    return fig


def speed_and_coordination_figure(mission: Mission) -> Figure:
    """Desired speed profiles v_d(t_d) and coordination maps eta (2.13)."""
    paths, profiles, names = list(mission.paths), list(mission.profiles), list(mission.names)
    fig = Figure(figsize=(10, 4), layout="tight")
    axes = fig.subplots(1, 2)
    for name, p, q in zip(names, paths, profiles, strict=True):
        t = np.linspace(0.0, q.t_final, _SAMPLES)
        axes[0].plot(t, q.speed(t), label=name)
        x = np.linspace(0.0, 1.0, _SAMPLES)
        axes[1].plot(x, timing.coordination_map(q, p.length, x), label=name)
    axes[0].set_xlabel("t_d [s]")
    axes[0].set_ylabel("v_d [m/s]")
    axes[0].set_title("desired speed profiles")
    axes[1].set_xlabel("ell'_d [-]")
    axes[1].set_ylabel("eta [s]")
    axes[1].set_title("coordination maps (2.13)")
    _legend(axes[0], len(paths))
    return fig


def separations_figure(mission: Mission) -> Figure | None:
    """Pairwise separation of the paths in space and of the desired positions in time, against
    the clearance E of (2.4)/(2.5); None for fewer than two vehicles with an airframe."""
    paths, names = list(mission.paths), list(mission.names)
    real = [v.index for v in mission.vehicles if not v.virtual]
    if len(real) < 2:
        return None
    chains, full = mission_chains(mission)
    fig = Figure(figsize=(10, 4), layout="tight")
    axes = fig.subplots(1, 2)
    ell = np.linspace(0.0, 1.0, 2 * _SAMPLES)
    in_space: dict[str, np.ndarray] = {}
    in_time: dict[str, np.ndarray] = {}
    t_end = min(full[i].t_final for i in real)
    t = np.linspace(0.0, t_end, 2 * _SAMPLES)
    for i, j in combinations(real, 2):
        a, b = paths[i], paths[j]
        tree = cKDTree(b.position(np.linspace(0.0, b.length, 4 * _SAMPLES)))
        in_space[f"{names[i]}-{names[j]}"] = tree.query(a.position(ell * a.length))[0]
        pi = timing.desired_position(chains[i], full[i], t)
        pj = timing.desired_position(chains[j], full[j], t)
        in_time[f"{names[i]}-{names[j]}"] = np.linalg.norm(pi - pj, axis=-1)
    _plot_pairs(axes[0], ell, in_space)
    _plot_pairs(axes[1], t, in_time)
    if mission.design is not None:
        for ax in axes:
            ax.axhline(mission.design.E, color="k", linestyle=":", label="clearance E")
    axes[0].set_xlabel("ell / ell_f on the first path of each pair [-]")
    axes[0].set_ylabel("distance to the other path [m]")
    axes[0].set_title("path separation in space")
    axes[1].set_xlabel("t_d [s]")
    axes[1].set_ylabel("distance at equal t_d [m]")
    axes[1].set_title("separation in time (desired positions)")
    _legend(axes[0], min(len(in_space), _MAX_LABELLED))
    return fig


#: file stem -> figure function, in the order of ``fleetcert paths --plot``
FIGURES = {
    "paths_3d": paths_3d_figure,
    "normal_development": normal_development_figure,
    "flight_path_angle": flight_path_angle_figure,
    "speed_and_coordination": speed_and_coordination_figure,
    "separations": separations_figure,
}


def write_mission_figures(mission: Mission, outdir: str | FilePath) -> list[FilePath]:
    """Write the figures of ``FIGURES`` of a built mission to ``outdir`` as PNG (``fleetcert
    paths --plot``, ``fleetcert plan --plot``); return the files."""
    out = FilePath(outdir)
    out.mkdir(parents=True, exist_ok=True)
    files: list[FilePath] = []
    for name, draw in FIGURES.items():
        fig = draw(mission)
        if fig is None:
            continue
        f = out / f"{name}.png"
        fig.savefig(f, dpi=110)
        files.append(f)
    return files

"""The dispersion section of the report: distributions over the dispersed configurations.

Each metric is read from the configurations' flight summaries (``FlightSummary.per_config``):
the arrival spread, the minimum separation against E, the largest |p_F| after the transient
against c c1 of Omega_pf, the measured gamma_omega and gamma_v over all t against the admissible
ones, and the time for |zeta| to enter its band. The worst configuration of each is named with
its index and drawn offsets, so that `fleetcert simulate MISSION --configs N --seed S` re-flies
it (configuration k of that draw).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from analysis.report.flight_evidence import DispersedFlights, Envelopes
from analysis.report.formatting import format_number


@dataclass(frozen=True)
class Metric:
    """One distribution: its values per configuration, the bound it is read against (and on
    which side the worst lies), label and unit."""

    key: str
    label: str
    unit: str
    values: np.ndarray
    bound: float | None
    bound_label: str
    worst_is_max: bool = True


def _value(x: Any) -> float:
    return math.nan if x is None else float(x)


def metrics(d: DispersedFlights, env: Envelopes, E: float | None) -> list[Metric]:
    """The metrics of the section, for the configurations ``d`` (multi-vehicle ones only where
    they mean something)."""
    per = d.per_config
    out = [
        Metric("arrival_spread", "arrival spread", "s",
               np.array([_value(r["arrival_spread"]) for r in per]), None, ""),
        Metric("max_p_F", "max |p_F| after the transient", "m",
               np.array([_value(r["max_p_F_after_transient"]) for r in per]),
               env.domain_p_F, "c c1 of Omega_pf"),
        Metric("gamma_omega", "gamma_omega over all t", "rad/s",
               np.array([math.hypot(_value(r["gamma_q"]["all_t"]), _value(r["gamma_r"]["all_t"]))
                         for r in per]), env.gamma_omega, "admissible (3.8)"),
    ]  # fmt: skip
    if len(d.names) > 1:
        out += [
            Metric("min_separation", "minimum separation", "m",
                   np.array([_value(r["min_separation"]) for r in per]), E, "E (2.4)",
                   worst_is_max=False),
            Metric("gamma_v", "gamma_v over all t", "m/s",
                   np.array([_value(r["gamma_v"]["all_t"]) for r in per]), env.gamma_v,
                   "admissible (4.23)"),
            Metric("zeta_band", "time for |zeta| to enter its 0.1 band", "s",
                   np.array([_value(r["zeta_convergence_time"]) for r in per]), None, ""),
        ]  # fmt: skip
    return out


def worst(m: Metric) -> int | None:
    """Index of the worst finite configuration of a metric, or None."""
    finite = np.isfinite(m.values)
    if not finite.any():
        return None
    masked = np.where(finite, m.values, -np.inf if m.worst_is_max else np.inf)
    return int(np.argmax(masked) if m.worst_is_max else np.argmin(masked))


def offsets_text(d: DispersedFlights, k: int) -> str:
    """The drawn offsets of configuration k: horizontal position and heading per vehicle."""
    pos, hdg = d.offsets["position"][k], d.offsets["heading"][k]
    parts = [
        f"{name} {np.hypot(*pos[i, :2]):.3g} m, {math.degrees(hdg[i]):+.2g} deg"
        for i, name in enumerate(d.names)
    ]
    return "; ".join(parts)


def worst_table(d: DispersedFlights, ms: list[Metric]) -> dict[str, Any]:
    """Per metric: the worst value, its configuration and offsets, beside the bound."""
    rows = []
    for m in ms:
        k = worst(m)
        if k is None:
            continue
        bound = "" if m.bound is None else f"{format_number(m.bound)} ({m.bound_label})"
        rows.append([f"{m.label} [{m.unit}]", format_number(float(m.values[k])), bound, str(k),
                     offsets_text(d, k)])  # fmt: skip
    return {
        "header": [
            "metric",
            "worst",
            "bound",
            "configuration",
            "drawn offsets (position, heading)",
        ],
        "rows": rows,
    }


def distributions_figure(ms: list[Metric]) -> Figure:
    """Histograms of the metrics with their bounds (vertical lines), three to a row."""
    cols = 3
    rows = math.ceil(len(ms) / cols)
    fig = Figure(figsize=(11.0, 3.0 * rows), layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    for ax, m in zip(axes, ms, strict=False):
        v = m.values[np.isfinite(m.values)]
        if v.size:
            ax.hist(v, bins=min(40, max(5, v.size // 6)), color="#4c72b0", alpha=0.85)
        if m.bound is not None and math.isfinite(m.bound):
            ax.axvline(m.bound, color="#c62828", linewidth=1.2, label=m.bound_label)
            ax.legend(fontsize=7, loc="upper right")
        ax.set_title(m.label, fontsize=9)
        ax.set_xlabel(m.unit, fontsize=8)
        ax.set_ylabel("configurations", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(True, linewidth=0.4, alpha=0.5)
    for ax in axes[len(ms) :]:
        ax.set_visible(False)
    return fig


def envelope_figure(
    time: np.ndarray,
    V: dict[str, np.ndarray],
    level: float,
    envelope: dict[str, np.ndarray],
    zeta: np.ndarray | None,
    zeta_bound: float | None,
    title: str,
) -> Figure:
    """The flown V_pf(t) of each vehicle against the domain level c^2 and its certified
    envelope (sharp Lemma 2), and |zeta(t)| against its bound (4.28) when coordinated."""
    panels = 2 if zeta is not None else 1
    fig = Figure(figsize=(11.0, 3.2), layout="constrained")
    axes = fig.subplots(1, panels, squeeze=False).ravel()
    ax = axes[0]
    for name, v in V.items():
        line = ax.plot(time, v, linewidth=1.0, label=f"V_pf {name}")[0]
        ax.plot(time, envelope[name], linestyle="--", linewidth=0.8, color=line.get_color())
    ax.axhline(level, color="#c62828", linewidth=1.0, label="c^2 (Omega_pf)")
    ax.set_yscale("log")
    ax.set_xlabel("t [s]", fontsize=8)
    ax.set_title("V_pf(t) (solid) under its certified envelope (dashed)", fontsize=9)
    ax.legend(fontsize=7)
    if zeta is not None:
        ax = axes[1]
        ax.plot(time, zeta, linewidth=1.0, label="|zeta(t)|")
        if zeta_bound is not None and math.isfinite(zeta_bound):
            ax.axhline(zeta_bound, color="#c62828", linewidth=1.0,
                       label="kappa_zeta1 n^(1/2) gamma_v (4.28)")  # fmt: skip
        ax.set_xlabel("t [s]", fontsize=8)
        ax.set_title("coordination error |zeta(t)| (4.6)", fontsize=9)
        ax.legend(fontsize=7)
    for a in axes:
        a.tick_params(labelsize=7)
        a.grid(True, linewidth=0.4, alpha=0.5)
    fig.suptitle(title, fontsize=9)
    return fig

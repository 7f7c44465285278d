"""Network figures of a mission: the schedule flown, the QoS estimate mu_hat(t) of (4.29)
against the exact mu of (2.14), and the window scan of Remark 10.

The schedule is ``network.flown_schedule`` with the leaders first, as the certificate takes it;
mu is the certificate's (``network.pe_mu``), mu_hat is ``network.qos_estimate``, the scan is
``coordination_certificate.window_scan``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from matplotlib.figure import Figure

from analysis.certify.coordination_certificate import PE_TOL, leaders_first, window_scan
from analysis.missions import Mission
from analysis.network import (
    WindowScan,
    algebraic_connectivity,
    flown_schedule,
    pe_mu_argmin,
    qos_estimate,
)
from analysis.report.formatting import format_number


@dataclass(frozen=True)
class NetworkView:
    """The schedule as the certificate reads it, and what the figures show of it."""

    L: np.ndarray  # (m, n, n), leaders first
    dt: np.ndarray
    periodic: bool
    T: float
    mu: float
    t_worst: float
    scan: WindowScan
    horizon: float


def network_view(mission: Mission) -> NetworkView | None:
    """None without [network] or with one vehicle."""
    if mission.network is None or mission.n < 2:
        return None
    sched = flown_schedule(mission)
    L = leaders_first(mission, np.asarray(sched.L))
    dt, periodic, T = np.asarray(sched.dt), sched.periodic, mission.network.T
    mu, t_worst = pe_mu_argmin(L, dt, T, periodic=periodic)
    scan = window_scan(L, dt, periodic, T, len(mission.leaders), mission.gains.rho_k)
    t_sim = mission.simulation.t_final if mission.simulation is not None else 0.0
    horizon = max(t_sim, 3.0 * T) if periodic else float(np.sum(dt))
    return NetworkView(L, dt, periodic, T, float(mu), float(t_worst), scan, horizon)


def _graph_ids(L: np.ndarray) -> np.ndarray:
    """Index of each Laplacian among the distinct graphs, in order of first appearance."""
    ids: list[int] = []
    seen: list[np.ndarray] = []
    for M in L:
        for k, S in enumerate(seen):
            if np.array_equal(M, S):
                ids.append(k)
                break
        else:
            seen.append(M)
            ids.append(len(seen) - 1)
    return np.asarray(ids)


def schedule_figure(view: NetworkView) -> Figure:
    """The graph active over time and its algebraic connectivity lambda_2."""
    ids = _graph_ids(view.L)
    lam2 = np.asarray(algebraic_connectivity(view.L), dtype=float)
    s = np.concatenate([[0.0], np.cumsum(view.dt)])
    # a periodic schedule: a few periods (at least two windows T) show it; the rest repeats
    shown = min(view.horizon, max(4.0 * s[-1], 2.0 * view.T)) if view.periodic else s[-1]
    reps = int(np.ceil(shown / s[-1])) if view.periodic else 1
    starts = np.concatenate([s[:-1] + r * s[-1] for r in range(reps)])
    k = np.tile(ids, reps)
    l2 = np.tile(lam2, reps)
    fig = Figure(figsize=(8, 3.8), layout="constrained")
    axes = fig.subplots(2, 1, sharex=True)
    t_edges = np.append(starts, starts[-1] + np.tile(view.dt, reps)[-1])
    axes[0].stairs(k, t_edges, baseline=None, color="tab:blue")
    axes[0].set_ylabel("distinct graph")
    axes[0].set_yticks(range(int(ids.max()) + 1))
    axes[1].stairs(l2, t_edges, baseline=None, color="tab:purple")
    axes[1].set_ylabel("lambda_2(L) [-]")
    axes[1].set_xlabel("t [s]")
    axes[1].set_xlim(0.0, min(shown, t_edges[-1]))
    top = max(1.0, 1.1 * float(lam2.max()))
    axes[1].set_ylim(-0.05 * top, top)  # lambda_2 = 0 stays visible above the axis
    what = f"periodic, period {s[-1]:.4g} s" if view.periodic else "as flown"
    axes[0].set_title(f"communication schedule ({what}); lambda_2 = 0: disconnected graph")
    return fig


def qos_figure(view: NetworkView) -> Figure:
    """mu_hat(t) of (4.29) over the trailing window T, with the exact mu of (2.14)."""
    t = np.linspace(view.T, view.horizon, 800)
    if not view.periodic:
        t = t[t <= float(np.sum(view.dt))]
    mu_hat = qos_estimate(view.L, view.dt, view.T, t, periodic=view.periodic)
    fig = Figure(figsize=(8, 3.2), layout="constrained")
    ax = fig.subplots()
    ax.plot(t, mu_hat, label="mu_hat(t) (4.29), window [t - T, t]")
    ax.axhline(
        view.mu,
        color="tab:red",
        linestyle="--",
        label=f"exact mu = {format_number(view.mu)} (2.14), worst window start "
        f"t = {view.t_worst:.4g} s",
    )
    ax.set_xlabel("t [s]")
    ax.set_ylabel("PE level [-]")
    ax.set_title(f"QoS estimate against the exact PE level, T = {view.T:g} s")
    fig.legend(fontsize=8, loc="outside lower center", ncols=2)
    ax.set_ylim(bottom=min(0.0, float(np.min(mu_hat))))
    return fig


def window_scan_figure(view: NetworkView) -> Figure:
    """Remark 10: mu(T') and the rate mu/(4T') it guarantees, with T and the best T'."""
    sc = view.scan
    fig = Figure(figsize=(8, 3.4), layout="constrained")
    ax = fig.subplots()
    mu = np.where(sc.mu > PE_TOL, sc.mu, 0.0)  # the certificate's rule: mu <= PE_TOL is 0
    ax.plot(sc.T, mu, "o-", markersize=3, label="mu(T') (2.14)")
    ax.set_xlabel("window T' [s]")
    ax.set_ylabel("mu [-]")
    ax2 = ax.twinx()
    ax2.plot(
        sc.T, mu / (4.0 * sc.T), "s-", markersize=3, color="tab:orange", label="mu/(4T') [1/s]"
    )
    ax2.set_ylabel("mu/(4T') [1/s]", color="tab:orange")
    ax.axvline(view.T, color="k", linestyle=":", label=f"mission T = {view.T:g} s")
    ax.axvline(
        sc.T_best,
        color="tab:green",
        linestyle="--",
        label=f"best T' = {sc.T_best:.4g} s: mu/(4T') = {format_number(sc.rate_best)}",
    )
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    fig.legend(h1 + h2, l1 + l2, fontsize=8, loc="outside lower center", ncols=2)
    ax.set_title(f"Remark 10 window scan (mu <= {PE_TOL:g} counts as 0)")
    return fig


def schedule_table(mission: Mission) -> dict[str, list]:
    """The topologies of [network] with their links, by vehicle name (none without one)."""
    names = mission.names
    topologies = mission.network.topologies if mission.network is not None else []
    rows = []
    for k, edges in enumerate(topologies):
        rows.append([str(k), ", ".join(f"{names[i]}-{names[j]}" for i, j in edges) or "none"])
    return {"header": ["topology", "links"], "rows": rows}

"""Design-margin charts: where each design choice sits inside its admissible region.

Each chart is one function of the mission and its certificate returning a matplotlib Figure (or
None when the mission has nothing to show there). Every number is computed by the certify
module function that the certificate itself uses: (3.4) by
``path_following.path_following_design_margin``, (4.9) by ``coordination.coordination_rate``,
(4.17) by ``coordination.prescribed_k_I``, (5.5)/(5.12) by ``quantization.quantizer_bounds``;
marked values are the certificate's quantities.
"""

from __future__ import annotations

import math

import numpy as np
from matplotlib.colors import TwoSlopeNorm
from matplotlib.figure import Figure

from analysis.certify import coordination as cd
from analysis.certify import path_following as pf
from analysis.certify.certificate import Certificate
from analysis.certify.coordination_certificate import flying
from analysis.certify.quantization import quantizer_bounds
from analysis.missions import Mission
from analysis.report.axes import log_scale
from analysis.report.formatting import format_number

_GRID = 60


def _finite(q: dict[str, float], key: str) -> float | None:
    x = q.get(key)
    return float(x) if x is not None and math.isfinite(x) else None


def design_constraint_chart(mission: Mission, cert: Certificate) -> Figure | None:
    """log10 of k_R k~_ell over the right side of (3.4) on a k_ell x k_R grid (worst vehicle),
    with the boundary (3.4) and the mission's gains."""
    g, design = mission.gains, mission.design
    if design is None:
        return None
    real = flying(mission)
    k_ell = np.geomspace(g.k_ell / 10, g.k_ell * 10, _GRID)
    k_R = np.geomspace(g.k_R / 10, g.k_R * 10, _GRID)
    # the left side of (3.4) is k_R times k~_ell(k_ell): the sides at k_R = 1 over k_ell, times
    # each k_R, are the sides on the whole grid
    ratio = np.full((k_R.size, k_ell.size), np.inf)
    for v in real:
        sides = [
            pf.path_following_design_margin(
                kl, 1.0, g.d, design.c, design.c1, v.limits.v_min, v.limits.v_max
            )
            for kl in k_ell
        ]
        k_tilde = np.array([lhs for lhs, _ in sides])
        ratio = np.minimum(ratio, np.outer(k_R, k_tilde) / sides[0][1])
    z = np.log10(ratio)
    fig = Figure(figsize=(6.4, 4.6), layout="constrained")
    ax = fig.subplots()
    lim = max(abs(float(z.min())), abs(float(z.max())), 1e-3)
    mesh = ax.contourf(
        k_ell,
        k_R,
        z,
        levels=np.linspace(-lim, lim, 17),
        cmap="RdYlGn",
        norm=TwoSlopeNorm(0.0, -lim, lim),
    )
    ax.contour(k_ell, k_R, z, levels=[0.0], colors="k", linewidths=1.5)
    lhs, rhs = zip(
        *(
            pf.path_following_design_margin(
                g.k_ell, g.k_R, g.d, design.c, design.c1, v.limits.v_min, v.limits.v_max
            )
            for v in real
        ),
        strict=True,
    )
    here = min(a / b for a, b in zip(lhs, rhs, strict=True))
    ax.plot(
        [g.k_ell],
        [g.k_R],
        "k*",
        markersize=14,
        markerfacecolor="w",
        label=f"mission: k_ell = {g.k_ell:g}, k_R = {g.k_R:g}; ratio {format_number(here)}",
    )
    log_scale(ax, "xy")
    ax.set_xlabel("k_ell [1/s]")
    ax.set_ylabel("k_R [1/s]")
    ax.set_title(
        f"(3.4): k_R k~_ell / (v_max^2 / (c1^2 (1-2c^2)^2)), d = {g.d:g} m\n"
        "black line: boundary (ratio 1); green: (3.4) holds"
    )
    fig.colorbar(mesh, ax=ax, label="log10 ratio")
    fig.legend(loc="outside lower center", fontsize=8)
    return fig


def coordination_rate_chart(mission: Mission, cert: Certificate) -> Figure | None:
    """lambda_bar_cd of (4.9) against k_P (at the mission's rho_k) and lambda_bar_cd^p, with
    the optimum k_P = 1/(nT) of Remark 10 and the mission's k_P."""
    q, g = cert.values, mission.gains
    mu, T = _finite(q, "mu"), _finite(q, "T")
    if mu is None or T is None or mu <= 0 or g.k_P is None:
        return None
    n, n_l = mission.n, len(mission.leaders)
    k_opt = cd.optimal_k_P(n, T)
    k = np.geomspace(min(k_opt, g.k_P) / 20, max(k_opt, g.k_P) * 20, 400)
    lam = np.array([cd.coordination_rate(x, n, n_l, mu, T, g.rho_k) for x in k])
    lam_p = np.array([cd.coordination_rate_nominal(x, n, mu, T) for x in k])
    fig = Figure(figsize=(6.4, 4.0), layout="constrained")
    ax = fig.subplots()
    if n_l < n:
        ax.plot(k, lam, label=f"(4.9) at rho_k = {g.rho_k:g}")
    ax.plot(k, lam_p, "--", label="lambda_bar_cd^p, proportional only (C.13)")
    lam_opt = cd.optimal_coordination_rate(n, n_l, mu, T, g.rho_k)
    ax.axvline(k_opt, color="0.4", linestyle=":")
    ax.plot(
        [k_opt],
        [lam_opt],
        "o",
        color="tab:green",
        label=f"optimum 1/(nT) = {format_number(k_opt)}: {format_number(lam_opt)} 1/s",
    )
    here = cd.coordination_rate(g.k_P, n, n_l, mu, T, g.rho_k)
    ax.plot(
        [g.k_P],
        [here],
        "k*",
        markersize=12,
        label=f"mission k_P = {g.k_P:g}: {format_number(here)} 1/s",
    )
    flown = _finite(q, "lambda_cd")
    if flown is not None:
        ax.plot(
            [g.k_P],
            [flown],
            "s",
            color="tab:red",
            label=f"flown gains (rho_k'): {format_number(flown)} 1/s",
        )
    log_scale(ax, "x")
    ax.set_xlabel("k_P [-]")
    ax.set_ylabel("guaranteed rate [1/s]")
    ax.set_title(f"Lemma 3 (4.9): n = {n}, n_l = {n_l}, mu = {format_number(mu)}, T = {T:g} s")
    ax.legend(fontsize=8)
    return fig


def integral_gain_chart(mission: Mission, cert: Certificate) -> Figure | None:
    """The k_I that (4.17) prescribes against rho_k, its admissible band rho_k >= 2, and the
    flown k_I (None for a fleet of leaders, where k_I does not enter)."""
    q, g = cert.values, mission.gains
    mu, T = _finite(q, "mu"), _finite(q, "T")
    n, n_l = mission.n, len(mission.leaders)
    if mu is None or T is None or mu <= 0 or n_l == n or g.k_P is None or g.k_I is None:
        return None
    rho = np.geomspace(2.0, 1e4, 300)
    k_I = np.array([cd.prescribed_k_I(g.k_P, n, n_l, mu, T, r) for r in rho])
    k_min, k_sup = q["k_I_min"], q["k_I_sup"]
    fig = Figure(figsize=(6.4, 4.0), layout="constrained")
    ax = fig.subplots()
    ax.plot(rho, k_I, label="k_I of (4.17) at rho_k")
    ax.axhspan(
        k_min,
        k_sup,
        color="tab:green",
        alpha=0.15,
        label=f"admissible {format_number(k_min)} <= k_I < {format_number(k_sup)}",
    )
    ax.axhline(k_sup, color="tab:green", linestyle="--", linewidth=0.8)
    ax.axhline(g.k_I, color="k", linewidth=1.5, label=f"flown k_I = {g.k_I:g}")
    rho_eff = _finite(q, "rho_k_effective")
    if rho_eff is not None:
        ax.plot([rho_eff], [g.k_I], "k*", markersize=12, label=f"rho_k' = {format_number(rho_eff)}")
    pres = q.get("k_I_prescribed")
    if pres is not None:
        ax.plot(
            [g.rho_k],
            [pres],
            "o",
            color="tab:blue",
            label=f"prescribed at rho_k = {g.rho_k:g}: {format_number(pres)}",
        )
    log_scale(ax, "xy")
    ax.set_ylim(min(k_min, g.k_I) / 2, max(k_sup, g.k_I) * 2)
    ax.set_xlabel("rho_k [-]")
    ax.set_ylabel("k_I [-]")
    ax.set_title(f"(4.17): k_I = k_P lambda_bar_cd rho_k n / n_l, k_P = {g.k_P:g}")
    ax.legend(fontsize=8)
    return fig


def quantizer_chart(mission: Mission, cert: Certificate) -> Figure | None:
    """The admissible quantizer step of (5.5) and (5.12) against k_P, with the mission's k_P
    and, when the mission has a quantizer, its Delta."""
    g = mission.gains
    if mission.network is None or mission.n < 2 or g.k_P is None:
        return None
    n, n_l = mission.n, len(mission.leaders)
    k = np.geomspace(g.k_P / 10, g.k_P * 10, 200)
    partial, full = zip(*(quantizer_bounds(n, n_l, x) for x in k), strict=True)
    fig = Figure(figsize=(6.4, 4.0), layout="constrained")
    ax = fig.subplots()
    ax.plot(k, partial, label="(5.5) partial quantization (Lemma 5)")
    if n_l < n:
        ax.plot(k, full, label="(5.12) full quantization (Lemma 6)")
    p0, f0 = quantizer_bounds(n, n_l, g.k_P)
    ax.axvline(
        g.k_P,
        color="0.4",
        linestyle=":",
        label=f"mission k_P = {g.k_P:g}: Delta < {format_number(p0)} s (5.5), "
        f"< {format_number(f0)} s (5.12)",
    )
    if mission.quantizer is not None:
        ax.plot(
            [g.k_P],
            [mission.quantizer.Delta],
            "k*",
            markersize=12,
            label=f"chosen Delta = {mission.quantizer.Delta:g} s ({mission.quantizer.law})",
        )
    log_scale(ax, "xy")
    ax.set_xlabel("k_P [-]")
    ax.set_ylabel("largest admissible Delta [s]")
    ax.set_title(
        "Chapter 5: admissible quantizer step"
        + ("" if mission.quantizer else " (no quantizer in this mission)")
    )
    ax.legend(fontsize=8)
    return fig


def tracking_bounds_chart(mission: Mission, cert: Certificate) -> Figure | None:
    """Admissible gamma_omega (3.8) and gamma_v (4.23) beside the autopilot's given or measured
    bounds."""
    q, ap = cert.values, mission.autopilot
    rows = [
        ("gamma_omega [rad/s]", _finite(q, "gamma_omega_max"), _finite(q, "gamma_omega"), "(3.8)"),
        ("gamma_v [m/s]", _finite(q, "gamma_v_max"), ap.gamma_v, "(4.23)"),
    ]
    rows = [r for r in rows if r[1] is not None or r[2] is not None]
    if not rows:
        return None
    fig = Figure(figsize=(6.4, 1.4 + 0.9 * len(rows)), layout="constrained")
    ax = fig.subplots()
    values = [v for _, a, b, _ in rows for v in (a, b) if v is not None and v > 0]
    labels = []
    for i, (name, admissible, actual, eq) in enumerate(rows):
        for value, dy, colour, what in (
            (admissible, 0.18, "tab:green", f"admissible {eq}"),
            (actual, -0.18, "tab:blue", "autopilot (given or measured)"),
        ):
            if value is not None:
                ax.barh(i + dy, value, height=0.34, color=colour, label=what if i == 0 else None)
                ax.text(value, i + dy, f" {format_number(value)}", va="center", fontsize=8)
        missing = [w for v, w in ((admissible, "admissible bound"), (actual, "autopilot bound"))
                   if v is None]  # fmt: skip
        labels.append(name + ("".join(f"\n{w}: not available" for w in missing)))
    ax.set_yticks(range(len(rows)), labels, fontsize=8)
    ax.set_ylim(-0.6, len(rows) - 0.4)
    if values:
        log_scale(ax, "x")
        ax.set_xlim(min(values) / 5, max(values) * 20)
    ax.set_title("tracking bounds: autopilot against Lemma 2 / Theorem 2", fontsize=10)
    ax.legend(fontsize=8, loc="upper right")
    return fig


#: (quantity key, label) of the rates compared by ``flown_rate_chart``
RATES = (
    ("lambda_cd", "(4.9)/(C.13) at the flown gains"),
    ("lambda_cd_prescribed", "(4.9) at the prescribed k_I"),
    ("lambda_cd_p", "lambda_bar_cd^p, proportional only"),
    ("lambda_cd_flown", "flown schedule, exact (4.7)"),
    ("lambda_cd_flown_certified", "flown schedule, Lyapunov certificate"),
    ("lambda_cd_flown_sdp", "flown schedule, SDP cross-check"),
)


def flown_rate_chart(mission: Mission, cert: Certificate) -> Figure | None:
    """The certified rate of the schedule flown beside the guarantees of (4.9); None when the
    flown schedule was not certified (not periodic, one vehicle)."""
    q = cert.values
    rows = [(label, _finite(q, key)) for key, label in RATES]
    vals = [v for _, v in rows if v is not None and v > 0]
    if not any(v is not None and v > 0 for name, v in rows if "flown schedule" in name):
        return None
    fig = Figure(figsize=(6.4, 3.6), layout="constrained")
    ax = fig.subplots()
    labels = []
    for i, (label, v) in enumerate(rows):
        colour = "tab:blue" if "flown schedule" in label else "tab:orange"
        if v is not None and v > 0:
            ax.barh(i, v, color=colour)
            ax.text(v, i, f" {format_number(v)}", va="center", fontsize=8)
            labels.append(label)
        else:
            labels.append(f"{label}\n(not available)")
    ax.set_yticks(range(len(rows)), labels, fontsize=8)
    ax.set_ylim(len(rows) - 0.4, -0.6)
    log_scale(ax, "x")
    ax.set_xlim(min(vals) / 3, max(vals) * 10)
    ax.set_xlabel("decay rate [1/s]")
    ax.set_title("coordination rate: schedule flown against (4.9)", fontsize=10)
    return fig


#: (name, function, caption) of the charts, in the order of the report
CHARTS = (
    (
        "design_constraint",
        design_constraint_chart,
        "Design constraint (3.4) of Lemma 1 over k_ell and k_R (worst vehicle); the star is the "
        "mission's gains.",
    ),
    (
        "coordination_rate",
        coordination_rate_chart,
        "Guaranteed coordination rate of Lemma 3 (4.9) against k_P, with the optimum 1/(nT) of "
        "Remark 10.",
    ),
    (
        "integral_gain",
        integral_gain_chart,
        "The k_I of (4.17) against rho_k: the flown k_I must lie in the band rho_k' >= 2.",
    ),
    (
        "quantizer",
        quantizer_chart,
        "Admissible quantizer step of Lemmas 5-6, (5.5) and (5.12), against k_P.",
    ),
    (
        "tracking_bounds",
        tracking_bounds_chart,
        "Admissible rate and speed tracking bounds (3.8), (4.23) beside the autopilot's.",
    ),
    (
        "flown_rate",
        flown_rate_chart,
        "Exponential rate of the schedule actually flown beside the (4.9) guarantee.",
    ),
)

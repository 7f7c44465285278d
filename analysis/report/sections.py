"""The figure sections of the report, in order (each a :class:`SectionBuilder`).

A builder takes the evidence (mission, certificate, results), or the mission alone for the
sections that do not read the certificate, and ``add``, which stores a matplotlib Figure as SVG
and returns the file name the template includes.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from analysis.missions import Mission
from analysis.report.document import AddFigure as Add
from analysis.report.document import Evidence, Section, SectionBuilder
from analysis.report.formatting import format_number
from analysis.report.margin_charts import CHARTS
from analysis.report.mission_figures import FIGURES as MISSION_FIGURES

_MISSION_CAPTIONS = {
    "paths_3d": "Framed 3D paths with parallel-transport frames {F} (Sec. 2.2.2).",
    "normal_development": "Normal development k1, k2 of the paths.",
    "flight_path_angle": "Flight-path angle along the paths, against the limits of (2.3b).",
    "speed_and_coordination": "Desired speed profiles and coordination maps (2.13).",
    "separations": "Pairwise separations in space (2.4) and in time (2.5) against E.",
}


def _figure(add: Add, fig: Any, name: str, caption: str, width: float = 1.0) -> dict[str, Any]:
    return {"file": add(fig, name), "caption": caption, "width": width}


def design_margins(ev: Evidence, add: Add) -> list[Section]:
    """Design-margin charts (analysis.report.margin_charts)."""
    figs = []
    for name, chart, caption in CHARTS:
        fig = chart(ev.mission, ev.certificate)
        if fig is not None:
            figs.append(_figure(add, fig, name, caption, 0.85))
    text = (
        "Where each design choice sits inside the region its lemma or theorem admits. Every "
        "curve is computed by the certify function that produced the certificate's number."
    )
    return [Section("Design margins", text, figs)]


def paths_and_timing(mission: Mission, add: Add) -> list[Section]:
    """The figures of ``fleetcert paths --plot``."""
    figs = []
    for name, draw in MISSION_FIGURES.items():
        fig = draw(mission)
        if fig is not None:
            figs.append(_figure(add, fig, name, _MISSION_CAPTIONS.get(name, name)))
    return [Section("Paths and timing", "The paths and desired timing of the mission.", figs)]


def network(m: Mission, add: Add) -> list[Section]:
    """The schedule, mu_hat(t) against the exact mu, and the Remark 10 window scan."""
    from analysis.report import network_figures as nf

    view, net = nf.network_view(m), m.network
    if view is None or net is None:
        return [Section("Network", "One vehicle or no [network]: no coordination network.")]
    s = net.schedule
    if s.kind == "periodic":
        how = f"periodic, dwell {s.dwell} s"
    elif s.kind == "random":
        how = f"random, period {s.period} s"
    else:
        how = s.kind
    text = (
        f"Schedule: {how}"
        + (f", {len(net.dropouts)} dropout interval(s)" if net.dropouts else "")
        + f". Exact PE level (2.14) for T = {view.T:g} s: mu = {format_number(view.mu)}; "
        f"Remark 10's best window T' = {view.scan.T_best:.4g} s."
    )
    figs = [
        _figure(add, nf.schedule_figure(view), "schedule", "The graph flown and its lambda_2."),
        _figure(add, nf.qos_figure(view), "qos",
                "QoS estimate mu_hat(t) (4.29) and the exact mu of (2.14)."),
        _figure(add, nf.window_scan_figure(view), "window_scan",
                "Remark 10: mu(T') and mu/(4T') over windows T'."),
    ]  # fmt: skip
    return [Section("Network", text, figs, [nf.schedule_table(m)])]


def autopilot(mission: Mission, add: Add) -> list[Section]:
    """Bode plots and margins of the built-in autopilot's channels (python-control)."""
    from analysis.report import autopilot as ap

    margins = ap.builtin_margins()
    req = ap.Requirement.of(mission.autopilot)
    vendor = sorted({Path(v.model).name for v in mission.vehicles
                     if v.model != "builtin" and not v.virtual})  # fmt: skip
    text = (
        "Each channel of the built-in autopilot model (models/UAV) is y'' = wn^2 (u - y) - "
        "2 zeta wn y', the unity-feedback closure of L(s) = wn^2 / (s (s + 2 zeta wn)). Gain and "
        "phase margins of L by control.stability_margins, balanced disk margins by "
        f"control.disk_margins. {ap.summary(margins, req)}"
        + (
            f" The vendor FMUs flown ({', '.join(vendor)}) follow, as models identified from "
            "their step responses."
            if vendor
            else ""
        )
    )
    title = "closed-loop autopilot channels T(s) = wn^2 / (s^2 + 2 zeta wn s + wn^2)"
    figs = [_figure(add, ap.bode_figure(margins, title), "bode", "Bode plots of the closed-loop "
                    "autopilot channels.")]  # fmt: skip
    return [Section("Autopilot", text, figs, [ap.margins_table(margins, req)])]


def _experiment() -> str:
    """The identification experiment in words (analysis.fmu.identify)."""
    from analysis.fmu import identify as idf

    units = {"q": "rad/s", "r": "rad/s", "v": "m/s"}
    each = ", ".join(
        f"{idf.CHANNELS[c][0]} {idf.AMPLITUDE[c]:g} {units[c]} over {idf.DURATION[c]:g} s"
        for c in idf.CHANNELS
    )
    return (
        f"per channel a step and a doublet (halves of a quarter of the run) of {each}, from "
        f"trim at t = {idf.STEP_START:g} s, the other inputs neutral, in the isolated runner "
        "(the FMU's default parameters and initial state, the convention part of the "
        f"vehicle's [vehicles.mapping], communication step {idf.DT:g} s)"
    )


def identified_autopilots(mission: Mission, add: Add) -> list[Section]:
    """For each vendor FMU flown: the margins of the models identified from it (fleetcert fmus
    identify), with their fit quality."""
    from analysis.report import autopilot as ap

    req = ap.Requirement.of(mission.autopilot)
    sections = []
    for k, found in enumerate(ap.identify_fleet(mission)):
        title = f"Identified autopilot: {found.fmu}"
        who = f"{found.fmu} flies {', '.join(found.vehicles)}"
        if not found.models:
            text = (f"{who}. It could not be identified, so its margins are not part of this "
                    f"report: {found.error}. (The identification commands the convention "
                    "inputs q_cmd, r_cmd, v_cmd and reads the outputs q, r, v, under the "
                    "names of [vehicles.mapping].)")  # fmt: skip
            sections.append(Section(title, text))
            continue
        margins = ap.identified_margins(list(found.models))
        unstable = [m.name for m in margins if m.open_loop_unstable]
        text = (
            f"{who}. The margins below are those of linear models identified from its "
            "simulated step responses (fleetcert fmus identify), not of the FMU itself: "
            f"{_experiment()}. Two structures are fitted to both responses of a channel by least "
            "squares on their exact zero-order-hold responses: second order K wn^2 / (s^2 + "
            "2 zeta wn s + wn^2) and second order + zero K wn^2 (T_z s + 1) / (s^2 + 2 zeta wn s "
            "+ wn^2); NRMSE = ||y - y_hat|| / ||y - y(0)|| over both. Each model G is taken as "
            "the unity-feedback closure of L = G / (1 - G); margins of L as for the built-in "
            f"model. {ap.summary(margins, req)}"
            + (
                f" L has poles in the right half-plane for {', '.join(unstable)}: a negative GM "
                "there is the gain reduction that destabilizes the loop."
                if unstable
                else ""
            )
        )
        bode = ap.bode_figure(margins, f"identified closed loops G(s) of {found.fmu}")
        figs = [_figure(add, bode, f"bode-identified-{k}", "Bode plots of the identified "
                        "closed-loop channels (solid: second order, dashed: second order + "
                        "zero).")]  # fmt: skip
        tables = [ap.fit_table(list(found.models)), ap.margins_table(margins, req)]
        sections.append(Section(title, text, figs, tables))
    return sections


def simulation(ev: Evidence, add: Add) -> list[Section]:
    """With --results: the flight's figures, arrival times and the measured bounds."""
    if ev.results is None or ev.measured is None:
        return []
    from analysis.report.flight_figures import FIGURES as FLIGHT_FIGURES

    meas = ev.measured
    rows = []
    for g, unit in (("gamma_q", "rad/s"), ("gamma_r", "rad/s"), ("gamma_v", "m/s")):
        b = meas.gamma[g]
        rows.append([g, unit, format_number(b["all_t"]), format_number(b["after_transient"])])
    for name, (lo, hi) in meas.speed_range.items():
        rows.append([f"speed range {name}", "m/s", f"{format_number(lo)} - {format_number(hi)}",
                     ""])  # fmt: skip
    summary = ev.results.summary or {}
    runs = summary.get("per_config") or [summary]
    windows = _arrival_windows(ev.mission)
    for name, t in (runs[0].get("arrival_times") or {}).items():
        w = windows.get(name)
        window = f"window {format_number(w[0])} - {format_number(w[1])} s" if w else ""
        rows.append([f"arrival time {name}", "s", format_number(t), window])
    text = (
        f"Flight {ev.results.attrs.get('mission', '')} from the results file: the certificate "
        "above uses its measured bounds after the transient (t >= "
        f"{meas.transient:g} s; Remark 4), as fleetcert certify --measured does: gamma_q and "
        "gamma_r enter rate_tracking (3.8), gamma_v the bounds of Theorem 2 (4.23), and the "
        f"measured speed range discharges speed_min/speed_max (3.3). The flight "
        f"{meas.replay.describe()}."
    )
    figs = []
    for name, draw in FLIGHT_FIGURES.items():
        fig = draw(ev.results)
        if fig is not None:
            figs.append(_figure(add, fig, name, f"Flight: {name.replace('_', ' ')}."))
    table = {"header": ["quantity", "unit", "over all t", "after the transient / window"],
             "rows": rows}  # fmt: skip
    tables = [table]
    envelope = _envelope(ev, add, ev.results, meas.gamma, "envelopes", "The flight")
    if envelope is not None:
        figs.insert(0, envelope)
    bounds = _bounds_against_admissible(ev)
    if bounds is not None:
        tables.append(bounds[0])
        figs.insert(0, _figure(add, bounds[1], "measured_vs_admissible", "Margins of the "
                               "bounds the flight measured over all t against the admissible "
                               "ones (admissible / measured; right of 1: inside)."))  # fmt: skip
    return [Section("Simulation", text, figs, tables)]


def _bounds_against_admissible(ev: Evidence) -> tuple[dict[str, Any], Any] | None:
    """Each vehicle's bounds over all t (its recorded commands sent against its rates and
    speed) beside the admissible ones of the route that certifies on paper ((3.8)/(4.22),
    (4.23), (3.3)), with margins: a table and a bar chart."""
    import math

    from matplotlib.figure import Figure

    if ev.measured is None or ev.envelopes is None:
        return None
    import numpy as np

    env, res = ev.envelopes, ev.results
    if res is None:
        return None
    first = (lambda a: a[0]) if res.attrs.get("configs") else (lambda a: a)

    def sup(vehicle: str, sent: str, flown: str) -> float:
        """sup over all t of |command sent - response| of one vehicle (2.15), (2.17)."""
        rec = res.vehicle[vehicle]
        gap = np.abs(first(rec[sent]) - first(rec[flown]))
        return float(np.nanmax(gap)) if gap.size else math.nan

    items = []
    for name, (lo, hi) in ev.measured.speed_range.items():
        g_om = math.hypot(sup(name, "q_cmd", "q"), sup(name, "r_cmd", "r"))
        items.append((f"gamma_omega of {name} (3.8), (4.22)", "rad/s", g_om, env.gamma_omega, "<"))
        if ev.mission.n > 1:
            items.append((f"gamma_v of {name} (4.23)", "m/s", sup(name, "v_cmd", "v"),
                          env.gamma_v, "<"))  # fmt: skip
        v_min, v_max = env.v_limits[name]
        items.append((f"speed of {name}, min (3.3)", "m/s", lo, v_min, ">="))
        items.append((f"speed of {name}, max (3.3)", "m/s", hi, v_max, "<="))
    rows, labels, margins = [], [], []
    for label, unit, value, bound, rel in items:
        if rel == ">=":
            m = value / bound if bound > 0 else math.nan
        elif not bound > 0:  # an admissible bound <= 0 admits nothing: no margin at all
            m = 0.0
        else:
            m = bound / value if value > 0 else math.inf
        shown_bound = f"{rel} {format_number(bound)}" if bound > 0 or rel == ">=" else "none"
        rows.append([label, unit, format_number(value), shown_bound, format_number(m)])
        labels.append(label)
        margins.append(m)
    fig = Figure(figsize=(8.0, 0.35 * len(items) + 1.0), layout="constrained")
    ax = fig.subplots()
    shown = [min(max(m, 1e-3), 1e3) if math.isfinite(m) else 1e3 for m in margins]
    ax.barh(range(len(items)), shown, color=["#1a7f37" if m > 1 else "#c62828" for m in shown])
    ax.axvline(1.0, color="black", linewidth=0.8)
    ax.set_xscale("log")
    ax.set_yticks(range(len(items)), labels, fontsize=7)
    ax.invert_yaxis()
    ax.set_xlabel(f"margin (admissible / measured), {env.route} route", fontsize=8)
    ax.tick_params(labelsize=7)
    table = {"header": ["bound", "unit", "measured over all t", f"admissible ({env.route} route)",
                        "margin"], "rows": rows}  # fmt: skip
    return table, fig


def _arrival_windows(mission: Mission) -> dict[str, tuple[float, float]]:
    """Each vehicle's arrival window [ell_f/v_d,max, ell_f/v_d,min] (Sec. 2.2.1), as `paths`."""
    from analysis.timing import arrival_window

    out = {}
    for v, path in zip(mission.vehicles, mission.paths, strict=True):
        lo, hi = arrival_window(path.length, v.limits.vd_min, v.limits.vd_max)
        out[v.name] = (float(lo), float(hi))
    return out


def _envelope(
    ev: Evidence, add: Add, res: Any, gammas: dict[str, Any], name: str, what: str
) -> dict[str, Any] | None:
    """V_pf(t) and |zeta(t)| of a flight (``res``, configuration 0) against the sharp route's
    domain, envelope and coordination bound, with the bounds it measured over all t
    (``gammas``: gamma_q/r/v -> {"all_t": ...})."""
    import math

    import numpy as np

    from analysis.certify.sharp_path_following import pf_envelope
    from analysis.report.dispersion_figures import envelope_figure

    paper = ev.paper or ev.certificate
    q = paper.values
    lam, c, c1 = (q.get(k, math.nan) for k in ("lambda_pf_sharp", "c_sharp", "c1_sharp"))
    if not (lam > 0 and math.isfinite(c1)):
        return None
    first = (lambda a: a[0]) if res.attrs.get("configs") else (lambda a: a)
    flying = [v.name for v in ev.mission.vehicles if not v.virtual]
    gamma_omega = math.hypot(gammas["gamma_q"]["all_t"] or 0.0, gammas["gamma_r"]["all_t"] or 0.0)
    V, env = {}, {}
    for vehicle in flying:
        rec = res.vehicle[vehicle]
        V[vehicle] = first(rec["Psi"]) + np.sum(first(rec["p_F"]) ** 2, axis=-1) / c1**2
        env[vehicle] = pf_envelope(V[vehicle][0], res.time, lam, gamma_omega) ** 2
    zeta, bound = None, None
    if len(flying) > 1 and "kappa_zeta1_sharp" in q:
        xi = np.stack([first(res.vehicle[n]["xi"]) for n in flying], axis=-1)
        chi = [first(res.vehicle[v.name]["chi_I"]) - 1.0 for v in ev.mission.vehicles
               if not v.virtual and not v.leader]  # fmt: skip
        zeta = np.sqrt(np.sum((xi - xi.mean(axis=-1, keepdims=True)) ** 2, axis=-1)
                       + sum(x**2 for x in chi))  # fmt: skip
        g_v = gammas["gamma_v"]["all_t"] or 0.0
        bound = q["kappa_zeta1_sharp"] * math.sqrt(len(flying)) * g_v
    title = (f"{what}: c = {c:.3g}, c1 = {c1:.3g} m, lambda_pf = {lam:.3g} 1/s (sharp route), "
             f"gamma_omega = {gamma_omega:.3g} rad/s measured over all t")  # fmt: skip
    fig = envelope_figure(res.time, V, c * c, env, zeta, bound, title)
    return _figure(add, fig, name, f"{what} inside what was certified: V_pf(t) under its "
                   "envelope V_pf(0)^(1/2) e^(-lambda t) + gamma_omega/(2 lambda) (1 - "
                   "e^(-lambda t)), squared, and below c^2; |zeta(t)| below its bound (4.28) with "
                   "zeta(0) = 0.")  # fmt: skip


def dispersions(ev: Evidence, add: Add) -> list[Section]:
    """The dispersed flights: distributions, worst configurations, the envelope count."""
    if ev.dispersed is None or ev.envelopes is None:
        return []
    from analysis.report import dispersion_figures as df
    from analysis.report.flight_evidence import outside

    d, env = ev.dispersed, ev.envelopes
    design = ev.mission.design
    ms = df.metrics(d, env, design.E if design is not None else None)
    left = sum(1 for run in d.per_config if outside(run, env))
    text = (
        f"{d.count} configurations drawn from [dispersions] with --seed {d.seed}, flown in the "
        "batch engine on the built-in model; `fleetcert simulate MISSION --configs "
        f"{d.count} --seed {d.seed}` flies the same draw (configuration k is the k-th). "
        f"{d.count - left} of {d.count} stayed inside every certified bound of the {env.route} "
        "route checked here: gamma_omega (3.8) and gamma_v (4.23) over all t below the "
        "admissible ones, the speed within [v_min, v_max] (3.3), and |p_F| within c c1 of "
        "Omega_pf after the transient. The time histories of the dispersed flights are not "
        "kept; the configuration closest to a certified bound (the smallest of those margins) "
        "is flown again alone to draw V_pf(t) against its envelope."
        + ("".join(f" {w}" for w in d.warnings) if d.warnings else "")
    )
    fig = _figure(add, df.distributions_figure(ms), "dispersions",
                  "Distributions over the dispersed configurations, with the certified bounds "
                  "(red).")  # fmt: skip
    figs = [fig]
    if ev.closest is not None:
        k, res = ev.closest
        run = d.per_config[k]
        what = f"Configuration {k}, the closest to a certified bound"
        closest = _envelope(ev, add, res, run, "closest_configuration", what)
        if closest is not None:
            closest["caption"] += f" Its drawn offsets: {df.offsets_text(d, k)}."
        if closest is not None:
            figs.append(closest)
    return [Section("Dispersed flights", text, figs, [df.worst_table(d, ms)])]


SECTIONS: Sequence[SectionBuilder] = (
    SectionBuilder(design_margins),
    SectionBuilder(paths_and_timing, mission_only=True),
    SectionBuilder(network, mission_only=True),
    SectionBuilder(autopilot, mission_only=True),
    SectionBuilder(identified_autopilots, mission_only=True),
    SectionBuilder(simulation),
    SectionBuilder(dispersions),
)

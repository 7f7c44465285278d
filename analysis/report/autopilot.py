"""The autopilot channels, analysed with python-control: the built-in model's and the models
identified from a vendor FMU (analysis.fmu.identify).

Each built-in channel c in p, q, r, v follows y'' = wn^2 (u - y) - 2 zeta wn y' (models/UAV):
the closed loop T(s) = wn^2 / (s^2 + 2 zeta wn s + wn^2), the unity-feedback closure of the
open loop L(s) = wn^2 / (s (s + 2 zeta wn)). An identified channel is the closed loop T = G of
its fitted model, L = G / (1 - G). The gain and phase margins of L come from
``control.stability_margins``, its balanced disk margin from ``control.disk_margins``; the
gain and phase margins are checked against the classical requirement of the mission's
[autopilot] table (``gain_margin_min_db``, ``phase_margin_min``; by default 6 dB and 45 deg).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import control
import numpy as np
from matplotlib.figure import Figure

from analysis.engines.plant import PlantParameters
from analysis.errors import FMUError
from analysis.fmu.identify import STRUCTURES, ChannelModel
from analysis.missions import Autopilot, Mission
from analysis.report.axes import log_scale
from analysis.report.formatting import format_number

CHANNELS = {"p": "roll rate p", "q": "pitch rate q", "r": "yaw rate r", "v": "speed v"}
#: the frequencies of the disk margins (their minimum is over this grid)
_OMEGA = np.logspace(-3, 3, 2000)
#: the frequencies of the Bode plots (smooth curves of second-order channels)
_OMEGA_PLOT = np.logspace(-3, 3, 400)


@dataclass(frozen=True)
class Requirement:
    """The classical single-loop requirement: GM >= ``gain_db`` dB and PM >= ``phase_deg`` deg."""

    gain_db: float
    phase_deg: float

    @classmethod
    def of(cls, autopilot: Autopilot) -> Requirement:
        """The requirement of a mission's [autopilot] table."""
        return cls(autopilot.gain_margin_min_db, math.degrees(autopilot.phase_margin_min))

    def text(self) -> str:
        return f"GM >= {self.gain_db:g} dB and PM >= {self.phase_deg:g} deg"


@dataclass(frozen=True)
class ChannelMargins:
    """Margins of one channel's equivalent unity-feedback loop L, whose closure is T."""

    channel: str
    model: dict[str, str]  # the table's model columns (header -> formatted value)
    legend: str  # the Bode plot's label
    closed: control.TransferFunction  # T = L / (1 + L)
    open_loop_unstable: bool  # L has poles with Re s > 0 (T stable): GM may be a reduction
    gain_margin_db: float  # inf: the phase never crosses -180 deg; < 0: a gain reduction
    phase_margin_deg: float
    crossover: float  # rad/s, where |L| = 1
    disk_margin: float  # alpha of the balanced disk (skew 0)
    disk_gain_margin_db: float
    disk_phase_margin_deg: float
    structure: str = ""  # the identified structure; the Bode plot's line style follows it

    @property
    def name(self) -> str:
        """``pitch rate q`` or ``pitch rate q (second-order+zero)``."""
        return CHANNELS[self.channel] + (f" ({self.structure})" if self.structure else "")

    def meets(self, req: Requirement) -> bool:
        """Both margins of the unity-feedback loop at least those ``req`` asks for: the loop
        stays stable for gains within +-``req.gain_db`` (the crossing nearest 0 dB, which
        ``control.stability_margins`` returns, may be an increase or a reduction)."""
        return abs(self.gain_margin_db) >= req.gain_db and self.phase_margin_deg >= req.phase_deg


def open_loop(wn: float, zeta: float) -> control.TransferFunction:
    """L(s) = wn^2 / (s (s + 2 zeta wn))."""
    return control.tf([wn * wn], [1.0, 2.0 * zeta * wn, 0.0])


def loop_margins(
    channel: str, loop: control.TransferFunction, model: dict[str, str], legend: str,
    structure: str = "",
) -> ChannelMargins:  # fmt: skip
    """Gain, phase (``control.stability_margins``) and balanced disk margins
    (``control.disk_margins``) of the unity-feedback loop ``loop``."""
    gm, pm, _, _, wgc, _ = control.stability_margins(loop)
    dm, dgm, dpm = control.disk_margins(loop, _OMEGA, skew=0.0)
    gm_db = float("inf") if not np.isfinite(gm) else 20.0 * float(np.log10(gm))
    unstable = bool(np.any(np.real(control.poles(loop)) > 0.0))
    return ChannelMargins(channel, model, legend, control.feedback(loop, 1), unstable, gm_db,
                          float(pm), float(wgc), float(dm), float(dgm), float(dpm),
                          structure)  # fmt: skip


def channel_margins(channel: str, wn: float, zeta: float) -> ChannelMargins:
    """The margins of a built-in channel, T(s) = wn^2 / (s^2 + 2 zeta wn s + wn^2)."""
    model = {"wn [rad/s]": format_number(wn), "zeta": format_number(zeta)}
    legend = f"{CHANNELS[channel]} (wn = {wn:g}, zeta = {zeta:g})"
    return loop_margins(channel, open_loop(wn, zeta), model, legend)


def builtin_margins(params: PlantParameters | None = None) -> list[ChannelMargins]:
    """The four channels of the built-in model (models/UAV/model.toml start values)."""
    p = params or PlantParameters.from_model()
    return [channel_margins(c, getattr(p, f"wn_{c}"), getattr(p, f"zeta_{c}")) for c in CHANNELS]


def identified_margins(models: list[ChannelModel]) -> list[ChannelMargins]:
    """The margins of identified channel models (T = G, L = G / (1 - G))."""
    return [
        loop_margins(
            m.channel,
            m.loop(),
            {},
            f"{CHANNELS[m.channel]}, {m.structure} (NRMSE {100 * m.nrmse:.3g} %)",
            m.structure,
        )
        for m in models
    ]


def fit_table(models: list[ChannelModel]) -> dict[str, list]:
    """The fitted parameters and fit quality (a parameter on the edge of the search box is
    marked "(bound)")."""

    def cell(m: ChannelModel, name: str) -> str:
        return format_number(getattr(m, name)) + (" (bound)" if name in m.at_bound else "")

    header = ["channel", "model", "K", "wn [rad/s]", "zeta", "T_z [s]", "NRMSE [%]",
              "bandwidth [rad/s]"]  # fmt: skip
    rows = [
        [CHANNELS[m.channel], m.structure, cell(m, "gain"), cell(m, "wn"), cell(m, "zeta"),
         cell(m, "lead") if STRUCTURES[m.structure] else "-", format_number(100 * m.nrmse),
         format_number(m.bandwidth)]
        for m in models
    ]  # fmt: skip
    return {"header": header, "rows": rows}


def margins_table(margins: list[ChannelMargins], req: Requirement) -> dict[str, list]:
    """The margins as the report's table (numbers formatted by ``format_number``)."""
    header = ["channel", *margins[0].model, "GM [dB]", "PM [deg]", "crossover [rad/s]",
              "disk alpha", "disk GM [dB]", "disk PM [deg]",
              f"{req.gain_db:g} dB / {req.phase_deg:g} deg"]  # fmt: skip
    rows = [
        [m.name, *m.model.values(),
         format_number(m.gain_margin_db), format_number(m.phase_margin_deg),
         format_number(m.crossover), format_number(m.disk_margin),
         format_number(m.disk_gain_margin_db), format_number(m.disk_phase_margin_deg),
         "PASS" if m.meets(req) else "FAIL"]
        for m in margins
    ]  # fmt: skip
    return {"header": header, "rows": rows}


def bode_figure(margins: list[ChannelMargins], title: str) -> Figure:
    """Bode plots of the closed-loop channels T(s): a colour per channel, a line style per
    structure."""
    fig = Figure(figsize=(8, 5.2), layout="constrained")
    mag_ax, ph_ax = fig.subplots(2, 1, sharex=True)
    colours = {c: f"C{i}" for i, c in enumerate(CHANNELS)}
    structures = dict.fromkeys(m.structure for m in margins)
    styles = dict(zip(structures, ("-", "--", ":", "-."), strict=False))
    for m in margins:
        resp = control.frequency_response(m.closed, _OMEGA_PLOT)
        mag = np.abs(np.squeeze(resp.complex))
        phase = np.degrees(np.unwrap(np.angle(np.squeeze(resp.complex))))
        style = {"color": colours[m.channel], "linestyle": styles[m.structure], "label": m.legend}
        mag_ax.plot(_OMEGA_PLOT, 20.0 * np.log10(mag), **style)
        ph_ax.plot(_OMEGA_PLOT, phase, **style)
    mag_ax.axhline(-3.0, color="0.5", linestyle=":", linewidth=0.8)
    mag_ax.set_ylabel("|T| [dB]")
    mag_ax.set_ylim(-60, 15)
    mag_ax.set_title(title)
    mag_ax.legend(fontsize=8, loc="lower left")
    ph_ax.set_ylabel("phase [deg]")
    ph_ax.set_xlabel("frequency [rad/s]")
    ph_ax.set_yticks([0, -45, -90, -135, -180])
    for ax in (mag_ax, ph_ax):
        log_scale(ax, "x")
        ax.grid(True, which="major", linewidth=0.4, color="0.85")
    return fig


def summary(margins: list[ChannelMargins], req: Requirement) -> str:
    """One sentence: which channels meet the requirement ``req``."""
    bad = [m.name for m in margins if not m.meets(req)]
    smallest = min(margins, key=lambda m: m.phase_margin_deg)
    return (
        ("Every channel meets" if not bad else f"{', '.join(bad)} do not meet")
        + f" the classical requirement {req.text()} ([autopilot] gain_margin_min_db, "
        "phase_margin_min); the smallest phase margin is "
        f"{format_number(smallest.phase_margin_deg)} deg ({smallest.name})."
    )


@dataclass(frozen=True)
class IdentifiedFMU:
    """The models identified from one vendor FMU under one [vehicles.mapping], or why not."""

    fmu: str  # the file name (no machine-dependent path)
    vehicles: tuple[str, ...]  # the vehicles it flies with that mapping
    models: tuple[ChannelModel, ...]
    error: str = ""  # the identification failed: the FMU's message


def identify_fleet(mission: Mission) -> list[IdentifiedFMU]:
    """Identify (analysis.fmu.identify, both structures, default dt) every vendor FMU that flies a
    non-virtual vehicle, once per (FMU, [vehicles.mapping]); the FMU's default parameters and
    initial state, the convention part of the mapping."""
    from analysis.engines.cosim import convention_mapping
    from analysis.fmu.identify import identify

    groups: dict[tuple, list[str]] = {}
    for v in mission.vehicles:
        if v.model != "builtin" and not v.virtual:
            groups.setdefault((v.model, v.mapping or ()), []).append(v.name)
    out = []
    for (model, mapping), names in groups.items():
        try:
            models = tuple(identify(model, convention_mapping(mapping) or None))
            error = ""
        except FMUError as exc:
            models, error = (), str(exc).replace(model, Path(model).name)
        out.append(IdentifiedFMU(Path(model).name, tuple(names), models, error))
    return out

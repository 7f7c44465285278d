"""The autopilot channels of the built-in UAV model, analysed with python-control.

Each channel c in p, q, r, v follows y'' = wn^2 (u - y) - 2 zeta wn y' (models/UAV): the
closed loop T(s) = wn^2 / (s^2 + 2 zeta wn s + wn^2), the unity-feedback closure of the open
loop L(s) = wn^2 / (s (s + 2 zeta wn)). Its gain and phase margins come from
``control.stability_margins``, its balanced disk margin from ``control.disk_margins``; the
gain and phase margins are checked against the classical requirement of the mission's
[autopilot] table (``gain_margin_min_db``, ``phase_margin_min``; by default 6 dB and 45 deg).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control
import numpy as np
from matplotlib.figure import Figure

from analysis.engines.plant import PlantParameters
from analysis.missions import Autopilot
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
    """Margins of one channel's equivalent unity-feedback loop."""

    channel: str
    wn: float
    zeta: float
    gain_margin_db: float  # inf: the phase never crosses -180 deg
    phase_margin_deg: float
    crossover: float  # rad/s, where |L| = 1
    disk_margin: float  # alpha of the balanced disk (skew 0)
    disk_gain_margin_db: float
    disk_phase_margin_deg: float

    def meets(self, req: Requirement) -> bool:
        """Both margins of the unity-feedback loop at least those ``req`` asks for."""
        return self.gain_margin_db >= req.gain_db and self.phase_margin_deg >= req.phase_deg


def open_loop(wn: float, zeta: float) -> control.TransferFunction:
    """L(s) = wn^2 / (s (s + 2 zeta wn))."""
    return control.tf([wn * wn], [1.0, 2.0 * zeta * wn, 0.0])


def closed_loop(wn: float, zeta: float) -> control.TransferFunction:
    """T(s) = wn^2 / (s^2 + 2 zeta wn s + wn^2), the channel as the model flies it."""
    return control.feedback(open_loop(wn, zeta), 1)


def channel_margins(channel: str, wn: float, zeta: float) -> ChannelMargins:
    """Gain, phase and disk margins of one channel."""
    gm, pm, _, _, wgc, _ = control.stability_margins(open_loop(wn, zeta))
    dm, dgm, dpm = control.disk_margins(open_loop(wn, zeta), _OMEGA, skew=0.0)
    gm_db = float("inf") if not np.isfinite(gm) else 20.0 * float(np.log10(gm))
    return ChannelMargins(channel, wn, zeta, gm_db, float(pm), float(wgc), float(dm),
                          float(dgm), float(dpm))  # fmt: skip


def builtin_margins(params: PlantParameters | None = None) -> list[ChannelMargins]:
    """The four channels of the built-in model (models/UAV/model.toml start values)."""
    p = params or PlantParameters.from_model()
    return [channel_margins(c, getattr(p, f"wn_{c}"), getattr(p, f"zeta_{c}")) for c in CHANNELS]


def margins_table(margins: list[ChannelMargins], req: Requirement) -> dict[str, list]:
    """The margins as the report's table (numbers formatted by ``format_number``)."""
    header = ["channel", "wn [rad/s]", "zeta", "GM [dB]", "PM [deg]", "crossover [rad/s]",
              "disk alpha", "disk GM [dB]", "disk PM [deg]",
              f"{req.gain_db:g} dB / {req.phase_deg:g} deg"]  # fmt: skip
    rows = [
        [CHANNELS[m.channel], format_number(m.wn), format_number(m.zeta),
         format_number(m.gain_margin_db), format_number(m.phase_margin_deg),
         format_number(m.crossover), format_number(m.disk_margin),
         format_number(m.disk_gain_margin_db), format_number(m.disk_phase_margin_deg),
         "PASS" if m.meets(req) else "FAIL"]
        for m in margins
    ]  # fmt: skip
    return {"header": header, "rows": rows}


def bode_figure(margins: list[ChannelMargins]) -> Figure:
    """Bode plots of the closed-loop channels T(s)."""
    fig = Figure(figsize=(8, 5.2), layout="constrained")
    mag_ax, ph_ax = fig.subplots(2, 1, sharex=True)
    for m in margins:
        resp = control.frequency_response(closed_loop(m.wn, m.zeta), _OMEGA_PLOT)
        mag = np.abs(np.squeeze(resp.complex))
        phase = np.degrees(np.unwrap(np.angle(np.squeeze(resp.complex))))
        label = f"{CHANNELS[m.channel]} (wn = {m.wn:g}, zeta = {m.zeta:g})"
        mag_ax.plot(_OMEGA_PLOT, 20.0 * np.log10(mag), label=label)
        ph_ax.plot(_OMEGA_PLOT, phase, label=label)
    mag_ax.axhline(-3.0, color="0.5", linestyle=":", linewidth=0.8)
    mag_ax.set_ylabel("|T| [dB]")
    mag_ax.set_ylim(-60, 10)
    mag_ax.set_title("closed-loop autopilot channels T(s) = wn^2 / (s^2 + 2 zeta wn s + wn^2)")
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
    bad = [CHANNELS[m.channel] for m in margins if not m.meets(req)]
    smallest = min(margins, key=lambda m: m.phase_margin_deg)
    return (
        ("Every channel meets" if not bad else f"{', '.join(bad)} do not meet")
        + f" the classical requirement {req.text()} ([autopilot] gain_margin_min_db, "
        "phase_margin_min); the smallest phase margin is "
        f"{format_number(smallest.phase_margin_deg)} deg ({CHANNELS[smallest.channel]})."
    )

"""Measured tracking bounds from a flight: gamma_q, gamma_r (2.15) and gamma_v (2.17), the
speed range for hypothesis (3.3) and the largest jump of the speed command (Sec. 4.2.2), read
from a results file of ``fleetcert simulate`` and put into the mission's [autopilot].

The bounds are reported over all t and after the initial transient ([simulation].transient);
with saturated first seconds the bound over all t reaches the rate limit and rarely meets
(3.8), so the verdict uses the after-transient reading, the ultimate-boundedness reading of
Remark 4, unless ``reading="all_t"`` is asked for. Both readings are stated in the notes.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from analysis.engines.results import read_results
from analysis.errors import MissionError
from analysis.missions.model import Mission

if TYPE_CHECKING:
    from analysis.certify.certificate import Certificate

READINGS = ("after_transient", "all_t")


@dataclass(frozen=True)
class MeasuredBounds:
    """The worst values over the vehicles (and the configurations) of one results file."""

    gamma: dict[str, dict[str, float | None]]  # gamma_q/r/v -> {"all_t", "after_transient"}
    speed_range: dict[str, tuple[float, float]]  # vehicle -> (min v, max v)
    speed_command_jump: float | None
    transient: float
    completed: bool
    source: str


def _worst(values: list[Any]) -> float | None:
    x = [v for v in values if v is not None]
    return max(x) if x else None


def read_measured(results: str | os.PathLike[str], mission: Mission) -> MeasuredBounds:
    """Bounds measured in ``results``, which must be a flight of ``mission`` (same sha256)."""
    from analysis.fmu.build import sha256_file

    if not os.path.isfile(results):
        raise MissionError(
            f"--measured {results}: no such results file; fly the mission first:"
            f" `fleetcert simulate {mission.file} -o {results}`"
        )
    r = read_results(results)
    want = sha256_file(mission.file)
    got = r.attrs.get("mission_sha256")
    if got != want:
        raise MissionError(
            f"--measured {results}: the results are of a mission file with sha256 {got}, not "
            f"of {mission.file} (sha256 {want}); fly this mission first"
        )
    if not r.summary:
        raise MissionError(f"--measured {results}: the file has no summary (the run was killed)")
    runs = r.summary.get("per_config") or [r.summary]
    gamma = {
        g: {k: _worst([c[g][k] for c in runs]) for k in READINGS}
        for g in ("gamma_q", "gamma_r", "gamma_v")
    }
    names = list(runs[0]["arrival_times"])  # the flying vehicles
    ranges = {}
    for name in names:
        pos = r.vehicle[name]["v"]
        ranges[name] = (float(pos.min()), float(pos.max())) if pos.size else (0.0, 0.0)
    jump = _worst([c.get("max_speed_command_jump") for c in runs])
    return MeasuredBounds(gamma, ranges, jump, float(r.attrs.get("transient", 0.0)),
                          bool(r.attrs.get("completed")), str(results))  # fmt: skip


def with_measured(
    mission: Mission, m: MeasuredBounds, reading: str = "after_transient"
) -> tuple[Mission, list[str]]:
    """The mission with [autopilot] gamma_q, gamma_r, gamma_v from ``m``, and notes saying
    which reading was used and what the other one is."""
    if reading not in READINGS:
        raise MissionError(f"reading {reading!r}: expected one of {', '.join(READINGS)}")
    ap = dataclasses.replace(
        mission.autopilot,
        gamma_q=m.gamma["gamma_q"][reading],
        gamma_r=m.gamma["gamma_r"][reading],
        gamma_v=m.gamma["gamma_v"][reading],
    )
    label = {"after_transient": f"after the transient (t >= {m.transient:g} s)",
             "all_t": "over all t"}  # fmt: skip
    notes = [f"measured bounds from {m.source}; the verdict uses the reading {label[reading]}"]
    if not m.completed:
        notes.append("the measured flight did not complete: its bounds cover only its span")
    for g, unit in (("gamma_q", "rad/s"), ("gamma_r", "rad/s"), ("gamma_v", "m/s")):
        b = m.gamma[g]
        notes.append(
            f"measured {g}: {_show(b['all_t'])} {unit} over all t, "
            f"{_show(b['after_transient'])} {unit} after the transient"
        )
    return dataclasses.replace(mission, autopilot=ap), notes


def _show(x: float | None) -> str:
    return "-" if x is None else f"{x:.4g}"


def certify_measured(
    mission: Mission,
    results: str | os.PathLike[str],
    reading: str = "after_transient",
    route: str = "both",
    label: str | None = None,
) -> tuple[Mission, Certificate, MeasuredBounds]:
    """The certificate of ``mission`` with the bounds measured in a results file (``fleetcert
    certify --measured``): the mission with those bounds, its certificate (the readings in its
    notes) and the bounds. ``route`` as in ``certify_mission``; ``label`` names the results
    in the notes in place of their path."""
    from analysis.certify.certificate import certify_mission

    measured = read_measured(results, mission)
    if label is not None:
        measured = dataclasses.replace(measured, source=label)
    flown, notes = with_measured(mission, measured, reading)
    cert = certify_mission(
        flown,
        measured_speed_range=measured.speed_range,
        measured_speed_command_jump=measured.speed_command_jump,
        route=route,
    )
    cert.notes[:0] = notes
    return flown, cert, measured

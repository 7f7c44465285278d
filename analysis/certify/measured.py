"""Measured tracking bounds from a flight: gamma_q, gamma_r (2.15) and gamma_v (2.17), the
speed range for hypothesis (3.3) and the largest jump of the speed command (Sec. 4.2.2),
computed from the time histories of a results file of ``fleetcert simulate`` (never read from
its summary, which must agree with them) and put into the mission's [autopilot]. The file is
first checked as evidence of the mission's flight and, by default, the flight is replayed
(``analysis.certify.flight_record``).

The bounds are reported over all t and after the initial transient ([simulation].transient);
with saturated first seconds the bound over all t reaches the rate limit and rarely meets
(3.8), so the verdict uses the after-transient reading, the ultimate-boundedness reading of
Remark 4, unless ``reading="all_t"`` is asked for. Both readings are stated in the notes.
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from analysis.certify.flight_record import Replay
from analysis.engines.results import SimulationResults
from analysis.errors import MissionError
from analysis.missions.model import Mission

if TYPE_CHECKING:
    from analysis.certify.certificate import Certificate

READINGS = ("after_transient", "all_t")
GAMMAS = {"gamma_q": ("q_cmd", "q"), "gamma_r": ("r_cmd", "r"), "gamma_v": ("v_cmd", "v")}
"""Each tracking bound and the (command sent, plant output) pair it bounds."""


@dataclass(frozen=True)
class MeasuredBounds:
    """The worst values over the vehicles (and the configurations) of one results file."""

    gamma: dict[str, dict[str, float | None]]  # gamma_q/r/v -> {"all_t", "after_transient"}
    speed_range: dict[str, tuple[float, float]]  # vehicle -> (min v, max v)
    speed_command_jump: float | None
    transient: float
    source: str
    replay: Replay


def _worst(values: list[Any]) -> float | None:
    x = [v for v in values if v is not None]
    return max(x) if x else None


def _max(x: np.ndarray) -> float | None:
    return float(x.max()) if x.size else None


def history_bounds(
    r: SimulationResults, flying: list[str], transient: float, arrival: dict[str, float]
) -> list[dict[str, Any]]:
    """Per configuration, what the summary of a flight folds tick by tick
    (``analysis.engines.summary``), computed again from the recorded histories of the
    ``flying`` vehicles: gamma_q = max |q_cmd - q|, gamma_r = max |r_cmd - r| (2.15) and
    gamma_v = max |v_cmd - v| (2.17) over all t and over t >= ``transient``, the speed range,
    the largest tick-to-tick jump of the speed command, and the arrival times (2.4), when the
    virtual target crosses the abscissa ``arrival[name]`` (linear between ticks)."""
    after = r.time >= transient
    batch = r.attrs.get("configs") is not None
    out = []
    for b in range(r.attrs["configs"] if batch else 1):
        one = {v: {k: (a[b] if batch else a) for k, a in r.vehicle[v].items()} for v in flying}
        row: dict[str, Any] = {}
        for g, (cmd, meas) in GAMMAS.items():
            err = np.stack([np.abs(one[v][cmd] - one[v][meas]) for v in flying])
            row[g] = {"all_t": _max(err), "after_transient": _max(err[:, after])}
        v = np.stack([one[n]["v"] for n in flying])
        row["speed_range"] = [float(v.min()), float(v.max())]
        row["v"] = {n: (float(one[n]["v"].min()), float(one[n]["v"].max())) for n in flying}
        jumps = np.stack([np.abs(np.diff(one[n]["v_cmd"])) for n in flying])
        row["max_speed_command_jump"] = float(jumps.max()) if jumps.size else 0.0
        row["arrival_times"] = {n: _crossing(r.time, one[n]["ell"], arrival[n]) for n in flying}
        out.append(row)
    return out


def _crossing(t: np.ndarray, ell: np.ndarray, end: float) -> float | None:
    """The first time ell crosses ``end`` (ell[k-1] < end <= ell[k]), or None."""
    k = np.flatnonzero((ell[:-1] < end) & (end <= ell[1:]))
    if not k.size:
        return None
    j = int(k[0])
    return float(t[j] + (end - ell[j]) / (ell[j + 1] - ell[j]) * (t[j + 1] - t[j]))


def _disagreement(summary: dict[str, Any], per: list[dict[str, Any]]) -> str | None:
    """What the file's summary states that its histories do not give, or None."""
    runs = summary.get("per_config") or [summary]
    if not isinstance(runs, list) or len(runs) != len(per):
        return (
            f"it summarizes {len(runs) if isinstance(runs, list) else '?'} flights, not {len(per)}"
        )
    for b, (said, got) in enumerate(zip(runs, per, strict=True)):
        keys = [(g, k) for g in GAMMAS for k in READINGS]
        pairs = [(f"{g}.{k}", _get(said, g, k), got[g][k]) for g, k in keys]
        pairs += [("max_speed_command_jump", _get(said, "max_speed_command_jump"),
                   got["max_speed_command_jump"])]  # fmt: skip
        pairs += [(f"speed_range[{i}]", _get(said, "speed_range", i), got["speed_range"][i])
                  for i in (0, 1)]  # fmt: skip
        pairs += [(f"arrival_times.{n}", _get(said, "arrival_times", n), t)
                  for n, t in got["arrival_times"].items()]  # fmt: skip
        for name, x, y in pairs:
            if not _same(x, y):
                where = f"configuration {b}: " if len(per) > 1 else ""
                return f"{where}its summary says {name} = {x!r}, its histories give {y!r}"
    return None


def _get(d: Any, *keys: Any) -> Any:
    for k in keys:
        try:
            d = d[k]
        except (KeyError, IndexError, TypeError):
            return "(missing)"
    return d


def _same(x: Any, y: float | None) -> bool:
    if y is None or x is None:
        return x is None and y is None
    return isinstance(x, int | float) and math.isclose(float(x), y, rel_tol=1e-9, abs_tol=1e-12)


def read_measured(
    results: str | os.PathLike[str], mission: Mission, skip_replay: str = ""
) -> MeasuredBounds:
    """Bounds measured in ``results``, computed from its histories once the file is shown to
    be a complete flight of ``mission`` (``analysis.certify.flight_record``) whose summary
    agrees with them; the mission is then flown again and must give the same histories,
    unless ``skip_replay`` says why not."""
    from analysis.certify.flight_record import load_record, refused
    from analysis.certify.flight_record import replay as fly_again
    from analysis.engines.fleet import fleet_from_mission
    from analysis.engines.flight import arrival_abscissae

    fleet = fleet_from_mission(mission)
    r = load_record(results, mission, fleet)
    flying = [fleet.names[i] for i in fleet.flying]
    ends = dict(zip(fleet.names, arrival_abscissae(fleet), strict=True))
    per = history_bounds(r, flying, fleet.transient, ends)
    if not isinstance(r.summary, dict) or (why := _disagreement(r.summary, per)) is not None:
        raise refused(results, f"{why or 'it has no summary'}: the file was edited")
    engine = str(r.attrs["engine"])
    checked = Replay(engine, skipped=skip_replay) if skip_replay else fly_again(mission, r, results)
    gamma = {g: {k: _worst([c[g][k] for c in per]) for k in READINGS} for g in GAMMAS}
    ranges = {n: (min(c["v"][n][0] for c in per), max(c["v"][n][1] for c in per)) for n in flying}
    jump = _worst([c["max_speed_command_jump"] for c in per])
    return MeasuredBounds(gamma, ranges, jump, fleet.transient, str(results), checked)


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
    notes = [
        f"measured bounds from {m.source} (computed from its histories); the verdict uses the "
        f"reading {label[reading]}",
        f"the flight {m.replay.describe()}",
    ]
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
    skip_replay: str = "",
) -> tuple[Mission, Certificate, MeasuredBounds]:
    """The certificate of ``mission`` with the bounds measured in a results file (``fleetcert
    certify --measured``): the mission with those bounds, its certificate (the readings in its
    notes) and the bounds. ``route`` as in ``certify_mission``; ``label`` names the results
    in the notes in place of their path; ``skip_replay`` as in ``read_measured``."""
    from analysis.certify.certificate import certify_mission

    measured = read_measured(results, mission, skip_replay)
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

"""A results file as evidence of a flight (``certify --measured``, ``report --results``).

Nothing a results file says about itself is taken on trust. It is evidence of a mission's
flight only if:

- it is complete (``completed: true``) and of this mission: its sha256, and the set-up it
  declares (dt, t_final, transient, rate limit, the system structure, the vehicles in order)
  are the ones this mission gives;
- it holds every signal a flight records (:data:`VEHICLE_SIGNALS`, :data:`FLEET_SIGNALS`) for
  every vehicle, with their shapes, units and kinds;
- its time axis is exactly k dt for k = 0, ..., round(t_final / dt), the ticks of the flight;
- its values are finite: NaN only where a flight records no value (the plant signals of a
  virtual vehicle, the QoS estimate without a schedule), infinity nowhere.

The measured bounds are then computed from the histories (``analysis.certify.measured``) and
the file's summary must agree with them. Finally, unless the user says otherwise, the mission
is flown again (:func:`replay`) with the engine, configurations and seed the file names, and
every recorded signal must agree with the replay within ``REPLAY_RTOL (1 + max |x|)`` (integer
and flag signals exactly): flights are deterministic, so any edit of the histories, or another
flight relabelled as this one, is found.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from analysis.engines.results import ResultsError, SimulationResults, read_results
from analysis.errors import MissionError
from analysis.missions.model import Mission

if TYPE_CHECKING:
    from analysis.engines.fleet import Fleet

REPLAY_RTOL = 1e-6
"""Largest difference between a recorded signal and its replay, relative to 1 + max |x|."""

# Plant signals a virtual vehicle (no airframe) records as NaN (analysis.engines.flight).
_VIRTUAL_NAN = ("v", "q", "r", "q_c", "r_c", "v_c", "q_cmd", "r_cmd", "v_cmd", "p_F", "e_R",
                "Psi", "R_W_I")  # fmt: skip
_MAY_BE_NAN = ("mu_hat",)


class EvidenceError(MissionError):
    """A results file that cannot serve as evidence of the mission; the message says why."""


@dataclass(frozen=True)
class Replay:
    """The outcome of flying the mission again, or why it was not flown (``skipped``)."""

    engine: str
    worst: float = 0.0  # max over signals of max |recorded - replayed| / (1 + max |replayed|)
    signal: str = "-"  # where the worst deviation is
    skipped: str = ""
    tolerance: float = REPLAY_RTOL

    def describe(self) -> str:
        """One line for the certificate's notes, the front page and the traceability page."""
        if self.skipped:
            return f"was not replayed ({self.skipped})"
        where = f" (worst {self.worst:.2g}, {self.signal})" if self.worst > 0 else " exactly"
        return (f"was replayed with the {self.engine} engine: every recorded signal agrees "
                f"within {self.tolerance:g} (1 + max |x|){where}")  # fmt: skip


def refused(results: str | os.PathLike[str], why: str) -> EvidenceError:
    """The error of a results file that is no evidence of the mission's flight, and why."""
    return EvidenceError(f"--measured {results}: not evidence of this mission's flight: {why}")


def load_record(
    results: str | os.PathLike[str], mission: Mission, fleet: Fleet
) -> SimulationResults:
    """Read ``results`` and check it against ``mission`` and its ``fleet`` (the module
    docstring's list), or an EvidenceError that names the file and the first check it fails."""
    from analysis.engines.fleet import fleet_system
    from analysis.engines.simulate import ENGINES

    if not Path(results).is_file():
        raise EvidenceError(
            f"--measured {results}: no such results file; fly the mission first:"
            f" `fleetcert simulate {mission.file} -o {results}`"
        )
    try:
        r = read_results(results)
    except ResultsError as exc:
        raise EvidenceError(f"--measured {exc}") from None
    if r.attrs.get("mission_sha256") != fleet.mission_sha256:
        raise refused(
            results,
            f"it is a flight of a mission file with sha256 {r.attrs.get('mission_sha256')}, not "
            f"of {mission.file} (sha256 {fleet.mission_sha256}); fly this mission first",
        )
    if r.attrs.get("completed") is not True:
        raise refused(results, f"the flight did not complete ({r.attrs.get('reason') or '-'})")
    declared = {"dt": fleet.dt, "t_final": fleet.t_final, "transient": fleet.transient,
                "rate_limit": fleet.setup.rate_limit}  # fmt: skip
    for key, want in declared.items():
        got = r.attrs.get(key)
        if not (isinstance(got, int | float) and float(got) == float(want)):
            raise refused(results, f"{key} is {got!r}, the mission gives {want!r}")
    engine, seed = r.attrs.get("engine"), r.attrs.get("seed", 0)
    if engine not in ENGINES:
        raise refused(results, f"engine {engine!r}, expected one of {', '.join(ENGINES)}")
    if not (type(seed) is int and seed >= 0):
        raise refused(results, f"seed {seed!r}, expected a non-negative integer")
    try:
        system = json.loads(str(r.attrs.get("system")))
    except ValueError:
        system = None
    if system != fleet_system(fleet):
        raise refused(results, "its system structure (models, connections) is not the mission's")
    if r.attrs.get("mission") != mission.info.name:
        raise refused(results, f"it names the mission {r.attrs.get('mission')!r}, not "
                               f"{mission.info.name!r}")  # fmt: skip
    if r.vehicles != fleet.names:
        raise refused(results, f"its vehicles {list(r.vehicles)} are not {list(fleet.names)}")
    problem = _problem(r, fleet.setup.virtual, fleet.ticks, fleet.dt)
    if problem is not None:
        raise refused(results, problem)
    return r


def _problem(r: SimulationResults, virtual: np.ndarray, ticks: int, dt: float) -> str | None:
    """The first thing that makes the histories of ``r`` unlike a complete flight's, or None."""
    from analysis.engines.flight import FLEET_SIGNALS, VEHICLE_SIGNALS

    configs = r.attrs.get("configs")
    if configs is not None and not (isinstance(configs, int) and configs >= 1):
        return f"configs is {configs!r}, expected a positive integer or none"
    rows = ticks + 1
    if r.time.shape != (rows,) or not np.array_equal(r.time, np.arange(rows) * dt):
        return (f"its time axis is not the flight's {rows} ticks k dt, k = 0..{ticks} "
                f"({r.time.shape[0]} rows, {_first_last(r.time)})")  # fmt: skip
    batch = () if configs is None else (configs,)
    scopes = [(f"vehicle {v!r}", r.vehicle[v], VEHICLE_SIGNALS, bool(virtual[i]))
              for i, v in enumerate(r.vehicles)]  # fmt: skip
    for where, arrays, signals, is_virtual in [*scopes, ("fleet", r.fleet, FLEET_SIGNALS, False)]:
        names = {s.name for s in signals}
        if arrays.keys() != names:
            missing, extra = sorted(names - arrays.keys()), sorted(arrays.keys() - names)
            return f"{where}: signals missing {missing}, unknown {extra}"
        for s in signals:
            a, kind, shape = arrays[s.name], np.dtype(s.dtype).kind, (*batch, rows, *s.shape)
            if a.shape != shape or a.dtype.kind != kind:
                return (f"{where}: signal {s.name!r} is {a.shape} of kind {a.dtype.kind!r}, a "
                        f"flight records {shape} of kind {kind!r}")  # fmt: skip
            if r.units.get(s.name) != s.unit:
                return f"signal {s.name!r}: unit {r.units.get(s.name)!r}, expected {s.unit!r}"
            if kind != "f":
                continue
            if is_virtual and s.name in _VIRTUAL_NAN:
                if not np.isnan(a).all():
                    return f"{where}: {s.name!r} of a virtual vehicle must be NaN (no airframe)"
            elif np.isinf(a).any() or (s.name not in _MAY_BE_NAN and np.isnan(a).any()):
                bad = a.reshape(-1)[int(np.argmax(~np.isfinite(a.reshape(-1))))]
                return f"{where}: signal {s.name!r} is not finite (value {bad})"
    return None


def _first_last(t: np.ndarray) -> str:
    return f"{t[0]:.6g} to {t[-1]:.6g} s" if t.size else "no rows"


def replay(mission: Mission, r: SimulationResults, results: str | os.PathLike[str]) -> Replay:
    """Fly ``mission`` again as the file ``r`` (read from ``results``) says it was flown and
    compare every recorded signal, or an EvidenceError naming the first that differs."""
    engine = str(r.attrs.get("engine"))
    configs, seed = r.attrs.get("configs"), r.attrs.get("seed", 0)
    again = _fly(mission, engine, configs, seed)
    worst, where = 0.0, "-"
    pairs = [
        (f"{v}.{k}", a, again.vehicle[v][k]) for v in r.vehicles for k, a in r.vehicle[v].items()
    ]
    pairs += [(f"fleet.{k}", a, again.fleet[k]) for k, a in r.fleet.items()]
    for name, a, b in pairs:
        dev = _deviation(a, b)
        if not dev <= REPLAY_RTOL:
            t = _first_difference(a, b, r.time)
            raise refused(
                results,
                f"its {name} differs from a replay of the mission ({engine} engine"
                f"{'' if configs is None else f', {configs} configurations, seed {seed}'}) by "
                f"{dev:.3g} (1 + max |x|) from t = {t:g} s, above {REPLAY_RTOL:g}: the "
                f"histories were edited, or recorded by another fleetcert "
                f"(file: {r.attrs.get('fleetcert_commit') or r.attrs.get('fleetcert_version')})",
            )
        if dev > worst:
            worst, where = dev, name
    key = _summary_difference(r.summary, again.summary)
    if key is not None:
        raise refused(results, f"its summary's {key} is not that of a replay of the mission")
    return Replay(engine, worst, where)


_UNREPLAYED = ("timing", "tool")  # how long the run took and what ran it: not of the flight


def _summary_difference(said: Any, got: Any, key: str = "") -> str | None:
    """The first key where the summary ``said`` differs from the replay's ``got`` (numbers
    within REPLAY_RTOL (1 + |x|)), or None."""
    if isinstance(got, dict):
        if not isinstance(said, dict) or said.keys() != got.keys():
            return key or "keys"
        for k in got:
            if not key and k in _UNREPLAYED:
                continue
            found = _summary_difference(said[k], got[k], f"{key}.{k}" if key else str(k))
            if found is not None:
                return found
        return None
    if isinstance(got, list):
        if not isinstance(said, list) or len(said) != len(got):
            return key
        for i, (x, y) in enumerate(zip(said, got, strict=True)):
            found = _summary_difference(x, y, f"{key}[{i}]")
            if found is not None:
                return found
        return None
    if isinstance(got, float) and not isinstance(said, bool) and isinstance(said, int | float):
        return None if abs(said - got) <= REPLAY_RTOL * (1 + abs(got)) else key
    return None if type(said) is type(got) and said == got else key


def _deviation(a: np.ndarray, b: np.ndarray) -> float:
    """max |a - b| / (1 + max |b|) over the finite entries; inf when shapes, kinds or the
    places of NaN differ, or a flag differs."""
    if a.shape != b.shape:
        return math.inf
    if a.dtype.kind != "f" or b.dtype.kind != "f":
        return 0.0 if np.array_equal(a, b) else math.inf
    nan = np.isnan(b)
    if not np.array_equal(np.isnan(a), nan):
        return math.inf
    if nan.all():
        return 0.0
    fa, fb = a[~nan], b[~nan]
    return float(np.max(np.abs(fa - fb)) / (1.0 + np.max(np.abs(fb))))


def _first_difference(a: np.ndarray, b: np.ndarray, time: np.ndarray) -> float:
    """The first recorded time at which ``a`` and ``b`` differ at all (NaN-aware)."""
    if a.shape != b.shape:
        return float(time[0])
    same = (a == b) | (np.isnan(a) & np.isnan(b)) if a.dtype.kind == "f" else a == b
    axis = 0 if a.ndim == len(time.shape) or a.shape[0] == time.shape[0] else 1
    rows = np.moveaxis(~same, axis, 0).reshape(time.shape[0], -1).any(axis=1)
    return float(time[int(np.argmax(rows))]) if rows.any() else float(time[0])


_REPLAYS: dict[tuple[Any, ...], SimulationResults] = {}


def _fly(mission: Mission, engine: str, configs: Any, seed: Any) -> SimulationResults:
    """The histories of the flight, flown into a temporary file and read back (kept for the
    process: a flight is deterministic, so a second check of the same flight reads them)."""
    from analysis.engines.simulate import simulate
    from analysis.fmu.build import sha256_file

    key = (sha256_file(Path(mission.file)), str(mission.file), engine, configs, seed)
    if key not in _REPLAYS:
        with tempfile.TemporaryDirectory(prefix="fleetcert-replay-") as folder:
            out = Path(folder) / "replay.npz"
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # the original run gave them already
                run = simulate(mission, engine=engine, output=out, configs=configs, seed=seed)
            if not run.result.completed:
                raise EvidenceError(
                    f"the replay of {mission.file} stopped at t = {run.result.t_stop:g} s: "
                    f"{run.result.reason}"
                )
            if len(_REPLAYS) >= 4:  # a few flights kept: a process checks one or two
                del _REPLAYS[next(iter(_REPLAYS))]
            _REPLAYS[key] = read_results(out)
    return _REPLAYS[key]

"""``simulate``: fly a mission with the batch engine or the FMU co-simulation master, record
the time histories and return the summary of ``fleetcert simulate --json``."""

from __future__ import annotations

import json
import math
import os
import platform
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NoReturn

from analysis import interrupts, provenance
from analysis.engines.batch import BatchPlant, plant_parameters
from analysis.engines.dispersions import Configurations, draw, nominal
from analysis.engines.fleet import Fleet, fleet_from_mission, fleet_system, with_builtin_models
from analysis.engines.flight import FLEET_SIGNALS, VEHICLE_SIGNALS, FlightResult, Plant, fly
from analysis.engines.results import SUFFIXES, ResultsWriter
from analysis.engines.summary import spread_statistics
from analysis.errors import MissionError
from analysis.memory_budget import check_disk, check_memory, flight_bytes, results_bytes
from analysis.missions.model import Mission

ENGINES = ("batch", "fmu")
INTERRUPTED = "interrupted (Ctrl-C)"


@dataclass
class SimulationRun:
    """A finished (or stopped) flight: the fleet, its configurations and the result."""

    fleet: Fleet
    configs: Configurations
    result: FlightResult
    engine: str
    output: Path | None

    def summary(self) -> dict[str, Any]:
        """The JSON summary: per-vehicle results (per configuration with ``--configs``)."""
        names = self.fleet.names
        per = self.result.summary.per_config(names)
        out: dict[str, Any] = {
            "tool": provenance.tool(),
            "mission": self.fleet.mission.info.name,
            "engine": self.engine,
            "completed": self.result.completed,
            "reason": self.result.reason,
            "t_stop": self.result.t_stop,
            "t_final": self.fleet.t_final,
            "dt": self.fleet.dt,
            "transient": self.fleet.transient,
            "tracking_bounds_use": "commands sent (saturated) against the plant's rates and "
            "speed; 'all_t' over the whole run, 'after_transient' over t >= transient",
            "timing": self.result.timing,
            "mission_sha256": self.fleet.mission_sha256,
        }
        if self.configs.is_nominal:
            out.update(per[0])
        else:
            out["configs"] = self.configs.count
            out["seed"] = self.configs.seed
            out["per_config"] = per
            out["statistics"] = {
                key: spread_statistics(per, key)
                for key in (
                    "arrival_spread",
                    "final_coordination_error",
                    "min_separation",
                    "max_p_F_after_transient",
                    "max_speed",
                )
            }
        return out


def _writer(path: Path, fleet: Fleet, engine: str, configs: Configurations) -> ResultsWriter:
    attrs: dict[str, str | float | int | bool] = {
        "mission": fleet.mission.info.name,
        "mission_file": str(fleet.mission.file),
        "mission_sha256": fleet.mission_sha256,
        "engine": engine,
        "dt": fleet.dt,
        "t_final": fleet.t_final,
        "transient": fleet.transient,
        "rate_limit": fleet.setup.rate_limit,
        "platform": platform.platform(),
        "fleetcert_version": provenance.tool()["version"],
        "fleetcert_commit": provenance.tool()["commit"],
        "system": json.dumps(fleet_system(fleet)),
    }
    if configs.seed is not None:
        attrs["seed"] = configs.seed
    return ResultsWriter(
        path,
        vehicles=fleet.names,
        vehicle_signals=VEHICLE_SIGNALS,
        fleet_signals=FLEET_SIGNALS,
        attrs=attrs,
        configs=None if configs.is_nominal else configs.count,
    )


def results_file_bytes(fleet: Fleet, configs: int, path: Path) -> int:
    """Bytes of the time histories of ``fleet`` flown for ``configs`` configurations in the
    results file ``path`` (its suffix gives the format)."""
    return results_bytes(
        fleet.ticks,
        fleet.n,
        configs,
        [s.shape for s in VEHICLE_SIGNALS],
        [s.shape for s in FLEET_SIGNALS],
        SUFFIXES.get(path.suffix.lower(), "hdf5"),
    )


def check_resources(
    fleet: Fleet, configs: int, output: Path | None, max_memory: int | None = None
) -> None:
    """A ResourceError before any allocation when the flight's per-tick arrays (and the time
    histories a CSV or npz file keeps until it is written) exceed the memory cap, or the
    results file exceeds the free space of its folder."""
    fmt = SUFFIXES.get(output.suffix.lower()) if output is not None else None
    kept = 0
    if output is not None and fmt in ("csv", "npz"):
        kept = results_file_bytes(fleet, configs, output.with_suffix(".npz"))
    values = sum(math.prod(s.shape) for s in VEHICLE_SIGNALS)
    need = flight_bytes(
        fleet.ticks, configs, fleet.schedule is not None, kept, 3 if fmt == "csv" else 2
    )
    check_memory(
        need,
        f"t_final = {fleet.t_final:g} s at dt = {fleet.dt:g} s gives {fleet.ticks:.3g} ticks x "
        f"{configs} configuration(s) x {fleet.n} vehicle(s)"
        + (f" x {values} recorded values (kept in memory for the {fmt} file)" if kept else ""),
        "raise dt, shorten t_final, fly fewer --configs"
        + (" or write a .h5 file (written as it flies)" if kept else ""),
        max_memory,
    )
    if output is not None:
        check_disk("-o", output, results_file_bytes(fleet, configs, output))


def simulate(
    mission: Mission,
    *,
    engine: str | None = None,
    output: str | os.PathLike[str] | None = None,
    configs: int | None = None,
    seed: int = 0,
    isolate: bool | None = None,
    progress: Callable[[float], None] | None = None,
    law: str | None = None,
    compiling: Callable[[], None] | None = None,
    only: int | None = None,
    max_memory: int | None = None,
) -> SimulationRun:
    """Fly ``mission`` (built by ``load_mission``) and record it to ``output`` (.h5/.csv/.npz).

    ``engine`` defaults to [simulation].engine. ``configs`` draws that many dispersed
    configurations from [dispersions] with ``seed`` (batch engine only). ``isolate`` forces
    (True) or forbids (False) the isolated FMU runner; by default FMUs that fleetcert built
    from models/ run in-process and any other FMU isolated. ``compiling`` is called when the
    flight kernels take long to compile (``fly``). ``only`` flies configuration ``only`` of
    the ``configs`` drawn, alone (the same initial state and schedule as in the whole draw).
    ``max_memory`` (bytes) caps the estimated memory of the flight (default: half the
    available memory; ``check_resources``).
    """
    sim = mission.simulation
    assert sim is not None
    engine = engine or sim.engine
    if engine not in ENGINES:
        raise MissionError(f"engine {engine!r}: expected one of {', '.join(ENGINES)}")
    fleet = fleet_from_mission(mission, law=law)
    if configs is not None and engine != "batch":
        raise MissionError("--configs runs on the batch engine (--engine batch)")
    out_path = Path(output) if output is not None else None
    check_resources(fleet, configs or 1, out_path, max_memory)
    cfg = draw(fleet, configs, seed) if configs is not None else nominal(fleet)
    if only is not None:
        if configs is None or not 0 <= only < configs:
            raise MissionError(f"configuration {only}: expected 0 <= k < --configs ({configs})")
        cfg = cfg.subset(only, only + 1)
    plant: Plant
    if engine == "batch":
        vendor = [
            f"{n} ({m})"
            for n, m in zip(fleet.names, fleet.models, strict=True)
            if m not in ("builtin", "virtual")
        ]
        if vendor:
            warnings.warn(
                "the batch engine flies the built-in model in place of the FMUs of "
                + ", ".join(vendor)
                + "; use --engine fmu to fly them",
                stacklevel=2,
            )
        fleet = with_builtin_models(fleet)
        plant = BatchPlant(plant_parameters(fleet))
    else:
        from analysis.engines.cosim import fmu_plant

        plant = fmu_plant(fleet, isolate=isolate)
    writer = _writer(out_path, fleet, engine, cfg) if out_path is not None else None
    try:
        result = fly(fleet, plant, cfg, writer=writer, progress=progress, compiling=compiling)
    except KeyboardInterrupt:
        _interrupted(writer)
    except BaseException as exc:
        if writer is not None:
            writer.close(completed=False, reason=f"{type(exc).__name__}: {exc}")
        raise
    run = SimulationRun(fleet, cfg, result, engine, out_path)
    if result.reason == INTERRUPTED or not result.completed and interrupts.requested():
        _interrupted(writer, run)  # also a Ctrl-C that an FMU's runner saw first
    if writer is not None:
        writer.close(completed=result.completed, reason=result.reason, summary=run.summary())
    return run


def _interrupted(writer: ResultsWriter | None, run: SimulationRun | None = None) -> NoReturn:
    """End a flight that Ctrl-C stopped: keep what it recorded in a file that says so (with
    the summary of ``run``), or, when it recorded nothing, leave the old file as it was; an
    Interrupted that says which."""
    with interrupts.deferred(drop=True):
        if writer is None:
            raise interrupts.Interrupted()
        if writer.t_last < 0:
            writer.discard()
            raise interrupts.Interrupted(f"; nothing was recorded, {writer.path} is as it was")
        reason = f"{INTERRUPTED} at t = {writer.t_last:.6g} s"
        summary = None
        if run is not None:
            run.result.reason = reason
            summary = run.summary()
        writer.close(completed=False, reason=reason, summary=summary)
        kept = f"; partial results up to t = {writer.t_last:.6g} s in {writer.path}"
        raise interrupts.Interrupted(kept)

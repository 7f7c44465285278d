"""Monte Carlo campaigns of Section 6.2: every configuration drawn from the mission's
[dispersions] (initial conditions, switching schedules) is run under every coordination law;
for each run, the time for ||zeta|| (4.6) to enter its 0.1 band; the times of the Chapter 6
laws normalized by those of the basic PI law and fitted with a GEV distribution (Table 6.1).

The band is timed on the coordination dynamics at the kinematic level
(:mod:`analysis.campaigns.kinematic`: ideal path following from each vehicle's projection on
its path, the law's saturated speed command tracked exactly), the closed loop (4.7) whose
convergence Sec. 6.2 compares. With ``flights`` every configuration also flies every law in
the batch engine, giving the flown time to the band, final coordination error and arrival
spread; the flown ||zeta|| also carries the speed-tracking error e_v of (4.13).

Tasks and results are plain data (picklable), so chunks run on any
``concurrent.futures.Executor``: local processes by default, a Dask cluster through
``Client(address).get_executor()``.
"""

from __future__ import annotations

import concurrent.futures as cf
import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from analysis.campaigns.gev import gev_fit
from analysis.campaigns.kinematic import coordination_convergence
from analysis.campaigns.pool import local_pool, stop
from analysis.campaigns.store import CampaignStore
from analysis.engines.batch import BatchPlant, plant_parameters
from analysis.engines.dispersions import draw
from analysis.engines.fleet import LAWS, Fleet, fleet_from_mission
from analysis.engines.flight import fly
from analysis.errors import MissionError
from analysis.fmu.build import sha256_file
from analysis.memory_budget import campaign_bytes, check_memory
from analysis.missions import Mission, load_mission

CHUNK = 64
"""Configurations per chunk (one batch-engine flight per law): 16 chunks for 1024
configurations, so that the last chunks keep both workers of a 2-core machine busy to the end
(with 128, one worker could idle for most of a chunk)."""

LAW_NAMES = {"basic": "pi", "hybrid": "hybrid", "edge": "edge", "partial": "partial",
             "full": "full"}  # fmt: skip
"""Campaign law names (Sec. 6.2: basic, hybrid, edge snapping) -> the engine's laws."""

THESIS_TABLE_6_1 = {
    "hybrid": {"location": 0.3925, "scale": 0.0583, "shape": 0.0152, "mean": 0.4270,
               "variance": 0.0058},
    "edge": {"location": 0.3967, "scale": 0.0763, "shape": 0.4656, "mean": 0.5051,
             "variance": 0.3021},
}  # fmt: skip
"""Table 6.1 of the thesis: GEV fits of the normalized convergence times (1024 configurations)."""


@dataclass(frozen=True)
class ChunkTask:
    """Configurations [start, stop) of the draw (mission, configs, seed), run with ``laws``
    (and flown in the batch engine with ``flights``)."""

    mission_file: str
    configs: int
    seed: int
    start: int
    stop: int
    laws: tuple[str, ...]
    index: int
    flights: bool = True


@lru_cache(maxsize=2)
def _mission(mission_file: str, sha256: str) -> Mission:
    """The mission of a file with these contents (``sha256``), read once per process."""
    return load_mission(mission_file)


@lru_cache(maxsize=8)
def _law_fleet(mission_file: str, sha256: str, law: str) -> Fleet:
    """The fleet flying the campaign law ``law``, built once per process for a mission file's
    contents: a worker runs many chunks of one campaign."""
    return fleet_from_mission(_mission(mission_file, sha256), law=LAW_NAMES[law])


CHUNK_QUANTITIES = ("convergence", "entered")
FLIGHT_QUANTITIES = ("flight_convergence", "final_error", "arrival_spread")
"""The quantities of a chunk per law (:func:`run_chunk`), and those its flights add."""


def run_chunk(task: ChunkTask) -> dict[str, np.ndarray]:
    """Run one chunk with every law; arrays (stop - start,) per law and quantity:
    ``convergence`` (kinematic level), ``entered`` (the band was entered before the end
    of the run) and, with flights, ``flight_convergence``,
    ``final_error`` and ``arrival_spread`` of the batch-engine flights. The configurations
    (initial conditions, schedules) are drawn once: they do not depend on the law."""
    sha = sha256_file(Path(task.mission_file))
    fleets = [_law_fleet(task.mission_file, sha, law) for law in task.laws]
    cfg = draw(fleets[0], task.configs, task.seed, part=(task.start, task.stop))
    params = plant_parameters(fleets[0]) if task.flights else None
    out: dict[str, np.ndarray] = {}
    for law, fleet in zip(task.laws, fleets, strict=True):
        out[f"{law}/convergence"] = t = coordination_convergence(fleet, cfg)
        out[f"{law}/entered"] = t < fleet.ticks * fleet.dt
        if params is None:
            continue
        res = fly(fleet, BatchPlant(params), cfg, extremes=False)
        if not res.completed:
            raise MissionError(f"chunk {task.index}, law {law}: {res.reason}")
        outcome = res.summary.coordination()
        out[f"{law}/flight_convergence"] = outcome["zeta_convergence_time"]
        out[f"{law}/final_error"] = outcome["final_coordination_error"]
        out[f"{law}/arrival_spread"] = outcome["arrival_spread"]
    return out


def chunk_problem(task: ChunkTask, arrays: dict[str, np.ndarray]) -> str | None:
    """What makes ``arrays`` unfit to be the result of ``task`` (None: nothing): other
    quantities than :func:`run_chunk` gives, another type, or non-finite values (only an
    arrival spread may be NaN: not every vehicle arrived)."""
    names = CHUNK_QUANTITIES + (FLIGHT_QUANTITIES if task.flights else ())
    expected = {f"{law}/{q}" for law in task.laws for q in names}
    if set(arrays) != expected:
        return f"holds {', '.join(sorted(arrays))}; expected {', '.join(sorted(expected))}"
    for key, x in arrays.items():
        if x.dtype.kind != ("b" if key.endswith("/entered") else "f"):
            return f"{key} is of type {x.dtype}"
        bad = np.isinf(x) if key.endswith("/arrival_spread") else ~np.isfinite(x)
        if np.any(bad):
            return f"{key} holds {int(np.sum(bad))} non-finite values"
    return None


@dataclass
class CampaignResult:
    """Per-law arrays over all configurations and the statistics table."""

    laws: tuple[str, ...]
    arrays: dict[str, np.ndarray]
    configs: int
    seed: int
    table: dict[str, dict[str, Any]] = field(default_factory=dict)

    def normalized(self) -> dict[str, np.ndarray]:
        """Per law other than the basic one, its times over the basic law's (configurations
        whose basic run starts inside the band are left out)."""
        base = self.arrays.get("basic/convergence")
        if base is None:
            return {}
        ok = base > 0
        return {law: self.arrays[f"{law}/convergence"][ok] / base[ok]
                for law in self.laws if law != "basic"}  # fmt: skip

    def configurations(self) -> list[dict[str, Any]]:
        """Per configuration: its index and, per law, the time to the band (s) and, if the
        basic law ran, that time over the basic law's (None when the basic run starts in it)."""
        base = self.arrays.get("basic/convergence")
        out = []
        for b in range(self.configs):
            times = {law: float(self.arrays[f"{law}/convergence"][b]) for law in self.laws}
            row: dict[str, Any] = {"index": b, "times_s": times}
            if base is not None:
                row["normalized"] = {law: (t / float(base[b]) if base[b] > 0 else None)
                                     for law, t in times.items() if law != "basic"}  # fmt: skip
            out.append(row)
        return out

    def statistics(self) -> dict[str, dict[str, Any]]:
        """Mean/std of the convergence times per law, how many runs never entered the band
        (their time is the end of the run), the flights' mean time if flown and, normalized by
        the basic law's (configurations whose basic run starts inside the band are left out),
        the GEV fit in the columns of Table 6.1 (location, scale, shape xi, mean, variance)
        with 95% confidence intervals (:func:`analysis.campaigns.gev.gev_fit`) beside the
        thesis's. ``mle_regular``: xi > -1/2, where the maximum-likelihood fit has its usual
        properties (Smith 1985); below it (e.g. a bimodal sample) the fitted parameters
        describe the sample poorly, there are no intervals, and the sample mean is the number
        to read."""
        table: dict[str, dict[str, Any]] = {}
        normalized = self.normalized()
        for law in self.laws:
            t = self.arrays[f"{law}/convergence"]
            entered = self.arrays[f"{law}/entered"]
            row: dict[str, Any] = {"mean_s": float(t.mean()), "std_s": float(t.std()),
                                   "max_s": float(t.max()),
                                   "not_entered": int(np.sum(~entered))}  # fmt: skip
            flown = self.arrays.get(f"{law}/flight_convergence")
            if flown is not None:  # the batch-engine flights: ||zeta|| with e_v (4.13)
                row["flight_mean_s"] = float(flown.mean())
            if law in normalized:
                x = normalized[law]
                row["normalized_mean"] = float(x.mean())
                row["normalized_above_1"] = int(np.sum(x > 1.0))
                if x.size >= 10 and np.ptp(x) > 0:
                    row |= gev_fit(x)
                if law in THESIS_TABLE_6_1:
                    row["thesis"] = THESIS_TABLE_6_1[law]
            table[law] = row
        self.table = table
        return table


def _tasks(
    mission_file: str, configs: int, seed: int, laws: tuple[str, ...], chunk: int, flights: bool
) -> list[ChunkTask]:
    bounds = [(k * chunk, min(configs, (k + 1) * chunk)) for k in range(math.ceil(configs / chunk))]
    return [
        ChunkTask(mission_file, configs, seed, a, b, laws, k, flights)
        for k, (a, b) in enumerate(bounds)
    ]


def run_campaign(
    mission_file: str | os.PathLike[str],
    configs: int,
    seed: int,
    laws: Sequence[str] = ("basic", "hybrid", "edge"),
    *,
    store: str | os.PathLike[str] | None = None,
    executor: cf.Executor | None = None,
    chunk: int = CHUNK,
    progress: Callable[[int], None] | None = None,
    flights: bool = True,
    max_memory: int | None = None,
) -> CampaignResult:
    """Run ``configs`` configurations drawn with ``seed`` under every law, chunk by chunk: the
    kinematic coordination dynamics and, with ``flights``, batch-engine flights.

    With ``store``, finished chunks are saved as they arrive and an existing store of the same
    campaign (mission sha256, seed, laws, configs, chunk) is resumed, every stored chunk
    verified (:mod:`analysis.campaigns.store`: one that fails is named in a StoreWarning and
    run again); another campaign's store is refused. An interrupted campaign (Ctrl-C) stops
    its workers at once and keeps the chunks already stored. ``executor`` runs the chunks
    (default: local processes, one per core); ``progress`` receives the number of
    configurations done. ``max_memory`` (bytes) caps the
    estimated memory of the campaign (default: half the available memory).
    """
    laws = tuple(laws)
    bad = [law for law in laws if law not in LAW_NAMES]
    if bad or not laws:
        raise MissionError(f"--laws {','.join(laws)}: expected some of {', '.join(LAW_NAMES)}")
    if configs < 1 or chunk < 1:
        raise MissionError(f"--configs {configs}, --chunk {chunk}: expected positive numbers")
    path = os.fspath(mission_file)
    mission = load_mission(path)  # validates the mission before any work
    fleet = fleet_from_mission(mission)
    if not mission.dispersions:
        raise MissionError(f"{path}: a campaign draws from [dispersions]; the mission has none")
    workers = (os.cpu_count() or 1) if executor is None else 1
    check_memory(
        campaign_bytes(configs, fleet.n, len(laws), chunk, fleet.ticks, workers),
        f"--configs {configs} x {fleet.n} vehicles x {len(laws)} law(s) (chunks of {chunk}, "
        f"{fleet.ticks} ticks each)",
        "run fewer --configs (several campaigns with other --seed)",
        max_memory,
    )
    assert all(LAW_NAMES[law] in LAWS for law in laws)
    manifest = {"mission_sha256": sha256_file(mission.file), "seed": seed, "laws": list(laws),
                "configs": configs, "chunk": chunk, "flights": flights}  # fmt: skip
    st = CampaignStore(store, manifest) if store is not None else None
    tasks = _tasks(path, configs, seed, laws, chunk, flights)
    results: dict[int, dict[str, np.ndarray]] = {}
    if st is not None:
        rows = [t.stop - t.start for t in tasks]
        results = st.load(rows, lambda k, arrays: chunk_problem(tasks[k], arrays))
    done = sum(tasks[k].stop - tasks[k].start for k in results)
    if progress is not None:
        progress(done)
    todo = [t for t in tasks if t.index not in results]
    own = executor is None
    ex = executor or local_pool()
    try:
        futures = {ex.submit(run_chunk, t): t for t in todo}
        for fut in cf.as_completed(futures):
            t = futures[fut]
            arrays = fut.result()
            results[t.index] = arrays
            if st is not None:
                st.save(t.index, arrays)
            done += t.stop - t.start
            if progress is not None:
                progress(done)
    except BaseException:
        if own:
            stop(ex)
        raise
    if own:
        ex.shutdown()
    keys = results[0].keys()
    arrays = {k: np.concatenate([results[i][k] for i in range(len(tasks))]) for k in keys}
    out = CampaignResult(laws, arrays, configs, seed)
    out.statistics()
    return out

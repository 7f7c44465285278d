"""Monte Carlo campaigns of Section 6.2: every configuration drawn from the mission's
[dispersions] (initial conditions, switching schedules) flies every coordination law in the
batch engine; for each run, the time for ||zeta|| (4.6) to enter its 0.1 band; the times of the
Chapter 6 laws normalized by those of the basic PI law and fitted with a GEV distribution
(Table 6.1).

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
from typing import Any

import numpy as np

from analysis.campaigns.store import CampaignStore
from analysis.engines.batch import BatchPlant, plant_parameters
from analysis.engines.dispersions import draw
from analysis.engines.fleet import LAWS, fleet_from_mission
from analysis.engines.flight import fly
from analysis.errors import MissionError
from analysis.fmu.build import sha256_file
from analysis.missions import load_mission

CHUNK = 128
"""Configurations per chunk (one batch-engine flight per law)."""

LAW_NAMES = {"basic": "pi", "hybrid": "hybrid", "edge": "edge", "partial": "partial",
             "full": "full"}  # fmt: skip
"""Campaign law names (Sec. 6.2: basic, hybrid, edge snapping) -> the engine's laws."""


@dataclass(frozen=True)
class ChunkTask:
    """Configurations [start, stop) of the draw (mission, configs, seed), flown with ``laws``."""

    mission_file: str
    configs: int
    seed: int
    start: int
    stop: int
    laws: tuple[str, ...]
    index: int


def run_chunk(task: ChunkTask) -> dict[str, np.ndarray]:
    """Fly one chunk with every law; arrays (stop - start,) per law and quantity."""
    mission = load_mission(task.mission_file)
    out: dict[str, np.ndarray] = {}
    for law in task.laws:
        fleet = fleet_from_mission(mission, law=LAW_NAMES[law])
        cfg = draw(fleet, task.configs, task.seed).subset(task.start, task.stop)
        res = fly(fleet, BatchPlant(plant_parameters(fleet)), cfg)
        if not res.completed:
            raise MissionError(f"chunk {task.index}, law {law}: {res.reason}")
        per = res.summary.per_config(fleet.names)
        out[f"{law}/convergence"] = np.array([c["zeta_convergence_time"] for c in per])
        out[f"{law}/final_error"] = np.array([c["final_coordination_error"] for c in per])
        spread = [c["arrival_spread"] for c in per]
        out[f"{law}/arrival_spread"] = np.array([np.nan if x is None else x for x in spread])
    return out


@dataclass
class CampaignResult:
    """Per-law arrays over all configurations and the statistics table."""

    laws: tuple[str, ...]
    arrays: dict[str, np.ndarray]
    configs: int
    seed: int
    table: dict[str, dict[str, Any]] = field(default_factory=dict)

    def statistics(self) -> dict[str, dict[str, Any]]:
        """Mean/std of the convergence times per law and, normalized by the basic law's, the
        GEV fit (location mu, scale sigma, shape xi of scipy's genextreme with c = -xi) and
        its mean, as Table 6.1."""
        from scipy.stats import genextreme

        table: dict[str, dict[str, Any]] = {}
        base = self.arrays.get("basic/convergence")
        for law in self.laws:
            t = self.arrays[f"{law}/convergence"]
            row: dict[str, Any] = {"mean_s": float(t.mean()), "std_s": float(t.std()),
                                   "max_s": float(t.max())}  # fmt: skip
            if base is not None and law != "basic":
                ok = base > 0
                x = t[ok] / base[ok]
                row["normalized_mean"] = float(x.mean())
                row["normalized_above_1"] = int(np.sum(x > 1.0))
                if x.size >= 10 and np.ptp(x) > 0:
                    c, loc, scale = genextreme.fit(x)
                    row["gev"] = {"mu": float(loc), "sigma": float(scale), "xi": float(-c),
                                  "mean": float(genextreme.mean(c, loc, scale))}  # fmt: skip
            table[law] = row
        self.table = table
        return table


def _tasks(mission_file: str, configs: int, seed: int, laws: tuple[str, ...], chunk: int):
    n_chunks = math.ceil(configs / chunk)
    return [
        ChunkTask(mission_file, configs, seed, k * chunk, min(configs, (k + 1) * chunk), laws, k)
        for k in range(n_chunks)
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
) -> CampaignResult:
    """Fly ``configs`` configurations drawn with ``seed`` under every law, chunk by chunk.

    With ``store``, finished chunks are saved as they arrive and an existing store of the same
    campaign (mission sha256, seed, laws, configs, chunk) is resumed; another campaign's store
    is refused. ``executor`` runs the chunks (default: local processes, one per core);
    ``progress`` receives the number of configurations done.
    """
    laws = tuple(laws)
    bad = [law for law in laws if law not in LAW_NAMES]
    if bad or not laws:
        raise MissionError(f"--laws {','.join(laws)}: expected some of {', '.join(LAW_NAMES)}")
    path = os.fspath(mission_file)
    mission = load_mission(path)  # validates the mission before any work
    fleet_from_mission(mission)
    if not mission.dispersions:
        raise MissionError(f"{path}: a campaign draws from [dispersions]; the mission has none")
    assert all(LAW_NAMES[law] in LAWS for law in laws)
    manifest = {"mission_sha256": sha256_file(mission.file), "seed": seed, "laws": list(laws),
                "configs": configs, "chunk": chunk}  # fmt: skip
    st = CampaignStore(store, manifest) if store is not None else None
    tasks = _tasks(path, configs, seed, laws, chunk)
    results: dict[int, dict[str, np.ndarray]] = {}
    done = 0
    if st is not None:
        for k in st.done():
            results[k] = st.load(k)
            done += tasks[k].stop - tasks[k].start
    if progress is not None:
        progress(done)
    todo = [t for t in tasks if t.index not in results]
    own = executor is None
    ex = executor or cf.ProcessPoolExecutor(max_workers=os.cpu_count() or 1)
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
    finally:
        if own:
            ex.shutdown(cancel_futures=True)
    keys = results[0].keys()
    arrays = {k: np.concatenate([results[i][k] for i in range(len(tasks))]) for k in keys}
    out = CampaignResult(laws, arrays, configs, seed)
    out.statistics()
    return out

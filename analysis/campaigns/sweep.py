"""Gain campaigns: a grid of [gains] values (k_P, k_I, d, ...) run on the campaign runner, each
point certified (Theorem 1's guaranteed rate lambda_bar_cd of (4.9) and the overall verdict)
and simulated (the time for ||zeta|| (4.6) to enter its 0.1 band, for dispersed configurations
at the kinematic level, :mod:`analysis.campaigns.kinematic`), side by side.

Without speed-tracking error (e_v = 0 in (4.13), as at the kinematic level), the proof of
Theorem 1 bounds ||zeta(t)|| <= kappa_zeta0 ||zeta(0)|| e^(-lambda_bar_cd t) (C.20) while no
speed command saturates; so the band is entered by the guaranteed time
t* = ln(kappa_zeta0 ||zeta(0)|| / 0.1) / lambda_bar_cd. Each point reports the simulated band
times beside t* of the same configurations, and how many configurations entered the band
later than t* (a saturated speed command, outside the theorem's hypotheses, can do that).

Tasks and results are plain data, so the points run on any ``concurrent.futures.Executor``
(local processes by default, a Dask cluster through ``Client(address).get_executor()``).
"""

from __future__ import annotations

import concurrent.futures as cf
import itertools
import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

from analysis.campaigns.kinematic import coordination_convergence, initial_coordination_states
from analysis.campaigns.pool import local_pool, stop
from analysis.certify import certify_mission
from analysis.engines.dispersions import draw
from analysis.engines.fleet import fleet_from_mission
from analysis.engines.summary import ZETA_BAND
from analysis.errors import MissionError
from analysis.guidance.coordination import coordination_error_norm
from analysis.missions import Mission, load_mission
from analysis.missions.model import Gains

GAIN_KEYS = tuple(f.name for f in fields(Gains))
"""The [gains] keys a grid may vary."""


@dataclass(frozen=True)
class SweepPoint:
    """One grid point: [gains] values replacing the mission's, and the draw to simulate."""

    mission_file: str
    gains: tuple[tuple[str, float], ...]
    configs: int
    seed: int
    law: str
    index: int


def parse_grid(specs: Sequence[str]) -> dict[str, list[float]]:
    """``["k_P=0.1,0.2", "k_I=0.01"]`` -> {key: values}; errors name the ``--grid`` item."""
    grid: dict[str, list[float]] = {}
    for spec in specs:
        key, sep, text = spec.partition("=")
        key = key.strip()
        if not sep or key not in GAIN_KEYS:
            raise MissionError(
                f"--grid {spec!r}: expected KEY=V1,V2,... with KEY one of {', '.join(GAIN_KEYS)}"
            )
        if key in grid:
            raise MissionError(f"--grid {spec!r}: {key} is given twice")
        try:
            values = [float(v) for v in text.split(",") if v.strip()]
        except ValueError:
            raise MissionError(f"--grid {spec!r}: the values must be numbers") from None
        if not values or not all(math.isfinite(v) and v > 0 for v in values):
            raise MissionError(f"--grid {spec!r}: expected positive finite values")
        grid[key] = values
    if not grid:
        raise MissionError("--grid: give at least one KEY=V1,V2,... of [gains]")
    return grid


def with_gains(mission: Mission, gains: Mapping[str, float]) -> Mission:
    """``mission`` with the [gains] values of ``gains`` in place of its own."""
    return replace(mission, gains=replace(mission.gains, **dict(gains)))


def run_point(point: SweepPoint) -> dict[str, Any]:
    """Certify and simulate one grid point; plain data (see the module docstring)."""
    mission = with_gains(load_mission(point.mission_file), dict(point.gains))
    cert = certify_mission(mission)
    values = cert.values
    fleet = fleet_from_mission(mission, law=point.law)
    cfg = draw(fleet, point.configs, point.seed)
    t_band = coordination_convergence(fleet, cfg)
    xi0 = initial_coordination_states(fleet, cfg)
    chi0 = np.ones(fleet.n)
    zeta0 = np.array([coordination_error_norm(x, chi0, fleet.setup.leader) for x in xi0])
    lam, kappa = values.get("lambda_cd", math.nan), values.get("kappa_zeta0", math.nan)
    if math.isfinite(lam) and lam > 0 and math.isfinite(kappa):
        guaranteed = np.log(np.maximum(kappa * zeta0 / ZETA_BAND, 1.0)) / lam
    else:
        guaranteed = np.full(cfg.count, math.nan)
    t_end = fleet.ticks * fleet.dt
    return {
        "index": point.index,
        "gains": dict(point.gains),
        "verdict": cert.verdict.value,
        "lambda_pf": values.get("lambda_pf", math.nan),
        "lambda_cd": lam,
        "kappa_zeta0": kappa,
        "lambda_cd_flown_certified": values.get("lambda_cd_flown_certified", math.nan),
        "band_time_mean_s": float(np.mean(t_band)),
        "band_time_max_s": float(np.max(t_band)),
        "not_entered": int(np.sum(t_band >= t_end)),
        "guaranteed_time_max_s": float(np.max(guaranteed)),
        "later_than_guaranteed": int(np.sum(t_band > guaranteed)),
        "configs": cfg.count,
    }


def sweep_points(
    mission_file: str, grid: Mapping[str, Sequence[float]], configs: int, seed: int, law: str
) -> list[SweepPoint]:
    """The Cartesian product of the grid, in the order the keys are given."""
    keys = list(grid)
    return [
        SweepPoint(mission_file, tuple(zip(keys, combo, strict=True)), configs, seed, law, k)
        for k, combo in enumerate(itertools.product(*(grid[key] for key in keys)))
    ]


def run_sweep(
    mission_file: str | os.PathLike[str],
    grid: Mapping[str, Sequence[float]],
    configs: int,
    seed: int = 0,
    *,
    law: str = "pi",
    executor: cf.Executor | None = None,
    progress: Callable[[int], None] | None = None,
) -> list[dict[str, Any]]:
    """Every grid point certified and simulated (``configs`` configurations drawn with
    ``seed`` from [dispersions], flown with the engine law ``law``), in grid order. An
    interrupted sweep (Ctrl-C) stops its local workers at once."""
    path = os.fspath(mission_file)
    mission = load_mission(path)  # validates the mission and the grid before any work
    if not mission.dispersions:
        raise MissionError(
            f"{path}: a gain campaign draws from [dispersions]; the mission has none"
        )
    if configs < 1:
        raise MissionError(f"--configs {configs}: expected a positive number")
    points = sweep_points(path, grid, configs, seed, law)
    fleet_from_mission(with_gains(mission, dict(points[0].gains)), law=law)
    own = executor is None
    ex = executor or local_pool()
    rows: dict[int, dict[str, Any]] = {}
    try:
        futures = [ex.submit(run_point, p) for p in points]
        for fut in cf.as_completed(futures):
            row = fut.result()
            rows[row["index"]] = row
            if progress is not None:
                progress(len(rows))
    except BaseException:
        if own:
            stop(ex)
        raise
    if own:
        ex.shutdown()
    return [rows[k] for k in range(len(points))]

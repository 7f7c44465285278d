"""Engine speed on the 3-UAV simultaneous-arrival mission (Sec. 4.4.1) at 100 Hz, all measured
in this run:

- FMU master, in-process built-in FMUs: real-time factor and the time per tick in FMU calls,
  guidance and orchestration (target: RTF >= 200, orchestration <= FMU time);
- FMU master, isolated runner (one worker hosting the three instances, one message each way
  per tick, spoken by the compiled loop; the worker's tick compiled too): real-time factor
  (target 50);
- batch engine: N dispersed configurations at once (target: 1024 configurations of the 95 s
  mission in under a minute on 2 cores), beside a plain loop over the same configurations one
  at a time: the same laws, plant and step run as plain Python (numba's NUMBA_DISABLE_JIT, in
  a subprocess) over the first --plain-seconds of the flight; the throughput ratio is in
  configuration-seconds flown per wall second (target >= 100).

    python benchmarks/bench_engines.py [--configs 1024] [--plain 2] [--plain-seconds 2]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

from analysis.engines.batch import BatchPlant, plant_parameters
from analysis.engines.dispersions import Configurations, draw
from analysis.engines.fleet import fleet_from_mission
from analysis.engines.flight import fly
from analysis.engines.simulate import simulate
from analysis.missions import load_mission

MISSION = Path(__file__).resolve().parents[1] / "examples" / "simultaneous_arrival.toml"


def _fmu_engine(mission, isolate: bool) -> dict:
    simulate(replace(mission, simulation=replace(mission.simulation, t_final=1.0)),
             engine="fmu", isolate=isolate)  # warm-up: numba cache, FMU build  # fmt: skip
    run = simulate(mission, engine="fmu", isolate=isolate)
    assert run.result.completed, run.result.reason
    return run.result.timing


def _one(cfg: Configurations, b: int) -> Configurations:
    """Configuration b of a draw, as a draw of one."""
    return replace(
        cfg, count=1, position=cfg.position[b : b + 1], heading=cfg.heading[b : b + 1],
        flight_path_angle=cfg.flight_path_angle[b : b + 1], speed=cfg.speed[b : b + 1],
        graph_index=cfg.graph_index[:, b : b + 1], mu_hat=None,
    )  # fmt: skip


def plain_loop(configs: int, count: int, seconds: float) -> float:
    """Wall time of ``count`` configurations of the draw flown one at a time for ``seconds``
    (run with NUMBA_DISABLE_JIT=1: the laws and the plant as plain Python)."""
    mission = load_mission(MISSION)
    short = replace(mission, simulation=replace(mission.simulation, t_final=seconds))
    fleet = fleet_from_mission(short)
    cfg = draw(fleet_from_mission(mission), configs, seed=7)
    params = plant_parameters(fleet)
    t0 = time.perf_counter()
    for b in range(count):
        one = _one(cfg, b)
        one = replace(one, graph_index=one.graph_index[: fleet.ticks + 1])
        assert fly(fleet, BatchPlant(params), one).completed
    return time.perf_counter() - t0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--configs", type=int, default=1024)
    ap.add_argument("--plain", type=int, default=2, help="configurations in the plain loop")
    ap.add_argument("--plain-seconds", type=float, default=2.0, help="flight time of each")
    ap.add_argument("--plain-only", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.plain_only:
        print(json.dumps(plain_loop(args.configs, args.plain, args.plain_seconds)))
        return 0
    mission = load_mission(MISSION)
    T = mission.simulation.t_final

    for label, isolate in (("in-process", False), ("isolated", True)):
        tm = _fmu_engine(mission, isolate)
        K = tm["ticks"]
        print(f"FMU engine, {label}: {T:g} s mission in {tm['wall_s']:.2f} s, real-time factor "
              f"{tm['real_time_factor']:.1f}; per tick: FMU {tm['fmu_s'] / K * 1e6:.1f} us, "
              f"guidance {tm['guidance_s'] / K * 1e6:.1f} us, orchestration "
              f"{tm['other_s'] / K * 1e6:.1f} us (orchestration/FMU "
              f"{tm['other_s'] / tm['fmu_s']:.2f})")  # fmt: skip

    fleet = fleet_from_mission(mission)
    params = plant_parameters(fleet)
    cfg = draw(fleet, args.configs, seed=7)
    fly(fleet, BatchPlant(params), _one(cfg, 0))  # warm-up (compiled kernels)
    t0 = time.perf_counter()
    res = fly(fleet, BatchPlant(params), cfg)
    batch_s = time.perf_counter() - t0
    assert res.completed, res.reason
    cmd = [sys.executable, __file__, "--plain-only", f"--configs={args.configs}",
           f"--plain={args.plain}", f"--plain-seconds={args.plain_seconds}"]  # fmt: skip
    env = os.environ | {"NUMBA_DISABLE_JIT": "1"}
    plain_s = json.loads(subprocess.run(cmd, env=env, capture_output=True, text=True,
                                        check=True).stdout)  # fmt: skip
    tb = args.configs * T / batch_s
    tp = args.plain * args.plain_seconds / plain_s
    tm = res.timing
    print(f"batch engine: {args.configs} configurations of the {T:g} s mission in "
          f"{batch_s:.1f} s ({args.configs / batch_s:.1f} configurations/s; plant "
          f"{tm['fmu_s']:.1f} s, guidance {tm['guidance_s']:.1f} s, other "
          f"{tm['other_s']:.1f} s)")  # fmt: skip
    print(f"plain loop (same laws and plant as plain Python, one configuration at a time): "
          f"{args.plain} x {args.plain_seconds:g} s of flight in {plain_s:.1f} s; throughput "
          f"ratio batch / plain loop = {tb / tp:.0f} (configuration-seconds per second: "
          f"{tb:.0f} against {tp:.2f})")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Engine speed on the 3-UAV simultaneous-arrival mission (Sec. 4.4.1) at 100 Hz, all measured
in this run:

- FMU master, in-process built-in FMUs: real-time factor and the time per tick in FMU calls,
  guidance and orchestration (target: RTF >= 200, orchestration <= FMU time);
- FMU master, isolated runner (one worker, one message per tick): real-time factor (target 50);
- batch engine: N dispersed configurations at once against the same configurations flown one
  at a time through the same engine, laws and step (throughput ratio; target >= 100 and the
  1024 configurations of the 95 s mission in under a minute on 2 cores).

    python benchmarks/bench_engines.py [--configs 1024] [--loop 4]
"""

from __future__ import annotations

import argparse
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


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--configs", type=int, default=1024)
    ap.add_argument("--loop", type=int, default=4, help="configurations flown one at a time")
    args = ap.parse_args()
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
    t0 = time.perf_counter()
    for b in range(args.loop):
        one = fly(fleet, BatchPlant(params), _one(cfg, b))
        assert one.completed
    loop_s = time.perf_counter() - t0
    tb, tl = args.configs / batch_s, args.loop / loop_s
    tm = res.timing
    print(f"batch engine: {args.configs} configurations of the {T:g} s mission in "
          f"{batch_s:.1f} s ({tb:.1f} configurations/s; plant {tm['fmu_s']:.1f} s, guidance "
          f"{tm['guidance_s']:.1f} s, other {tm['other_s']:.1f} s)")  # fmt: skip
    print(
        f"one at a time: {args.loop} configurations in {loop_s:.1f} s ({tl:.3f} "
        f"configurations/s); throughput ratio batch / one-at-a-time = {tb / tl:.0f}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

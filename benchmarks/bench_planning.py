"""Planning time and success rate.

1. The example goals (3 vehicles: simultaneous, sequential, climbing turns; 10 vehicles: ring):
   wall time, family, iterations, rounds, lengths and the minimum separation.
2. Random 3D goals of ``analysis.planning.samples.random_goal`` (altitude changes up to
   +-120 m, heading changes up to +-50 deg over 2-2.6 km) for 3, 5 and 10 vehicles,
   deconflicted in space and in time: success rate, median and worst time per goal, and the
   first failure messages. Targets (issue 13): >= 90 % success, <= 10 s per goal for 3
   vehicles and <= 60 s for 10.

    python benchmarks/bench_planning.py [--goals N] [--sizes 3,5,10] [--modes space,time]
                                        [--no-examples]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from analysis.planning import PlanInfeasible, load_goal, parse_goal, plan
from analysis.planning.samples import random_goal

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"

NAMES = (
    "plan_simultaneous_arrival.toml",
    "plan_sequential_landing.toml",
    "plan_climbing_turns.toml",
    "plan_ring10.toml",
)


def examples() -> None:
    for name in NAMES:
        file = EXAMPLES / name
        if not file.exists():
            print(f"{name}: missing")
            continue
        goal, _ = load_goal(file)
        t0 = time.perf_counter()
        result = plan(goal)
        dt = time.perf_counter() - t0
        lengths = ", ".join(f"{p.length:.1f}" for p in result.paths)
        sep = (
            f"min {goal.deconfliction} separation {result.separation.distance:.1f} m "
            f"(E = {goal.clearance:g} m)"
            if result.separation is not None
            else "single vehicle"
        )
        print(
            f"{name}: n = {goal.n}, {dt:.2f} s, {result.family} family, "
            f"{result.iterations} iterations, {result.rounds} round(s), lengths [{lengths}] m, "
            f"{sep}, arrival margin {result.arrival_margin:.1f} s",
            flush=True,
        )


def random_goals(sizes: list[int], modes: list[str], n_goals: int) -> None:
    for n in sizes:
        for mode in modes:
            times, ok, failures = [], 0, []
            for seed in range(n_goals):
                goal = parse_goal(random_goal(n, seed, deconfliction=mode), f"seed{seed}")
                t0 = time.perf_counter()
                try:
                    plan(goal)
                    ok += 1
                except PlanInfeasible as e:
                    failures.append(f"seed {seed}: {e}")
                times.append(time.perf_counter() - t0)
            print(
                f"random 3D goals, n = {n:2d}, {mode:5s}: {ok}/{n_goals} planned "
                f"({100.0 * ok / n_goals:.0f} %), time per goal median "
                f"{statistics.median(times):.1f} s, max {max(times):.1f} s "
                f"(seed {times.index(max(times))})",
                flush=True,
            )
            for f in failures[:3]:
                print(f"    {f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--goals", type=int, default=10, help="random goals per size and mode")
    ap.add_argument("--sizes", default="3,5,10")
    ap.add_argument("--modes", default="space,time")
    ap.add_argument("--no-examples", action="store_true")
    args = ap.parse_args()
    if not args.no_examples:
        examples()
    random_goals([int(s) for s in args.sizes.split(",")], args.modes.split(","), args.goals)


if __name__ == "__main__":
    main()

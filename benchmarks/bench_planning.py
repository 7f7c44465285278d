"""Planning time of the example goals (3 vehicles: simultaneous, sequential; 10 vehicles: ring):
wall time, SLSQP iterations, rounds, lengths and the minimum separation."""

from __future__ import annotations

import time
from pathlib import Path

from analysis.planning import load_goal, plan

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"

NAMES = (
    "plan_simultaneous_arrival.toml",
    "plan_sequential_landing.toml",
    "plan_climbing_turns.toml",
    "plan_ring10.toml",
)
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
        f"{name}: n = {goal.n}, {dt:.2f} s, {result.iterations} iterations, "
        f"{result.rounds} round(s), lengths [{lengths}] m, {sep}, "
        f"arrival margin {result.arrival_margin:.1f} s"
    )

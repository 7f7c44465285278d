"""A new user's first flight: `fleetcert simulate` of the bundled mission with an empty kernel
cache, beside the same command once the kernels are cached, both as whole processes.

Run: python benchmarks/bench_cold_start.py [--repeat N]
Target (issue 26): the cold run <= 15 s on 2 cores.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

MISSION = Path(__file__).resolve().parents[1] / "examples" / "simultaneous_arrival.toml"


def run(env: dict[str, str]) -> tuple[float, float]:
    """(seconds of the whole process, compile_s it reports)."""
    start = time.perf_counter()
    out = subprocess.run([sys.executable, "-m", "analysis", "simulate", str(MISSION), "--json"],
                         env=env, capture_output=True, text=True, check=True).stdout  # fmt: skip
    return time.perf_counter() - start, json.loads(out)["timing"]["compile_s"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=2, help="cold/warm pairs (default 2)")
    repeat = parser.parse_args().repeat
    if repeat < 1:
        parser.error("--repeat must be at least 1")
    cold, warm = [], []
    for _ in range(repeat):
        with tempfile.TemporaryDirectory() as cache:
            env = {**os.environ, "NUMBA_CACHE_DIR": cache}
            cold.append(run(env))
            warm.append(run(env))
    for label, runs in (("cold (empty kernel cache)", cold), ("warm (kernels cached)", warm)):
        wall = ", ".join(f"{s:.1f}" for s, _ in runs)
        comp = ", ".join(f"{c:.1f}" for _, c in runs)
        print(f"{label:<28} process {wall} s   compile_s {comp} s")
    ratio = statistics.median(s for s, _ in cold) / statistics.median(s for s, _ in warm)
    print(f"median cold / warm: {ratio:.1f}x; target: cold <= 15 s")


if __name__ == "__main__":
    main()

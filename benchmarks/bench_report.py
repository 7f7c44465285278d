"""Time of `fleetcert report` on every bundled mission (issue 10: seconds, not minutes).

Run: ``python benchmarks/bench_report.py`` (options: ``--help``). Runs the command as a user
does, in a fresh process, ``--repeat`` times per mission, and prints the best and median wall
time and the CPU time of the command and of its drawing processes. The machine may be shared:
the load average is printed beside the times, and the CPU time is the steadier figure.
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def bundled_missions() -> list[Path]:
    """The mission files of examples/ (not the planning goals, not the FMU mappings)."""
    return sorted(
        p
        for p in (ROOT / "examples").glob("*.toml")
        if not p.name.startswith("plan_") and re.search(r"(?m)^\[mission\]", p.read_text())
    )


def run_once(mission: Path, out: Path) -> tuple[float, float]:
    """Wall and CPU time (user + system, with the drawing processes) of one report."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "analysis", "report", str(mission), "-o", str(out),
         "--date", "2026-01-01"],
        check=True, capture_output=True, cwd=ROOT,
    )  # fmt: skip
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("missions", nargs="*", help="mission files (default: every bundled one)")
    ap.add_argument("--repeat", type=int, default=3, help="runs per mission")
    args = ap.parse_args()
    missions = [Path(m) for m in args.missions] or bundled_missions()
    print(f"{'mission':26s} {'best wall':>10s} {'median':>8s} {'CPU':>7s}  load")
    with tempfile.TemporaryDirectory() as tmp:
        for m in missions:
            runs = [run_once(m, Path(tmp) / f"{m.stem}.pdf") for _ in range(args.repeat)]
            walls = [w for w, _ in runs]
            cpu = min(c for _, c in runs)
            load = os.getloadavg()[0]
            print(f"{m.stem:26s} {min(walls):9.2f}s {statistics.median(walls):7.2f}s "
                  f"{cpu:6.2f}s  {load:.1f}", flush=True)  # fmt: skip


if __name__ == "__main__":
    main()

"""Time of `fleetcert report` on every bundled mission, with its flights (the default: the
nominal flight and 256 dispersed configurations) beside the paper-only report (--no-flight).

Run: ``python benchmarks/bench_report.py`` (options: ``--help``). Runs the command as a user
does, in a fresh process, ``--repeat`` times per mission and kind, and prints the best and
median wall time and the CPU time of the command and of its drawing processes, and the ratio of
the best walls. Target (issue 25): <= 20 s with flights on 2 cores, warm kernel caches (the
vendor missions, which fly 6-DoF FMUs in isolation, excepted). The machine may be shared: the
load average is printed beside the times, and the CPU time is the steadier figure.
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


def run_once(mission: Path, out: Path, *flags: str) -> tuple[float, float]:
    """Wall and CPU time (user + system, with the drawing processes) of one report."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "analysis", "report", str(mission), "-o", str(out),
         "--date", "2026-01-01", *flags],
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
    print(f"{'mission':26s} {'kind':10s} {'best wall':>10s} {'median':>8s} {'CPU':>7s}  load"
          "  flights/paper")  # fmt: skip
    with tempfile.TemporaryDirectory() as tmp:
        for m in missions:
            best = {}
            for kind, flags in (("flights", ()), ("paper", ("--no-flight",))):
                runs = [run_once(m, Path(tmp) / f"{m.stem}.pdf", *flags)
                        for _ in range(args.repeat)]  # fmt: skip
                walls = [w for w, _ in runs]
                best[kind] = min(walls)
                cpu = min(c for _, c in runs)
                load = os.getloadavg()[0]
                ratio = f"  {best['flights'] / best['paper']:.2f}" if kind == "paper" else ""
                print(f"{m.stem:26s} {kind:10s} {min(walls):9.2f}s "
                      f"{statistics.median(walls):7.2f}s {cpu:6.2f}s  {load:.1f}{ratio}",
                      flush=True)  # fmt: skip


if __name__ == "__main__":
    main()

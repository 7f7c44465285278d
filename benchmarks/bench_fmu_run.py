"""A standalone run of one FMU, as a whole process: ``fleetcert fmus check --run`` (the isolated
worker, inputs held, outputs read at every communication point) beside ``fmpy.simulate_fmu`` in
process, both from a cold interpreter, 10,000 communication steps by default.

Usage: python benchmarks/bench_fmu_run.py [FILE.fmu] [--steps N] [--dt H] [--repeat K]

Default FMU: the project UAV FMU (FMI 2.0, Co-Simulation). Two pairs, timed alternately, best of
``--repeat``: with the outputs written to a CSV file (``-o out.csv`` against fmpy's
``write_csv``) and without. Prints the seconds of each and the ratio fleetcert / fmpy, and
checks that both runs wrote the same final outputs.
"""

from __future__ import annotations

import argparse
import csv
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

FMPY = """
import sys
from fmpy import simulate_fmu
from fmpy.util import write_csv
path, t_end, dt, out = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), sys.argv[4]
result = simulate_fmu(path, start_time=0.0, stop_time=t_end, step_size=dt, output_interval=dt,
                      fmi_type="CoSimulation")
if out != "-":
    write_csv(out, result)
"""


def timed(argv: list[str]) -> float:
    start = time.perf_counter()
    subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, cwd=ROOT)
    return time.perf_counter() - start


def last_row(path: Path) -> dict[str, float]:
    with open(path) as f:
        rows = list(csv.reader(line for line in f if not line.startswith("#")))
    return {name.strip('"'): float(x) for name, x in zip(rows[0], rows[-1], strict=True)}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("fmu", nargs="?", type=Path, default=None)
    parser.add_argument("--steps", type=int, default=10_000)
    parser.add_argument("--dt", type=float, default=0.01)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    if args.fmu is None:
        from analysis.fmu.build import ensure_fmu

        args.fmu = ensure_fmu("UAV", "2.0")
    t_end = args.steps * args.dt
    py = sys.executable
    with tempfile.TemporaryDirectory() as tmp:
        ours_csv, theirs_csv = Path(tmp) / "ours.csv", Path(tmp) / "theirs.csv"

        def fleetcert(out: Path | None) -> list[str]:
            argv = [py, "-m", "analysis", "fmus", "check", str(args.fmu), "--no-convention",
                    "--run", repr(t_end), "--step", repr(args.dt)]  # fmt: skip
            return argv + (["-o", str(out)] if out else [])

        def fmpy(out: Path | None) -> list[str]:
            return [py, "-c", FMPY, str(args.fmu), repr(t_end), repr(args.dt), str(out or "-")]

        pairs = {
            "outputs written to CSV": (fleetcert(ours_csv), fmpy(theirs_csv)),
            "no output file": (fleetcert(None), fmpy(None)),
        }
        timed(pairs["no output file"][0])  # warm the file cache and the worker's imports
        print(f"{args.fmu.name}: {args.steps} steps of {args.dt:g} s, best of {args.repeat}")
        print(f"{'':26s}{'fleetcert':>11s}{'fmpy':>9s}{'ratio':>8s}")
        for label, (ours, theirs) in pairs.items():
            best_ours = best_theirs = float("inf")
            for _ in range(args.repeat):
                best_ours = min(best_ours, timed(ours))
                best_theirs = min(best_theirs, timed(theirs))
            ratio = best_ours / best_theirs
            print(f"{label:26s}{best_ours:10.3f}s{best_theirs:8.3f}s{ratio:8.2f}")
        a, b = last_row(ours_csv), last_row(theirs_csv)
        worst = max(abs(a[n] - b[n]) / max(1.0, abs(b[n])) for n in a if n in b)
        print(f"final outputs: {len(a)} columns, largest relative difference {worst:.1e}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Chapter 6 campaign speed on the bundled Sec. 6.2 setup (examples/chapter6_campaign.toml:
175 s mission, 3 laws), all measured in this run:

- the full campaign (N configurations x 3 laws: the kinematic coordination runs and the
  batch-engine flights) on local processes, one per core (target: 1024 x 3 in under a minute);
- the same campaign on a 2-worker dask LocalCluster;
- the overhead of the resumable store: the local campaign again with --store, as a ratio.

This machine's speed drifts by up to 2x within minutes: ``--repeat N`` runs each kind N times,
the local runs alternated with the stored ones, and compares medians.

    python benchmarks/bench_campaigns.py [--configs 1024] [--no-flights] [--repeat 1]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from analysis.campaigns import run_campaign

MISSION = Path(__file__).resolve().parents[1] / "examples" / "chapter6_campaign.toml"
LAWS = ("basic", "hybrid", "edge")


def _timed(**kwargs) -> tuple[float, dict]:
    t0 = time.perf_counter()
    res = run_campaign(MISSION, laws=LAWS, **kwargs)
    return time.perf_counter() - t0, res.table


def _runs(label: str, times: list[float]) -> str:
    runs = ", ".join(f"{t:.1f}" for t in times)
    return f"{label}: {runs} s (median {statistics.median(times):.1f} s)"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--configs", type=int, default=1024)
    ap.add_argument("--no-flights", action="store_true", help="kinematic runs only")
    ap.add_argument("--repeat", type=int, default=1, help="runs of each kind (alternated)")
    args = ap.parse_args()
    if args.repeat < 1:
        ap.error(f"--repeat {args.repeat}: expected at least 1 run of each kind")
    common = {"configs": args.configs, "seed": 1, "flights": not args.no_flights}
    run_campaign(MISSION, 4, 1, LAWS, chunk=4, flights=common["flights"])  # warm-up: compile
    local, stored, tables = [], [], []
    for _ in range(args.repeat):  # alternated: the machine's speed drifts
        seconds, table = _timed(**common)
        local.append(seconds)
        with tempfile.TemporaryDirectory() as tmp:
            seconds, stored_table = _timed(**common, store=Path(tmp) / "store")
        stored.append(seconds)
        tables += [table, stored_table]
    assert all(table == tables[0] for table in tables)
    what = "kinematic runs and flights" if common["flights"] else "kinematic runs"
    base = statistics.median(local)
    print(
        _runs(f"local processes, {args.configs} configurations x {len(LAWS)} laws ({what})", local)
        + f"; {args.configs * len(LAWS) / base:.1f} configuration-laws/s"
    )
    print(_runs("with the store", stored) + "; overhead ratio store / no store (medians) = "
          f"{statistics.median(stored) / base:.3f}")  # fmt: skip
    from dask.distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:  # fmt: skip
        run_campaign(MISSION, 4, 1, LAWS, chunk=2, executor=client.get_executor(),
                     flights=common["flights"])  # warm-up of the workers  # fmt: skip
        cluster_runs = [_timed(**common, executor=client.get_executor())
                        for _ in range(args.repeat)]  # fmt: skip
    assert all(table == tables[0] for _, table in cluster_runs)
    dask = [t for t, _ in cluster_runs]
    print(_runs("2-worker LocalCluster", dask) + "; ratio LocalCluster / local processes "
          f"(medians) = {statistics.median(dask) / base:.2f}; same table: yes")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Chapter 6 campaign speed on the bundled Sec. 6.2 setup (examples/chapter6_campaign.toml:
175 s mission, 3 laws), all measured in this run:

- the full campaign (N configurations x 3 laws: the kinematic coordination runs and the
  batch-engine flights) on local processes, one per core (target: 1024 x 3 in under a minute);
- the same campaign on a 2-worker dask LocalCluster;
- the overhead of the resumable store: the local campaign again with --store, as a ratio.

    python benchmarks/bench_campaigns.py [--configs 1024] [--no-flights]
"""

from __future__ import annotations

import argparse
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


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--configs", type=int, default=1024)
    ap.add_argument("--no-flights", action="store_true", help="kinematic runs only")
    args = ap.parse_args()
    common = {"configs": args.configs, "seed": 1, "flights": not args.no_flights}
    run_campaign(MISSION, 4, 1, LAWS, chunk=4, flights=common["flights"])  # warm-up: compile
    local_s, table = _timed(**common)
    what = "kinematic runs and flights" if common["flights"] else "kinematic runs"
    print(
        f"local processes: {args.configs} configurations x {len(LAWS)} laws ({what}) in "
        f"{local_s:.1f} s ({args.configs * len(LAWS) / local_s:.1f} configuration-laws/s)"
    )
    with tempfile.TemporaryDirectory() as tmp:
        store_s, stored = _timed(**common, store=Path(tmp) / "store")
    assert stored == table
    print(f"with the store: {store_s:.1f} s; overhead ratio store / no store = "
          f"{store_s / local_s:.3f}")  # fmt: skip
    from dask.distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:  # fmt: skip
        run_campaign(MISSION, 4, 1, LAWS, chunk=2, executor=client.get_executor(),
                     flights=common["flights"])  # warm-up of the workers  # fmt: skip
        dask_s, dtable = _timed(**common, executor=client.get_executor())
    assert dtable == table
    print(f"2-worker LocalCluster: {dask_s:.1f} s; ratio LocalCluster / local processes = "
          f"{dask_s / local_s:.2f}; same table: yes")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""`fleetcert sweep MISSION.toml --grid KEY=V1,V2,...`: gain campaigns. Every point of the grid
of [gains] values is certified (lambda_bar_cd of (4.9), the verdict) and simulated on
dispersed configurations at the kinematic level (the time for ||zeta|| to enter its 0.1 band),
side by side with the band time that (C.20) guarantees."""

from __future__ import annotations

import argparse
import json
import math
from typing import Any

from analysis import provenance
from analysis.campaigns.montecarlo import LAW_NAMES
from analysis.campaigns.sweep import GAIN_KEYS, parse_grid, run_sweep
from analysis.commands import arguments, first_paragraph
from analysis.commands.montecarlo import scheduler_executor
from analysis.commands.progress import count_progress
from analysis.interrupts import Interrupted


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "sweep",
        help="gain campaigns: certified rates and simulated convergence over a grid of gains",
        description=first_paragraph(__doc__),
        epilog=f"KEY is one of {', '.join(GAIN_KEYS)}; the grid is the product of every --grid.",
    )
    p.add_argument("mission", help="mission file (TOML) with [dispersions]")
    p.add_argument("--grid", action="append", default=[], metavar="KEY=V1,V2,...",
                   help="values of one [gains] key (repeat for more keys)")  # fmt: skip
    p.add_argument("--configs", type=arguments.count, default=32, metavar="N",
                   help="dispersed configurations per point (32)")  # fmt: skip
    p.add_argument("--seed", type=arguments.seed, default=0)
    p.add_argument("--law", default="basic", choices=sorted(LAW_NAMES))
    p.add_argument("--scheduler", type=arguments.scheduler, metavar="ADDRESS",
                   help="dask.distributed scheduler address")  # fmt: skip
    p.add_argument("--json", action="store_true", help="print the points as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(run=run)


def _number(x: float, width: int, fmt: str) -> str:
    return f"{'n/a':>{width}s}" if not math.isfinite(x) else f"{x:{width}{fmt}}"


def run(args: argparse.Namespace) -> int:
    grid = parse_grid(args.grid)
    points = math.prod(len(v) for v in grid.values())
    client, executor = scheduler_executor(args.scheduler)
    try:
        with count_progress(points, "point", "sweep", args.quiet or args.json) as bar:
            rows = run_sweep(args.mission, grid, args.configs, args.seed,
                             law=LAW_NAMES[args.law], executor=executor, progress=bar)  # fmt: skip
    except KeyboardInterrupt:
        raise Interrupted("; the sweep keeps no point") from None
    finally:
        if client is not None:
            client.close()
    if args.json:
        print(json.dumps({"tool": provenance.tool(), "grid": grid, "configs": args.configs,
                          "seed": args.seed,
                          "law": args.law, "points": rows}, indent=2))  # fmt: skip
        return 0
    keys = list(grid)
    print(f"{points} grid points, {args.configs} configurations each (seed {args.seed}, law "
          f"{args.law}): certified rate and guaranteed band time (C.20) beside the simulated "
          "time for ||zeta|| to enter its 0.1 band (kinematic level)")  # fmt: skip
    head = "".join(f"{k:>10s}" for k in keys)
    print(f"  {head}  verdict  lambda_cd [1/s]  t* max [s]  t_band mean/max [s]  late  not in")
    for r in rows:
        cells = "".join(f"{r['gains'][k]:>10.4g}" for k in keys)
        print(f"  {cells}  {r['verdict']:7s}  {_number(r['lambda_cd'], 15, '.5f')}  "
              f"{_number(r['guaranteed_time_max_s'], 10, '.1f')}  "
              f"{r['band_time_mean_s']:9.1f} / {r['band_time_max_s']:7.1f}  "
              f"{r['later_than_guaranteed']:4d}  {r['not_entered']:6d}")  # fmt: skip
    print(
        "  late: configurations in the band later than t* (a saturated speed command is "
        "outside the theorem's hypotheses); n/a: (4.9) does not apply to these gains"
    )
    return 0

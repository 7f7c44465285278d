"""`fleetcert montecarlo MISSION.toml`: Chapter 6 campaigns: every configuration drawn from the
mission's [dispersions] runs every coordination law on the coordination dynamics with ideal
path following (Sec. 6.2) and flies it in the batch engine; the time for ||zeta|| to enter its
0.1 band, normalized by the basic PI law's and fitted with a GEV (Table 6.1)."""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path
from typing import Any

from analysis import provenance
from analysis.campaigns import run_campaign
from analysis.campaigns.gev import TABLE_6_1_KEYS
from analysis.campaigns.montecarlo import CHUNK
from analysis.campaigns.store import StoreWarning
from analysis.commands import add_max_memory, arguments, first_paragraph
from analysis.commands.progress import count_progress
from analysis.errors import FleetcertError
from analysis.interrupts import Interrupted
from analysis.outputs import check_output_folder

EPILOG = (
    "Runs on the local cores by default; --scheduler tcp://HOST:PORT runs the chunks on that "
    "dask.distributed cluster. With --store DIR finished chunks are kept and an interrupted "
    "campaign (Ctrl-C: exit 130) resumes; a stored chunk that fails its sha256 or shape check "
    "is named and computed again; a store of another mission, seed or law set is refused."
)


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "montecarlo",
        help="Monte Carlo campaigns of the coordination laws (Chapter 6), local or on Dask",
        description=first_paragraph(__doc__),
        epilog=EPILOG,
    )
    p.add_argument("mission", help="mission file (TOML) with [dispersions]")
    p.add_argument("--configs", type=arguments.count, required=True, metavar="N")
    p.add_argument("--seed", type=arguments.seed, default=0)
    p.add_argument(
        "--laws",
        default="basic,hybrid,edge",
        help="comma-separated: basic, hybrid, edge (Ch. 6), partial, full (Ch. 5)",
    )
    p.add_argument("--store", metavar="DIR", help="keep finished chunks here; resume from it")
    p.add_argument("--scheduler", type=arguments.scheduler, metavar="ADDRESS",
                   help="dask.distributed scheduler address")  # fmt: skip
    p.add_argument(
        "--chunk", type=arguments.count, default=CHUNK, help=f"configurations per task ({CHUNK})"
    )
    p.add_argument(
        "--json",
        action="store_true",
        help="print the table and the per-configuration times as JSON",
    )
    p.add_argument(
        "--plot", metavar="DIR", help="write histograms of the normalized times with their GEV fits"
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    add_max_memory(p)
    p.set_defaults(run=run)


SCHEDULER_TIMEOUT = 10.0
"""Seconds to wait for the scheduler of --scheduler to answer."""


def scheduler_executor(address: str | None) -> tuple[Any, Any]:
    """(client, executor) of the dask.distributed scheduler at ``address``; (None, None): local."""
    if address is None:
        return None, None
    try:
        from dask.distributed import Client
    except ImportError:  # pragma: no cover - dask is a dependency
        raise FleetcertError(
            "--scheduler needs dask.distributed (pip install distributed)"
        ) from None
    try:
        client = Client(address, timeout=SCHEDULER_TIMEOUT)
    except (OSError, ValueError) as exc:
        raise FleetcertError(f"--scheduler {address}: cannot reach the scheduler ({exc})") from None
    return client, client.get_executor()


def _print_warning(message: Any, *args: Any, **kwargs: Any) -> None:
    print(f"fleetcert: warning: {message}", file=sys.stderr)


def run(args: argparse.Namespace) -> int:
    laws = tuple(x.strip() for x in args.laws.split(",") if x.strip())
    plots = Path(args.plot) if args.plot else None
    if plots is not None:
        check_output_folder("--plot", plots, plots)
    client, executor = scheduler_executor(args.scheduler)
    done = [0]
    try:
        with (
            count_progress(args.configs, "config", "campaign", args.quiet or args.json) as bar,
            warnings.catch_warnings(),
        ):
            warnings.simplefilter("always", StoreWarning)
            warnings.showwarning = _print_warning  # a skipped chunk is said when it is found

            def progress(n: int) -> None:
                done[0] = n
                bar(n)

            result = run_campaign(args.mission, args.configs, args.seed, laws,
                                  store=args.store, executor=executor, chunk=args.chunk,
                                  progress=progress, max_memory=args.max_memory)  # fmt: skip
    except KeyboardInterrupt:
        kept = "nothing is kept without --store"
        if args.store:
            kept = f"{done[0]} of {args.configs} configurations are kept in {args.store}"
            kept += ": run the same command to resume"
        raise Interrupted(f"; {kept}") from None
    finally:
        if client is not None:
            client.close()
    if plots is not None:
        _plots(result, plots)
    if args.json:
        print(json.dumps({"tool": provenance.tool(), "configs": args.configs,
                          "seed": args.seed, "laws": list(laws),
                          "table": result.table,
                          "configurations": result.configurations()}, indent=2))  # fmt: skip
        return 0
    print(f"{args.configs} configurations, seed {args.seed}: time for ||zeta|| to enter its 0.1 "
          "band (coordination dynamics with ideal path following, Sec. 6.2)")  # fmt: skip
    for law, row in result.table.items():
        line = f"  {law:8s} mean {row['mean_s']:7.2f} s  std {row['std_s']:6.2f} s"
        if "flight_mean_s" in row:
            line += f"  (flights: mean {row['flight_mean_s']:.1f} s)"
        if "normalized_mean" in row:
            line += f"  normalized mean {row['normalized_mean']:.3f}"
            line += f" ({row['normalized_above_1']} above 1)"
        print(line)
    print("Table 6.1: GEV of the normalized times, 95% confidence intervals; thesis below")
    print("  " + " " * 8 + "".join(f"{k:>24s}" for k in TABLE_6_1_KEYS))
    for law, row in result.table.items():
        if "location" in row:
            ci = row["ci95"]
            cells = [f"{row[k]:.4f}" + (f" [{ci[k][0]:.3f}, {ci[k][1]:.3f}]" if ci[k] else "")
                     for k in TABLE_6_1_KEYS]  # fmt: skip
            note = "" if row["mle_regular"] else "  (xi < -1/2: irregular fit, read the mean)"
            print(f"  {law:8s}" + "".join(f"{c:>24s}" for c in cells) + note)
        if "thesis" in row:
            th = row["thesis"]
            print(f"  {'thesis':8s}" + "".join(f"{th[k]:>24.4f}" for k in TABLE_6_1_KEYS))
    return 0


def _plots(result: Any, folder: Path) -> None:
    from analysis.report.campaign_figures import normalized_time_histogram

    folder.mkdir(parents=True, exist_ok=True)
    for law, x in result.normalized().items():
        row = result.table[law]
        fig = normalized_time_histogram(law, x, row if "location" in row else None,
                                        row.get("thesis"))  # fmt: skip
        fig.savefig(folder / f"normalized_times_{law}.png", dpi=150)

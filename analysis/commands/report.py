"""`fleetcert report MISSION.toml`: the PDF design-margin report a review board signs.

Front page with the verdict on paper and with the bounds measured in the nominal flight, the
certificate grouped by lemma and theorem, design-margin charts, paths and timing, network,
autopilot, the nominal flight (flown by the report unless --results gives one or --no-flight
asks for none), the dispersed flights of [dispersions] (--configs, --seed) and a traceability
page. The same inputs, --seed and --date give a byte-identical PDF.
"""

from __future__ import annotations

import argparse
import datetime as dt
import shlex
import sys
import time
from pathlib import Path

from analysis.commands import arguments
from analysis.interrupts import Interrupted
from analysis.missions import load_mission
from analysis.outputs import check_output_file, input_files
from analysis.report.document import (
    ReportError,
    ReportRequest,
    check_output,
    check_results,
    default_output,
    write_report,
)
from analysis.report.flight_evidence import CONFIGS


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "report",
        help="write the PDF design-margin report of a mission",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("mission", help="mission file (TOML)")
    p.add_argument(
        "--results",
        metavar="RESULTS",
        help="results file of `fleetcert simulate` of this mission: adds the flight and "
        "certifies with its measured bounds (as `certify --measured`)",
    )
    p.add_argument(
        "--no-replay",
        action="store_true",
        help="with --results: do not fly the mission again to check the file's histories "
        "(the front page and the traceability page say so)",
    )
    p.add_argument(
        "--no-flight",
        action="store_true",
        help="the certificate on paper only: fly neither the nominal mission nor its dispersions",
    )
    p.add_argument(
        "--configs",
        type=arguments.count,
        default=CONFIGS,
        metavar="N",
        help=f"dispersed configurations flown when the mission has [dispersions] (default "
        f"{CONFIGS})",
    )
    p.add_argument(
        "--seed",
        type=arguments.seed,
        default=0,
        help="seed of the dispersed configurations (default 0)",
    )
    p.add_argument(
        "-o",
        "--output",
        metavar="PDF",
        help="output file (default: reports/<mission name>.pdf in the mission's repository "
        "root, else in the current folder)",
    )
    p.add_argument(
        "--date",
        type=_date,
        default=None,
        help="report date YYYY-MM-DD (default: today, UTC); fixes the PDF bytes",
    )
    p.set_defaults(run=run)


def _date(text: str) -> dt.date:
    try:
        return dt.date.fromisoformat(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a date YYYY-MM-DD") from None


def regenerate_command(
    mission: Path,
    results: Path | None,
    output: Path,
    date: dt.date,
    flight: tuple[bool, int, int] = (True, CONFIGS, 0),
    replay: bool = True,
) -> str:
    """The exact command that writes this report again (``flight``: fly, configs, seed)."""
    args = ["fleetcert", "report", str(mission)]
    if results is not None:
        args += ["--results", str(results)] + ([] if replay else ["--no-replay"])
    fly, configs, seed = flight
    if not fly:
        args += ["--no-flight"]
    elif configs != CONFIGS or seed != 0:
        args += ["--configs", str(configs), "--seed", str(seed)]
    args += ["-o", str(output), "--date", date.isoformat()]
    return shlex.join(args)


def run(args: argparse.Namespace) -> int:
    t0 = time.perf_counter()
    mission_file = Path(args.mission)
    results = Path(args.results) if args.results else None
    if args.output is not None:
        output = check_output(Path(args.output))
    if results is not None:
        check_results(results)
    elif args.no_replay:
        raise ReportError("--no-replay applies to --results RESULTS only")
    mission = load_mission(mission_file)
    if args.output is None:
        output = check_output(default_output(mission_file, mission.info.name), True)
    check_output_file("-o", output, input_files(mission, mission_file, results))
    date = args.date or dt.datetime.now(dt.UTC).date()
    flight = (not args.no_flight, args.configs, args.seed)
    req = ReportRequest(
        mission_file,
        output,
        date,
        results,
        regenerate_command(mission_file, results, output, date, flight, not args.no_replay),
        *flight,
        replay=not args.no_replay,
    )
    try:
        write_report(req)
    except OSError as exc:
        raise ReportError(f"cannot write {output}: {exc}") from exc
    except KeyboardInterrupt:  # the report's own flights are in a folder that is gone now
        kept = "left as it was" if output.exists() else "not written"
        raise Interrupted(f"; {output} {kept}") from None
    print(f"wrote {output} ({output.stat().st_size / 1024:.0f} KiB, "
          f"{time.perf_counter() - t0:.1f} s)", file=sys.stderr)  # fmt: skip
    return 0

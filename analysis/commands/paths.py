"""`fleetcert paths MISSION.toml`: path and timing feasibility of a mission (Sec. 2.2).

Per vehicle: length, maximum curvature and |torsion|, flight-path-angle range, the feasibility
conditions (2.3) with their worst values and where they occur, the arrival window; for the fleet:
arrival margin and the deconfliction distances in space (2.4) and time (2.5) against the
clearance E.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from analysis.commands import add_max_memory, first_paragraph
from analysis.mission_feasibility import check_resources, mission_feasibility
from analysis.missions import load_mission
from analysis.outputs import check_output_folder
from analysis.report.paths_text import paths_text

EPILOG = (
    "Exit status: 0 when every feasibility condition (2.3) and the clearance check of the "
    "mission's deconfliction mode pass, 1 when any fails, 2 when the mission file is wrong."
)


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "paths",
        help="path and speed-profile feasibility, arrival windows and deconfliction",
        description=first_paragraph(__doc__),
        epilog=EPILOG,
    )
    p.add_argument("mission", help="mission file (TOML)")
    p.add_argument("--plot", metavar="DIR", help="write figures (PNG) to this directory")
    add_max_memory(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    if args.plot:
        check_output_folder("--plot", Path(args.plot), Path(args.plot))
    mission = load_mission(args.mission)
    check_resources(mission, args.max_memory)
    rep = mission_feasibility(mission)
    print(paths_text(mission, rep))
    if args.plot:
        from analysis.report.mission_figures import write_mission_figures

        files = write_mission_figures(mission, args.plot)
        print(f"figures: {', '.join(str(f) for f in files)}")
    return 0 if rep.ok else 1

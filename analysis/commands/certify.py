"""`fleetcert certify MISSION.toml`: every certified quantity and every condition of the thesis.

Exit status 0 only when the verdict is PASS: every hypothesis row passes (advisory rows are
reported but never decide the verdict); 1 otherwise.
"""

from __future__ import annotations

import argparse
import json
import sys

from analysis.certify.certificate import certify_mission
from analysis.certify.conditions import Status
from analysis.certify.measured import certify_measured
from analysis.certify.suggest import suggested_mission, suggested_mission_sharp
from analysis.commands import add_max_memory
from analysis.errors import FleetcertError
from analysis.mission_feasibility import check_resources
from analysis.missions import load_mission
from analysis.report.certificate_text import (
    certificate_json,
    render_table,
    suggestion_json,
    suggestion_text,
)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "certify",
        help="certify gains against every condition of the thesis",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("mission", help="mission file (TOML)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument(
        "--measured",
        metavar="RESULTS",
        help="take gamma_q, gamma_r, gamma_v, the speed range and the speed-command jumps from "
        "the histories of a results file of `fleetcert simulate` of this mission (checked "
        "against the mission and, unless --no-replay, against a replay of the flight)",
    )
    p.add_argument(
        "--no-replay",
        action="store_true",
        help="with --measured: do not fly the mission again to check the file's histories "
        "(they are still checked against the mission and their summary); the certificate "
        "says so",
    )
    p.add_argument(
        "--reading",
        choices=("after_transient", "all_t"),
        default="after_transient",
        help="which measured bound decides the verdict (default: after the transient, "
        "Remark 4); both are shown",
    )
    p.add_argument(
        "--route",
        choices=("thesis", "sharp", "both"),
        default="both",
        help="which proof to compute: the thesis's closed-form constants, the sharp route's "
        "verified constants (docs/sharp-certificate.md), or both side by side (default)",
    )
    p.add_argument(
        "--suggest",
        action="store_true",
        help="propose gains and show the margins they would give: for the thesis route by "
        "Remark 10, (4.17), (4.16); for the sharp route the path-following gains with the "
        "largest smallest sharp margin, each scored with the bounds a nominal flight of it "
        "measures (about 20 s)",
    )
    add_max_memory(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    mission = load_mission(args.mission)
    if args.no_replay and args.measured is None:
        raise FleetcertError("--no-replay applies to --measured RESULTS only")
    check_resources(mission, args.max_memory)
    if args.measured is not None:
        skip = "--no-replay: its histories were checked, not flown again" if args.no_replay else ""
        mission, cert, _ = certify_measured(
            mission, args.measured, args.reading, args.route, skip_replay=skip
        )
    else:
        cert = certify_mission(mission, route=args.route)
    result = certificate_json(cert)
    text = render_table(cert)
    if args.suggest:
        proposed, lines = suggested_mission(mission, cert)
        if args.route != "sharp":
            new = certify_mission(proposed, route=args.route)
            result["suggestion"] = suggestion_json(proposed, lines, new)
            text += suggestion_text(lines, new)
        if args.route != "thesis":
            proposed, lines = suggested_mission_sharp(mission, cert)
            new = certify_mission(proposed, route="sharp")
            result["suggestion_sharp"] = suggestion_json(proposed, lines, new)
            text += suggestion_text(lines, new)
    if args.json:
        json.dump(result, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        print(text)
    return 0 if cert.verdict is Status.PASS else 1

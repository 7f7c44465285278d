"""`fleetcert fmus`: build the plant FMUs from `models/`, list `fmus/`, check an FMU.

One sub-command per action, each a function `_<action>(args) -> int` registered in `register`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from analysis.fmu import build, inventory
from analysis.fmu.check import add_check_parser


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add `fmus` with its actions to the `fleetcert` parser."""
    parser = subparsers.add_parser(
        "fmus", help="build and inspect the plant FMUs", description=__doc__.splitlines()[0]
    )
    actions = parser.add_subparsers(dest="fmus_action", required=True, metavar="ACTION")

    p = actions.add_parser("build", help="compile models/ into fmus/*.fmu (only what changed)")
    p.add_argument(
        "models", nargs="*", metavar="MODEL", help=f"models to build (default: all of "
        f"{', '.join(build.MODEL_NAMES)})",
    )  # fmt: skip
    p.add_argument(
        "--fmi-version", choices=("2", "3", "all"), default="all", help="FMI version to build"
    )
    p.add_argument("--force", action="store_true", help="rebuild even if up to date")
    p.add_argument("--out", type=Path, default=build.FMU_DIR, help="output directory")
    p.set_defaults(run=_build)

    p = actions.add_parser("list", help="show the FMUs in fmus/ (version, interfaces, sha256)")
    p.add_argument("--dir", type=Path, default=build.FMU_DIR, help="directory to list")
    p.add_argument("-v", "--verbose", action="store_true", help="also list parameters")
    p.set_defaults(run=_list)

    add_check_parser(actions)


def _build(args: argparse.Namespace) -> int:
    names = tuple(args.models) or build.MODEL_NAMES
    versions = build.FMI_VERSIONS if args.fmi_version == "all" else (args.fmi_version,)
    for name in names:
        for version in versions:
            result = build.build_fmu(name, version, fmu_dir=args.out, force=args.force)
            state = "built" if result.rebuilt else "up to date"
            print(f"{result.path}: {state}  sha256 {result.sha256}")
    return 0


def _list(args: argparse.Namespace) -> int:
    infos = inventory.list_fmus(args.dir)
    if not infos:
        print(f"{args.dir}: no FMUs (run `fleetcert fmus build`)")
        return 0
    print("\n\n".join(inventory.format_info(i, verbose=args.verbose) for i in infos))
    return 0

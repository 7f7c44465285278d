"""`fleetcert fmus`: build the plant FMUs from `models/`, list `fmus/`, check or identify an FMU.

One sub-command per action, each a function `_<action>(args) -> int` registered in `register`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from analysis.commands import first_paragraph
from analysis.fmu import build, inventory
from analysis.fmu.check import add_check_parser
from analysis.fmu.identify import add_identify_parser
from analysis.outputs import check_output_folder
from analysis.report.fmu_text import fmu_text


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add `fmus` with its actions to the `fleetcert` parser."""
    parser = subparsers.add_parser(
        "fmus", help="build and inspect the plant FMUs", description=first_paragraph(__doc__)
    )
    actions = parser.add_subparsers(dest="fmus_action", required=True, metavar="ACTION")

    p = actions.add_parser(
        "build",
        help="compile models/ into fmus/*.fmu (only what changed)",
        description="Compile the plant models into FMUs; an FMU is rebuilt only when its "
        "sources changed.",
        epilog=f"models/ is --models, else ${build.MODELS_ENV}, else models/ in the current "
        "directory or its nearest parent that has one, else the models/ shipped with the package "
        "(or of the source checkout it is imported from). FMUs go to --out, else "
        f"${build.FMUS_ENV}, else fmus/ beside that models/ when it can be written and is not the "
        "installed package's, else ~/.cache/fleetcert/fmus "
        "($XDG_CACHE_HOME/fleetcert/fmus).",
    )
    p.add_argument(
        "models", nargs="*", metavar="MODEL", help=f"models to build (default: all of "
        f"{', '.join(build.MODEL_NAMES)})",
    )  # fmt: skip
    p.add_argument(
        "--fmi-version", choices=("2", "3", "all"), default="all", help="FMI version to build"
    )
    p.add_argument("--force", action="store_true", help="rebuild even if up to date")
    p.add_argument(
        "--models",
        dest="models_dir",
        type=Path,
        default=None,
        metavar="DIR",
        help="models directory (see below)",
    )
    p.add_argument(
        "--out", type=Path, default=None, metavar="DIR", help="output directory (see below)"
    )
    p.set_defaults(run=_build)

    p = actions.add_parser(
        "list",
        help="show the FMUs in fmus/ (version, interfaces, sha256)",
        description="List the FMUs of a directory; each file passes the archive and XML checks "
        "of `fmus check` first. Exit status 1 when any FMU is unsafe, unreadable or invalid.",
    )
    p.add_argument(
        "--dir", type=Path, default=None, help="directory to list (default: where `build` writes)"
    )
    p.add_argument("-v", "--verbose", action="store_true", help="also list parameters")
    p.set_defaults(run=_list)

    add_check_parser(actions)
    add_identify_parser(actions)


def _build(args: argparse.Namespace) -> int:
    names = tuple(args.models) or build.MODEL_NAMES
    versions = build.FMI_VERSIONS if args.fmi_version == "all" else (args.fmi_version,)
    models_dir = args.models_dir if args.models_dir is not None else build.find_models_dir()
    out = args.out if args.out is not None else build.default_fmu_dir(models_dir)
    check_output_folder("--out", out)
    for name in names:
        for version in versions:
            result = build.build_fmu(
                name, version, fmu_dir=out, models_dir=models_dir, force=args.force
            )
            state = "built" if result.rebuilt else "up to date"
            print(f"{result.path}: {state}  sha256 {result.sha256}")
    return 0


def _list(args: argparse.Namespace) -> int:
    fmu_dir = args.dir if args.dir is not None else build.default_fmu_dir()
    entries = inventory.list_fmus(fmu_dir)
    if not entries:
        print(f"{fmu_dir}: no FMUs (run `fleetcert fmus build`)")
        return 0
    print("\n\n".join(fmu_text(e, verbose=args.verbose) for e in entries))
    unfit = [e for e in entries if not e.fit]
    if unfit:
        names = ", ".join(e.path.name for e in unfit)
        print(f"\n{len(unfit)} of {len(entries)} FMU(s) unfit: {names}")
        return 1
    return 0

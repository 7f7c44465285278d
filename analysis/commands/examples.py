"""`fleetcert examples [--copy DIR] [--force]`: list the bundled example missions and planning
goals, or copy them into a folder to run and edit them (they ship inside the installed package)."""

from __future__ import annotations

import argparse
from pathlib import Path

from analysis import resources


def _first_comment(path: Path) -> str:
    """The first comment line of a TOML example (its one-line description), else ''."""
    if path.suffix != ".toml":
        return ""
    for line in path.read_text(encoding="utf-8").splitlines():
        if line.startswith("#"):
            return line.lstrip("# ").strip()
        if line.strip():
            break
    return ""


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add `examples` to the `fleetcert` parser."""
    p = subparsers.add_parser(
        "examples",
        help="list the bundled examples, or copy them into a folder",
        description=__doc__.splitlines()[0],
        epilog="e.g. `fleetcert examples --copy my-missions && fleetcert certify "
        "my-missions/simultaneous_arrival.toml`",
    )
    p.add_argument(
        "--copy", type=Path, default=None, metavar="DIR", help="copy every example into DIR"
    )
    p.add_argument(
        "--force", action="store_true", help="with --copy: overwrite files already in DIR"
    )
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    if args.copy is not None:
        copies = resources.copy_examples(args.copy, overwrite=args.force)
        for path in copies:
            print(path)
        return 0
    folder = resources.examples_dir()
    print(f"examples in {folder} (copy them with `fleetcert examples --copy DIR`):")
    for path in resources.list_examples():
        about = _first_comment(path)
        print(f"  {path.name:32s} {about}" if about else f"  {path.name}")
    return 0

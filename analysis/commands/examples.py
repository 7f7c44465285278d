"""`fleetcert examples [--copy DIR] [--force]`: list the bundled example missions and planning
goals, or copy them into a folder to run and edit them (they ship inside the installed package)."""

from __future__ import annotations

import argparse
from pathlib import Path

from analysis import resources
from analysis.commands import first_paragraph
from analysis.errors import FleetcertError
from analysis.outputs import check_output_folder

#: words a full stop follows without ending a sentence
ABBREVIATIONS = frozenset({"Sec", "Secs", "Fig", "Figs", "Eq", "Eqs", "Ch", "e.g", "i.e", "cf"})


def _first_comment(path: Path) -> str:
    """The first sentence of a TOML example's opening comment (its description), else ''."""
    if path.suffix != ".toml":
        return ""
    words: list[str] = []
    for line in path.read_text(encoding="utf-8").splitlines():
        if not line.startswith("#") or not line.lstrip("# ").strip():
            break
        words += line.lstrip("# ").split()
    for k, word in enumerate(words):  # up to the first full stop that ends a sentence
        if (
            word.endswith(".")
            and word.lstrip("([").rstrip(".") not in ABBREVIATIONS
            and k + 1 < len(words)
        ):
            return " ".join(words[: k + 1])
    return " ".join(words)


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add `examples` to the `fleetcert` parser."""
    p = subparsers.add_parser(
        "examples",
        help="list the bundled examples, or copy them into a folder",
        description=first_paragraph(__doc__),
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
        check_output_folder("--copy", args.copy)
        try:
            copies = resources.copy_examples(args.copy, overwrite=args.force)
        except OSError as exc:
            why = f"{exc.strerror or exc}" + (f": {exc.filename}" if exc.filename else "")
            raise FleetcertError(f"--copy {args.copy}: cannot copy the examples ({why})") from None
        for path in copies:
            print(path)
        return 0
    folder = resources.examples_dir()
    print(f"examples in {folder} (copy them with `fleetcert examples --copy DIR`):")
    for path in resources.list_examples():
        about = _first_comment(path)
        print(f"  {path.name:32s} {about}" if about else f"  {path.name}")
    return 0

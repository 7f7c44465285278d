"""Sub-commands of `fleetcert`; each module registers one (see `analysis.cli`)."""

import argparse
from typing import Any

from analysis.errors import FleetcertError
from analysis.memory_budget import parse_size

# the submodules (nothing is re-exported here)
__all__ = [
    "certify",
    "examples",
    "fmus",
    "montecarlo",
    "paths",
    "plan",
    "report",
    "simulate",
    "sweep",
    "warmup",
]


def first_paragraph(doc: str | None) -> str:
    """The first paragraph of a module docstring as one line: a command's description."""
    return " ".join((doc or "").split("\n\n")[0].split())


def _size(text: str) -> int:
    try:
        return parse_size(text)
    except FleetcertError as exc:
        raise argparse.ArgumentTypeError(str(exc).removeprefix(f"--max-memory {text}: ")) from None


def add_max_memory(parser: Any) -> None:
    """The ``--max-memory SIZE`` option of the commands that estimate their memory first."""
    parser.add_argument(
        "--max-memory",
        type=_size,
        metavar="SIZE",
        help="stop before work estimated to need more memory than SIZE (e.g. 512M, 4G; "
        "default: half the available memory)",
    )

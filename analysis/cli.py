"""The `fleetcert` command line."""

from __future__ import annotations

import argparse
import sys

from analysis.errors import FleetcertError


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="fleetcert", description=__doc__)
    parser.add_subparsers(dest="command", required=True)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.run(args))
    except FleetcertError as exc:
        print(f"fleetcert: error: {exc}", file=sys.stderr)
        return 2

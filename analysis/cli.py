"""The `fleetcert` command line: one sub-command per module of `analysis.commands`."""

from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys

from analysis import interrupts
from analysis.errors import FleetcertError

# Each module in analysis/commands defines ``register(subparsers)``, which adds its parser and
# sets ``run=callable(args) -> int`` as a default.
COMMANDS = (
    "paths",
    "certify",
    "simulate",
    "montecarlo",
    "sweep",
    "plan",
    "fmus",
    "examples",
    "report",
    "warm-up",
)


class _Version(argparse.Action):
    """``--version``: the version line, looked up only when asked for."""

    def __init__(self, option_strings: list[str], dest: str, **kwargs: object) -> None:
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS,
                         help=str(kwargs.get("help", "")))  # fmt: skip

    def __call__(
        self,
        parser: argparse.ArgumentParser,
        namespace: argparse.Namespace,
        values: object,
        option_string: str | None = None,
    ) -> None:
        from analysis.provenance import version_line

        print(version_line())
        parser.exit()


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The ``fleetcert`` parser. With ``command`` (one of :data:`COMMANDS`) only that command's
    module is imported and registered, the others by name alone: a command does not pay for
    importing what the others need."""
    parser = argparse.ArgumentParser(
        prog="fleetcert",
        description="Certify, co-simulate and report time-critical cooperative path following.",
    )
    parser.add_argument(
        "--version", action=_Version, help="print the version (and the commit in a checkout)"
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        if command is None or name == command:
            importlib.import_module(f"analysis.commands.{name.replace('-', '')}").register(sub)
        else:
            sub.add_parser(name)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run one command; its exit status. Ctrl-C ends any command with status 130 and one line
    (where its partial results are, when it has some)."""
    previous, interrupted = signal.getsignal(signal.SIGINT), False
    interrupts.install()
    try:
        return _run(argv)
    except KeyboardInterrupt as exc:  # an Interrupted says what was kept
        interrupted = True
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # until the exit, Ctrl-C changes nothing
        print(f"fleetcert: interrupted (Ctrl-C){exc}", file=sys.stderr)
        # CPython remembers a KeyboardInterrupt raised inside exec() of source text (numba,
        # dataclasses) and would end the process by SIGINT at exit instead of with 130; an
        # exec of source text that raises nothing clears that record.
        exec("pass")  # noqa: S102
        return 130
    finally:
        if not interrupted:
            signal.signal(signal.SIGINT, previous)
        interrupts.clear()  # the command is over: a process that runs more must not see it


def _run(argv: list[str] | None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    chosen = argv[0] if argv and argv[0] in COMMANDS else None
    parser = build_parser(chosen)
    args = parser.parse_args(argv)
    try:
        status = int(args.run(args))
    except FleetcertError as exc:
        print(f"fleetcert: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # the reader went away (`fleetcert ... | head`): no traceback
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    interrupts.check()  # a Ctrl-C whose exception a callback swallowed: not a success
    return status

"""Types of the commands' numeric and address flags (``type=`` of argparse): a value out of its
range is an error naming the flag and the range, before any work."""

from __future__ import annotations

import argparse
import math
import re

MAX_SEED = 2**32 - 1
"""The largest seed (numpy's seed range is 0 to 2**32 - 1)."""

MAX_CONFIGS = 1_000_000
"""The most configurations a command draws (the thesis's campaigns draw 1024)."""

SCHEDULER = re.compile(
    r"(?:(?:tcp|tls|ws|wss|ucx)://)?(?P<host>\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9][A-Za-z0-9.-]*)"
    r":(?P<port>[0-9]{1,5})"
)
"""A dask.distributed scheduler address: [PROTOCOL://]HOST:PORT, HOST a name, IPv4 or [IPv6]."""


def _integer(text: str, low: int, high: int, what: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = None
    if value is None or not low <= value <= high:
        raise argparse.ArgumentTypeError(f"{text!r}: expected {what}, an integer {low}..{high}")
    return value


def seed(text: str) -> int:
    """A seed of numpy's random generators: 0 to :data:`MAX_SEED`."""
    return _integer(text, 0, MAX_SEED, "a seed")


def count(text: str) -> int:
    """A number of configurations (of a campaign, a chunk, a draw): 1 to :data:`MAX_CONFIGS`."""
    return _integer(text, 1, MAX_CONFIGS, "a number of configurations")


def scheduler(text: str) -> str:
    """A dask.distributed scheduler address ``[tcp://]HOST:PORT`` (also tls, ws, wss, ucx)."""
    m = SCHEDULER.fullmatch(text)
    if m is None or not 1 <= int(m["port"]) <= 65535:
        raise argparse.ArgumentTypeError(
            f"{text!r}: expected a scheduler address tcp://HOST:PORT (PORT 1..65535)"
        )
    return text


def seconds(text: str) -> float:
    """A finite, positive duration in seconds (a timeout, a step)."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"{text!r}: expected a finite number of seconds > 0")
    return value

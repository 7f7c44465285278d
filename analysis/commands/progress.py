"""The progress bar of the long commands: tqdm on a terminal, fed the number done so far."""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager


@contextmanager
def count_progress(
    total: int, unit: str, desc: str, quiet: bool
) -> Iterator[Callable[[int], None]]:
    """A callback ``progress(done)`` that moves a bar on stderr to ``done`` of ``total``; no bar
    when ``quiet`` or when stderr is not a terminal."""
    bar = None
    if not quiet and sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=total, unit=unit, desc=desc, file=sys.stderr)
    last = [0]

    def progress(done: int) -> None:
        if bar is not None:
            bar.update(done - last[0])
        last[0] = done

    try:
        yield progress
    finally:
        if bar is not None:
            bar.close()

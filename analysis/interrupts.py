"""Ctrl-C: one interruption ends a command with what it computed so far, kept and said.

``fleetcert`` installs :func:`install`: the first Ctrl-C raises KeyboardInterrupt in the main
thread as usual and is also remembered (the next ones only are), so that one whose exception a
C callback (a plant step called from the compiled tick loop, an FMU's logger) or a weakref
swallowed is still seen by :func:`requested` and :func:`check`, without "Exception ignored".
:func:`deferred` holds Ctrl-C back while a file is written and moved into place.
"""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType
from typing import Any

_pressed = threading.Event()


class Interrupted(KeyboardInterrupt):
    """Ctrl-C ended the work; the message says where the partial results are (or is empty)."""


def _on_sigint(signum: int, frame: FrameType | None) -> None:
    """The first Ctrl-C raises KeyboardInterrupt; the next ones, while the command ends on the
    first (writing what it computed), are only remembered."""
    if not _pressed.is_set():
        _pressed.set()
        raise KeyboardInterrupt


def _unraisable(hook: Any) -> Any:
    """``sys.unraisablehook`` that stays silent on a KeyboardInterrupt it could not raise (in a
    C callback, a weakref or ``__del__``): the Ctrl-C is remembered and :func:`check` sees it;
    and, once Ctrl-C was pressed, on any error of a finalizer."""

    def on_unraisable(unraisable: Any) -> None:
        # after a Ctrl-C, a finalizer it cut short may fail later (llvmlite's ObjectRef.__del__
        # on a half-made object): the command is ending on the interrupt, that is no news
        if not (issubclass(unraisable.exc_type, KeyboardInterrupt) or _pressed.is_set()):
            hook(unraisable)

    on_unraisable.installed = True  # type: ignore[attr-defined]
    return on_unraisable


def install() -> None:
    """Remember every Ctrl-C of this process (from the main thread, else a no-op)."""
    _pressed.clear()
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, _on_sigint)
    if not getattr(sys.unraisablehook, "installed", False):
        sys.unraisablehook = _unraisable(sys.unraisablehook)


def clear() -> None:
    """Forget a Ctrl-C: the command it ended is over (a process that runs more than one, such
    as a test session calling ``analysis.cli.main``, must not see it again)."""
    _pressed.clear()


def requested() -> bool:
    """Whether Ctrl-C was pressed since :func:`install`."""
    return _pressed.is_set()


def check() -> None:
    """Raise KeyboardInterrupt if Ctrl-C was pressed and its exception was lost on the way."""
    if _pressed.is_set():
        raise KeyboardInterrupt


@contextmanager
def deferred(drop: bool = False) -> Iterator[None]:
    """Hold Ctrl-C back until the block is done (in the main thread; elsewhere a no-op): a
    Ctrl-C pressed meanwhile is handed to the handler after it, or with ``drop`` only
    remembered, as the work is being ended already. (A handler, not a signal mask: the
    signal may reach any thread, the handler always runs in the main one.)"""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: held.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        if held and drop:
            _pressed.set()
        elif held and callable(previous):
            previous(signal.SIGINT, None)

"""The local process pool of the campaigns: one worker per core; workers leave Ctrl-C to the
campaign, which stops them at once (no traceback from each, no wait for running tasks)."""

from __future__ import annotations

import concurrent.futures as cf
import os
import signal


def _ignore_interrupts() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def local_pool() -> cf.ProcessPoolExecutor:
    """Processes on the local cores, deaf to Ctrl-C."""
    return cf.ProcessPoolExecutor(max_workers=os.cpu_count() or 1, initializer=_ignore_interrupts)


def stop(ex: cf.Executor) -> None:
    """Cancel the tasks not started and end the running ones now (an interrupted or failed
    campaign: what was finished and stored stays)."""
    processes = dict(getattr(ex, "_processes", None) or {})  # a process pool's workers
    ex.shutdown(wait=False, cancel_futures=True)
    for proc in processes.values():
        proc.terminate()

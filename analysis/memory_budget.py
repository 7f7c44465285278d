"""Memory and disk a command will need, estimated from its sizes before any work.

Each estimate is a pure function of the sizes that make a command's arrays grow: the ticks of a
flight (t_final / dt), its vehicles and configurations, the samples of the path tables used for
deconfliction, the configurations of a campaign. ``check_memory`` compares an estimate with the
memory cap: ``--max-memory SIZE`` when given, else half the memory available now (MemAvailable
of /proc/meminfo, or the free physical pages where there is no /proc). Above the cap the command
stops with an error that names the cause, the size and the fix, before it allocates.
"""

from __future__ import annotations

import math
import os
import re
import shutil
from collections.abc import Sequence
from pathlib import Path

from analysis.errors import FleetcertError

__all__ = [
    "CSV_VALUE_BYTES",
    "ResourceError",
    "available_memory",
    "campaign_bytes",
    "check_disk",
    "check_memory",
    "flight_bytes",
    "format_bytes",
    "memory_cap",
    "parse_size",
    "results_bytes",
    "separation_bytes",
]

#: bytes of one value in a results CSV ("%.17g" and its comma, at most)
CSV_VALUE_BYTES = 25
#: the memory cap without --max-memory: this fraction of the available memory
DEFAULT_FRACTION = 0.5
#: spacing (m) of the path samples and step (s) of the time samples of the deconfliction
#: pre-screen (analysis.timing.min_separation_pruned)
SEPARATION_SPACING = 5.0
SEPARATION_STEP = 0.1

_UNITS = {"": 1, "K": 2**10, "M": 2**20, "G": 2**30, "T": 2**40}
_SIZE = re.compile(r"^\s*(\d+(?:\.\d*)?|\.\d+)\s*([kKmMgGtT]?)(?:i?[bB])?\s*$")


class ResourceError(FleetcertError):
    """A command would need more memory than the cap; the message names the cause and the fix."""


def parse_size(text: str, flag: str = "--max-memory") -> int:
    """Bytes of a size such as ``512M``, ``4G``, ``1.5GiB`` or ``1000000`` (binary units)."""
    m = _SIZE.match(text)
    if m is None or float(m.group(1)) <= 0:
        raise FleetcertError(
            f"{flag} {text}: expected a positive size such as 512M, 4G or 1.5GiB (bytes without "
            "a unit)"
        )
    return int(float(m.group(1)) * _UNITS[m.group(2).upper()])


def format_bytes(n: float) -> str:
    """``n`` bytes in binary units with three significant digits: 30 TiB, 11.5 GiB, 640 B."""
    for unit, size in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{n:.0f} B"


def available_memory() -> int:
    """Bytes of memory available without swapping: MemAvailable of /proc/meminfo, else the free
    physical pages (os.sysconf)."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return int(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))


def memory_cap(max_memory: int | None = None) -> tuple[int, str]:
    """(cap in bytes, where it comes from): ``max_memory`` (--max-memory) when given, else half
    the available memory."""
    if max_memory is not None:
        return max_memory, "--max-memory"
    return int(DEFAULT_FRACTION * available_memory()), "half the available memory"


def check_memory(need: float, cause: str, fix: str, max_memory: int | None = None) -> None:
    """A ResourceError if ``need`` bytes exceed the cap: "``cause``: SIZE, above the memory cap
    CAP (source); ``fix`` or pass --max-memory SIZE"."""
    cap, source = memory_cap(max_memory)
    if need > cap:
        raise ResourceError(
            f"{cause}: {format_bytes(need)}, above the memory cap {format_bytes(cap)} "
            f"({source}); {fix} or pass --max-memory SIZE"
        )


def check_disk(flag: str, path: Path, need: float) -> None:
    """A ResourceError if writing ``need`` bytes to ``path`` would not fit in the free space of
    its folder (shutil.disk_usage)."""
    folder = path.parent if str(path.parent) else Path(".")
    try:
        free = shutil.disk_usage(folder).free
    except OSError:
        return  # the folder's own checks (analysis.outputs) report it
    if need > free:
        raise ResourceError(
            f"{flag} {path}: the results need about {format_bytes(need)}, the folder {folder} has "
            f"{format_bytes(free)} free; free some space, write elsewhere, raise dt or shorten "
            "t_final"
        )


def _sample_values(shapes: Sequence[tuple[int, ...]]) -> int:
    return sum(math.prod(s) for s in shapes)


def results_bytes(
    ticks: int,
    vehicles: int,
    configs: int,
    vehicle_shapes: Sequence[tuple[int, ...]],
    fleet_shapes: Sequence[tuple[int, ...]],
    fmt: str = "hdf5",
) -> int:
    """Bytes of the time histories of a flight in a results file of format ``fmt`` ("hdf5",
    "npz": 8 bytes a value; "csv": ``CSV_VALUE_BYTES``): ``ticks`` + 1 samples of the time, of
    each vehicle signal (one sample of shape ``vehicle_shapes[k]`` per vehicle and
    configuration) and of each fleet signal (one per configuration)."""
    per_tick = 1 + configs * (
        vehicles * _sample_values(vehicle_shapes) + _sample_values(fleet_shapes)
    )
    if fmt == "csv":  # the time and the configuration number on every row
        per_tick = configs * (
            2 + vehicles * _sample_values(vehicle_shapes) + _sample_values(fleet_shapes)
        )
    return (ticks + 1) * per_tick * (CSV_VALUE_BYTES if fmt == "csv" else 8)


def flight_bytes(
    ticks: int, configs: int, network: bool, kept_results: int = 0, kept_copies: int = 2
) -> int:
    """Peak bytes of the per-tick arrays of a flight: the tick times and the active graph of
    every configuration at every tick (8 bytes each); with a ``network``, also the QoS estimate
    per tick, the switching times looked up per configuration and the temporaries that build
    them (as many again). Plus ``kept_copies`` x ``kept_results`` bytes of time histories held
    until the file is written (CSV, npz: kept, then joined; CSV also formats them as text)."""
    per_tick = 16 * (2 + 2 * configs) if network else 8 * (1 + configs)
    return (ticks + 1) * per_tick + kept_copies * kept_results


def separation_bytes(lengths: Sequence[float], t_finals: Sequence[float] | None) -> int:
    """Peak bytes of the deconfliction pre-screen of a fleet's paths (lengths in m): in space,
    a sample every ``SEPARATION_SPACING`` m of every path (3 coordinates) and the distances of
    the largest pair, ``analysis.timing.DISTANCE_ROWS`` samples of one against all of the other
    at a time, with their temporaries (three copies); in time (``t_finals`` of
    the speed profiles given), every path's position at each ``SEPARATION_STEP`` s of the longest
    profile (with the abscissae that give them), the sample times and the pair distances."""
    if len(lengths) < 2:
        return 0
    if t_finals is None:
        from analysis.timing import DISTANCE_ROWS

        m = sorted(max(math.ceil(L / SEPARATION_SPACING), 2) + 1 for L in lengths)
        return 8 * (3 * sum(m) + 3 * min(m[-1], DISTANCE_ROWS) * m[-1])
    k = max(math.ceil(max(t_finals) / SEPARATION_STEP), 2) + 1
    return 8 * k * (5 * len(lengths) + 6)


def campaign_bytes(
    configs: int, vehicles: int, laws: int, chunk: int, ticks: int, workers: int = 1
) -> int:
    """Peak bytes of a Monte Carlo campaign over its ``workers`` and the process that collects
    it. Each worker draws the initial conditions of every configuration for its chunk
    (position, heading, speed, flight-path angle: 6 values per vehicle) and flies one chunk
    (``flight_bytes``); the collector keeps 5 results per configuration and law (joined into
    one copy at the end) and the tasks (about 1 KiB each)."""
    worker = 8 * 6 * configs * vehicles + flight_bytes(ticks, min(chunk, configs), True)
    collector = 2 * 8 * 5 * configs * laws + 1024 * math.ceil(configs / chunk)
    return workers * worker + collector

"""Time-history results of ``fleetcert simulate``: one writer and one reader for HDF5, CSV and npz.

Every format is written to a temporary file in the target's folder
(``.STEM.XXXXXXXX.part.SUFFIX``) and moved onto the target when the writer closes, completed or
not: a file at the target is either the previous one, untouched, or a whole new one whose
``completed`` and ``reason`` say how the run ended (``completed: false`` with the rows computed
until it stopped). HDF5 is streamed into the temporary file chunk by chunk in SWMR mode and
flushed after every chunk (readable while it runs, and after a SIGKILL, with ``completed:
false``); CSV and npz are written at close. A write that fails (a full disk) ends the writer
with a ResultsError that says what was kept.
"""

from __future__ import annotations

import errno
import json
import math
import os
import shutil
import tempfile
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from types import TracebackType
from typing import Any, NoReturn

import h5py
import numpy as np

from analysis.errors import FleetcertError
from analysis.interrupts import deferred

FORMAT = "fleetcert-results"
FORMAT_VERSION = 1
SUFFIXES = {".h5": "hdf5", ".hdf5": "hdf5", ".csv": "csv", ".npz": "npz"}
# Keys of the file's metadata that are not attrs of the run when read back.
_FILE_KEYS = ("format", "format_version", "vehicles", "signals", "units", "summary")
_RESERVED = (*_FILE_KEYS, "configs", "completed", "reason", "t_stop")
# Bytes kept free beside a streamed HDF5 file for its metadata and its closing.
_MARGIN = 1 << 20


class ResultsError(FleetcertError, ValueError):
    """A results file cannot be written or read; the message names the path and the problem."""


@dataclass(frozen=True)
class Signal:
    """One recorded quantity; ``shape`` is one sample of one vehicle (or of the fleet)."""

    name: str
    shape: tuple[int, ...]
    unit: str
    description: str
    dtype: str = "f8"

    def __post_init__(self) -> None:
        object.__setattr__(self, "shape", tuple(self.shape))
        if not all(isinstance(n, int) and n > 0 for n in self.shape):
            raise ValueError(f"signal {self.name!r}: shape {self.shape} must be positive ints")
        if np.dtype(self.dtype).kind not in "fiub":
            raise ValueError(f"signal {self.name!r}: dtype {self.dtype!r} is not numeric")


@dataclass
class SimulationResults:
    """A results file read back; arrays are (T, *shape), or (B, T, *shape) for B configs."""

    time: np.ndarray
    vehicles: tuple[str, ...]
    vehicle: dict[str, dict[str, np.ndarray]]
    fleet: dict[str, np.ndarray]
    units: dict[str, str]
    attrs: dict[str, Any]
    summary: dict[str, Any]


class ResultsWriter:
    """Record a run tick by tick into ``path``; the suffix chooses the format (see ``SUFFIXES``).

    Output arrays are keyed ``time``, ``vehicles/<vehicle>/<signal>`` and ``fleet/<signal>``.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        vehicles: Sequence[str],
        vehicle_signals: Sequence[Signal],
        fleet_signals: Sequence[Signal],
        attrs: Mapping[str, str | float | int | bool],
        configs: int | None = None,
        chunk: int = 512,
    ) -> None:
        self.path = Path(path)
        self._format = _format_of(self.path)
        if not self.path.parent.is_dir():
            raise ResultsError(f"{self.path}: folder {self.path.parent} does not exist")
        self.vehicles = tuple(vehicles)
        _check_names(self.path, "vehicle", self.vehicles)
        _check_names(self.path, "signal", [s.name for s in (*vehicle_signals, *fleet_signals)])
        if configs is not None and configs < 1 or chunk < 1:
            raise ValueError(f"configs ({configs}) and chunk ({chunk}) must be positive")
        self._configs, self._chunk = configs, chunk
        batch = () if configs is None else (configs,)
        axes = {"vehicle": (*batch, len(self.vehicles)), "fleet": batch}
        self._buffers = {
            scope: [(s, np.zeros((chunk, *axes[scope], *s.shape), s.dtype)) for s in signals]
            for scope, signals in (("vehicle", vehicle_signals), ("fleet", fleet_signals))
        }
        self._names = {scope: {s.name for s, _ in b} for scope, b in self._buffers.items()}
        self._time = np.zeros(chunk)
        self._rows, self._written, self._t_last, self._closed = 0, 0, -math.inf, False
        self._header: dict[str, Any] = {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "vehicles": list(self.vehicles),
            "configs": configs,
            "signals": [
                asdict(s) | {"scope": scope} for scope, b in self._buffers.items() for s, _ in b
            ],
            **_check_attrs(attrs),
            "completed": False,
            "reason": "running",
            "t_stop": math.nan,
            "summary": {},
        }
        self._t_flushed = math.nan  # the last time on disk (HDF5)
        self._error: ResultsError | None = None  # the failed write that ended the writer
        self._tmp: Path | None = None
        self._h5: h5py.File | None = None
        if self._format == "hdf5":
            self._tmp = _temporary(self.path)
            self._room(_MARGIN)
            try:
                self._h5 = _h5_create(self._tmp, self._header, self._blocks(0), chunk)
            except (OSError, RuntimeError) as exc:
                self._fail(exc)
            self._datasets = {key: self._h5[key] for key in self._blocks(0)}
        else:  # CSV and npz keep every block for close
            self._kept = {key: [block] for key, block in self._blocks(0).items()}

    @property
    def t_last(self) -> float:
        """The last time recorded (-inf before the first)."""
        return self._t_last

    def __enter__(self) -> ResultsWriter:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        """Close if not closed yet: completed on a clean exit, else with the exception as reason."""
        if self._closed:
            return
        if exc is None:
            self.close(completed=True)
        elif isinstance(exc, KeyboardInterrupt):
            self.close(completed=False, reason="interrupted (Ctrl-C)")
        else:
            self.close(completed=False, reason=str(exc) or type(exc).__name__)

    def append(
        self, t: float, vehicle: Mapping[str, np.ndarray], fleet: Mapping[str, np.ndarray]
    ) -> None:
        """Record time ``t`` (increasing): vehicle signals ([configs,] n_vehicles, *shape) in the
        order of ``vehicles``, fleet signals ([configs,] *shape)."""
        self.extend(
            np.array([t], dtype=float),
            {k: np.asarray(v)[None] for k, v in vehicle.items()},
            {k: np.asarray(v)[None] for k, v in fleet.items()},
        )

    def extend(
        self, times: np.ndarray, vehicle: Mapping[str, np.ndarray], fleet: Mapping[str, np.ndarray]
    ) -> None:
        """Record the increasing ``times`` (K,) at once: every signal as in :meth:`append` with
        a leading axis of length K. Ctrl-C waits until they are recorded."""
        with deferred():
            self._extend(times, vehicle, fleet)

    def _extend(
        self, times: np.ndarray, vehicle: Mapping[str, np.ndarray], fleet: Mapping[str, np.ndarray]
    ) -> None:
        if self._closed:
            raise RuntimeError(f"{self.path}: the writer is closed")
        times = np.asarray(times, dtype=float)
        K = times.shape[0]
        if K == 0:
            return
        prev = np.concatenate([[self._t_last], times[:-1]])
        bad = ~(np.isfinite(times) & (times > prev))
        if bad.any():
            j = int(np.argmax(bad))
            raise ValueError(f"time {times[j]} does not follow the last time written, {prev[j]}")
        arrays = []
        for scope, values in (("vehicle", vehicle), ("fleet", fleet)):
            if values.keys() != (names := self._names[scope]):
                raise ValueError(
                    f"{scope} signals: missing {sorted(names - values.keys())},"
                    f" unknown {sorted(values.keys() - names)}"
                )
            for s, buffer in self._buffers[scope]:
                value = np.asarray(values[s.name])
                if value.shape != (K, *buffer.shape[1:]):
                    axes = "configs x " * (self._configs is not None)
                    axes += "vehicles x " * (scope == "vehicle")
                    raise ValueError(
                        f"{scope} signal {s.name!r}: expected shape {buffer.shape[1:]}"
                        f" ({axes}{s.shape}) per time, got {value.shape[1:]}"
                    )
                arrays.append((buffer, value))
        done = 0
        while done < K:
            row = self._rows
            take = min(K - done, self._chunk - row)
            for buffer, value in arrays:
                buffer[row : row + take] = value[done : done + take]
            self._time[row : row + take] = times[done : done + take]
            self._rows, done = row + take, done + take
            if self._rows == self._chunk:
                self._flush()
        self._t_last = float(times[-1])

    def close(
        self, *, completed: bool, reason: str = "", summary: Mapping[str, Any] | None = None
    ) -> None:
        """Write what is left with the outcome of the run and its JSON-able ``summary``, then
        move the file onto ``path``; Ctrl-C waits until it is there (and is dropped when the
        run did not complete: it is being ended already). A ResultsError if it cannot be
        written, saying what was kept."""
        if self._error is not None:
            raise self._error
        if self._closed:
            raise RuntimeError(f"{self.path}: the writer is closed")
        summary_json = json.dumps(dict(summary or {}), default=_json_default)
        with deferred(drop=not completed):
            self._flush()
            self._closed = True
            t_stop = self._t_last if math.isfinite(self._t_last) else math.nan
            outcome = {"completed": bool(completed), "reason": reason, "t_stop": t_stop}
            if self._h5 is not None:
                self._room(_MARGIN + len(summary_json))
                self._close_h5()
                self._mark(outcome | {"summary": summary_json})  # SWMR cannot change attrs
            else:
                self._header |= {**outcome, "summary": json.loads(summary_json)}
                arrays = {
                    key: np.concatenate(blocks, axis=_time_axis(key, self._configs))
                    for key, blocks in self._kept.items()
                }
                self._tmp = _temporary(self.path)
                try:
                    write = _write_csv if self._format == "csv" else _write_npz
                    write(self._tmp, self._header, arrays)
                except OSError as exc:
                    self._fail(exc)
            self._move()

    def discard(self) -> None:
        """Close without writing: remove the temporary file, leave ``path`` as it was."""
        if self._closed:
            raise RuntimeError(f"{self.path}: the writer is closed")
        self._closed = True
        with deferred(drop=True):
            self._close_h5(broken=True)
            if self._tmp is not None:
                self._tmp.unlink(missing_ok=True)
                self._tmp = None

    def _blocks(self, rows: int) -> dict[str, np.ndarray]:
        """The first ``rows`` buffered rows of every output array, in its layout."""
        out, vehicle_axis = {}, 1 if self._configs is None else 2
        for s, buffer in self._buffers["vehicle"]:
            for i, v in enumerate(self.vehicles):
                out[f"vehicles/{v}/{s.name}"] = np.take(buffer[:rows], i, axis=vehicle_axis)
        for s, buffer in self._buffers["fleet"]:
            out[f"fleet/{s.name}"] = buffer[:rows].copy()
        if self._configs is not None:  # (rows, B, ...) -> (B, rows, ...)
            out = {key: np.ascontiguousarray(np.swapaxes(b, 0, 1)) for key, b in out.items()}
        out["time"] = self._time[:rows].copy()
        return out

    def _flush(self) -> None:
        """Write the buffered rows to the HDF5 file and flush it, or keep them for close."""
        if self._rows == 0:
            return
        blocks = self._blocks(self._rows)
        if self._h5 is None:
            for key, block in blocks.items():
                self._kept[key].append(block)
        else:
            time = blocks.pop("time")
            self._room(_MARGIN + 2 * sum(b.nbytes for b in blocks.values()))
            try:
                for key, block in blocks.items():
                    self._write(key, block)
                self._h5.flush()  # the signals are on disk before the times that count them
                self._write("time", time)
                self._h5.flush()
            except (OSError, RuntimeError) as exc:
                self._close_h5(broken=True)
                self._fail(exc)
            self._t_flushed = float(time[-1])
        self._rows, self._written = 0, self._written + self._rows

    def _room(self, nbytes: int) -> None:
        """End the writer as on a full disk (before HDF5 meets one) when the folder has less
        than ``nbytes`` free."""
        free = shutil.disk_usage(self.path.parent).free
        if free < nbytes:
            self._fail(OSError(errno.ENOSPC, f"{free} bytes free, {nbytes} needed"))

    def _close_h5(self, broken: bool = False) -> None:
        """Close the HDF5 file, a ResultsError if that fails; ``broken`` (a write failed):
        empty it first, so that HDF5 has room for what it still holds (it crashes the process
        at exit when it cannot close) and ignore its errors."""
        if self._h5 is None:
            return
        h5, self._h5 = self._h5, None
        if broken and self._tmp is not None:
            os.truncate(self._tmp, 0)
        try:
            h5.close()
        except (OSError, RuntimeError) as exc:
            if not broken:
                self._h5 = h5
                self._close_h5(broken=True)
                self._fail(exc)

    def _mark(self, attrs: Mapping[str, Any]) -> None:
        """Set ``attrs`` of the closed HDF5 temporary file."""
        assert self._tmp is not None
        try:
            self._h5 = h5py.File(self._tmp, "r+", libver="latest")
            self._h5.attrs.update(attrs)
            self._h5.flush()
        except (OSError, RuntimeError) as exc:
            self._close_h5(broken=True)
            self._fail(exc)
        self._close_h5()

    def _move(self) -> None:
        """Move the temporary file onto ``path`` with the usual file mode."""
        assert self._tmp is not None
        try:
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(self._tmp, 0o666 & ~umask)  # mkstemp creates 0600
            os.replace(self._tmp, self.path)
        except OSError as exc:
            self._fail(exc)
        self._tmp = None

    def _fail(self, exc: BaseException) -> NoReturn:
        """End the writer on a failed write. An HDF5 file that is still whole keeps its rows on
        disk at ``path``, marked partial; any other temporary file is removed. A ResultsError
        saying what failed and what was kept."""
        self._closed = True
        what = f"{_why(exc)} writing {self.path}"
        if math.isfinite(self._t_last):
            what += f" at t = {self._t_last:.6g} s"
        kept = ""
        if self._h5 is not None and self._error is None:
            self._error = ResultsError(what)  # no second attempt if this one fails too
            self._close_h5()
            if math.isfinite(self._t_flushed):
                self._mark({"completed": False, "reason": what, "t_stop": self._t_flushed})
                self._move()
                kept = (f"kept the results up to t = {self._t_flushed:.6g} s in {self.path} "
                        "(completed: false)")  # fmt: skip
        self._close_h5(broken=True)
        if self._tmp is not None:
            self._tmp.unlink(missing_ok=True)
            self._tmp = None
        if not kept:
            kept = (
                f"kept the previous {self.path} as it was"
                if self.path.exists()
                else f"{self.path} was not written"
            )
        self._error = ResultsError(f"{what}; {kept}")
        raise self._error from None

    def _write(self, key: str, block: np.ndarray) -> None:
        axis, n = _time_axis(key, self._configs), self._written
        self._datasets[key].resize(n + self._rows, axis=axis)
        where = (slice(None),) * axis + (slice(n, n + self._rows),)
        self._datasets[key].write_direct(block, dest_sel=where)


def read_results(path: str | os.PathLike[str]) -> SimulationResults:
    """Read a results file of any format; ``attrs["t_stop"]`` is the last time it holds.

    A results file is untrusted input: every field of its header is checked, every array must
    be one the header declares with its shape and kind, and time must be finite and strictly
    increasing (a run that did not complete may end in rows a killed writer never wrote:
    those are dropped). Anything else is a ResultsError naming the file and the problem.
    """
    path = Path(path)
    kind = _format_of(path)
    if not path.is_file():
        raise ResultsError(
            f"{path}: no such results file (`fleetcert simulate MISSION -o {path}` writes one)"
        )
    try:
        header, arrays = {"hdf5": _read_hdf5, "csv": _read_csv, "npz": _read_npz}[kind](path)
        return _assemble(path, header, arrays)
    except ResultsError:
        raise
    except MemoryError:
        raise ResultsError(f"{path}: declares arrays larger than the memory") from None
    except Exception as exc:  # a damaged file fails in any parser: none may escape unnamed
        raise ResultsError(
            f"{path}: not a readable fleetcert results file ({type(exc).__name__}: {exc})"
        ) from None


def _assemble(
    path: Path, header: dict[str, Any], arrays: dict[str, np.ndarray]
) -> SimulationResults:
    """The results of a checked header and the arrays read, each checked against it."""
    configs = header["configs"]
    batch = () if configs is None else (configs,)
    declared = {"time": ((), "f")}
    for _key, _names, sig in _csv_columns(header):
        declared[_key] = (tuple(sig["shape"]), np.dtype(sig["dtype"]).kind)
    if arrays.keys() != declared.keys():
        missing, extra = sorted(declared.keys() - arrays.keys()), sorted(arrays.keys() - declared)
        raise ResultsError(f"{path}: arrays missing {missing}, not declared {extra}")
    time = arrays.pop("time")
    if time.ndim != 1 or time.dtype.kind != "f":
        raise ResultsError(f"{path}: time is {time.shape} of kind {time.dtype.kind!r}")
    if not header["completed"]:  # rows a killed writer never wrote
        written = np.isfinite(time)
        rows = len(time) if written.all() else int(written.argmin())
        time = time[:rows]
        arrays = {k: a[(slice(None),) * len(batch) + (slice(rows),)] for k, a in arrays.items()}
    bad = ~np.isfinite(time)
    if bad.any():
        raise ResultsError(f"{path}: time is {time[bad][0]} at row {int(np.argmax(bad))}")
    back = np.flatnonzero(np.diff(time) <= 0)
    if back.size:
        k = int(back[0]) + 1
        raise ResultsError(
            f"{path}: time is not increasing: {time[k]:.17g} s at row {k} after {time[k - 1]:.17g}"
        )
    vehicle: dict[str, dict[str, np.ndarray]] = {v: {} for v in header["vehicles"]}
    fleet: dict[str, np.ndarray] = {}
    for key, array in arrays.items():
        shape, kind = declared[key]
        if array.shape != (*batch, len(time), *shape) or array.dtype.kind != kind:
            raise ResultsError(
                f"{path}: {key} is {array.shape} of kind {array.dtype.kind!r}, the header "
                f"declares {(*batch, len(time), *shape)} of kind {kind!r}"
            )
        scope, *names = key.split("/")
        if scope == "vehicles":
            vehicle[names[0]][names[1]] = array
        else:
            fleet[names[0]] = array
    attrs = {k: v for k, v in header.items() if k not in _FILE_KEYS}
    attrs["t_stop"] = float(time[-1]) if len(time) else math.nan
    units = {s["name"]: s["unit"] for s in header["signals"]}
    return SimulationResults(
        time, tuple(header["vehicles"]), vehicle, fleet, units, attrs, header["summary"]
    )


def _format_of(path: Path) -> str:
    kind = SUFFIXES.get(path.suffix.lower())
    if kind is None:
        accepted = ", ".join(SUFFIXES)
        raise ResultsError(f"{path}: unknown results suffix {path.suffix!r}; use {accepted}")
    return kind


def _time_axis(key: str, configs: int | None) -> int:
    return 0 if key == "time" or configs is None else 1


def _check_names(path: Path, kind: str, names: Sequence[str]) -> None:
    """Names become HDF5 groups and datasets (vehicle names come from the mission file)."""
    bad = [n for n in names if not n or "/" in n or n == "."]
    if bad:
        raise ResultsError(f"{path}: {kind} names {bad} are empty, '.' or contain '/'")
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise ResultsError(f"{path}: {kind} names {repeated} are given more than once")


def _check_attrs(attrs: Mapping[str, Any]) -> dict[str, str | float | int | bool]:
    out = {}
    for key, value in attrs.items():
        if key in _RESERVED or ": " in key or "\n" in key:
            raise ValueError(f"attr name {key!r} is reserved or contains ': ' or a newline")
        value = value.item() if isinstance(value, np.generic) else value
        if not isinstance(value, str | float | int | bool):
            raise ValueError(f"attr {key!r}: {value!r} is not a str, float, int or bool")
        out[key] = value
    return out


def _json_default(value: Any) -> Any:
    """numpy scalars and arrays in a summary become plain JSON."""
    if isinstance(value, np.generic | np.ndarray):
        return value.tolist()
    raise TypeError(f"summary value {value!r} of type {type(value).__name__} is not JSON-able")


def _check_header(path: Path, header: Mapping[str, Any]) -> None:
    """Every field a reader relies on, with its type; a ResultsError naming the first wrong."""
    _check_format(path, header)

    def wrong(field: str, expected: str) -> ResultsError:
        return ResultsError(f"{path}: header field {field} is {header.get(field)!r}: {expected}")

    vehicles = header.get("vehicles")
    if not isinstance(vehicles, list) or not all(isinstance(v, str) for v in vehicles):
        raise wrong("vehicles", "expected a list of names")
    _check_names(path, "vehicle", vehicles)
    configs = header.get("configs")
    if configs is not None and not (_is_int(configs) and configs >= 1):
        raise wrong("configs", "expected a positive integer or none")
    if not isinstance(header.get("completed"), bool):
        raise wrong("completed", "expected true or false")
    if not isinstance(header.get("reason", ""), str):
        raise wrong("reason", "expected a text")
    if not isinstance(header.get("summary"), dict):
        raise wrong("summary", "expected a JSON object")
    signals = header.get("signals")
    if not isinstance(signals, list) or not signals:
        raise wrong("signals", "expected a list of signals")
    for s in signals:
        ok = (
            isinstance(s, dict)
            and isinstance(s.get("name"), str)
            and isinstance(s.get("unit"), str)
            and s.get("scope") in ("vehicle", "fleet")
            and isinstance(s.get("shape"), list)
            and all(_is_int(n) and 0 < n <= 1 << 16 for n in s["shape"])
            and s.get("dtype") in _DTYPES
        )
        if not ok:
            raise ResultsError(
                f"{path}: header signal {s!r} is not a signal (name, shape, unit, dtype one "
                f"of {_DTYPES}, scope vehicle or fleet)"
            )
    _check_names(path, "signal", [s["name"] for s in signals])


def _check_format(path: Path, header: Mapping[str, Any]) -> None:
    if header.get("format") != FORMAT:
        raise ResultsError(
            f"{path}: not a fleetcert results file (format {header.get('format')!r})"
        )
    version = header.get("format_version")
    if not isinstance(version, int) or isinstance(version, bool) or version < 1:
        raise ResultsError(f"{path}: format_version {version!r} is not a positive integer")
    if version > FORMAT_VERSION:
        raise ResultsError(
            f"{path}: format version {version} is newer than this fleetcert reads "
            f"({FORMAT_VERSION}); update fleetcert"
        )


_DTYPES = ("f8", "f4", "i4", "i8", "u1", "b1")


def _is_int(x: Any) -> bool:
    return isinstance(x, int) and not isinstance(x, bool)


def _h5_truncated(path: Path) -> bool:
    """True when an HDF5 file (superblock version 2 or 3, as h5py writes with libver latest)
    is shorter than the end-of-file address its superblock stores: it was cut short."""
    with open(path, "rb") as f:
        head = f.read(36)
    if len(head) < 36 or head[:8] != b"\x89HDF\r\n\x1a\n" or head[8] not in (2, 3) or head[9] != 8:
        return False
    return int.from_bytes(head[28:36], "little") > path.stat().st_size


def _temporary(path: Path) -> Path:
    """A new empty file beside ``path`` that becomes it when complete (or partial)."""
    try:
        fd, name = tempfile.mkstemp(
            dir=path.parent, prefix=f".{path.stem}.", suffix=f".part{path.suffix}"
        )
    except OSError as exc:
        raise ResultsError(f"{path}: cannot write in {path.parent} ({_why(exc)})") from None
    os.close(fd)
    return Path(name)


def _why(exc: BaseException) -> str:
    """'disk full', or the system's words for a failed write."""
    code = getattr(exc, "errno", None)
    if code in (errno.ENOSPC, errno.EDQUOT) or "No space left on device" in str(exc):
        return "disk full"
    return f"cannot write ({getattr(exc, 'strerror', None) or exc})"


def _h5_create(
    path: Path, header: Mapping[str, Any], empty: Mapping[str, np.ndarray], chunk: int
) -> h5py.File:
    """A new file in SWMR mode, with every dataset at zero rows and the run marked as running."""
    f = h5py.File(path, "w", libver="latest", track_order=True)
    try:
        # vehicles and signals are the groups and datasets; configs 0: no config axis
        skip = {"vehicles", "signals", "configs", "summary"}
        f.attrs.update({k: v for k, v in header.items() if k not in skip})
        f.attrs.update(configs=header["configs"] or 0, summary="{}")
        for group in ("vehicles", *(f"vehicles/{v}" for v in header["vehicles"]), "fleet"):
            f.create_group(group, track_order=True)
        signals = {s["name"]: s for s in header["signals"]}
        for key, array in empty.items():
            axis = _time_axis(key, header["configs"])
            before, after = array.shape[:axis], array.shape[axis + 1 :]
            # a chunk is `chunk` rows of as many configs as fit in 1 MiB (at least one)
            per_chunk = chunk * array.itemsize * math.prod(after)
            configs = tuple(max(1, min(n, (1 << 20) // per_chunk)) for n in before)
            dataset = f.create_dataset(
                key, data=array, chunks=(*configs, chunk, *after), maxshape=(*before, None, *after),
                fillvalue=math.nan if key == "time" else None,
            )  # fmt: skip
            s = {"unit": "s", "description": "simulation time"} if key == "time" else None
            s = s or signals[key.rsplit("/", 1)[1]]
            dataset.attrs.update(unit=s["unit"], description=s["description"])
        f.swmr_mode = True
        f.flush()
    except BaseException:
        os.truncate(path, 0)  # room for HDF5 to close (it crashes the process when it cannot)
        try:
            f.close()
        except (OSError, RuntimeError):
            pass
        raise
    return f


def _read_hdf5(path: Path) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    if _h5_truncated(path):
        raise ResultsError(f"{path}: the HDF5 file is cut short (truncated)")
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        if "already open for write" not in str(exc):
            raise
        f = h5py.File(path, "r", swmr=True)  # a writer that is running or was killed
    with f:
        header = {k: v.item() if isinstance(v, np.generic) else v for k, v in f.attrs.items()}
        _check_format(path, header)
        header["summary"] = json.loads(header.get("summary", "null"))
        header["configs"] = header.get("configs") or None
        header["vehicles"] = list(f["vehicles"])
        datasets = {"time": f["time"]}
        for v in header["vehicles"]:
            datasets |= {f"vehicles/{v}/{n}": d for n, d in f["vehicles"][v].items()}
        datasets |= {f"fleet/{n}": d for n, d in f["fleet"].items()}
        header["signals"] = _h5_signals(datasets, header["vehicles"], header["configs"])
        _check_header(path, header)
        axes = {key: _time_axis(key, header["configs"]) for key in datasets}
        # A writer killed inside a flush may have grown some datasets without writing them:
        # keep the rows that all hold (the reader drops those whose time is not written).
        rows = min(d.shape[axes[key]] for key, d in datasets.items())
        arrays = {
            key: d[(slice(None),) * axes[key] + (slice(rows),)] for key, d in datasets.items()
        }
    return header, arrays


def _h5_signals(
    datasets: Mapping[str, h5py.Dataset], vehicles: Sequence[str], configs: int | None
) -> list[dict[str, Any]]:
    """The signal list of an HDF5 file, as the other formats store it: the datasets of its
    first vehicle and of the fleet (every other vehicle is checked against it on reading)."""
    first = f"vehicles/{vehicles[0]}/" if vehicles else None
    out = []
    for key, d in datasets.items():
        if key == "time" or (key.startswith("vehicles/") and not key.startswith(str(first))):
            continue
        out.append({
            "name": key.rsplit("/", 1)[1],
            "unit": d.attrs.get("unit"),
            "shape": list(d.shape[_time_axis(key, configs) + 1 :]),
            "dtype": d.dtype.str[1:],
            "scope": "fleet" if key.startswith("fleet/") else "vehicle",
        })  # fmt: skip
    return out


def _csv_columns(header: Mapping[str, Any]) -> Iterator[tuple[str, list[str], dict[str, Any]]]:
    """(array key, column names, signal metadata) of every signal, in column order."""
    owners = [(f"vehicles/{v}", v, "vehicle") for v in header["vehicles"]]
    for group, prefix, scope in [*owners, ("fleet", "fleet", "fleet")]:
        for s in (s for s in header["signals"] if s["scope"] == scope):
            names = [".".join([prefix, s["name"], *map(str, i)]) for i in np.ndindex(*s["shape"])]
            yield f"{group}/{s['name']}", names, s


def _write_csv(path: Path, header: Mapping[str, Any], arrays: Mapping[str, np.ndarray]) -> None:
    configs, time = header["configs"], arrays["time"]
    rows = len(time) * (configs or 1)
    names, units, fmts = ["time"], ["s"], ["%.17g"]
    columns = [np.repeat(time, configs or 1)[:, None]]
    if configs is not None:
        names, units, fmts = [*names, "config"], [*units, "1"], [*fmts, "%d"]
        columns.append(np.tile(np.arange(configs), len(time))[:, None])
    for key, column_names, s in _csv_columns(header):
        array = arrays[key] if configs is None else np.swapaxes(arrays[key], 0, 1)
        columns.append(array.reshape(rows, len(column_names)))
        names += column_names
        units += [s["unit"]] * len(column_names)
        fmts += ["%d" if np.dtype(s["dtype"]).kind in "iub" else "%.17g"] * len(column_names)
    with open(path, "w", newline="") as f:
        for key, value in header.items():
            f.write(f"# {key}: {json.dumps(value)}\n")
        f.write(f"# units: {json.dumps(units)}\n{','.join(names)}\n")
        np.savetxt(f, np.hstack(columns), fmt=fmts, delimiter=",")


def _read_csv(path: Path) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    header: dict[str, Any] = {}
    with open(path, newline="") as f:
        line = f.readline()
        while line.startswith("# "):
            key, _, value = line[2:].partition(": ")
            header[key] = json.loads(value)
            line = f.readline()
        _check_header(path, header)
        lines = f.read().splitlines()
    columns, configs = list(_csv_columns(header)), header["configs"]
    expected = ["time"] + ["config"] * (configs is not None)
    expected += [name for _, names, _ in columns for name in names]
    if line.rstrip("\r\n").split(",") != expected:
        raise ResultsError(f"{path}: the column names do not match the signals of the header")
    data = np.loadtxt(lines, delimiter=",", ndmin=2) if lines else np.zeros((0, len(expected)))
    data = data.reshape(len(data) // (configs or 1), configs or 1, len(expected))
    arrays = {"time": data[:, 0, 0].copy()}
    start = 1 + (configs is not None)
    for key, names, s in columns:
        block = data[:, :, start : start + len(names)].reshape(*data.shape[:2], *s["shape"])
        if np.dtype(s["dtype"]).kind in "iub" and not np.all(block == np.round(block)):
            raise ResultsError(f"{path}: the columns of {s['name']!r} hold values that are "
                               f"not integers ({s['dtype']})")  # fmt: skip
        block = block.astype(s["dtype"])
        arrays[key] = block[:, 0] if configs is None else np.swapaxes(block, 0, 1)
        start += len(names)
    return header, arrays


def _write_npz(path: Path, header: Mapping[str, Any], arrays: Mapping[str, np.ndarray]) -> None:
    with open(path, "wb") as f:  # a file object: numpy would append ".npz" to a name ending ".NPZ"
        np.savez(f, allow_pickle=False, meta=np.array(json.dumps(header)), **arrays)


def _read_npz(path: Path) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    with np.load(path, allow_pickle=False) as z:
        header = json.loads(str(z["meta"]))
        _check_header(path, header)
        return header, {key: z[key] for key in z.files if key != "meta"}

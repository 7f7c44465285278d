"""The resumable store of a campaign: ``manifest.json`` (the campaign: mission sha256, seed,
laws, configurations, chunk size; and, per finished chunk, the sha256, size and array shapes
of its file) and one ``chunk-NNNNN.npz`` per finished chunk. A chunk file is written
atomically, then recorded in the manifest (rewritten atomically), so that an interrupted
campaign resumes where it stopped, with no partial chunk, and a store is never mixed with
another campaign's.

Every stored chunk is verified before it is used. A chunk that is missing, truncated or
unreadable (or not a regular file), copied from another store, under another chunk's name,
not recorded in the manifest or with values its campaign cannot hold (NaN times, wrong
shapes) is named in a :class:`StoreWarning` and computed again (the manifest knows what
belongs, so nothing is lost but time); a ``chunk-*`` file that is no chunk of the campaign is
named and ignored. A manifest that is unreadable or not a campaign's is an error: the store
cannot tell what belongs to it. Chunks hold plain arrays and are read without pickle.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import re
import tempfile
import warnings
import zipfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from analysis.errors import FleetcertError
from analysis.outputs import check_output_folder

CHUNK_FILE = re.compile(r"chunk-(\d{5})\.npz")
"""The name of a chunk file; its index is the number."""


class StoreError(FleetcertError):
    """A campaign store cannot be used: it belongs to another campaign, is unreadable or
    cannot be written."""


class StoreWarning(UserWarning):
    """A stored chunk failed its verification and is computed again, or a file is ignored."""


class CampaignStore:
    """``directory`` holding ``manifest.json`` and ``chunk-NNNNN.npz`` files; ``manifest``
    describes the campaign (JSON data; the key ``chunks`` is the store's own)."""

    def __init__(self, directory: str | os.PathLike[str], manifest: dict[str, Any]) -> None:
        self.dir = Path(directory)
        check_output_folder("--store", self.dir, self.dir)  # before any work
        try:
            self.dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise StoreError(f"--store {self.dir}: cannot create it ({exc.strerror})") from None
        self.manifest = {k: v for k, v in manifest.items() if k != "chunks"}
        self.chunks: dict[str, dict[str, Any]] = {}
        path = self.dir / "manifest.json"
        if path.exists():
            old = _read_manifest(path)
            diff = sorted(k for k in self.manifest.keys() | old.keys() - {"chunks"}
                          if old.get(k) != self.manifest.get(k))  # fmt: skip
            if diff:
                detail = "; ".join(f"{k}: store {old.get(k)!r}, campaign {manifest.get(k)!r}"
                                   for k in diff)  # fmt: skip
                raise StoreError(
                    f"--store {self.dir}: made for another campaign ({detail}); use a new folder"
                )
            self.chunks = _records(path, old.get("chunks", {}))
        else:
            self._write_manifest()

    def _chunk_path(self, index: int) -> Path:
        return self.dir / f"chunk-{index:05d}.npz"

    def load(
        self, rows: Sequence[int], problem: Callable[[int, dict[str, np.ndarray]], str | None]
    ) -> dict[int, dict[str, np.ndarray]]:
        """The stored chunks that verify, by index: chunk k must hold ``rows[k]`` rows, match
        its record (sha256, shapes) and pass ``problem(k, arrays)`` (None: no problem). Every
        other chunk is named in a StoreWarning and left to compute again."""
        found = {}
        for p in sorted(self.dir.glob("chunk-*")):
            m = CHUNK_FILE.fullmatch(p.name)
            if m is None or int(m[1]) >= len(rows):
                _warn(f"{p}: not a chunk of this campaign ({len(rows)} chunks): ignored")
            else:
                found[int(m[1])] = p
        for key in sorted(self.chunks):
            if int(key) not in found and int(key) < len(rows):
                _warn(f"{self._chunk_path(int(key))}: recorded in the manifest but missing: "
                      "computed again")  # fmt: skip
        out = {}
        for k, p in sorted(found.items()):
            arrays, why = self._verified(k, p, rows[k])
            if why is None:
                why = problem(k, arrays)
            if why is None:
                out[k] = arrays
            else:
                _warn(f"{p}: {why}: computed again")
        return out

    def _verified(
        self, index: int, path: Path, rows: int
    ) -> tuple[dict[str, np.ndarray], str | None]:
        record = self.chunks.get(f"{index:05d}")
        if record is None:
            return {}, "not recorded in the manifest (an interrupted save, or another store's)"
        if not path.is_file():  # a FIFO would block the read
            return {}, "not a regular file"
        mismatch = ("its size or sha256 is not the one recorded (truncated, damaged, another "
                    "chunk's or another store's)")  # fmt: skip
        try:
            if path.stat().st_size != record["bytes"]:  # before reading a file of any size
                return {}, mismatch
            data = path.read_bytes()
        except OSError as exc:
            return {}, f"unreadable ({exc.strerror})"
        if hashlib.sha256(data).hexdigest() != record["sha256"]:
            return {}, mismatch
        try:
            with np.load(io.BytesIO(data), allow_pickle=False) as npz:  # the bytes checked
                arrays = {k: npz[k] for k in npz.files}
        except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
            return {}, f"unreadable ({exc})"
        shapes = {k: list(v.shape) for k, v in arrays.items()}
        if shapes != record["shapes"] or any(s[:1] != [rows] for s in shapes.values()):
            return {}, f"shapes {shapes}: expected the recorded ones, of {rows} rows each"
        return arrays, None

    def save(self, index: int, arrays: dict[str, np.ndarray]) -> None:
        """Store one finished chunk (atomically: a killed write leaves no partial file), then
        record its sha256 and shapes in the manifest."""
        buf = io.BytesIO()
        np.savez(buf, allow_pickle=False, **arrays)
        data = buf.getvalue()
        self._write(self._chunk_path(index).name, data)
        self.chunks[f"{index:05d}"] = {
            "sha256": hashlib.sha256(data).hexdigest(),
            "bytes": len(data),
            "shapes": {k: list(np.shape(v)) for k, v in arrays.items()},
        }
        self._write_manifest()

    def _write_manifest(self) -> None:
        doc = self.manifest | {"chunks": self.chunks}
        self._write("manifest.json", json.dumps(doc, indent=2, sort_keys=True).encode())

    def _write(self, name: str, data: bytes) -> None:
        try:
            _atomic_write(self.dir / name, data)
        except OSError as exc:
            raise StoreError(
                f"--store {self.dir}: cannot write {name} ({exc.strerror}); the chunks stored "
                "so far are kept: make room and run the same command to resume"
            ) from None


def _warn(message: str) -> None:
    warnings.warn(message, StoreWarning, stacklevel=3)


def _read_manifest(path: Path) -> dict[str, Any]:
    if not path.is_file():  # a FIFO would block the read
        raise StoreError(f"{path}: not a regular file (a folder, FIFO or device); use a new folder")
    try:
        old = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise StoreError(f"{path}: unreadable manifest ({exc}); use a new folder") from None
    if not isinstance(old, dict):
        raise StoreError(
            f"{path}: not a campaign manifest (a JSON {type(old).__name__}, expected an object "
            "with mission_sha256, seed, laws, configs and chunk); use a new folder"
        )
    return old


def _records(path: Path, chunks: Any) -> dict[str, dict[str, Any]]:
    """The manifest's chunk records, each {"sha256": hex, "bytes": size, "shapes": {name:
    [n, ...]}}."""

    def valid(key: Any, rec: Any) -> bool:
        return (isinstance(key, str) and key.isdigit() and len(key) == 5
                and isinstance(rec, dict) and isinstance(rec.get("sha256"), str)
                and isinstance(rec.get("bytes"), int)
                and isinstance(rec.get("shapes"), dict))  # fmt: skip

    if not isinstance(chunks, dict) or not all(valid(k, r) for k, r in chunks.items()):
        raise StoreError(
            f"{path}: chunks: expected an object of chunk records "
            '{"NNNNN": {"sha256": ..., "bytes": ..., "shapes": ...}}; use a new folder'
        )
    return chunks


def _atomic_write(path: Path, data: bytes) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise

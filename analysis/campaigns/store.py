"""The resumable store of a campaign: a manifest (mission sha256, seed, laws, configurations,
chunk size) and one file per finished chunk, written atomically, so that an interrupted
campaign resumes where it stopped and a store is never mixed with another campaign's."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from analysis.errors import FleetcertError


class StoreError(FleetcertError):
    """A campaign store cannot be used: it belongs to another campaign, or is unreadable."""


class CampaignStore:
    """``directory`` holding ``manifest.json`` and ``chunk-NNNNN.npz`` files."""

    def __init__(self, directory: str | os.PathLike[str], manifest: dict[str, Any]) -> None:
        self.dir = Path(directory)
        self.manifest = manifest
        self.dir.mkdir(parents=True, exist_ok=True)
        path = self.dir / "manifest.json"
        if path.exists():
            try:
                old = json.loads(path.read_text())
            except (OSError, ValueError) as exc:
                raise StoreError(f"{path}: unreadable manifest ({exc})") from None
            diff = sorted(k for k in manifest.keys() | old.keys() if old.get(k) != manifest.get(k))
            if diff:
                detail = "; ".join(f"{k}: store {old.get(k)!r}, campaign {manifest.get(k)!r}"
                                   for k in diff)  # fmt: skip
                raise StoreError(
                    f"--store {self.dir}: made for another campaign ({detail}); use a new folder"
                )
        else:
            _atomic_write(path, json.dumps(manifest, indent=2, sort_keys=True).encode())

    def _chunk_path(self, index: int) -> Path:
        return self.dir / f"chunk-{index:05d}.npz"

    def done(self) -> set[int]:
        """Indices of the chunks already stored."""
        return {int(p.stem.split("-")[1]) for p in self.dir.glob("chunk-*.npz")}

    def save(self, index: int, arrays: dict[str, np.ndarray]) -> None:
        """Store one finished chunk (atomically: a killed write leaves no partial file)."""
        fd, tmp = tempfile.mkstemp(dir=self.dir, prefix=".chunk-", suffix=".npz")
        try:
            with os.fdopen(fd, "wb") as fh:
                np.savez(fh, allow_pickle=False, **arrays)
            os.replace(tmp, self._chunk_path(index))
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise

    def load(self, index: int) -> dict[str, np.ndarray]:
        with np.load(self._chunk_path(index)) as data:
            return {k: data[k] for k in data.files}


def _atomic_write(path: Path, data: bytes) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-")
    with os.fdopen(fd, "wb") as fh:
        fh.write(data)
    os.replace(tmp, path)

"""Output paths checked before any work, so that a command fails at once and never destroys an
input: ``-o`` files, ``--plot`` and ``--copy`` folders.

A results, mission or report file may not be written over a file the command reads (the
mission, a data file it names, an FMU, a results file), whether by the same name, a symbolic
link or a hard link, nor over something that is not a regular file (a folder, a FIFO that would
block the writer, a device). Its folder must exist and take a new file (tried by creating one:
permission bits say nothing to root or of a read-only file system); the room a results file
needs is checked by ``analysis.memory_budget.check_disk``.
"""

from __future__ import annotations

import dataclasses
import os
import stat
import tempfile
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from analysis.errors import FleetcertError


def input_files(root: Any, *also: str | os.PathLike[str] | None) -> list[Path]:
    """Every existing file a loaded mission (or goal) refers to: its own file and each Path
    or FMU file name among its fields, found by walking its dataclasses; and each existing
    file of ``also`` (the other files a command reads, e.g. a results file)."""
    found: list[Path] = [Path(p) for p in also if p is not None and Path(p).is_file()]
    seen: set[int] = set()

    def walk(x: Any) -> None:
        if id(x) in seen:
            return
        seen.add(id(x))
        if isinstance(x, Path):
            if x.is_file():
                found.append(x)
        elif isinstance(x, str):
            if x.endswith(".fmu") and Path(x).is_file():
                found.append(Path(x))
        elif dataclasses.is_dataclass(x) and not isinstance(x, type):
            for f in dataclasses.fields(x):
                walk(getattr(x, f.name, None))
        elif isinstance(x, (list, tuple)):
            for y in x:
                walk(y)
        elif isinstance(x, dict):
            for y in x.values():
                walk(y)

    walk(root)
    return found


def _same_file(a: Path, b: Path) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def check_output_file(
    flag: str, path: Path, inputs: Iterable[Path], folder_must_exist: bool = True
) -> None:
    """A FleetcertError if ``path`` cannot be written or would overwrite one of ``inputs``;
    with ``folder_must_exist`` False a missing folder is left to the caller (to create)."""
    if path.is_dir():
        raise FleetcertError(f"{flag} {path}: is a folder; give a file name")
    if path.exists() or path.is_symlink():
        try:
            mode = os.stat(path).st_mode
        except OSError as exc:
            raise FleetcertError(f"{flag} {path}: cannot be read ({exc.strerror})") from None
        if not stat.S_ISREG(mode):
            raise FleetcertError(f"{flag} {path}: is not a regular file (a FIFO or a device)")
        for source in inputs:
            if _same_file(path, source):
                raise FleetcertError(
                    f"{flag} {path}: is the input {source} (by name or by a link); writing "
                    "there would destroy it: give another file name"
                )
    folder = path.parent if str(path.parent) else Path(".")
    if not folder_must_exist and not folder.exists():
        return
    if not folder.is_dir():
        raise FleetcertError(f"{flag} {path}: folder {folder} does not exist")
    _probe(flag, path, folder)


def check_output_folder(flag: str, target: Path, folder: Path | None = None) -> None:
    """A FleetcertError unless ``folder`` (default ``target``), existing or to be created, can
    receive new files: it (or its nearest existing ancestor) is a folder that takes one."""
    folder = target if folder is None else folder
    if folder.exists() and not folder.is_dir():
        raise FleetcertError(f"{flag} {target}: {folder} is not a folder")
    anc = folder.absolute()
    while not anc.exists() and anc != anc.parent:
        anc = anc.parent
    if not anc.is_dir():
        raise FleetcertError(f"{flag} {target}: {anc} is not a folder")
    _probe(flag, target, anc)


def _probe(flag: str, target: Path, folder: Path) -> None:
    """Create and remove a file in ``folder``: the only test that holds for root and for a
    read-only file system."""
    try:
        fd, name = tempfile.mkstemp(dir=folder, prefix=".fleetcert-probe-")
        os.close(fd)
        os.unlink(name)
    except OSError as exc:
        raise FleetcertError(
            f"{flag} {target}: the folder {folder} is not writable ({exc.strerror or exc})"
        ) from None

"""Safe inspection and extraction of an FMU archive (a zip of native code and XML).

Every entry is checked before anything is written: no absolute paths, no ``..`` components,
no drive letters or backslashes, no links that escape the archive, bounded entry count, total
uncompressed size and compression ratio. Extraction then streams each entry into a fresh
temporary folder, counting the bytes actually inflated (the sizes in a zip header are claims,
not facts), and the folder is removed when the ``extracted`` context ends, also on failure.
"""

from __future__ import annotations

import contextlib
import os
import posixpath
import shutil
import stat
import tempfile
import zipfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from analysis.errors import FMUError

MiB = 1 << 20


@dataclass(frozen=True)
class ArchiveLimits:
    """Bounds on what an FMU archive may inflate to.

    Defaults: 512 MiB uncompressed in total, 10 000 entries, a compression ratio of at most 100
    for any entry larger than 1 MiB and for the archive as a whole (native code and XML compress
    3-10x; a zip bomb compresses zeros ~1000x), and 16 MiB for modelDescription.xml.
    """

    max_total_size: int = 512 * MiB
    max_entries: int = 10_000
    max_ratio: float = 100.0
    ratio_min_size: int = 1 * MiB
    max_description_size: int = 16 * MiB

    def __post_init__(self) -> None:
        for name in ("max_total_size", "max_entries", "ratio_min_size", "max_description_size"):
            if int(getattr(self, name)) < 0:
                raise ValueError(f"ArchiveLimits.{name} = {getattr(self, name)}, expected >= 0")
        if not self.max_ratio > 0:
            raise ValueError(f"ArchiveLimits.max_ratio = {self.max_ratio}, expected > 0")


DEFAULT_LIMITS = ArchiveLimits()


def _is_link(info: zipfile.ZipInfo) -> bool:
    return info.create_system == 3 and stat.S_ISLNK(info.external_attr >> 16)


def _entry_problem(name: str) -> str | None:
    """Why an entry name is unsafe to extract, or None when it stays inside the folder."""
    if "\x00" in name:
        return "contains a NUL character"
    if "\\" in name:
        return "contains a backslash"
    if name.startswith("/"):
        return "is an absolute path"
    if len(name) >= 2 and name[1] == ":":
        return "starts with a drive letter"
    if ".." in name.split("/"):
        return "contains a '..' component"
    return None


def _link_target_problem(name: str, target: str) -> str | None:
    """Why a link entry ``name -> target`` escapes the folder, or None when it stays inside."""
    if target.startswith("/") or "\\" in target or (len(target) >= 2 and target[1] == ":"):
        return f"is a link to the absolute path {target!r}"
    resolved = posixpath.normpath(posixpath.join(posixpath.dirname(name), target))
    if resolved == ".." or resolved.startswith("../"):
        return f"is a link to {target!r}, outside the archive"
    return None


def inspect_archive(path: str | os.PathLike, limits: ArchiveLimits = DEFAULT_LIMITS) -> list[str]:
    """Problems that make the archive at ``path`` unsafe to extract (empty list when safe).

    Only the central directory and the targets of link entries are read; nothing is written.
    """
    path = Path(path)
    try:
        zf = zipfile.ZipFile(path)
    except FileNotFoundError:
        return [f"{path}: no such file"]
    except (zipfile.BadZipFile, OSError) as exc:
        return [f"{path}: not a zip archive ({exc})"]
    problems: list[str] = []
    with zf:
        infos = zf.infolist()
        if len(infos) > limits.max_entries:
            problems.append(
                f"{path}: {len(infos)} entries, more than the limit of {limits.max_entries}"
            )
        total = 0
        compressed = 0
        seen: set[str] = set()
        for info in infos:
            name = info.filename
            why = _entry_problem(name)
            if why is not None:
                problems.append(f"{path}: entry {name!r} {why}")
                continue
            normalized = posixpath.normpath(name)
            if normalized in seen:
                problems.append(f"{path}: entry {name!r} appears more than once")
            seen.add(normalized)
            total += info.file_size
            compressed += info.compress_size
            if info.file_size >= limits.ratio_min_size:
                ratio = info.file_size / max(info.compress_size, 1)
                if ratio > limits.max_ratio:
                    problems.append(
                        f"{path}: entry {name!r} inflates {info.compress_size} bytes to "
                        f"{info.file_size} (ratio {ratio:.0f}, limit {limits.max_ratio:g})"
                    )
            if _is_link(info):
                if info.file_size > 4096:
                    problems.append(
                        f"{path}: link entry {name!r} has a {info.file_size}-byte target"
                    )
                    continue
                target = zf.read(info).decode("utf-8", errors="replace")
                why = _link_target_problem(name, target)
                if why is not None:
                    problems.append(f"{path}: entry {name!r} {why}")
        if total > limits.max_total_size:
            problems.append(
                f"{path}: inflates to {total} bytes, more than the limit of "
                f"{limits.max_total_size} bytes"
            )
        if total >= limits.ratio_min_size and total / max(compressed, 1) > limits.max_ratio:
            problems.append(
                f"{path}: the archive inflates {compressed} bytes to {total} "
                f"(ratio {total / max(compressed, 1):.0f}, limit {limits.max_ratio:g})"
            )
        md = [i for i in infos if posixpath.normpath(i.filename) == "modelDescription.xml"]
        if not md:
            problems.append(f"{path}: no modelDescription.xml at the top of the archive")
        elif md[0].file_size > limits.max_description_size:
            problems.append(
                f"{path}: modelDescription.xml is {md[0].file_size} bytes, more than the limit "
                f"of {limits.max_description_size}"
            )
    return problems


def _extract_into(zf: zipfile.ZipFile, root: Path, limits: ArchiveLimits, label: str) -> None:
    root_real = root.resolve()
    budget = limits.max_total_size
    links: list[tuple[str, str]] = []
    for info in zf.infolist():
        name = posixpath.normpath(info.filename)
        if _is_link(info):
            links.append((name, zf.read(info).decode("utf-8", errors="replace")))
            continue
        target = root_real / name
        if target.resolve() != target or root_real not in target.parents:
            raise FMUError(f"{label}: entry {info.filename!r} would be written outside {root}")
        if info.is_dir():
            target.mkdir(parents=True, exist_ok=True)
            continue
        target.parent.mkdir(parents=True, exist_ok=True)
        flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0)
        written = 0
        with zf.open(info) as src, os.fdopen(os.open(target, flags, 0o600), "wb") as dst:
            while chunk := src.read(MiB):
                written += len(chunk)
                budget -= len(chunk)
                if written > info.file_size or budget < 0:
                    raise FMUError(
                        f"{label}: entry {info.filename!r} inflates beyond its declared size or "
                        f"the limit of {limits.max_total_size} bytes"
                    )
                dst.write(chunk)
    # Links are never created: one that stays inside becomes a copy of its (regular) target.
    for name, link in links:
        source = (root_real / posixpath.dirname(name) / link).resolve()
        dest = root_real / name
        if root_real in source.parents and source.is_file() and not dest.exists():
            dest.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(source, dest)


@contextlib.contextmanager
def extracted(path: str | os.PathLike, limits: ArchiveLimits = DEFAULT_LIMITS) -> Iterator[Path]:
    """Check the archive, extract it into a new temporary folder, yield the folder, remove it.

    Raises FMUError listing every problem when the archive is unsafe; nothing is written then.
    """
    problems = inspect_archive(path, limits)
    if problems:
        raise FMUError("unsafe FMU archive:\n  " + "\n  ".join(problems))
    root = Path(tempfile.mkdtemp(prefix="fleetcert-fmu-"))
    try:
        with zipfile.ZipFile(path) as zf:
            _extract_into(zf, root, limits, str(path))
        yield root
    finally:
        shutil.rmtree(root, ignore_errors=True)


def read_description_bytes(
    path: str | os.PathLike, limits: ArchiveLimits = DEFAULT_LIMITS
) -> bytes:
    """The raw modelDescription.xml of an FMU archive, read with the size limit enforced."""
    with zipfile.ZipFile(path) as zf:
        names = [
            i for i in zf.infolist() if posixpath.normpath(i.filename) == "modelDescription.xml"
        ]
        if not names:
            raise FMUError(f"{path}: no modelDescription.xml at the top of the archive")
        with zf.open(names[0]) as f:
            data = f.read(limits.max_description_size + 1)
    if len(data) > limits.max_description_size:
        raise FMUError(
            f"{path}: modelDescription.xml is larger than {limits.max_description_size} bytes"
        )
    return data

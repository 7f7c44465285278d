"""Input files read whole as UTF-8 text: missions, path CSVs, network logs.

Only a regular file is read (a FIFO would block, a device such as /dev/zero never ends), and only
up to a size cap per kind of file, so that a wrong file name gives an error instead of a hang or
a MemoryError. A byte that is not UTF-8 is reported with its line.
"""

from __future__ import annotations

import os
import stat

from analysis.errors import FleetcertError, MissionError

__all__ = ["MISSION_MAX_BYTES", "DATA_MAX_BYTES", "read_text"]

#: largest mission or planning goal file (TOML) read
MISSION_MAX_BYTES = 16 * 2**20
#: largest data file a mission names (path CSV, network log) read
DATA_MAX_BYTES = 64 * 2**20

_KINDS = (
    (stat.S_ISDIR, "a folder"),
    (stat.S_ISFIFO, "a FIFO"),
    (stat.S_ISCHR, "a device"),
    (stat.S_ISBLK, "a device"),
    (stat.S_ISSOCK, "a socket"),
)


def read_text(
    file: str | os.PathLike[str],
    what: str,
    max_bytes: int,
    error: type[FleetcertError] = MissionError,
) -> str:
    """The text of ``file`` (a ``what``, e.g. "mission file"), or ``error`` naming the file: it
    cannot be read, is not a regular file, is larger than ``max_bytes`` or is not UTF-8 (with
    the line of the first bad byte)."""
    name = os.fspath(file)
    try:
        fd = os.open(name, os.O_RDONLY | os.O_NONBLOCK)  # a FIFO opens without a writer
    except OSError as exc:
        raise error(f"{name}: cannot read the {what} ({exc.strerror or exc})") from None
    mode = os.fstat(fd).st_mode
    if not stat.S_ISREG(mode):
        os.close(fd)
        kind = next((k for test, k in _KINDS if test(mode)), "a special file")
        raise error(f"{name}: is {kind}, not a regular file; give the {what} itself")
    with os.fdopen(fd, "rb") as fh:
        try:
            raw = fh.read(max_bytes + 1)
        except OSError as exc:
            raise error(f"{name}: cannot read the {what} ({exc.strerror or exc})") from None
    if len(raw) > max_bytes:
        raise error(
            f"{name}: larger than {max_bytes / 2**20:g} MiB, the largest {what} read; is it the "
            "right file?"
        )
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        raise error(
            f"{name}:{line}: byte {exc.start} (0x{raw[exc.start]:02x}) is not UTF-8; save the "
            f"{what} as UTF-8 text"
        ) from None

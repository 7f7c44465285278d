"""Verified results kept on disk, by the sha256 of everything they depend on.

A sharp-route constant (a branch and bound, a flown-schedule gain) is a pure function of its
arguments and of the code that computes it. ``cached`` stores its value under
``${XDG_CACHE_HOME:-~/.cache}/fleetcert/verified/<sha256>.json``, the key hashing the kind, the
arguments (arrays by their bytes, shape and dtype) and the source of the computing module, so
an edited module never reads an old value. A missing, unreadable or malformed entry is computed
again; a cache that cannot be written is skipped. Values are JSON numbers (nan and inf as
strings) or lists of them.
"""

from __future__ import annotations

import hashlib
import inspect
import json
import math
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from analysis.resources import user_cache_dir

#: set to "0" to compute every verified result afresh (and store nothing)
ENV_SWITCH = "FLEETCERT_VERIFIED_CACHE"


def cache_dir() -> Path:
    return user_cache_dir() / "verified"


def _feed(h: Any, x: Any) -> None:
    if isinstance(x, np.ndarray):
        h.update(f"array{x.shape}{x.dtype.str}".encode())
        h.update(np.ascontiguousarray(x).tobytes())
    elif isinstance(x, (tuple, list)):
        h.update(f"seq{len(x)}".encode())
        for y in x:
            _feed(h, y)
    elif isinstance(x, float):
        h.update(b"f" + float(x).hex().encode())
    elif isinstance(x, (int, str, bool)) or x is None:
        h.update(f"{type(x).__name__}:{x!r}".encode())
    else:
        raise TypeError(f"cannot key a verified result by a {type(x).__name__}")


def key(kind: str, function: Callable[..., Any], arguments: tuple[Any, ...]) -> str:
    """sha256 of the kind, the arguments and the source file of ``function``."""
    h = hashlib.sha256(kind.encode())
    source = inspect.getsourcefile(function)
    h.update(Path(source).read_bytes() if source else b"")
    _feed(h, arguments)
    return h.hexdigest()


def _encode(v: Any) -> Any:
    if isinstance(v, (list, tuple)):
        return [_encode(x) for x in v]
    v = float(v)
    return v if math.isfinite(v) else repr(v)


def _decode(v: Any) -> Any:
    if isinstance(v, list):
        return [_decode(x) for x in v]
    if isinstance(v, str) and v in ("nan", "inf", "-inf"):
        return float(v)
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        return float(v)
    raise ValueError(f"not a cached number: {v!r}")


def cached(
    kind: str,
    function: Callable[..., Any],
    *arguments: Any,
    keep: Callable[[Any], bool] = lambda value: True,
) -> Any:
    """``function(*arguments)``, read from the cache when it holds this very computation; a
    value for which ``keep`` is false (e.g. a budget ran out) is returned but not stored."""
    if os.environ.get(ENV_SWITCH) == "0":
        return function(*arguments)
    digest = key(kind, function, arguments)
    path = cache_dir() / f"{digest}.json"
    try:
        entry = json.loads(path.read_text())
        if entry.get("kind") == kind and entry.get("key") == digest:
            return _decode(entry["value"])
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        pass  # absent or damaged: compute it again
    value = function(*arguments)
    if keep(value):
        _store(path, {"kind": kind, "key": digest, "value": _encode(value)})
    return value


def _store(path: Path, entry: dict[str, Any]) -> None:
    """Write ``entry`` atomically; a read-only or full cache is skipped, leaving nothing."""
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
        with os.fdopen(fd, "w") as f:
            json.dump(entry, f)
        os.replace(tmp, path)
    except OSError:
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)

"""Where the files that ship with fleetcert are: the plant model sources and the examples.

A wheel (`pip install .`) carries `models/` and `examples/` of the repository as
`analysis/_data/models` and `analysis/_data/examples` (copied at build time by `setup.py`). In a
source checkout (editable install, or running from the tree) they are the repository's own
folders. `shipped_models_dir` and `examples_dir` return whichever exists, the installed copy first.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Mapping
from pathlib import Path

from analysis.errors import FleetcertError

__all__ = [
    "CHECKOUT_ROOT",
    "DATA_DIR",
    "copy_examples",
    "examples_dir",
    "list_examples",
    "shipped_models_dir",
]

# analysis/_data in an installed package (absent in a source checkout)
DATA_DIR = Path(__file__).resolve().parent / "_data"
# the repository root when the package is imported from a source checkout
CHECKOUT_ROOT = Path(__file__).resolve().parents[1]


def _first_dir(name: str) -> Path | None:
    for candidate in (DATA_DIR / name, CHECKOUT_ROOT / name):
        if candidate.is_dir():
            return candidate
    return None


def shipped_models_dir() -> Path | None:
    """The `models/` that came with the package (installed copy, else the checkout's), or None."""
    return _first_dir("models")


def examples_dir() -> Path:
    """The bundled example missions and planning goals; FleetcertError when there are none."""
    found = _first_dir("examples")
    if found is None:
        raise FleetcertError(
            f"no examples: neither {DATA_DIR / 'examples'} (installed package) nor "
            f"{CHECKOUT_ROOT / 'examples'} (source checkout) exists; reinstall fleetcert"
        )
    return found


def list_examples() -> list[Path]:
    """Every file of `examples_dir()` (missions, planning goals and their data), sorted."""
    return sorted(p for p in examples_dir().iterdir() if p.is_file())


def copy_examples(target: Path | str, overwrite: bool = False) -> list[Path]:
    """Copy every example into `target` (created if needed) and return the copies.

    A mission refers to its data files (e.g. a road CSV) relative to itself, so all files are
    copied together. An existing file is kept unless `overwrite`: FleetcertError names it.
    """
    target = Path(target)
    sources = list_examples()
    clashes = [target / p.name for p in sources if (target / p.name).exists()]
    if clashes and not overwrite:
        names = ", ".join(str(p) for p in clashes)
        raise FleetcertError(f"would overwrite {names}; pass --force to replace them")
    target.mkdir(parents=True, exist_ok=True)
    return [Path(shutil.copy2(p, target / p.name)) for p in sources]


def user_cache_dir(environ: Mapping[str, str] | None = None) -> Path:
    """`${XDG_CACHE_HOME:-~/.cache}/fleetcert`: built FMUs and verified results."""
    env = os.environ if environ is None else environ
    cache = Path(env["XDG_CACHE_HOME"]) if env.get("XDG_CACHE_HOME") else Path.home() / ".cache"
    return cache / "fleetcert"

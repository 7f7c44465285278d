"""Plant FMUs built from the C models in `models/` (FMI 2.0 and 3.0, ME and CS).

`analysis.fmu.build` turns a model into an FMU through fmpy's build support;
`analysis.fmu.inventory` describes the FMUs found in `fmus/` (through the safety checks of
`analysis.fmu.archive` and `analysis.fmu.description`). Where models/ and fmus/ are:
`find_models_dir`, `default_fmu_dir`.

Any FMU, ours or a vendor's, runs in the isolated runner: `analysis.fmu.host` (the caller's
side: `FMURunner`, `FMUInstances`), `analysis.fmu.worker` (the worker process),
`analysis.fmu.protocol` (what they say to each other), `analysis.fmu.variables` (every FMI
type and array, and how values travel), `analysis.fmu.tick` (the Co-Simulation tick as native
code), `analysis.fmu.model_exchange` (CVode and the event modes) and `analysis.fmu.runner`
(whole runs). `analysis.fmu.check` and `analysis.fmu.identify` are the commands on top.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__all__ = [
    "MODEL_NAMES",
    "build_all",
    "build_fmu",
    "default_fmu_dir",
    "ensure_fmu",
    "find_models_dir",
    "fmu_path",
]

if TYPE_CHECKING:
    from analysis.fmu.build import (
        MODEL_NAMES,
        build_all,
        build_fmu,
        default_fmu_dir,
        ensure_fmu,
        find_models_dir,
        fmu_path,
    )


def __getattr__(name: str) -> Any:
    # imported on first use (PEP 562): the isolated runner's workers import this package and
    # need none of the build machinery
    if name in __all__:
        return getattr(importlib.import_module("analysis.fmu.build"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

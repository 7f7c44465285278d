"""The traceability page: tool, commit, platform, library versions, input hashes, report ID."""

from __future__ import annotations

import hashlib
import importlib.metadata as metadata
import platform
import sys
from pathlib import Path
from typing import Any

import analysis
from analysis.certify.coordination_certificate import PE_TOL
from analysis.fmu.build import sha256_file
from analysis.missions import Mission
from analysis.provenance import git_commit

#: distributions whose versions the page lists (import name -> distribution name)
LIBRARIES = (
    ("numpy", "numpy"),
    ("scipy", "scipy"),
    ("control", "control"),
    ("cvxpy", "cvxpy"),
    ("SCS (SDP solver)", "scs"),
    ("fmpy", "FMPy"),
    ("matplotlib", "matplotlib"),
    ("typst", "typst"),
    ("python-flint (arb balls, sharp route)", "python-flint"),
)


def version(dist: str) -> str:
    """The installed version of a distribution, or "not installed"."""
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "not installed"


def mission_fmus(mission: Mission) -> list[Path]:
    """The FMU files the mission's vehicles name (relative to the mission file)."""
    out = []
    for v in mission.vehicles:
        if v.model != "builtin":
            p = Path(v.model)
            out.append(p if p.is_absolute() else mission.file.parent / p)
    return sorted(set(out))


def traceability(
    req: Any, mission: Mission, flown: list[tuple[str, str]] | None = None
) -> dict[str, Any]:
    """Rows, file hashes, report ID and regenerate command of one report request; ``flown``
    lists the flights the report flew itself (label, sha256 of their histories)."""
    files: list[tuple[str, str]] = [(f"mission {req.mission.name}", sha256_file(req.mission))]
    for f in mission_fmus(mission):
        files.append((f"FMU {f.name}", sha256_file(f) if f.is_file() else "missing"))
    if not mission_fmus(mission):
        files.append(("FMU", "none: built-in UAV model (kinematics (3.10) + linear autopilot)"))
    if req.results is not None:
        files.append((f"results {req.results.name}", sha256_file(req.results)))
    files += flown or []
    tool = analysis.__version__
    commit = git_commit()
    ident = hashlib.sha256(
        "\n".join([tool, commit.split()[0], *(h for _, h in files)]).encode()
    ).hexdigest()
    seeds = []
    if mission.network is not None and mission.network.schedule.kind == "random":
        seeds.append(f"network schedule seed {mission.network.schedule.seed}")
    rows = [
        ["tool", f"fleetcert {tool}"],
        ["git commit", commit],
        ["report date", req.date.isoformat()],
        ["platform", f"{platform.system()} {platform.release()} {platform.machine()}"],
        ["python", platform.python_version() + f" ({sys.implementation.name})"],
        *[[name, version(dist)] for name, dist in LIBRARIES],
        [
            "solver",
            "SCS through cvxpy (flown-schedule SDP cross-check); exact certificate "
            "by Lyapunov equation, verified in numpy",
        ],  # fmt: skip
        ["seeds", "; ".join(seeds) or "none (the certificate draws no random numbers)"],
        [
            "tolerances",
            f"PE level mu <= {PE_TOL:g} counts as 0 (2.14); SCS eps_abs = eps_rel = 1e-6",
        ],  # fmt: skip
        ["report ID", ident[:16] + " (sha256 of tool version, commit and input hashes)"],
    ]
    return {
        "tool_version": tool,
        "report_id": ident[:16],
        "rows": rows,
        "files": [list(f) for f in files],
        "command": req.command,
    }

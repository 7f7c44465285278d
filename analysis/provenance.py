"""What produced an output: the fleetcert version and, from a checkout, the git commit.

``fleetcert --version`` prints it; every ``--json`` object, results file and report carries it.
"""

from __future__ import annotations

import subprocess
from functools import lru_cache
from pathlib import Path

import analysis


@lru_cache(maxsize=4)
def git_commit(where: Path | None = None) -> str:
    """The commit of the checkout holding the tool (with a note if modified), or "not a
    checkout"."""
    where = where or Path(analysis.__file__).resolve().parent

    def git(*args: str) -> str:
        return subprocess.run(
            ["git", "-C", str(where), *args], capture_output=True, text=True, timeout=10,
            check=True,
        ).stdout.strip()  # fmt: skip

    try:
        commit = git("rev-parse", "HEAD")
        dirty = git("status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.SubprocessError):
        return "not a checkout"
    return commit + (" (working tree modified)" if dirty else "")


def tool() -> dict[str, str]:
    """{"version": ..., "commit": ...} of the running fleetcert."""
    return {"version": analysis.__version__, "commit": git_commit()}


def version_line() -> str:
    """``fleetcert 0.1.0 (commit 1a2b3c4d5e6f)``, or without the commit outside a checkout."""
    commit = git_commit()
    if commit == "not a checkout":
        return f"fleetcert {analysis.__version__}"
    return f"fleetcert {analysis.__version__} (commit {commit[:12]}{commit[40:]})"

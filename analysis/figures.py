"""The mission figures of ``fleetcert paths --plot`` and ``fleetcert plan --plot`` as PNG files.

The figures themselves are drawn by :mod:`analysis.report.mission_figures` (one function per
figure, returning a matplotlib Figure); this module writes them.
"""

from __future__ import annotations

from pathlib import Path as FilePath

from analysis.missions import Mission
from analysis.report.mission_figures import FIGURES, plot_framed_paths

__all__ = ["plot_framed_paths", "write_mission_figures"]


def write_mission_figures(mission: Mission, outdir: str | FilePath) -> list[FilePath]:
    """Write the path and timing figures of a built mission to ``outdir``; return the files."""
    out = FilePath(outdir)
    out.mkdir(parents=True, exist_ok=True)
    files: list[FilePath] = []
    for name, draw in FIGURES.items():
        fig = draw(mission)
        if fig is None:
            continue
        f = out / f"{name}.png"
        fig.savefig(f, dpi=110)
        files.append(f)
    return files

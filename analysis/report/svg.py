"""Matplotlib figures as reproducible SVG: fixed hash salt, no date, text as paths."""

from __future__ import annotations

import io

import matplotlib
from matplotlib.figure import Figure

#: the salt of the ids matplotlib writes into an SVG (random per process otherwise)
HASH_SALT = "fleetcert-report"


def figure_svg(fig: Figure) -> str:
    """``fig`` as SVG text, byte-identical for identical figures (no date, fixed ids)."""
    buf = io.StringIO()
    with matplotlib.rc_context({"svg.hashsalt": HASH_SALT, "svg.fonttype": "path"}):
        fig.savefig(buf, format="svg", metadata={"Date": None, "Creator": None})
    return buf.getvalue()

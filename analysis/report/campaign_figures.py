"""Campaign figures: the normalized convergence times of a coordination law with their fitted
GEV density, in the style of Figs. 6.3 and 6.4 (Sec. 6.2)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from scipy.stats import genextreme


def normalized_time_histogram(
    law: str,
    normalized: np.ndarray,
    fit: Mapping[str, Any] | None,
    thesis: Mapping[str, float] | None = None,
) -> Figure:
    """Histogram (density) of the times for ||zeta|| to enter its 0.1 band under ``law``,
    normalized by the basic law's, with the GEV density of ``fit`` (``gev_fit``) and, if given,
    the thesis's fit of Table 6.1."""
    fig = Figure(figsize=(6.0, 3.6), layout="constrained")
    ax = fig.add_subplot()
    ax.hist(normalized, bins=min(40, max(8, normalized.size // 8)), density=True,
            color="0.75", edgecolor="0.4", label=f"{normalized.size} configurations")  # fmt: skip
    hi = max(1.2, float(np.max(normalized)) * 1.05)
    x = np.linspace(0.0, hi, 400)
    for f, style, who in ((fit, "-", "fit"), (thesis, "--", "thesis (Table 6.1)")):
        if f and all(k in f for k in ("location", "scale", "shape")):
            pdf = genextreme.pdf(x, -f["shape"], loc=f["location"], scale=f["scale"])
            ax.plot(x, pdf, style, color="C0" if who == "fit" else "C3",
                    label=f"GEV {who}: mu {f['location']:.3f}, sigma {f['scale']:.3f}, "
                          f"xi {f['shape']:.3f}")  # fmt: skip
    ax.axvline(1.0, color="0.3", lw=0.8, ls=":")
    ax.set_xlim(0.0, hi)
    ax.set_xlabel("convergence time / basic law's (1)")
    ax.set_ylabel("density (1)")
    ax.set_title(f"{law}: time for ||zeta|| to enter its 0.1 band, normalized")
    ax.legend(fontsize=7)
    return fig

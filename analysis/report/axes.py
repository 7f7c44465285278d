"""Log axes for the report's figures: plain-text decade labels (10⁻³), no minor ticks.

Matplotlib's default log axis labels every decade through mathtext and draws nine minor ticks
per decade; both dominate the time to write a figure as SVG. These ticks say the same thing
with a fraction of the text: decades when the axis spans two or more, else 1-2-5 steps.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from matplotlib.ticker import Formatter, Locator, MaxNLocator, NullLocator

_SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")
#: at most this many decade labels on one axis (every k-th decade beyond)
_MAX_DECADES = 8


class LogTicks(Locator):
    """Decades (every k-th when there are many), 1, 2, 5 per decade on a short axis, plain
    steps on a shorter one."""

    def __call__(self) -> Any:
        assert self.axis is not None
        return self.tick_values(*self.axis.get_view_interval())

    def tick_values(self, vmin: float, vmax: float) -> Any:
        lo, hi = sorted((vmin, vmax))
        if not (hi > 0 and math.isfinite(hi)):
            return np.array([])
        lo = lo if lo > 0 else hi / 10.0
        e0, e1 = math.floor(math.log10(lo)), math.ceil(math.log10(hi))
        if math.log10(hi / lo) >= 2.0:
            inside = math.floor(math.log10(hi)) - math.ceil(math.log10(lo)) + 1
            stride = max(1, math.ceil(inside / _MAX_DECADES))
            ticks = 10.0 ** np.arange(e0 - e0 % stride, e1 + 1, stride, dtype=float)
        else:
            ticks = np.outer(10.0 ** np.arange(e0, e1 + 1, dtype=float), (1, 2, 5)).ravel()
        ticks = ticks[(ticks >= lo * (1 - 1e-9)) & (ticks <= hi * (1 + 1e-9))]
        if ticks.size >= 2:
            return ticks
        plain = np.asarray(MaxNLocator(4).tick_values(lo, hi))  # less than a 1-2-5 step
        return plain[(plain >= lo) & (plain <= hi)]


def _decade(x: float) -> bool:
    return x > 0 and abs(x / 10.0 ** round(math.log10(x)) - 1.0) < 1e-9


class LogLabels(Formatter):
    """10ⁿ when every tick is a decade, the number itself (%g) otherwise."""

    decades = True

    def set_locs(self, locs: Any) -> None:
        super().set_locs(locs)
        self.decades = all(_decade(float(x)) for x in locs)

    def __call__(self, x: float, pos: int | None = None) -> str:
        if not x > 0:
            return ""
        if self.decades and _decade(x):
            e = round(math.log10(x))
            return "1" if e == 0 else "10" + str(e).translate(_SUPERSCRIPT)
        return f"{x:g}"


def log_scale(ax: Any, which: str = "x") -> None:
    """Put ``ax``'s ``which`` ("x", "y" or "xy") axes on a log scale with :class:`LogTicks`."""
    for name in which:
        axis = ax.xaxis if name == "x" else ax.yaxis
        (ax.set_xscale if name == "x" else ax.set_yscale)("log")
        axis.set_major_locator(LogTicks())
        axis.set_major_formatter(LogLabels())
        axis.set_minor_locator(NullLocator())

"""Log axes of the report's figures: decade labels as plain text, 1-2-5 steps on short axes."""

from __future__ import annotations

import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from analysis.report.axes import log_scale


def _labels(lo: float, hi: float) -> list[str]:
    fig = Figure()
    ax = fig.subplots()
    ax.plot([lo, hi], [lo, hi])
    log_scale(ax, "xy")
    FigureCanvasAgg(fig).draw()
    assert not ax.yaxis.get_minorticklocs().size  # no minor ticks
    return [t.get_text() for t in ax.get_yticklabels()]


@pytest.mark.parametrize(
    "lo, hi, labels",
    [
        (1e-3, 1e3, ["10⁻³", "10⁻²", "10⁻¹", "1", "10¹", "10²", "10³"]),
        (1e-8, 1e8, ["10⁻⁶", "10⁻³", "1", "10³", "10⁶"]),  # every third decade
        (1e-3, 0.02, ["0.001", "0.002", "0.005", "0.01", "0.02"]),  # short: 1-2-5, one style
        (0.3, 0.8, ["0.3", "0.45", "0.6", "0.75"]),  # shorter: plain steps
    ],
)
def test_log_axis_labels(lo: float, hi: float, labels: list[str]) -> None:
    assert _labels(lo, hi) == labels
    assert not any("$" in s for s in labels)  # no mathtext

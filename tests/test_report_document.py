"""The report's assembly: mission-only sections drawn aside, the certificate's rows and notes."""

from __future__ import annotations

import datetime as dt
import os
from pathlib import Path
from typing import Any

import pytest

from analysis.certify.conditions import check
from analysis.report import document
from analysis.report.certificate_view import REF_WIDTH, row, short_reference
from analysis.report.document import (
    Aside,
    ReportError,
    ReportRequest,
    Section,
    SectionBuilder,
    build_report,
    figure_svgs,
)
from analysis.report.svg import figure_svg

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_aside_returns_the_value_computed_in_another_process() -> None:
    aside = Aside(os.getpid)
    pid = aside.result()
    assert isinstance(pid, int)
    if aside._process is not None:  # forked: the value comes from the child
        assert pid != os.getpid()


def test_aside_raises_the_exception_of_its_function() -> None:
    def fail() -> None:
        raise ReportError("figure 3 cannot be drawn")

    with pytest.raises(ReportError, match="figure 3 cannot be drawn"):
        Aside(fail).result()


def test_aside_closed_without_result_stops_its_process() -> None:
    aside = Aside(lambda: 1)
    aside.close()
    assert aside._process is None or not aside._process.is_alive()


def test_each_mission_only_section_is_drawn_in_a_process_of_its_own(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Sections keep their order; where the drawing is forked, every mission-only builder runs
    in its own process and the others in the calling one."""
    data: dict[str, Any] = {}

    def compile_pdf(d: dict[str, Any], svgs: dict[str, str], date: dt.date) -> bytes:
        data.update(d)
        return b"%PDF"

    monkeypatch.setattr(document, "compile_pdf", compile_pdf)

    def pid(subject: Any, add: Any) -> list[Section]:
        return [Section(str(os.getpid()))]

    builders = [SectionBuilder(pid, mission_only=True), SectionBuilder(pid),
                SectionBuilder(pid, mission_only=True)]  # fmt: skip
    req = ReportRequest(EXAMPLES / "single_uav.toml", tmp_path / "x.pdf", dt.date(2026, 1, 2))
    assert build_report(req, builders) == b"%PDF"
    pids = [s["title"] for s in data["sections"]]
    assert len(pids) == 3 and pids[1] == str(os.getpid())
    probe = Aside(os.getpid)
    if probe.result() != os.getpid():  # this platform forks the drawing
        assert len(set(pids)) == 3


def test_figures_written_aside_are_the_figures_written_here() -> None:
    """The half of a section's figures written in another process has the same bytes, and
    the files keep their order."""
    from matplotlib.figure import Figure

    def figure(k: int) -> Figure:
        fig = Figure(figsize=(3, 2), layout="constrained")
        fig.subplots().plot([0, 1, 2], [0, k, 1], label=f"curve {k}")
        fig.legend()
        return fig

    files = [f"fig/00-{k:02d}.svg" for k in range(3)]
    svgs = figure_svgs({f: figure(k) for k, f in enumerate(files)})
    assert list(svgs) == files
    assert [svgs[f] for f in files] == [figure_svg(figure(k)) for k in range(3)]


def test_long_reference_moves_to_the_note() -> None:
    eq = "(beyond 2.3; excludes 4 curvature jump(s) at junctions, up to 0.00333 1/m)"
    assert short_reference(eq) == (
        "(beyond 2.3)",
        "excludes 4 curvature jump(s) at junctions, up to 0.00333 1/m",
    )
    assert short_reference("(3.4), (4.16)") == ("(3.4), (4.16)", "")
    long = "x" * (REF_WIDTH + 1)
    assert short_reference(long) == ("see note", long)


def test_row_remark_joins_the_moved_reference_and_the_note_of_a_row_not_met() -> None:
    eq = "(beyond 2.3; excludes 1 curvature jump(s) at junctions, up to 0.01 1/m)"
    ok = row(check("roll_rate[uav1]", "roll rate", eq, 0.1, "<=", 0.5, "worst at ell = 3"))
    assert ok["equation"] == "(beyond 2.3)"
    assert ok["remark"] == "excludes 1 curvature jump(s) at junctions, up to 0.01 1/m"
    bad = row(check("roll_rate[uav1]", "roll rate", eq, 0.9, "<=", 0.5, "worst at ell = 3"))
    assert bad["status"] == "FAIL" and bad["remark"].endswith("; worst at ell = 3")

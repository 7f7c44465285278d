"""The autopilot section of the report: margins of the built-in channels against the classical
requirement of the mission's [autopilot] table (gain_margin_min_db, phase_margin_min)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from analysis.errors import MissionError
from analysis.missions import load_mission
from analysis.report import autopilot as ap
from analysis.report.sections import autopilot as autopilot_section

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "simultaneous_arrival.toml"


def _mission(tmp_path: Path, *lines: str) -> Path:
    text = EXAMPLE.read_text()
    assert "\n[autopilot]\n" in text
    path = tmp_path / "m.toml"
    path.write_text(text.replace("\n[autopilot]\n", "\n[autopilot]\n" + "\n".join(lines) + "\n"))
    return path


@pytest.fixture(scope="module")
def margins() -> list[ap.ChannelMargins]:
    return ap.builtin_margins()


def test_default_requirement_is_6_db_45_deg() -> None:
    req = ap.Requirement.of(load_mission(EXAMPLE).autopilot)
    assert req == ap.Requirement(6.0, pytest.approx(45.0))


def test_requirement_from_the_mission_file(tmp_path: Path) -> None:
    m = load_mission(_mission(tmp_path, "gain_margin_min_db = 8.0", 'phase_margin_min = "60 deg"'))
    assert m.autopilot.gain_margin_min_db == 8.0
    assert m.autopilot.phase_margin_min == pytest.approx(math.radians(60.0))
    assert ap.Requirement.of(m.autopilot) == ap.Requirement(8.0, pytest.approx(60.0))


@pytest.mark.parametrize(
    "line, field, expected",
    [
        ("gain_margin_min_db = -1.0", "autopilot.gain_margin_min_db", "> 0"),
        ("gain_margin_min_db = 0.0", "autopilot.gain_margin_min_db", "> 0"),
        ('phase_margin_min = "200 deg"', "autopilot.phase_margin_min", "< 3.14159"),
        ('phase_margin_min = "3 m"', "autopilot.phase_margin_min", "expected angle"),
    ],
)
def test_bad_requirement_is_a_clear_error(
    tmp_path: Path, line: str, field: str, expected: str
) -> None:
    path = _mission(tmp_path, line)
    with pytest.raises(MissionError) as err:
        load_mission(path)
    message = str(err.value)
    assert str(path) in message and field in message and expected in message


def test_check_follows_the_requirement(margins: list[ap.ChannelMargins]) -> None:
    # the loops wn^2 / (s (s + 2 zeta wn)) never reach -180 deg: GM is infinite, PM decides
    assert all(math.isinf(m.gain_margin_db) for m in margins)
    smallest = min(m.phase_margin_deg for m in margins)
    loose, strict = ap.Requirement(6.0, smallest - 1.0), ap.Requirement(6.0, smallest + 1.0)
    assert all(m.meets(loose) for m in margins)
    assert not all(m.meets(strict) for m in margins)
    table = ap.margins_table(margins, strict)
    assert table["header"][-1] == f"6 dB / {smallest + 1.0:g} deg"
    assert "FAIL" in [row[-1] for row in table["rows"]]
    assert ap.summary(margins, loose).startswith("Every channel meets")
    assert "do not meet" in ap.summary(margins, strict)


def test_report_section_uses_the_mission_requirement(tmp_path: Path) -> None:
    mission = load_mission(_mission(tmp_path, 'phase_margin_min = "89 deg"'))
    (section,) = autopilot_section(mission, lambda fig, name: f"{name}.svg")
    assert "GM >= 6 dB and PM >= 89 deg" in section.text and "do not meet" in section.text
    assert section.table is not None and section.table["header"][-1] == "6 dB / 89 deg"
    assert all(row[-1] == "FAIL" for row in section.table["rows"])

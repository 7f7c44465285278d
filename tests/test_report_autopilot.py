"""The autopilot sections of the report: margins of the built-in channels and of the models
identified from a vendor FMU against the classical requirement of the mission's [autopilot]
table (gain_margin_min_db, phase_margin_min)."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest

from analysis.errors import MissionError
from analysis.fmu.build import ensure_fmu
from analysis.fmu.identify import unity_feedback_loop
from analysis.missions import load_mission
from analysis.report import autopilot as ap
from analysis.report.sections import autopilot as autopilot_section
from analysis.report.sections import identified_autopilots

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "simultaneous_arrival.toml"
VENDOR = EXAMPLE.with_name("vendor_autopilot.toml")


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
    (table,) = section.tables
    assert table["header"][-1] == "6 dB / 89 deg"
    assert all(row[-1] == "FAIL" for row in table["rows"])


def test_a_gain_reduction_margin_is_checked_by_its_size() -> None:
    # L = G / (1 - G) of G = K wn^2 (T_z s + 1) / (s^2 + 2 zeta wn s + wn^2) has open-loop
    # poles in the right half-plane when K wn^2 T_z > 2 zeta wn; the closed loop of k L has the
    # s coefficient 2 zeta wn - (1 - k) K wn^2 T_z, so it loses stability below
    # k = 1 - 2 zeta / (K wn T_z): a downward gain margin
    gain, wn, zeta, lead = 0.94, 14.4, 0.28, 0.23
    m = ap.loop_margins("r", unity_feedback_loop(gain, wn, zeta, lead), {}, "r")
    expected = 20 * math.log10(1 - 2 * zeta / (gain * wn * lead))
    assert m.open_loop_unstable and m.gain_margin_db == pytest.approx(expected, rel=1e-6)
    assert m.meets(ap.Requirement(abs(expected) - 0.1, 0.0))
    assert not m.meets(ap.Requirement(abs(expected) + 0.1, 0.0))


def test_vendor_fmu_that_cannot_be_identified_is_stated(tmp_path: Path) -> None:
    fmu = ensure_fmu("Aerosonde", "2.0")
    text = VENDOR.read_text().replace('"../fmus/Aerosonde_fmi2.fmu"', f'"{fmu}"')
    text = re.sub(r'(?m)^q = "q_dps".*\n', "", text)  # no body pitch rate mapped
    path = tmp_path / "vendor.toml"
    path.write_text(text)
    (section,) = identified_autopilots(load_mission(path), lambda fig, name: f"{name}.svg")
    assert section.title == "Identified autopilot: Aerosonde_fmi2.fmu"
    assert "uav1, uav2, uav3" in section.text and "could not be identified" in section.text
    assert "output 'q'" in section.text and "[vehicles.mapping]" in section.text
    assert str(fmu.parent) not in section.text and section.figures == []

"""`fleetcert report`: the PDF design-margin report (issue 10)."""

from __future__ import annotations

import json
import math
import re
import shutil
from pathlib import Path

import pytest

pypdf = pytest.importorskip("pypdf")
pytest.importorskip("typst")

from analysis.cli import main  # noqa: E402
from analysis.engines.cosim import convention_mapping  # noqa: E402
from analysis.fmu.build import ensure_fmu  # noqa: E402
from analysis.fmu.identify import identify  # noqa: E402
from analysis.missions import load_mission  # noqa: E402
from analysis.report.autopilot import CHANNELS  # noqa: E402
from analysis.report.document import default_output  # noqa: E402
from analysis.report.formatting import RELATION_SYMBOLS, format_number  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
#: mission files (not planning goals plan_*.toml, not other TOML such as FMU mappings)
BUNDLED = sorted(
    p
    for p in EXAMPLES.glob("*.toml")
    if not p.name.startswith("plan_") and re.search(r"(?m)^\[mission\]", p.read_text())
)
DATE = "2026-01-02"


def _report(mission: Path, out: Path, *extra: str) -> Path:
    assert main(["report", str(mission), "-o", str(out), "--date", DATE, *extra]) == 0
    return out


def _text(pdf: Path) -> str:
    return "\n".join(page.extract_text() for page in pypdf.PdfReader(pdf).pages)


def _certify_json(mission: Path, capsys: pytest.CaptureFixture[str]) -> dict:
    capsys.readouterr()
    main(["certify", str(mission), "--json"])
    return json.loads(capsys.readouterr().out)


def _row_pattern(c: dict) -> str:
    cells = [
        format_number(c["value"]),
        RELATION_SYMBOLS[c["relation"]],
        format_number(c["threshold"]),
        format_number(c["margin"]),
        c["status"],
    ]
    return re.escape(c["id"]) + ".{0,300}?" + "".join(map(re.escape, cells))


def _squeeze(text: str) -> str:
    """Text without whitespace (table cells wrap long ids and formulas anywhere)."""
    return re.sub(r"[\s\u200b]+", "", text)


@pytest.fixture(scope="module", autouse=True)
def vendor_fmu() -> Path:
    """The bundled vendor missions fly ../fmus/Aerosonde_fmi2.fmu: built first, as the README's
    `fleetcert fmus build Aerosonde` does (no other test file is relied on to have built it)."""
    return ensure_fmu("Aerosonde", "2.0", fmu_dir=ROOT / "fmus")


@pytest.fixture(scope="module")
def report_of(tmp_path_factory: pytest.TempPathFactory):
    """``report_of(name)``: the report of a bundled mission, built once per module (each test
    builds only what it reads, within its own timeout)."""
    out = tmp_path_factory.mktemp("reports")
    built: dict[str, Path] = {}

    def get(name: str, *flags: str) -> Path:
        key = " ".join((name, *flags))
        if key not in built:
            file = out / f"{name}{'-'.join(('', *flags)).replace('--', '')}.pdf"
            built[key] = _report(EXAMPLES / f"{name}.toml", file, *flags)
        return built[key]

    return get


@pytest.mark.parametrize("mission", [m.stem for m in BUNDLED])
def test_every_bundled_mission(report_of, mission: str) -> None:
    reader = pypdf.PdfReader(report_of(mission))
    assert len(reader.pages) >= 3
    front = reader.pages[0].extract_text()
    assert mission in front
    if mission.startswith("certified_"):  # certified by the sharp route, on paper
        assert "CERTIFIED" in front and "NOT CERTIFIED" not in front.split("thesis route")[0]
        assert "certified by the sharp route" in front
    else:  # the thesis's own examples fail
        assert "NOT CERTIFIED" in front.split("certificate verdict")[0]
    text = _text(report_of(mission))
    assert "Traceability" in text
    # flights by default: the nominal one, and the dispersions the mission declares
    assert "on paper" in front and "with measured bounds" in front and "nominal flight" in front
    assert "Simulation" in text and "arrival time" in text and "window" in text
    if re.search(r"(?m)^\[dispersions\]", (EXAMPLES / f"{mission}.toml").read_text()):
        assert "Dispersed flights" in text and "dispersed configurations" in front
        assert re.search(r"\d+ of 256 dispersed configurations", front)


@pytest.mark.parametrize("mission", ["simultaneous_arrival", "sequential_landing"])
def test_numbers_agree_with_certify_json(
    report_of, capsys: pytest.CaptureFixture[str], mission: str
) -> None:
    data = _certify_json(EXAMPLES / f"{mission}.toml", capsys)
    text = _squeeze(_text(report_of(mission, "--no-flight")))
    assert _squeeze(f"certificate verdict {data['verdict']}") in text
    for c in data["conditions"]:
        assert re.search(_row_pattern(c), text), (mission, c["id"])


def test_front_page(report_of, capsys: pytest.CaptureFixture[str]) -> None:
    data = _certify_json(EXAMPLES / "simultaneous_arrival.toml", capsys)
    pdf = report_of("simultaneous_arrival", "--no-flight")
    front = _squeeze(pypdf.PdfReader(pdf).pages[0].extract_text())
    hyp = [c for c in data["conditions"] if c["role"] == "hypothesis" and c["margin"] is not None]
    hyp = [c for c in hyp if c["margin"] != "inf"]
    smallest = min(hyp, key=lambda c: c["margin"])
    assert _squeeze(f"{format_number(smallest['margin'])} at {smallest['id']}") in front
    for c in data["conditions"]:
        if c["status"] != "PASS":
            assert c["id"] in front, c["id"]
    assert _squeeze("3 vehicles: uav1 (leader), uav2, uav3") in front


def test_deterministic_bytes(report_of) -> None:
    """A second run with the same inputs gives the same bytes (the -o path is the same: it is in
    the regenerate command), with its nominal flight and its 256 dispersed configurations;
    another date gives other bytes."""
    out = report_of("single_uav")
    a = out.read_bytes()
    out.unlink()
    b = _report(EXAMPLES / "single_uav.toml", out).read_bytes()
    assert a == b
    c = _report(EXAMPLES / "single_uav.toml", out, "--date", "2026-01-03").read_bytes()
    assert c != a  # the date is in the document
    out.write_bytes(a)  # the module's report again, for later readers


def test_identified_autopilot_of_the_vendor_mission(report_of) -> None:
    """The vendor FMU's section holds the fits and margins of identify() run here, number for
    number, and says that they are those of identified models."""
    vehicle = load_mission(EXAMPLES / "vendor_autopilot.toml").vehicles[0]
    models = identify(vehicle.model, convention_mapping(vehicle.mapping))
    text = _squeeze(_text(report_of("vendor_autopilot")))
    assert _squeeze("Identified autopilot: Aerosonde_fmi2.fmu") in text
    assert _squeeze("The vendor FMUs flown (Aerosonde_fmi2.fmu) follow") in text
    assert _squeeze("those of linear models identified from its simulated step responses") in text
    assert _squeeze("a step and a doublet") in text and _squeeze("q_cmd 0.05 rad/s") in text
    for m in models:
        params = [format_number(getattr(m, p)) + (" (bound)" if p in m.at_bound else "")
                  for p in ("gain", "wn", "zeta")]  # fmt: skip
        lead = "-" if m.structure == "second-order" else format_number(m.lead)
        fit = [CHANNELS[m.channel], m.structure, *params, lead, format_number(100 * m.nrmse),
               format_number(m.bandwidth)]  # fmt: skip
        assert _squeeze("".join(fit)) in text, fit
        gm = 20 * math.log10(m.gain_margin) if math.isfinite(m.gain_margin) else math.inf
        margins = [f"{CHANNELS[m.channel]} ({m.structure})", format_number(gm),
                   format_number(m.phase_margin), format_number(m.crossover)]  # fmt: skip
        assert _squeeze("".join(margins)) in text, margins


def test_unknown_verdict(tmp_path: Path) -> None:
    """single_uav flown from its path: Lemma 1 holds, but gamma_q, gamma_r, gamma_v are not
    given, so (3.8) and (3.3) are UNKNOWN and nothing fails."""
    text = (EXAMPLES / "single_uav.toml").read_text()
    text = text.replace('position = [-60.0, -80.0, -180.0]\nheading = "40 deg"\n', "")
    mission = tmp_path / "on_path.toml"
    mission.write_text(text)
    pdf = _report(mission, tmp_path / "u.pdf", "--no-flight")
    front = pypdf.PdfReader(pdf).pages[0].extract_text()
    assert "UNKNOWN" in front and "CERTIFIED" not in front
    assert "Failing conditions" not in front and "rate_tracking" in front


@pytest.mark.parametrize(
    "output, message",
    [
        ("missing-folder/r.pdf", "does not exist"),
        ("report.txt", "ending in .pdf"),
        (".", "ending in .pdf"),
    ],
)
def test_bad_output(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], output: str, message: str
) -> None:
    out = tmp_path / output
    code = main(["report", str(EXAMPLES / "single_uav.toml"), "-o", str(out)])
    assert code == 2 and message in capsys.readouterr().err
    assert list(tmp_path.glob("**/*.pdf*")) == []


def test_bad_results(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "results.h5"
    bad.write_text("not hdf5")
    for results, message in ((tmp_path / "none.h5", "no such file"), (bad, "results.h5")):
        code = main(["report", str(EXAMPLES / "single_uav.toml"), "--results", str(results),
                     "-o", str(tmp_path / "r.pdf")])  # fmt: skip
        assert code == 2 and message in capsys.readouterr().err
    assert not (tmp_path / "r.pdf").exists()


def test_default_output(tmp_path: Path) -> None:
    repo = tmp_path / "repo"
    (repo / "missions").mkdir(parents=True)
    (repo / "pyproject.toml").write_text("")
    shutil.copy(EXAMPLES / "single_uav.toml", repo / "missions")
    assert default_output(repo / "missions" / "single_uav.toml", "a b/c") == (
        repo / "reports" / "a_b_c.pdf"
    )
    alone = tmp_path / "alone"
    alone.mkdir()
    if not any((d / ".git").exists() or (d / "pyproject.toml").exists() for d in alone.parents):
        assert default_output(alone / "m.toml", "m", cwd=tmp_path) == tmp_path / "reports/m.pdf"


def test_with_results(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A short flight: the certificate uses its measured bounds, as certify --measured."""
    text = (EXAMPLES / "single_uav.toml").read_text().replace("t_final = 160.0", "t_final = 40.0")
    mission, results = tmp_path / "short.toml", tmp_path / "short.h5"
    mission.write_text(text)
    assert main(["simulate", str(mission), "--engine", "batch", "-o", str(results), "--quiet"]) == 0
    pdf = _report(mission, tmp_path / "r.pdf", "--results", str(results))
    capsys.readouterr()
    main(["certify", str(mission), "--measured", str(results), "--json"])
    data = json.loads(capsys.readouterr().out)
    text = _squeeze(_text(pdf))
    for c in data["conditions"]:
        assert re.search(_row_pattern(c), text), c["id"]
    assert _squeeze("6 Simulation") in text and "gamma_q" in text
    assert _squeeze(f"results {results.name}") in text  # its sha256 on the traceability page


def test_the_flown_certificate_is_that_of_certify_measured(
    report_of, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The default report's certificate is `certify --measured` of the nominal flight, which
    `fleetcert simulate` flies again to the same histories; the paper one is on the front."""
    mission = EXAMPLES / "certified_arrival.toml"
    flown = tmp_path / "nominal.npz"
    assert main(["simulate", str(mission), "-o", str(flown), "--quiet"]) == 0
    capsys.readouterr()
    main(["certify", str(mission), "--measured", str(flown), "--json"])
    data = json.loads(capsys.readouterr().out)
    text = _squeeze(_text(report_of("certified_arrival")))
    for c in data["conditions"]:
        assert re.search(_row_pattern(c), text), c["id"]
    front = _squeeze(pypdf.PdfReader(report_of("certified_arrival")).pages[0].extract_text())
    assert (
        _squeeze("on paper (the declared autopilot bounds): CERTIFIED by the sharp route") in front
    )
    assert _squeeze("256 of 256 dispersed configurations (--seed 0) stayed inside") in front
    # the configuration closest to a certified bound is flown again and drawn
    assert _squeeze("the closest to a certified bound") in text


def test_no_flight_is_the_certificate_on_paper(report_of) -> None:
    front = pypdf.PdfReader(report_of("certified_arrival", "--no-flight")).pages[0].extract_text()
    assert "certificate only (fleetcert report --no-flight)" in front
    assert "on paper" not in front and "dispersed" not in front


def test_deterministic_bytes_with_dispersions(report_of, tmp_path: Path) -> None:
    """The nominal flight, 256 dispersed configurations and the re-flown closest one: the same
    bytes again (the module's report and one written elsewhere differ only by the -o path of
    the regenerate command, so both are written to the same path here)."""
    out = report_of("certified_arrival")
    a = out.read_bytes()
    again = _report(EXAMPLES / "certified_arrival.toml", out).read_bytes()
    assert a == again
    text = _squeeze(_text(out))
    for name in ("uav1", "uav2", "uav3"):  # each vehicle's bounds against the admissible ones
        assert _squeeze(f"gamma_omega of {name} (3.8), (4.22)") in text
        assert _squeeze(f"gamma_v of {name} (4.23)") in text

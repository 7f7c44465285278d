"""`fleetcert certify --measured`: the tracking bounds of a flight enter (3.8)/(4.22)/(4.23)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from analysis.certify.measured import read_measured, with_measured
from analysis.cli import main
from analysis.engines.results import read_results
from analysis.errors import MissionError
from analysis.missions import load_mission

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("measured")
    text = (EXAMPLES / "simultaneous_arrival.toml").read_text()
    mission = tmp / "sa.toml"
    mission.write_text(text.replace("t_final = 95.0", "t_final = 40.0"))
    out = tmp / "sa.h5"
    assert main(["simulate", str(mission), "--engine", "fmu", "-o", str(out), "--quiet"]) == 0
    return mission, out


def test_measured_bounds_are_the_flights_worst_tracking_errors(flight):
    mission, out = flight
    m = load_mission(mission)
    b = read_measured(out, m)
    s = read_results(out).summary
    for g in ("gamma_q", "gamma_r", "gamma_v"):
        assert b.gamma[g] == s[g]
        assert b.gamma[g]["after_transient"] <= b.gamma[g]["all_t"]
    res = read_results(out)
    q_err = max(abs(res.vehicle[n]["q_cmd"] - res.vehicle[n]["q"]).max() for n in m.names)
    assert b.gamma["gamma_q"]["all_t"] == pytest.approx(q_err, rel=1e-12)
    lo, hi = b.speed_range["uav1"]
    assert lo == res.vehicle["uav1"]["v"].min() and hi == res.vehicle["uav1"]["v"].max()
    flown, notes = with_measured(m, b, "all_t")
    assert flown.autopilot.gamma_r == b.gamma["gamma_r"]["all_t"]
    assert any("over all t" in n and "verdict" in n for n in notes)


def test_certify_measured_uses_the_after_transient_reading_and_shows_both(flight, capsys):
    mission, out = flight
    main(["certify", str(mission), "--measured", str(out), "--json"])
    cert = json.loads(capsys.readouterr().out)
    b = read_measured(out, load_mission(mission))
    rows = {c["id"]: c for c in cert["conditions"]}
    assert rows["rate_tracking"]["status"] != "UNKNOWN"  # gamma_q, gamma_r are now known
    assert rows["speed_min[uav1]"]["status"] == "PASS"  # (3.3) discharged by the flown range
    text = " ".join(cert["notes"])
    assert "after the transient" in text and f"{b.gamma['gamma_r']['all_t']:.4g}" in text
    main(["certify", str(mission), "--measured", str(out), "--reading", "all_t", "--json"])
    cert_all = json.loads(capsys.readouterr().out)
    assert "over all t" in cert_all["notes"][0]


def test_results_of_another_mission_are_refused(flight, tmp_path):
    mission, out = flight
    other = tmp_path / "other.toml"
    other.write_text(Path(mission).read_text() + "\n# edited\n")
    with pytest.raises(MissionError, match="sha256"):
        read_measured(out, load_mission(other))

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


def test_a_relabelled_flight_is_refused_by_the_replay_and_no_replay_says_so(
    flight, tmp_path, capsys
):
    """Another flight's histories under this mission's labels pass every check a file can
    make of itself; only the replay finds them. Without it the certificate says so."""
    import shutil

    import h5py

    mission, out = flight
    other_mission = tmp_path / "other.toml"
    text = Path(mission).read_text()
    other_mission.write_text(text.replace('heading = "20 deg"', 'heading = "26 deg"', 1))
    other = tmp_path / "other.h5"
    assert (
        main(["simulate", str(other_mission), "--engine", "fmu", "-o", str(other), "--quiet"]) == 0
    )
    relabelled = tmp_path / "relabelled.h5"
    shutil.copy(other, relabelled)
    with h5py.File(out, "r") as f, h5py.File(relabelled, "r+") as g:
        g.attrs["mission_sha256"] = f.attrs["mission_sha256"]
        g.attrs["mission_file"] = f.attrs["mission_file"]
    assert main(["certify", str(mission), "--measured", str(relabelled)]) == 2
    err = capsys.readouterr().err
    assert "differs from a replay of the mission" in err and str(relabelled) in err
    main(["certify", str(mission), "--measured", str(relabelled), "--no-replay", "--json"])
    notes = " ".join(json.loads(capsys.readouterr().out)["notes"])
    assert "was not replayed (--no-replay" in notes
    main(["certify", str(mission), "--measured", str(out), "--json"])
    notes = " ".join(json.loads(capsys.readouterr().out)["notes"])
    assert "was replayed with the fmu engine" in notes


def test_the_report_front_page_and_traceability_say_whether_the_flight_was_replayed(
    flight, tmp_path
):
    import datetime as dt

    from analysis.report.document import ReportRequest, evidence, evidence_line, flown_rows

    mission, out = flight
    m = load_mission(mission)
    for replay, said in ((True, "was replayed with the fmu engine"),
                         (False, "was not replayed (--no-replay")):  # fmt: skip
        req = ReportRequest(Path(mission), tmp_path / "r.pdf", dt.date(2026, 12, 24), Path(out),
                            flight=False, replay=replay)  # fmt: skip
        ev = evidence(req, m, tmp_path)
        assert said in evidence_line(req, ev)
        assert ("replay of the results", ev.measured.replay.describe()) in flown_rows(ev)
        assert said in ev.measured.replay.describe()


def test_an_incomplete_or_edited_flight_is_refused(flight, tmp_path):
    import shutil

    import h5py

    mission, out = flight
    m = load_mission(mission)
    for edit, said in (
        (lambda f: f.attrs.__setitem__("completed", False), "did not complete"),
        (lambda f: f.attrs.__setitem__("dt", 0.02), "dt is 0.02"),
        (lambda f: f["vehicles/uav2/q"].__setitem__(5, float("nan")), "'q' is not finite"),
        (lambda f: f["time"].resize(100, axis=0), "time axis"),
    ):
        bad = tmp_path / "bad.h5"
        shutil.copy(out, bad)
        with h5py.File(bad, "r+") as f:
            edit(f)
        with pytest.raises(MissionError, match=said):
            read_measured(bad, m)

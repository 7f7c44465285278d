"""The mission certificate: thesis numbers of DESIGN.md, verdict logic, CLI exit status and JSON."""

from __future__ import annotations

import dataclasses
import json
import math
import tomllib
from pathlib import Path

import pytest
import tomli_w

from analysis.certify.certificate import certify_mission
from analysis.certify.conditions import Condition, Status, check
from analysis.cli import main
from analysis.errors import MissionError
from analysis.mission_feasibility import mission_feasibility
from analysis.missions import load_mission

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "simultaneous_arrival.toml"


@pytest.fixture(scope="module")
def mission():
    return load_mission(EXAMPLE)


@pytest.fixture(scope="module")
def cert(mission):
    return certify_mission(mission)


def _cond(cert, id):
    return next(c for c in cert.conditions if c.id == id)


def test_sec_4_4_example_reproduces_design_md_numbers(cert):
    q = cert.quantities
    # three single-edge graphs cycled every 0.5 s, T = 5 s: mu = 0.3 (DESIGN.md)
    assert q["mu"] == pytest.approx(0.3, rel=1e-9)
    # (4.9) guarantees ~2.1e-3 1/s, (4.17) prescribes k_I ~1.2e-3, the flown schedule ~5.0e-2
    assert q["lambda_cd"] == pytest.approx(2.057e-3, rel=1e-3)
    assert q["k_I_prescribed"] == pytest.approx(1.234e-3, rel=1e-3)
    assert q["lambda_cd_flown"] == pytest.approx(5.0e-2, rel=1e-2)
    assert q["lambda_cd_flown_over_guaranteed"] > 10.0
    # Chapter 5: Delta < 1.43 s (5.5) and Delta < 2.5 s (5.12) for n = 3, one leader, k_P = 0.1
    assert q["Delta_max_partial"] == pytest.approx(1.43, abs=5e-3)
    assert q["Delta_max_full"] == pytest.approx(2.5, abs=1e-9)
    # Remark 10 scan: with dwell 0.5 s, a 1.5 s window sees each edge once, mu = 1/3
    assert q["T_best"] == pytest.approx(1.5)
    assert q["mu_at_T_best"] == pytest.approx(1.0 / 3.0, rel=1e-9)
    assert q["lambda_cd_star_at_T_best"] == pytest.approx((1 / 3) / 6.0 / 7.0, rel=1e-9)


def test_thesis_gains_fail_4_17_and_the_verdict_says_so(cert):
    c = _cond(cert, "k_I_prescription")
    assert c.status is Status.FAIL
    assert c.value == pytest.approx(0.01)
    assert cert.verdict is Status.FAIL
    # the flown-schedule certificate does certify the flown gains, by both routes
    assert _cond(cert, "flown_schedule_rate").status is Status.PASS
    assert _cond(cert, "flown_schedule_rate_sdp").status is Status.PASS
    sdp = cert.quantities["lambda_cd_flown_sdp"]
    assert sdp == pytest.approx(cert.quantities["lambda_cd_flown"], rel=1e-2)
    assert sdp <= cert.quantities["lambda_cd_flown"] * (1 + 1e-9)


def test_missing_autopilot_bounds_are_unknown_never_pass(cert):
    assert _cond(cert, "rate_tracking").status is Status.UNKNOWN
    assert _cond(cert, "speed_tracking").status is Status.UNKNOWN


def test_verdict_is_pass_only_when_every_condition_passes(cert):
    passing = [check("a", "", "", 1.0, "<", 2.0), check("b", "", "", 3.0, ">", 2.0)]
    assert dataclasses.replace(cert, conditions=passing).verdict is Status.PASS
    for bad in (check("c", "", "", 3.0, "<", 2.0), check("d", "", "", math.nan, "<", 2.0)):
        assert dataclasses.replace(cert, conditions=[*passing, bad]).verdict is not Status.PASS
    assert dataclasses.replace(cert, conditions=[]).verdict is Status.UNKNOWN


def test_prescribed_k_I_and_gamma_bounds_change_only_their_conditions(mission, cert):
    gains = dataclasses.replace(mission.gains, k_I=cert.quantities["k_I_prescribed"])
    ap = dataclasses.replace(mission.autopilot, gamma_q=0.0, gamma_r=0.0, gamma_v=0.0)
    new = certify_mission(dataclasses.replace(mission, gains=gains, autopilot=ap))
    assert _cond(new, "k_I_prescription").status is Status.PASS
    assert _cond(new, "rate_tracking").status is Status.PASS
    # (4.23) by hand: n = 3, k_ell = 0.2, c = 0.3, c1 = 150 m, d = 125 m, speeds 18-32 m/s
    n, k_ell, c, c1, d, v_min, v_max = 3, 0.2, 0.3, 150.0, 125.0, 18.0, 32.0
    c2 = ((1 - 2 * c**2) * d - 2 * c * math.sqrt(1 - c**2) * c * c1) / math.hypot(d, c * c1)
    kappa_1 = 2 * 0.1 * math.sqrt((n - 1) ** 3 / n) + 1
    g = kappa_1 * new.quantities["kappa_zeta1"] * math.sqrt(n)
    e = k_ell * c * c1
    bound = min(
        (v_min - (v_min + e)) / (1 + g * v_min),
        ((v_max * c2 - e) - v_max) / (c2 + g * v_max),
    )
    assert new.quantities["gamma_v_max"] == pytest.approx(bound, rel=1e-12)
    # gamma_v = 0 < bound fails here: v_d,min = v_min leaves no room below (4.23)
    assert bound <= 0 and _cond(new, "speed_tracking").status is Status.FAIL


@pytest.mark.parametrize(
    "v,rel,t",
    [
        (1.0, "<", 2.0),
        (3.0, "<", 2.0),
        (3.0, ">", 2.0),
        (1.0, ">", 2.0),
        (-0.1, ">=", -0.3),
        (-0.5, ">=", -0.3),
        (0.5, "<=", 0.4),
        (-1.0, "<", 2.0),
        (-1.0, ">", 2.0),
        (-2.0, "<", -1.0),
        (-0.5, "<", -1.0),
        (0.5, ">", -1.0),
        (-1.0, "<", 0.0),
        (1.0, "<", 0.0),
        (1.0, ">", 0.0),
    ],
)
def test_margin_exceeds_one_exactly_when_a_strict_condition_holds(v, rel, t):
    c = check("x", "", "", v, rel, t)
    assert (c.margin > 1.0) == (c.status is Status.PASS)


def test_equality_margin_is_tolerance_over_relative_error():
    assert check("e", "", "", 1.0005, "=", 1.0, rtol=1e-3).margin == pytest.approx(2.0)
    far = check("e", "", "", 2.0, "=", 1.0, rtol=1e-3)
    assert far.status is Status.FAIL and far.margin == pytest.approx(1e-3)
    with pytest.raises(ValueError, match="relation"):
        Condition("e", "", "", 1.0, "==", 1.0, Status.PASS)


def test_theorem_rows_are_unknown_when_k_I_differs_from_4_17(mission):
    # autopilot bounds given: the only reason left for UNKNOWN is the unmet (4.17)
    ap = dataclasses.replace(mission.autopilot, gamma_q=0.0, gamma_r=0.0, gamma_v=0.0)
    cert = certify_mission(dataclasses.replace(mission, autopilot=ap))
    for id in ("initial_coordination", "speed_tracking", "speed_command_jump"):
        c = _cond(cert, id)
        assert c.status is Status.UNKNOWN and "(4.17) not met" in c.note


def _variant(tmp_path, name, change):
    data = tomllib.loads((EXAMPLE.parent / f"{name}.toml").read_text())
    change(data)
    f = tmp_path / f"{name}_variant.toml"
    f.write_text(tomli_w.dumps(data))
    return f


def test_quantizer_under_switching_graphs_is_not_certified_by_lemma_5(tmp_path):
    def partial(d):
        d["quantizer"] = {"Delta": 1.0, "law": "partial"}

    cert = certify_mission(load_mission(_variant(tmp_path, "simultaneous_arrival", partial)))
    # Delta = 1 s < 1.43 s, but (5.5) is proven for one static connected graph only
    assert _cond(cert, "quantizer_topology").status is Status.FAIL
    assert _cond(cert, "quantizer_partial").status is Status.UNKNOWN

    def static(d):
        d["quantizer"] = {"Delta": 1.0, "law": "partial"}
        d["network"]["topologies"] = [[["uav1", "uav2"], ["uav2", "uav3"]]]
        d["network"]["schedule"] = {"kind": "periodic", "sequence": [1], "dwell": 0.5}

    cert = certify_mission(load_mission(_variant(tmp_path, "simultaneous_arrival", static)))
    assert _cond(cert, "quantizer_topology").status is Status.PASS
    assert _cond(cert, "quantizer_partial").status is Status.PASS


def test_every_vehicle_virtual_is_a_clear_mission_error(tmp_path):
    def virtual(d):
        for v in d["vehicles"]:
            v["virtual"] = True

    f = _variant(tmp_path, "simultaneous_arrival", virtual)
    with pytest.raises(MissionError, match="every vehicle is virtual"):
        certify_mission(load_mission(f))


def test_network_log_shorter_than_T_names_the_file(tmp_path):
    log = tmp_path / "net.log"
    log.write_text("0.0, 1-2 2-3\n1.5, end\n")

    def logged(d):
        d["network"]["schedule"] = {"kind": "log", "file": str(log)}

    f = _variant(tmp_path, "simultaneous_arrival", logged)
    with pytest.raises(MissionError, match="network.schedule.file"):
        certify_mission(load_mission(f))


def test_sequential_clearance_covers_the_common_glide_path():
    mission = load_mission(EXAMPLE.parent / "sequential_landing.toml")
    cert = certify_mission(mission)
    rep = mission_feasibility(mission)
    c = _cond(cert, "clearance")
    assert c.equation == "(2.5)" and c.value == pytest.approx(rep.time.worst)
    assert any(x.id.endswith("[approach]") for x in cert.conditions)


def test_heterogeneous_fleet_with_virtual_leader_is_certified_per_vehicle(tmp_path):
    data = tomllib.loads((EXAMPLE.parent / "road_search.toml").read_text())
    del data["network"]["dropouts"]
    f = tmp_path / "road_search_no_dropouts.toml"
    f.write_text(tomli_w.dumps(data))
    (tmp_path / "road_search_road.csv").write_text(
        (EXAMPLE.parent / "road_search_road.csv").read_text()
    )
    mission = load_mission(f)
    assert any(v.virtual for v in mission.vehicles)
    cert = certify_mission(mission)  # speed limits differ per vehicle: no crash
    ids = {c.id for c in cert.conditions}
    virtual = next(v.name for v in mission.vehicles if v.virtual)
    assert f"design_constraint[{virtual}]" not in ids
    assert _cond(cert, "pe_condition").status is Status.PASS


def test_cli_certify_json_has_the_documented_fields(capsys):
    status = main(["certify", str(EXAMPLE), "--json"])
    out = json.loads(capsys.readouterr().out)
    assert status == 1
    assert out["verdict"] == "FAIL"
    for key in ("lambda_pf", "lambda_cd", "mu", "T", "Delta_max_partial", "Delta_max_full"):
        assert key in out["quantities"]
    for c in out["conditions"]:
        assert {"id", "equation", "value", "threshold", "margin", "status"} <= set(c)
        assert c["status"] in ("PASS", "FAIL", "UNKNOWN")


def test_cli_certify_table_and_missing_file(capsys, tmp_path):
    assert main(["certify", str(EXAMPLE)]) == 1
    text = capsys.readouterr().out
    assert "VERDICT: FAIL" in text and "k_I_prescription" in text and "(4.17)" in text
    assert main(["certify", str(tmp_path / "nope.toml")]) == 2
    assert "nope.toml" in capsys.readouterr().err


def test_vehicle_dropout_longer_than_T_makes_mu_zero_and_fails_2_14():
    # road_search declares a 25 s loss of every link of uav1, longer than the window T
    mission = load_mission(EXAMPLE.parent / "road_search.toml")
    assert mission.network.dropouts and mission.network.T < 25.0
    cert = certify_mission(mission)
    assert cert.quantities["mu"] == pytest.approx(0.0, abs=1e-12)
    assert _cond(cert, "pe_condition").status is Status.FAIL
    assert cert.verdict is Status.FAIL


def test_single_vehicle_mission_certifies_path_following_only():
    cert = certify_mission(load_mission(EXAMPLE.parent / "single_uav.toml"))
    ids = {c.id for c in cert.conditions}
    assert "design_constraint[uav1]" in ids and "pe_condition" not in ids
    assert cert.quantities["lambda_pf"] > 0

"""The mission certificate: the thesis numbers of docs/reference-results.md, verdict logic, CLI
exit status and JSON."""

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
from analysis.missions.model import InitialState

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
    q = cert.values
    # three single-edge graphs cycled every 0.5 s, T = 5 s: mu = 0.3 (docs/reference-results.md)
    assert q["mu"] == pytest.approx(0.3, rel=1e-9)
    # (4.17) prescribes k_I ~1.2e-3, for which (4.9) guarantees ~2.1e-3 1/s; the flown schedule
    # with the flown k_I = 0.01 decays at ~5.0e-2 1/s
    assert q["lambda_cd_prescribed"] == pytest.approx(2.057e-3, rel=1e-3)
    assert q["k_I_prescribed"] == pytest.approx(1.234e-3, rel=1e-3)
    assert q["lambda_cd_flown"] == pytest.approx(5.0e-2, rel=1e-2)
    assert q["lambda_cd_flown"] > 10.0 * q["lambda_cd_prescribed"]
    # (4.9) guarantees nothing for the flown k_I: no rho_k solves (4.17) for it
    assert math.isnan(q["lambda_cd"]) and math.isnan(q["rho_k_effective"])
    assert "lambda_cd_flown_over_guaranteed" not in q
    # Chapter 5: Delta < 1.43 s (5.5) and Delta < 2.5 s (5.12) for n = 3, one leader, k_P = 0.1
    assert q["Delta_max_partial"] == pytest.approx(1.43, abs=5e-3)
    assert q["Delta_max_full"] == pytest.approx(2.5, abs=1e-9)
    # Remark 10 scan: with dwell 0.5 s, a 1.5 s window sees each edge once, mu = 1/3
    assert q["T_best"] == pytest.approx(1.5)
    assert q["mu_at_T_best"] == pytest.approx(1.0 / 3.0, rel=1e-9)
    assert q["lambda_cd_star_at_T_best"] == pytest.approx((1 / 3) / 6.0 / 7.0, rel=1e-9)


def test_thesis_k_I_is_not_admissible_and_the_verdict_fails(cert):
    # by hand: lambda^p = k_P n mu / (1 + k_P n T)^2 = 0.1 * 3 * 0.3 / 2.5^2 = 0.0144, and
    # (4.17) gives k_I/k_P = lambda^p Y/(1 + Y) < 0.0144 for every rho_k: k_I/k_P = 0.1 is out
    lam_p = 0.1 * 3 * 0.3 / (1 + 0.1 * 3 * 5) ** 2
    assert 0.01 / 0.1 > lam_p
    c = _cond(cert, "k_I_admissible")
    assert c.status is Status.FAIL and c.role == "hypothesis"
    assert "no rho_k solves (4.17)" in c.note
    assert cert.values["k_I_min"] == pytest.approx(0.1 * lam_p * 6 / 7, rel=1e-12)
    assert cert.values["k_I_sup"] == pytest.approx(0.1 * lam_p, rel=1e-12)
    assert cert.verdict is Status.FAIL
    # Theorems 1-2 cannot be evaluated for the flown k_I: no row is computed at a gain not flown
    for id in ("speed_tracking", "initial_coordination", "speed_command_jump"):
        row = _cond(cert, id)
        assert row.status is Status.UNKNOWN and "not admissible" in row.note
        assert "prescribed" not in row.note
    # the flown-schedule certificate does certify the flown gains, by both routes
    assert _cond(cert, "flown_schedule_rate").status is Status.PASS
    assert _cond(cert, "flown_schedule_rate_sdp").status is Status.PASS
    sdp = cert.values["lambda_cd_flown_sdp"]
    assert sdp == pytest.approx(cert.values["lambda_cd_flown"], rel=1e-2)
    assert sdp <= cert.values["lambda_cd_flown"] * (1 + 1e-9)


def test_missing_autopilot_bounds_are_unknown_never_pass(cert):
    assert _cond(cert, "rate_tracking").status is Status.UNKNOWN
    assert _cond(cert, "speed_tracking").status is Status.UNKNOWN
    assert _cond(cert, "speed_min[uav1]").status is Status.UNKNOWN


def test_verdict_is_pass_only_when_every_condition_passes(cert):
    passing = [check("a", "", "", 1.0, "<", 2.0), check("b", "", "", 3.0, ">", 2.0)]
    assert dataclasses.replace(cert, conditions=passing).verdict is Status.PASS
    for bad in (check("c", "", "", 3.0, "<", 2.0), check("d", "", "", math.nan, "<", 2.0)):
        assert dataclasses.replace(cert, conditions=[*passing, bad]).verdict is not Status.PASS
    assert dataclasses.replace(cert, conditions=[]).verdict is Status.UNKNOWN


def test_verdict_comes_from_hypothesis_rows_only(cert):
    ok = check("h", "", "", 1.0, "<", 2.0)
    bad = check("h2", "", "", 3.0, "<", 2.0)
    adv_fail = check("a", "", "", 3.0, "<", 2.0, role="advisory")
    adv_pass = check("a2", "", "", 1.0, "<", 2.0, role="advisory")
    adv_unknown = check("a3", "", "", math.nan, "<", 2.0, role="advisory")
    verdict = lambda rows: dataclasses.replace(cert, conditions=rows).verdict  # noqa: E731
    # an advisory FAIL or UNKNOWN never fails the verdict
    assert verdict([ok, adv_fail, adv_unknown]) is Status.PASS
    # an advisory PASS never turns a failing or undecided verdict into PASS
    assert verdict([bad, adv_pass]) is Status.FAIL
    assert verdict([check("u", "", "", math.nan, "<", 2.0), adv_pass]) is Status.UNKNOWN
    assert verdict([adv_pass]) is Status.UNKNOWN  # no hypothesis row at all
    with pytest.raises(ValueError, match="role"):
        Condition("e", "", "", 1.0, "<", 2.0, Status.PASS, role="hint")


def _flown_k_I_constants(k_P, k_I, n, nl, mu, T):
    """Lemma 3 at the flown k_I, by hand: rho_k' from (4.17), then (C.18), (C.14a), (C.20)."""
    lam_p = k_P * n * mu / (1 + k_P * n * T) ** 2
    r = k_I / (k_P * lam_p)
    Y = r / (1 - r)  # Y = rho_k' n / n_l solves k_I/k_P = lam_p Y / (1 + Y)
    lam = lam_p / (1 + Y)
    c3 = (lam_p / lam) * 2 / Y
    c1b, c2b, w = c3 / (2 * k_P * n), c3 / (2 * lam_p), (k_P / k_I) ** 3
    a = k_I / k_P
    qc = 1.0 if n - nl >= 2 else math.sqrt(nl / n)
    nS = 0.5 * (a * qc + math.sqrt((a * qc) ** 2 + 4))
    kz0 = nS**2 * math.sqrt(max(c2b, w * n / nl) / min(c1b, w))
    return Y * nl / n, lam, kz0


@pytest.mark.parametrize("factor", [1.001, 1.15])
def test_k_I_above_4_17_is_certified_at_its_effective_rho_k(mission, factor):
    presc = 0.1 * 0.0144 * 6 / 7  # (4.17) at rho_k = 2 for the Sec. 4.4 example
    gains = dataclasses.replace(mission.gains, k_I=factor * presc)
    new = certify_mission(dataclasses.replace(mission, gains=gains))
    rho, lam, kz0 = _flown_k_I_constants(0.1, factor * presc, 3, 1, 0.3, 5.0)
    row = _cond(new, "k_I_admissible")
    assert row.status is Status.PASS and row.value == pytest.approx(rho, rel=1e-9) and rho > 2
    q = new.values
    assert q["lambda_cd"] == pytest.approx(lam, rel=1e-9)
    assert q["kappa_zeta0"] == pytest.approx(kz0, rel=1e-9)
    # the rate at the prescribed gain is higher than the one the flown gain is guaranteed
    assert q["lambda_cd_prescribed"] > q["lambda_cd"]
    assert _cond(new, "initial_coordination").status is not Status.UNKNOWN


def test_k_I_slightly_below_4_17_fails_with_rho_k_below_2(mission):
    # the issue's case: n = 3, one leader, rho_k = 2, k_I 0.09 % low -> rho_k' = 1.9875
    presc = 0.1 * 0.0144 * 6 / 7
    gains = dataclasses.replace(mission.gains, k_I=0.9991 * presc)
    new = certify_mission(dataclasses.replace(mission, gains=gains))
    r = 0.9991 * 6 / 7
    rho = (r / (1 - r)) / 3
    assert rho == pytest.approx(1.9875, abs=5e-5)
    row = _cond(new, "k_I_admissible")
    assert row.status is Status.FAIL and row.value == pytest.approx(rho, rel=1e-9)
    assert new.verdict is Status.FAIL
    assert _cond(new, "speed_tracking").status is Status.UNKNOWN


def test_prescribed_k_I_and_gamma_bounds_change_only_their_conditions(mission, cert):
    gains = dataclasses.replace(mission.gains, k_I=cert.values["k_I_prescribed"])
    ap = dataclasses.replace(mission.autopilot, gamma_q=0.0, gamma_r=0.0, gamma_v=0.0)
    new = certify_mission(dataclasses.replace(mission, gains=gains, autopilot=ap))
    # a k_I set by (4.17) itself is admissible, at rho_k' = rho_k = 2 (not rounded below 2)
    row = _cond(new, "k_I_admissible")
    assert row.status is Status.PASS and row.value == pytest.approx(2.0, rel=1e-12)
    assert _cond(new, "rate_tracking").status is Status.PASS
    # (4.23) by hand: n = 3, k_ell = 0.2, c = 0.3, c1 = 150 m, d = 125 m, speeds 18-32 m/s
    n, k_ell, c, c1, d, v_min, v_max = 3, 0.2, 0.3, 150.0, 125.0, 18.0, 32.0
    c2 = ((1 - 2 * c**2) * d - 2 * c * math.sqrt(1 - c**2) * c * c1) / math.hypot(d, c * c1)
    kappa_1 = 2 * 0.1 * math.sqrt((n - 1) ** 3 / n) + 1
    g = kappa_1 * new.values["kappa_zeta1"] * math.sqrt(n)
    e = k_ell * c * c1
    bound = min(
        (v_min - (v_min + e)) / (1 + g * v_min),
        ((v_max * c2 - e) - v_max) / (c2 + g * v_max),
    )
    assert new.values["gamma_v_max"] == pytest.approx(bound, rel=1e-12)
    # gamma_v = 0 < bound fails here: v_d,min = v_min leaves no room below (4.23)
    assert bound <= 0 and _cond(new, "speed_tracking").status is Status.FAIL
    # (3.3) from the proof of Theorem 2 with gamma_v = 0: v_c >= v_d,min - k_ell c c1 < v_min
    lo = _cond(new, "speed_min[uav1]")
    assert lo.value == pytest.approx(v_min - e, rel=1e-12) and lo.status is Status.FAIL
    hi = _cond(new, "speed_max[uav1]")
    assert hi.value == pytest.approx((v_max + e) / c2, rel=1e-12) and hi.status is Status.FAIL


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
        assert {"id", "equation", "value", "threshold", "margin", "status", "role"} <= set(c)
        assert c["status"] in ("PASS", "FAIL", "UNKNOWN")
        assert c["role"] in ("hypothesis", "advisory")
    roles = {c["id"]: c["role"] for c in out["conditions"]}
    assert roles["speed_command_jump"] == "advisory" and roles["k_I_admissible"] == "hypothesis"


def test_cli_certify_table_and_missing_file(capsys, tmp_path):
    assert main(["certify", str(EXAMPLE)]) == 1
    text = capsys.readouterr().out
    assert "VERDICT: FAIL" in text and "k_I_admissible" in text and "(4.17)" in text
    header = next(line for line in text.splitlines() if line.startswith("condition"))
    assert header.split()[-2:] == ["role", "route"]
    assert "thesis route: FAIL" in text and "sharp route: FAIL" in text
    assert "advisory rows not met (not part of the verdict): speed_command_jump" in text
    verdict_line = next(line for line in text.splitlines() if line.startswith("VERDICT"))
    assert "speed_command_jump" not in verdict_line
    assert main(["certify", str(tmp_path / "nope.toml")]) == 2
    assert "nope.toml" in capsys.readouterr().err


def test_vehicle_dropout_longer_than_T_makes_mu_zero_and_fails_2_14():
    # road_search declares a 25 s loss of every link of uav1, longer than the window T
    mission = load_mission(EXAMPLE.parent / "road_search.toml")
    assert mission.network.dropouts and mission.network.T < 25.0
    cert = certify_mission(mission)
    assert cert.values["mu"] == pytest.approx(0.0, abs=1e-12)
    assert _cond(cert, "pe_condition").status is Status.FAIL
    assert cert.verdict is Status.FAIL


def test_single_vehicle_mission_certifies_path_following_only():
    cert = certify_mission(load_mission(EXAMPLE.parent / "single_uav.toml"))
    ids = {c.id for c in cert.conditions}
    assert "design_constraint[uav1]" in ids and "pe_condition" not in ids
    assert cert.values["lambda_pf"] > 0


def _single_uav_on_path(**autopilot):
    m = load_mission(EXAMPLE.parent / "single_uav.toml")
    vehicles = [dataclasses.replace(v, initial=InitialState()) for v in m.vehicles]
    ap = dataclasses.replace(m.autopilot, **autopilot)
    return dataclasses.replace(m, vehicles=vehicles, autopilot=ap)


def test_single_uav_without_gamma_v_is_not_certified_pass():
    # starts on its path, gamma_q = gamma_r = 1e-6: every other row passes, but nothing bounds
    # v(t) for hypothesis (3.3) of Lemmas 1-2 without gamma_v
    cert = certify_mission(_single_uav_on_path(gamma_q=1e-6, gamma_r=1e-6))
    others = [c for c in cert.conditions if not c.id.startswith("speed_")]
    assert all(c.status is Status.PASS for c in others)
    for id in ("speed_min[uav1]", "speed_max[uav1]"):
        assert _cond(cert, id).status is Status.UNKNOWN and _cond(cert, id).equation == "(3.3)"
    assert cert.verdict is Status.UNKNOWN


@pytest.mark.parametrize("gamma_v, ok", [(0.5, True), (2.0, True), (2.5, False)])
def test_single_uav_speed_range_is_the_profile_widened_by_gamma_v(gamma_v, ok):
    # flown at v_c = v_d = 20 m/s (Sec. 3.3): v in [20 - gamma_v, 20 + gamma_v] within 18-32 m/s
    cert = certify_mission(_single_uav_on_path(gamma_q=1e-6, gamma_r=1e-6, gamma_v=gamma_v))
    lo, hi = _cond(cert, "speed_min[uav1]"), _cond(cert, "speed_max[uav1]")
    assert lo.value == pytest.approx(20.0 - gamma_v) and lo.threshold == 18.0
    assert hi.value == pytest.approx(20.0 + gamma_v) and hi.threshold == 32.0
    assert (lo.status is Status.PASS) == ok and hi.status is Status.PASS
    assert cert.verdict is (Status.PASS if ok else Status.FAIL)


def test_measured_speed_range_discharges_hypothesis_3_3():
    m = _single_uav_on_path(gamma_q=1e-6, gamma_r=1e-6)
    cert = certify_mission(m, measured_speed_range=(18.5, 24.0))
    lo, hi = _cond(cert, "speed_min[uav1]"), _cond(cert, "speed_max[uav1]")
    assert (lo.value, hi.value) == (18.5, 24.0) and "measured" in lo.note
    assert cert.verdict is Status.PASS
    cert = certify_mission(m, measured_speed_range={"uav1": (17.9, 24.0)})
    assert _cond(cert, "speed_min[uav1]").status is Status.FAIL
    assert cert.verdict is Status.FAIL
    with pytest.raises(ValueError, match="uav9"):
        certify_mission(m, measured_speed_range={"uav9": (18.5, 24.0)})
    with pytest.raises(ValueError, match="min <= max"):
        certify_mission(m, measured_speed_range=(24.0, 18.5))


def test_fleet_speed_range_from_the_proof_of_theorem_2(mission):
    # k_I admissible, gamma_v = 0.01 m/s: v_c within the bounds of (C.6), widened by gamma_v
    presc = 0.1 * 0.0144 * 6 / 7
    gains = dataclasses.replace(mission.gains, k_I=1.001 * presc)
    ap = dataclasses.replace(mission.autopilot, gamma_q=0.0, gamma_r=0.0, gamma_v=0.01)
    new = certify_mission(dataclasses.replace(mission, gains=gains, autopilot=ap))
    q, n, gv = new.values, 3, 0.01
    e = 0.2 * 0.3 * 150.0
    s = q["kappa_zeta1"] * math.sqrt(n) * gv  # zeta(0) = 0
    lo = 18.0 * (1 - q["kappa_1"] * s) - e - gv
    hi = (32.0 * (1 + q["kappa_1"] * s) + e) / q["c2"] + gv
    for name in ("uav1", "uav2", "uav3"):
        assert _cond(new, f"speed_min[{name}]").value == pytest.approx(lo, rel=1e-12)
        assert _cond(new, f"speed_max[{name}]").value == pytest.approx(hi, rel=1e-12)
        assert _cond(new, f"speed_min[{name}]").status is Status.FAIL  # as (4.25) fails
    assert _cond(new, "initial_coordination").status is Status.FAIL
    measured = certify_mission(
        dataclasses.replace(mission, gains=gains, autopilot=ap),
        measured_speed_range=(18.2, 27.5),
    )
    assert _cond(measured, "speed_min[uav2]").status is Status.PASS


def test_speed_command_jump_row_is_advisory_and_measured_jumps_are_checked(mission):
    ap = dataclasses.replace(mission.autopilot, gamma_q=0.0, gamma_r=0.0, gamma_v=0.5)
    presc = 0.1 * 0.0144 * 6 / 7
    gains = dataclasses.replace(mission.gains, k_I=1.001 * presc)
    m = dataclasses.replace(mission, gains=gains, autopilot=ap)
    cert = certify_mission(m)
    row = _cond(cert, "speed_command_jump")
    assert row.role == "advisory" and row.status is Status.FAIL
    assert "not a hypothesis of Theorem 2" in row.note and "2 gamma_v" in row.note
    # removing the advisory row changes nothing
    rest = [c for c in cert.conditions if c.id != "speed_command_jump"]
    assert dataclasses.replace(cert, conditions=rest).verdict is cert.verdict
    # measured jumps of v_c against 2 gamma_v = 1 m/s, beside the row
    cert = certify_mission(m, measured_speed_command_jump=0.9)
    ids = [c.id for c in cert.conditions]
    assert ids[ids.index("speed_command_jump") + 1] == "speed_command_jump_measured"
    row = _cond(cert, "speed_command_jump_measured")
    assert row.status is Status.PASS and row.threshold == 1.0 and row.role == "hypothesis"
    cert = certify_mission(m, measured_speed_command_jump={"uav2": 1.2})
    assert _cond(cert, "speed_command_jump_measured[uav2]").status is Status.FAIL
    with pytest.raises(ValueError, match="finite value >= 0"):
        certify_mission(m, measured_speed_command_jump=-1.0)


def test_all_leader_fleet_uses_the_proportional_only_rate(tmp_path):
    def leaders(d):
        for v in d["vehicles"]:
            v["leader"] = True

    cert = certify_mission(load_mission(_variant(tmp_path, "simultaneous_arrival", leaders)))
    row = _cond(cert, "k_I_admissible")
    assert row.status is Status.PASS and "do not enter" in row.note
    # (C.13): lambda_bar_cd^p = k_P n mu / (1 + k_P n T)^2 = 0.0144, not 0.0144 / (1 + rho_k)
    q = cert.values
    assert q["lambda_cd"] == pytest.approx(0.0144, rel=1e-12)
    # (C.14a), c_bar_3 = c_bar_4: kappa_zeta0 = (c_bar_2 / c_bar_1)^(1/2) = (k_P n / lam^p)^(1/2)
    assert q["kappa_zeta0"] == pytest.approx(math.sqrt(0.3 / 0.0144), rel=1e-12)
    assert q["lambda_cd_star_at_T_best"] == pytest.approx((1 / 3) / 6.0, rel=1e-9)
    assert "k_I_prescribed" not in q and "rho_k_effective" not in q
    assert any("proportional-only" in note for note in cert.notes)
    assert _cond(cert, "flown_schedule_rate").status is Status.PASS


def test_t_d_final_the_speed_limits_cannot_meet_fails_the_certificate(tmp_path):
    from test_cli_paths import one_second_mission

    cert = certify_mission(load_mission(one_second_mission(tmp_path)))
    row = _cond(cert, "arrival_speed_ell_f_t_d_max[uav1]")
    assert row.status is Status.FAIL and row.role == "hypothesis" and row.route == "both"
    assert row.value == pytest.approx(2967.359) and row.threshold == 32.0
    assert row.note == "uav1 flies ell_f = 2967.36 m in t_d* = 1 s"
    assert cert.verdict is Status.FAIL

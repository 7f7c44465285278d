"""The sharp route of the certificate: verdict by route, the bundled certified mission, margins
that fail just past the admissible bounds, budgets that give UNKNOWN, and the sharp constants
against independent computations (the linearization of (C.8), a quadrature of (4.12))."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sla

from analysis.certify.certificate import certify_mission
from analysis.certify.conditions import (
    BOTH,
    SHARP,
    THESIS,
    Status,
    certifying_route,
    check,
    route_verdicts,
    verdict,
)
from analysis.certify.coordination import coordination_error_matrix
from analysis.certify.coordination_certificate import leaders_first
from analysis.certify.flown_schedule import speed_error_gain
from analysis.certify.flown_speed_command import output_matrix, speed_command_gain
from analysis.certify.sharp_path_following import (
    alignment_bound_sharp,
    pf_envelope,
    verified_path_following_rate,
)
from analysis.certify.suggest import suggested_mission_sharp
from analysis.cli import main
from analysis.missions import load_mission
from analysis.network import flown_schedule, projection_or_default

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _row(id: str, ok: bool, route: str):
    return check(id, id, "", 0.0 if ok else 2.0, "<", 1.0, route=route)


def test_verdict_passes_when_one_route_certifies_and_never_mixes_routes():
    rows = [_row("a", False, THESIS), _row("b", True, SHARP), _row("c", True, BOTH)]
    assert route_verdicts(rows) == {THESIS: Status.FAIL, SHARP: Status.PASS}
    assert verdict(rows) is Status.PASS and certifying_route(rows) == SHARP
    # a failed row both routes rest on fails both
    rows[2] = _row("c", False, BOTH)
    assert verdict(rows) is Status.FAIL and certifying_route(rows) is None
    # a passing thesis row cannot make up for a failing sharp row, nor the other way round
    rows = [_row("a", True, THESIS), _row("x", False, THESIS), _row("b", True, SHARP),
            _row("y", False, SHARP)]  # fmt: skip
    assert verdict(rows) is Status.FAIL
    # an UNKNOWN row fails its route
    unknown = dataclasses.replace(_row("u", True, SHARP), status=Status.UNKNOWN)
    assert route_verdicts([_row("b", True, SHARP), unknown])[SHARP] is Status.UNKNOWN


def test_certified_single_uav_passes_by_the_sharp_route(capsys):
    assert main(["certify", str(EXAMPLES / "certified_single_uav.toml"), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["verdict"] == "PASS" and out["certifying_route"] == "sharp"
    assert out["routes"] == {"thesis": "FAIL", "sharp": "PASS"}
    q = out["quantities"]
    for key in ("lambda_pf_sharp", "gamma_omega_admissible_sharp", "c_sharp", "c1_sharp",
                "delta_lambda_sharp"):  # fmt: skip
        assert math.isfinite(q[key])
    assert q["lyapunov_weights_sharp"] == [1.0, 1.0]
    assert q["speed_range_sharp"] == [19.5, 20.5]  # v_d = 20 m/s widened by gamma_v
    # the proven rate is below the best sample and close to it
    assert q["lambda_pf_sharp"] <= q["lambda_pf_sampled_sharp"] <= 1.005 * q["lambda_pf_sharp"]
    assert {c["route"] for c in out["conditions"]} == {"thesis", "sharp", "both"}
    assert all(c["id"].endswith("_sharp") or "_sharp[" in c["id"]
               for c in out["conditions"] if c["route"] == "sharp")  # fmt: skip


def test_route_option_selects_what_is_computed(capsys):
    path = str(EXAMPLES / "certified_single_uav.toml")
    assert main(["certify", path, "--route", "thesis", "--json"]) == 1
    routes = {c["route"] for c in json.loads(capsys.readouterr().out)["conditions"]}
    assert routes == {"thesis", "both"}
    assert main(["certify", path, "--route", "sharp", "--json"]) == 0
    routes = {c["route"] for c in json.loads(capsys.readouterr().out)["conditions"]}
    assert routes == {"sharp", "both"}


def test_rate_tracking_fails_just_above_the_sharp_admissible_bound():
    mission = load_mission(EXAMPLES / "certified_single_uav.toml")
    cert = certify_mission(mission, route="sharp")
    adm = cert.values["gamma_omega_admissible_sharp"]

    def status(gamma_omega: float) -> Status:
        g = gamma_omega / math.sqrt(2.0)
        ap = dataclasses.replace(mission.autopilot, gamma_q=g, gamma_r=g)
        c = certify_mission(dataclasses.replace(mission, autopilot=ap), route="sharp")
        (row,) = [r for r in c.conditions if r.id == "rate_tracking_sharp"]
        return row.status

    # one vehicle: the design search maximizes gamma_omega,adm / gamma_omega, the same (c, c1)
    # whatever gamma_omega, so the admissible bound does not move with it
    assert status(1.001 * adm) is Status.FAIL
    assert status(0.999 * adm) is Status.PASS
    assert status(3.0 * adm) is Status.FAIL


def test_the_thesis_example_gets_a_verdict_from_each_route():
    cert = certify_mission(load_mission(EXAMPLES / "simultaneous_arrival.toml"))
    verdicts = route_verdicts(cert.conditions)
    assert verdicts == {THESIS: Status.FAIL, SHARP: Status.FAIL}
    failed = {c.id for c in cert.conditions if c.route == SHARP and c.status is Status.FAIL}
    # the vehicles start 75-102 m off their paths, more than E/2 = 62.5 m (Theorem 1)
    assert {"initial_domain_sharp[uav1]", "initial_domain_sharp[uav2]"} <= failed
    assert any("E/2 = 62.5 m" in n for n in cert.notes)
    # for the thesis's gains the sharp rate is three orders above the closed form (3.6)
    q = cert.values
    assert q["lambda_pf"] == pytest.approx(9.142e-5, rel=1e-3)
    assert 0.1016 <= q["lambda_pf_sharp"] <= q["lambda_pf_sampled_sharp"] <= 0.1019


@pytest.mark.parametrize("c", [0.005, 0.01])
def test_sharp_rate_near_the_origin_is_the_linearization(c):
    """For a small domain the rate is the smallest eigenvalue of the linearized quadratic form:
    with a = sin(psi_e/2), b = |p_x|/c1, -V'/(2V) -> [k_R a^2 - 2 (v/c1) a b + (v/d) b^2]/(a^2+b^2)
    (and k_ell along x_F), at the worse of v_min, v_max."""
    k_ell, k_R, d, c1 = 0.2, 0.5, 125.0, 150.0
    lam = min(
        [k_ell]
        + [float(np.linalg.eigvalsh([[k_R, -v / c1], [-v / c1, v / d]])[0]) for v in (18, 32)]
    )
    res = verified_path_following_rate(k_ell, k_R, d, c, c1, 18.0, 32.0)
    assert res.status is Status.PASS
    assert res.lower <= lam * (1 + 1e-6) and lam - res.lower < 3e-3 * lam


def test_budget_exhausted_is_unknown_never_pass():
    res = verified_path_following_rate(0.2, 0.5, 125.0, 0.3, 150.0, 18.0, 32.0, max_boxes=80)
    assert res.status is Status.UNKNOWN and math.isnan(res.lower)
    assert res.sampled > 0.1


def test_sharp_c2_against_a_dense_scan():
    """w1 . t >= cos(psi_e + atan(|p_x|/d)), worst on V = c^2 with x_F = 0: the verified bound is
    below the dense scan of that angle and close to it."""
    d, c, c1 = 125.0, 0.5, 150.0
    s = np.linspace(0.0, c * c, 200_001)
    scan = np.cos(np.max(2 * np.arcsin(np.sqrt(s)) + np.arctan(c1 * np.sqrt(c * c - s) / d)))
    c2 = alignment_bound_sharp(d, c, c1)
    assert c2 <= scan and scan - c2 < 2e-3


def test_envelope_is_the_comparison_solution():
    t = np.linspace(0.0, 50.0, 11)
    env = pf_envelope(0.04, t, 0.1, 0.01)
    assert env[0] == pytest.approx(0.2) and env[-1] == pytest.approx(
        0.2 * math.exp(-5) + 0.05 * (1 - math.exp(-5))
    )


def test_speed_command_gain_bounds_a_quadrature_of_the_impulse_response():
    """sup |u_coord,i - 1| / sup|e'_v| at phase 0 by a fine quadrature of
    int ||M_i Phi(0, s) B|| ds over 300 periods: below the certified gain, and not far."""
    m = load_mission(EXAMPLES / "simultaneous_arrival.toml")
    s = flown_schedule(m)
    L, dt, n_l = leaders_first(m, np.asarray(s.L)), np.asarray(s.dt), len(m.leaders)
    state = speed_error_gain(L, dt, n_l, 0.1, 0.01).gain
    gain = speed_command_gain(L, dt, n_l, 0.1, 0.01, state)
    A = coordination_error_matrix(L, 0.1, 0.01, n_l)
    M = output_matrix(L, 0.1, n_l)
    n = 3
    B = np.vstack([projection_or_default(n, None), np.zeros((n - n_l, n))])
    h = 0.002
    E = [sla.expm(A[k] * h) for k in range(len(dt))]
    steps = [round(x / h) for x in dt]
    X, tot = np.eye(A.shape[-1]), np.zeros(n)
    for _ in range(300):
        for k in reversed(range(len(dt))):
            for _ in range(steps[k]):
                X = X @ E[k]
                tot += h * np.linalg.norm(M[0] @ X @ B, axis=1)
    assert tot.max() <= gain <= 1.6 * tot.max()
    # and far below the norm bound kappa_1 kappa_zeta1 v_d,min of the thesis's argument
    assert gain < 0.25 * state


def test_sharp_suggestion_scores_gains_by_their_own_flight():
    mission = load_mission(EXAMPLES / "certified_single_uav.toml")
    cert = certify_mission(mission, route="sharp")
    proposed, lines = suggested_mission_sharp(mission, cert)
    assert "smallest sharp margin" in lines[0] and "measured with these gains" in lines[1]
    new = certify_mission(proposed, route="sharp")
    assert new.verdict is Status.PASS
    # the suggested gains' bounds are those of their own flight, and the margin is not lower
    # than that of the mission's gains (which are on the search grid)
    (row,) = [c for c in new.conditions if c.id == "rate_tracking_sharp"]
    assert row.value == pytest.approx(math.hypot(proposed.autopilot.gamma_q,
                                                 proposed.autopilot.gamma_r))  # fmt: skip
    now = float(lines[0].split("(the mission's gains: ")[1].split(";")[0])
    best = float(lines[0].split("smallest sharp margin ")[1].split()[0])
    assert best >= now


def test_speed_tracking_fails_just_above_the_sharp_admissible_bound():
    """With gamma_omega negligible the design search maximizes gamma_v,adm alone, so its
    admissible bound is the largest over the grid and does not move with gamma_v."""
    mission = load_mission(EXAMPLES / "certified_arrival.toml")
    ap = dataclasses.replace(mission.autopilot, gamma_q=1e-6, gamma_r=1e-6)
    mission = dataclasses.replace(mission, autopilot=ap)
    adm = certify_mission(mission, route="sharp").values["gamma_v_admissible_sharp"]

    def row(gamma_v: float):
        m = dataclasses.replace(mission, autopilot=dataclasses.replace(ap, gamma_v=gamma_v))
        (r,) = [c for c in certify_mission(m, route="sharp").conditions
                if c.id == "speed_tracking_sharp"]  # fmt: skip
        return r

    above, below = row(1.001 * adm), row(0.999 * adm)
    assert above.status is Status.FAIL and above.threshold == pytest.approx(adm)
    assert below.status is Status.PASS and below.threshold == pytest.approx(adm)

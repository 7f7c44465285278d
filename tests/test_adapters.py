"""Command adapters of the FMU master (analysis/engines/adapters.py; thesis Secs. 3.2, 4.3):
exact in the known cases, and on the Aerosonde FMU's own outputs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from analysis.engines.adapters import (
    SecondaryLoop,
    airspeed_command,
    estimate_wind,
    groundspeed_of_airspeed,
    quaternion_matrix,
    rates_to_body,
    vee_log_rates,
    wind_frame,
    wind_to_body,
)

rng = np.random.default_rng(3)


def euler(phi: float, theta: float, psi: float) -> np.ndarray:
    """R_B^I = Rz(psi) Ry(theta) Rx(phi)."""
    cf, sf, ct, st, cp, sp = (f(a) for a in (phi, theta, psi) for f in (math.cos, math.sin))
    Rz = np.array([[cp, -sp, 0], [sp, cp, 0], [0, 0, 1]])
    Ry = np.array([[ct, 0, st], [0, 1, 0], [-st, 0, ct]])
    Rx = np.array([[1, 0, 0], [0, cf, -sf], [0, sf, cf]])
    return Rz @ Ry @ Rx


def test_zero_wind_zero_alpha_beta_is_the_identity() -> None:
    R_B = euler(0.3, -0.1, 1.2)
    v_g = 20.0 * R_B[:, 0]  # air velocity along body x, no wind: alpha = beta = 0
    R_W = wind_frame(v_g, R_B)
    np.testing.assert_allclose(R_W, R_B, atol=1e-15)
    np.testing.assert_allclose(wind_to_body(0.0, 0.0), np.eye(3), atol=0)
    for q_w, r_w in rng.normal(size=(5, 2)) * 0.3:
        p, q, r = rates_to_body(q_w, r_w, R_B, R_W)
        assert (p, q, r) == pytest.approx((0.0, q_w, r_w), abs=1e-15)


def test_pure_yaw_command_matches_the_hand_derived_transformation() -> None:
    """w3 in body axes is (-sin a, 0, cos a) for beta = 0 and (-sin a cos b... ) in general:
    a {W} yaw rate r_w is the body rates r_w (-sin a, 0, cos a) (beta = 0), and with sideslip
    r_w (-sin a, 0, cos a) still (w3 lies in the body x-z plane), while a pitch rate q_w is
    q_w (-cos a sin b, cos b, -sin a sin b)."""
    alpha, beta = math.radians(8.0), math.radians(3.0)
    R_B = euler(0.2, 0.15, -0.7)
    air_body = np.array([math.cos(alpha) * math.cos(beta), math.sin(beta),
                         math.sin(alpha) * math.cos(beta)])  # fmt: skip
    R_W = wind_frame(20.0 * R_B @ air_body, R_B)
    np.testing.assert_allclose(R_B.T @ R_W, wind_to_body(alpha, beta), atol=1e-14)
    r_w = 0.2
    p, q, r = rates_to_body(0.0, r_w, R_B, R_W)
    assert (p, q, r) == pytest.approx(
        (-math.sin(alpha) * r_w, 0.0, math.cos(alpha) * r_w), abs=1e-14
    )
    q_w = 0.1
    p, q, r = rates_to_body(q_w, 0.0, R_B, R_W)
    expected = q_w * np.array([-math.cos(alpha) * math.sin(beta), math.cos(beta),
                               -math.sin(alpha) * math.sin(beta)])  # fmt: skip
    np.testing.assert_allclose((p, q, r), expected, atol=1e-14)


def test_wind_estimator_and_airspeed_command_are_exact() -> None:
    R_B = euler(-0.1, 0.12, 2.0)
    alpha, beta, va = 0.1, -0.03, 21.0
    wind = np.array([1.0, 5.0, -0.3])
    air = va * R_B @ np.array([math.cos(alpha) * math.cos(beta), math.sin(beta),
                               math.sin(alpha) * math.cos(beta)])  # fmt: skip
    v_g = air + wind
    np.testing.assert_allclose(estimate_wind(v_g, va, alpha, beta, R_B), wind, atol=1e-13)
    w1 = v_g / np.linalg.norm(v_g)
    # asking for the present groundspeed gives the present airspeed
    assert airspeed_command(np.linalg.norm(v_g), w1, wind) == pytest.approx(va, rel=1e-13)
    # a tailwind lowers the airspeed needed for a groundspeed, a headwind raises it
    east = np.array([0.0, 1.0, 0.0])
    assert airspeed_command(20.0, east, np.array([0.0, 5.0, 0.0])) == pytest.approx(15.0)
    assert airspeed_command(20.0, -east, np.array([0.0, 5.0, 0.0])) == pytest.approx(25.0)
    # the inverse: the ground-speed limits of the airspeed limits in this wind
    for va in (18.0, 32.0):
        vg = groundspeed_of_airspeed(va, w1, wind)
        assert airspeed_command(vg, w1, wind) == pytest.approx(va, rel=1e-12)
    assert groundspeed_of_airspeed(18.0, east, np.array([0.0, 5.0, 0.0])) == pytest.approx(23.0)
    assert np.isnan(groundspeed_of_airspeed(3.0, east, np.array([5.0, 0.0, 0.0])))


def test_measured_rates_from_consecutive_attitudes() -> None:
    R0 = euler(0.1, 0.2, 0.3)
    omega = np.array([0.05, -0.2, 0.3])
    angle = np.linalg.norm(omega) * 0.02
    k = omega / np.linalg.norm(omega)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    step = np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K
    np.testing.assert_allclose(vee_log_rates(R0, R0 @ step, 0.02), omega, rtol=1e-12)


def test_quaternion_matrix_is_a_rotation() -> None:
    q = rng.normal(size=(4, 4))
    R = quaternion_matrix(q)
    np.testing.assert_allclose(R @ np.swapaxes(R, -1, -2), np.tile(np.eye(3), (4, 1, 1)),
                               atol=1e-14)  # fmt: skip


def test_secondary_loop_turns_toward_the_path() -> None:
    path = np.stack([np.linspace(0, 2000, 2001), np.zeros(2001), np.full(2001, -300.0)], 1)
    loop = SecondaryLoop([path], radius=45.0, rate_limit=0.3)
    d, target = loop.distance_and_target(0, np.array([100.0, -100.0, -300.0]))
    assert d == pytest.approx(100.0) and target[0] == pytest.approx(250.0)
    R_W = np.eye(3)  # flying north, the path is to the east (+y): turn right, r > 0
    q, r = loop.rates(R_W, np.array([100.0, -100.0, -300.0]), target)
    assert r > 0 and q == pytest.approx(0.0, abs=1e-12)


def _aerosonde_samples(start: dict[str, float], steps: int = 400) -> list[dict[str, float]]:
    """Outputs of the FMI 2.0 Aerosonde in a turn (body yaw rate 8 deg/s), every 0.02 s."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    from analysis.fmu.build import ensure_fmu

    path = ensure_fmu("Aerosonde", "2.0")
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="a")  # fmt: skip
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    for k, x in {**start, "cmd_yaw_rate_dps": 8.0}.items():
        fmu.setReal([vr[k]], [x])
    fmu.exitInitializationMode()
    names = ["vel_n_mps", "vel_e_mps", "vel_d_mps", "quat_body_w", "quat_body_x",
             "quat_body_y", "quat_body_z", "ias_kt", "alpha_deg", "beta_deg",
             "wind_est_n_kt", "wind_est_e_kt", "wind_est_d_kt"]  # fmt: skip
    out = []
    for k in range(steps):
        fmu.doStep(k * 0.02, 0.02)
        out.append(dict(zip(names, fmu.getReal([vr[n] for n in names]), strict=True)))
    fmu.terminate()
    fmu.freeInstance()
    return out


def _arrays(s: dict[str, float]) -> tuple[np.ndarray, np.ndarray, float, float, float]:
    vg = np.array([s["vel_n_mps"], s["vel_e_mps"], s["vel_d_mps"]])
    R_B = quaternion_matrix(np.array([s[f"quat_body_{c}"] for c in "wxyz"]))
    return (
        vg,
        R_B,
        s["ias_kt"] * 1852 / 3600,
        math.radians(s["alpha_deg"]),
        math.radians(s["beta_deg"]),
    )


def test_on_the_fmu_zero_wind_frame_is_the_wind_axes_of_alpha_beta() -> None:
    for s in _aerosonde_samples({})[::40]:
        vg, R_B, _, alpha, beta = _arrays(s)
        np.testing.assert_allclose(R_B.T @ wind_frame(vg, R_B), wind_to_body(alpha, beta),
                                   atol=1e-9)  # fmt: skip


def test_on_the_fmu_the_estimator_matches_its_wind_output() -> None:
    kt = 3600 / 1852
    for s in _aerosonde_samples({"wind_n_kt": 2.0 * kt, "wind_e_kt": 5.0 * kt})[::40]:
        vg, R_B, va, alpha, beta = _arrays(s)
        own = np.array([s["wind_est_n_kt"], s["wind_est_e_kt"], s["wind_est_d_kt"]]) / kt
        np.testing.assert_allclose(estimate_wind(vg, va, alpha, beta, R_B), own, atol=1e-9)
        np.testing.assert_allclose(own, [2.0, 5.0, 0.0], atol=1e-9)


def test_a_missing_adapter_signal_is_a_clear_error() -> None:
    from fmpy import read_model_description

    from analysis.engines.adapters import VendorAdapter
    from analysis.errors import FMUError
    from analysis.fmu.build import ensure_fmu
    from analysis.missions.model import Adapter

    md = read_model_description(str(ensure_fmu("Aerosonde", "2.0")))
    ins = [v.name for v in md.modelVariables if v.causality == "input"]
    outs = [v.name for v in md.modelVariables if v.causality == "output"]
    mapping = {"q_cmd": ("cmd_pitch_rate_dps", None), "r_cmd": ("cmd_yaw_rate_dps", None)}
    with pytest.raises(FMUError, match=r"needs 'v_cmd'.*\[vehicles.mapping\]"):
        VendorAdapter(Adapter(), mapping, md, ins, outs, ["a"], (18.0, 32.0))

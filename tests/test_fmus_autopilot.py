"""Autopilot and UAV FMUs: step responses against python-control, saturation, ME vs CS."""

from __future__ import annotations

from pathlib import Path

import control
import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.validation import validate_fmu

from analysis.fmu.build import ensure_fmu

VERSIONS = ("2.0", "3.0")


@pytest.fixture(scope="session", params=VERSIONS)
def autopilot_fmu(request) -> Path:
    return ensure_fmu("Autopilot", request.param)


@pytest.fixture(scope="session", params=VERSIONS)
def uav_fmu(request) -> Path:
    return ensure_fmu("UAV", request.param)


def test_autopilot_and_uav_fmus_pass_fmpy_validation(autopilot_fmu, uav_fmu):
    assert validate_fmu(str(autopilot_fmu)) == []
    assert validate_fmu(str(uav_fmu)) == []


def _second_order_step(wn: float, zeta: float, t: np.ndarray) -> np.ndarray:
    sys = control.tf([wn**2], [1.0, 2.0 * zeta * wn, wn**2])
    return control.step_response(sys, t).outputs


# (wn, zeta): under-, critically and over-damped channels
CASES = [(3.0, 0.8), (1.5, 1.0), (0.5, 1.7)]


@pytest.mark.parametrize(("wn", "zeta"), CASES)
def test_cs_step_response_equals_python_control_second_order(autopilot_fmu, wn, zeta):
    # q_cmd = 0.2 rad/s (inside the 0.3 limit) from rest; exact discretization => samples equal
    # the continuous step response of wn^2 / (s^2 + 2 zeta wn s + wn^2).
    step = 0.2
    res = simulate_fmu(
        str(autopilot_fmu),
        fmi_type="CoSimulation",
        start_values={"q_cmd": step, "wn_q": wn, "zeta_q": zeta},
        stop_time=20.0,
        output_interval=0.05,
        output=["q", "q_c"],
    )
    t = res["time"]
    expected = step * _second_order_step(wn, zeta, t)
    np.testing.assert_allclose(res["q"], expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(res["q_c"], step)


@pytest.mark.parametrize(("wn", "zeta"), CASES[:2])
def test_me_step_response_matches_python_control_within_cvode_tolerance(autopilot_fmu, wn, zeta):
    res = simulate_fmu(
        str(autopilot_fmu),
        fmi_type="ModelExchange",
        start_values={"r_cmd": -0.25, "wn_r": wn, "zeta_r": zeta},
        stop_time=20.0,
        output_interval=0.05,
        relative_tolerance=1e-9,
        output=["r"],
    )
    expected = -0.25 * _second_order_step(wn, zeta, res["time"])
    np.testing.assert_allclose(res["r"], expected, rtol=0, atol=1e-7)  # measured ~1e-8


def test_commands_are_saturated_to_rate_and_speed_limits(autopilot_fmu):
    # q_cmd = 1 rad/s is cut to the default 0.3 rad/s limit; v_cmd = 40 m/s to v_max = 32 m/s,
    # starting from v0 = 20 m/s, so v - 20 is (32 - 20) times the unit step response.
    res = simulate_fmu(
        str(autopilot_fmu),
        fmi_type="CoSimulation",
        start_values={"q_cmd": 1.0, "r_cmd": -1.0, "v_cmd": 40.0},
        stop_time=30.0,
        output_interval=0.1,
        output=["q", "r", "v", "q_c", "r_c", "v_c"],
    )
    np.testing.assert_allclose(res["q_c"], 0.3)
    np.testing.assert_allclose(res["r_c"], -0.3)
    np.testing.assert_allclose(res["v_c"], 32.0)
    t = res["time"]
    np.testing.assert_allclose(res["q"], 0.3 * _second_order_step(3.0, 0.8, t), atol=1e-12)
    np.testing.assert_allclose(res["v"], 20.0 + 12.0 * _second_order_step(0.5, 0.9, t), atol=1e-12)
    low = simulate_fmu(
        str(autopilot_fmu),
        fmi_type="CoSimulation",
        start_values={"v_cmd": 5.0},
        stop_time=1.0,
        output=["v_c"],
    )
    np.testing.assert_allclose(low["v_c"], 18.0)


def test_uav_fmu_autopilot_part_is_exact_in_cs(uav_fmu):
    res = simulate_fmu(
        str(uav_fmu),
        fmi_type="CoSimulation",
        start_values={"r_cmd": 0.1, "v_cmd": 25.0},
        stop_time=20.0,
        output_interval=0.1,
        output=["r", "v"],
    )
    t = res["time"]
    np.testing.assert_allclose(res["r"], 0.1 * _second_order_step(1.5, 0.8, t), atol=1e-12)
    np.testing.assert_allclose(res["v"], 20.0 + 5.0 * _second_order_step(0.5, 0.9, t), atol=1e-12)


def test_uav_me_with_cvode_and_cs_agree(uav_fmu):
    # a climbing turn with a speed change and wind: every output of ME (CVode) and CS (exact
    # autopilot + RK4 kinematics, dt = 0.01 s) agree to the integrator tolerances
    names = ["x", "y", "z", "vx", "vy", "vz", "qw", "qx", "qy", "qz", "q", "r", "v"]
    start = {"q_cmd": 0.02, "r_cmd": 0.12, "v_cmd": 26.0, "p_cmd": 0.05, "wind_n": 4.0}
    kw = dict(start_values=start, stop_time=60.0, output_interval=0.5, output=names)
    cs = simulate_fmu(str(uav_fmu), fmi_type="CoSimulation", **kw)
    me = simulate_fmu(str(uav_fmu), fmi_type="ModelExchange", relative_tolerance=1e-10, **kw)
    # measured: |dx| ~ 1e-6 m over 60 s (1.5 km), |dv| ~ 1e-8 m/s, |dq| ~ 1e-10
    tol = {"x": 1e-5, "y": 1e-5, "z": 1e-5, "vx": 1e-7, "vy": 1e-7, "vz": 1e-7, "v": 1e-7}
    for name in names:
        atol = tol.get(name, 1e-8)
        np.testing.assert_allclose(me[name], cs[name], rtol=0, atol=atol, err_msg=name)

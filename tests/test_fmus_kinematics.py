"""UAVKinematics FMUs (FMI 2.0 and 3.0) against closed forms of the kinematic model (3.10)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.validation import validate_fmu

from analysis.fmu.build import ensure_fmu

VERSIONS = ("2.0", "3.0")


@pytest.fixture(scope="session", params=VERSIONS)
def kinematics_fmu(request) -> Path:
    return ensure_fmu("UAVKinematics", request.param)


def test_kinematics_fmu_passes_fmpy_validation(kinematics_fmu):
    assert validate_fmu(str(kinematics_fmu)) == []


def _turn(fmu: Path, fmi_type: str, v: float, r: float, t_end: float, **kw) -> np.ndarray:
    return simulate_fmu(
        str(fmu),
        fmi_type=fmi_type,
        start_values={"v": v, "r": r, "z0": -300.0},
        stop_time=t_end,
        output_interval=0.05,
        output=["x", "y", "z", "vx", "vy", "R11", "R21", "groundspeed"],
        **kw,
    )


@pytest.mark.parametrize("fmi_type", ["CoSimulation", "ModelExchange"])
def test_constant_turn_is_circle_of_radius_v_over_r_with_period_2pi_over_r(
    kinematics_fmu, fmi_type
):
    # (3.10) with omega = [0, 0, r], level start heading north: a right turn about the centre
    # (0, v/r) of radius v/r; after one period 2 pi / r the vehicle is back at the origin.
    v, r = 20.0, 0.1
    period = 2 * math.pi / r
    kw = {"relative_tolerance": 1e-10} if fmi_type == "ModelExchange" else {}
    res = _turn(kinematics_fmu, fmi_type, v, r, period, **kw)
    radius = np.hypot(res["x"], res["y"] - v / r)
    tol = 1e-12 if fmi_type == "CoSimulation" else 1e-8  # measured: ~1e-15, ~1.6e-9
    assert np.max(np.abs(radius - v / r)) < tol * v / r
    t = res["time"]
    np.testing.assert_allclose(res["x"], v / r * np.sin(r * t), atol=tol * v / r)
    np.testing.assert_allclose(res["y"], v / r * (1 - np.cos(r * t)), atol=tol * v / r)
    assert abs(res["x"][-1]) < tol * v / r and abs(res["y"][-1]) < tol * v / r
    np.testing.assert_allclose(res["z"], -300.0, atol=1e-12)
    np.testing.assert_allclose(res["groundspeed"], v, rtol=1e-12)


@pytest.mark.parametrize("fmi_type", ["CoSimulation", "ModelExchange"])
def test_climb_at_constant_flight_path_angle_is_straight_line(kinematics_fmu, fmi_type):
    # omega = 0, initial flight-path angle gamma0 and heading psi0: p(t) = p0 + v t w1 with
    # w1 = [cos g cos psi, cos g sin psi, -sin g] (NED, climbing => z decreases)
    v, gamma, psi = 22.0, np.deg2rad(6.0), np.deg2rad(40.0)
    res = simulate_fmu(
        str(kinematics_fmu),
        fmi_type=fmi_type,
        start_values={"v": v, "gamma0": gamma, "psi0": psi, "x0": 100.0, "z0": -200.0},
        stop_time=120.0,
        output_interval=1.0,
        output=["x", "y", "z", "vz", "R31"],
        **({"relative_tolerance": 1e-10} if fmi_type == "ModelExchange" else {}),
    )
    t = res["time"]
    tol = 1e-9 if fmi_type == "CoSimulation" else 1e-6
    np.testing.assert_allclose(res["x"], 100 + v * t * np.cos(gamma) * np.cos(psi), atol=tol)
    np.testing.assert_allclose(res["y"], v * t * np.cos(gamma) * np.sin(psi), atol=tol)
    np.testing.assert_allclose(res["z"], -200 - v * t * np.sin(gamma), atol=tol)
    np.testing.assert_allclose(res["vz"], -v * np.sin(gamma), atol=1e-12)
    np.testing.assert_allclose(res["R31"], -np.sin(gamma), atol=1e-12)


def test_wind_makes_groundspeed_differ_from_airspeed(kinematics_fmu):
    # heading east at 20 m/s airspeed in a 5 m/s north wind: ground velocity (5, 20, 0)
    res = simulate_fmu(
        str(kinematics_fmu),
        fmi_type="CoSimulation",
        start_values={"v": 20.0, "psi0": np.pi / 2, "wind_n": 5.0},
        stop_time=10.0,
        output=["x", "y", "vx", "vy", "groundspeed"],
    )
    np.testing.assert_allclose(res["groundspeed"], np.hypot(20.0, 5.0), rtol=1e-12)
    np.testing.assert_allclose(res["vx"], 5.0, atol=1e-12)
    np.testing.assert_allclose(res["x"][-1], 50.0, rtol=1e-12)
    np.testing.assert_allclose(res["y"][-1], 200.0, rtol=1e-12)


def test_one_hour_flight_keeps_attitude_orthonormal_and_outputs_finite():
    # combined UAV in CS, 1 h of time-varying commands in all channels and a varying wind
    fmu = ensure_fmu("UAV", "2.0")
    t = np.arange(0.0, 3600.0 + 1.0, 1.0)
    signals = np.zeros(
        t.size,
        dtype=[(n, float) for n in ("time", "p_cmd", "q_cmd", "r_cmd", "v_cmd", "wind_e")],
    )
    signals["time"] = t
    signals["p_cmd"] = 0.2 * np.sin(0.05 * t)
    signals["q_cmd"] = 0.25 * np.sin(0.013 * t + 0.3)
    signals["r_cmd"] = 0.4 * np.sin(0.021 * t)
    signals["v_cmd"] = 25.0 + 10.0 * np.sin(0.002 * t)
    signals["wind_e"] = 6.0 * np.cos(0.001 * t)
    names = [f"R{i}{j}" for i in (1, 2, 3) for j in (1, 2, 3)]
    res = simulate_fmu(
        str(fmu),
        fmi_type="CoSimulation",
        input=signals,
        stop_time=3600.0,
        output_interval=0.1,
        output=[*names, "x", "y", "z", "qw", "qx", "qy", "qz", "q", "r", "v"],
    )
    assert res["time"][-1] == pytest.approx(3600.0)
    for name in res.dtype.names:
        assert np.all(np.isfinite(res[name])), name
    R = np.stack([res[n] for n in names], axis=-1).reshape(-1, 3, 3)
    err = np.abs(R @ np.swapaxes(R, 1, 2) - np.eye(3)).max()
    assert err < 1e-9
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-9)
    quat_norm = np.sqrt(res["qw"] ** 2 + res["qx"] ** 2 + res["qy"] ** 2 + res["qz"] ** 2)
    np.testing.assert_allclose(quat_norm, 1.0, atol=1e-12)
    # the saturations held for the whole flight
    assert np.abs(res["q"]).max() < 0.3 * 1.05 and np.abs(res["r"]).max() < 0.3 * 1.05
    assert 18.0 * 0.98 < res["v"].min() and res["v"].max() < 32.0 * 1.02

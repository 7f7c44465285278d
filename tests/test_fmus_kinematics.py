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
    tol = 1e-9 if fmi_type == "CoSimulation" else 1e-4
    assert np.max(np.abs(radius - v / r)) < tol * v / r
    t = res["time"]
    np.testing.assert_allclose(res["x"], v / r * np.sin(r * t), atol=tol * v / r)
    np.testing.assert_allclose(res["y"], v / r * (1 - np.cos(r * t)), atol=tol * v / r)
    assert abs(res["x"][-1]) < tol * v / r and abs(res["y"][-1]) < tol * v / r
    np.testing.assert_allclose(res["z"], -300.0, atol=1e-12)
    np.testing.assert_allclose(res["groundspeed"], v, rtol=1e-12)

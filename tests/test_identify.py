"""`fleetcert fmus identify` (analysis/fmu/identify.py): the exact ZOH response agrees with an
independent state recursion, the fit recovers the built-in UAV FMU's channel dynamics
(models/UAV/model.toml) and synthetic models, and the loop properties match closed forms."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
from scipy.linalg import expm

from analysis.errors import FMUError
from analysis.fmu.build import ensure_fmu, load_model
from analysis.fmu.identify import (
    bandwidth,
    fit_second_order,
    identify,
    loop_properties,
    response_sensitivities,
    second_order_response,
)

TOLERANCE = 1e-3
"""Relative tolerance on the recovered wn and zeta (the UAV channels are exactly second order)."""


def _state_recursion(u, dt, gain, wn, zeta, lead):
    """x[k+1] = Phi x[k] + Gamma u[k], y = K wn^2 (x1 + T_z x2), Phi and Gamma from the matrix
    exponential of [[A, b], [0, 0]] dt (Van Loan): independent of zoh_second_order."""
    m = np.zeros((3, 3))
    m[:2, :2] = [[0.0, 1.0], [-wn * wn, -2.0 * zeta * wn]]
    m[1, 2] = 1.0
    e = expm(m * dt)
    x, y = np.zeros(2), [0.0]
    for uk in u:
        x = e[:2, :2] @ x + e[:2, 2] * uk
        y.append(gain * wn * wn * (x[0] + lead * x[1]))
    return np.array(y)


@pytest.mark.parametrize("zeta", [0.02, 0.5, 1.0 - 1e-9, 1.0, 1.0 + 1e-7, 2.0, 5.0])
@pytest.mark.parametrize("wn, lead", [(0.3, 0.0), (3.0, 0.25), (23.0, -0.1), (150.0, 0.02)])
def test_response_matches_the_state_recursion(wn: float, zeta: float, lead: float) -> None:
    u = np.r_[np.zeros(50), np.ones(400), -np.ones(300)]
    ref = _state_recursion(u, 0.01, 1.2, wn, zeta, lead)
    y = second_order_response(u, 0.01, 1.2, wn, zeta, lead)
    assert np.max(np.abs(y - ref)) <= 1e-10 * np.max(np.abs(ref))


@pytest.mark.parametrize(
    "params", [(1.2, 3.0, 0.5, 0.25), (0.9, 20.0, 0.1, 0.0), (1.0, 1.0, 2.0, -0.3)]
)
def test_sensitivities_match_differences_of_the_response(params: tuple[float, ...]) -> None:
    u = np.r_[np.zeros(50), np.ones(300), -np.ones(300)]
    gain, wn, zeta, lead = params
    theta = np.array([gain, math.log(wn), zeta, lead])

    def y(t: np.ndarray) -> np.ndarray:
        return second_order_response(u, 0.01, t[0], math.exp(t[1]), t[2], t[3])

    jac = response_sensitivities(u, 0.01, *params)
    for i in range(4):
        step = np.zeros(4)
        step[i] = 1e-5
        column = (y(theta + step) - y(theta - step)) / 2e-5
        assert np.max(np.abs(jac[:, i] - column)) <= 1e-6 * np.max(np.abs(column)) + 1e-12


def test_identify_recovers_the_builtin_uav_channels() -> None:
    spec = load_model("UAV")
    start = {v.name: v.start for v in spec.variables}
    models = identify(ensure_fmu("UAV", "2.0"), dt=0.02)
    assert [(m.channel, m.structure) for m in models] == [
        (c, s) for c in "qrv" for s in ("second-order", "second-order+zero")
    ]
    for m in models:
        assert m.wn == pytest.approx(start[f"wn_{m.channel}"], rel=TOLERANCE)
        assert m.zeta == pytest.approx(start[f"zeta_{m.channel}"], rel=TOLERANCE)
        assert m.gain == pytest.approx(1.0, rel=TOLERANCE)
        assert abs(m.lead) < 1e-3 / m.wn  # no zero to find
        assert m.nrmse < 1e-3 and m.at_bound == ()
        assert "wn =" in m.format()


def test_identify_names_a_bad_structure() -> None:
    with pytest.raises(FMUError, match="structure 'third-order'"):
        identify("unused.fmu", structures=("third-order",))


def test_loop_properties_match_the_closed_forms() -> None:
    wn, zeta = 3.0, 0.8
    bw, gm, pm, wc = loop_properties(1.0, wn, zeta)
    # |G(j bw)| = -3 dB for G = wn^2 / (s^2 + 2 zeta wn s + wn^2)
    a, g2 = 1 - 2 * zeta**2, 10 ** (-3 / 10)
    assert bw == pytest.approx(wn * math.sqrt(a + math.sqrt(a * a - 1 + 1 / g2)), rel=1e-6)
    # L = wn^2 / (s (s + 2 zeta wn)): |L(j wc)| = 1, PM = 90 deg - atan(wc / (2 zeta wn))
    assert wc * math.sqrt(wc**2 + 4 * zeta**2 * wn**2) == pytest.approx(wn**2, rel=1e-6)
    assert pm == pytest.approx(90 - math.degrees(math.atan(wc / (2 * zeta * wn))), rel=1e-6)
    assert math.isinf(gm)


@pytest.mark.parametrize(
    "wn, zeta, lead", [(2.4, 0.79, 1.26), (14.0, 0.28, 0.23), (1.0, 2.0, -0.5)]
)
def test_bandwidth_with_a_zero_is_the_minus_3_db_frequency(wn, zeta, lead) -> None:
    G = control.tf([0.9 * wn * wn * lead, 0.9 * wn * wn], [1.0, 2 * zeta * wn, wn * wn])
    w = np.logspace(-3, 3, 20001)
    mag = np.abs(np.squeeze(control.frequency_response(G, w).complex)) / 0.9
    below = w[mag < 10 ** (-3 / 20)]
    bw = bandwidth(wn, zeta, lead)
    assert below[0] == pytest.approx(bw, rel=1e-3)
    assert abs(G(1j * bw)) / 0.9 == pytest.approx(10 ** (-3 / 20), rel=1e-3)


@pytest.mark.parametrize(
    "zero, truth", [(False, (0.9, 2.0, 0.4, 0.0)), (True, (0.9, 2.0, 0.4, 0.3))]
)
def test_fit_on_synthetic_noisy_data(zero: bool, truth: tuple[float, ...]) -> None:
    rng = np.random.default_rng(0)
    dt = 0.02
    u = np.r_[np.zeros(25), np.full(400, 0.1)]
    y = second_order_response(u, dt, *truth)
    params, nrmse, edge = fit_second_order([(u, y + rng.normal(0, 1e-3, y.shape))], dt, zero)
    assert params == pytest.approx(truth, rel=0.02, abs=0.01)
    assert 0 < nrmse < 0.05 and edge == ()


def test_a_zero_the_second_order_structure_cannot_fit_shows_in_its_nrmse() -> None:
    dt = 0.01
    u = np.r_[np.zeros(50), np.full(600, 0.05)]
    y = second_order_response(u, dt, 1.0, 10.0, 0.3, 0.3)  # overshoot beyond 100 %
    _, plain, _ = fit_second_order([(u, y)], dt)
    params, with_zero, _ = fit_second_order([(u, y)], dt, zero=True)
    assert plain > 0.05 and with_zero < 1e-6
    assert params == pytest.approx((1.0, 10.0, 0.3, 0.3), rel=1e-4)

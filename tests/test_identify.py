"""`fleetcert fmus identify` (analysis/fmu/identify.py): the fit recovers the built-in UAV
FMU's channel dynamics (models/UAV/model.toml) and the loop properties match closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest

from analysis.fmu.build import ensure_fmu, load_model
from analysis.fmu.identify import (
    fit_second_order,
    identify,
    loop_properties,
    second_order_response,
)

TOLERANCE = 1e-3
"""Relative tolerance on the recovered wn and zeta (the UAV channels are exactly second order)."""


def test_identify_recovers_the_builtin_uav_channels() -> None:
    spec = load_model("UAV")
    start = {v.name: v.start for v in spec.variables}
    models = {m.channel: m for m in identify(ensure_fmu("UAV", "2.0"), dt=0.02)}
    for ch in ("q", "r", "v"):
        m = models[ch]
        assert m.wn == pytest.approx(start[f"wn_{ch}"], rel=TOLERANCE)
        assert m.zeta == pytest.approx(start[f"zeta_{ch}"], rel=TOLERANCE)
        assert m.gain == pytest.approx(1.0, rel=TOLERANCE)
        assert m.nrmse < 1e-3
        assert "wn =" in m.format()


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


def test_fit_on_synthetic_noisy_data() -> None:
    rng = np.random.default_rng(0)
    dt = 0.02
    u = np.r_[np.zeros(25), np.full(400, 0.1)]
    y = second_order_response(u, dt, 0.9, 2.0, 0.4)
    gain, wn, zeta, nrmse = fit_second_order([(u, y + rng.normal(0, 1e-3, y.shape))], dt)
    assert (gain, wn, zeta) == pytest.approx((0.9, 2.0, 0.4), rel=0.02)
    assert 0 < nrmse < 0.05

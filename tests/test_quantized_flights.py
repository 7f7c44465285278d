"""Section 5.2: the sequential auto-landing flown with quantized coordination states, the
partially quantized law (5.1) against the fully quantized law (5.9), Delta = 1 s (admissible by
(5.5) and (5.12)) and Delta = 5 s (admissible by neither); and the "zero-speed" equilibrium
(5.7) of Corollary 1 flown with speed saturation removed."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from analysis.certify import zero_speed_equilibria
from analysis.engines.results import read_results
from analysis.engines.simulate import simulate
from analysis.guidance.coordination import consensus_term, quantize
from analysis.missions import load_mission
from analysis.missions.model import Quantizer
from analysis.network import laplacian

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_quantizer_is_the_uniform_midtread_quantizer_of_chapter_5():
    D = 1.5
    for phi, q in [(0.0, 0.0), (0.74, 0.0), (0.76, 1.5), (-0.76, -1.5), (2.24, 1.5), (2.26, 3.0)]:
        assert quantize(phi, D) == pytest.approx(q)


def test_consensus_terms_of_eqs_4_4_5_1_and_5_9():
    L = laplacian(3, [(0, 1), (1, 2)])
    xi = np.array([0.3, 1.2, 2.9])
    q = np.array([quantize(x, 1.0) for x in xi])  # [0, 1, 3]
    A, deg = np.diag(np.diag(L)) - L, np.diag(L)
    for i in range(3):
        assert consensus_term(L[i], xi, i, 0, 1.0) == pytest.approx((L @ xi)[i])
        assert consensus_term(L[i], xi, i, 1, 1.0) == pytest.approx(deg[i] * xi[i] - A[i] @ q)
        assert consensus_term(L[i], xi, i, 2, 1.0) == pytest.approx((L @ q)[i])


def _total_variation(r) -> float:
    return float(sum(np.abs(np.diff(r.vehicle[n]["v_cmd"])).sum() for n in r.vehicles))


@pytest.mark.parametrize("Delta", [1.0, 5.0])
def test_fig_5_1_to_5_4_full_quantization_gives_the_smoother_speed_command(tmp_path, Delta):
    m = load_mission(EXAMPLES / "sequential_landing.toml")
    m = replace(m, simulation=replace(m.simulation, t_final=100.0))
    out = {}
    for law in ("partial", "full"):
        run = simulate(replace(m, quantizer=Quantizer(Delta, law)), engine="fmu",
                       output=tmp_path / f"{law}.npz")  # fmt: skip
        assert run.result.completed
        r = read_results(run.output)
        xi = np.stack([r.vehicle[n]["xi"] for n in r.vehicles])
        out[law] = (_total_variation(r), np.ptp(xi[:, r.time > 90.0], axis=0).max())
    assert out["full"][0] < out["partial"][0]  # smoother speed commands with (5.9)
    for law in out:  # both reach practical agreement
        assert out[law][1] < (0.5 if Delta == 1.0 else 1.5)


def test_corollary_1_the_partially_quantized_law_settles_at_the_zero_speed_point_5_7(tmp_path):
    """examples/zero_speed_equilibrium.toml (batch engine): the flown state reaches the (5.7)
    point the certificate predicts. Tolerances after 150 s: followers (virtual, xi_dot =
    u_coord) 1e-2 s and chi_I 2e-3 (slowest mode e^(-0.05 t), about 5e-3 s left); the leader
    airframe 0.05 s, its overshoot from the speed lag (~0.03 s) plus its creep at v_min =
    0.001 m/s (5e-5 s/s)."""
    m = load_mission(EXAMPLES / "zero_speed_equilibrium.toml")
    assert m.quantizer is not None and m.gains.k_P is not None
    L = laplacian(m.n, m.network.topologies[0])
    eq = zero_speed_equilibria(L, 1, m.gains.k_P, m.quantizer.Delta, k_I=m.gains.k_I)
    assert eq.holds and eq.attracted  # (5.6) holds and Proposition 1's local attraction
    np.testing.assert_allclose(eq.xi, [10.0, 0.0, 0.0])
    run = simulate(m, engine="batch", output=tmp_path / "zero_speed.npz")
    assert run.result.completed
    r = read_results(run.output)
    xi = np.stack([r.vehicle[n]["xi"] for n in r.vehicles])
    chi = np.stack([r.vehicle[n]["chi_I"] for n in r.vehicles])[1:]
    assert np.abs(xi).max() < m.quantizer.Delta / 2  # one quantization cell all along: q = 0
    assert chi.min() < -0.1  # the followers' integral states pass through negative values
    assert abs(xi[0, -1] - eq.xi[0]) < 0.05
    np.testing.assert_allclose(xi[1:, -1], eq.xi[1:], atol=1e-2)
    np.testing.assert_allclose(chi[:, -1], eq.chi, atol=2e-3)
    assert r.vehicle["uav1"]["v"][-1] < 0.01  # the leader has stopped: a zero-speed point

"""Section 5.2: the sequential auto-landing flown with quantized coordination states, the
partially quantized law (5.1) against the fully quantized law (5.9), Delta = 1 s (admissible by
(5.5) and (5.12)) and Delta = 5 s (admissible by neither)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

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

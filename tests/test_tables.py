"""The guidance's path tables (analysis.engines.tables) against the exact paths: cubic
Hermite positions and frames between nodes 0.5 m apart, linear k1, k2, and the straight
extensions beyond the ends."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from analysis.engines.fleet import fleet_from_mission
from analysis.engines.tables import _cell, _hermite, coordination_state, desired_speed, sample_paths
from analysis.missions import load_mission

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_lookups_reproduce_the_exact_paths_between_the_nodes():
    """Single paths of the simultaneous-arrival mission (lines and arcs): the Hermite error
    bound h^4 max|p''''| / 384 is about 1e-13 m at h = 0.5 m and kappa <= 0.01 1/m, so 1e-9
    is a round-off tolerance; k1, k2 are exact away from the junctions of the segments."""
    mission = load_mission(EXAMPLES / "simultaneous_arrival.toml")
    fleet = fleet_from_mission(mission)
    T = fleet.setup.tables_tuple
    rng = np.random.default_rng(3)
    ell = np.stack([rng.uniform(0.0, p.length, 400) for p in mission.paths], axis=1)
    P, F, K, _ = sample_paths(T, ell)
    for i, path in enumerate(mission.paths):
        np.testing.assert_allclose(P[:, i], path.position(ell[:, i]), rtol=0, atol=1e-9)
        np.testing.assert_allclose(F[:, i], path.frame(ell[:, i]), rtol=0, atol=1e-9)
        k1, k2 = path.k1k2(ell[:, i])
        exact = np.abs(K[:, i, 0] - k1) < 1e-12
        assert exact.mean() > 0.97  # only cells astride a junction interpolate across it
        np.testing.assert_allclose(np.abs(K[:, i, 1]), np.abs(k2), atol=1e-12)


def test_beyond_the_ends_the_paths_continue_straight():
    mission = load_mission(EXAMPLES / "simultaneous_arrival.toml")
    fleet = fleet_from_mission(mission)
    T = fleet.setup.tables_tuple
    lengths = np.array([p.length for p in mission.paths])
    ell = np.stack([-np.full(3, 40.0), lengths + 25.0])
    P, F, K, _ = sample_paths(T, ell)
    for i, path in enumerate(mission.paths):
        start, end = path.position(np.array([0.0, path.length]))
        t0, t1 = path.frame(np.array([0.0, path.length]))[:, :, 0]
        np.testing.assert_allclose(P[0, i], start - 40.0 * t0, atol=1e-9)
        np.testing.assert_allclose(P[1, i], end + 25.0 * t1, atol=1e-9)
        assert K[0, i].tolist() == [0.0, 0.0] and K[1, i].tolist() == [0.0, 0.0]


def test_xi_is_the_hermite_interpolant_with_slopes_one_over_v_d_appendix_b1():
    """d xi / d ell = 1 / v_d(xi) (Appendix B.1): the slopes tabulated at the nodes are those
    of desired_speed, and xi between the nodes is the Hermite interpolant with them."""
    fleet = fleet_from_mission(load_mission(EXAMPLES / "chapter6_campaign.toml"))
    T, tables = fleet.setup.tables_tuple, fleet.setup.tables
    rng = np.random.default_rng(5)
    for i in range(fleet.n):
        h, count = float(tables.h[i]), int(tables.count[i])
        for ell in rng.uniform(0.0, float(tables.length[i]), 200):
            j, s = _cell(h, count, ell)
            x0, x1 = tables.xi[i, j], tables.xi[i, j + 1]
            d0, d1 = 1.0 / desired_speed(T, i, x0), 1.0 / desired_speed(T, i, x1)
            assert (T[13][i, j], T[13][i, j + 1]) == (d0, d1)
            assert coordination_state(T, i, ell) == _hermite(x0, d0, x1, d1, s, h)

"""analysis.engines.follow: the path-following half of the tick on lanes gives every
configuration the bits of the scalar kernels (path_point, coordination_state, the law
(3.1)-(3.2)) evaluated configuration by configuration: for any number of configurations,
before the start of the path, on it and past its end, for a flying or a virtual vehicle."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from numba import njit
from numba.core.errors import TypingError

from analysis.engines.fleet import fleet_from_mission
from analysis.engines.follow import (
    CHI,
    E_R,
    ELL,
    ELL_DOT,
    P_F,
    PSI,
    Q_C,
    Q_CMD,
    R_C,
    R_CMD,
    TARGET,
    V_C,
    XI,
    _follow_lanes,
    follow_rows,
)
from analysis.engines.signals import SIGNALS
from analysis.engines.tables import sample_paths
from analysis.guidance.path_following import velocity_frame
from analysis.missions import load_mission

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
WRITTEN = sorted({ELL, ELL_DOT, *range(TARGET, TARGET + 3), *range(P_F, P_F + 3), E_R, E_R + 1,
                  PSI, XI, CHI, Q_C, R_C, V_C, Q_CMD, R_CMD})  # fmt: skip


@njit
def _lanes(T, i, virtual, g, ell, xiv, chi, pos, R, v, sig):
    _follow_lanes(T, i, virtual, g, ell, xiv, chi, pos, R, v, sig)


def _state(fleet, B: int, seed: int):
    """B configurations of every vehicle: targets spread over the whole path, 30 m before its
    start and 30 m past its end; positions up to 40 m off the target, attitudes and speeds
    dispersed."""
    rng = np.random.default_rng(seed)
    tables, n = fleet.setup.tables, fleet.n
    ell = rng.uniform(-30.0, tables.length + 30.0, (B, n))
    ell[0], ell[-1] = -30.0, tables.length + 30.0  # both extensions (one row if B = 1)
    ell[B // 2] = 0.0
    P = sample_paths(fleet.setup.tables_tuple, ell)[0]
    pos = P + rng.normal(scale=15.0, size=(B, n, 3))
    R = np.ascontiguousarray(velocity_frame(rng.uniform(-np.pi, np.pi, (B, n)),
                                            rng.uniform(-0.3, 0.3, (B, n))))  # fmt: skip
    v = rng.uniform(18.0, 32.0, (B, n))
    xiv, chi = rng.uniform(0.0, 60.0, (B, n)), rng.uniform(0.8, 1.2, (B, n))
    return ell, xiv, chi, pos, R, v


@pytest.mark.parametrize("B", [1, 7, 8, 13, 64])
@pytest.mark.parametrize("virtual", [False, True])
def test_lanes_give_the_bits_of_the_scalar_kernels(B: int, virtual: bool):
    fleet = fleet_from_mission(load_mission(EXAMPLES / "chapter6_campaign.toml"))
    T, g = fleet.setup.tables_tuple, fleet.setup.gains(fleet.dt)
    args = _state(fleet, B, seed=B)
    rows = np.full((B, fleet.n, len(SIGNALS)), np.nan)
    lanes = rows.copy()
    for i in range(fleet.n):
        follow_rows(T, i, virtual, g, *args, rows)
        _lanes(T, i, virtual, g, *args, lanes)
    assert np.isfinite(rows[..., WRITTEN]).all()
    assert rows[..., WRITTEN].tobytes() == lanes[..., WRITTEN].tobytes()
    if virtual:  # Remark 12: the virtual vehicle's own xi
        assert np.array_equal(lanes[..., XI], args[1])
    rate = g[7]  # the rate commands sent: (3.2) saturated at the rate limit
    assert np.array_equal(lanes[..., Q_CMD], np.clip(lanes[..., Q_C], -rate, rate))
    assert np.array_equal(lanes[..., R_CMD], np.clip(lanes[..., R_C], -rate, rate))


def test_only_c_contiguous_float64_arrays_are_taken():
    fleet = fleet_from_mission(load_mission(EXAMPLES / "chapter6_campaign.toml"))
    T, g = fleet.setup.tables_tuple, fleet.setup.gains(fleet.dt)
    ell, xiv, chi, pos, R, v = _state(fleet, 8, seed=1)
    sig = np.zeros((8, fleet.n, len(SIGNALS)))
    with pytest.raises(TypingError, match="C-contiguous float64"):
        _lanes(T, 0, False, g, np.asfortranarray(ell), xiv, chi, pos, R, v, sig)

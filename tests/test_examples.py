"""The example missions reproduce the path lengths, arrival times and clearances of the thesis."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from analysis import timing
from analysis.mission_feasibility import mission_chains, mission_feasibility
from analysis.missions import load_mission

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"

# Path lengths stated in the thesis (m): Sec. 3.3, Sec. 4.4.1, Sec. 4.4.2.
THESIS_LENGTHS = {
    "single_uav": [2998.5],
    "simultaneous_arrival": [2084.8, 1806.4, 2221.0],
    "sequential_landing": [1609.0, 1962.7, 2836.7],
}


@pytest.fixture(scope="module")
def missions() -> dict:
    names = [*THESIS_LENGTHS, "road_search"]
    return {n: load_mission(EXAMPLES / f"{n}.toml") for n in names}


def test_every_example_loads_and_passes_its_checks(missions: dict) -> None:
    for name, m in missions.items():
        rep = mission_feasibility(m)
        failed = [c.name for v in rep.vehicles for c in v.checks if not c.ok]
        assert rep.ok, f"{name}: {failed}"


@pytest.mark.parametrize("name", sorted(THESIS_LENGTHS))
def test_path_lengths_match_the_thesis(missions: dict, name: str) -> None:
    lengths = [p.length for p in missions[name].paths]
    assert lengths == pytest.approx(THESIS_LENGTHS[name], abs=0.05)


def test_fig_3_4_path_climbs_from_200_to_400_m_left_then_right(missions: dict) -> None:
    p = missions["single_uav"].paths[0]
    h = -p.position(np.array([0.0, p.length]))[:, 2]
    assert h == pytest.approx([200.0, 400.0], abs=1e-6)
    ell = np.linspace(0.0, p.length, 4001)
    gamma = p.flight_path_angle(ell)
    assert np.ptp(gamma) < 1e-6 and gamma[0] > 0  # climbs steadily
    # heading change sign along the path: left (negative) first, then right (positive)
    t = p.tangent(ell)
    psi = np.unwrap(np.arctan2(t[:, 1], t[:, 0]))
    turning = np.sign(np.diff(psi))[np.abs(np.diff(psi)) > 1e-6]
    changes = turning[np.flatnonzero(np.diff(turning)) + 1]
    assert turning[0] < 0 and list(changes) == [1.0]


def test_sec_4_4_1_arrival_at_85_s_at_20_m_s_with_125_m_clearance(missions: dict) -> None:
    m = missions["simultaneous_arrival"]
    for p, q in zip(m.paths, m.profiles, strict=True):
        assert q.t_final == 85.0 and float(q.speed(85.0)) == pytest.approx(20.0)
        assert q.distance == pytest.approx(p.length, rel=1e-9)
        (vlo, _), (vhi, _) = q.speed_extremes()
        assert 18.0 <= vlo and vhi <= 32.0  # speed limits of Sec. 4.4
    sep = timing.min_separation_space(list(m.paths))
    assert sep.distance == pytest.approx(126.0, abs=0.1)  # lane spacing by construction
    assert m.gains.k_P == 0.1 and m.gains.k_I == 0.01 and m.gains.k_aw == 2e-3
    assert m.network is not None and m.network.T == 5.0 and m.network.schedule.dwell == 0.5


def test_sec_4_4_2_transitions_end_on_the_3_deg_glide_slope_30_s_apart(missions: dict) -> None:
    m = missions["sequential_landing"]
    glide = m.approach_path
    start = glide.position(0.0)
    assert math.degrees(float(glide.flight_path_angle(0.0))) == pytest.approx(-3.0)
    for p, q, v in zip(m.paths, m.profiles, m.vehicles, strict=True):
        assert p.position(p.length) == pytest.approx(start, abs=1e-6)
        assert p.tangent(p.length) == pytest.approx(glide.tangent(0.0), abs=1e-9)
        assert q.t_final == v.arrival_time and float(q.speed(q.t_final)) == pytest.approx(20.0)
    assert [v.arrival_time for v in m.vehicles] == [65.0, 95.0, 125.0]
    chains, profiles = mission_chains(m)
    sep = timing.min_separation_time(chains, profiles)
    assert sep.distance >= 350.0  # "never less than 350 m"


def test_ch7_road_search_ranges_to_the_virtual_vehicle(missions: dict) -> None:
    m = missions["road_search"]
    assert m.vehicles[2].virtual and m.leaders == (2,)
    t = np.linspace(0.0, 190.0, 381)
    pos = [timing.desired_position(p, q, t) for p, q in zip(m.paths, m.profiles, strict=True)]
    r1 = np.linalg.norm(pos[0] - pos[2], axis=-1)
    r2 = np.linalg.norm(pos[1] - pos[2], axis=-1)
    assert r1.max() < 1000.0 and r2.max() < 500.0  # Fig. 7.6c
    assert m.network is not None and m.network.dropouts[0].start == 145.0

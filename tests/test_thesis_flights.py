"""The thesis's flights reproduced with the FMU engine (built-in model): Chapter 3 path
following and the effect of d, Sec. 4.4.1 simultaneous arrival and anti-windup, Sec. 4.4.2
sequential auto-landing, the Chapter 7 road search against its virtual vehicle.

Tolerances are on the stated behaviour (docs in the README give the numbers beside the
thesis's); the autopilot model and the paths are ours, so times differ by seconds.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from analysis.engines.results import read_results
from analysis.engines.simulate import simulate
from analysis.missions import load_mission

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _fly(tmp_path, name: str, *, t_final: float | None = None, **gains):
    m = load_mission(EXAMPLES / f"{name}.toml")
    if t_final is not None:
        m = replace(m, simulation=replace(m.simulation, t_final=t_final))
    if gains:
        m = replace(m, gains=replace(m.gains, **gains))
    out = tmp_path / f"{name}-{'-'.join(f'{k}{v}' for k, v in gains.items())}.npz"
    run = simulate(m, engine="fmu", output=out)
    assert run.result.completed, run.result.reason
    return run.summary(), read_results(out)


def _settling_time(t, x, threshold):
    """Last time x exceeds the threshold (0 if never)."""
    above = np.flatnonzero(x > threshold)
    return float(t[above[-1]]) if above.size else 0.0


def test_ch3_path_following_converges_and_d_sets_the_rate(tmp_path):
    """Sec. 3.3 / Remark 6: errors converge; a larger d converges more slowly (thesis: about
    30 / 40 / 60 s for d = 50 / 125 / 250 m; attitude error near zero within about 10 s)."""
    settle = {}
    for d in (50.0, 125.0, 250.0):
        _, r = _fly(tmp_path, "single_uav", t_final=70.0, d=d)
        v = r.vehicle["uav1"]
        p = np.linalg.norm(v["p_F"], axis=1)
        assert p[0] > 90.0  # starts about 100 m off the path
        settle[d] = _settling_time(r.time[r.time < 50], p[r.time < 50], 5.0)
        assert _settling_time(r.time, v["Psi"], 0.01) < 10.0
    assert settle[50.0] < settle[125.0] < settle[250.0] < 60.0


def test_fig_4_5_simultaneous_arrival(tmp_path):
    """Sec. 4.4.1: the three UAVs arrive together (thesis: at 84.1 s for t_d* = 85 s) and keep
    the ~125 m clearance of their spatially deconflicted paths."""
    s, r = _fly(tmp_path, "simultaneous_arrival")
    arrivals = np.array(list(s["arrival_times"].values()))
    assert s["arrival_spread"] < 1.0
    assert np.all((arrivals > 83.0) & (arrivals < 87.5))
    assert s["min_separation"] > 115.0
    assert s["final_coordination_error"] < 0.2
    mu = r.fleet["mu_hat"][r.time >= 5.0]
    assert np.nanmin(mu) == pytest.approx(0.3, abs=1e-9)  # the periodic schedule's exact mu


def test_anti_windup_reduces_the_time_at_the_speed_limits(tmp_path):
    """Sec. 4.3: k_aw G_aw(s)(sat(v_c) - v_c) keeps the integral states from winding up; with
    k_aw = 2e-3 1/m (Sec. 4.4) the most saturated follower spends less time saturated."""
    _, with_aw = _fly(tmp_path, "simultaneous_arrival", t_final=70.0)
    _, without = _fly(tmp_path, "simultaneous_arrival", t_final=70.0, k_aw=0.0)
    sat = {k: r.vehicle["uav3"]["v_sat"].mean() for k, r in (("aw", with_aw), ("no", without))}
    assert sat["aw"] < sat["no"]


def test_fig_4_11_sequential_auto_landing(tmp_path):
    """Sec. 4.4.2: the UAVs reach the glide slope about 30 s apart (thesis 67.2/97.1/127.1 s
    for 65/95/125 s) and stay more than 350 m apart."""
    s, _ = _fly(tmp_path, "sequential_landing")
    t = np.array(list(s["arrival_times"].values()))
    assert np.all(np.abs(np.array(list(s["arrival_errors"].values()))) < 3.0)
    np.testing.assert_allclose(np.diff(t), 30.0, atol=1.5)
    assert s["min_separation"] > 350.0


def test_ch7_road_search_against_its_virtual_vehicle(tmp_path):
    """Chapter 7: two UAVs coordinated with the virtual vehicle on the road (the leader);
    ranges to it stay below 1000 m (UAV 1) and 500 m (UAV 2) (Fig. 7.6c)."""
    s, r = _fly(tmp_path, "road_search")
    sensor = r.vehicle["sensor"]["position"]
    for name, limit in (("uav1", 1000.0), ("uav2", 500.0)):
        rng = np.linalg.norm(r.vehicle[name]["position"] - sensor, axis=1)
        assert rng.max() < limit
    xi = np.stack([r.vehicle[n]["xi"] for n in r.vehicles])
    assert np.ptp(xi, axis=0).max() < 0.07 * 190.0  # coordination errors below 7 %
    assert set(s["arrival_times"]) == {"uav1", "uav2"}  # the virtual vehicle does not "arrive"

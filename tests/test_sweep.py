"""Gain campaigns (fleetcert sweep): the grid, each point's certificate beside its simulated
convergence, and the guaranteed band time of (C.20)."""

from __future__ import annotations

import concurrent.futures as cf
import json
import math
import os
import pickle
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from analysis.campaigns.kinematic import coordination_convergence, initial_coordination_states
from analysis.campaigns.sweep import parse_grid, run_point, run_sweep, sweep_points, with_gains
from analysis.certify import certify_mission
from analysis.cli import main
from analysis.engines.dispersions import draw
from analysis.engines.fleet import fleet_from_mission
from analysis.errors import MissionError
from analysis.missions import load_mission

MISSION = Path(__file__).resolve().parents[1] / "examples" / "chapter6_campaign.toml"


def test_the_grid_is_the_product_of_the_keys_in_order():
    grid = parse_grid(["k_P=0.1,0.2", "k_I=2e-4,3e-4,4e-4"])
    points = sweep_points(str(MISSION), grid, 4, 1, "pi")
    assert len(points) == 6 and [p.index for p in points] == list(range(6))
    assert points[0].gains == (("k_P", 0.1), ("k_I", 2e-4))
    assert points[-1].gains == (("k_P", 0.2), ("k_I", 4e-4))
    assert pickle.loads(pickle.dumps(points[3])) == points[3]


@pytest.mark.parametrize(
    ("specs", "message"),
    [
        (["k_X=1"], "KEY one of"),
        (["k_P"], "KEY=V1,V2"),
        (["k_P=0.1", "k_P=0.2"], "given twice"),
        (["k_P=a"], "must be numbers"),
        (["k_P=-1"], "positive finite"),
        ([], "at least one"),
    ],
)
def test_bad_grids_are_clear_errors(specs, message):
    with pytest.raises(MissionError, match=message):
        parse_grid(specs)


def test_a_point_is_its_certificate_beside_its_kinematic_convergence():
    """The row against the certificate and the kinematic runs computed directly, and t* of
    (C.20) against ln(kappa_zeta0 ||zeta(0)|| / 0.1) / lambda_bar_cd with ||zeta(0)|| from the
    coordination states by numpy (followers' chi_I(0) = 1)."""
    gains = {"k_P": 0.1, "k_I": 2e-4}
    (point,) = sweep_points(str(MISSION), {k: [v] for k, v in gains.items()}, 6, 3, "pi")
    row = run_point(point)
    mission = with_gains(load_mission(MISSION), gains)
    assert mission.gains.k_P == 0.1 and mission.gains.k_I == 2e-4
    cert = certify_mission(mission)
    assert row["verdict"] == cert.verdict.value
    assert row["lambda_cd"] == pytest.approx(cert.values["lambda_cd"], rel=1e-12)
    assert math.isfinite(row["lambda_cd"]) and row["lambda_cd"] > 0
    fleet = fleet_from_mission(mission, law="pi")
    cfg = draw(fleet, 6, 3)
    t = coordination_convergence(fleet, cfg)
    assert row["band_time_mean_s"] == pytest.approx(t.mean()) and row["band_time_max_s"] == t.max()
    xi0 = initial_coordination_states(fleet, cfg)
    zeta0 = np.linalg.norm(xi0 - xi0.mean(axis=1, keepdims=True), axis=1)
    kappa = cert.values["kappa_zeta0"]
    t_star = np.log(np.maximum(kappa * zeta0 / 0.1, 1.0)) / cert.values["lambda_cd"]
    assert row["guaranteed_time_max_s"] == pytest.approx(t_star.max(), rel=1e-9)
    assert row["later_than_guaranteed"] == int(np.sum(t > t_star))


def test_gains_outside_4_17_have_no_guaranteed_rate_but_are_still_simulated():
    (point,) = sweep_points(str(MISSION), {"k_I": [0.01]}, 4, 0, "pi")
    row = run_point(point)
    assert math.isnan(row["lambda_cd"]) and math.isnan(row["guaranteed_time_max_s"])
    assert row["later_than_guaranteed"] == 0 and row["band_time_mean_s"] > 0


def test_a_larger_k_p_coordinates_faster_on_this_mission():
    rows = run_sweep(MISSION, {"k_P": [0.05, 0.2]}, 8, 1, executor=cf.ThreadPoolExecutor(1))
    assert [r["gains"]["k_P"] for r in rows] == [0.05, 0.2]
    assert rows[1]["band_time_mean_s"] < rows[0]["band_time_mean_s"]


def test_sweep_cli_json_and_table(capsys):
    args = ["sweep", str(MISSION), "--grid", "k_P=0.1", "--grid", "k_I=2e-4,0.01", "--configs", "2"]
    assert main([*args, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [p["gains"] for p in out["points"]] == [{"k_P": 0.1, "k_I": 2e-4},
                                                   {"k_P": 0.1, "k_I": 0.01}]  # fmt: skip
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "lambda_cd" in text and "n/a" in text and "t_band mean/max" in text
    assert main(["sweep", str(MISSION), "--grid", "kP=1"]) == 2  # bad input, before any work
    assert "--grid 'kP=1'" in capsys.readouterr().err


@pytest.mark.parametrize("to", ["group", "command"])
def test_ctrl_c_ends_a_sweep_at_once_with_exit_130_and_no_traceback(to):
    """SIGINT once the workers run (points of ~25 s each), to the process group as Ctrl-C in
    a terminal does, or to the command alone: the workers are stopped, not waited for, and
    say nothing."""
    args = [sys.executable, "-m", "analysis", "sweep", str(MISSION), "--configs", "4096",
            "--grid", "k_P=0.1,0.2,0.3,0.4", "--quiet"]  # fmt: skip
    run = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                           start_new_session=True)  # fmt: skip
    try:
        deadline = time.monotonic() + 120
        while not Path(f"/proc/{run.pid}/task/{run.pid}/children").read_text().split():
            assert run.poll() is None and time.monotonic() < deadline, "no worker started"
            time.sleep(0.05)
        time.sleep(3.0)  # the points are running
        assert run.poll() is None, "the sweep ended before it could be interrupted"
        if to == "group":
            os.killpg(run.pid, signal.SIGINT)
        else:
            run.send_signal(signal.SIGINT)
        t0 = time.monotonic()
        _, err = run.communicate(timeout=120)
        waited = time.monotonic() - t0
    finally:
        run.kill()
    assert run.returncode == 130
    assert err == "fleetcert: interrupted (Ctrl-C); the sweep keeps no point\n"
    assert waited < 10

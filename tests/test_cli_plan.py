"""`fleetcert plan`: the written mission loads unchanged and reproduces the planned paths."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from analysis import timing as T
from analysis.cli import main
from analysis.commands.paths import analyse
from analysis.missions import load_mission

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_plan_sequential_landing_round_trips_through_load_mission(tmp_path, capsys):
    out = tmp_path / "planned.toml"
    rc = main(
        [
            "plan",
            str(EXAMPLES / "plan_sequential_landing.toml"),
            "-o",
            str(out),
            "--plot",
            str(tmp_path / "fig"),
        ]
    )
    assert rc == 0
    for name in ("paths_3d.png", "speed_and_coordination.png", "separations.png"):
        assert (tmp_path / "fig" / name).stat().st_size > 10_000
    doc = tomllib.loads(out.read_text())
    assert "planning" not in doc and all("boundary" not in v for v in doc["vehicles"])
    mission = load_mission(out)
    assert [v.arrival_time for v in mission.vehicles] == [65.0, 95.0, 125.0]
    for v, path, prof in zip(doc["vehicles"], mission.paths, mission.profiles, strict=True):
        assert v["path"]["kind"] == "bezier"
        assert abs(prof.distance - path.length) <= 1e-6 * path.length  # ell_f = int v_d
    # independent time clearance (2.5) along transition + glide path
    glide = T.SpeedProfile.constant(20.0, mission.approach_path.length / 20.0)
    chained = [T.ChainedPath((p, mission.approach_path)) for p in mission.paths]
    sep = T.min_separation_time(chained, [p.then(glide) for p in mission.profiles])
    assert sep.distance >= 350.0
    end = [p.position(p.length) for p in mission.paths]
    np.testing.assert_allclose(end, [mission.approach_path.position(0.0)] * 3, atol=1e-6)
    assert "PASS clearance in time" in capsys.readouterr().out
    # the non-planar planned paths pass the paths module's own (2.3b) checks, torsion included
    assert main(["paths", str(out)]) == 0
    report = capsys.readouterr().out
    assert report.count("PASS  torsion") == 4 and "FAIL" not in report


def test_plan_reports_infeasible_goal_without_traceback(tmp_path, capsys):
    text = (EXAMPLES / "plan_simultaneous_arrival.toml").read_text()
    text = text.replace('arrival_margin = "10 s"', 'arrival_margin = "150 s"')
    goal = tmp_path / "goal.toml"
    goal.write_text(text)
    rc = main(["plan", str(goal), "-o", str(tmp_path / "x.toml")])
    assert rc == 2
    err = capsys.readouterr().err
    assert "infeasible plan: arrival margin delta w_am" in err
    assert not (tmp_path / "x.toml").exists()


def test_paths_on_a_goal_file_says_to_plan_first(capsys):
    rc = main(["paths", str(EXAMPLES / "plan_simultaneous_arrival.toml")])
    assert rc == 2
    err = capsys.readouterr().err
    assert "vehicles[1].path: missing" in err and "run `fleetcert plan" in err


@pytest.mark.parametrize(
    "name",
    [
        "plan_simultaneous_arrival.toml",
        "plan_sequential_landing.toml",
        "plan_climbing_turns.toml",
        "plan_ring10.toml",
    ],
)
def test_every_planned_example_passes_the_checks_of_fleetcert_paths(name, tmp_path, capsys):
    """What the planner calls feasible, `fleetcert paths` (analysis.commands.paths.analyse, the
    foundation's checks (2.3), clearance and margin) must too: torsion included, with its rule."""
    out = tmp_path / "planned.toml"
    assert main(["plan", str(EXAMPLES / name), "-o", str(out)]) == 0
    rep = analyse(load_mission(out))
    failed = [c.name for v in rep.vehicles for c in v.checks if not c.ok]
    assert rep.ok, failed
    assert all(any(c.name == "torsion |tau|" for c in v.checks) for v in rep.vehicles)
    assert main(["paths", str(out)]) == 0
    assert "FAIL" not in capsys.readouterr().out

"""`fleetcert plan`: the written mission loads unchanged and reproduces the planned paths."""

from __future__ import annotations

import dataclasses
import errno
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

from analysis import timing as T
from analysis.cli import main
from analysis.mission_feasibility import mission_feasibility as analyse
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
    printed = capsys.readouterr().out
    # every check line names its vehicle(s)
    assert re.search(r"(?m)^  PASS uav\d, uav\d: clearance in time uav\d-uav\d", printed)
    assert re.search(r"(?m)^  PASS uav1: roll rate .* deg/s", printed)
    # the non-planar planned paths pass the paths module's own (2.3b) checks, torsion included
    rep = analyse(mission)
    assert rep.ok, [c.name for v in rep.vehicles for c in v.checks if not c.ok]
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
    assert "infeasible plan: arrival margin delta w_am" in err  # proven by precheck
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
        "plan_climbing_turns.toml",
        "plan_ring10.toml",
    ],
)
def test_every_planned_example_passes_the_checks_of_fleetcert_paths(name, tmp_path, capsys):
    """What the planner calls feasible, `fleetcert paths` (mission_feasibility, the
    foundation's checks (2.3), clearance and margin) must too: torsion included, with its rule
    (the sequential landing goal: in its round-trip test above)."""
    out = tmp_path / "planned.toml"
    assert main(["plan", str(EXAMPLES / name), "-o", str(out)]) == 0
    rep = analyse(load_mission(out))
    failed = [c.name for v in rep.vehicles for c in v.checks if not c.ok]
    assert rep.ok, failed
    assert all(any(c.name == "torsion |tau|" for c in v.checks) for v in rep.vehicles)
    assert main(["paths", str(out)]) == 0
    assert "FAIL" not in capsys.readouterr().out


SIM = str(EXAMPLES / "plan_simultaneous_arrival.toml")


def _no_planning(monkeypatch):
    def fail(goal):
        raise AssertionError("planned before checking the output targets")

    monkeypatch.setattr("analysis.planning.plan", fail)


@pytest.mark.parametrize(
    "target, expected",
    [
        ("file/x.toml", "is not a folder"),  # parent is an existing file
        ("dir", "is a directory, expected the mission file to write"),
        ("/proc/x.toml", "is not writable (No such file or directory)"),
    ],
)
def test_plan_rejects_an_unwritable_output_before_planning(
    target, expected, tmp_path, capsys, monkeypatch
):
    (tmp_path / "file").write_text("x")
    (tmp_path / "dir").mkdir()
    _no_planning(monkeypatch)
    out = target if target.startswith("/") else str(tmp_path / target)
    assert main(["plan", SIM, "-o", out]) == 2
    err = capsys.readouterr().err
    assert f"-o {out}: " in err and expected in err and "Traceback" not in err


@pytest.mark.parametrize("plot", ["file", "file/figs"])
def test_plan_rejects_an_unusable_plot_directory_before_planning(
    plot, tmp_path, capsys, monkeypatch
):
    (tmp_path / "file").write_text("x")
    _no_planning(monkeypatch)
    out = tmp_path / "planned.toml"
    assert main(["plan", SIM, "-o", str(out), "--plot", str(tmp_path / plot)]) == 2
    err = capsys.readouterr().err
    assert f"--plot {tmp_path / plot}: " in err and "Traceback" not in err
    assert not out.exists()


def test_plan_turns_a_figure_write_error_into_a_plot_error(tmp_path, capsys, monkeypatch):
    def full(mission, outdir):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr("analysis.report.mission_figures.write_mission_figures", full)
    out, figs = tmp_path / "planned.toml", tmp_path / "figs"
    assert main(["plan", SIM, "-o", str(out), "--plot", str(figs)]) == 2
    err = capsys.readouterr().err
    assert f"--plot {figs}: cannot write (No space left on device)" in err
    assert load_mission(out).n == 3  # the mission itself was written and checked


def test_plan_that_fails_the_paths_checks_leaves_the_old_file_and_no_temporary(
    tmp_path, capsys, monkeypatch
):
    """The planned file is checked (load_mission + the checks of `fleetcert paths`) before it
    replaces the target: a failing check leaves no broken or temporary file behind."""
    import analysis.mission_feasibility as mf

    real = mf.mission_feasibility

    def one_check_fails(mission):
        rep = real(mission)
        v0 = rep.vehicles[0]
        bad = dataclasses.replace(v0.checks[0], worst=2 * v0.checks[0].bound + 1.0, kind="upper")
        return dataclasses.replace(rep, vehicles=(dataclasses.replace(v0, checks=(bad,)),
                                                  *rep.vehicles[1:]))  # fmt: skip

    monkeypatch.setattr(mf, "mission_feasibility", one_check_fails)
    out = tmp_path / "planned.toml"
    out.write_text("old contents\n")
    assert main(["plan", SIM, "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "fails the checks of `fleetcert paths`: uav1: " in err and "nothing was written" in err
    assert out.read_text() == "old contents\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["planned.toml"]


def test_plan_whose_file_does_not_load_leaves_nothing(tmp_path, capsys, monkeypatch):
    from analysis.errors import MissionError

    def broken(path):
        raise MissionError(f"{path}: vehicles[0].path: broken")

    monkeypatch.setattr("analysis.missions.load_mission", broken)
    assert main(["plan", SIM, "-o", str(tmp_path / "sub" / "planned.toml")]) == 2
    err = capsys.readouterr().err
    assert "the planned mission does not load" in err and "vehicles[0].path: broken" in err
    assert list((tmp_path / "sub").iterdir()) == []


def test_planned_file_gets_the_usual_file_mode(tmp_path):
    import os

    out = tmp_path / "planned.toml"
    assert main(["plan", SIM, "-o", str(out)]) == 0
    umask = os.umask(0)
    os.umask(umask)
    assert out.stat().st_mode & 0o777 == 0o666 & ~umask


def test_plan_writes_a_chain_one_control_point_per_line_and_names_vehicles(tmp_path, capsys):
    """A 3D goal (climb between level ends) is written as a 'bezier_chain' of planar pieces;
    each control point [x, y, z] is one line of the file; every check line names its vehicle;
    `fleetcert paths` passes it, the roll-rate row included, with tau = 0."""
    out = tmp_path / "planned.toml"
    assert main(["plan", str(EXAMPLES / "plan_climbing_turns.toml"), "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    checks = [ln for ln in printed.splitlines() if ln.startswith(("  PASS", "  FAIL"))]
    assert checks and all(re.match(r"  (PASS|FAIL) (uav1|fleet): ", ln) for ln in checks)
    assert any("roll rate" in ln and "deg/s" in ln for ln in checks)
    text = out.read_text()
    doc = tomllib.loads(text)
    path = doc["vehicles"][0]["path"]
    assert path["kind"] == "bezier_chain" and len(path["pieces"]) == 3
    n_points = sum(len(p["control_points"]) for p in path["pieces"])
    one_line = re.findall(r"(?m)^ +\[[^\[\]\n]+, [^\[\]\n]+, [^\[\]\n]+\],$", text)
    assert len(one_line) == n_points
    mission = load_mission(out)
    rep = analyse(mission)
    assert rep.ok
    (v,) = rep.vehicles
    names = [c.name for c in v.checks]
    assert any(n.startswith("roll rate") for n in names)
    tau = next(c for c in v.checks if c.name == "torsion |tau|")
    assert tau.worst == 0.0 and tau.bound == 0.01
    assert main(["paths", str(out)]) == 0
    assert "deg/s" in capsys.readouterr().out

"""Outputs that never destroy an input (issue 27): `simulate -o` and `plan -o` refuse a path
that is the mission, a data file it reads, a link to either, a FIFO or a folder."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

from analysis.cli import main

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.fixture
def mission(tmp_path: Path) -> Path:
    for name in ("road_search.toml", "road_search_road.csv"):
        shutil.copy(EXAMPLES / name, tmp_path / name)
    return tmp_path / "road_search.toml"


@pytest.mark.parametrize("kind", ["symlink", "hardlink", "data file"])
def test_simulate_refuses_to_overwrite_an_input(mission: Path, kind: str, capsys) -> None:
    before = {p.name: p.read_bytes() for p in mission.parent.iterdir()}
    out = mission.parent / "out.csv"
    if kind == "symlink":
        out.symlink_to(mission)
    elif kind == "hardlink":
        os.link(mission, out)
    else:
        out = mission.parent / "road_search_road.csv"
    assert main(["simulate", str(mission), "-o", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert f"-o {out}" in err and "would destroy it" in err
    assert {p.name: p.read_bytes() for p in mission.parent.iterdir() if p.name in before} == before


def test_simulate_refuses_a_fifo_and_a_folder(mission: Path, capsys) -> None:
    fifo = mission.parent / "x.csv"
    os.mkfifo(fifo)
    assert main(["simulate", str(mission), "-o", str(fifo), "--quiet"]) == 2
    assert "not a regular file" in capsys.readouterr().err
    folder = mission.parent / "d.csv"
    folder.mkdir()
    assert main(["simulate", str(mission), "-o", str(folder), "--quiet"]) == 2
    assert "is a folder" in capsys.readouterr().err


def test_plan_refuses_to_overwrite_its_goal(tmp_path: Path, capsys) -> None:
    goal = tmp_path / "g.toml"
    shutil.copy(EXAMPLES / "plan_simultaneous_arrival.toml", goal)
    before = goal.read_bytes()
    assert main(["plan", str(goal), "-o", str(goal)]) == 2
    assert "would destroy it" in capsys.readouterr().err
    assert goal.read_bytes() == before

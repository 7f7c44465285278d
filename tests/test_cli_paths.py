"""`fleetcert paths`: report, exit status and figures."""

from __future__ import annotations

import copy
import tomllib
from pathlib import Path

import pytest
import tomli_w

from analysis.cli import main

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.mark.parametrize(
    "name", ["single_uav", "simultaneous_arrival", "sequential_landing", "road_search"]
)
def test_paths_reports_every_vehicle_and_exits_0(name: str, capsys) -> None:
    assert main(["paths", str(EXAMPLES / f"{name}.toml")]) == 0
    out = capsys.readouterr().out
    data = tomllib.loads((EXAMPLES / f"{name}.toml").read_text())
    for v in data["vehicles"]:
        assert f"\n{v['name']}" in out
    assert "length ell_f" in out and "arrival window" in out and "(2.3b)" in out
    assert "FAIL" not in out and "result: all checks pass" in out


def test_paths_prints_deconfliction_against_E(capsys) -> None:
    assert main(["paths", str(EXAMPLES / "simultaneous_arrival.toml")]) == 0
    out = capsys.readouterr().out
    assert "clearance E = 125 m" in out
    assert "PASS  space min distance    126.00 m" in out
    assert "arrival margin delta_w_am" in out


def test_infeasible_curvature_exits_1_and_says_where(tmp_path: Path, capsys) -> None:
    data = tomllib.loads((EXAMPLES / "single_uav.toml").read_text())
    data["limits"]["kappa_max"] = 0.003  # the 250 m turns need cos^2(gamma)/250 = 0.00398
    f = tmp_path / "tight.toml"
    f.write_text(tomli_w.dumps(data))
    assert main(["paths", str(f)]) == 1
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if "curvature |kappa|" in x)
    assert line.split()[0] == "FAIL" and "0.0039822" in line


def test_clearance_below_E_exits_1(tmp_path: Path, capsys) -> None:
    data = copy.deepcopy(tomllib.loads((EXAMPLES / "simultaneous_arrival.toml").read_text()))
    data["design"]["E"] = 130.0
    f = tmp_path / "close.toml"
    f.write_text(tomli_w.dumps(data))
    assert main(["paths", str(f)]) == 1
    assert "FAIL  space min distance" in capsys.readouterr().out


def test_mission_error_is_one_line_per_problem_without_traceback(tmp_path: Path, capsys) -> None:
    data = tomllib.loads((EXAMPLES / "simultaneous_arrival.toml").read_text())
    data["design"]["c"] = 0.75
    data["network"]["topologies"][1] = [["uav2", "uav9"]]
    f = tmp_path / "bad.toml"
    f.write_text(tomli_w.dumps(data))
    assert main(["paths", str(f)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert lines[0] == "fleetcert: error: 2 problems:"
    assert f"{f}: design.c: = 0.75, expected a value > 0 and < 0.707107" in lines[1:]
    assert any(
        x.startswith(f"{f}: network.topologies[2][1][2]: 'uav9' is not a vehicle") for x in lines
    )
    assert len(lines) == 3


def test_help_states_the_exit_status(capsys) -> None:
    with pytest.raises(SystemExit):
        main(["paths", "--help"])
    assert "Exit status: 0" in capsys.readouterr().out


def test_plot_writes_readable_pngs(tmp_path: Path, capsys) -> None:
    assert main(["paths", str(EXAMPLES / "sequential_landing.toml"), "--plot", str(tmp_path)]) == 0
    names = {p.name for p in tmp_path.glob("*.png")}
    assert names == {"paths_3d.png", "normal_development.png", "flight_path_angle.png",
                     "speed_and_coordination.png", "separations.png"}  # fmt: skip
    for p in tmp_path.glob("*.png"):
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 10_000


def one_second_mission(tmp_path: Path) -> Path:
    """certified_single_uav flown in t_d_final = 1 s by a profile that covers its 2967.4 m."""
    data = tomllib.loads((EXAMPLES / "certified_single_uav.toml").read_text())
    data["mission"]["t_d_final"] = 1.0
    data["vehicles"][0]["speed"] = {
        "kind": "piecewise_linear", "times": [0.0, 1.0], "speeds": [2967.359, 2967.359]
    }  # fmt: skip
    f = tmp_path / "fast.toml"
    f.write_text(tomli_w.dumps(data))
    return f


def test_t_d_final_the_speed_limits_cannot_meet_fails_the_arrival_speed(
    tmp_path: Path, capsys
) -> None:
    assert main(["paths", str(one_second_mission(tmp_path))]) == 1
    out = capsys.readouterr().out
    assert "uav1: length ell_f = 2967.4 m" in out
    assert "desired arrival t_d* = 1 s (OUTSIDE)" in out
    rows = [line.split() for line in out.splitlines() if "arrival speed ell_f/t_d*" in line]
    assert [r[0] for r in rows] == ["PASS", "FAIL"]
    assert rows[1][5:10] == ["(2.3a)", "worst", "2967.4", "<=", "32"]

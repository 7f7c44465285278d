"""Input files that are not what they should be: devices, FIFOs, folders, huge or binary files,
CSVs with giant fields, too many rows or numbers beyond the caps. Each is a clear error."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from analysis.cli import main
from analysis.network import NetworkLogError, schedule_from_log
from analysis.paths import CSV_MAX_WAYPOINTS
from analysis.text_files import MISSION_MAX_BYTES

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


def _error(argv: list[str], capsys) -> str:
    assert main(argv) == 2
    return capsys.readouterr().err


def test_a_device_is_refused_without_reading(capsys):
    err = _error(["paths", "/dev/zero"], capsys)
    assert "/dev/zero: is a device, not a regular file; give the mission file itself" in err


def test_a_folder_is_refused(tmp_path, capsys):
    err = _error(["paths", str(tmp_path)], capsys)
    assert f"{tmp_path}: is a folder, not a regular file" in err


def test_a_fifo_is_refused_without_blocking(tmp_path):
    fifo = tmp_path / "mission.toml"
    os.mkfifo(fifo)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, "-m", "analysis", "paths", str(fifo)],
                          capture_output=True, text=True, timeout=60, env=env)  # fmt: skip
    assert done.returncode == 2
    assert f"{fifo}: is a FIFO, not a regular file" in done.stderr
    assert "Traceback" not in done.stderr


def test_a_mission_larger_than_the_cap_is_refused(tmp_path, capsys):
    big = tmp_path / "big.toml"
    with open(big, "wb") as f:
        f.truncate(MISSION_MAX_BYTES + 1)
    err = _error(["paths", str(big)], capsys)
    assert f"{big}: larger than 16 MiB, the largest mission file read" in err


def test_a_non_utf8_mission_names_the_line(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_bytes(b'[mission]\nname = "x"\ndescription = "\xe9"\n')
    err = _error(["paths", str(bad)], capsys)
    assert f"{bad}:3: byte 36 (0xe9) is not UTF-8; save the mission file as UTF-8" in err


def _road(tmp_path: Path, csv_text: str) -> Path:
    (tmp_path / "road_search_road.csv").write_text(csv_text)
    mission = tmp_path / "road_search.toml"
    mission.write_text((EXAMPLES / "road_search.toml").read_text())
    return mission


def test_a_road_csv_field_beyond_the_csv_limit(tmp_path, capsys):
    m = _road(tmp_path, 'x,y,z\n0,0,-100\n"' + "1" * 200_000 + '",0,-100\n')
    err = _error(["paths", str(m)], capsys)
    assert "road_search_road.csv:3: a field longer than 131072 characters" in err


def test_a_road_csv_with_too_many_rows(tmp_path, capsys):
    rows = "".join(f"{10.0 * i},0,-100\n" for i in range(100_000))
    err = _error(["paths", str(_road(tmp_path, "x,y,z\n" + rows))], capsys)
    assert f"road_search_road.csv: 100000 waypoint rows, at most {CSV_MAX_WAYPOINTS}" in err


def test_a_road_csv_number_beyond_the_mission_cap(tmp_path, capsys):
    m = _road(tmp_path, "x,y,z\n0,0,-100\n1e13,0,-100\n")
    err = _error(["paths", str(m)], capsys)
    assert "road_search_road.csv:3: x, y, z = [10000000000000.0, 0.0, -100.0], expected " in err
    assert "magnitudes up to 1e+12 m" in err


def test_a_road_csv_that_is_binary(tmp_path, capsys):
    (tmp_path / "road_search_road.csv").write_bytes(b"x,y,z\n0,0,-100\n\xff,0,-100\n")
    mission = tmp_path / "road_search.toml"
    mission.write_text((EXAMPLES / "road_search.toml").read_text())
    err = _error(["paths", str(mission)], capsys)
    assert "road_search_road.csv:3: byte 15 (0xff) is not UTF-8" in err


def test_a_schedule_log_with_a_non_utf8_byte(tmp_path):
    log = tmp_path / "links.log"
    log.write_bytes(b"0.0, 1-2\n0.5, 1-2 \xff\n1.0, end\n")
    with pytest.raises(NetworkLogError, match=r"links.log:2: byte 18 \(0xff\) is not UTF-8"):
        schedule_from_log(log, 2)


def test_a_schedule_log_time_beyond_the_cap(tmp_path):
    log = tmp_path / "links.log"
    log.write_text("0.0, 1-2\n1e13, 1-2\n2e13, end\n")
    with pytest.raises(NetworkLogError, match=r"links.log:2: time 1e\+13 s, expected a magni"):
        schedule_from_log(log, 2)


def test_a_schedule_log_that_is_a_fifo(tmp_path):
    fifo = tmp_path / "links.log"
    os.mkfifo(fifo)
    with pytest.raises(NetworkLogError, match="is a FIFO, not a regular file"):
        schedule_from_log(fifo, 2)

"""Errors that say what to do next: what is wrong, where, and the command that mends it."""

from __future__ import annotations

from pathlib import Path

from analysis.cli import main

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_missing_fmu_of_a_shipped_model_names_the_build_command(tmp_path, capsys):
    text = (EXAMPLES / "certified_single_uav.toml").read_text()
    text = text.replace('name = "uav1"\n', 'name = "uav1"\nmodel = "nowhere/UAV_fmi2.fmu"\n', 1)
    (tmp_path / "m.toml").write_text(text)
    assert main(["certify", str(tmp_path / "m.toml")]) == 2
    err = capsys.readouterr().err
    assert "vehicles[1].model" in err and "nowhere/UAV_fmi2.fmu" in err
    assert "run `fleetcert fmus build UAV`" in err and "it writes" in err
    # a name no shipped model has gets no such hint
    (tmp_path / "n.toml").write_text(text.replace("UAV_fmi2.fmu", "Vendor_fmi2.fmu"))
    assert main(["certify", str(tmp_path / "n.toml")]) == 2
    assert "fmus build" not in capsys.readouterr().err


def test_missing_results_name_the_command_that_writes_them(tmp_path, capsys):
    mission = EXAMPLES / "certified_single_uav.toml"
    gone = tmp_path / "flight.h5"
    assert main(["certify", str(mission), "--measured", str(gone)]) == 2
    assert f"`fleetcert simulate {mission} -o {gone}`" in capsys.readouterr().err
    assert main(["report", str(mission), "--results", str(gone), "-o",
                 str(tmp_path / "r.pdf")]) == 2  # fmt: skip
    assert "`fleetcert simulate MISSION -o" in capsys.readouterr().err


def test_missing_example_data_file_names_the_copy_command(tmp_path, capsys):
    (tmp_path / "road_search.toml").write_text((EXAMPLES / "road_search.toml").read_text())
    assert main(["paths", str(tmp_path / "road_search.toml")]) == 2
    err = capsys.readouterr().err
    assert "road_search_road.csv" in err and "`fleetcert examples --copy DIR`" in err

"""The commands' integer and address flags: a value out of range is an error naming the flag
and the range (exit 2, no traceback) before any work; an unreachable scheduler is an error
after its timeout."""

from __future__ import annotations

import socket
import time
from pathlib import Path

import pytest

from analysis.cli import main
from analysis.commands import arguments, montecarlo

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
CAMPAIGN = str(EXAMPLES / "chapter6_campaign.toml")
SINGLE = str(EXAMPLES / "single_uav.toml")


def _refused(capsys, argv: list[str]) -> str:
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return err.strip().splitlines()[-1]


@pytest.mark.parametrize(
    ("argv", "said"),
    [
        (["montecarlo", CAMPAIGN, "--configs", "4", "--seed", "-1"],
         "argument --seed: '-1': expected a seed, an integer 0..4294967295"),
        (["montecarlo", CAMPAIGN, "--configs", "4", "--seed", str(2**32)],
         "argument --seed: '4294967296': expected a seed"),
        (["montecarlo", CAMPAIGN, "--configs", "4", "--seed", "1.5"],
         "argument --seed: '1.5': expected a seed"),
        (["montecarlo", CAMPAIGN, "--configs", "0"],
         "argument --configs: '0': expected a number of configurations, an integer 1..1000000"),
        (["montecarlo", CAMPAIGN, "--configs", "10000000000"],
         "argument --configs: '10000000000': expected a number of configurations"),
        (["montecarlo", CAMPAIGN, "--configs", "4", "--chunk", "-3"],
         "argument --chunk: '-3': expected a number of configurations"),
        (["montecarlo", CAMPAIGN, "--configs", "4", "--scheduler", "localhost"],
         "argument --scheduler: 'localhost': expected a scheduler address tcp://HOST:PORT"),
        (["montecarlo", CAMPAIGN, "--configs", "4", "--scheduler", "tcp://host:99999"],
         "argument --scheduler: 'tcp://host:99999': expected a scheduler address"),
        (["montecarlo", CAMPAIGN, "--configs", "4", "--scheduler", "http://host:8786"],
         "argument --scheduler: 'http://host:8786': expected a scheduler address"),
        (["sweep", CAMPAIGN, "--grid", "k_P=0.1", "--seed", "-1"], "argument --seed: '-1'"),
        (["sweep", CAMPAIGN, "--grid", "k_P=0.1", "--configs", "0"], "argument --configs: '0'"),
        (["sweep", CAMPAIGN, "--grid", "k_P=0.1", "--scheduler", "tcp://:1"],
         "argument --scheduler: 'tcp://:1'"),
        (["simulate", SINGLE, "--seed", "-1"], "argument --seed: '-1': expected a seed"),
        (["simulate", SINGLE, "--configs", "-2"], "argument --configs: '-2'"),
        (["report", SINGLE, "--configs", "0"], "argument --configs: '0'"),
        (["report", SINGLE, "--seed", "x"], "argument --seed: 'x': expected a seed"),
    ],
)  # fmt: skip
def test_bad_integers_and_addresses_are_clear_errors(capsys, argv, said):
    assert said in _refused(capsys, argv)


@pytest.mark.parametrize(
    "address", ["tcp://127.0.0.1:8786", "localhost:8786", "tls://sched.example.org:8786",
                "tcp://[::1]:8786"]
)  # fmt: skip
def test_scheduler_addresses_of_each_form_are_accepted(address):
    assert arguments.scheduler(address) == address


def test_the_seed_range_ends_are_accepted():
    assert arguments.seed("0") == 0
    assert arguments.seed(str(2**32 - 1)) == 2**32 - 1
    assert arguments.count("1") == 1


@pytest.mark.parametrize("command", ["simulate", "paths"])
def test_a_plot_folder_that_is_a_file_is_an_error(tmp_path, capsys, command):
    afile = tmp_path / "afile"
    afile.write_text("mine")
    out = ["-o", str(tmp_path / "run.npz")] if command == "simulate" else []
    assert main([command, SINGLE, *out, "--plot", str(afile)]) == 2
    err = capsys.readouterr().err
    assert f"fleetcert: error: --plot {afile}: {afile} is not a folder" in err
    assert afile.read_text() == "mine" and not (tmp_path / "run.npz").exists()


def test_an_unreachable_scheduler_is_an_error_after_its_timeout(capsys, monkeypatch):
    monkeypatch.setattr(montecarlo, "SCHEDULER_TIMEOUT", 1.0)
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # nothing listens there once closed
    address = f"tcp://127.0.0.1:{port}"
    t0 = time.monotonic()
    code = main(["montecarlo", CAMPAIGN, "--configs", "4", "--scheduler", address, "--quiet"])
    assert code == 2
    assert time.monotonic() - t0 < 30
    err = capsys.readouterr().err
    assert f"fleetcert: error: --scheduler {address}: cannot reach the scheduler" in err
    assert "Traceback" not in err


@pytest.mark.parametrize("flag", ["--timeout", "--step"])
@pytest.mark.parametrize("value", ["-1", "0", "nan", "inf", "x"])
def test_fmus_check_seconds_must_be_finite_and_positive(flag, value, capsys):
    fmu = str(Path(__file__).resolve().parents[1] / "fmus" / "UAV_fmi2.fmu")
    with pytest.raises(SystemExit) as exit_:
        main(["fmus", "check", fmu, "--run", "1", flag, value])
    assert exit_.value.code == 2
    assert f"argument {flag}: '{value}': expected a finite number of seconds > 0" in (
        capsys.readouterr().err
    )

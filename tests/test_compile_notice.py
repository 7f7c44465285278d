"""The flight kernels' compilation is timed apart and announced when it is slow."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

from analysis.cli import main
from analysis.engines import flight

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_a_slow_compile_is_announced_once_and_a_fast_one_not(monkeypatch):
    monkeypatch.setattr(flight, "COMPILE_NOTICE_S", 0.05)
    said: list[float] = []

    def slow(*args):
        time.sleep(0.3)
        return 0, 0, 0, 0

    seconds = flight._compile(slow, 10, 0.01, (), lambda: said.append(time.perf_counter()))
    assert len(said) == 1 and seconds >= 0.3
    said.clear()
    flight._compile(lambda *a: (0, 0, 0, 0), 10, 0.01, (), lambda: said.append(1.0))
    time.sleep(0.1)
    assert said == []


def test_timing_reports_the_compile_apart(capsys):
    mission = str(EXAMPLES / "certified_single_uav.toml")
    assert main(["simulate", mission, "--json"]) == 0
    timing = json.loads(capsys.readouterr().out)["timing"]
    assert timing["compile_s"] >= 0.0
    # the real-time factor is that of the flight alone: t_final = 150 s over the wall time
    assert timing["real_time_factor"] * timing["wall_s"] == pytest.approx(150.0, abs=0.01)


def test_warm_up_flies_each_kind_of_run(capsys):
    assert main(["warm-up"]) == 0
    out = capsys.readouterr().out
    assert "batch engine, PI law (4.4): ready" in out
    assert "batch engine, Chapter 6 estimators: ready" in out
    assert "built-in FMU in-process:" in out

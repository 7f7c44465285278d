"""Memory and disk estimated before work: the cap, --max-memory, and estimates that stay honest."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import time
import tracemalloc
from pathlib import Path

import pytest

from analysis import timing
from analysis.campaigns.montecarlo import ChunkTask, _law_fleet, run_chunk
from analysis.cli import main
from analysis.engines.fleet import fleet_from_mission
from analysis.engines.simulate import results_file_bytes, simulate
from analysis.fmu.build import sha256_file
from analysis.memory_budget import (
    ResourceError,
    campaign_bytes,
    check_memory,
    flight_bytes,
    format_bytes,
    memory_cap,
    parse_size,
    separation_bytes,
)
from analysis.mission_feasibility import mission_chains
from analysis.missions import load_mission

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
# no command below may allocate more than this before its error
SMALL = 300 * 2**20


def _mission(tmp_path: Path, example: str, *swaps: tuple[str, str]) -> Path:
    text = (EXAMPLES / f"{example}.toml").read_text()
    for old, new in swaps:
        assert old in text
        text = text.replace(old, new)
    out = tmp_path / f"{example}.toml"
    out.write_text(text)
    return out


def _refused(argv: list[str], capsys) -> str:
    """Run the command in this process: it must exit 2 quickly, without a big allocation."""
    t0 = time.perf_counter()
    tracemalloc.start()
    try:
        assert main(argv) == 2
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert time.perf_counter() - t0 < 60
    assert peak < SMALL
    return capsys.readouterr().err


def test_sizes_parse_and_print():
    assert parse_size("512M") == 512 * 2**20
    assert parse_size("4G") == 4 * 2**30
    assert parse_size("1.5GiB") == 3 * 2**29
    assert parse_size("1000") == 1000
    for bad in ("", "-1G", "0", "4X", "G"):
        with pytest.raises(Exception, match="expected a positive size such as 512M"):
            parse_size(bad)
    assert format_bytes(30 * 2**40) == "30 TiB"
    assert format_bytes(640) == "640 B"
    cap, source = memory_cap()
    assert 0 < cap and source == "half the available memory"
    assert memory_cap(2**20) == (2**20, "--max-memory")
    with pytest.raises(ResourceError, match=r"x: 2 MiB, above the memory cap 1 MiB \(--max"):
        check_memory(2 * 2**20, "x", "fix", 2**20)
    check_memory(2**20, "x", "fix", 2**20)  # at the cap: allowed


def test_a_bad_max_memory_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["paths", str(EXAMPLES / "single_uav.toml"), "--max-memory", "lots"])
    assert exc.value.code == 2
    assert "--max-memory: expected a positive size such as 512M" in capsys.readouterr().err


def test_paths_and_certify_refuse_a_1e12_m_segment(tmp_path, capsys):
    """Refused by the path length accepted before its samples are even estimated (the
    estimate of the samples is tested by --max-memory below)."""
    m = _mission(tmp_path, "simultaneous_arrival",
                 ("length = 1069.3733670578504", "length = 1e12"))  # fmt: skip
    for command in ("paths", "certify"):
        err = _refused([command, str(m)], capsys)
        assert "vehicles[3].path: 1e+12 m long, longer than the 100000 m accepted" in err


def test_paths_obeys_max_memory(capsys):
    m = str(EXAMPLES / "simultaneous_arrival.toml")
    err = _refused(["paths", m, "--max-memory", "100K"], capsys)
    assert "above the memory cap 100 KiB (--max-memory)" in err
    assert main(["paths", m, "--max-memory", "1G"]) == 0


def test_simulate_refuses_a_nanosecond_step(tmp_path, capsys):
    m = _mission(tmp_path, "single_uav", ("dt = 0.01", "dt = 1e-9"))
    err = _refused(["simulate", str(m), "--quiet"], capsys)
    assert "t_final = 160 s at dt = 1e-09 s gives 1.6e+11 ticks x 1 configuration(s)" in err
    assert "raise dt, shorten t_final, fly fewer --configs or pass --max-memory" in err


def test_simulate_names_the_file_format_that_keeps_histories_in_memory(tmp_path, capsys):
    m = str(EXAMPLES / "single_uav.toml")
    err = _refused(["simulate", m, "-o", str(tmp_path / "f.npz"), "--max-memory", "1M"], capsys)
    assert "recorded values (kept in memory for the npz file)" in err
    assert "or write a .h5 file (written as it flies)" in err
    assert not (tmp_path / "f.npz").exists()


def test_montecarlo_refuses_a_billion_configurations(capsys):
    m = str(EXAMPLES / "chapter6_campaign.toml")
    with pytest.raises(SystemExit):  # argparse: --configs is at most 1,000,000
        main(["montecarlo", m, "--configs", "1000000000", "--quiet"])
    assert "expected a number of configurations, an integer 1..1000000" in capsys.readouterr().err
    err = _refused(
        ["montecarlo", m, "--configs", "1000000", "--max-memory", "100M", "--quiet"], capsys
    )
    assert "--configs 1000000 x 3 vehicles x 3 law(s)" in err
    assert "run fewer --configs" in err and "(--max-memory)" in err


@pytest.fixture
def small_disk(tmp_path):
    """A 1 MiB tmpfs (a full disk for a results file); skipped where it cannot be mounted."""
    if os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root")
    folder = tmp_path / "disk"
    folder.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1M", "tmpfs", str(folder)],
                          capture_output=True)  # fmt: skip
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs: {done.stderr.decode().strip()}")
    try:
        yield folder
    finally:
        subprocess.run(["umount", str(folder)], check=True)


def test_simulate_refuses_a_results_file_larger_than_the_free_disk(small_disk, capsys):
    out = small_disk / "flight.h5"
    err = _refused(["simulate", str(EXAMPLES / "single_uav.toml"), "-o", str(out)], capsys)
    assert f"-o {out}: the results need about" in err and f"the folder {small_disk} has" in err
    assert "free some space, write elsewhere" in err
    assert not out.exists()


def _with_simulation(example: str, **changes: float):
    m = load_mission(EXAMPLES / f"{example}.toml")
    assert m.simulation is not None
    return dataclasses.replace(m, simulation=dataclasses.replace(m.simulation, **changes))


def _peak(f) -> int:
    tracemalloc.start()
    try:
        f()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


@pytest.mark.parametrize(
    ("example", "suffix", "configs"),
    [("simultaneous_arrival", ".npz", None), ("simultaneous_arrival", ".csv", None),
     ("simultaneous_arrival", None, None), ("chapter6_campaign", None, 50)],
)  # fmt: skip
def test_the_flight_estimate_is_within_a_factor_2_of_the_measured_peak(
    tmp_path, example, suffix, configs
):
    dt, t_final = (0.01, 100.0) if suffix or configs else (0.002, 400.0)
    m = _with_simulation(example, dt=dt, t_final=t_final)
    simulate(_with_simulation(example, t_final=1.0))  # compiled before measuring
    out = tmp_path / f"f{suffix}" if suffix else None
    fleet = fleet_from_mission(m)
    kept = results_file_bytes(fleet, configs or 1, Path("f.npz")) if suffix else 0
    est = flight_bytes(fleet.ticks, configs or 1, fleet.schedule is not None, kept,
                       3 if suffix == ".csv" else 2)  # fmt: skip
    peak = _peak(lambda: simulate(m, output=out, configs=configs))
    assert 0.5 < est / peak < 2.0, (est, peak)
    if out is not None and suffix == ".npz":  # the file holds what the estimate says
        assert 0.5 < out.stat().st_size / results_file_bytes(fleet, 1, out) < 1.1


def test_the_separation_estimate_is_within_a_factor_2_of_the_measured_peak(tmp_path):
    longer = [("length = 1133.1733670578506", "length = 21133.17"),
              ("length = 1806.4", "length = 21806.4"),
              ("length = 1069.3733670578504", "length = 21069.37"),
              ("t_d_final = 85.0", "t_d_final = 1085.0")]  # fmt: skip
    m = load_mission(_mission(tmp_path, "simultaneous_arrival", *longer))
    chains, profiles = mission_chains(m)
    peak = _peak(lambda: timing.min_separation_pruned(list(m.paths)))
    assert 0.5 < separation_bytes([p.length for p in m.paths], None) / peak < 2.0
    peak = _peak(lambda: timing.min_separation_pruned(chains, profiles))
    est = separation_bytes([c.length for c in chains], [p.t_final for p in profiles])
    assert 0.5 < est / peak < 2.0


def test_the_campaign_estimate_is_within_a_factor_2_of_a_chunk_measured(tmp_path):
    f = str(EXAMPLES / "chapter6_campaign.toml")
    laws = ("basic", "hybrid", "edge")
    run_chunk(ChunkTask(f, 64, 0, 0, 8, laws, 0, True))  # compiled before measuring
    configs = 200_000
    peak = _peak(lambda: run_chunk(ChunkTask(f, configs, 0, 0, 64, laws, 0, True)))
    fleet = _law_fleet(f, sha256_file(Path(f)), "basic")
    worker = campaign_bytes(configs, fleet.n, 0, 64, fleet.ticks) - 1024 * (configs // 64)
    assert 0.5 < worker / peak < 2.0, (worker, peak)


def test_plan_of_a_goal_1e12_m_away_is_refused_before_it_optimizes(tmp_path, capsys):
    """The planner's sizes are the schema's (at most 2,000 grid points per path); what grows
    with the goal is the path, refused by the arrival window before any optimization."""
    goal = _mission(tmp_path, "plan_climbing_turns",
                    ("final_position = [2400.0, -600.0, -400.0]",
                     "final_position = [1e12, -600.0, -400.0]"))  # fmt: skip
    err = _refused(["plan", str(goal), "-o", str(tmp_path / "planned.toml")], capsys)
    assert "infeasible plan: arrival window" in err and "1000000000000.0 m" in err
    assert not (tmp_path / "planned.toml").exists()

"""Outputs under real faults: a full disk (a small tmpfs), a read-only folder, a folder, a FIFO
or a link to the mission as the output, and Ctrl-C (SIGINT to the process group, as a terminal
sends it) early, mid-flight and while the results are written.

A results file at the target is always either the previous file, untouched, or a readable one
whose ``completed`` says whether it holds the whole flight; Ctrl-C ends with status 130 and one
line; nothing prints a traceback.
"""

from __future__ import annotations

import ctypes
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest
from test_results import FLEET_SIGNALS, VEHICLE_SIGNALS, VEHICLES, writer

from analysis import interrupts
from analysis.cli import main
from analysis.engines.results import ResultsError, read_results

ROOT = Path(__file__).resolve().parents[1]
SINGLE_UAV = ROOT / "examples" / "single_uav.toml"
FORMATS = (".h5", ".csv", ".npz")
OLD = b"the previous results\n"
T_FINAL, DT = 3000.0, 0.01  # a flight long enough to be interrupted (about 10 s of wall time)


@pytest.fixture
def tmpfs(tmp_path: Path) -> Iterator[Callable[..., Path]]:
    """``tmpfs(size, read_only=False)``: a fresh tmpfs folder; skipped where it cannot be made."""
    mounted: list[Path] = []

    def mount(size: str, read_only: bool = False) -> Path:
        if os.geteuid() != 0:
            pytest.skip("mounting a tmpfs needs root")
        folder = tmp_path / f"mnt{len(mounted)}"
        folder.mkdir()
        options = f"size={size}" + (",ro" if read_only else "")
        done = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(folder)],
                              capture_output=True, text=True, check=False)  # fmt: skip
        if done.returncode != 0:
            pytest.skip(f"cannot mount a tmpfs: {done.stderr.strip()}")
        mounted.append(folder)
        return folder

    try:
        yield mount
    finally:
        for folder in mounted:
            subprocess.run(["umount", "-l", str(folder)], check=False)


@pytest.fixture(scope="module")
def long_mission(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """single_uav with t_final = 3000 s; its kernels compiled (the timing of the tests below)."""
    folder = tmp_path_factory.mktemp("long")
    text = SINGLE_UAV.read_text().replace("t_final = 160.0", f"t_final = {T_FINAL}")
    assert f"t_final = {T_FINAL}" in text
    path = folder / "long.toml"
    path.write_text(text)
    assert main(["warm-up"]) == 0
    return path


def _blocks(k0: int, rows: int) -> tuple[np.ndarray, dict, dict]:
    """Rows k0..k0+rows-1 of the signals of ``test_results.writer``."""
    rng = np.random.default_rng(k0)
    vehicle = {
        s.name: rng.normal(size=(rows, len(VEHICLES), *s.shape)).astype(s.dtype)
        for s in VEHICLE_SIGNALS
    }
    fleet = {s.name: rng.normal(size=(rows, *s.shape)).astype(s.dtype) for s in FLEET_SIGNALS}
    return np.arange(k0, k0 + rows) * DT, vehicle, fleet


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if ".part" in p.name)


# --- a full disk ---------------------------------------------------------------------------


@pytest.mark.parametrize("suffix", FORMATS)
def test_a_full_disk_is_refused_before_the_flight(tmpfs, suffix, capsys):
    folder = tmpfs("200k")
    out = folder / f"x{suffix}"
    out.write_bytes(OLD)
    assert main(["simulate", str(SINGLE_UAV), "-o", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert f"fleetcert: error: -o {out}: the results need about " in err and "free" in err
    assert out.read_bytes() == OLD and _leftovers(folder) == []


@pytest.mark.parametrize("suffix", FORMATS)
def test_a_disk_that_fills_during_the_run(tmpfs, suffix):
    """HDF5 stops before the disk is full and keeps what it wrote, marked partial; CSV and npz
    (written at close) meet the full disk, remove their temporary file and keep the old one."""
    folder = tmpfs("3m")
    out = folder / f"x{suffix}"
    out.write_bytes(OLD)
    w = writer(out, chunk=512)
    with pytest.raises(ResultsError, match=rf"disk full writing {out} at t = ") as caught:
        for k in range(0, 10**6, 512):
            w.extend(*_blocks(k, 512))
        w.close(completed=True)
    assert _leftovers(folder) == []
    with pytest.raises(ResultsError, match="disk full"):  # the writer stays ended
        w.close(completed=True)
    if suffix == ".h5":
        assert "(completed: false)" in str(caught.value)
        results = read_results(out)
        assert not results.attrs["completed"] and results.attrs["reason"].startswith("disk full")
        assert len(results.time) > 0 and results.attrs["t_stop"] == results.time[-1]
    else:
        assert f"kept the previous {out} as it was" in str(caught.value)
        assert out.read_bytes() == OLD


def test_simulate_on_a_disk_another_file_fills(tmpfs):
    """Room at the start (the check passes), none once the flight runs: exit status 2 and one
    line that says what was kept; the target is the old file or a partial that says so."""
    folder = tmpfs("8m")
    out = folder / "x.h5"
    out.write_bytes(OLD)
    for _ in range(5):  # a loaded machine may end the flight before the disk is filled
        process = _start(["simulate", str(SINGLE_UAV), "-o", str(out), "--quiet"], folder)
        _wait_for(lambda p=process: bool(_parts(out)) or p.poll() is not None)
        if process.poll() is None:
            break
        out.write_bytes(OLD)
    with open(folder / "filler", "wb") as filler:
        filler.write(bytes(shutil.disk_usage(folder).free - 150_000))
    _, err = process.communicate(timeout=120)
    assert process.returncode == 2, err
    err = "".join(
        line
        for line in err.splitlines(keepends=True)
        if not line.startswith("fleetcert: compiling")
    )  # a cold kernel cache says so
    assert err.startswith(f"fleetcert: error: disk full writing {out} at t = ")
    assert err.count("\n") == 1 and _leftovers(folder) == []
    if "kept the previous" in err:
        assert out.read_bytes() == OLD
    else:
        results = read_results(out)
        assert not results.attrs["completed"] and "(completed: false)" in err


FILL_WITHOUT_MARGIN = """
import sys
sys.path[:0] = [{tests!r}, {root!r}]
from pathlib import Path
from analysis.engines import results
from analysis.engines.results import ResultsError
from test_output_faults import _blocks
from test_results import writer
results._MARGIN = -10**9  # no room kept: HDF5 itself meets the full disk
w = writer(Path({out!r}), chunk=512)
try:
    for k in range(0, 10**6, 512):
        w.extend(*_blocks(k, 512))
except ResultsError as exc:
    print(exc)
"""


def test_hdf5_that_meets_a_full_disk_does_not_crash(tmpfs):
    """A write HDF5 itself fails on (another process took the room) ends in a ResultsError, the
    temporary file removed, the old file kept: no "Can't destroy cache", no bus error at exit."""
    folder = tmpfs("2m")
    out = folder / "x.h5"
    out.write_bytes(OLD)
    code = FILL_WITHOUT_MARGIN.format(tests=str(ROOT / "tests"), root=str(ROOT), out=str(out))
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120, check=False)  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert f"disk full writing {out} at t = " in done.stdout
    assert f"kept the previous {out} as it was" in done.stdout
    assert "Traceback" not in done.stderr and "Exception ignored" not in done.stderr
    assert out.read_bytes() == OLD and _leftovers(folder) == []


# --- unfit output paths --------------------------------------------------------------------


def _commands(folder: Path) -> dict[str, list[str]]:
    """Every command that writes, each writing into ``folder``."""
    return {
        "simulate h5": ["simulate", str(SINGLE_UAV), "-o", str(folder / "x.h5"), "--quiet"],
        "simulate csv": ["simulate", str(SINGLE_UAV), "-o", str(folder / "x.csv"), "--quiet"],
        "simulate npz": ["simulate", str(SINGLE_UAV), "-o", str(folder / "x.npz"), "--quiet"],
        "plan": ["plan", str(ROOT / "examples" / "plan_ring10.toml"), "-o", str(folder / "p.toml")],
        "report": ["report", str(SINGLE_UAV), "--no-flight", "-o", str(folder / "r.pdf")],
        "examples": ["examples", "--copy", str(folder / "examples")],
        "fmus build": ["fmus", "build", "--out", str(folder / "fmus")],
    }


@pytest.mark.parametrize("command", list(_commands(Path("."))))
def test_a_read_only_folder_is_refused_before_any_work(tmpfs, command, capsys):
    folder = tmpfs("1m", read_only=True)
    assert main(_commands(folder)[command]) == 2
    err = capsys.readouterr().err
    assert "is not writable (Read-only file system)" in err and "Traceback" not in err
    assert err.startswith("fleetcert: error: ") and err.count("\n") == 1


def test_simulate_plot_into_a_read_only_folder_is_refused(tmpfs, tmp_path, capsys):
    folder = tmpfs("1m", read_only=True)
    argv = ["simulate", str(SINGLE_UAV), "-o", str(tmp_path / "x.h5"), "--plot", str(folder)]
    assert main(argv) == 2
    assert f"--plot {folder}: the folder {folder} is not writable" in capsys.readouterr().err
    assert not (tmp_path / "x.h5").exists()


@pytest.mark.parametrize("suffix", FORMATS)
@pytest.mark.parametrize("kind", ["folder", "fifo", "symlink to the mission"])
def test_unfit_output_files(tmp_path, suffix, kind, capsys):
    mission = tmp_path / "single_uav.toml"
    mission.write_bytes(SINGLE_UAV.read_bytes())
    out = tmp_path / f"x{suffix}"
    if kind == "folder":
        out.mkdir()
    elif kind == "fifo":
        os.mkfifo(out)
    else:
        out.symlink_to(mission)
    assert main(["simulate", str(mission), "-o", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    expected = {"folder": "is a folder", "fifo": "not a regular file"}.get(kind, "would destroy")
    assert err.startswith(f"fleetcert: error: -o {out}: ") and expected in err
    assert mission.read_bytes() == SINGLE_UAV.read_bytes()


def test_report_refuses_an_output_that_is_its_results_file(tmp_path, capsys):
    results = tmp_path / "flight.h5"
    with writer(results) as w:
        w.extend(*_blocks(0, 3))
    before = results.read_bytes()
    out = tmp_path / "r.pdf"
    out.symlink_to(results)
    argv = ["report", str(SINGLE_UAV), "--results", str(results), "-o", str(out)]
    assert main(argv) == 2
    assert f"-o {out}: is the input {results}" in capsys.readouterr().err
    assert results.read_bytes() == before


# --- Ctrl-C --------------------------------------------------------------------------------


def _start(argv: list[str], cwd: Path) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.Popen([sys.executable, "-m", "analysis", *argv], cwd=cwd, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)  # fmt: skip


def _ctrl_c(process: subprocess.Popen, times: int = 1) -> tuple[int, str]:
    """SIGINT to the process group (``times`` in a row, as a user who presses twice)."""
    for _ in range(times):
        try:
            os.killpg(process.pid, signal.SIGINT)
        except ProcessLookupError:
            break
        time.sleep(0.05)
    _, err = process.communicate(timeout=120)
    return process.returncode, err


def _check_interrupted(code: int, err: str, out: Path) -> None:
    lines = [line for line in err.splitlines() if not line.startswith("fleetcert: compiling")]
    assert code == 130, err
    assert len(lines) == 1 and lines[0].startswith("fleetcert: interrupted (Ctrl-C)"), err
    assert "Traceback" not in err and "Exception ignored" not in err
    assert _leftovers(out.parent) == []
    if out.read_bytes() == OLD:
        return
    results = read_results(out)
    rows = round(T_FINAL / DT) + 1
    if results.attrs["completed"]:
        assert len(results.time) == rows
    else:
        assert results.attrs["reason"] == f"interrupted (Ctrl-C) at t = {results.time[-1]:.6g} s"
        assert len(results.time) < rows
        assert lines[0] == (
            f"fleetcert: interrupted (Ctrl-C); partial results up to t = "
            f"{results.time[-1]:.6g} s in {out.name}"
        )


def _wait_for(condition: Callable[[], bool], timeout: float = 60.0) -> None:
    end = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < end, "timed out"
        time.sleep(0.01)


@pytest.mark.parametrize("suffix", FORMATS)
def test_ctrl_c_early_keeps_the_old_file(long_mission, suffix):
    out = long_mission.parent / f"early{suffix}"
    out.write_bytes(OLD)
    process = _start(["simulate", long_mission.name, "-o", out.name, "--quiet"],
                     long_mission.parent)  # fmt: skip
    time.sleep(0.5)  # importing
    code, err = _ctrl_c(process)
    _check_interrupted(code, err, out)
    assert out.read_bytes() == OLD
    assert err.strip() == "fleetcert: interrupted (Ctrl-C)"


@pytest.mark.parametrize("suffix", FORMATS)
def test_ctrl_c_mid_flight_leaves_an_honest_partial_file(long_mission, suffix):
    out = long_mission.parent / f"mid{suffix}"
    early, late, wait = 0.0, math.inf, 3.0
    for _ in range(8):  # CSV and npz show nothing until the end: bisect for a time mid-flight
        out.write_bytes(OLD)
        process = _start(["simulate", long_mission.name, "-o", out.name, "--quiet"],
                         long_mission.parent)  # fmt: skip
        if suffix == ".h5":  # flying once the streamed file holds rows
            _wait_for(lambda: any(_rows(p) for p in _parts(out)))
        else:
            time.sleep(wait)
        code, err = _ctrl_c(process)
        if code != 0:
            _check_interrupted(code, err, out)
        if code == 0 or out.read_bytes() != OLD and read_results(out).attrs["completed"]:
            late = wait  # flown before the Ctrl-C
        elif out.read_bytes() == OLD:
            early = wait  # before the first tick
        else:
            break
        wait = early * 1.5 + 1.0 if math.isinf(late) else (early + late) / 2
    results = read_results(out)
    assert not results.attrs["completed"] and len(results.time) > 0


def _parts(out: Path) -> list[Path]:
    return list(out.parent.glob(f".{out.stem}.*.part{out.suffix}"))


def _rows(path: Path) -> int:
    """Rows of a streamed file so far (0 until it is open for SWMR reading)."""
    try:
        return len(read_results(path).time)
    except ResultsError:
        return 0


@pytest.mark.parametrize("suffix", FORMATS)
def test_ctrl_c_twice_while_the_partial_file_is_written(long_mission, suffix):
    """The second Ctrl-C lands while the partial file is written (CSV and npz: once their
    temporary file appears); it is dropped: no half-written file, no traceback."""
    out = long_mission.parent / f"twice{suffix}"
    out.write_bytes(OLD)
    process = _start(["simulate", long_mission.name, "-o", out.name, "--quiet"],
                     long_mission.parent)  # fmt: skip
    time.sleep(5.0 if suffix == ".h5" else 2.5)  # CSV and npz fly faster (written at the end)
    os.killpg(process.pid, signal.SIGINT)
    if suffix != ".h5":
        _wait_for(lambda: bool(_parts(out)) or process.poll() is not None)
    code, err = _ctrl_c(process, times=2)
    _check_interrupted(code, err, out)


def test_ctrl_c_at_the_end_of_a_complete_write(long_mission):
    """Ctrl-C while a completed flight's CSV is written: the whole file lands, then 130."""
    out = long_mission.parent / "end.csv"
    out.write_bytes(OLD)
    mission = long_mission.parent / "short.toml"
    mission.write_text(long_mission.read_text().replace(f"t_final = {T_FINAL}", "t_final = 600.0"))
    process = _start(["simulate", mission.name, "-o", out.name, "--quiet"], mission.parent)
    _wait_for(lambda: bool(_parts(out)) or process.poll() is not None)
    code, err = _ctrl_c(process)
    assert code in (0, 130) and "Traceback" not in err and "Exception ignored" not in err
    results = read_results(out)
    assert results.attrs["completed"] and len(results.time) == round(600.0 / DT) + 1


def test_ctrl_c_during_report(long_mission, tmp_path):
    out = tmp_path / "r.pdf"
    process = _start(["report", str(long_mission), "-o", str(out)], tmp_path)
    time.sleep(8.0)  # flying (the figure workers run beside it)
    code, err = _ctrl_c(process)
    assert code == 130, err
    assert err.strip() in ("fleetcert: interrupted (Ctrl-C)",  # still importing
                           f"fleetcert: interrupted (Ctrl-C); {out} not written"), err  # fmt: skip
    assert not out.exists() and list(tmp_path.iterdir()) == []


# --- Ctrl-C that a C callback swallows -----------------------------------------------------


def test_a_ctrl_c_a_c_callback_swallowed_is_still_seen(capsys):
    """Python cannot raise KeyboardInterrupt out of a ctypes callback (it prints "Exception
    ignored" and returns 0): the Ctrl-C is remembered, and said nothing about."""
    previous = signal.getsignal(signal.SIGINT)
    interrupts.install()
    try:

        def press() -> int:
            os.kill(os.getpid(), signal.SIGINT)
            return sum(range(1000))  # the handler runs (and raises) on the way

        assert ctypes.CFUNCTYPE(ctypes.c_int)(press)() != sum(range(1000))  # the return lost
        assert interrupts.requested()
        with pytest.raises(KeyboardInterrupt):
            interrupts.check()
    finally:
        signal.signal(signal.SIGINT, previous)
        interrupts.clear()
    assert "Exception ignored" not in capsys.readouterr().err


def test_deferred_holds_ctrl_c_until_the_block_is_done():
    previous = signal.getsignal(signal.SIGINT)
    interrupts.install()
    done = []
    try:
        with pytest.raises(KeyboardInterrupt):
            with interrupts.deferred():
                os.kill(os.getpid(), signal.SIGINT)
                done.append(1)
        with interrupts.deferred(drop=True):
            os.kill(os.getpid(), signal.SIGINT)
            done.append(2)
    finally:
        signal.signal(signal.SIGINT, previous)
        interrupts.clear()
    assert done == [1, 2]


def test_ctrl_c_inside_exec_of_source_text_still_exits_130():
    """CPython records a KeyboardInterrupt raised inside exec() of source text (numba and
    dataclasses compile that way) and, unless cleared, ends the process by SIGINT at exit."""
    script = ("import analysis.cli as cli\n"
              "cli._run = lambda argv: exec('raise KeyboardInterrupt')\n"
              "raise SystemExit(cli.main([]))\n")  # fmt: skip
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          cwd=ROOT, timeout=60)  # fmt: skip
    assert done.returncode == 130, done.stderr
    assert done.stderr == "fleetcert: interrupted (Ctrl-C)\n"

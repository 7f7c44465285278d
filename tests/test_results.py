"""Results files of ``fleetcert simulate``: round trips, killed and failed runs, checks."""

from __future__ import annotations

import math
import signal
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from analysis.engines.results import ResultsError, ResultsWriter, Signal, read_results

VEHICLES = ("uav1", "uav.2", "UAV 3")  # a dot and a space: CSV columns are not split on names
VEHICLE_SIGNALS = (
    Signal("position", (3,), "m", "inertial position"),
    Signal("R", (3, 3), "1", "attitude matrix"),
    Signal("mode", (), "1", "autopilot mode", "i4"),
    Signal("saturated", (), "1", "rate command saturated", "u1"),
)
FLEET_SIGNALS = (
    Signal("xi", (), "s", "coordination state"),
    Signal("links", (2,), "1", "links up per direction", "i4"),
)
ATTRS = {"mission_sha256": "ab" * 32, "dt": 0.01, "seed": 7, "batch_engine": True}
FORMATS = (".h5", ".csv", ".npz")


def sample(k: int, configs: int | None) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Tick k: random floats (not short decimals) and ints, ([configs,] n_vehicles, *shape)."""
    rng = np.random.default_rng(k)
    batch = () if configs is None else (configs,)

    def draw(s: Signal, size: tuple[int, ...]) -> np.ndarray:
        if s.dtype == "f8":
            return rng.normal(size=size) * 10.0 ** rng.integers(-8, 8)
        return rng.integers(0, 200, size=size).astype(s.dtype)

    vehicle = {s.name: draw(s, (*batch, len(VEHICLES), *s.shape)) for s in VEHICLE_SIGNALS}
    return vehicle, {s.name: draw(s, (*batch, *s.shape)) for s in FLEET_SIGNALS}


def writer(path: Path, configs: int | None = None, chunk: int = 8) -> ResultsWriter:
    return ResultsWriter(
        path,
        vehicles=VEHICLES,
        vehicle_signals=VEHICLE_SIGNALS,
        fleet_signals=FLEET_SIGNALS,
        attrs=ATTRS,
        configs=configs,
        chunk=chunk,
    )


def tick_time(k: int) -> float:
    return 0.01 * k + 1e-13 * k * k  # not a short decimal either


def check_rows(results, rows: int, configs: int | None) -> None:
    """``results`` holds exactly ticks 0..rows-1 of ``sample``, with the shapes of the spec."""
    assert results.vehicles == VEHICLES
    np.testing.assert_array_equal(results.time, [tick_time(k) for k in range(rows)])
    samples = [sample(k, configs) for k in range(rows)]
    batch = () if configs is None else (configs,)
    for s in VEHICLE_SIGNALS:
        for i, v in enumerate(VEHICLES):
            got = results.vehicle[v][s.name]
            assert got.dtype == np.dtype(s.dtype)
            assert got.shape == (*batch, rows, *s.shape)
            want = np.array(
                [vs[s.name][..., i, *[slice(None)] * len(s.shape)] for vs, _ in samples]
            )
            want = want.reshape(rows, *batch, *s.shape)
            np.testing.assert_array_equal(got, want if configs is None else np.swapaxes(want, 0, 1))
    for s in FLEET_SIGNALS:
        got = results.fleet[s.name]
        assert got.dtype == np.dtype(s.dtype)
        assert got.shape == (*batch, rows, *s.shape)
        want = np.array([fs[s.name] for _, fs in samples]).reshape(rows, *batch, *s.shape)
        np.testing.assert_array_equal(got, want if configs is None else np.swapaxes(want, 0, 1))


def write(path: Path, rows: int, configs: int | None = None) -> ResultsWriter:
    w = writer(path, configs)
    for k in range(rows):
        w.append(tick_time(k), *sample(k, configs))
    return w


@pytest.mark.parametrize("configs", [None, 4])
@pytest.mark.parametrize("suffix", FORMATS)
def test_round_trip(tmp_path, suffix, configs):
    path = tmp_path / f"run{suffix}"
    summary = {"min_separation": np.float64(3.25), "arrivals": np.arange(3), "ok": np.bool_(True)}
    write(path, 21, configs).close(completed=True, summary=summary)  # 2 chunks of 8 and 5 rows
    results = read_results(path)
    check_rows(results, 21, configs)
    assert results.units == {
        "position": "m",
        "R": "1",
        "mode": "1",
        "saturated": "1",
        "xi": "s",
        "links": "1",
    }
    assert results.attrs == {
        **ATTRS,
        "completed": True,
        "reason": "",
        "t_stop": tick_time(20),
        "configs": configs,
    }
    assert results.summary == {"min_separation": 3.25, "arrivals": [0, 1, 2], "ok": True}
    assert [type(results.attrs[k]) for k in ATTRS] == [str, float, int, bool]


@pytest.mark.parametrize("suffix", FORMATS)
def test_run_without_a_tick(tmp_path, suffix):
    path = tmp_path / f"run{suffix}"
    writer(path).close(completed=False, reason="mission rejected")
    results = read_results(path)
    check_rows(results, 0, None)
    assert not results.attrs["completed"]
    assert results.attrs["reason"] == "mission rejected"
    assert math.isnan(results.attrs["t_stop"])
    assert results.summary == {}


def test_hdf5_layout(tmp_path):
    path = tmp_path / "run.hdf5"
    write(path, 10, configs=2).close(completed=True, summary={"n": 1})
    with h5py.File(path, "r") as f:
        assert f.attrs["format"] == "fleetcert-results" and f.attrs["format_version"] == 1
        assert f.attrs["mission_sha256"] == ATTRS["mission_sha256"] and f.attrs["completed"]
        assert f.attrs["t_stop"] == tick_time(9) and f.attrs["summary"] == '{"n": 1}'
        assert f["time"].shape == (10,) and f["time"].attrs["unit"] == "s"
        assert list(f["vehicles"]) == list(VEHICLES)  # mission order, not alphabetical
        position = f["vehicles/uav.2/position"]
        assert position.shape == (2, 10, 3) and position.maxshape == (2, None, 3)
        assert position.chunks == (2, 8, 3)
        assert dict(position.attrs) == {"unit": "m", "description": "inertial position"}
        assert f["fleet/links"].dtype == np.int32 and f["fleet/xi"].attrs["unit"] == "s"


def test_csv_layout(tmp_path):
    path = tmp_path / "run.csv"
    write(path, 3, configs=2).close(completed=True, summary={"n": 1})
    lines = path.read_text().splitlines()
    comments = {line[2:].split(": ", 1)[0]: line for line in lines if line.startswith("# ")}
    assert comments["mission_sha256"] == f'# mission_sha256: "{ATTRS["mission_sha256"]}"'
    assert comments["completed"] == "# completed: true"
    assert comments["summary"] == '# summary: {"n": 1}'
    columns = lines[len(comments)].split(",")
    assert columns[:5] == [
        "time",
        "config",
        "uav1.position.0",
        "uav1.position.1",
        "uav1.position.2",
    ]
    assert columns[5:7] == ["uav1.R.0.0", "uav1.R.0.1"] and columns[-1] == "fleet.links.1"
    units = comments["units"].removeprefix("# units: ")
    assert units.startswith('["s", "1", "m", "m", "m", "1"') and units.endswith('"s", "1", "1"]')
    assert len(lines) == len(comments) + 1 + 3 * 2  # a row per time and config
    assert [line.split(",")[1] for line in lines[-2:]] == ["0", "1"]


@pytest.mark.parametrize("suffix", FORMATS)
def test_failure_inside_with_keeps_rows_and_reason(tmp_path, suffix):
    path = tmp_path / f"run{suffix}"
    with pytest.raises(RuntimeError, match="diverged"), writer(path, configs=3) as w:
        for k in range(13):
            w.append(tick_time(k), *sample(k, 3))
        raise RuntimeError("FMU 'uav1' diverged at t=0.13")
    results = read_results(path)
    check_rows(results, 13, 3)
    assert not results.attrs["completed"]
    assert results.attrs["reason"] == "FMU 'uav1' diverged at t=0.13"
    assert results.attrs["t_stop"] == tick_time(12)


@pytest.mark.parametrize("suffix", FORMATS)
def test_ctrl_c_inside_with(tmp_path, suffix):
    path = tmp_path / f"run{suffix}"
    with pytest.raises(KeyboardInterrupt), writer(path) as w:
        w.append(0.0, *sample(0, None))
        raise KeyboardInterrupt
    results = read_results(path)
    assert len(results.time) == 1
    assert not results.attrs["completed"]
    assert results.attrs["reason"] == "interrupted (Ctrl-C)"


def test_with_block_closes_once(tmp_path):
    """A clean exit closes as completed; after an explicit close the exit changes nothing."""
    with writer(tmp_path / "a.npz") as w:
        w.append(0.0, *sample(0, None))
    assert read_results(tmp_path / "a.npz").attrs["completed"]
    with writer(tmp_path / "b.npz") as w:
        w.close(completed=False, reason="stopped at the first gate")
    assert read_results(tmp_path / "b.npz").attrs["reason"] == "stopped at the first gate"
    with pytest.raises(RuntimeError, match="closed"):
        w.append(1.0, *sample(1, None))
    with pytest.raises(RuntimeError, match="closed"):
        w.close(completed=True)
    with pytest.raises(TypeError, match="not JSON-able"), writer(tmp_path / "c.h5") as w:
        w.close(completed=True, summary={"path": object()})
    results = read_results(tmp_path / "c.h5")
    assert not results.attrs["completed"] and "not JSON-able" in results.attrs["reason"]


def streamed(path: Path) -> Path:
    """The temporary file an HDF5 run to ``path`` streams into until the writer closes."""
    (part,) = path.parent.glob(f".{path.stem}.*.part{path.suffix}")
    return part


KILLED_WRITER = """
import sys, time
sys.path[:0] = [{tests!r}, {root!r}]
from test_results import sample, tick_time, writer
w = writer({path!r}, chunk=8)
for k in range({rows}):
    w.append(tick_time(k), *sample(k, None))
print("ready", flush=True)
k = {rows}
while {keep_writing}:
    w.append(tick_time(k), *sample(k, None))
    k += 1
    time.sleep(0.001)
time.sleep(600)
"""


@pytest.mark.parametrize(("rows", "keep_writing"), [(29, False), (29, True), (0, False)])
def test_hdf5_of_a_killed_run_is_readable(tmp_path, rows, keep_writing):
    """SIGKILL leaves every flushed chunk (multiples of 8 rows) and completed False."""
    path = tmp_path / "killed.h5"
    code = KILLED_WRITER.format(
        tests=str(Path(__file__).parent),
        root=str(Path(__file__).parents[1]),
        path=str(path),
        rows=rows,
        keep_writing=keep_writing,
    )
    process = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        assert process.stdout.readline() == "ready\n"
        path = streamed(path)  # the run is streamed beside its target until it closes
        live = read_results(path)  # SWMR: readable while the writer holds it open
        assert len(live.time) >= rows // 8 * 8
        check_rows(live, len(live.time), None)
        assert live.attrs["reason"] == "running"
    finally:
        process.send_signal(signal.SIGKILL)
        process.wait(timeout=30)
    results = read_results(path)
    written = len(results.time)
    assert written % 8 == 0 and (written >= 24 if keep_writing else written == rows // 8 * 8)
    check_rows(results, written, None)
    assert not results.attrs["completed"]
    assert results.attrs["reason"] == "running"
    assert results.summary == {}
    expected_stop = tick_time(written - 1) if written else math.nan
    np.testing.assert_equal(results.attrs["t_stop"], expected_stop)
    assert results.attrs["mission_sha256"] == ATTRS["mission_sha256"]


KILLED_IN_FLUSH = """
import os, signal, sys
import h5py
sys.path[:0] = [{tests!r}, {root!r}]
from test_results import sample, tick_time, writer
write_direct = h5py.Dataset.write_direct
def die_in_second_chunk(dataset, block, **selection):
    if dataset.name == {name!r} and dataset.shape[0] > 8:
        dataset.file.flush()  # as if HDF5 evicted the grown shape to disk
        os.kill(os.getpid(), signal.SIGKILL)
    write_direct(dataset, block, **selection)
h5py.Dataset.write_direct = die_in_second_chunk
w = writer({path!r}, chunk=8)
for k in range(20):
    w.append(tick_time(k), *sample(k, None))
"""


@pytest.mark.parametrize("name", ["/time", "/vehicles/uav.2/R"])
def test_hdf5_of_a_run_killed_inside_a_flush(tmp_path, name):
    """Grown but unwritten rows of the chunk being flushed are not read back."""
    path = tmp_path / "killed.h5"
    code = KILLED_IN_FLUSH.format(
        tests=str(Path(__file__).parent), root=str(Path(__file__).parents[1]), path=str(path),
        name=name,
    )  # fmt: skip
    process = subprocess.run([sys.executable, "-c", code], timeout=60, check=False)
    assert process.returncode == -signal.SIGKILL
    path = streamed(path)
    with h5py.File(path, "r", swmr=True) as f:
        assert f[name].shape[0] == 16  # the kill came after the resize
    results = read_results(path)
    check_rows(results, 8, None)
    assert results.attrs["reason"] == "running"


@pytest.mark.parametrize("configs", [None, 2])
def test_shape_errors_name_signal_and_shape(tmp_path, configs):
    w = writer(tmp_path / "run.npz", configs)
    batch = () if configs is None else (configs,)
    vehicle, fleet = sample(0, configs)
    bad = {**vehicle, "R": np.zeros((*batch, 2, 3, 3))}
    with pytest.raises(
        ValueError, match=rf"vehicle signal 'R': expected shape \({configs or ''}.*3, 3, 3\)"
    ):
        w.append(0.0, bad, fleet)
    with pytest.raises(ValueError, match=r"fleet signal 'links': expected shape .*got \(\)"):
        w.append(0.0, vehicle, {**fleet, "links": np.int32(1)})
    with pytest.raises(ValueError, match=r"missing \['mode'\], unknown \['speed'\]"):
        w.append(0.0, {**{k: v for k, v in vehicle.items() if k != "mode"}, "speed": 1.0}, fleet)
    with pytest.raises(ValueError, match=r"fleet signals: missing \['xi'\], unknown \[\]"):
        w.append(0.0, vehicle, {"links": fleet["links"]})
    w.append(0.0, vehicle, fleet)  # the rejected ticks left nothing behind
    with pytest.raises(ValueError, match="does not follow"):
        w.append(0.0, vehicle, fleet)
    w.close(completed=True)
    check_rows(read_results(tmp_path / "run.npz"), 1, configs)


def test_bad_suffix_and_missing_folder(tmp_path):
    with pytest.raises(ResultsError, match=r"'\.txt'.*\.h5, \.hdf5, \.csv, \.npz"):
        writer(tmp_path / "run.txt")
    with pytest.raises(ResultsError, match="no-such-folder.* does not exist"):
        writer(tmp_path / "no-such-folder" / "run.h5")
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(ResultsError, match="'.json'"):
        read_results(tmp_path / "run.json")
    with pytest.raises(ResultsError, match="no such results file"):
        read_results(tmp_path / "run.h5")


def test_bad_names_and_attrs(tmp_path):
    path = tmp_path / "run.h5"
    with pytest.raises(ResultsError, match=r"run.h5: vehicle names \['a/b'\]"):
        ResultsWriter(path, vehicles=["a/b"], vehicle_signals=[], fleet_signals=[], attrs={})
    with pytest.raises(ValueError, match=r"signal names \['xi'\] are given more than once"):
        ResultsWriter(
            path,
            vehicles=["a"],
            vehicle_signals=FLEET_SIGNALS[:1],
            fleet_signals=FLEET_SIGNALS,
            attrs={},
        )
    with pytest.raises(ValueError, match="'completed' is reserved"):
        ResultsWriter(
            path, vehicles=["a"], vehicle_signals=[], fleet_signals=[], attrs={"completed": 1}
        )
    with pytest.raises(ValueError, match=r"attr 'paths': \[1\] is not"):
        ResultsWriter(
            path, vehicles=["a"], vehicle_signals=[], fleet_signals=[], attrs={"paths": [1]}
        )
    with pytest.raises(ValueError, match="shape"):
        Signal("p", (0,), "m", "empty")
    with pytest.raises(ValueError, match="not numeric"):
        Signal("label", (), "1", "text", "U8")
    assert not path.exists()


def test_foreign_files_are_refused(tmp_path):
    with h5py.File(tmp_path / "other.h5", "w") as f:
        f["x"] = [1.0]
    with pytest.raises(ResultsError, match="not a fleetcert results file"):
        read_results(tmp_path / "other.h5")
    (tmp_path / "other.csv").write_text("time,x\n0,1\n")
    with pytest.raises(ResultsError, match="not a fleetcert results file"):
        read_results(tmp_path / "other.csv")
    write(tmp_path / "run.csv", 2).close(completed=True)
    text = (tmp_path / "run.csv").read_text().replace("uav1.mode", "uav1.modes")
    (tmp_path / "run.csv").write_text(text)
    with pytest.raises(ResultsError, match="column names do not match"):
        read_results(tmp_path / "run.csv")
    write(tmp_path / "run.npz", 2).close(completed=True)
    with np.load(tmp_path / "run.npz") as z:
        arrays = dict(z)
    arrays["meta"] = np.array(
        str(arrays["meta"]).replace('"format_version": 1', '"format_version": 2')
    )
    np.savez(tmp_path / "run.npz", **arrays)
    with pytest.raises(ResultsError, match="format version 2 is newer"):
        read_results(tmp_path / "run.npz")

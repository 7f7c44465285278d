"""Several instances of one FMU in one worker process (FMUInstances): same results as separate
single-instance runs, per-instance parameters, failures that name the instance."""

from __future__ import annotations

import os
import re
import shutil
import time

import numpy as np
import pytest
from broken_fmus import FMUFactory, model_description, write_fmu

from analysis.errors import FMUError
from analysis.fmu.runner import FMUInstances, FMURunError, FMURunner

DT = 0.1
H = 1e-3  # internal Euler step of tests/broken_models/uav_kinematic.c
SAFE = 1e6  # a trigger_time the run never reaches: that instance behaves well


@pytest.fixture(scope="module")
def make_fmu(tmp_path_factory) -> FMUFactory:
    return FMUFactory(tmp_path_factory.mktemp("instances_fmus"))


def commands(t: float, k: int) -> list[float]:
    """Different, time-varying convention inputs (q_cmd, r_cmd, v_cmd) for instance k."""
    return [0.02 * (k + 1) * np.sin(t), 0.05 * (k - 1) * np.cos(2 * t), 20.0 + 2.0 * k + t]


def run_fleet(path, count, steps, dt, parameters, **options) -> list[np.ndarray]:
    with FMUInstances(path, count, **options) as fleet:
        outputs = [fleet.instantiate(0.0, parameters)]
        for n in range(steps):
            t = n * dt
            u = np.array([commands(t, k) for k in range(count)])
            outputs.append(fleet.step_array(t, dt, u))
    return outputs


def run_single(path, k, steps, dt, parameters, **options) -> list[np.ndarray]:
    with FMURunner(path, **options) as runner:
        outputs = [np.array(list(runner.instantiate(0.0, parameters).values()))]
        for n in range(steps):
            t = n * dt
            outputs.append(runner.step_array(t, dt, np.array(commands(t, k))))
    return outputs


def assert_bitwise_equal_to_single_runs(path, parameters, steps, dt) -> None:
    fleet = run_fleet(path, len(parameters), steps, dt, parameters)
    assert all(y.shape == fleet[0].shape for y in fleet)
    for k, p in enumerate(parameters):
        single = run_single(path, k, steps, dt, p)
        got = np.array([y[k] for y in fleet])
        assert np.array_equal(got, np.array(single)), f"instance {k} differs from its single run"
    assert not np.array_equal(fleet[-1][0], fleet[-1][1])  # the instances really differ


def test_instances_equal_single_instance_runs_bitwise(make_fmu):
    params = [{"tau": 0.25}, {"tau": 0.5}, {"tau": 1.0}]
    assert_bitwise_equal_to_single_runs(make_fmu("good"), params, 30, DT)


def test_instances_equal_single_runs_with_unit_conversion(make_fmu):
    path = make_fmu("good", units={"v": "kn", "v_cmd": "kn", "vx": "kn", "x": "ft"})
    assert_bitwise_equal_to_single_runs(path, [{}, {"tau": 0.3}], 20, DT)


def _project_uav(version: str):
    missing = [tool for tool in ("gcc", "cmake") if shutil.which(tool) is None]
    if missing:
        pytest.skip(f"cannot build UAV FMI {version}: {' and '.join(missing)} not found")
    from analysis.fmu.build import ensure_fmu

    return ensure_fmu("UAV", version)


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_project_uav_instances_equal_single_runs(version):
    params = [{"x0": 0.0, "v0": 20.0}, {"x0": 50.0, "y0": -30.0, "v0": 22.0}, {"psi0": 0.5}]
    assert_bitwise_equal_to_single_runs(_project_uav(version), params, 200, 0.01)


def test_per_instance_parameters_and_names(make_fmu):
    # v_{k+1} = v_k + h (v_cmd - v_k) / tau for each instance with its own tau
    taus = [0.25, 0.5, 1.0]
    with FMUInstances(make_fmu("good"), 3) as fleet:
        assert len(set(fleet.instance_names)) == 3
        assert all(n.endswith(f"_{k}") for k, n in enumerate(fleet.instance_names))
        y0 = fleet.instantiate(0.0, [{"tau": tau} for tau in taus])
        assert y0.shape == (3, len(fleet.output_names))
        u = np.tile([0.0, 0.0, 25.0], (3, 1))
        for n in range(10):
            y = fleet.step_array(n * DT, DT, u)
        log = fleet.log_tail(3)
    v = y[:, fleet.output_names.index("v")]
    expected = [25.0 - 5.0 * (1.0 - H / tau) ** 1000 for tau in taus]
    assert np.allclose(v, expected, rtol=0, atol=1e-9)
    for name in fleet.instance_names:
        assert f"instantiated {name}" in log


def test_inputs_held_when_not_given_and_outputs_writable(make_fmu):
    with FMUInstances(make_fmu("good"), 2) as fleet:
        fleet.instantiate(0.0)
        fleet.step_array(0.0, DT, np.array([[0.0, 0.0, 25.0], [0.0, 0.0, 15.0]]))
        y = fleet.step_array(DT, DT)
        y[0, 0] = -1.0  # the caller owns its arrays
    v = y[:, fleet.output_names.index("v")]
    assert v[0] > 20.0 > v[1]


@pytest.mark.parametrize(
    ("behaviour", "words"),
    [
        ("segfault", ["SIGSEGV"]),
        ("abort", ["SIGABRT", "internal consistency check failed"]),
        ("oom", ["memory limit of 256 MiB"]),
    ],
)
def test_crash_in_one_instance_names_it_and_the_caller_keeps_its_samples(
    make_fmu, behaviour, words
):
    path = make_fmu(behaviour, trigger_time=True)
    fleet = FMUInstances(path, 3, memory_limit=256 << 20)
    kept = []
    try:
        kept.append(fleet.instantiate(0.0, [{"trigger_time": SAFE}, {}, {"trigger_time": SAFE}]))
        with pytest.raises(FMURunError) as info:
            for n in range(10):
                kept.append(fleet.step_array(n * DT, DT))
    finally:
        fleet.close()
    err = info.value
    assert err.instance == 1 and err.function == "fmi2DoStep" and err.time == pytest.approx(0.5)
    assert str(err).startswith(f"FMU {path.name} instance 1: fmi2DoStep at t = 0.5 s: ")
    for w in words:
        assert w in str(err)
    assert len(kept) == 6 and all(np.isfinite(y).all() for y in kept)  # up to t = 0.5
    assert not fleet.folder.exists()
    with pytest.raises(FMUError, match="already failed|closed"):
        fleet.step_array(0.5, DT)


def test_hang_in_one_instance_is_killed_after_its_own_timeout(make_fmu):
    path = make_fmu("hang", trigger_time=True)
    with FMUInstances(path, 4, timeout=1.0) as fleet:
        fleet.instantiate(0.0, [{"trigger_time": SAFE}] * 3 + [{"trigger_time": 0.3}])
        for n in range(3):
            fleet.step_array(n * DT, DT)
        start = time.monotonic()
        with pytest.raises(FMURunError) as info:
            fleet.step_array(0.3, DT)
        elapsed = time.monotonic() - start
    err = info.value
    assert err.instance == 3 and "instance 3: fmi2DoStep at t = 0.3 s" in str(err)
    assert "timeout" in err.reason
    assert elapsed < 3.0  # one timeout, not one per instance (4 s)
    assert not fleet.folder.exists()


def test_nan_in_one_instance_names_the_variable_and_the_instance(make_fmu):
    path = make_fmu("nan", trigger_time=True)
    with FMUInstances(path, 3) as fleet:
        fleet.instantiate(
            0.0, [{"trigger_time": SAFE}, {"trigger_time": SAFE}, {"trigger_time": 0.3}]
        )
        fleet.step_array(0.0, DT)
        last = fleet.step_array(DT, DT)
        with pytest.raises(FMURunError) as info:
            fleet.step_array(2 * DT, DT)
    err = info.value
    assert err.instance == 2 and err.function == "fmi2GetReal"
    assert "instance 2: fmi2GetReal at t = 0.3 s: output 'y' = nan is not finite" in str(err)
    assert np.isfinite(last).all()
    assert fleet.exit_code == 0  # the worker ended the instances normally


@pytest.mark.parametrize(("behaviour", "status"), [("error", 3), ("fatal", 4), ("discard", 2)])
def test_fmi_status_in_one_instance_ends_the_run_by_the_rules(make_fmu, behaviour, status):
    # the model aborts on calls the standard forbids: exit code 0 shows that close() after the
    # failure of instance 1 made only the calls allowed (none after Fatal, only free after Error)
    path = make_fmu(behaviour, trigger_time=True)
    with FMUInstances(path, 3) as fleet:
        fleet.instantiate(0.0, [{"trigger_time": SAFE}, {"trigger_time": 0.2}, {}])
        for n in range(2):
            fleet.step_array(n * DT, DT)
        with pytest.raises(FMURunError) as info:
            fleet.step_array(0.2, DT)
        with pytest.raises(FMUError, match="already failed"):
            fleet.step_array(0.2, DT)
    err = info.value
    assert err.instance == 1 and err.function == "fmi2DoStep" and err.status == status
    assert f"FMU {path.name} instance 1: fmi2DoStep at t = 0.2 s" in str(err)
    if behaviour == "discard":
        assert err.terminated is True and err.last_successful_time == pytest.approx(0.2)
    assert fleet.exit_code == 0


def test_error_at_initialization_names_the_instance(make_fmu):
    with FMUInstances(make_fmu("good"), 3) as fleet:
        with pytest.raises(FMURunError) as info:
            fleet.instantiate(0.0, [{}, {}, {"tau": -1.0}])
    assert info.value.instance == 2 and info.value.function == "fmi2ExitInitializationMode"
    assert "instance 2: fmi2ExitInitializationMode at t = 0 s" in str(info.value)
    assert fleet.exit_code == 0 and not fleet.folder.exists()


def test_bad_shapes_and_arguments_are_clear_errors(make_fmu):
    path = make_fmu("good")
    for count in (0, -1, 1.5, True):
        with pytest.raises(FMUError, match="count = .*expected a whole number"):
            FMUInstances(path, count)
    with FMUInstances(path, 3) as fleet:
        with pytest.raises(FMUError, match="before instantiate"):
            fleet.step_array(0.0, DT, np.zeros((3, 3)))
        with pytest.raises(FMUError, match="2 parameter mappings for 3 instances"):
            fleet.instantiate(0.0, [{}, {}])
        with pytest.raises(FMUError, match="sequence of 3 mappings"):
            fleet.instantiate(0.0, {"tau": 1.0})
        with pytest.raises(FMUError, match="instance 0: parameters are a str, expected a mapping"):
            fleet.instantiate(0.0, "abc")
        with pytest.raises(FMUError, match="instance 1: no parameter 'tau_x'"):
            fleet.instantiate(0.0, [{}, {"tau_x": 1.0}, {}])
        with pytest.raises(
            FMUError, match="instance 2: parameter 'v' is a continuous output variable"
        ):
            fleet.instantiate(0.0, [{}, {}, {"v": 1.0}])
        fleet.instantiate(0.0)
        with pytest.raises(FMUError, match="instantiate.. called twice"):
            fleet.instantiate(0.0)
        for bad in (np.zeros((2, 3)), np.zeros(3), np.zeros((3, 4)), np.zeros((3, 3, 1))):
            message = (
                f"inputs of shape {bad.shape}, expected (3, 3): one row per instance, "
                "columns q_cmd, r_cmd, v_cmd"
            )
            with pytest.raises(FMUError, match=re.escape(message)):
                fleet.step_array(0.0, DT, bad)
        with pytest.raises(FMUError, match="not a numeric array"):
            fleet.step_array(0.0, DT, [["a", "b", "c"]] * 3)
        u = np.zeros((3, 3))
        u[1, 2] = np.inf
        with pytest.raises(FMUError, match="instance 1: input 'v_cmd' = inf, expected a finite"):
            fleet.step_array(0.0, DT, u)
        with pytest.raises(FMUError, match="expected finite t, dt > 0"):
            fleet.step_array(0.0, 0.0)
        y = fleet.step_array(0.0, DT)  # the bad calls changed nothing
        assert y.shape == (3, len(fleet.output_names)) and np.isfinite(y).all()


def test_fmu_that_allows_one_instance_per_process_is_refused(make_fmu, tmp_path):
    xml = model_description("uav_good").replace(
        'canHandleVariableCommunicationStepSize="true"',
        'canHandleVariableCommunicationStepSize="true" canBeInstantiatedOnlyOncePerProcess="true"',
    )
    path = write_fmu(tmp_path / "once.fmu", make_fmu.library("good"), "uav_good", xml)
    with pytest.raises(FMUError, match="canBeInstantiatedOnlyOncePerProcess"):
        FMUInstances(path, 2)
    with FMUInstances(path, 1) as fleet:
        assert fleet.instantiate(0.0).shape == (1, len(fleet.output_names))


def test_worker_folder_removed_after_close(make_fmu):
    with FMUInstances(make_fmu("good"), 2) as fleet:
        fleet.instantiate(0.0)
        folder = fleet.folder
        assert (folder / "modelDescription.xml").is_file()
    assert not folder.exists() and fleet.exit_code == 0
    fleet.close()  # closing twice is harmless


def test_the_shared_page_cannot_be_shrunk_or_grown_by_the_worker(make_fmu):
    """The page the worker shares with the caller is a sealed memfd: a worker that truncated
    it would make the caller's next access to it fault."""
    with FMUInstances(make_fmu("good"), 2) as fleet:
        fleet.instantiate(0.0)
        folder = f"/proc/{fleet._proc.pid}/fd"
        pages = [
            f for f in os.listdir(folder) if "fleetcert-fmu-page" in os.readlink(f"{folder}/{f}")
        ]
        assert len(pages) == 1
        fd = os.open(f"{folder}/{pages[0]}", os.O_RDWR)  # what the worker could do with it
        try:
            size = os.fstat(fd).st_size
            for bad in (0, size + 4096):
                with pytest.raises(PermissionError):
                    os.ftruncate(fd, bad)
        finally:
            os.close(fd)
        y = fleet.step_array(0.0, DT, np.array([commands(0.0, k) for k in range(2)]))
        assert np.isfinite(y).all()

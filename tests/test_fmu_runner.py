"""The isolated FMU runner against compiled models that crash, hang, leak, or bend FMI statuses."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest
from broken_fmus import FMUFactory

from analysis.errors import FMUError
from analysis.fmu.runner import FMURunError, FMURunner, RunSpec, run_isolated, run_many

DT = 0.1
H = 1e-3  # internal Euler step of tests/broken_models/uav_kinematic.c


@pytest.fixture(scope="module")
def make_fmu(tmp_path_factory) -> FMUFactory:
    return FMUFactory(tmp_path_factory.mktemp("runner_fmus"))


def test_good_model_speed_matches_discrete_first_order_lag(make_fmu):
    # v_{k+1} = v_k + h (v_cmd - v_k) / tau  =>  v(t) = v_cmd - (v_cmd - v0) (1 - h/tau)^(t/h)
    path = make_fmu("good")
    res = run_isolated(path, 1.0, DT, lambda t, y: {"v_cmd": 25.0}, parameters={"tau": 0.25})
    assert res.completed and res.failure is None
    assert np.allclose(res.times, np.arange(11) * DT, atol=1e-12)
    expected = 25.0 - 5.0 * (1.0 - H / 0.25) ** np.rint(res.times / H)
    assert np.allclose(res.outputs["v"], expected, rtol=0, atol=1e-9)
    # level flight along North: x is the running sum of h*v_k, y and z stay 0
    v_steps = 25.0 - 5.0 * (1.0 - H / 0.25) ** np.arange(1000)
    assert math.isclose(res.outputs["x"][-1], H * v_steps.sum(), rel_tol=1e-9)
    assert np.all(res.outputs["y"] == 0) and np.all(res.outputs["z"] == 0)


def test_neutral_inputs_hold_initial_speed_and_heading(make_fmu):
    res = run_isolated(make_fmu("good"), 0.5, DT)
    assert res.completed
    assert np.allclose(res.outputs["v"], 20.0) and np.allclose(res.outputs["x"], 20.0 * res.times)
    assert np.allclose(res.outputs["qw"], 1.0)


def test_units_are_converted_to_si_both_ways(make_fmu):
    # the FMU computes in knots and feet: 20 kn held, x grows by 20 ft per second
    path = make_fmu("good", units={"v": "kn", "v_cmd": "kn", "vx": "kn", "x": "ft"})
    kn, ft = 1852.0 / 3600.0, 0.3048
    with FMURunner(path) as runner:
        y0 = runner.instantiate(0.0)
        assert math.isclose(y0["v"], 20.0 * kn, rel_tol=1e-12)
        y = runner.step(0.0, 1.0, {"v_cmd": 20.0 * kn, "q_cmd": 0.0, "r_cmd": 0.0})
    assert math.isclose(y["v"], 20.0 * kn, rel_tol=1e-12)
    assert math.isclose(y["vx"], 20.0 * kn, rel_tol=1e-12)
    assert math.isclose(y["x"], 20.0 * ft, rel_tol=1e-9)


@pytest.mark.parametrize(
    ("behaviour", "words"),
    [
        ("segfault", ["fmi2DoStep", "SIGSEGV"]),
        ("abort", ["fmi2DoStep", "SIGABRT", "internal consistency check failed"]),
        (
            "error",
            [
                "fmi2DoStep",
                "fmi2Error",
                "FMU output: ",  # the FMU's own words, logged
                "[ERROR] DoStep refused: the model fails from t = 0.5 s",
            ],
        ),
        ("fatal", ["fmi2DoStep", "fmi2Fatal"]),
    ],
)
def test_crash_or_error_in_dostep_keeps_samples_and_names_fmu_function_time(
    make_fmu, behaviour, words
):
    res = run_isolated(make_fmu(behaviour), 1.0, DT)
    assert not res.completed
    assert f"uav_{behaviour}" in res.failure and "t = 0.5 s" in res.failure
    for w in words:
        assert w in res.failure
    assert np.allclose(res.times, np.arange(6) * DT)  # every sample up to t = 0.5
    assert res.values.shape == (6, len(res.names))


def test_hang_in_dostep_is_killed_after_the_per_call_timeout(make_fmu):
    res = run_isolated(make_fmu("hang"), 1.0, DT, timeout=1.0)
    assert not res.completed
    assert "fmi2DoStep" in res.failure and "t = 0.5 s" in res.failure
    assert "timeout" in res.failure
    assert res.times[-1] == pytest.approx(0.5)


def test_runaway_memory_is_stopped_by_the_address_space_limit(make_fmu):
    res = run_isolated(make_fmu("oom"), 1.0, DT, memory_limit=256 << 20)
    assert not res.completed
    assert "fmi2DoStep" in res.failure and "memory limit of 256 MiB" in res.failure
    assert res.times[-1] == pytest.approx(0.5)


def test_nan_output_is_an_error_naming_variable_and_value(make_fmu):
    res = run_isolated(make_fmu("nan"), 1.0, DT)
    assert not res.completed
    assert "output 'y' = nan is not finite" in res.failure
    assert res.times[-1] == pytest.approx(0.4)  # the sample at 0.5 holds the NaN: not kept
    assert np.isfinite(res.values).all()


def test_discard_queries_terminated_and_last_time_and_never_retries(make_fmu):
    # the model aborts on a second doStep after its terminating discard, so exit code 0
    # after close() also shows that the step was not retried
    with FMURunner(make_fmu("discard")) as runner:
        runner.instantiate(0.0)
        for k in range(5):
            runner.step(k * DT, DT)
        with pytest.raises(FMURunError) as info:
            runner.step(0.5, DT)
        err = info.value
        assert err.function == "fmi2DoStep" and err.status == 2
        assert err.terminated is True and err.last_successful_time == pytest.approx(0.5)
        with pytest.raises(FMUError, match="already failed"):
            runner.step(0.5, DT)
    assert runner.exit_code == 0
    res = run_isolated(make_fmu("discard"), 1.0, DT)
    assert not res.completed and "fmi2Discard" in res.failure and "incomplete" in res.failure
    assert res.times[-1] == pytest.approx(0.5)


@pytest.mark.parametrize("behaviour", ["error", "fatal"])
def test_after_error_only_free_and_after_fatal_no_call(make_fmu, behaviour):
    # the model aborts on any call the standard forbids in that state (exit code would be -6)
    with FMURunner(make_fmu(behaviour)) as runner:
        runner.instantiate(0.0)
        for k in range(5):
            runner.step(k * DT, DT)
        with pytest.raises(FMURunError):
            runner.step(0.5, DT)
    assert runner.exit_code == 0


def test_extraction_folder_removed_after_close_and_after_crash(make_fmu):
    with FMURunner(make_fmu("good")) as runner:
        runner.instantiate(0.0)
        folder = runner.folder
        assert (folder / "modelDescription.xml").is_file()
    assert not folder.exists()
    runner = FMURunner(make_fmu("segfault"))
    try:
        runner.instantiate(0.0)
        with pytest.raises(FMURunError, match="SIGSEGV"):
            for k in range(10):
                runner.step(k * DT, DT)
    finally:
        runner.close()
    assert not runner.folder.exists()


def test_campaign_records_crashed_runs_and_finishes_the_others(make_fmu):
    good, bad, hang = make_fmu("good"), make_fmu("segfault"), make_fmu("hang")
    specs = [
        RunSpec(good, 1.0, DT),
        RunSpec(bad, 1.0, DT),
        RunSpec(hang, 1.0, DT, options={"timeout": 1.0}),
        RunSpec(good, 1.0, DT),
        RunSpec(good.with_name("missing.fmu"), 1.0, DT),
    ]
    results = run_many(specs, max_workers=2)
    assert [r.completed for r in results] == [True, False, False, True, False]
    assert "SIGSEGV" in results[1].failure and "timeout" in results[2].failure
    assert "no such file" in results[4].failure
    assert np.array_equal(results[0].values, results[3].values)


def test_bad_arguments_are_clear_errors(make_fmu):
    path = make_fmu("good")
    with pytest.raises(FMUError, match="timeout"):
        FMURunner(path, timeout=0)
    with FMURunner(path) as runner:
        with pytest.raises(FMUError, match="before instantiate"):
            runner.step(0.0, DT)
        with pytest.raises(FMUError, match="no parameter 'tau_x'"):
            runner.instantiate(0.0, {"tau_x": 1.0})
        runner.instantiate(0.0)
        with pytest.raises(FMUError, match="no input 'throttle'"):
            runner.step(0.0, DT, {"throttle": 1.0})
        with pytest.raises(FMUError, match="'q_cmd' = nan"):
            runner.step(0.0, DT, {"q_cmd": float("nan")})
    with pytest.raises(FMUError, match="whole number"):
        run_isolated(path, 1.0, 0.3)


def test_tau_parameter_error_at_initialization_is_reported(make_fmu):
    res = run_isolated(make_fmu("good"), 1.0, DT, parameters={"tau": -1.0})
    assert not res.completed and "fmi2ExitInitializationMode" in res.failure
    assert "t = 0 s" in res.failure and len(res.times) == 0


def test_run_errors_survive_pickling_with_all_attributes(make_fmu):
    with FMURunner(make_fmu("discard")) as runner:
        runner.instantiate(0.0)
        with pytest.raises(FMURunError) as info:
            for k in range(10):
                runner.step(k * DT, DT)
    discard = info.value
    assert discard.instance is None and discard.terminated is True  # one instance: no index
    errors = [
        discard,
        FMURunError("a.fmu", "fmi2DoStep", 0.5, "boom", instance=2, status=3),
        FMURunError("a.fmu", "(starting worker)", None, "no reply"),
        FMUError("FMU a.fmu: the runner is closed"),
    ]
    for err in errors:
        for protocol in range(pickle.HIGHEST_PROTOCOL + 1):
            back = pickle.loads(pickle.dumps(err, protocol=protocol))
            assert type(back) is type(err) and str(back) == str(err) and back.args == err.args
            assert vars(back) == vars(err)
    assert str(errors[1]) == "FMU a.fmu instance 2: fmi2DoStep at t = 0.5 s: boom"

"""Fast checks of the conformance FMUs of tests/conformance_fmus.py with fmpy only: valid model
descriptions, CS and ME runs against the exact solutions, and the refusal (fmiError and a log
message) of illegal calls."""

from __future__ import annotations

import math
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Model, FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.fmi3 import FMU3Model, FMU3Slave
from fmpy.validation import validate_fmu, validate_model_description

sys.path.insert(0, str(Path(__file__).parent))
import conformance_fmus as cf  # noqa: E402

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc is needed")

CS_TOL = 1e-12  # CS advances exactly
ME_RTOL = 1e-8  # CVode relative tolerance passed to fmpy
ME_TOL = 1e-5  # what the ME results must meet


@pytest.fixture(scope="module")
def workdir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("conformance")


@pytest.fixture(scope="module")
def fmus(workdir) -> dict:
    return cf.build_all(workdir)


def _run(path, kind, **kw):
    if kind == "ModelExchange":
        kw.setdefault("relative_tolerance", ME_RTOL)
    return simulate_fmu(path, fmi_type=kind, **kw)


def _tol(kind):
    return CS_TOL if kind == "CoSimulation" else ME_TOL


BOTH = [(v, k) for v in cf.VERSIONS for k in ("CoSimulation", "ModelExchange")]


# ---------------------------------------------------------------- descriptions


def test_build_all_combinations(fmus):
    assert set(fmus) == set(cf.combinations())
    assert ("Scheduled", "2.0") not in fmus
    assert all(path.exists() for path in fmus.values())


@pytest.mark.parametrize("key", cf.combinations(), ids=lambda k: f"{k[0]}-{k[1]}")
def test_model_description_valid(fmus, key):
    path = fmus[key]
    md = read_model_description(path, validate=True)
    assert md.fmiVersion == key[1]
    assert validate_fmu(str(path)) == []
    assert validate_model_description(md, validate_model_structure=True) == []
    if key[0] == "Scheduled":
        assert md.scheduledExecution is not None
        assert md.coSimulation is None and md.modelExchange is None
    else:
        assert md.coSimulation is not None and md.modelExchange is not None
        assert md.coSimulation.modelIdentifier == md.modelExchange.modelIdentifier


def test_value_references_stable(fmus):
    for version in cf.VERSIONS:
        md = read_model_description(fmus["Decay", version])
        vrs = {v.name: v.valueReference for v in md.modelVariables}
        assert {k: vrs[k] for k in ("k", "x0", "u", "x", "der(x)")} == {
            "k": 1,
            "x0": 2,
            "u": 3,
            "x": 4,
            "der(x)": 5,
        }
    md = read_model_description(fmus["Arrays", "3.0"])
    shapes = {v.name: v.shape for v in md.modelVariables}
    assert shapes["u"] == (3,) and shapes["M"] == (2, 2) and shapes["xs"] == (2,)
    assert md.numberOfContinuousStates == 2
    md = read_model_description(fmus["Arrays", "2.0"])
    assert md.variableNamingConvention == "structured"
    assert "n" not in {v.name for v in md.modelVariables}
    assert md.numberOfContinuousStates == 2
    for version in cf.VERSIONS:
        assert read_model_description(fmus["Events", version]).numberOfEventIndicators == 1


# ---------------------------------------------------------------- simulations


@pytest.mark.parametrize("version,kind", BOTH)
def test_decay(fmus, version, kind):
    start = {"k": 2.0, "x0": 3.0, "u": 1.0}
    r = _run(fmus["Decay", version], kind, start_values=start, output_interval=0.1)
    exact = cf.exact_decay(r["time"], 0.0, 3.0, 2.0, 1.0)
    assert r["time"][-1] == pytest.approx(10.0)
    np.testing.assert_allclose(r["x"], exact, rtol=_tol(kind), atol=_tol(kind))


@pytest.mark.parametrize("version,kind", BOTH)
def test_clock_default_start(fmus, version, kind):
    md = read_model_description(fmus["Clock", version])
    assert float(md.defaultExperiment.startTime) == 2.5
    r = _run(fmus["Clock", version], kind)
    assert r["time"][0] == 2.5
    x, y = cf.exact_clock(r["time"])
    np.testing.assert_allclose(r["x"], x, rtol=_tol(kind))
    np.testing.assert_allclose(r["y"], y, rtol=_tol(kind))


@pytest.mark.parametrize("version", cf.VERSIONS)
def test_clock_start_time_option(workdir, version):
    path = cf.build("Clock", version, workdir, start_time=-1.0)
    assert float(read_model_description(path).defaultExperiment.startTime) == -1.0
    r = _run(path, "CoSimulation")
    assert r["time"][0] == -1.0 and r["x"][0] == -1.0
    np.testing.assert_allclose(r["x"], r["time"], atol=CS_TOL)


@pytest.mark.parametrize("version,kind", BOTH)
def test_arrays(fmus, version, kind):
    r = _run(fmus["Arrays", version], kind, output_interval=0.1)
    t = r["time"]
    exact = cf.exact_arrays(t)
    if version == "3.0":
        y, M, iy, xs = r["y"], r["M"], r["iy"], r["xs"]
    else:
        y = np.stack([r[f"y[{i}]"] for i in (1, 2, 3)], -1)
        M = np.stack([r[f"M[{i},{j}]"] for i in (1, 2) for j in (1, 2)], -1).reshape(-1, 2, 2)
        iy = np.stack([r["iy[1]"], r["iy[2]"]], -1)
        xs = np.stack([r["xs[1]"], r["xs[2]"]], -1)
    np.testing.assert_array_equal(y, np.broadcast_to(exact["y"], y.shape))
    np.testing.assert_array_equal(r["s"], exact["s"])
    np.testing.assert_allclose(M, exact["M"], atol=1e-15)
    np.testing.assert_array_equal(iy, np.broadcast_to(exact["iy"], iy.shape))
    np.testing.assert_allclose(xs, exact["xs"], rtol=_tol(kind), atol=_tol(kind))


def _slave(path, kind="CoSimulation"):
    """An instance of the FMU through fmpy's classes; messages collects (status, message)."""
    md = read_model_description(path)
    unzipped = extract(path)
    iface = md.coSimulation if kind == "CoSimulation" else md.modelExchange
    messages: list[tuple[int, str, str]] = []
    args = dict(
        guid=md.guid,
        unzipDirectory=unzipped,
        modelIdentifier=iface.modelIdentifier,
        instanceName="conformance",
    )
    if md.fmiVersion == "2.0":
        fmu = (FMU2Slave if kind == "CoSimulation" else FMU2Model)(**args)

        def logger(env, name, status, category, message):
            messages.append((status, category.decode(), message.decode()))

        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(logger)
        fmu._conformance_callbacks = callbacks
        fmu.instantiate(callbacks=callbacks)
    else:
        fmu = (FMU3Slave if kind == "CoSimulation" else FMU3Model)(**args)

        def log_message(env, status, category, message):
            messages.append((status, category.decode(), message.decode()))

        fmu.instantiate(logMessage=log_message)
    return md, fmu, messages


def _refused(call, messages, text):
    """call() fails with fmiError (3) and logs ``text`` as logStatusError."""
    before = len(messages)
    with pytest.raises(FMICallException) as info:
        call()
    assert info.value.status == 3
    new = messages[before:]
    assert any(s == 3 and c == "logStatusError" and text in m for s, c, m in new), new
    return new[-1][2]


def test_types_fmi3_values(fmus):
    md, fmu, messages = _slave(fmus["Types", "3.0"])
    vrs = {v.name: v.valueReference for v in md.modelVariables}
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    getters = {
        "f32": fmu.getFloat32,
        "f64": fmu.getFloat64,
        "i8": fmu.getInt8,
        "u8": fmu.getUInt8,
        "i16": fmu.getInt16,
        "u16": fmu.getUInt16,
        "i32": fmu.getInt32,
        "u32": fmu.getUInt32,
        "i64": fmu.getInt64,
        "u64": fmu.getUInt64,
        "bool": fmu.getBoolean,
        "str": fmu.getString,
        "bin": fmu.getBinary,
    }
    inputs = {s: start for s, (_, start) in cf.TYPES_START.items()}
    expected = cf.types_outputs(inputs)
    assert expected["i64"] == -4611686018427387903 and expected["u64"] == 2**64 - 1
    for suffix, get in getters.items():
        (u,) = get([vrs[f"u_{suffix}"]])
        (y,) = get([vrs[f"y_{suffix}"]])
        assert u == inputs[suffix], suffix
        assert y == expected[suffix], suffix
    # discrete inputs may be set in step mode of CS; outputs follow
    fmu.setInt64([vrs["u_i64"]], [2**63 - 1])
    fmu.setString([vrs["u_str"]], ["xyz"])
    fmu.setBinary([vrs["u_bin"]], [b"\x01\x02"])
    fmu.setBoolean([vrs["u_bool"]], [False])
    assert fmu.getInt64([vrs["y_i64"]]) == [-(2**63)]
    assert fmu.getString([vrs["y_str"]]) == ["echo:xyz"]
    assert fmu.getBinary([vrs["y_bin"]]) == [b"\x02\x01"]
    assert fmu.getBoolean([vrs["y_bool"]]) == [True]
    msg = _refused(lambda: fmu.getFloat64([vrs["u_i32"]]), messages, "is of type Int32")
    assert msg == "fmi3GetFloat64: variable u_i32 (vr 7) is of type Int32, not Float64"
    _refused(lambda: fmu.setInt32([vrs["y_i32"]], [1]), messages, "output y_i32 (vr 107)")
    _refused(lambda: fmu.getInt32([999]), messages, "fmi3GetInt32: unknown value reference 999")
    assert not [m for m in messages if m[0] != 3]
    fmu.terminate()
    fmu.freeInstance()


@pytest.mark.parametrize("version,kind", BOTH)
def test_types_runs(fmus, version, kind):
    r = _run(fmus["Types", version], kind)
    if version == "3.0":
        assert np.all(r["y_f64"] == 1.25) and np.all(r["y_f32"] == 1.0)
        assert np.all(r["y_i8"] == -4) and np.all(r["y_u8"] == 201)
    else:
        assert np.all(r["y_real"] == 1.25) and np.all(r["y_int"] == -69999)
        assert np.all(r["y_bool"] == 0)


def test_types_fmi2_values(fmus):
    md, fmu, messages = _slave(fmus["Types", "2.0"])
    vrs = {v.name: v.valueReference for v in md.modelVariables}
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    assert fmu.getReal([vrs["y_real"]]) == [1.25]
    assert fmu.getInteger([vrs["y_int"]]) == [-69999]
    assert fmu.getBoolean([vrs["y_bool"]]) == [False]
    assert fmu.getString([vrs["y_str"]]) == [b"echo:abc"]
    fmu.setString([vrs["u_str"]], ["hello"])
    assert fmu.getString([vrs["y_str"]]) == [b"echo:hello"]
    msg = _refused(lambda: fmu.getReal([vrs["u_int"]]), messages, "is of type Integer")
    assert msg == "fmi2GetReal: variable u_int (vr 2) is of type Integer, not Real"
    fmu.terminate()
    fmu.freeInstance()


DISCRETE_SIGNAL = np.array(
    [(0.0, 1, 0.5), (1.0, 3, 0.5), (2.0, 3, -1.0), (3.0, 3, -1.0)],
    dtype=[("time", float), ("k", np.int32), ("level", float)],
)
DISCRETE_SCHEDULE = [(0.0, 1, 0.5), (1.0, 3, 0.5), (2.0, 3, -1.0)]


@pytest.mark.parametrize("version,kind", BOTH)
def test_discrete(fmus, version, kind):
    r = _run(fmus["Discrete", version], kind, input=DISCRETE_SIGNAL, output_interval=0.1)
    t = r["time"]
    x, k_seen = cf.exact_discrete(t, 0.0, DISCRETE_SCHEDULE)
    np.testing.assert_allclose(r["x"], x, atol=_tol(kind) * 10)
    away = np.abs(t[:, None] - np.array([1.0, 2.0])[None, :]).min(1) > 1e-9
    np.testing.assert_array_equal(r["k_seen"][away], k_seen[away])
    assert r["x"][-1] == pytest.approx(0.5 * 1 + 1.5 * 1 - 3.0 * 1)


@pytest.mark.parametrize("version,kind", BOTH)
def test_events(fmus, version, kind):
    r = _run(fmus["Events", version], kind, output_interval=0.01)
    t = r["time"]
    h, v, bounces = cf.exact_ball(t)
    events = [tb for tb, _ in cf.ball_events()] + list(np.arange(0.25, 3.01, 0.25))
    away = np.abs(t[:, None] - np.array(events)[None, :]).min(1) > 1e-6
    tol = _tol(kind)
    np.testing.assert_allclose(r["h"][away], h[away], atol=tol * 10)
    np.testing.assert_allclose(r["v"][away], v[away], atol=tol * 10)
    np.testing.assert_array_equal(r["bounces"][away], bounces[away])
    np.testing.assert_array_equal(r["ticks"][away], cf.exact_ticks(t[away]))
    assert r["bounces"][-1] == 7 and r["ticks"][-1] == 12
    assert r["h"][-1] == 0 and r["v"][-1] == 0
    if kind == "ModelExchange":  # every event time appears twice (before, after)
        times, counts = np.unique(t, return_counts=True)
        found = times[counts > 1]
        for tb in events:
            assert np.abs(found - tb).min() < 1e-6, tb


def test_ball_event_times_analytic():
    events = cf.ball_events(9.81, 0.7, 1.0)
    t1 = math.sqrt(2 / 9.81)
    v1 = 0.7 * math.sqrt(2 * 9.81)
    assert events[0] == pytest.approx((t1, v1), rel=1e-15)
    assert events[1][0] == pytest.approx(t1 + 2 * v1 / 9.81, rel=1e-15)
    assert len(events) == 7 and events[-1][1] == 0.0
    assert events[-2][1] >= cf.REST_SPEED > 0.7 * events[-2][1]
    assert events[-1][0] == pytest.approx(2.3107345430069337, rel=1e-12)
    h, v, b = cf.exact_ball([t1 - 1e-9, t1 + 1e-9, 2.5])
    assert b.tolist() == [0, 1, 7] and v[1] > 0 and h[2] == 0
    assert cf.exact_ticks([0.0, 0.25, 0.49, 0.5], 0.0).tolist() == [0, 1, 1, 2]
    assert cf.exact_ticks([1.0, 1.25], 1.0).tolist() == [0, 1]


# ---------------------------------------------------------------- refusals


@pytest.mark.parametrize("version", cf.VERSIONS)
def test_discrete_input_refused_in_continuous_time_mode(fmus, version):
    md, fmu, messages = _slave(fmus["Discrete", version], "ModelExchange")
    fmi3 = version == "3.0"
    set_int = fmu.setInt32 if fmi3 else fmu.setInteger
    set_real = fmu.setFloat64 if fmi3 else fmu.setReal
    if fmi3:
        fmu.enterInitializationMode(startTime=0.0)
    else:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
    set_int([1], [2])  # allowed in initialization mode
    fmu.exitInitializationMode()
    set_int([1], [3])  # allowed in event mode
    fmu.enterContinuousTimeMode()
    prefix = "fmi3SetInt32" if fmi3 else "fmi2SetInteger"
    msg = _refused(lambda: set_int([1], [4]), messages, "discrete input k (vr 1)")
    assert msg == (
        f"{prefix}: discrete input k (vr 1) may be set only in initialization or event mode "
        "(continuous-time mode)"
    )
    _refused(lambda: set_real([2], [1.0]), messages, "discrete input level (vr 2)")
    get_int = fmu.getInt32 if fmi3 else fmu.getInteger
    assert get_int([4]) == [3]  # the refused call changed nothing
    fmu.enterEventMode()
    set_int([1], [4])
    assert get_int([4]) == [4]
    fmu.terminate()
    fmu.freeInstance()


@pytest.mark.parametrize("version", cf.VERSIONS)
def test_fixed_parameter_refused_after_initialization(fmus, version):
    md, fmu, messages = _slave(fmus["Decay", version])
    fmi3 = version == "3.0"
    set_real = fmu.setFloat64 if fmi3 else fmu.setReal
    set_real([1], [2.0])
    if fmi3:
        fmu.enterInitializationMode(startTime=0.0)
    else:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
    set_real([2], [5.0])
    fmu.exitInitializationMode()
    msg = _refused(lambda: set_real([1], [3.0]), messages, "fixed parameter k (vr 1)")
    assert msg.endswith("may be set only before or during initialization (step mode)")
    _refused(lambda: set_real([4], [0.0]), messages, "output x (vr 4) cannot be set")
    _refused(lambda: set_real([77], [0.0]), messages, "unknown value reference 77")
    set_real([3], [1.0])  # a continuous input is fine
    fmu.doStep(0.0, 0.5)
    get = fmu.getFloat64 if fmi3 else fmu.getReal
    assert get([4])[0] == pytest.approx(float(cf.exact_decay(0.5, 0.0, 5.0, 2.0, 1.0)), abs=1e-15)
    fmu.terminate()
    fmu.freeInstance()


def test_arrays_fmi3_nvalues_and_structural(fmus):
    md, fmu, messages = _slave(fmus["Arrays", "3.0"])
    msg = _refused(lambda: fmu.setUInt64([1], [3]), messages, "structural parameter n (vr 1)")
    assert "may be set only in configuration mode" in msg
    fmu.enterConfigurationMode()
    _refused(lambda: fmu.setUInt64([1], [4]), messages, "not supported by this model")
    fmu.setUInt64([1], [3])
    fmu.exitConfigurationMode()
    fmu.setFloat64([2], [2.0, 3.0, 4.0])
    fmu.enterInitializationMode(startTime=0.0)
    fmu.exitInitializationMode()
    assert fmu.getFloat64([4], nValues=3) == [2.0, 6.0, 12.0]
    assert fmu.getFloat64([5, 6], nValues=5) == [20.0, 0.0, 1.0, 2.0, 3.0]
    assert fmu.getInt32([7], nValues=2) == [1, 2]
    msg = _refused(lambda: fmu.getFloat64([4], nValues=2), messages, "nValues = 2")
    assert msg == (
        "fmi3GetFloat64: nValues = 2 does not match the 3 values of the 1 requested variables"
    )
    _refused(lambda: fmu.setFloat64([2], [1.0, 2.0, 3.0, 4.0]), messages, "nValues = 4")
    _refused(lambda: fmu.getFloat64([6, 5], nValues=4), messages, "nValues = 4")
    fmu.doStep(0.0, 1.0)
    np.testing.assert_allclose(fmu.getFloat64([8], nValues=2), np.exp(-1.0) * np.array([1, 2]))
    fmu.terminate()
    fmu.freeInstance()


def test_scheduled_refused_by_library(fmus):
    md = read_model_description(fmus["Scheduled", "3.0"], validate=True)
    assert md.scheduledExecution.modelIdentifier == "Scheduled_fmi3"
    for kind in ("CoSimulation", "ModelExchange"):
        with pytest.raises(Exception, match=f'FMI type "{kind}" is not supported'):
            simulate_fmu(fmus["Scheduled", "3.0"], fmi_type=kind)

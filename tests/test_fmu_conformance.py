"""FMI conformance of the isolated runner on the conformance set (tests/conformance_fmus.py):
every FMU, FMI 2.0 and 3.0, Co-Simulation and Model Exchange, through ``fleetcert fmus check
--run -o`` with every output written, against fmpy's own run of the same FMU and against the
exact solutions; discrete inputs changed during a Model Exchange run; the tolerance of Model
Exchange integration; scheduled execution refused; the FMU's own error text quoted."""

from __future__ import annotations

import csv
import math
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from conformance_fmus import (  # noqa: E402
    ball_events,
    build,
    build_all,
    combinations,
    exact_arrays,
    exact_ball,
    exact_clock,
    exact_decay,
    exact_discrete,
    exact_ticks,
)

from analysis.cli import main  # noqa: E402
from analysis.errors import FMUError  # noqa: E402
from analysis.fmu.model_exchange import RELATIVE_TOLERANCE  # noqa: E402
from analysis.fmu.runner import FMURunner, run_isolated  # noqa: E402

KINDS = ("CoSimulation", "ModelExchange")
RUNS = [(m, v, k) for m, v in combinations() if m != "Scheduled" for k in KINDS]
SECONDS = {"Events": 3.0, "Clock": 2.0}  # default 1.5 s


@pytest.fixture(scope="module")
def fmus(tmp_path_factory) -> dict:
    return build_all(tmp_path_factory.mktemp("conformance"))


def read_run(path: Path) -> tuple[dict[str, str], list[str], list[list[str]]]:
    """(header comments, column names, rows as text) of a ``fmus check --run -o`` CSV."""
    lines = path.read_text().splitlines()
    header = dict(line[2:].split(": ", 1) for line in lines if line.startswith("# "))
    rows = list(csv.reader(line for line in lines if not line.startswith("#")))
    return header, rows[0], rows[1:]


def fmpy_column(result: np.ndarray, name: str) -> np.ndarray:
    """fmpy's samples of ``name`` (an array element ``y[2]`` / ``M[1,2]`` of a shaped field)."""
    if name in result.dtype.names:
        return result[name]
    base, index = name[:-1].split("[")
    return result[base][(slice(None), *(int(i) - 1 for i in index.split(",")))]


def on_grid(result: np.ndarray, times: np.ndarray) -> np.ndarray:
    """fmpy's rows at ``times``: the last of each (Model Exchange records an event twice)."""
    rows = [int(np.flatnonzero(np.isclose(result["time"], t, rtol=0, atol=1e-9))[-1])
            for t in times]  # fmt: skip
    return result[rows]


@pytest.mark.parametrize(("model", "version", "kind"), RUNS)
def test_every_output_is_written_and_matches_fmpy(fmus, tmp_path, capsys, model, version, kind):
    path = fmus[(model, version)]
    out = tmp_path / "run.csv"
    seconds = SECONDS.get(model, 1.5)
    argv = ["fmus", "check", str(path), "--no-convention", "--run", str(seconds), "--fmi-type",
            kind, "-o", str(out)]  # fmt: skip
    assert main(argv) == 0, capsys.readouterr().out
    header, names, rows = read_run(out)
    assert header["completed"] == "true"
    md = fmpy.read_model_description(str(path))
    step = float(md.defaultExperiment.stepSize)
    start = float(md.defaultExperiment.startTime or 0.0)
    times = np.array([float(r[0]) for r in rows])
    np.testing.assert_allclose(times, start + step * np.arange(round(seconds / step) + 1),
                               rtol=0, atol=1e-12)  # fmt: skip
    # every output of a type fleetcert reads is a column; String and Binary are listed
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    numeric = [v for v in outputs if v.type not in ("String", "Binary")]
    if version == "3.0":  # arrays: a column per element, named name[i,...]
        assert {n.split("[")[0] for n in names[1:]} == {v.name for v in numeric}
    else:  # FMI 2.0 scalarizes arrays itself
        assert set(names[1:]) == {v.name for v in numeric}
    assert len(names) == len(set(names))
    for v in outputs:
        if v.type in ("String", "Binary"):
            assert f"output {v.name} ({v.type})" in header["not read"]
    result = fmpy.simulate_fmu(str(path), start_time=start, stop_time=times[-1],
                               output_interval=step, fmi_type=kind,
                               relative_tolerance=RELATIVE_TOLERANCE)  # fmt: skip
    theirs = on_grid(result, times)
    for j, name in enumerate(names[1:], start=1):
        column = fmpy_column(theirs, name)
        ours = [r[j] for r in rows]
        if column.dtype.kind in "iub":  # integers and Booleans: exactly, as integers
            assert ours == [str(int(x)) for x in column], name
        else:
            tol = 1e-12 if kind == "CoSimulation" else 1e-6
            np.testing.assert_allclose(np.array(ours, float), column.astype(float), rtol=tol,
                                       atol=tol, err_msg=name)  # fmt: skip


@pytest.mark.parametrize("version", ["2.0", "3.0"])
@pytest.mark.parametrize("kind", KINDS)
def test_the_runs_match_the_exact_solutions(fmus, version, kind):
    """CS advances exactly; ME through CVode (a looser bound, stated in the ME test below)."""
    tol = 1e-12 if kind == "CoSimulation" else 2e-5
    options = {"interface": "raw", "fmi_type": kind}
    r = run_isolated(fmus[("Decay", version)], 5.0, 0.1, **options)
    np.testing.assert_allclose(r.outputs["x"], exact_decay(r.times), rtol=0, atol=tol)
    r = run_isolated(fmus[("Clock", version)], 5.0, 0.05, start_time=2.5, **options)
    assert r.times[0] == 2.5
    x, y = exact_clock(r.times)
    np.testing.assert_allclose([r.outputs["x"], r.outputs["y"]], [x, y], rtol=0, atol=tol)
    r = run_isolated(fmus[("Arrays", version)], 2.0, 0.1, **options)
    exact = exact_arrays(r.times)
    for name, value in exact.items():
        value = np.asarray(value, dtype=float)
        if value.ndim == 0 or value.shape[0] != len(r.times):  # constant over time
            value = np.broadcast_to(value, (len(r.times), *value.shape))
        value = value.reshape(len(r.times), -1)
        columns = [n for n in r.names if n.split("[")[0] == name]
        got = np.column_stack([r.outputs[n] for n in columns])
        np.testing.assert_allclose(got, value, rtol=0, atol=tol, err_msg=name)
    r = run_isolated(fmus[("Events", version)], 3.0, 0.01, **options)
    h, v, bounces = exact_ball(r.times)
    np.testing.assert_allclose(r.outputs["h"], h, rtol=0, atol=tol * 10)
    np.testing.assert_allclose(r.outputs["v"], v, rtol=0, atol=tol * 100)
    assert np.array_equal(r.exact["bounces"], bounces)  # every state event, at its step
    assert np.array_equal(r.exact["ticks"], exact_ticks(r.times))  # every time event
    assert len(ball_events()) == bounces[-1] == 7


@pytest.mark.parametrize("version", ["2.0", "3.0"])
@pytest.mark.parametrize("kind", KINDS)
def test_discrete_inputs_changed_during_a_run_take_effect_at_their_communication_point(
    fmus, version, kind
):
    """Model Exchange: the FMU refuses discrete inputs outside event mode (its log says so),
    so these runs pass only if the runner sets them in event mode."""
    schedule = [(0.0, 1, 0.5), (1.0, 3, 0.5), (2.0, -2, 2.0)]

    def inputs(t, outputs):
        k, level = next((k, lv) for t0, k, lv in reversed(schedule) if t >= t0 - 1e-9)
        return {"k": k, "level": level}

    r = run_isolated(fmus[("Discrete", version)], 3.0, 0.1, inputs, interface="raw",
                     fmi_type=kind)  # fmt: skip
    assert r.completed, r.failure
    x, k_seen = exact_discrete(r.times, 0.0, schedule)
    np.testing.assert_allclose(r.outputs["x"], x, rtol=0, atol=1e-12)
    # k_seen at a communication point is the k held over the step that ends there
    held = [next(k for t0, k, _ in reversed(schedule) if t - 0.1 >= t0 - 1e-9) for t in r.times[1:]]
    assert list(r.exact["k_seen"][1:]) == held


def test_an_input_that_its_type_cannot_hold_is_refused_before_the_step(fmus):
    with FMURunner(fmus[("Types", "3.0")], interface="raw") as runner:
        runner.instantiate(0.0)
        with pytest.raises(FMUError, match=r"input 'u_i8' = 300.0 is outside the range of Int8"):
            runner.step(0.0, 0.1, {"u_i8": 300})
        with pytest.raises(FMUError, match=r"input 'u_u16' = 1.5, expected a whole number"):
            runner.step(0.0, 0.1, {"u_u16": 1.5})
        y = runner.step(0.0, 0.1, {"u_i8": 127, "u_bool": 0, "u_f32": 0.25})
        assert (y["y_i8"], y["y_bool"], y["y_f32"]) == (-128.0, 1.0, 0.5)  # Int8 wraps in C
        assert runner.exact_outputs(runner.output_slots)["y_u64"][0] == 2**64 - 1


@pytest.mark.parametrize("version", ["2.0", "3.0"])
@pytest.mark.parametrize("dt", [0.1, 0.01])
def test_model_exchange_meets_its_tolerance_against_the_exact_solution(fmus, version, dt):
    """x' = -x over 10 s: the error stays within 10x CVode's local tolerance (rtol |x| + atol,
    atol = rtol * nominal), and a smaller communication step costs no accuracy (CVode is
    restarted only at events and input jumps)."""
    r = run_isolated(fmus[("Decay", version)], 10.0, dt, interface="raw",
                     fmi_type="ModelExchange")  # fmt: skip
    exact = exact_decay(r.times)
    error = np.abs(r.outputs["x"] - exact)
    local = RELATIVE_TOLERANCE * (np.abs(exact) + 1.0)
    assert np.max(error / local) < 10
    assert np.max(error) < 1.2e-7


def test_scheduled_execution_is_refused_clearly(fmus, capsys):
    path = fmus[("Scheduled", "3.0")]
    assert main(["fmus", "check", str(path), "--no-convention", "--run", "1"]) == 1
    out = capsys.readouterr().out
    assert "offers only Scheduled Execution" in out and "the run of 1 s was skipped" in out
    with pytest.raises(FMUError, match="offers only Scheduled Execution"):
        FMURunner(path, interface="raw")


def test_the_fmus_own_error_text_is_quoted(fmus, capsys):
    """Decay refuses a negative rate at exitInitializationMode and logs why."""
    path = fmus[("Decay", "3.0")]
    argv = ["fmus", "check", str(path), "--no-convention", "--run", "1", "--start-values", "k=-1"]
    assert main(argv) == 1
    out = capsys.readouterr().out
    assert "fmi3ExitInitializationMode at t = 0 s: returned fmi3Error" in out
    assert "FMU output: [ERROR] fmi3ExitInitializationMode: decay rate k = -1 must be >= 0" in out


def test_a_mapping_may_name_an_array_element_and_structural_parameters_keep_their_size(fmus):
    path = fmus[("Arrays", "3.0")]
    with FMURunner(path, interface="raw") as runner:
        assert runner.output_names[:3] == ("y[1]", "y[2]", "y[3]")
        assert "M[2,1]" in runner.output_names
        with pytest.raises(FMUError, match="'n' is a structural parameter.*n = 3"):
            runner.instantiate(0.0, {"n": 4})
    from analysis.fmu.description import find_variable

    md = fmpy.read_model_description(str(path))
    v, element = find_variable(md, "M[2,1]")
    assert (v.name, element) == ("M", 2)
    assert "no such element" in find_variable(md, "y[4]")[1]
    assert "name one of its elements" in find_variable(md, "y")[1]


def test_a_start_time_other_than_zero_is_the_first_sample(fmus, tmp_path, capsys):
    path = build("Clock", "2.0", tmp_path, start_time=7.25)
    out = tmp_path / "clock.csv"
    assert main(["fmus", "check", str(path), "--no-convention", "--run", "1", "-o", str(out)]) == 0
    _, names, rows = read_run(out)
    assert float(rows[0][0]) == 7.25 and math.isclose(float(rows[-1][0]), 8.25)
    assert float(rows[0][names.index("x")]) == 7.25  # x(t0) = t0


ARRAY_VEHICLE = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="arrayed" instantiationToken="{0}">
  <CoSimulation modelIdentifier="arrayed"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float64 name="cmd" valueReference="1" causality="input" start="0 0 20">
      <Dimension start="3"/></Float64>
    <Float64 name="pos" valueReference="2" causality="output"><Dimension start="3"/></Float64>
    <Float64 name="vel" valueReference="3" causality="output"><Dimension start="3"/></Float64>
    <Float64 name="quat" valueReference="4" causality="output"><Dimension start="4"/></Float64>
    <Float32 name="rates" valueReference="5" causality="output"><Dimension start="2"/></Float32>
    <Float64 name="speed" valueReference="6" causality="output"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="2"/><Output valueReference="3"/><Output valueReference="4"/>
    <Output valueReference="5"/><Output valueReference="6"/>
    <InitialUnknown valueReference="2"/><InitialUnknown valueReference="3"/>
    <InitialUnknown valueReference="4"/><InitialUnknown valueReference="5"/>
    <InitialUnknown valueReference="6"/>
  </ModelStructure>
</fmiModelDescription>
"""


def test_a_mapping_onto_array_elements_exchanges_each_array_whole():
    from analysis.fmu.description import convention_interface, read_description
    from analysis.fmu.variables import exchange

    md, problems = read_description(ARRAY_VEHICLE.encode())
    assert md is not None and not problems
    mapping = {"q_cmd": "cmd[1]", "r_cmd": "cmd[2]", "v_cmd": "cmd[3]", "q": "rates[1]",
               "r": "rates[2]", "v": "speed", "qw": "quat[1]", "qx": "quat[2]",
               "qy": "quat[3]", "qz": "quat[4]"}  # fmt: skip
    mapping |= {n: f"pos[{i}]" for i, n in enumerate("xyz", 1)}
    mapping |= {n: f"vel[{i}]" for i, n in enumerate(("vx", "vy", "vz"), 1)}
    iface, problems = convention_interface(md, mapping)
    assert iface is not None, problems
    assert [(s.variable, s.element, s.start) for s in iface.inputs] == [
        ("cmd", 0, 0.0), ("cmd", 1, 0.0), ("cmd", 2, 20.0)]  # fmt: skip
    ins = exchange(md, [(s.variable, s.element) for s in iface.inputs])
    assert [v.name for v in ins.variables] == ["cmd"] and ins.columns == (0, 1, 2)
    outs = exchange(md, [(s.variable, s.element) for s in iface.outputs])
    assert [(v.name, v.size, v.kind.name) for v in outs.variables] == [
        ("pos", 3, "Float64"), ("vel", 3, "Float64"), ("rates", 2, "Float32"),
        ("speed", 1, "Float64"), ("quat", 4, "Float64")]  # fmt: skip
    assert [g["function"] for g in outs.groups()] == ["Float64", "Float32"]
    # the page holds float64 slots in signal order (the worker converts the Float32 rates in a
    # buffer of its own): compiled engines can use it as it is
    assert outs.direct and outs.slot_dtypes == ("f8",) * 13
    # two convention names on one element are refused; on two elements of one array they are not
    iface, problems = convention_interface(md, mapping | {"r": "rates[1]"})
    assert iface is None and "'q', 'r': all wired to the FMU variable 'rates'" in problems[0]


@pytest.mark.parametrize(
    ("old", "new", "expected"),
    [
        ('start="0 0 20"', 'start="0 20"', "variable 'cmd': 2 start values for 3 elements"),
        ('start="0 0 20"', 'start="0 x 20"',
         "variable 'cmd' start = 'x', expected a number (Float64)"),
        ('<Dimension start="3"/></Float64>', '<Dimension valueReference="99"/></Float64>',
         "modelDescription.xml: it refers to 99, a value reference or name that no variable "
         "declares"),
        ('<Dimension start="3"/></Float64>\n    <Float64 name="pos"',
         '<Dimension start="3"/></Float64>\n    <Float64 name="big" valueReference="7" '
         'causality="local"><Dimension start="100000"/><Dimension start="100000"/></Float64>'
         '\n    <Float64 name="pos"',
         "variable 'big': shape (100000, 100000), more than 1,000,000 elements"),
    ],
)  # fmt: skip
def test_check_reads_every_dimension_and_start_value_without_a_run(tmp_path, old, new, expected):
    """Without --run, an FMU whose array declarations cannot be read is not fit to use."""
    from analysis.fmu.check import check_fmu

    path = tmp_path / "arrayed.fmu"
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("modelDescription.xml", ARRAY_VEHICLE.replace(old, new, 1))
    report = check_fmu(path, convention=False)
    assert expected in report.problems


def test_ctrl_c_keeps_the_samples_of_a_run_so_far(fmus, tmp_path):
    """A standalone run interrupted by Ctrl-C writes what it read, marked incomplete."""
    out = tmp_path / "decay.csv"
    argv = [sys.executable, "-m", "analysis", "fmus", "check", str(fmus[("Decay", "2.0")]),
            "--no-convention", "--run", "100000", "--step", "0.01", "-o", str(out)]  # fmt: skip
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)  # fmt: skip
    time.sleep(1.2)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    header, names, rows = read_run(out)
    assert header["completed"] == "false" and "interrupted (Ctrl-C) at t = " in header["reason"]
    assert f"partial results up to t = {float(rows[-1][0]):g} s in {out}" in err
    times = np.array([float(r[0]) for r in rows])
    assert len(rows) > 100 and np.allclose(np.diff(times), 0.01)
    np.testing.assert_allclose([float(r[1]) for r in rows], exact_decay(times), atol=1e-12)


@pytest.mark.parametrize("kind", KINDS)
def test_random_inputs_of_every_type_reach_the_fmu_each_step(fmus, kind):
    """Types (FMI 3.0) echoes each input (y = u + 1, Float32 y = 2u, Boolean y = not u): new
    random values of every numeric type each step, set with their own functions (in Model
    Exchange the discrete ones in event mode), come back exactly."""
    rng = np.random.default_rng(3)
    ranges = {"u_i8": (-128, 126), "u_u8": (0, 254), "u_i16": (-32768, 32766),
              "u_u16": (0, 65534), "u_i32": (-(2**31), 2**31 - 2), "u_u32": (0, 2**32 - 2),
              "u_bool": (0, 1)}  # fmt: skip
    sent = []

    def inputs(t, outputs):
        u = {k: float(rng.integers(lo, hi, endpoint=True)) for k, (lo, hi) in ranges.items()}
        u |= {"u_f64": float(rng.uniform(-1e6, 1e6)), "u_f32": float(np.float32(rng.normal()))}
        sent.append(u)
        return u

    r = run_isolated(fmus[("Types", "3.0")], 1.0, 0.01, inputs, interface="raw", fmi_type=kind)
    assert r.completed, r.failure
    for j, u in enumerate(sent):
        y = {n: r.values[j + 1, i] for i, n in enumerate(r.names)}
        for name, value in u.items():
            want = {"u_bool": float(not value), "u_f32": float(np.float32(2 * value))}.get(
                name, value + 1
            )
            assert y["y" + name[1:]] == want, (j, name)


def test_an_interface_the_fmu_does_not_offer_is_refused(tmp_path, capsys):
    from broken_fmus import build_fmu

    path = build_fmu("good", tmp_path, interfaces=("ModelExchange",))
    argv = ["fmus", "check", str(path), "--run", "1", "--fmi-type", "CoSimulation"]
    assert main(argv) == 1
    out = capsys.readouterr().out
    assert "fmi_type CoSimulation asked for, but the FMU offers Model Exchange only" in out
    # this model declares Model Exchange but its library lacks its functions: named, unprefixed
    assert main(argv[:-2]) == 1
    assert ": loading the shared library: " in capsys.readouterr().out


def test_a_mission_mapping_may_name_an_array_element():
    """[vehicles.mapping] entries are checked against the FMU like the runner binds them: an
    element of an array is a variable to map to, an element outside it is not."""
    from analysis.engines.cosim import setup_problems
    from analysis.fmu.description import read_description

    md, _ = read_description(ARRAY_VEHICLE.encode())
    where = "vehicles[0]"
    assert setup_problems(where, "arrayed.fmu", md, [("q", "rates[2]", None)], []) == []
    assert setup_problems(where, "arrayed.fmu", md, [("q", "rates[3]", None)], []) == [
        "vehicles[0].mapping.q: FMU arrayed.fmu has no variable 'rates[3]' (close names: 'rates')"
    ]

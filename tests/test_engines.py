"""The two engines fly the same laws on the same plant: batch (numpy) and FMU co-simulation
(in-process and isolated); failures keep what was flown; the CLI's outputs."""

from __future__ import annotations

import json
import re
import zipfile
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from analysis.cli import main
from analysis.engines.batch import BatchPlant, plant_parameters
from analysis.engines.cosim import FMUPlant, step_isolated
from analysis.engines.dispersions import draw, nominal
from analysis.engines.fleet import fleet_from_mission
from analysis.engines.flight import _plant_initial, fly
from analysis.engines.native import clock_address
from analysis.engines.results import read_results
from analysis.engines.simulate import simulate
from analysis.errors import FMUError
from analysis.fmu.runner import ISOLATED_INPUT
from analysis.missions import load_mission
from tests.broken_fmus import FMUFactory

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _short(name: str, t_final: float):
    m = load_mission(EXAMPLES / f"{name}.toml")
    return replace(m, simulation=replace(m.simulation, t_final=t_final))


@pytest.fixture(scope="module")
def make_fmu(tmp_path_factory) -> FMUFactory:
    return FMUFactory(tmp_path_factory.mktemp("engine-fmus"))


@pytest.mark.parametrize("name", ["single_uav", "sequential_landing", "road_search"])
def test_engines_agree_on_every_bundled_mission(tmp_path, name):
    """Batch engine and in-process FMUs: the same trajectories to 1e-9 m (first 6 s)."""
    m = _short(name, 6.0)
    a = read_results(simulate(m, engine="batch", output=tmp_path / "b.npz").output)
    b = read_results(simulate(m, engine="fmu", output=tmp_path / "f.npz").output)
    for v in m.vehicles:
        if v.virtual:
            continue
        np.testing.assert_allclose(b.vehicle[v.name]["position"], a.vehicle[v.name]["position"],
                                   rtol=0, atol=1e-9)  # fmt: skip
        np.testing.assert_allclose(b.vehicle[v.name]["xi"], a.vehicle[v.name]["xi"], atol=1e-11)


def test_engines_agree_on_the_simultaneous_arrival_mission(tmp_path):
    """Batch engine, in-process FMUs and isolated FMUs: the same trajectories to 1e-9 m."""
    m = _short("simultaneous_arrival", 8.0)
    runs = {
        "batch": simulate(m, engine="batch", output=tmp_path / "b.npz"),
        "fmu": simulate(m, engine="fmu", output=tmp_path / "f.npz"),
        "isolated": simulate(m, engine="fmu", isolate=True, output=tmp_path / "i.npz"),
    }
    res = {k: read_results(r.output) for k, r in runs.items()}
    for k, r in res.items():
        assert r.attrs["completed"], k
        assert r.time[-1] == pytest.approx(8.0)
    assert runs["isolated"].summary()["completed"]
    for name in m.names:
        ref = res["batch"].vehicle[name]
        for k in ("fmu", "isolated"):
            got = res[k].vehicle[name]
            np.testing.assert_allclose(got["position"], ref["position"], rtol=0, atol=1e-9)
            np.testing.assert_allclose(got["xi"], ref["xi"], rtol=0, atol=1e-11)
            np.testing.assert_allclose(got["v"], ref["v"], rtol=0, atol=1e-11)


def _vendor_mission(tmp_path: Path, fmu: Path, t_final: float = 2.0) -> Path:
    text = (EXAMPLES / "simultaneous_arrival.toml").read_text()
    text = text.replace('name = "uav2"\n', f'name = "uav2"\nmodel = "{fmu.name}"\n', 1)
    text = text.replace("t_final = 95.0", f"t_final = {t_final}")
    (tmp_path / fmu.name).write_bytes(fmu.read_bytes())
    path = tmp_path / "vendor.toml"
    path.write_text(text)
    return path


def test_a_crashing_vendor_fmu_leaves_a_readable_partial_results_file(tmp_path, make_fmu, capsys):
    mission = _vendor_mission(tmp_path, make_fmu("segfault"))
    out = tmp_path / "crash.h5"
    code = main(["simulate", str(mission), "-o", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert code == 1
    assert "uav2" in err and "uav_segfault" in err and "fmi2DoStep" in err
    assert "SIGSEGV" in err and "t = 0.5 s" in err
    r = read_results(out)
    assert r.attrs["completed"] is False or r.attrs["completed"] == 0
    assert "SIGSEGV" in r.attrs["reason"]
    assert r.time[-1] == pytest.approx(0.5)  # everything up to the failing step is kept
    assert np.isfinite(r.vehicle["uav1"]["position"]).all()
    assert r.summary["completed"] is False


def test_an_fmu_failing_in_exit_initialization_mode_gives_the_summary_and_the_stop_message(
    tmp_path, make_fmu, capsys
):
    """The kinematic FMU refuses tau <= 0 in fmi2ExitInitializationMode: nothing is flown, the
    summary prints "-" for what was never measured and the stop message names the call."""
    fmu = make_fmu("good")
    mission = _vendor_mission(tmp_path, fmu)
    line = f'model = "{fmu.name}"\n'
    mission.write_text(
        mission.read_text().replace(line, line + "[vehicles.parameters]\ntau = -1.0\n", 1)
    )
    code = main(["simulate", str(mission), "--quiet"])
    cap = capsys.readouterr()
    assert code == 1
    assert "STOPPED: vehicle uav2: FMU uav_good" in cap.out
    assert "speed range          -" in cap.out
    assert "Traceback" not in cap.err
    stop = [line for line in cap.err.splitlines() if "the flight stopped" in line]
    assert stop and "at t = 0 s" in stop[0] and "fmi2ExitInitializationMode" in stop[0]
    assert "returned fmi2Error" in stop[0]


def _fleet_on(tmp_path: Path, fmu: Path, t_final: float = 2.0):
    """The simultaneous-arrival fleet, every vehicle flying ``fmu`` (one isolated worker)."""
    text = _vendor_mission(tmp_path, fmu, t_final).read_text()
    for name in ("uav1", "uav3"):
        text = text.replace(f'name = "{name}"\n', f'name = "{name}"\nmodel = "{fmu.name}"\n', 1)
    (tmp_path / "all.toml").write_text(text)
    return fleet_from_mission(load_mission(tmp_path / "all.toml"))


@pytest.mark.parametrize(
    ("behaviour", "t_stop", "expected"),
    [
        ("segfault", 0.5, ["SIGSEGV", "fmi2DoStep"]),
        ("nan", 0.49, ["= nan is not finite", "fmi2GetReal"]),  # the output at 0.5
        ("error", 0.5, ["fmi2DoStep", "returned fmi2Error"]),
        ("discard", 0.5, ["fmi2DoStep", "returned fmi2Discard", "last successful time"]),
        ("hang", 0.5, ["no reply within 1 s (timeout)", "fmi2DoStep"]),
    ],
)
def test_a_failing_fmu_stepped_by_the_compiled_loop_ends_the_flight_as_from_python(
    tmp_path, make_fmu, behaviour, t_stop, expected
):
    """One worker for the whole fleet: the compiled loop talks to it (step_isolated). Each
    failure ends the flight at the failing step with the message the Python path gives."""
    fleet = _fleet_on(tmp_path, make_fmu(behaviour))
    with pytest.warns(UserWarning, match="no initial-state parameters"):
        plant = FMUPlant(fleet)
        plant._groups[0][0].timeout = 1.0
        res = fly(fleet, plant, nominal(fleet))
    assert not res.completed
    assert res.t_stop == pytest.approx(t_stop)
    assert "vehicle uav1" in res.reason and "instance 0" in res.reason
    for text in expected:
        assert text in res.reason, res.reason
    assert "t = 0.5 s" in res.reason


def test_the_compiled_isolated_step_refuses_a_non_finite_command(tmp_path, make_fmu):
    fleet = _fleet_on(tmp_path, make_fmu("good"))
    plant = FMUPlant(fleet)
    try:
        with pytest.warns(UserWarning, match="no initial-state parameters"):
            plant.start(_plant_initial(fleet, nominal(fleet)))
        kind, args = plant.compiled(fleet.dt)
        assert kind == 3
        n = fleet.n
        meas = (np.zeros((1, n, 3)), np.zeros((1, n, 3, 3)), *(np.zeros((1, n)) for _ in "vqr"))
        cmds = np.zeros((1, n, 3))
        cmds[0, :, 2] = 20.0
        clock = (clock_address(), np.zeros(2, dtype=np.int64))
        fly_idx = np.arange(n)
        assert step_isolated(args, clock, 0.0, 0.01, cmds, meas, fly_idx) == (0, 0, 0)
        assert meas[2][0] == pytest.approx(20.0)  # the FMU's speed came back
        cmds[0, 1, 0] = np.inf
        code, k, j = step_isolated(args, clock, 0.01, 0.01, cmds, meas, fly_idx)
        assert (code, k, j) == (ISOLATED_INPUT, 1, 0)
        with pytest.raises(FMUError, match=r"instance 1: input 'q_cmd' = inf, expected a finite"):
            plant.compiled_finish(code, k, j, 0.01)
    finally:
        plant.close()


def test_a_vendor_fmu_without_initial_parameters_runs_isolated_with_a_warning(
    tmp_path, make_fmu, capsys
):
    mission = _vendor_mission(tmp_path, make_fmu("good"), t_final=1.0)
    code = main(["simulate", str(mission), "--json", "--quiet"])
    cap = capsys.readouterr()
    assert code == 0
    assert "no initial-state parameters" in cap.err and "uav2" in cap.err
    s = json.loads(cap.out)
    assert s["completed"] and s["engine"] == "fmu"


@pytest.mark.parametrize("suffix", [".csv", ".npz", ".h5"])
def test_simulate_cli_writes_results_with_units_and_the_mission_hash(tmp_path, capsys, suffix):
    text = (EXAMPLES / "single_uav.toml").read_text().replace("t_final = 160.0", "t_final = 2.0")
    mission = tmp_path / "single.toml"
    mission.write_text(text)
    out = tmp_path / f"single{suffix}"
    assert main(["simulate", str(mission), "-o", str(out), "--json", "--quiet"]) == 0
    s = json.loads(capsys.readouterr().out)
    r = read_results(out)
    assert r.attrs["mission_sha256"] == s["mission_sha256"]
    assert r.units["position"] == "m" and r.units["q_cmd"] == "rad/s"
    assert r.vehicle["uav1"]["position"].shape == (201, 3)
    assert s["timing"]["wall_s"] > 0 and set(s["gamma_q"]) == {"all_t", "after_transient"}


def test_simulate_cli_refuses_bad_outputs_before_flying(tmp_path, capsys):
    mission = str(EXAMPLES / "single_uav.toml")
    assert main(["simulate", mission, "-o", str(tmp_path / "x.txt")]) == 2
    assert "expected a .h5, .csv or .npz" in capsys.readouterr().err
    assert main(["simulate", mission, "-o", str(tmp_path / "no" / "x.h5")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert main(["simulate", mission, "--plot", str(tmp_path)]) == 2
    assert "--plot needs -o" in capsys.readouterr().err


def _beside_the_builtin(tmp_path: Path, fmu: Path, t_final: float = 3.0):
    """The simultaneous-arrival mission flown with the built-in FMU, and again with uav3 flying
    ``fmu`` named by path (so, untrusted: isolated runner); their results files."""
    text = (EXAMPLES / "simultaneous_arrival.toml").read_text()
    text = text.replace("t_final = 95.0", f"t_final = {t_final}")
    (tmp_path / "builtin.toml").write_text(text)
    (tmp_path / "by_path.toml").write_text(
        text.replace('name = "uav3"\n', f'name = "uav3"\nmodel = "{fmu.name}"\n', 1)
    )
    ref = simulate(load_mission(tmp_path / "builtin.toml"), engine="fmu", output=tmp_path / "a.npz")
    got = simulate(load_mission(tmp_path / "by_path.toml"), output=tmp_path / "b.npz")
    assert got.engine == "fmu" and got.result.completed, got.result.reason
    return read_results(ref.output), read_results(got.output)


def test_an_fmi3_fmu_named_by_path_runs_isolated_and_matches_the_builtin(tmp_path):
    """The project's UAV as an FMI 3.0 FMU named by path, started through its initial-state
    parameters, flies the built-in FMI 2.0 trajectory."""
    from analysis.fmu.build import ensure_fmu

    (tmp_path / "uav3.fmu").write_bytes(ensure_fmu("UAV", "3.0").read_bytes())
    a, b = _beside_the_builtin(tmp_path, tmp_path / "uav3.fmu")
    for name in ("uav1", "uav2", "uav3"):
        np.testing.assert_allclose(
            b.vehicle[name]["position"], a.vehicle[name]["position"], rtol=0, atol=1e-9
        )


def _model_exchange_only(fmu: Path, out: Path) -> Path:
    """A copy of ``fmu`` whose modelDescription.xml offers Model Exchange only."""
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "modelDescription.xml":
                element = r"\s*<CoSimulation\b[^>]*?(/>|[^/]>.*?</CoSimulation>)"
                text = re.sub(element, "", data.decode(), count=1, flags=re.S)
                assert "CoSimulation" not in text and "ModelExchange" in text
                data = text.encode()
            dst.writestr(item, data)
    return out


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_a_model_exchange_only_fmu_is_integrated_and_flies_the_builtin_trajectory(
    tmp_path, version
):
    """The project's UAV offering Model Exchange only (named by path: isolated runner,
    integrated by CVode between the ticks) flies the built-in Co-Simulation trajectory. CVode
    restarts at every tick (the held inputs jump), with relative tolerance 1e-8 on positions of
    about 600 m: at most 300 x 6e-6 m = 1.8 mm after the 300 ticks of 3 s."""
    from analysis.fmu.build import ensure_fmu

    fmu = _model_exchange_only(ensure_fmu("UAV", version), tmp_path / "uav_me.fmu")
    a, b = _beside_the_builtin(tmp_path, fmu)
    np.testing.assert_allclose(
        b.vehicle["uav3"]["position"], a.vehicle["uav3"]["position"], rtol=0, atol=2e-3
    )
    assert np.abs(b.vehicle["uav3"]["position"] - a.vehicle["uav3"]["position"]).max() > 0
    with pytest.raises(FMUError, match="Model Exchange only"):
        simulate(load_mission(tmp_path / "by_path.toml"), isolate=False)


def test_batch_configs_are_deterministic_for_a_seed_and_recorded_with_the_system():
    m = _short("simultaneous_arrival", 2.0)
    a = simulate(m, configs=3, seed=11).summary()
    b = simulate(m, configs=3, seed=11).summary()
    c = simulate(m, configs=3, seed=12).summary()
    assert a["per_config"] == b["per_config"]
    assert a["per_config"] != c["per_config"]
    assert a["configs"] == 3 and set(a["statistics"]) >= {"arrival_spread", "min_separation"}


def test_results_carry_the_system_structure(tmp_path):
    run = simulate(_short("road_search", 0.5), output=tmp_path / "r.h5")
    system = json.loads(read_results(run.output).attrs["system"])
    assert [c["name"] for c in system["components"]] == ["uav1", "uav2"]  # no virtual plant
    assert {"from": "guidance.v_cmd", "to": "plant.v_cmd", "unit": "m/s"} in system["connections"]


class _PythonPlant:
    """The batch plant without ``compiled()``: the tick loop steps it through its Python
    ``step`` (the path of isolated, FMI 3.0 and adapter FMUs)."""

    def __init__(self, plant) -> None:
        self._plant = plant
        self.steps = 0

    @property
    def plant_seconds(self) -> float:
        return self._plant.plant_seconds

    def start(self, initial):
        return self._plant.start(initial)

    def step(self, t, dt, commands):
        self.steps += 1
        return self._plant.step(t, dt, commands)

    def close(self) -> None:
        self._plant.close()


def test_a_python_plant_flies_as_the_compiled_one():
    """The batch plant stepped from Python through the loop's callback (BatchPlant.step) and
    stepped inside the compiled loop: the same flight of 3 dispersed configurations."""
    fleet = fleet_from_mission(_short("simultaneous_arrival", 3.0))
    cfg = draw(fleet, 3, seed=5)
    python = _PythonPlant(BatchPlant(plant_parameters(fleet)))
    a = fly(fleet, python, cfg)
    b = fly(fleet, BatchPlant(plant_parameters(fleet)), cfg)
    assert a.completed and b.completed and python.steps == fleet.ticks
    assert a.summary.per_config(fleet.names) == b.summary.per_config(fleet.names)
    assert a.timing["fmu_s"] > 0


def test_a_flight_without_extremes_keeps_the_same_coordination_outcomes():
    """extremes=False (a campaign's flights) folds the zeta band, the final coordination error
    and the arrivals exactly as the full summary does, and reports no extreme it did not fold."""
    fleet = fleet_from_mission(load_mission(EXAMPLES / "simultaneous_arrival.toml"))
    cfg = draw(fleet, 2, seed=3)
    full = fly(fleet, BatchPlant(plant_parameters(fleet)), cfg).summary
    lean = fly(fleet, BatchPlant(plant_parameters(fleet)), cfg, extremes=False).summary
    a, b = full.coordination(), lean.coordination()
    assert np.all(np.isfinite(a["arrival_spread"])) and np.all(a["zeta_convergence_time"] > 0)
    for key in a:
        np.testing.assert_array_equal(a[key], b[key])
    rows_full, rows_lean = full.per_config(fleet.names), lean.per_config(fleet.names)
    for f, le in zip(rows_full, rows_lean, strict=True):
        assert le == {k: f[k] for k in le}
        assert f["arrival_spread"] == pytest.approx(
            np.ptp([f["arrival_errors"][k] for k in fleet.names])
        )
    assert "gamma_q" in rows_full[0] and "gamma_q" not in rows_lean[0]
    assert np.all(np.isinf(lean.min_sep)) and np.all(np.isfinite(full.min_sep))


def test_a_python_plant_that_raises_ends_the_flight_at_that_tick():
    fleet = fleet_from_mission(_short("simultaneous_arrival", 3.0))

    class Failing(_PythonPlant):
        def step(self, t, dt, commands):
            if t >= 1.0 - 1e-12:
                raise FMUError(f"step at t = {t:g} refused")
            return super().step(t, dt, commands)

    res = fly(fleet, Failing(BatchPlant(plant_parameters(fleet))), nominal(fleet))
    assert not res.completed and "step at t = 1 refused" in res.reason
    assert res.t_stop == pytest.approx(1.0)

"""The UAV plant of the batch engine (analysis.engines.plant) against the UAV FMU, closed
forms and model.toml."""

from __future__ import annotations

import math
import re
import shutil
import tomllib
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, instantiate_fmu, read_model_description

from analysis.engines import plant
from analysis.fmu.build import ensure_fmu, find_models_dir

STATES = ["x", "y", "z", "quat_w", "quat_x", "quat_y", "quat_z"]
CHANNELS = ["p", "q", "r", "v", "p_dot", "q_dot", "r_dot", "v_dot"]
OUTPUTS = ["vx", "vy", "vz"] + [f"R{i}{j}" for i in (1, 2, 3) for j in (1, 2, 3)]
INPUTS = ["p_cmd", "q_cmd", "r_cmd", "v_cmd", "wind_n", "wind_e", "wind_d"]


@pytest.fixture(scope="module")
def uav_cs(tmp_path_factory):
    """A factory of initialized FMI 2.0 Co-Simulation instances of the UAV FMU."""
    path = ensure_fmu("UAV", "2.0")
    md = read_model_description(str(path))
    unzip = extract(str(path), str(tmp_path_factory.mktemp("uav_fmi2")))
    vrs = {v.name: v.valueReference for v in md.modelVariables}
    made = []

    def make(start: dict[str, float]):
        fmu = instantiate_fmu(unzip, md, fmi_type="CoSimulation")
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.setReal([vrs[name] for name in start], list(start.values()))
        fmu.exitInitializationMode()
        made.append(fmu)
        return fmu, vrs

    yield make
    for fmu in made:
        fmu.terminate()
        fmu.freeInstance()


def _commands(t: float) -> tuple[np.ndarray, np.ndarray]:
    """Saturating commands (p beyond p_max, q/r steps of +-0.5 beyond q_max/r_max, v beyond
    v_max then below v_min) and a turning wind, at time t."""
    cmd = [1.5 * math.sin(0.7 * t), 0.5 if t % 6 < 3 else -0.5, -0.5 if t % 8 < 4 else 0.5]
    cmd.append(40.0 if t < 10 else 10.0)
    return np.array(cmd), np.array([3.0 * math.cos(0.2 * t), -2.0, 0.5 * math.sin(0.3 * t)])


@pytest.mark.parametrize("h", [0.01, 0.05, 0.037])
def test_plant_reproduces_the_uav_fmu(uav_cs, h):
    # same parameters (overrides included) and initial conditions, 20 s of saturating commands
    # with wind; h = 0.05 and 0.037 take 5 and 4 substeps of dt
    params = plant.PlantParameters.from_model(q_max=0.4, v_max=30.0, wn_r=1.2)
    init = dict(x0=10.0, y0=-5.0, z0=-150.0, psi0=0.7, gamma0=0.05, phi0=0.1)
    init |= dict(p0=0.01, q0=-0.02, r0=0.03, v0=22.0)
    fmu, vrs = uav_cs(params.as_fmu_parameters() | init)
    state = plant.initial_state(
        [10.0, -5.0, -150.0], 0.7, 0.05, 22.0, params, bank=0.1, rates=(0.01, -0.02, 0.03)
    )
    refs = [vrs[n] for n in STATES + CHANNELS + OUTPUTS]
    worst = np.zeros(len(refs))
    for i in range(round(20.0 / h)):
        cmd, wind = _commands(i * h)
        fmu.setReal([vrs[n] for n in INPUTS], [*cmd, *wind])
        fmu.doStep(currentCommunicationPoint=i * h, communicationStepSize=h)
        plant.step(state, cmd, wind, h, params)
        out = plant.outputs(state, wind)
        mine = [
            state.position,
            state.quat,
            state.y,
            state.yd,
            out["velocity"],
            out["R_W_I"].ravel(),
        ]
        worst = np.maximum(worst, np.abs(np.concatenate(mine) - fmu.getReal(refs)))
    # measured on x86-64: 0.0 everywhere (the same operations in the same order as the C)
    assert np.all(worst[:3] < 1e-9), worst  # position [m], ~500 m flown
    assert np.all(worst[3:] < 1e-12), worst  # quaternion, channels (y, y'), velocity, R
    assert np.linalg.norm(state.quat) == pytest.approx(1.0, abs=1e-15)


def test_batched_step_equals_per_element_steps():
    rng = np.random.default_rng(7)
    params = plant.PlantParameters.from_model()
    shape = (3, 2)
    batch = plant.initial_state(
        rng.normal(scale=100.0, size=(*shape, 3)),
        rng.uniform(-math.pi, math.pi, shape),
        rng.uniform(-0.2, 0.2, shape),
        rng.uniform(18.0, 32.0, shape),
        params,
        bank=rng.uniform(-0.5, 0.5, shape),
        rates=rng.uniform(-0.2, 0.2, (*shape, 3)),
    )
    # element i alone, and the whole batch from column-major copies of the state (made
    # contiguous by the step)
    singles = {
        i: plant.PlantState(*(np.array(a[i]) for a in _arrays(batch))) for i in np.ndindex(shape)
    }
    column_major = plant.PlantState(*(np.asfortranarray(a) for a in _arrays(batch)))
    for _ in range(60):
        cmd = rng.uniform(-0.6, 0.6, (*shape, 4))
        cmd[..., 3] = rng.uniform(10.0, 40.0, shape)
        wind = rng.normal(scale=3.0, size=(*shape, 3))
        plant.step(batch, cmd, wind, 0.05, params)
        plant.step(column_major, cmd, wind, 0.05, params)
        for i, single in singles.items():
            plant.step(single, cmd[i], wind[i], 0.05, params)
    for i, single in singles.items():
        for a, b in zip(_arrays(batch), _arrays(single), strict=True):
            np.testing.assert_array_equal(a[i], b)
    for a, b in zip(_arrays(batch), _arrays(column_major), strict=True):
        np.testing.assert_array_equal(a, b)


def _rot(axis: int, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    i, j = [k for k in range(3) if k != axis]
    R = np.eye(3)
    R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
    return R if axis != 1 else R.T  # Ry(a) = [[c, 0, s], [0, 1, 0], [-s, 0, c]]


def test_initial_state_broadcasts_to_rz_ry_rx_with_climb_positive():
    params = plant.PlantParameters.from_model()
    psi, gamma, phi = np.array([0.0, 0.5, -2.0]), 0.1, np.array([[0.0], [0.3]])  # -> (2, 3)
    state = plant.initial_state([1.0, 2.0, -100.0], psi, gamma, 25.0, params, bank=phi)
    assert state.shape == (2, 3)
    out = plant.outputs(state)
    for b, j in np.ndindex(2, 3):
        R = _rot(2, psi[j]) @ _rot(1, gamma) @ _rot(0, phi[b, 0])
        np.testing.assert_allclose(out["R_W_I"][b, j], R, rtol=0, atol=1e-15)
    # gamma > 0 climbs in NED: the down component of w1 is -sin(gamma)
    np.testing.assert_allclose(out["velocity"][..., 2], -25.0 * math.sin(gamma), rtol=1e-15)
    np.testing.assert_array_equal(state.y, np.broadcast_to([0.0, 0.0, 0.0, 25.0], (2, 3, 4)))
    np.testing.assert_array_equal(state.yd, 0.0)
    np.testing.assert_array_equal(state.position, np.broadcast_to([1.0, 2.0, -100.0], (2, 3, 3)))
    np.testing.assert_allclose(np.linalg.norm(state.quat, axis=-1), 1.0, rtol=0, atol=1e-15)


@pytest.mark.parametrize("h", [0.01, 0.05])
def test_coordinated_turn_is_a_circle_of_radius_v_over_r(h):
    # channels at equilibrium with r = r_c and v = v_c (held exactly); level, wings-level start:
    # (3.10) turns w1 at rate r about the local down axis, a circle of radius v / r
    params = plant.PlantParameters.from_model()
    r = np.array([0.05, 0.12, 0.25, -0.3])
    v = np.array([18.0, 25.0, 32.0, 20.0])
    psi0 = np.array([0.0, 1.0, -2.5, 3.0])
    start = np.array([[0.0, 0.0, -200.0], [100.0, -50.0, -300.0], [0.0, 0.0, 0.0], [5.0, 5.0, 5.0]])
    state = plant.initial_state(start, psi0, 0.0, v, params, rates=np.stack([0 * r, 0 * r, r], -1))
    cmd = np.stack([0 * r, 0 * r, r, v], axis=-1)
    steps = round(30.0 / h)
    for _ in range(steps):
        plant.step(state, cmd, None, h, params)
    t = steps * h
    psi = psi0 + r * t
    expected = start + (v / r)[:, None] * np.stack(
        [np.sin(psi) - np.sin(psi0), np.cos(psi0) - np.cos(psi), 0 * psi], axis=-1
    )
    # the RK4 truncation error at |r| dt <= 0.003 is below rounding
    np.testing.assert_allclose(state.position, expected, rtol=0, atol=1e-9)  # measured 3e-11
    centre = start + (v / r)[:, None] * np.stack([-np.sin(psi0), np.cos(psi0), 0 * r], -1)
    radius = np.linalg.norm(state.position - centre, axis=-1)
    np.testing.assert_allclose(radius, np.abs(v / r), rtol=2e-12)  # measured 4e-13
    np.testing.assert_array_equal(state.y, cmd)  # exact equilibrium of the channels
    out = plant.outputs(state)
    np.testing.assert_allclose(
        out["velocity"][..., :2], v[:, None] * np.stack([np.cos(psi), np.sin(psi)], -1), atol=1e-10
    )


def _model_toml_parameters(models_dir: Path) -> dict[str, float]:
    data = tomllib.loads((models_dir / "UAV" / "model.toml").read_text())
    return {v["name"]: v["start"] for v in data["variables"] if v["causality"] == "parameter"}


def test_parameters_come_from_model_toml_and_overrides_apply(tmp_path):
    expected = _model_toml_parameters(find_models_dir())
    params = plant.PlantParameters.from_model()
    names = [f.name for f in fields(plant.PlantParameters)]
    assert {n: getattr(params, n) for n in names} == {n: expected[n] for n in names}
    assert params.as_fmu_parameters() == {n: expected[n] for n in names}
    changed = plant.PlantParameters.from_model(q_max=0.25, v_min=15.0, dt=0.005)
    assert (changed.q_max, changed.v_min, changed.dt) == (0.25, 15.0, 0.005)
    assert changed.r_max == expected["r_max"] and changed.wn_q == expected["wn_q"]
    # another models/ directory is read, not a cached copy of the defaults
    models = shutil.copytree(find_models_dir(), tmp_path / "models")
    toml = models / "UAV" / "model.toml"
    toml.write_text(re.sub(r'(name = "wn_q",[^}]*start = )3\.0', r"\g<1>4.5", toml.read_text()))
    assert _model_toml_parameters(models)["wn_q"] == 4.5
    assert plant.PlantParameters.from_model(models).wn_q == 4.5


def test_unknown_or_invalid_parameters_are_clear_errors():
    with pytest.raises(
        plant.PlantParameterError, match=r"unknown plant parameter\(s\) \['q_maxx'\]"
    ):
        plant.PlantParameters.from_model(q_maxx=0.3)
    with pytest.raises(plant.PlantParameterError, match="initial_state"):
        plant.PlantParameters.from_model(v0=25.0)  # an initial condition, not a parameter
    with pytest.raises(plant.PlantParameterError, match="v_min"):
        plant.PlantParameters.from_model(v_min=40.0)
    with pytest.raises(plant.PlantParameterError, match="zeta_q"):
        plant.PlantParameters.from_model(zeta_q=-0.5)
    params = plant.PlantParameters.from_model()
    state = plant.initial_state([0.0, 0.0, 0.0], 0.0, 0.0, 20.0, params)
    with pytest.raises(plant.PlantParameterError, match="h > 0"):
        plant.step(state, [0.0, 0.0, 0.0, 20.0], None, 0.0, params)


def _arrays(state: plant.PlantState) -> tuple[np.ndarray, ...]:
    return state.position, state.quat, state.y, state.yd


def test_step_columns_checks_its_array_shapes():
    params = plant.PlantParameters.from_model()
    nsub, hs, phi = plant.substep_scheme(params, 0.01)
    lim = plant.limits(params)
    P = plant.padded(5)
    assert P == plant.LANES and plant.padded(0) == plant.LANES and plant.padded(9) == 16
    state, cmd, wind = np.zeros((15, P)), np.zeros((4, P)), np.zeros((3, P))
    with pytest.raises(ValueError, match="multiple of LANES"):
        plant.step_columns(np.zeros((15, 5)), cmd[:, :5].copy(), wind[:, :5].copy(),
                           np.zeros((0, 5)), nsub, hs, phi, lim)  # fmt: skip
    with pytest.raises(ValueError, match="one length P"):
        plant.step_columns(state, np.zeros((4, 2 * P)), wind, np.zeros((0, P)), nsub, hs, phi, lim)
    with pytest.raises(ValueError, match=r"\(15, P\) state"):
        plant.step_columns(np.zeros((14, P)), cmd, wind, np.zeros((0, P)), nsub, hs, phi, lim)
    with pytest.raises(ValueError, match=r"\(9, P\)"):
        plant.step_columns(state, cmd, wind, np.zeros((3, P)), nsub, hs, phi, lim)


def test_padding_columns_do_not_touch_the_rows():
    # a row's values do not depend on the other lanes of its vector: 5 rows padded to 8 (the
    # padding at rest) against each row stepped alone
    params = plant.PlantParameters.from_model()
    rng = np.random.default_rng(3)
    state = plant.initial_state(rng.normal(scale=50.0, size=(5, 3)), rng.uniform(-3, 3, 5), 0.0,
                                rng.uniform(18.0, 30.0, 5), params)  # fmt: skip
    cols = plant.state_columns(state)
    assert cols.shape == (15, plant.LANES)
    np.testing.assert_array_equal(cols[plant.QUAT, 5:], 1.0)
    alone = [plant.PlantState(*(np.array(a[i : i + 1]) for a in _arrays(state))) for i in range(5)]
    cmd = np.column_stack([np.zeros(5), rng.uniform(-0.5, 0.5, (5, 2)), rng.uniform(15, 35, 5)])
    for _ in range(50):
        plant.step(state, cmd, None, 0.01, params)
        for i, s in enumerate(alone):
            plant.step(s, cmd[i], None, 0.01, params)
    for i, s in enumerate(alone):
        for a, b in zip(_arrays(state), _arrays(s), strict=True):
            np.testing.assert_array_equal(a[i], b[0])


@pytest.mark.parametrize("outputs", [0, plant.ATTITUDE_COLUMNS, plant.OUTPUT_COLUMNS])
def test_numpy_evaluation_of_the_plant_formulas_equals_the_vector_code(outputs):
    # the plant where numba is disabled (the benchmarks' plain loop): the same formulas on
    # float64 arrays; 3 substeps with wind and saturating commands
    params = plant.PlantParameters.from_model(q_max=0.3)
    rng = np.random.default_rng(11)
    state = plant.initial_state(rng.normal(scale=80.0, size=(13, 3)), rng.uniform(-3, 3, 13),
                                rng.uniform(-0.2, 0.2, 13), rng.uniform(18, 30, 13), params,
                                bank=rng.uniform(-0.4, 0.4, 13))  # fmt: skip
    nsub, hs, phi = plant.substep_scheme(params, 0.03)
    assert nsub == 3
    a = plant.state_columns(state)
    b = a.copy()
    P = a.shape[1]
    out_a, out_b = np.zeros((outputs, P)), np.zeros((outputs, P))
    lim = plant.limits(params)
    for _ in range(40):
        cmd = np.vstack([rng.uniform(-1, 1, (3, P)), rng.uniform(10, 40, (1, P))])
        wind = rng.normal(scale=2.0, size=(3, P))
        plant.step_columns(a, cmd, wind, out_a, nsub, hs, phi, lim)
        plant._plant_columns(b, cmd, wind, out_b, nsub, hs, phi, lim)
    np.testing.assert_array_equal(a.view(np.int64), b.view(np.int64))
    np.testing.assert_array_equal(out_a.view(np.int64), out_b.view(np.int64))

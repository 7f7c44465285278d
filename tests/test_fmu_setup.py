"""A mission's FMU set-up is checked before any flight: every [vehicles.mapping] entry and
[vehicles.parameters] key names a variable of the FMU, and every value set from the mission has
the variable's declared type and lies in its declared min/max (FMI 2 and FMI 3)."""

from __future__ import annotations

from pathlib import Path

import pytest
from fmpy import read_model_description

from analysis.cli import main
from analysis.fmu.build import ensure_fmu
from analysis.fmu.description import declared_range, parameter_problem
from tests.broken_fmus import FMUFactory

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.fixture(scope="module")
def make_fmu(tmp_path_factory) -> FMUFactory:
    return FMUFactory(tmp_path_factory.mktemp("setup-fmus"))


def _refused(tmp_path: Path, mission: Path, capsys) -> str:
    """Simulate ``mission`` with -o: exit 2, no traceback, no results file; the error text."""
    out = tmp_path / "never.h5"
    assert main(["simulate", str(mission), "-o", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("fleetcert: error: ") and "Traceback" not in err
    assert not out.exists()
    return err


def _aerosonde(tmp_path: Path, version: str, old: str, new: str) -> Path:
    """examples/vendor_autopilot.toml on the built Aerosonde FMU with ``old`` replaced."""
    text = (EXAMPLES / "vendor_autopilot.toml").read_text()
    assert old in text
    fmu = ensure_fmu("Aerosonde", version)
    text = text.replace('"../fmus/Aerosonde_fmi2.fmu"', f'"{fmu}"').replace(old, new)
    path = tmp_path / "vendor.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("version", ["2.0", "3.0"])
@pytest.mark.parametrize(
    ("old", "new", "vehicles", "expected"),
    [
        ("gust_seed = 1.0", "gust_seed = -5.0", (1,),
         "parameters.gust_seed: FMU Aerosonde_fmi{v}.fmu variable 'gust_seed' = -5 is outside "
         "its declared range [1, 2147483648]"),
        ("gust_intensity = 1.0", "gust_intensity = -1.0", (1, 2, 3),
         "parameters.gust_intensity: FMU Aerosonde_fmi{v}.fmu variable 'gust_intensity' = -1 "
         "is outside its declared range [0, 10]"),
    ],
)  # fmt: skip
def test_a_vendor_parameter_outside_its_declared_range_is_refused_before_flying(
    tmp_path, capsys, version, old, new, vehicles, expected
):
    mission = _aerosonde(tmp_path, version, old, new)
    err = _refused(tmp_path, mission, capsys)
    for k in vehicles:  # every vehicle given the value is named
        assert f"{mission}: vehicles[{k}].{expected.format(v=version[0])}" in err


@pytest.mark.parametrize(
    ("old", "new", "expected"),
    [
        ('x0 = "init_n_m"', 'x0 = "init_nn_m"',
         "vehicles[1].mapping.x0: FMU Aerosonde_fmi2.fmu has no variable 'init_nn_m' "
         "(close names: 'init_n_m'"),
        ("gust_seed = 1.0", "gust_sed = 1.0",
         "vehicles[1].parameters.gust_sed: FMU Aerosonde_fmi2.fmu has no variable "
         "'gust_sed' (close names: 'gust_seed'"),
    ],
)  # fmt: skip
def test_a_mapping_entry_or_parameter_naming_no_fmu_variable_is_named_with_close_names(
    tmp_path, capsys, old, new, expected
):
    mission = _aerosonde(tmp_path, "2.0", old, new)
    err = _refused(tmp_path, mission, capsys)
    assert f"{mission}: {expected}" in err


def test_an_unused_adapter_signal_naming_no_variable_is_an_error(tmp_path, capsys):
    """alpha is read only by the wind estimator; the mission flies wind_estimate = "fmu"."""
    mission = _aerosonde(tmp_path, "2.0", 'alpha = "alpha_deg"', 'alpha = "alpha_dg"')
    err = _refused(tmp_path, mission, capsys)
    assert "vehicles[2].mapping.alpha: FMU Aerosonde_fmi2.fmu has no variable 'alpha_dg'" in err
    assert "'alpha_deg'" in err


def _kinematic(tmp_path: Path, fmu: Path, tables: str) -> Path:
    """The simultaneous-arrival mission with uav2 flying ``fmu`` with ``tables`` after it."""
    text = (EXAMPLES / "simultaneous_arrival.toml").read_text()
    text = text.replace(
        'name = "uav2"\n', f'name = "uav2"\nmodel = "{fmu.name}"\n{tables}', 1
    ).replace("t_final = 95.0", "t_final = 1.0")
    (tmp_path / fmu.name).write_bytes(fmu.read_bytes())
    path = tmp_path / "kinematic.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("kind", "value", "expected"),
    [
        ("Integer", "1.5", "= 1.5, expected a whole number (Integer)"),
        ("Boolean", "2.0", "= 2.0 is outside the range of Boolean (0 or 1)"),
    ],
)
def test_a_parameter_value_that_its_integer_or_boolean_type_cannot_hold_is_refused(
    tmp_path, capsys, make_fmu, kind, value, expected
):
    fmu = make_fmu("good", types={"tau": kind})
    mission = _kinematic(tmp_path, fmu, f"[vehicles.parameters]\ntau = {value}\n")
    err = _refused(tmp_path, mission, capsys)
    assert f"{mission}: vehicles[2].parameters.tau: FMU {fmu.name} variable 'tau' {expected}" in err


def test_a_parameter_below_the_declared_min_of_a_kinematic_fmu_is_refused(
    tmp_path, capsys, make_fmu
):
    fmu = make_fmu("good", ranges={"tau": (0.1, None)})
    mission = _kinematic(tmp_path, fmu, "[vehicles.parameters]\ntau = 0.01\n")
    err = _refused(tmp_path, mission, capsys)
    assert "variable 'tau' = 0.01 is outside its declared range [0.1, inf]" in err


def test_an_initial_state_outside_the_declared_range_names_the_initial_key(
    tmp_path, capsys, make_fmu
):
    """v0 mapped onto a parameter declared 0.1 .. 1: the initial speed (~21 m/s) is refused."""
    fmu = make_fmu("good", ranges={"tau": (0.1, 1.0)}, units={"tau": None})
    mission = _kinematic(tmp_path, fmu, '[vehicles.mapping]\nv0 = "tau"\n')
    err = _refused(tmp_path, mission, capsys)
    assert f"{mission}: vehicles[2].initial.speed: FMU {fmu.name} variable 'tau' (v0) = " in err
    assert "is outside its declared range [0.1, 1]" in err


def test_declared_ranges_of_fmi2_and_fmi3_variables_and_their_declared_types():
    for version in ("2.0", "3.0"):
        md = read_model_description(str(ensure_fmu("Aerosonde", version)))
        by = {v.name: v for v in md.modelVariables}
        assert declared_range(by["gust_seed"]) == (1.0, 2.0**31)
        assert declared_range(by["init_n_m"]) == (-float("inf"), float("inf"))
        fmi3 = version == "3.0"
        assert parameter_problem(by["gust_seed"], 3.0, fmi3) is None
        assert parameter_problem(by["gust_seed"], 0.0, fmi3) is not None
        assert "not a parameter" in str(parameter_problem(by["pos_n_m"], 0.0, fmi3))

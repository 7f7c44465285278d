"""`check_fmu` and `fleetcert fmus check`: XML bombs, XXE, FMI kinds, convention, mapping, units."""

from __future__ import annotations

import argparse
import math
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest
from broken_fmus import BILLION_LAUGHS, FMUFactory, model_description, write_fmu, xxe_doctype
from lxml import etree

from analysis.cli import main
from analysis.errors import FleetcertError, FMUError
from analysis.fmu.check import add_check_parser, check_fmu, load_mapping, run_check
from analysis.fmu.description import (
    _safe_parser,
    convention_interface,
    parse_xml_safely,
    read_description,
    unit_conversion,
)


@pytest.fixture(scope="module")
def make_fmu(tmp_path_factory) -> FMUFactory:
    return FMUFactory(tmp_path_factory.mktemp("check_fmus"))


def _md(**options):
    md, problems = read_description(model_description("uav_good", **options).encode())
    assert md is not None
    return md, problems


def test_good_fmu_is_fit_and_runs(make_fmu):
    report = check_fmu(make_fmu("good"), run_seconds=1.0)
    assert report.fit, report.format()
    assert report.run is not None and report.run.completed
    assert report.run.times[-1] == pytest.approx(1.0)
    assert "fit to use" in report.format()


def test_billion_laughs_is_refused_without_expansion(make_fmu, tmp_path):
    xml = model_description("uav_good", doctype=BILLION_LAUGHS, description="&lol9;")
    path = write_fmu(tmp_path / "laughs.fmu", make_fmu.library("good"), "uav_good", xml)
    report = check_fmu(path)
    assert not report.fit
    assert any("declares entities" in p for p in report.problems), report.problems
    assert "lollollol" not in report.format()


def test_external_entity_is_refused_and_never_read(make_fmu, tmp_path):
    secret = tmp_path / "secret.txt"
    secret.write_text("TOPSECRET")
    xml = model_description("uav_good", doctype=xxe_doctype(secret), description="&xxe;")
    path = write_fmu(tmp_path / "xxe.fmu", make_fmu.library("good"), "uav_good", xml)
    report = check_fmu(path, run_seconds=1.0)
    assert not report.fit and report.run is None
    assert any("declares entities" in p for p in report.problems)
    assert "TOPSECRET" not in report.format()


def test_parser_itself_does_not_expand_entities(tmp_path):
    # behind the textual screen, lxml is told not to resolve entities nor load DTDs
    secret = tmp_path / "secret.txt"
    secret.write_text("TOPSECRET")
    xml = f'<!DOCTYPE a [<!ENTITY e "boom"><!ENTITY f SYSTEM "file://{secret}">]><a>&e;&f;</a>'
    root = etree.fromstring(xml.encode(), _safe_parser())
    text = etree.tostring(root).decode()
    assert "boom" not in text and "TOPSECRET" not in text
    with pytest.raises(FMUError, match="declares entities"):
        parse_xml_safely(xml.encode())
    assert parse_xml_safely(b"<!DOCTYPE a><a/>").tag == "a"  # a bare DOCTYPE is harmless
    with pytest.raises(FMUError, match="external DTD"):
        parse_xml_safely(b'<!DOCTYPE a SYSTEM "file:///etc/passwd"><a/>')
    with pytest.raises(FMUError, match="not well-formed"):
        parse_xml_safely(b"<a>")


def test_path_traversal_fmu_is_unfit(make_fmu, tmp_path):
    path = write_fmu(
        tmp_path / "trav.fmu",
        make_fmu.library("good"),
        "uav_good",
        model_description("uav_good"),
        extra={"../evil": "x"},
    )
    report = check_fmu(path, run_seconds=1.0)
    assert not report.fit and any("'..'" in p for p in report.problems)
    assert not (tmp_path.parent / "evil").exists()


def test_an_fmu_without_co_simulation_or_model_exchange_is_a_wrong_kind(make_fmu):
    report = check_fmu(make_fmu("good", interfaces=()))
    assert any("neither Co-Simulation nor Model Exchange" in p for p in report.problems)


def test_a_model_exchange_only_fmu_is_of_a_kind_the_runner_integrates(make_fmu):
    report = check_fmu(make_fmu("good", interfaces=("ModelExchange",)))
    assert not any("Model Exchange" in p for p in report.problems), report.problems


def test_fmpy_validation_problems_are_reported(make_fmu):
    report = check_fmu(make_fmu("good", names={"y": "x"}))
    assert any('"x"' in p and "not unique" in p for p in report.problems), report.problems


def test_missing_convention_variables_are_named(make_fmu):
    report = check_fmu(make_fmu("good", drop=("v_cmd", "qz")))
    text = "\n".join(report.problems)
    assert "input 'v_cmd': no such variable" in text
    assert "missing 'qz'" in text


def test_missing_native_library_is_a_problem(tmp_path):
    path = write_fmu(tmp_path / "nolib.fmu", None, "uav_good", model_description("uav_good"))
    report = check_fmu(path)
    assert any("no native library binaries/linux64/uav_good.so" in p for p in report.problems)


def test_nan_fmu_fails_the_run_check_naming_variable(make_fmu):
    report = check_fmu(make_fmu("nan"), run_seconds=1.0, dt=0.1)
    assert not report.fit
    assert any("output 'y' = nan" in p for p in report.problems)


def test_segfault_fmu_fails_the_run_check_and_caller_survives(make_fmu):
    report = check_fmu(make_fmu("segfault"), run_seconds=1.0, dt=0.1)
    assert not report.fit and any("SIGSEGV" in p for p in report.problems)


def test_known_units_convert_to_si():
    # independent constants: 1 kn = 1852 m / 3600 s, 1 ft = 0.3048 m, 1 km/h = 1/3.6 m/s
    assert unit_conversion("kn", "m/s") == pytest.approx((1852 / 3600, 0.0), rel=1e-15)
    assert unit_conversion("ft", "m") == pytest.approx((0.3048, 0.0), rel=1e-15)
    assert unit_conversion("km/h", "m/s") == pytest.approx((1 / 3.6, 0.0), rel=1e-15)
    assert unit_conversion("deg/s", "rad/s") == pytest.approx((math.pi / 180, 0.0), rel=1e-15)
    assert unit_conversion(None, "m") == (1.0, 0.0)
    with pytest.raises(FMUError, match="'ft' is a 'm' unit, expected 'm/s'"):
        unit_conversion("ft", "m/s")


def test_unit_definitions_base_unit_factor_is_used():
    md, problems = _md(units={"v": "kn", "q": "deg/s"})
    assert problems == []
    iface, problems = convention_interface(md)
    assert problems == []
    sig = {s.name: s for s in iface.outputs}
    assert sig["v"].factor == pytest.approx(1852 / 3600) and sig["q"].factor == pytest.approx(
        math.pi / 180
    )


def test_unknown_unit_is_an_error_naming_the_variable(make_fmu):
    report = check_fmu(make_fmu("good", units={"v_cmd": "furlong/fortnight"}))
    assert any(
        "input 'v_cmd'" in p and "'furlong/fortnight'" in p and "cannot be converted" in p
        for p in report.problems
    ), report.problems
    md, _ = _md(units={"x": "parsec"}, unit_definitions=False)
    _, problems = convention_interface(md)
    assert any("output 'x'" in p and "unknown unit 'parsec'" in p for p in problems)


def test_mapping_connects_a_vendor_fmu_with_other_names_and_units(make_fmu):
    names = {"q_cmd": "pitch_rate_cmd", "v": "airspeed"}
    units = {"q_cmd": "deg/s", "v": "kn", "v_cmd": "kn"}  # the model computes in knots
    path = make_fmu("good", names=names, units=units)
    report = check_fmu(path)
    assert any("input 'q_cmd': no such variable" in p for p in report.problems)
    mapping = {"q_cmd": ("pitch_rate_cmd", "deg/s"), "v": ("airspeed", None)}
    report = check_fmu(path, run_seconds=0.5, mapping=mapping)
    assert report.fit, report.format()
    assert report.run.outputs["v"][-1] == pytest.approx(20 * 1852 / 3600)
    wrong = {"q_cmd": ("pitch_rate_cmd", "rad/s"), "v": "airspeed"}
    report = check_fmu(path, mapping=wrong)
    assert any(
        "'q_cmd' (FMU variable 'pitch_rate_cmd')" in p and "mapping says unit 'rad/s'" in p
        for p in report.problems
    )
    with pytest.raises(FMUError, match="'speed' is not a convention name"):
        check_fmu(path, mapping={"speed": "airspeed"})


def test_cli_check_exit_status_and_report(make_fmu, tmp_path, capsys):
    parser = argparse.ArgumentParser()
    add_check_parser(parser.add_subparsers())
    args = parser.parse_args(["check", str(make_fmu("good")), "--run", "0.5"])
    assert run_check(args) == 0 and "fit to use" in capsys.readouterr().out
    args = parser.parse_args(["check", str(make_fmu("error")), "--run", "1", "--timeout", "5"])
    assert run_check(args) == 1
    out = capsys.readouterr().out
    assert "1 problem(s)" in out and "fmi2DoStep" in out and "fmi2Error" in out
    mapping = tmp_path / "map.toml"
    mapping.write_text('[mapping]\nq_cmd = { variable = "pitch_rate_cmd", unit = "deg/s" }\n')
    assert load_mapping(mapping) == {"q_cmd": ("pitch_rate_cmd", "deg/s")}
    mapping.write_text("q_cmd = 3\n")
    with pytest.raises(FMUError, match=r"\[mapping\].q_cmd = 3"):
        load_mapping(mapping)


def test_report_lists_problems_when_zip_is_garbage(tmp_path):
    junk = tmp_path / "junk.fmu"
    junk.write_bytes(b"PK\x03\x04garbage")
    report = check_fmu(junk, run_seconds=1.0)
    assert not report.fit and "not a zip archive" in report.format()
    assert zipfile.is_zipfile(junk) is False


def _project_fmu(name: str, version: str):
    build = pytest.importorskip("analysis.fmu.build")
    missing = [tool for tool in ("gcc", "cmake") if shutil.which(tool) is None]
    if missing:  # the only reason to skip: any other build error is a failure
        pytest.skip(f"cannot build {name} FMI {version}: {' and '.join(missing)} not found")
    return build.ensure_fmu(name, version)


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_project_uav_fmu_passes_check_with_run(version):
    report = check_fmu(_project_fmu("UAV", version), run_seconds=2.0)
    assert report.fit, report.format()
    assert report.run.completed and report.run.times[-1] == pytest.approx(2.0)


@pytest.mark.parametrize("name", ["UAVKinematics", "Autopilot"])
def test_project_component_fmus_pass_check_without_convention(name):
    path = _project_fmu(name, "2.0")
    report = check_fmu(path, run_seconds=1.0, convention=False)
    assert report.fit, report.format()
    assert not check_fmu(path).fit  # components alone do not follow the vehicle convention


def test_fleetcert_fmus_check_command_exit_codes(make_fmu, capsys):
    cli = pytest.importorskip("analysis.cli")
    pytest.importorskip("analysis.commands.fmus")
    assert cli.main(["fmus", "check", str(make_fmu("good")), "--run", "0.5"]) == 0
    assert "fit to use" in capsys.readouterr().out
    assert cli.main(["fmus", "check", str(make_fmu("good", interfaces=()))]) == 1
    assert "neither Co-Simulation nor Model Exchange" in capsys.readouterr().out


@pytest.mark.parametrize("seconds", ["inf", "nan", "-1", "0", "2e6"])
def test_fmus_check_rejects_a_run_length_that_is_not_finite_positive_and_bounded(
    seconds, make_fmu, capsys
):
    """`--run inf` used to end in an OverflowError traceback from round(inf / dt)."""
    cli = pytest.importorskip("analysis.cli")
    pytest.importorskip("analysis.commands.fmus")
    assert cli.main(["fmus", "check", str(make_fmu("good")), "--run", seconds]) == 2
    err = capsys.readouterr().err
    assert "run_seconds (--run)" in err and "(0, 1e+06]" in err and "Traceback" not in err
    with pytest.raises(FleetcertError, match=r"expected a finite number of seconds"):
        check_fmu(make_fmu("good"), run_seconds=float(seconds))


def test_check_fmu_rejects_a_non_finite_step(make_fmu):
    with pytest.raises(FleetcertError, match=r"dt = inf: expected a finite communication step"):
        check_fmu(make_fmu("good"), run_seconds=1.0, dt=math.inf)


def test_a_mapping_that_wires_two_convention_names_to_one_variable_is_refused(make_fmu):
    path = make_fmu("good")
    report = check_fmu(path, mapping={"r_cmd": "q_cmd"})
    assert not report.fit
    assert any("'q_cmd', 'r_cmd': all wired to the FMU variable 'q_cmd'" in p
               for p in report.problems), report.problems  # fmt: skip
    attitude = {"qx": "qw", "qy": "qw", "qz": "qw"}
    report = check_fmu(path, mapping=attitude)
    assert any("'qw', 'qx', 'qy', 'qz': all wired to the FMU variable 'qw'" in p
               for p in report.problems), report.problems  # fmt: skip
    assert check_fmu(path).fit  # each name on its own variable


def test_check_run_says_when_the_run_was_skipped(make_fmu):
    report = check_fmu(make_fmu("good"), run_seconds=0.5, mapping={"r_cmd": "q_cmd"})
    assert report.run is None and report.run_skipped == 0.5
    assert "the run of 0.5 s was skipped" in report.format()
    report = check_fmu(make_fmu("good"), run_seconds=0.5)
    assert report.run is not None and report.run_skipped is None
    assert "skipped" not in report.format() and "ran to t = 0.5 s" in report.format()


def test_check_run_starts_at_the_default_experiments_start_time(make_fmu):
    report = check_fmu(make_fmu("good", start_time=100.0), run_seconds=0.5)
    assert report.fit, report.format()
    assert report.run.times[0] == 100.0 and report.run.times[-1] == pytest.approx(100.5)
    assert "ran to t = 100.5 s" in report.format()


def test_the_attitude_read_at_the_first_sample_must_be_a_unit_quaternion(make_fmu):
    from analysis.fmu.check import attitude_problems
    from analysis.fmu.runner import RunResult

    names = ("qw", "qx", "qy", "qz")
    zero = RunResult("vendor.fmu", names, np.array([0.0, 0.1]), np.zeros((2, 4)), True)
    (problem,) = attitude_problems(zero)
    assert "qw, qx, qy, qz at t = 0 s have norm 0, not a unit quaternion" in problem
    unit = RunResult("vendor.fmu", names, np.array([0.0]), np.array([[0.6, 0.0, 0.8, 0.0]]), True)
    assert attitude_problems(unit) == []
    assert check_fmu(make_fmu("good"), run_seconds=0.2).fit  # the test FMU starts level


@pytest.mark.parametrize("suffix", [".csv", ".h5"])
def test_check_run_writes_every_output_as_fmpy_computes_it(tmp_path, suffix, capsys):
    """``--no-convention``: every real output, inputs at their start values, as fmpy's own
    simulate_fmu gives them at the same communication points."""
    import h5py
    from fmpy import simulate_fmu

    fmu = Path(__file__).resolve().parents[1] / "fmus" / "UAV_fmi2.fmu"
    out = tmp_path / f"run{suffix}"
    argv = ["fmus", "check", str(fmu), "--run", "1", "--step", "0.1", "--no-convention",
            "-o", str(out), "--start-values", "x0=150.0"]  # fmt: skip
    assert main(argv) == 0, capsys.readouterr()
    if suffix == ".csv":
        lines = out.read_text().splitlines()
        assert lines[1] == "# completed: true"
        names = lines[2].split(",")
        data = np.loadtxt(lines[3:], delimiter=",", ndmin=2)
        ours = {n: data[:, i] for i, n in enumerate(names)}
    else:
        with h5py.File(out) as f:
            assert bool(f.attrs["completed"])
            ours = {n: f[n][...] for n in f}
    ref = simulate_fmu(str(fmu), stop_time=1.0, output_interval=0.1, start_values={"x0": 150.0})
    assert np.allclose(ours["time"], ref["time"], rtol=0, atol=1e-12)
    outputs = [n for n in ref.dtype.names if n != "time"]
    assert set(outputs) <= set(ours) and len(outputs) >= 10
    for n in outputs:
        assert np.allclose(ours[n], ref[n], rtol=1e-12, atol=1e-12), n
    assert ours["x"][0] == 150.0  # the start value reached the FMU

"""FMI error handling of the plant FMUs, rebuild-on-change of the build, and `fleetcert fmus`."""

from __future__ import annotations

import shutil
from ctypes import c_char_p

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

from analysis.cli import main
from analysis.errors import FMUError
from analysis.fmu import build
from analysis.fmu.inventory import describe


@pytest.fixture(scope="session")
def uav_slaves(tmp_path_factory):
    """(FMI 2 path, unzip dir, description), (FMI 3 ...) of the combined UAV FMU."""
    out = {}
    for version in ("2.0", "3.0"):
        path = build.ensure_fmu("UAV", version)
        unzip = extract(str(path), str(tmp_path_factory.mktemp(f"uav{version[0]}")))
        out[version] = (path, unzip, read_model_description(str(path)))
    return out


def _slave(uav_slaves, version, messages):
    path, unzip, md = uav_slaves[version]
    kw = dict(
        guid=md.guid,
        unzipDirectory=unzip,
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="uav",
    )
    if version == "2.0":
        from fmpy.fmi2 import defaultCallbacks, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

        def logger(env, name, status, category, message):
            messages.append((status, message.decode()))

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(logger)
        cb.allocateMemory = defaultCallbacks.allocateMemory
        cb.freeMemory = defaultCallbacks.freeMemory
        cb.stepFinished = defaultCallbacks.stepFinished
        fmu = FMU2Slave(**kw)
        fmu.instantiate(callbacks=cb)
        fmu._cb = cb  # keep the callbacks alive
    else:

        def log_message(env, status, category, message):
            text = message if isinstance(message, bytes) else c_char_p(message).value
            messages.append((status, text.decode()))

        fmu = FMU3Slave(**kw)
        fmu.instantiate(logMessage=log_message)
    vrs = {v.name: v.valueReference for v in md.modelVariables}
    return fmu, vrs


def _set(fmu, version, vrs, name, value):
    if version == "2.0":
        fmu.setReal([vrs[name]], [value])
    else:
        fmu.setFloat64([vrs[name]], [value])


def _enter_init(fmu, version):
    if version == "2.0":
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
    else:
        fmu.enterInitializationMode(startTime=0.0)


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_bad_parameter_returns_fmi_error_with_logged_message(uav_slaves, version):
    messages: list = []
    fmu, vrs = _slave(uav_slaves, version, messages)
    _set(fmu, version, vrs, "zeta_q", -0.5)
    _enter_init(fmu, version)
    with pytest.raises(FMICallException, match="status 3"):
        fmu.exitInitializationMode()
    assert any(s == 3 and "zeta_q = -0.5" in m for s, m in messages), messages
    fmu.freeInstance()


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_non_finite_input_returns_fmi_error_and_step_still_works(uav_slaves, version):
    messages: list = []
    fmu, vrs = _slave(uav_slaves, version, messages)
    _enter_init(fmu, version)
    fmu.exitInitializationMode()
    with pytest.raises(FMICallException, match="status 3"):
        _set(fmu, version, vrs, "q_cmd", float("nan"))
    assert any("q_cmd = nan" in m for _, m in messages), messages
    with pytest.raises(FMICallException, match="status 3"):
        _set(fmu, version, vrs, "wn_v", 2.0)  # fixed parameter after initialization
    assert any("wn_v is fixed" in m for _, m in messages), messages
    # the rejected values were not stored: a step runs from the valid state
    fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=1.0)
    get = fmu.getReal if version == "2.0" else fmu.getFloat64
    x, q = get([vrs["x"], vrs["q"]])
    assert x == pytest.approx(20.0, rel=1e-12) and q == 0.0
    with pytest.raises(FMICallException):
        fmu.doStep(currentCommunicationPoint=1.0, communicationStepSize=-1.0)
    fmu.terminate()
    fmu.freeInstance()


def test_build_skips_unchanged_sources_and_rebuilds_changed_ones(tmp_path):
    models = tmp_path / "models"
    shutil.copytree(build.MODELS_DIR, models)
    out = tmp_path / "fmus"
    first = build.build_fmu("UAVKinematics", 2, fmu_dir=out, models_dir=models)
    again = build.build_fmu("UAVKinematics", "2.0", fmu_dir=out, models_dir=models)
    assert first.rebuilt and not again.rebuilt and first.sha256 == again.sha256
    source = models / "UAVKinematics" / "model.c"
    source.write_text(source.read_text() + "\n/* changed */\n")
    changed = build.build_fmu("UAVKinematics", 2, fmu_dir=out, models_dir=models)
    assert changed.rebuilt
    assert build.stored_hash(changed.path) == build.source_hash("UAVKinematics", 2, models)
    info = describe(changed.path)
    assert info.fmi_version == "2.0" and info.interfaces == ("ModelExchange", "CoSimulation")
    assert "sources/model.c" in __import__("zipfile").ZipFile(changed.path).namelist()


def test_fmu_sources_are_shipped_with_build_description(uav_slaves):
    import zipfile

    names2 = zipfile.ZipFile(uav_slaves["2.0"][0]).namelist()
    names3 = zipfile.ZipFile(uav_slaves["3.0"][0]).namelist()
    for names in (names2, names3):
        for f in ("model.c", "uav_core.c", "autopilot_core.c", "model_vars.h"):
            assert f"sources/{f}" in names
    assert "sources/buildDescription.xml" in names3
    md = read_model_description(str(uav_slaves["2.0"][0]))
    assert md.buildConfigurations[0].sourceFileSets[0].sourceFiles == [
        "model.c",
        "autopilot_core.c",
        "uav_core.c",
        "fmi2_layer.c",
    ]


def test_unknown_model_and_version_are_clear_errors():
    with pytest.raises(FMUError, match="model 'Plane' is unknown"):
        build.ensure_fmu("Plane", 2)
    with pytest.raises(FMUError, match="fmi_version = '4.0'"):
        build.fmu_path("UAV", "4.0")


def test_cli_fmus_list_shows_versions_interfaces_and_sha256(uav_slaves, capsys):
    assert main(["fmus", "list", "--dir", str(uav_slaves["3.0"][0].parent)]) == 0
    out = capsys.readouterr().out
    sha = build.sha256_file(uav_slaves["3.0"][0])
    assert "UAV_fmi3.fmu  (UAV, FMI 3.0, ModelExchange + CoSimulation)" in out
    assert f"sha256: {sha}" in out
    assert main(["fmus", "build", "UAV", "--fmi-version", "3"]) == 0
    assert "UAV_fmi3.fmu: up to date" in capsys.readouterr().out

"""`fleetcert fmus list` on untrusted files, and where models/ and fmus/ are looked up."""

from __future__ import annotations

import hashlib
import os
import shutil
import zipfile
from pathlib import Path

import pytest
from broken_fmus import BILLION_LAUGHS, model_description, write_fmu, xxe_doctype

from analysis import resources
from analysis.cli import main
from analysis.errors import FMUError
from analysis.fmu import build
from analysis.fmu.inventory import UnreadableFMU, describe, list_fmus

BOMB_SIZE = 8 << 20  # zeros deflate ~1000:1, far beyond the ratio limit of 100


def _good(folder: Path, name: str = "good.fmu") -> Path:
    return write_fmu(folder / name, None, "uav_good", model_description("uav_good"))


def _traversal(folder: Path) -> Path:
    xml = model_description("uav_good")
    return write_fmu(folder / "traversal.fmu", None, "uav_good", xml, {"../../escape.txt": "x"})


def _bomb(folder: Path) -> Path:
    xml = model_description("uav_good")
    extra = {"resources/zeros.bin": b"\0" * BOMB_SIZE}
    return write_fmu(folder / "bomb.fmu", None, "uav_good", xml, extra)


def test_describe_reads_a_safe_fmu_and_hashes_its_bytes(tmp_path):
    path = _good(tmp_path)
    info = describe(path)
    assert info.fit and info.model_name == "uav_kinematic" and info.fmi_version == "2.0"
    assert info.interfaces == ("CoSimulation",)
    assert info.inputs == ("q_cmd", "r_cmd", "v_cmd") and info.parameters == ("tau",)
    assert len(info.outputs) == 13 and info.n_variables == 17
    assert info.sha256 == hashlib.sha256(path.read_bytes()).hexdigest()


def test_describe_refuses_path_traversal_entry_naming_file_and_entry(tmp_path):
    path = _traversal(tmp_path)
    with pytest.raises(FMUError, match=r"traversal\.fmu: unsafe FMU archive") as err:
        describe(path)
    assert "'../../escape.txt'" in str(err.value) and "'..' component" in str(err.value)


def test_describe_refuses_zip_bomb_by_compression_ratio(tmp_path):
    path = _bomb(tmp_path)
    assert path.stat().st_size < BOMB_SIZE // 100  # the archive really is a bomb
    with pytest.raises(FMUError, match=r"bomb\.fmu: unsafe FMU archive") as err:
        describe(path)
    assert f"to {BOMB_SIZE}" in str(err.value) and "limit 100" in str(err.value)


@pytest.mark.parametrize(
    ("doctype", "why"),
    [(BILLION_LAUGHS, "declares entities"), (None, "declares entities")],
    ids=["billion-laughs", "external-entity"],
)
def test_describe_refuses_entity_declarations(tmp_path, doctype, why):
    if doctype is None:
        secret = tmp_path / "secret.txt"
        secret.write_text("do not read")
        doctype = xxe_doctype(secret)
    xml = model_description("uav_good", doctype=doctype)
    path = write_fmu(tmp_path / "entities.fmu", None, "uav_good", xml)
    with pytest.raises(FMUError, match=why) as err:
        describe(path)
    assert "entities.fmu" in str(err.value) and "do not read" not in str(err.value)


def test_describe_reports_fmpy_validation_problems_as_unfit(tmp_path):
    # two variables named "x": fmpy's validation fails, the XML stays readable
    xml = model_description("uav_good", names={"y": "x"})
    info = describe(write_fmu(tmp_path / "badname.fmu", None, "uav_good", xml))
    assert not info.fit and any('"x"' in p and "not unique" in p for p in info.problems)


def test_list_goes_on_past_malicious_fmus_and_marks_them(tmp_path):
    good, traversal, bomb = _good(tmp_path, "a_good.fmu"), _traversal(tmp_path), _bomb(tmp_path)
    (tmp_path / "notzip.fmu").write_bytes(b"not a zip archive")
    entries = {e.path.name: e for e in list_fmus(tmp_path)}
    assert sorted(entries) == ["a_good.fmu", "bomb.fmu", "notzip.fmu", "traversal.fmu"]
    assert entries["a_good.fmu"].fit and entries["a_good.fmu"].path == good
    for name, path in (("traversal.fmu", traversal), ("bomb.fmu", bomb)):
        assert isinstance(entries[name], UnreadableFMU) and entries[name].path == path
    assert "not a zip archive" in entries["notzip.fmu"].error


def test_cli_fmus_list_prints_every_fmu_and_fails_when_one_is_unfit(tmp_path, capsys):
    good = _good(tmp_path, "a_good.fmu")
    _traversal(tmp_path)
    _bomb(tmp_path)
    assert main(["fmus", "list", "--dir", str(tmp_path)]) == 1
    out = capsys.readouterr().out
    assert hashlib.sha256(good.read_bytes()).hexdigest() in out
    assert "traversal.fmu  UNFIT" in out and "'../../escape.txt'" in out
    assert "bomb.fmu  UNFIT" in out and "ratio" in out
    assert "2 of 3 FMU(s) unfit: bomb.fmu, traversal.fmu" in out
    assert not (tmp_path.parent.parent / "escape.txt").exists()


def test_cli_fmus_list_exit_zero_when_all_fit(tmp_path, capsys):
    _good(tmp_path)
    assert main(["fmus", "list", "--dir", str(tmp_path)]) == 0
    assert "good.fmu  (uav_kinematic, FMI 2.0, CoSimulation)" in capsys.readouterr().out


def test_stored_hash_of_unsafe_archive_is_none_so_it_is_rebuilt(tmp_path):
    digest = "ab" * 32
    safe = write_fmu(tmp_path / "safe.fmu", None, "m", "<x/>", {build.HASH_MEMBER: digest})
    unsafe = write_fmu(
        tmp_path / "unsafe.fmu", None, "m", "<x/>", {build.HASH_MEMBER: digest, "../e": "x"}
    )
    assert build.stored_hash(safe) == digest
    assert build.stored_hash(unsafe) is None


# --- where models/ and fmus/ are ------------------------------------------------------------


def _project(root: Path) -> Path:
    marker = root / "models" / build.MODELS_MARKER
    marker.parent.mkdir(parents=True)
    marker.write_text("/* contract */\n")
    return root


def _package_without_models(monkeypatch, root: Path) -> None:
    """Pretend the package is installed under `root` with no models/ shipped and no checkout."""
    monkeypatch.setattr(resources, "CHECKOUT_ROOT", root)
    monkeypatch.setattr(resources, "DATA_DIR", root / "analysis" / "_data")


def test_models_dir_found_in_current_directory_and_its_parents(tmp_path, monkeypatch):
    _package_without_models(monkeypatch, tmp_path / "site-packages")
    project = _project(tmp_path / "project")
    deep = project / "reports" / "run1"
    deep.mkdir(parents=True)
    for cwd in (project, deep):
        assert build.find_models_dir(cwd, environ={}) == (project / "models").resolve()
    monkeypatch.chdir(deep)
    assert build.find_models_dir(environ={}) == (project / "models").resolve()


def test_models_dir_from_environment_wins_and_is_checked(tmp_path):
    here, other = _project(tmp_path / "here"), _project(tmp_path / "other")
    env = {build.MODELS_ENV: str(other / "models")}
    assert build.find_models_dir(here, environ=env) == (other / "models").resolve()
    with pytest.raises(FMUError, match=r"FLEETCERT_MODELS = .*: not a models directory"):
        build.find_models_dir(here, environ={build.MODELS_ENV: str(tmp_path)})


def test_models_dir_falls_back_to_source_checkout_then_fails_clearly(tmp_path, monkeypatch):
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    checkout = _project(tmp_path / "checkout")
    _package_without_models(monkeypatch, checkout)
    assert build.find_models_dir(elsewhere, environ={}) == checkout / "models"
    _package_without_models(monkeypatch, tmp_path / "site-packages")
    with pytest.raises(FMUError, match="set FLEETCERT_MODELS or pass --models"):
        build.find_models_dir(elsewhere, environ={})


def test_models_shipped_in_the_installed_package_are_found_and_fmus_go_to_user_cache(
    tmp_path, monkeypatch
):
    site = tmp_path / "site-packages"
    _package_without_models(monkeypatch, site)
    shipped = _project(site / "analysis" / "_data") / "models"  # what setup.py copies
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    assert build.find_models_dir(elsewhere, environ={}) == shipped
    # a checkout's models/ would win, but nothing is ever written into site-packages
    cache = {"XDG_CACHE_HOME": str(tmp_path / "cache")}
    assert build.default_fmu_dir(shipped, environ=cache) == (
        tmp_path / "cache" / "fleetcert" / "fmus"
    )


def test_fmu_dir_is_project_fmus_else_user_cache(tmp_path):
    project = _project(tmp_path / "project")
    models = project / "models"
    assert build.default_fmu_dir(models, environ={}) == project / "fmus"
    env = {build.FMUS_ENV: str(tmp_path / "mine")}
    assert build.default_fmu_dir(models, environ=env) == tmp_path / "mine"
    # a project whose fmus/ cannot be created (a file blocks the path) -> the user cache
    blocked = tmp_path / "blocked"
    blocked.write_text("a file, not a directory")
    cache = {"XDG_CACHE_HOME": str(tmp_path / "cache")}
    assert build.default_fmu_dir(blocked / "models", environ=cache) == (
        tmp_path / "cache" / "fleetcert" / "fmus"
    )
    assert build.user_cache_fmu_dir({}) == Path.home() / ".cache" / "fleetcert" / "fmus"


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write into a read-only directory")
def test_fmu_dir_of_read_only_project_is_user_cache(tmp_path):
    project = _project(tmp_path / "project")
    project.chmod(0o555)
    try:
        env = {"XDG_CACHE_HOME": str(tmp_path / "cache")}
        assert build.default_fmu_dir(project / "models", environ=env) == (
            tmp_path / "cache" / "fleetcert" / "fmus"
        )
    finally:
        project.chmod(0o755)


def test_cli_build_uses_models_option_and_default_out_beside_it(tmp_path, monkeypatch, capsys):
    models = tmp_path / "proj" / "models"
    models.parent.mkdir()
    shutil.copytree(build.find_models_dir(), models)
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv(build.FMUS_ENV, raising=False)
    args = ["fmus", "build", "UAVKinematics", "--fmi-version", "2", "--models", str(models)]
    assert main(args) == 0
    target = tmp_path / "proj" / "fmus" / "UAVKinematics_fmi2.fmu"
    assert f"{target}: built" in capsys.readouterr().out
    with zipfile.ZipFile(target) as zf:
        assert zf.read("sources/model.c") == (models / "UAVKinematics" / "model.c").read_bytes()

"""The library API (issue 13): the promised names, `__all__` in every package, the entry point
and its worked example (a doctest), and the bundled examples."""

from __future__ import annotations

import doctest
import importlib
import pkgutil

import pytest

import analysis
import analysis.certify
from analysis import resources
from analysis.certify import coordination, path_following, quantization
from analysis.cli import main
from analysis.errors import FleetcertError


def test_certify_exports_the_promised_kernels_themselves():
    assert analysis.certify.path_following_rate is path_following.path_following_rate
    assert analysis.certify.coordination_rate is coordination.coordination_rate
    assert analysis.certify.quantizer_bounds is quantization.quantizer_bounds
    assert analysis.certify.zero_speed_equilibria is quantization.zero_speed_equilibria
    from analysis.certify import (  # noqa: F401  (the import form users write)
        coordination_rate,
        path_following_rate,
        quantizer_bounds,
        zero_speed_equilibria,
    )


def _packages() -> list[str]:
    names = ["analysis"]
    for info in pkgutil.walk_packages(analysis.__path__, "analysis."):
        if info.ispkg:
            names.append(info.name)
    return names


@pytest.mark.parametrize("name", _packages())
def test_every_package_declares_all_and_every_name_resolves(name):
    package = importlib.import_module(name)
    assert isinstance(getattr(package, "__all__", None), list), f"{name} has no __all__"
    for item in package.__all__:
        if not hasattr(package, item):  # a submodule listed by name
            importlib.import_module(f"{name}.{item}")
        assert hasattr(package, item), f"{name}.__all__ names {item!r}, which does not exist"


def test_entry_point_names():
    from analysis.engines.simulate import simulate
    from analysis.missions import load_mission

    assert analysis.simulate is simulate
    assert analysis.load_mission is load_mission
    for name in ("load_mission", "certify_mission", "plan", "simulate"):
        assert name in analysis.__all__ and callable(getattr(analysis, name))
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        _ = analysis.nope


@pytest.mark.parametrize("module", [analysis, analysis.certify], ids=lambda m: m.__name__)
def test_worked_examples_run_as_doctests(module):
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS, raise_on_error=False)
    assert result.attempted > 0
    assert result.failed == 0


def test_examples_are_listed_and_copied(tmp_path, capsys):
    assert (resources.examples_dir() / "simultaneous_arrival.toml").is_file()
    assert main(["examples"]) == 0
    assert "simultaneous_arrival.toml" in capsys.readouterr().out
    assert main(["examples", "--copy", str(tmp_path / "ex")]) == 0
    copied = {p.name for p in (tmp_path / "ex").iterdir()}
    assert {"simultaneous_arrival.toml", "road_search.toml", "road_search_road.csv"} <= copied
    with pytest.raises(FleetcertError, match="would overwrite .*--force"):
        resources.copy_examples(tmp_path / "ex")
    assert main(["examples", "--copy", str(tmp_path / "ex"), "--force"]) == 0


def test_copied_example_loads_with_its_data_file(tmp_path):
    resources.copy_examples(tmp_path)
    mission = analysis.load_mission(tmp_path / "road_search.toml")  # reads road_search_road.csv
    assert len(mission.vehicles) >= 1


def test_no_examples_is_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.setattr(resources, "DATA_DIR", tmp_path / "data")
    monkeypatch.setattr(resources, "CHECKOUT_ROOT", tmp_path / "checkout")
    assert resources.shipped_models_dir() is None
    with pytest.raises(FleetcertError, match="no examples: .*reinstall fleetcert"):
        resources.examples_dir()


def test_reference_results_doc_examples_run():
    """The numbers of docs/reference-results.md, recomputed by its own examples."""
    doc = resources.CHECKOUT_ROOT / "docs" / "reference-results.md"
    result = doctest.testfile(str(doc), module_relative=False)
    assert result.attempted > 0
    assert result.failed == 0


def test_no_file_cites_a_document_outside_the_repository():
    root = resources.CHECKOUT_ROOT
    cited = []
    for folder in ("analysis", "tests", "examples", "models", "docs", "benchmarks"):
        for path in (root / folder).rglob("*"):
            if path.suffix in {".py", ".toml", ".md", ".c", ".h"} and path.name != "test_api.py":
                if "DESIGN.md" in path.read_text(encoding="utf-8", errors="replace"):
                    cited.append(str(path.relative_to(root)))
    if (root / "README.md").read_text(encoding="utf-8").count("DESIGN.md"):
        cited.append("README.md")
    assert not cited, f"cite docs/ instead of DESIGN.md (not in the repository): {cited}"


def _analysis_imports(path) -> list[tuple[str, list[str]]]:
    """(module, names) of every `from analysis... import ...` in the file at `path`."""
    import ast

    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("analysis"):
            out.append((node.module, [a.name for a in node.names]))
    return out


def test_missions_modules_have_no_cycle_and_no_private_cross_imports():
    folder = resources.CHECKOUT_ROOT / "analysis" / "missions"
    building = [m for m, _ in _analysis_imports(folder / "building.py")]
    assert "analysis.missions.reading" not in building  # reading imports building, not back
    for path in folder.glob("*.py"):
        for module, names in _analysis_imports(path):
            private = [n for n in names if n.startswith("_") and not n.startswith("__")]
            assert not private, f"{path.name} imports private {private} from {module}"


def test_mission_error_from_problems():
    from analysis.errors import MissionError

    one = MissionError.from_problems(["f.toml: gains.k_P: expected a number"])
    assert str(one) == "f.toml: gains.k_P: expected a number"
    assert one.problems == ["f.toml: gains.k_P: expected a number"]
    many = MissionError.from_problems(["a", "b"])
    assert str(many) == "2 problems:\na\nb" and many.problems == ["a", "b"]
    assert MissionError("plain").problems == ["plain"]
    with pytest.raises(ValueError, match="at least one problem"):
        MissionError.from_problems([])

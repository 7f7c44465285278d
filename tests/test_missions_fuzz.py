"""Fuzzing the mission loader: every input either loads or fails with a MissionError naming the
file; never another exception, never a hang (bounded example counts and per-example deadlines)."""

from __future__ import annotations

import copy
import datetime as dt
import tomllib
from pathlib import Path
from typing import Any

import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from analysis.errors import MissionError
from analysis.missions import Mission, load_mission

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
NAMES = ("single_uav", "simultaneous_arrival", "sequential_landing", "road_search")
VALID = {n: tomllib.loads((EXAMPLES / f"{n}.toml").read_text()) for n in NAMES}

FUZZ = settings(
    max_examples=40,
    deadline=3000,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
    derandomize=True,
)


def _leaves(node: Any, prefix: tuple = ()) -> list[tuple]:
    """Key paths (tuples of keys and indices) of every value and sub-table of a document."""
    out = [prefix] if prefix else []
    if isinstance(node, dict):
        for k, v in node.items():
            out += _leaves(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out += _leaves(v, prefix + (i,))
    return out


LEAVES = [(n, p) for n in NAMES for p in _leaves(VALID[n])]


def _set(doc: dict, path: tuple, value: Any) -> None:
    node: Any = doc
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value


def _load(path: Path) -> Mission | None:
    """Load ``path``; the only exception allowed is a MissionError that names the file."""
    try:
        return load_mission(path)
    except MissionError as exc:
        assert str(path) in str(exc), str(exc)
        assert "Traceback" not in str(exc)
        return None


def _write(directory: Path, doc: dict) -> Path:
    f = directory / "fuzz.toml"
    f.write_text(tomli_w.dumps(doc))
    return f


toml_scalars = st.one_of(
    st.integers(min_value=-(2**63), max_value=2**63 - 1),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, -1, 1e308, -1e308, 5e-324, 2**63 - 1, 1e12, 1e13, -0.0]),
    st.booleans(),
    st.text(max_size=12),
    st.sampled_from(
        [
            "90 deg",
            "3 m",
            "62 kn",
            "1e999 m",
            "nan m",
            "-0 s",
            "1 m/s/s",
            "2 deg/s",
            "0.3 rad/s",
            "uav1",
            "builtin",
            "waypoints",
            "arc",
            "x.fmu",
            "road_search_road.csv",
            "../../etc/passwd",
            "\x00",
        ]
    ),  # fmt: skip
    st.dates(min_value=dt.date(1, 1, 1)),
    st.times(),
)
toml_values = st.recursive(
    toml_scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=6), inner, max_size=3)
    ),
    max_leaves=12,
)


@pytest.fixture(scope="module")
def workdir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("fuzz")
    (d / "road_search_road.csv").write_text((EXAMPLES / "road_search_road.csv").read_text())
    return d


@pytest.mark.timeout(120)
@FUZZ
@given(where=st.sampled_from(LEAVES), value=toml_values)
def test_any_value_at_any_key_of_an_example_loads_or_is_a_mission_error(
    workdir: Path, where: tuple, value: Any
) -> None:
    name, path = where
    doc = copy.deepcopy(VALID[name])
    _set(doc, path, value)
    _load(_write(workdir, doc))


@pytest.mark.timeout(120)
@FUZZ
@given(where=st.sampled_from(LEAVES), key=st.text(min_size=1, max_size=10), value=toml_scalars)
def test_unknown_key_in_any_table_is_reported(
    workdir: Path, where: tuple, key: str, value: Any
) -> None:
    name, path = where
    doc = copy.deepcopy(VALID[name])
    node: Any = doc
    for k in path:
        node = node[k]
    if not isinstance(node, dict) or key in node or key == "kind":
        return
    node[key] = value
    f = _write(workdir, doc)
    with pytest.raises(MissionError, match="unknown (key|table)") as info:
        load_mission(f)
    assert str(f) in str(info.value)


@pytest.mark.timeout(120)
@FUZZ
@given(data=st.binary(max_size=400))
def test_random_bytes_fail_with_a_mission_error(workdir: Path, data: bytes) -> None:
    f = workdir / "bytes.toml"
    f.write_bytes(data)
    assert _load(f) is None


@pytest.mark.timeout(120)
@FUZZ
@given(
    doc=st.dictionaries(
        st.sampled_from(
            ["mission", "vehicles", "gains", "network", "limits", "design", "approach", "x"]
        ),
        toml_values,
        max_size=5,
    )
)
def test_random_documents_with_the_top_level_tables_fail_cleanly(workdir: Path, doc: dict) -> None:
    _load(_write(workdir, doc))


@pytest.mark.timeout(120)
@FUZZ
@given(text=st.text(alphabet=st.sampled_from(list("[]{}=.\"',\n #abk0123456789-+e_")),
                    max_size=200))  # fmt: skip
def test_random_toml_like_text_fails_cleanly(workdir: Path, text: str) -> None:
    f = workdir / "text.toml"
    f.write_text(text)
    _load(f)


@pytest.mark.timeout(60)
@pytest.mark.parametrize("depth", [10, 200, 2000, 20000])
def test_deeply_nested_arrays_and_tables_fail_cleanly(workdir: Path, depth: int) -> None:
    f = workdir / "deep.toml"
    f.write_text(f"[mission]\nname = {'[' * depth}{']' * depth}\n")
    assert _load(f) is None
    f.write_text("[" + ".".join(["a"] * depth) + "]\nx = 1\n")
    assert _load(f) is None
    f.write_text("[gains]\nk_ell = " + "{a = " * depth + "1" + "}" * depth + "\n")
    assert _load(f) is None


def _is_number(doc: dict, path: tuple) -> bool:
    node: Any = doc
    for k in path:
        node = node[k]
    return isinstance(node, int | float) and not isinstance(node, bool)


NUMERIC = [(n, p) for n, p in LEAVES if _is_number(VALID[n], p)]


@pytest.mark.timeout(120)
@settings(FUZZ, max_examples=60)
@given(
    where=st.sampled_from(NUMERIC),
    value=st.sampled_from([1e308, -1e308, 1e-308, -1e-308, 2**63 - 1, -(2**63), 0, 1e12, 1e13]),
)
def test_extreme_numbers_at_numeric_keys_fail_cleanly(
    workdir: Path, where: tuple, value: float
) -> None:
    name, path = where
    doc = copy.deepcopy(VALID[name])
    _set(doc, path, value)
    _load(_write(workdir, doc))


def test_huge_helix_is_refused_before_it_is_built(workdir: Path) -> None:
    doc = copy.deepcopy(VALID["single_uav"])
    doc["vehicles"][0]["path"]["segments"] = [
        {"kind": "helix", "radius": 100.0, "turns": 1e9, "climb": 10.0}
    ]
    f = _write(workdir, doc)
    with pytest.raises(MissionError, match=r"segments\[1\]\.turns"):
        load_mission(f)

"""Fuzzing the mission loader and the paths feasibility: every mutation of a bundled example is
read, validated, built and checked as `fleetcert paths` does (``load_mission`` then
``mission_feasibility``), and classified:

- loads: the paths checks pass, or fail with their FAIL rows (a report, not an error);
- clear error: a FleetcertError that names the mission file;
- unclear error: a FleetcertError that does not name it;
- traceback: any other exception;
- wrongly accepted: a mutation known to be invalid that loads and passes every paths check.

The last three must never happen. The counts over the module are printed when it ends (with or
without ``-s``): tried / loads / clear error / traceback / wrongly accepted.
Bounded example counts, ``derandomize=True``; the paths computation of a mission is done once
for each distinct geometry and schedule (the mutations of a name or a gain share it).
"""

from __future__ import annotations

import contextlib
import copy
import datetime as dt
import math
import tomllib
import traceback
from collections import Counter
from collections.abc import Iterator
from functools import cache
from pathlib import Path
from typing import Any

import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from analysis.errors import FleetcertError, MissionError
from analysis.mission_feasibility import mission_feasibility
from analysis.missions import Mission, load_mission, parse_mission
from analysis.missions.building import build_mission
from analysis.missions.reading import read_toml
from analysis.missions.schema import MAX_DURATION

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
NAMES = (
    "single_uav",
    "certified_single_uav",
    "simultaneous_arrival",
    "sequential_landing",
    "road_search",
    "zero_speed_equilibrium",
    "vendor_autopilot",
)
AEROSONDE = ROOT / "fmus" / "Aerosonde_fmi2.fmu"


def _example(name: str) -> dict:
    doc = tomllib.loads((EXAMPLES / f"{name}.toml").read_text())
    for v in doc["vehicles"]:  # the vendor mission names its FMU relative to examples/
        if v.get("model", "builtin") != "builtin":
            v["model"] = str(AEROSONDE)
    return doc


VALID = {n: _example(n) for n in NAMES}
SIMULTANEOUS = tuple(n for n in NAMES if VALID[n]["mission"].get("kind") != "sequential")

FUZZ = settings(
    max_examples=100,
    deadline=None,  # a first paths computation takes about a second; hangs meet the timeout
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
    derandomize=True,
    database=None,
)

LOADS, PATHS_FAIL, CLEAR = "loads", "loads, paths FAIL", "clear error"
UNCLEAR, TRACEBACK, WRONGLY_ACCEPTED = "unclear error", "traceback", "wrongly accepted"
OUTCOMES: Counter[str] = Counter()
CONTRIBUTORS: set[str] = set()
_PATHS: dict[str, tuple[str, str]] = {}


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


def _get(doc: dict, path: tuple) -> Any:
    node: Any = doc
    for k in path:
        node = node[k]
    return node


def _set(doc: dict, path: tuple, value: Any) -> None:
    _get(doc, path[:-1])[path[-1]] = value


def _is_number(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool)


NUMERIC = [(n, p) for n, p in LEAVES if _is_number(_get(VALID[n], p))]
SCALARS = [(n, p) for n, p in LEAVES if not isinstance(_get(VALID[n], p), dict | list)]
LISTED = [(n, p) for n, p in LEAVES if isinstance(p[-1], int)]


def _paths_key(m: Mission) -> str:
    """Everything ``build_mission`` and ``mission_feasibility`` read of a parsed mission."""
    vehicles = [(v.name, v.index, v.virtual, v.limits, v.path, v.speed, v.arrival_time)
                for v in m.vehicles]  # fmt: skip
    i = m.info
    schedule = (i.kind, i.t_d_final, i.arrival_times, i.deconfliction)
    return repr((schedule, vehicles, m.approach, None if m.design is None else m.design.E))


def _error_outcome(path: Path, exc: BaseException) -> tuple[str, str]:
    if not isinstance(exc, FleetcertError):
        return TRACEBACK, "".join(traceback.format_exception(exc))
    text = str(exc)
    return (CLEAR if str(path) in text and "Traceback" not in text else UNCLEAR), text


def _paths_outcome(path: Path) -> tuple[str, str]:
    """``load_mission(path)`` and its paths feasibility, as `fleetcert paths` runs them; the
    build and the feasibility are computed once per distinct ``_paths_key``."""
    try:
        mission = parse_mission(read_toml(path), path)
    except Exception as exc:  # noqa: BLE001 - the fuzzer counts every exception
        return _error_outcome(path, exc)
    key = _paths_key(mission)
    if key not in _PATHS:
        try:
            ok = mission_feasibility(build_mission(mission)).ok
            _PATHS[key] = (LOADS if ok else PATHS_FAIL, "")
        except Exception as exc:  # noqa: BLE001
            _PATHS[key] = _error_outcome(path, exc)
    return _PATHS[key]


def _try(request: pytest.FixtureRequest, path: Path, *, invalid: bool = False) -> str:
    """Classify the outcome of ``path`` (``invalid``: known to be wrong), count it, and fail on
    a traceback, an error not naming the file or a wrong accept."""
    outcome, detail = _paths_outcome(path)
    if invalid and outcome == LOADS:
        outcome = WRONGLY_ACCEPTED
    OUTCOMES["tried"] += 1
    OUTCOMES[outcome] += 1
    CONTRIBUTORS.add(request.node.name)
    assert outcome not in (UNCLEAR, TRACEBACK, WRONGLY_ACCEPTED), (
        f"{outcome}:\n{path.read_bytes()[:3000]!r}\n{detail}"
    )
    return outcome


def _write(directory: Path, doc: dict) -> Path:
    f = directory / "fuzz.toml"
    f.write_text(tomli_w.dumps(doc))
    return f


def _counts() -> str:
    return (
        f"mission fuzzer: {OUTCOMES['tried']} tried: {OUTCOMES[LOADS]} load (paths pass), "
        f"{OUTCOMES[PATHS_FAIL]} load with paths FAIL rows, {OUTCOMES[CLEAR]} clear error, "
        f"{OUTCOMES[TRACEBACK]} traceback, {OUTCOMES[UNCLEAR]} unclear error, "
        f"{OUTCOMES[WRONGLY_ACCEPTED]} wrongly accepted"
    )


@pytest.fixture(scope="module")
def workdir(
    tmp_path_factory: pytest.TempPathFactory, request: pytest.FixtureRequest
) -> Iterator[Path]:
    d = tmp_path_factory.mktemp("fuzz")
    (d / "road_search_road.csv").write_text((EXAMPLES / "road_search_road.csv").read_text())
    yield d
    capture = request.config.pluginmanager.get_plugin("capturemanager")
    with capture.global_and_fixture_disabled() if capture else contextlib.nullcontext():
        print(f"\n{_counts()}")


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


# --- any value, unknown keys, random bytes and documents ------------------------------------


@pytest.mark.timeout(200)
@settings(FUZZ, max_examples=220)
@given(where=st.sampled_from(LEAVES), value=toml_values)
def test_any_value_at_any_key_of_an_example(request, workdir: Path, where: tuple, value: Any):
    name, path = where
    doc = copy.deepcopy(VALID[name])
    _set(doc, path, value)
    _try(request, _write(workdir, doc))


FREE_FORM = ("parameters",)
"""Tables whose keys are the FMU's own names (checked against the FMU when it is set up)."""


@pytest.mark.timeout(120)
@FUZZ
@given(where=st.sampled_from(LEAVES), key=st.text(min_size=1, max_size=10), value=toml_scalars)
def test_unknown_key_in_any_table_is_reported(
    request, workdir: Path, where: tuple, key: str, value: Any
) -> None:
    name, path = where
    doc = copy.deepcopy(VALID[name])
    node = _get(doc, path)
    if not isinstance(node, dict) or key in node or key == "kind" or path[-1] in FREE_FORM:
        return
    node[key] = value
    f = _write(workdir, doc)
    assert _try(request, f, invalid=True) == CLEAR
    with pytest.raises(MissionError, match="unknown (key|table)"):
        load_mission(f)


@pytest.mark.timeout(120)
@settings(FUZZ, max_examples=150)
@given(data=st.binary(max_size=400))
def test_random_bytes_fail_with_a_mission_error(request, workdir: Path, data: bytes) -> None:
    f = workdir / "bytes.toml"
    f.write_bytes(data)
    assert _try(request, f, invalid=True) == CLEAR


@pytest.mark.timeout(120)
@settings(FUZZ, max_examples=60)
@given(
    doc=st.dictionaries(
        st.sampled_from(
            ["mission", "vehicles", "gains", "network", "limits", "design", "approach", "x"]
        ),
        toml_values,
        max_size=5,
    )
)
def test_random_documents_with_the_top_level_tables(request, workdir: Path, doc: dict) -> None:
    _try(request, _write(workdir, doc), invalid=True)


@pytest.mark.timeout(120)
@settings(FUZZ, max_examples=100)
@given(text=st.text(alphabet=st.sampled_from(list("[]{}=.\"',\n #abk0123456789-+e_")),
                    max_size=200))  # fmt: skip
def test_random_toml_like_text(request, workdir: Path, text: str) -> None:
    f = workdir / "text.toml"
    f.write_text(text)
    _try(request, f, invalid=True)


@pytest.mark.timeout(60)
@pytest.mark.parametrize("depth", [10, 200, 2000, 20000])
def test_deeply_nested_arrays_and_tables_fail_cleanly(request, workdir: Path, depth: int) -> None:
    f = workdir / "deep.toml"
    for text in (
        f"[mission]\nname = {'[' * depth}{']' * depth}\n",
        "[" + ".".join(["a"] * depth) + "]\nx = 1\n",
        "[gains]\nk_ell = " + "{a = " * depth + "1" + "}" * depth + "\n",
    ):
        f.write_text(text)
        assert _try(request, f, invalid=True) == CLEAR


# --- wrong types, out-of-range numbers ---------------------------------------------------------

WRONG_TYPES = [True, False, [1.0, 2.0], {"a": 1.0}, dt.date(2020, 1, 2), dt.time(1, 2), "abc",
               "", [], {}, 1.5, 7]  # fmt: skip


def _wrong_type_is_invalid(old: Any, new: Any) -> bool:
    """A replacement every key refuses: a number or a flag given another type (only quantity
    strings stand for numbers, and "abc" is none), a string given a flag, date or time."""
    if isinstance(old, bool):
        return not isinstance(new, bool)
    if _is_number(old):
        return not _is_number(new) and new != ""
    return isinstance(old, str) and isinstance(new, bool | dt.date | dt.time)


@pytest.mark.timeout(120)
@settings(FUZZ, max_examples=150)
@given(where=st.sampled_from(SCALARS), value=st.sampled_from(WRONG_TYPES))
def test_a_value_of_the_wrong_type(request, workdir: Path, where: tuple, value: Any) -> None:
    name, path = where
    doc = copy.deepcopy(VALID[name])
    old = _get(doc, path)
    if type(old) is type(value):
        return
    _set(doc, path, value)
    _try(request, _write(workdir, doc), invalid=_wrong_type_is_invalid(old, value))


@pytest.mark.timeout(200)
@settings(FUZZ, max_examples=150)
@given(
    where=st.sampled_from(NUMERIC),
    value=st.sampled_from([1e308, -1e308, 1e-308, -1e-308, 2**63 - 1, -(2**63), 0, -1, 1e12,
                           math.nan, math.inf, -math.inf]),
)  # fmt: skip
def test_extreme_numbers_at_numeric_keys(request, workdir: Path, where: tuple, value: float):
    name, path = where
    doc = copy.deepcopy(VALID[name])
    _set(doc, path, value)
    _try(request, _write(workdir, doc), invalid=not math.isfinite(value))


def test_huge_helix_is_refused_before_it_is_built(workdir: Path) -> None:
    doc = copy.deepcopy(VALID["single_uav"])
    doc["vehicles"][0]["path"]["segments"] = [
        {"kind": "helix", "radius": 100.0, "turns": 1e9, "climb": 10.0}
    ]
    f = _write(workdir, doc)
    with pytest.raises(MissionError, match=r"segments\[1\]\.turns"):
        load_mission(f)


# --- removed and duplicated tables ------------------------------------------------------------

REQUIRED_PATHS = {("mission",), ("vehicles",), ("mission", "name"), ("mission", "t_d_final")}


def _removal_is_invalid(path: tuple) -> bool:
    """Removing a required table or key: the mission and vehicles tables, the mission's name and
    t_d_final, a vehicle's name, path or speed, the kind of a path, speed or segment, a
    coordinate of a 3-vector."""
    if path in REQUIRED_PATHS:
        return True
    if len(path) == 3 and path[0] == "vehicles" and path[2] in ("name", "path", "speed"):
        return True
    if path[-1] == "kind":
        return path[-2] in ("path", "speed") or (len(path) > 3 and path[-3] == "segments")
    return isinstance(path[-1], int) and path[-2] in ("position", "start")


@pytest.mark.timeout(200)
@settings(FUZZ, max_examples=100)
@given(where=st.sampled_from(LEAVES))
def test_a_removed_key_or_table(request, workdir: Path, where: tuple) -> None:
    name, path = where
    doc = copy.deepcopy(VALID[name])
    del _get(doc, path[:-1])[path[-1]]
    _try(request, _write(workdir, doc), invalid=_removal_is_invalid(path))


@pytest.mark.timeout(200)
@settings(FUZZ, max_examples=80)
@given(where=st.sampled_from(LISTED))
def test_a_duplicated_array_entry(request, workdir: Path, where: tuple) -> None:
    """A vehicle twice (its name twice), a fourth coordinate; a segment or waypoint twice."""
    name, path = where
    doc = copy.deepcopy(VALID[name])
    items = _get(doc, path[:-1])
    items.insert(path[-1], copy.deepcopy(items[path[-1]]))
    invalid = path == ("vehicles", path[-1]) or path[-2] in ("position", "start")
    _try(request, _write(workdir, doc), invalid=invalid)


# --- what the schema cannot express -----------------------------------------------------------


@cache
def _lengths(name: str) -> tuple[tuple[float, float, float], ...]:
    """(ell_f, vd_min, vd_max) of each vehicle of an example."""
    m = load_mission(EXAMPLES / f"{name}.toml")
    return tuple((p.length, v.limits.vd_min, v.limits.vd_max)
                 for v, p in zip(m.vehicles, m.paths, strict=True))  # fmt: skip


T_D_FINAL = [0.01, 1.0, 10.0, 85.0, 150.0, 1e3, 1e6]
SHORT = ("single_uav", "certified_single_uav", "zero_speed_equilibrium", "simultaneous_arrival")
"""The simultaneous examples whose paths checks take the least time."""


@pytest.mark.timeout(200)
@settings(FUZZ, max_examples=60)
@given(name=st.sampled_from(SHORT), t=st.sampled_from(T_D_FINAL))
def test_a_t_d_final_the_speed_limits_cannot_meet(request, workdir: Path, name: str, t: float):
    """Some vehicle's ell_f / t_d_final outside [vd_min, vd_max]: an error or a FAIL row."""
    doc = copy.deepcopy(VALID[name])
    doc["mission"]["t_d_final"] = t
    invalid = any(not lo <= ell / t <= hi for ell, lo, hi in _lengths(name))
    _try(request, _write(workdir, doc), invalid=invalid)


@pytest.mark.timeout(200)
@settings(FUZZ, max_examples=30)
@given(t=st.sampled_from(T_D_FINAL))
def test_a_profile_covering_the_path_in_t_d_final_at_any_speed(request, workdir, t: float):
    """The profile covers ell_f by t_d_final, so only the speed limits can refuse it."""
    doc = copy.deepcopy(VALID["certified_single_uav"])
    ((ell, lo, hi),) = _lengths("certified_single_uav")
    doc["mission"]["t_d_final"] = t
    doc["vehicles"][0]["speed"] = {
        "kind": "piecewise_linear", "times": [0.0, t], "speeds": [ell / t, ell / t]
    }  # fmt: skip
    outcome = _try(request, _write(workdir, doc), invalid=not lo <= ell / t <= hi)
    assert outcome in ((LOADS, PATHS_FAIL) if t <= MAX_DURATION else (CLEAR,))


SEQUENTIAL_MUTATIONS = {
    "no schedule": lambda m: m.pop("arrival_times"),
    "both schedules": lambda m: m.update(arrival_interval=30.0),
    "t_d_final after the first arrival": lambda m: m.update(t_d_final=95.0),
    "t_d_final far too short": lambda m: m.update(t_d_final=1.0),
    "simultaneous with a schedule": lambda m: m.update(kind="simultaneous"),
    "an arrival per vehicle missing": lambda m: m.update(arrival_times=[65.0, 95.0]),
    "a zero interval": lambda m: (m.pop("arrival_times"), m.update(arrival_interval=0.0)),
}


@pytest.mark.timeout(120)
@settings(FUZZ, max_examples=40)
@given(case=st.sampled_from(sorted(SEQUENTIAL_MUTATIONS)))
def test_an_inconsistent_arrival_schedule(request, workdir: Path, case: str) -> None:
    doc = copy.deepcopy(VALID["sequential_landing"])
    SEQUENTIAL_MUTATIONS[case](doc["mission"])
    assert _try(request, _write(workdir, doc), invalid=True) == CLEAR


@pytest.mark.timeout(120)
@settings(FUZZ, max_examples=80)
@given(
    name=st.sampled_from(SIMULTANEOUS),
    case=st.sampled_from(["sequential without schedule", "schedule", "interval", "names",
                          "vd_max < vd_min", "v_max < v_min", "edge to nobody"]),
)  # fmt: skip
def test_a_semantic_mistake_in_a_simultaneous_example(request, workdir, name: str, case: str):
    doc = copy.deepcopy(VALID[name])
    m, vehicles, limits = doc["mission"], doc["vehicles"], doc.setdefault("limits", {})
    if case == "sequential without schedule":
        m["kind"] = "sequential"
    elif case == "schedule":
        m["arrival_times"] = [m["t_d_final"]] * len(vehicles)
    elif case == "interval":
        m["arrival_interval"] = 10.0
    elif case == "names":
        if len(vehicles) < 2:
            return
        vehicles[1]["name"] = vehicles[0]["name"]
    elif case == "vd_max < vd_min":
        limits.update(vd_min="30 m/s", vd_max="20 m/s")
    elif case == "v_max < v_min":
        limits.update(v_min="30 m/s", v_max="20 m/s")
    else:
        doc.setdefault("network", {})["topologies"] = [[[vehicles[0]["name"], "nobody"]]]
    assert _try(request, _write(workdir, doc), invalid=True) == CLEAR


FUZZ_TESTS = 14


def test_the_module_tried_at_least_1000_mutations() -> None:
    """The counts printed at the end are over the whole module: only meaningful when it ran."""
    if len({n.split("[")[0] for n in CONTRIBUTORS}) < FUZZ_TESTS:
        pytest.skip("the count is over the whole module; run every fuzz test of it")
    assert OUTCOMES["tried"] >= 1000, OUTCOMES
    assert OUTCOMES[TRACEBACK] == OUTCOMES[UNCLEAR] == OUTCOMES[WRONGLY_ACCEPTED] == 0

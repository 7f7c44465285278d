"""Mission files: units, schema defaults and validation (every mistake names file and key path)."""

from __future__ import annotations

import copy
import math
import tomllib
from pathlib import Path

import pytest
import tomli_w

from analysis.errors import MissionError
from analysis.missions import (
    DEFAULTS,
    REQUIRED,
    SCHEMA,
    load_mission,
    parse_mission,
    schema_markdown,
)
from analysis.units import UnitError, to_si

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
BASE = tomllib.loads((EXAMPLES / "simultaneous_arrival.toml").read_text())


def write(tmp_path: Path, data: dict, name: str = "m.toml") -> Path:
    f = tmp_path / name
    f.write_bytes(tomli_w.dumps(data).encode())
    return f


def problems(tmp_path: Path, mutate) -> list[str]:
    """Problems reported for the simultaneous-arrival example after ``mutate(data)``."""
    data = copy.deepcopy(BASE)
    mutate(data)
    f = write(tmp_path, data)
    with pytest.raises(MissionError) as info:
        load_mission(f, build=False)
    probs = info.value.problems  # type: ignore[attr-defined]
    assert all(p.startswith(f"{f}: ") for p in probs), probs
    return probs


def one(tmp_path: Path, mutate, where: str, *words: str) -> str:
    probs = problems(tmp_path, mutate)
    hits = [p for p in probs if f": {where}:" in p]
    assert hits, f"no problem at {where}: {probs}"
    for w in words:
        assert w in hits[0], hits[0]
    return hits[0]


# --- units ----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "dim", "si"),
    [
        ("90 deg", "angle", math.pi / 2),
        ("62 kn", "speed", 62 * 1852 / 3600),
        ("72 km/h", "speed", 20.0),
        ("1.5 km", "length", 1500.0),
        ("10 ft", "length", 3.048),
        ("2 min", "time", 120.0),
        ("9.81 m/s^2", "acceleration", 9.81),
        ("9.81 m/s2", "acceleration", 9.81),
        ("0.3 rad/s", "angular_rate", 0.3),
        ("0.3 1/s", "angular_rate", 0.3),  # radians are dimensionless
        ("18 deg/s", "angular_rate", math.radians(18)),
        ("2e-3 1/m", "inverse_length", 2e-3),
        ("0.01 1/s^2", "inverse_time2", 0.01),
        ("0.0094 rad/m", "curvature", 0.0094),
        ("0.0094 1/m", "curvature", 0.0094),
        ("-3 deg", "angle", -math.radians(3)),
        ("125m", "length", 125.0),
    ],
)
def test_quantity_strings_convert_to_si(text: str, dim: str, si: float) -> None:
    assert to_si(text, dim) == pytest.approx(si, rel=1e-12)


@pytest.mark.parametrize(
    ("text", "dim", "msg"),
    [
        ("3 m", "speed", "expected speed"),
        ("90 deg", "length", "expected length"),
        ("2 deg/s", "inverse_time", "expected inverse_time"),
        ("5 parsec", "length", "unknown unit"),
        ("fast", "speed", "not a number"),
        ("1 m/", "length", "ends with an operator"),
        ("1e400 m", "length", "not a finite"),
    ],
)
def test_quantity_strings_with_wrong_unit_are_rejected(text: str, dim: str, msg: str) -> None:
    with pytest.raises(UnitError, match=msg):
        to_si(text, dim)


# --- loading the examples -------------------------------------------------------------------


def test_simultaneous_example_values_are_converted_and_defaults_applied() -> None:
    m = load_mission(EXAMPLES / "simultaneous_arrival.toml", build=False)
    assert m.n == 3 and m.names == ("uav1", "uav2", "uav3") and m.leaders == (0,)
    v = m.vehicles[0]
    assert v.limits.v_min == 18.0 and v.limits.v_max == 32.0
    assert v.limits.vd_min == 18.0 and v.limits.vd_max == 32.0  # default: the operating range
    assert v.limits.gamma_max == pytest.approx(math.radians(15))
    assert v.path.segments[1].angle == pytest.approx(math.pi / 4)
    assert v.initial.heading == pytest.approx(math.radians(20))
    assert v.arrival_time == 85.0
    assert m.network is not None and m.network.topologies == (((0, 1),), ((1, 2),), ((0, 2),))
    assert m.network.schedule.kind == "periodic" and m.network.schedule.dwell == 0.5
    assert m.gains.rho_k == DEFAULTS["gains.rho_k"] == 2.0
    assert m.quantizer is None and m.autopilot.gamma_q is None  # not yet measured
    assert m.simulation is not None and m.simulation.engine == "batch"  # no vehicle names an FMU


def test_sequential_example_has_one_arrival_time_per_vehicle() -> None:
    m = load_mission(EXAMPLES / "sequential_landing.toml", build=False)
    assert [v.arrival_time for v in m.vehicles] == [65.0, 95.0, 125.0]
    assert m.approach is not None and m.approach.speed == 20.0


def test_arrival_interval_gives_the_schedule_of_sec_4_4_2(tmp_path: Path) -> None:
    data = tomllib.loads((EXAMPLES / "sequential_landing.toml").read_text())
    del data["mission"]["arrival_times"]
    data["mission"]["arrival_interval"] = "0.5 min"
    m = parse_mission(data, EXAMPLES / "x.toml")
    assert [v.arrival_time for v in m.vehicles] == [65.0, 95.0, 125.0]


# --- validation: each mistake is named with its key path --------------------------------------


def test_unknown_key_is_named(tmp_path: Path) -> None:
    one(tmp_path, lambda d: d["gains"].update(k_l=0.2), "gains.k_l", "unknown key", "k_ell")


def test_unknown_table_is_named(tmp_path: Path) -> None:
    one(tmp_path, lambda d: d.update(gain={"k_ell": 1}), "gain", "unknown table")


def test_missing_key_is_named(tmp_path: Path) -> None:
    one(tmp_path, lambda d: d["gains"].pop("d"), "gains.d", "missing required key")


def test_wrong_type_is_named(tmp_path: Path) -> None:
    one(
        tmp_path, lambda d: d["gains"].update(k_P=True), "gains.k_P", "boolean", "expected a number"
    )


def test_wrong_unit_is_named(tmp_path: Path) -> None:
    one(tmp_path, lambda d: d["limits"].update(v_max="3 m"), "limits.v_max", "expected speed")


def test_nan_is_rejected(tmp_path: Path) -> None:
    one(tmp_path, lambda d: d["gains"].update(k_I=float("nan")), "gains.k_I", "finite")


def test_c_at_or_above_one_over_sqrt2_is_rejected(tmp_path: Path) -> None:
    one(tmp_path, lambda d: d["design"].update(c=0.75), "design.c", "0.75", "< 0.707107")


def test_nonpositive_d_is_rejected(tmp_path: Path) -> None:
    one(tmp_path, lambda d: d["gains"].update(d=0.0), "gains.d", "> 0")


def test_v_min_not_below_v_max_is_rejected(tmp_path: Path) -> None:
    def mutate(d: dict) -> None:
        d["vehicles"][1]["v_min"] = 40.0
        d["vehicles"][1]["vd_min"] = 33.0

    msg = one(tmp_path, mutate, "vehicles[2].v_min", "less than v_max = 32")
    assert "vehicles[2]" in msg


def test_desired_speed_bounds_outside_operating_range_are_rejected(tmp_path: Path) -> None:
    one(tmp_path, lambda d: d["limits"].update(vd_max=35.0), "vehicles[1].vd_max",
        "within [v_min, v_max]")  # fmt: skip
    one(tmp_path, lambda d: d["limits"].update(vd_min=17.0), "vehicles[3].vd_min",
        "within [v_min, v_max]")  # fmt: skip


def test_missing_bound_says_where_it_can_be_given(tmp_path: Path) -> None:
    one(tmp_path, lambda d: d["limits"].pop("a_max"), "vehicles[2].a_max", "[limits]")


def test_no_leader_is_rejected(tmp_path: Path) -> None:
    one(tmp_path, lambda d: d["vehicles"][0].update(leader=False), "vehicles", "no leader")


def test_duplicate_names_are_rejected(tmp_path: Path) -> None:
    one(tmp_path, lambda d: d["vehicles"][2].update(name="uav1"), "vehicles[3].name",
        "vehicles[1]", "unique")  # fmt: skip


def test_edge_naming_unknown_vehicle_is_rejected(tmp_path: Path) -> None:
    def mutate(d: dict) -> None:
        d["network"]["topologies"][1] = [["uav2", "uav9"]]

    one(tmp_path, mutate, "network.topologies[2][1][2]", "'uav9' is not a vehicle")


def test_edge_index_out_of_range_is_rejected(tmp_path: Path) -> None:
    def mutate(d: dict) -> None:
        d["network"]["topologies"][0] = [[1, 4]]

    one(tmp_path, mutate, "network.topologies[1][1][2]", "out of range 1..3")


def test_self_loop_is_rejected(tmp_path: Path) -> None:
    def mutate(d: dict) -> None:
        d["network"]["topologies"][0] = [[2, "uav2"]]

    one(tmp_path, mutate, "network.topologies[1][1]", "self-loop")


def test_bad_point_is_named_by_index(tmp_path: Path) -> None:
    def mutate(d: dict) -> None:
        points = [[0, 0, 0], [1, 0, 0], [2, "x", 0], [3, 0]]
        d["vehicles"][1]["path"] = {"kind": "waypoints", "points": points}

    one(tmp_path, mutate, "vehicles[2].path.points[3][2]", "not a number")
    one(tmp_path, mutate, "vehicles[2].path.points[4]", "three numbers")


def test_unknown_path_kind_lists_the_kinds(tmp_path: Path) -> None:
    one(tmp_path, lambda d: d["vehicles"][0]["path"].update(kind="spline"),
        "vehicles[1].path.kind", "waypoints, bezier, segments, csv")  # fmt: skip


def test_segment_problem_is_named(tmp_path: Path) -> None:
    one(tmp_path, lambda d: d["vehicles"][2]["path"]["segments"][1].update(radius=-3),
        "vehicles[3].path.segments[2].radius", "> 0")  # fmt: skip


def test_arrival_schedule_only_for_sequential(tmp_path: Path) -> None:
    one(tmp_path, lambda d: d["mission"].update(arrival_times=[1, 2, 3]),
        "mission.arrival_times", "sequential")  # fmt: skip


SEQUENTIAL = tomllib.loads((EXAMPLES / "sequential_landing.toml").read_text())


def _sequential_problems(tmp_path: Path, mutate) -> list[str]:
    data = copy.deepcopy(SEQUENTIAL)
    mutate(data["mission"])
    f = write(tmp_path, data)
    with pytest.raises(MissionError) as info:
        load_mission(f, build=False)
    assert all(p.startswith(f"{f}: ") for p in info.value.problems)
    return info.value.problems


def test_sequential_mission_without_schedule_names_arrival_times(tmp_path: Path) -> None:
    (p,) = _sequential_problems(tmp_path, lambda m: m.pop("arrival_times"))
    assert ": mission.arrival_times: missing: a sequential mission needs" in p
    assert "arrival_interval" in p


def test_sequential_mission_with_both_schedules_names_arrival_interval(tmp_path: Path) -> None:
    (p,) = _sequential_problems(tmp_path, lambda m: m.update(arrival_interval=30.0))
    assert ": mission.arrival_interval: " in p and "not both" in p


def test_sequential_t_d_final_other_than_the_first_arrival_is_named(tmp_path: Path) -> None:
    (p,) = _sequential_problems(tmp_path, lambda m: m.update(t_d_final=1.0))
    assert ": mission.t_d_final: = 1 s, but the first of mission.arrival_times is 65 s" in p


def test_t_d_final_too_short_for_the_path_names_the_speed_it_needs(tmp_path: Path) -> None:
    data = tomllib.loads((EXAMPLES / "single_uav.toml").read_text())
    data["mission"]["t_d_final"] = 1.0
    f = write(tmp_path, data)
    with pytest.raises(MissionError) as info:
        load_mission(f)
    (p,) = info.value.problems
    assert p.startswith(f"{f}: vehicles[1].speed: ")
    assert "ell_f/t_d* = 2998 m/s over the 2998.5 m path" in p
    assert "outside [vd_min, vd_max] = [18, 32] m/s (arrival window [93.7, 166.6] s)" in p


def test_a_path_longer_than_100_km_is_refused_before_its_checks(tmp_path: Path) -> None:
    data = tomllib.loads((EXAMPLES / "single_uav.toml").read_text())
    data["vehicles"][0]["path"]["segments"][0]["length"] = 1e12
    f = write(tmp_path, data)
    with pytest.raises(MissionError) as info:
        load_mission(f)
    assert f"{f}: vehicles[1].path: 1e+12 m long, longer than the 100000 m accepted" in str(
        info.value
    )


def test_a_desired_time_beyond_100000_s_is_named(tmp_path: Path) -> None:
    one(tmp_path, lambda d: d["mission"].update(t_d_final=1e6), "mission.t_d_final", "100000")


def test_missing_csv_file_is_named(tmp_path: Path) -> None:
    one(tmp_path, lambda d: d["vehicles"][0].update(path={"kind": "csv", "file": "none.csv"}),
        "vehicles[1].path.file", "not found")  # fmt: skip


def test_breakpoints_must_increase(tmp_path: Path) -> None:
    def mutate(d: dict) -> None:
        d["vehicles"][0]["speed"] = {"kind": "piecewise_linear", "times": [0, 50, 40],
                                     "speeds": [20, 22, 20]}  # fmt: skip

    one(tmp_path, mutate, "vehicles[1].speed.times[3]", "more than the previous")


def test_several_problems_are_reported_together(tmp_path: Path) -> None:
    def mutate(d: dict) -> None:
        d["gains"]["d"] = -1.0
        d["design"]["c"] = 2.0
        d["vehicles"][1]["colour"] = "red"

    probs = problems(tmp_path, mutate)
    assert len(probs) == 3
    assert {p.split(": ")[1] for p in probs} == {"gains.d", "design.c", "vehicles[2].colour"}


def test_malformed_toml_names_the_file(tmp_path: Path) -> None:
    f = tmp_path / "bad.toml"
    f.write_text("[mission\nname = 1\n")
    with pytest.raises(MissionError, match=r"bad\.toml: not valid TOML"):
        load_mission(f)


def test_missing_file_names_the_file(tmp_path: Path) -> None:
    with pytest.raises(MissionError, match=r"nothere\.toml: cannot read"):
        load_mission(tmp_path / "nothere.toml")


def test_profile_that_does_not_cover_the_path_is_a_mission_error(tmp_path: Path) -> None:
    data = copy.deepcopy(BASE)
    data["vehicles"][1]["speed"] = {"kind": "piecewise_linear", "times": [0, 85],
                                    "speeds": [20, 20]}  # fmt: skip
    f = write(tmp_path, data)
    with pytest.raises(MissionError, match=r"vehicles\[2\]\.speed: .*1700\.000 m.*1806\.400 m"):
        load_mission(f)


def test_constant_speed_must_match_the_arrival_time(tmp_path: Path) -> None:
    data = copy.deepcopy(BASE)
    data["vehicles"][1]["speed"] = {"kind": "constant", "speed": 20.0}
    f = write(tmp_path, data)
    with pytest.raises(MissionError, match=r"vehicles\[2\]\.speed: .*90\.320 s"):
        load_mission(f)


# --- defaults are documented in one place ---------------------------------------------------


def test_docs_list_every_key_and_default() -> None:
    doc = (Path(__file__).resolve().parents[1] / "docs" / "mission-format.md").read_text()
    assert schema_markdown() in doc, "docs/mission-format.md is out of date with SCHEMA"
    for table, keys in SCHEMA.items():
        assert f"### `{table}`" in doc
        for name in keys:
            assert f"| `{name}` |" in doc
    assert set(DEFAULTS) == {
        f"{t}.{k}" for t, keys in SCHEMA.items() for k, key in keys.items()
        if key.default is not REQUIRED
    }  # fmt: skip


# --- planning goal files: [planning] and [vehicles.boundary] ---------------------------------

GOAL = tomllib.loads((EXAMPLES / "plan_simultaneous_arrival.toml").read_text())


def goal_problems(tmp_path: Path, mutate) -> list[str]:
    data = copy.deepcopy(GOAL)
    mutate(data)
    f = write(tmp_path, data, "goal.toml")
    with pytest.raises(MissionError) as info:
        load_mission(f, build=False)
    return info.value.problems  # type: ignore[attr-defined]


def test_goal_file_validates_with_boundary_and_planning_tables() -> None:
    m = load_mission(EXAMPLES / "plan_simultaneous_arrival.toml", build=False)
    assert m.is_goal and m.vehicles[0].path is None and m.vehicles[0].speed is None
    b = m.vehicles[2].boundary
    assert b.initial_position == (0.0, 500.0, -300.0) and b.final_speed == 20.0
    assert b.initial_flight_path_angle == 0.0 and b.final_flight_path_angle is None
    assert m.planning.transition == 15.0 and m.planning.degree == 8
    assert m.planning.grid == DEFAULTS["planning.grid"] == 100


def test_building_a_goal_file_asks_to_plan_first() -> None:
    with pytest.raises(MissionError, match=r"vehicles\[1\]\.path: missing.*fleetcert plan"):
        load_mission(EXAMPLES / "plan_ring10.toml")


def test_boundary_key_problems_are_named(tmp_path: Path) -> None:
    def mutate(d):
        d["vehicles"][1]["boundary"]["initial_heading"] = "3 m"
        d["vehicles"][2]["boundary"]["final_heding"] = 0.0
        d["planning"]["degree"] = 20
        del d["vehicles"][0]["boundary"]["initial_position"]

    probs = goal_problems(tmp_path, mutate)
    text = "\n".join(probs)
    assert "vehicles[2].boundary.initial_heading:" in text
    assert "vehicles[3].boundary.final_heding: unknown key" in text
    assert "planning.degree:" in text and "<= 12" in text
    assert "vehicles[1].boundary.initial_position: missing required key" in text


def test_boundary_and_path_together_are_rejected(tmp_path: Path) -> None:
    path = copy.deepcopy(BASE["vehicles"][1]["path"])
    probs = goal_problems(tmp_path, lambda d: d["vehicles"][0].update(path=path))
    assert any("vehicles[1].path: give either [vehicles.boundary]" in p for p in probs), probs


def test_vehicle_without_path_or_boundary_is_rejected(tmp_path: Path) -> None:
    one(
        tmp_path,
        lambda d: d["vehicles"][0].pop("path"),
        "vehicles[1].path",
        "missing required table [vehicles.path]",
        "[vehicles.boundary]",
    )


def test_vehicle_mapping_table_is_validated(tmp_path):
    base = tomllib.loads((EXAMPLES / "single_uav.toml").read_text())
    (tmp_path / "vendor.fmu").write_bytes(b"")  # checked for existence only
    base["vehicles"][0]["model"] = "vendor.fmu"
    base["vehicles"][0]["mapping"] = {"q_cmd": "cmd_pitch_rate_dps", "v": ["ias", "kn"]}
    m = parse_mission(base, tmp_path / "m.toml")
    assert m.vehicles[0].mapping == (("q_cmd", "cmd_pitch_rate_dps", None), ("v", "ias", "kn"))
    assert m.simulation.engine == "fmu"  # a vehicle names an FMU
    base["vehicles"][0]["mapping"] = {"pitch": "x", "v": 3}
    with pytest.raises(MissionError) as err:
        parse_mission(base, tmp_path / "m.toml")
    assert "vehicles[1].mapping.pitch: unknown name" in str(err.value)
    assert "vehicles[1].mapping.v: got" in str(err.value)

"""Reading and validating mission files: ``read_toml``, ``parse_mission``, ``load_mission``.

Every table has one reader routine; all problems found are collected and raised as one
``MissionError`` with one line per problem.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Callable, Sequence
from pathlib import Path as FilePath
from typing import Any

from analysis.errors import MissionError
from analysis.missions.building import COVER_RTOL, build_mission
from analysis.missions.model import (
    Adapter,
    Approach,
    ArcSegment,
    ArrivalSpeed,
    Autopilot,
    BezierChainPath,
    BezierPath,
    BoundarySpec,
    ConstantSpeed,
    Coordination,
    CsvPath,
    Design,
    Dispersions,
    Dropout,
    Gains,
    HelixSegment,
    InitialState,
    Limits,
    LineSegment,
    LogSchedule,
    Mission,
    MissionInfo,
    Network,
    PeriodicSchedule,
    PiecewiseLinearSpeed,
    Planning,
    PullupSegment,
    Quantizer,
    RandomSchedule,
    Segment,
    SegmentsPath,
    Simulation,
    SmoothSpeed,
    Vehicle,
    WaypointsPath,
)
from analysis.missions.schema import (
    DEFAULTS,
    LIMIT_KEYS,
    MAX_ITEMS,
    MAX_MAGNITUDE,
    REQUIRED,
    ROLL_RATE_DEFAULT,
    SCHEMA,
    TOP_LEVEL,
    Key,
)
from analysis.text_files import MISSION_MAX_BYTES, read_text
from analysis.units import DIMENSIONS, UnitError, to_si


class _Invalid:
    def __repr__(self) -> str:
        return "INVALID"


INVALID: Any = _Invalid()


def _bad(*values: Any) -> bool:
    return any(v is INVALID for v in values)


class _Context:
    """Collects problems of one file; ``where`` strings are key paths such as ``gains.c``."""

    def __init__(self, file: FilePath) -> None:
        self.file = file
        self.problems: list[str] = []

    def error(self, where: str, message: str) -> Any:
        self.problems.append(f"{self.file}: {where}: {message}")
        return INVALID

    def raise_if_any(self) -> None:
        if self.problems:
            raise MissionError.from_problems(self.problems)


def _show(value: Any) -> str:
    try:
        text = repr(value)
    except RecursionError:
        return f"<{_type_name(value)} nested too deeply>"
    return text if len(text) <= 60 else text[:57] + "..."


def _type_name(value: Any) -> str:
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, int):
        return "an integer"
    if isinstance(value, float):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, list):
        return "an array"
    if isinstance(value, dict):
        return "a table"
    return type(value).__name__


def _number(ctx: _Context, where: str, value: Any, key: Key) -> Any:
    dim = DIMENSIONS[key.dim]
    if isinstance(value, bool) or not isinstance(value, int | float | str):
        unit = (
            f" in {dim.si}, or a string with a unit such as '1 {dim.si}'" if dim.si != "1" else ""
        )
        return ctx.error(where, f"got {_type_name(value)} {_show(value)}, expected a number{unit}")
    if isinstance(value, str):
        try:
            x = to_si(value, key.dim)
        except UnitError as exc:
            return ctx.error(where, str(exc))
    else:
        try:
            x = float(value)
        except OverflowError:
            return ctx.error(where, f"{_show(value)} is too large")
        if not math.isfinite(x):
            return ctx.error(where, f"got {_show(value)}, expected a finite number")
    if abs(x) > MAX_MAGNITUDE:
        return ctx.error(
            where, f"= {x:g} (SI), larger in magnitude than the {MAX_MAGNITUDE:g} accepted"
        )
    return _check_range(ctx, where, x, key)


def _check_range(ctx: _Context, where: str, x: float, key: Key) -> Any:
    ok = (
        (key.gt is None or x > key.gt)
        and (key.ge is None or x >= key.ge)
        and (key.lt is None or x < key.lt)
        and (key.le is None or x <= key.le)
    )
    if not ok:
        si = DIMENSIONS[key.dim].si
        unit = "" if si == "1" else f" {si}"
        return ctx.error(where, f"= {x:g}{unit}, expected a value {key.range_text()}")
    return x


def _array(ctx: _Context, where: str, value: Any, key: Key) -> Any:
    if not isinstance(value, list):
        return ctx.error(where, f"got {_type_name(value)} {_show(value)}, expected an array")
    if len(value) < key.min_items:
        return ctx.error(where, f"has {len(value)} entries, expected at least {key.min_items}")
    if len(value) > key.max_items:
        return ctx.error(where, f"has {len(value)} entries, more than the {key.max_items} accepted")
    return value


def _vec3(ctx: _Context, where: str, value: Any, key: Key) -> Any:
    if not isinstance(value, list) or len(value) != 3:
        return ctx.error(where, f"got {_show(value)}, expected three numbers [x, y, z]")
    items = [_number(ctx, f"{where}[{i + 1}]", v, key) for i, v in enumerate(value)]
    return INVALID if _bad(*items) else tuple(items)


def _convert(ctx: _Context, where: str, value: Any, key: Key, base: FilePath) -> Any:
    t = key.type
    if t == "number":
        return _number(ctx, where, value, key)
    if t == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            return ctx.error(where, f"got {_type_name(value)} {_show(value)}, expected an integer")
        if abs(value) > 2**63:
            return ctx.error(where, f"{value} is too large")
        return value if _check_range(ctx, where, float(value), key) is not INVALID else INVALID
    if t == "bool":
        if not isinstance(value, bool):
            return ctx.error(
                where, f"got {_type_name(value)} {_show(value)}, expected true or false"
            )
        return value
    if t in ("str", "choice", "file"):
        if not isinstance(value, str):
            return ctx.error(where, f"got {_type_name(value)} {_show(value)}, expected a string")
        if t == "choice" and value not in key.choices:
            options = " or ".join(repr(c) for c in key.choices)
            return ctx.error(where, f"got {_show(value)}, expected {options}")
        if t == "file":
            if not value.strip() or "\x00" in value:
                return ctx.error(where, "expected a file name")
            resolved = (base / value).resolve()
            if not resolved.is_file():
                return ctx.error(
                    where,
                    f"file {value!r} not found (looked for {resolved})" + _example_hint(resolved),
                )
            return resolved
        return value
    if t == "vec3":
        return _vec3(ctx, where, value, key)
    if t in ("numbers", "points", "ints", "names", "edges"):
        arr = _array(ctx, where, value, key)
        if arr is INVALID:
            return INVALID
        if t == "numbers":
            items = [_number(ctx, f"{where}[{i + 1}]", v, key) for i, v in enumerate(arr)]
        elif t == "points":
            items = [_vec3(ctx, f"{where}[{i + 1}]", v, key) for i, v in enumerate(arr)]
        elif t == "ints":
            items = [
                _convert(ctx, f"{where}[{i + 1}]", v, Key("int", "", ge=1), base)
                for i, v in enumerate(arr)
            ]
        else:
            items = list(arr)  # resolved against the vehicle list by the caller
        return INVALID if _bad(*items) else tuple(items)
    if t == "table":
        if not isinstance(value, dict):
            return ctx.error(where, f"got {_type_name(value)} {_show(value)}, expected a table")
        return value
    if t == "tables":
        arr = _array(ctx, where, value, key)
        return INVALID if arr is INVALID else tuple(arr)
    raise AssertionError(f"schema type {t!r}")  # pragma: no cover


def _read_table(
    ctx: _Context, where: str, data: Any, table: str, base: FilePath
) -> dict[str, Any] | None:
    """Convert the keys of ``data`` by ``SCHEMA[table]``; unknown keys are errors.

    Absent keys take ``DEFAULTS[table.key]`` (missing required keys are errors). Returns None
    when ``data`` is not a table.
    """
    if not isinstance(data, dict):
        ctx.error(where, f"got {_type_name(data)} {_show(data)}, expected a table")
        return None
    spec = SCHEMA[table]
    out: dict[str, Any] = {}
    for name in data:
        if name not in spec:
            known = ", ".join(spec)
            ctx.error(f"{where}.{name}", f"unknown key (expected one of: {known})")
    for name, key in spec.items():
        if name in data:
            out[name] = _convert(ctx, f"{where}.{name}", data[name], key, base)
        elif key.default is REQUIRED:
            out[name] = ctx.error(f"{where}.{name}", f"missing required key ({key.doc})")
        else:
            out[name] = DEFAULTS[f"{table}.{name}"]
    return out


def _kind_table(
    ctx: _Context, where: str, data: Any, family: str, base: FilePath
) -> dict[str, Any] | None:
    """Read a table whose ``kind`` key selects the schema ``family.kind``."""
    if not isinstance(data, dict):
        ctx.error(where, f"got {_type_name(data)} {_show(data)}, expected a table")
        return None
    kinds = [t.split(".")[-1] for t in SCHEMA if t.rsplit(".", 1)[0] == family]
    kind = data.get("kind")
    if kind not in kinds:
        got = "missing" if "kind" not in data else f"got {_show(kind)}"
        ctx.error(f"{where}.kind", f"{got}, expected one of: {', '.join(kinds)}")
        return None
    return _read_table(ctx, where, data, f"{family}.{kind}", base)


# --- per-table routines -----------------------------------------------------------------------


def _read_mission(ctx: _Context, data: Any, base: FilePath) -> dict[str, Any] | None:
    m = _read_table(ctx, "mission", data, "mission", base)
    if m is None:
        return None
    if m["kind"] == "simultaneous":
        for k in ("arrival_times", "arrival_interval"):
            if m[k] not in (None, INVALID):
                ctx.error(
                    f"mission.{k}",
                    "only a sequential mission has an arrival schedule "
                    "(set mission.kind = 'sequential')",
                )
    elif m["kind"] == "sequential":
        times, interval = m["arrival_times"], m["arrival_interval"]
        if times is None and interval is None:
            ctx.error(
                "mission.arrival_times",
                "missing: a sequential mission needs its arrival schedule: arrival_times (one "
                "per vehicle) or arrival_interval (the first arrival at t_d_final)",
            )
        elif times is not None and interval is not None:
            ctx.error(
                "mission.arrival_interval",
                "a sequential mission takes arrival_times or arrival_interval, not both",
            )
        elif times not in (None, INVALID) and m["t_d_final"] not in (None, INVALID):
            first = min(times)
            if abs(m["t_d_final"] - first) > COVER_RTOL * first:
                ctx.error(
                    "mission.t_d_final",
                    f"= {m['t_d_final']:g} s, but the first of mission.arrival_times is "
                    f"{first:g} s (t_d_final of a sequential mission is its first arrival time)",
                )
    return m


def _segment(seg: dict[str, Any]) -> Segment:
    """The segment of a read [[vehicles.path.segments]] table."""
    kind = seg["kind"]
    if kind == "line":
        return LineSegment(seg["length"])
    if kind == "arc":
        return ArcSegment(seg["radius"], seg["angle"], seg["climb"])
    if kind == "helix":
        return HelixSegment(seg["radius"], seg["turns"], seg["climb"])
    return PullupSegment(seg["radius"], seg["gamma"])


def _path_spec(ctx: _Context, where: str, data: Any, base: FilePath) -> Any:
    p = _kind_table(ctx, where, data, "path", base)
    if p is None or _bad(*p.values()):
        return INVALID
    kind = p["kind"]
    if kind == "waypoints":
        for i in range(1, len(p["points"])):
            if p["points"][i] == p["points"][i - 1]:
                ctx.error(f"{where}.points[{i + 1}]", "repeats the previous waypoint")
        return WaypointsPath(p["points"])
    if kind == "bezier":
        return BezierPath(p["control_points"])
    if kind == "csv":
        return CsvPath(p["file"])
    if kind == "bezier_chain":
        pieces = []
        for i, piece in enumerate(p["pieces"]):
            q = _read_table(ctx, f"{where}.pieces[{i + 1}]", piece, "bezier_piece", base)
            if q is None or _bad(*q.values()):
                return INVALID
            pieces.append(tuple(q["control_points"]))
        return BezierChainPath(tuple(pieces))
    segments = []
    for i, s in enumerate(p["segments"]):
        sw = f"{where}.segments[{i + 1}]"
        seg = _kind_table(ctx, sw, s, "segment", base)
        if seg is None or any(v is INVALID for v in seg.values()):
            continue
        if seg["kind"] == "arc" and seg["angle"] == 0.0:
            ctx.error(f"{sw}.angle", "= 0, expected a nonzero heading change")
            continue
        if seg["kind"] == "helix" and seg["turns"] == 0.0:
            ctx.error(f"{sw}.turns", "= 0, expected a nonzero number of turns")
            continue
        segments.append(_segment(seg))
    if len(segments) != len(p["segments"]):
        return INVALID
    return SegmentsPath(p["start"], tuple(segments), heading=p["heading"], gamma=p["gamma"])


def _speed_spec(ctx: _Context, where: str, data: Any, base: FilePath) -> Any:
    s = _kind_table(ctx, where, data, "speed", base)
    if s is None or _bad(*s.values()):
        return INVALID
    kind = s["kind"]
    if kind == "constant":
        return ConstantSpeed(s["speed"])
    if kind == "arrival":
        del s["kind"]
        return ArrivalSpeed(**s)
    times, speeds = s["times"], s["speeds"]
    ok = True
    if len(times) != len(speeds):
        ctx.error(
            f"{where}.speeds",
            f"has {len(speeds)} entries, expected one per breakpoint in times ({len(times)})",
        )
        ok = False
    if times[0] != 0.0:
        ctx.error(f"{where}.times[1]", f"= {times[0]:g} s, expected 0 (profiles start at t_d = 0)")
        ok = False
    for i in range(1, len(times)):
        if not times[i] > times[i - 1]:
            ctx.error(
                f"{where}.times[{i + 1}]",
                f"= {times[i]:g} s, expected more "
                f"than the previous breakpoint ({times[i - 1]:g} s)",
            )
            ok = False
    if not ok:
        return INVALID
    if kind == "piecewise_linear":
        return PiecewiseLinearSpeed(times, speeds)
    return SmoothSpeed(times, speeds, continuity=s["continuity"])


_RESOLVE_LIMITS = tuple(LIMIT_KEYS)


def _read_vehicles(
    ctx: _Context, data: Any, limits: dict[str, Any], base: FilePath
) -> list[dict[str, Any]]:
    if not isinstance(data, list) or not data or not all(isinstance(v, dict) for v in data):
        ctx.error("vehicles", f"got {_show(data)}, expected one or more [[vehicles]] tables")
        return []
    if len(data) > 1000:
        ctx.error("vehicles", f"has {len(data)} entries, more than the 1000 accepted")
        return []
    out = []
    for i, raw in enumerate(data):
        w = f"vehicles[{i + 1}]"
        v = _read_table(ctx, w, raw, "vehicles", base)
        assert v is not None
        resolved: dict[str, Any] = {}
        for name in _RESOLVE_LIMITS:
            value = v[name] if v[name] is not None else limits.get(name)
            if value is None and name in ("vd_min", "vd_max"):
                value = resolved.get("v" + name[2:])
            if value is None and name == "roll_rate_max":
                value = ROLL_RATE_DEFAULT
            if value is None:
                value = ctx.error(
                    f"{w}.{name}", f"missing ({LIMIT_KEYS[name].doc}); give it here or in [limits]"
                )
            resolved[name] = value
        _check_limits(ctx, w, resolved)
        v["limits"] = resolved
        v["mapping"] = _mapping(ctx, f"{w}.mapping", v["mapping"])
        if v["adapter"] is not None:
            ad = _read_table(ctx, f"{w}.adapter", v["adapter"], "vehicles.adapter", base)
            v["adapter"] = INVALID if ad is None or _bad(*ad.values()) else Adapter(**ad)
        v["parameters"] = _parameters(ctx, f"{w}.parameters", v["parameters"])
        if v["initial"] not in (None, INVALID):
            init = _read_table(ctx, f"{w}.initial", v["initial"], "vehicles.initial", base)
            v["initial"] = INVALID if init is None or _bad(*init.values()) else InitialState(**init)
        elif v["initial"] is None:
            v["initial"] = InitialState()
        if v["boundary"] is not None:
            for key in ("path", "speed"):
                if v[key] is not None:
                    ctx.error(
                        f"{w}.{key}",
                        "give either [vehicles.boundary] (a goal for `fleetcert plan`) or "
                        "[vehicles.path] and [vehicles.speed], not both",
                    )
            if v["boundary"] is not INVALID:
                b = _read_table(ctx, f"{w}.boundary", v["boundary"], "vehicles.boundary", base)
                v["boundary"] = INVALID if b is None or _bad(*b.values()) else BoundarySpec(**b)
        else:
            for key in ("path", "speed"):
                if v[key] is None:
                    v[key] = ctx.error(
                        f"{w}.{key}",
                        f"missing required table [vehicles.{key}] (or give [vehicles.boundary] "
                        "and plan the path with `fleetcert plan`)",
                    )
        if v["path"] not in (None, INVALID):
            v["path"] = _path_spec(ctx, f"{w}.path", v["path"], base)
        if v["speed"] not in (None, INVALID):
            v["speed"] = _speed_spec(ctx, f"{w}.speed", v["speed"], base)
        if isinstance(v["model"], str) and v["model"] != "builtin":
            fmu = (base / v["model"]).resolve()
            if not v["model"].endswith(".fmu"):
                v["model"] = ctx.error(
                    f"{w}.model",
                    f"got {_show(v['model'])}, expected 'builtin' or the path of a .fmu file",
                )
            elif not fmu.is_file():
                v["model"] = ctx.error(
                    f"{w}.model",
                    f"FMU {v['model']!r} not found (looked for {fmu})" + _build_hint(fmu),
                )
            else:
                v["model"] = str(fmu)
        out.append(v)
    return out


def _example_hint(missing: FilePath) -> str:
    """A missing data file that ships with the examples: the command that copies it."""
    from analysis import resources

    if not (resources.examples_dir() / missing.name).is_file():
        return ""
    return (
        f"; {missing.name} ships with the bundled examples: `fleetcert examples --copy DIR`"
        " copies the missions with their data files"
    )


def _build_hint(fmu: FilePath) -> str:
    """What makes a missing FMU named like a shipped model's build: the command, and where it
    writes when that is not where the mission looks."""
    import re

    from analysis import resources
    from analysis.fmu.build import fmu_path

    m = re.fullmatch(r"(\w+)_fmi([23])\.fmu", fmu.name)
    models = resources.shipped_models_dir()
    if m is None or models is None or not (models / m[1] / "model.toml").is_file():
        return ""
    built = fmu_path(m[1], m[2]).resolve()
    where = "" if built == fmu else f" (it writes {built}: point this key there, or copy it)"
    return f"; it is built from the shipped model {m[1]}: run `fleetcert fmus build {m[1]}`{where}"


def _check_limits(ctx: _Context, where: str, lim: dict[str, Any]) -> None:
    """Ordering of the bounds (2.12): 0 < v_min <= vd_min <= vd_max <= v_max, gamma range."""
    vmin, vmax, vdmin, vdmax = lim["v_min"], lim["v_max"], lim["vd_min"], lim["vd_max"]
    if not _bad(vmin, vmax) and not vmin < vmax:
        ctx.error(f"{where}.v_min", f"= {vmin:g} m/s, expected less than v_max = {vmax:g} m/s")
    if not _bad(vdmin, vdmax) and not vdmin <= vdmax:
        ctx.error(f"{where}.vd_min", f"= {vdmin:g} m/s, expected at most vd_max = {vdmax:g} m/s")
    if not _bad(vmin, vdmin) and vdmin < vmin:
        ctx.error(
            f"{where}.vd_min",
            f"= {vdmin:g} m/s, expected within [v_min, v_max] (2.12), v_min = {vmin:g} m/s",
        )
    if not _bad(vmax, vdmax) and vdmax > vmax:
        ctx.error(
            f"{where}.vd_max",
            f"= {vdmax:g} m/s, expected within [v_min, v_max] (2.12), v_max = {vmax:g} m/s",
        )
    gmin, gmax = lim["gamma_min"], lim["gamma_max"]
    if not _bad(gmin, gmax) and not gmin < gmax:
        ctx.error(
            f"{where}.gamma_min", f"= {gmin:g} rad, expected less than gamma_max = {gmax:g} rad"
        )


def _vehicle_ref(ctx: _Context, where: str, ref: Any, names: Sequence[str]) -> Any:
    """0-based index of a vehicle named by name or by 1-based index."""
    if isinstance(ref, str):
        if ref in names:
            return names.index(ref)
        return ctx.error(where, f"{ref!r} is not a vehicle (vehicles: {', '.join(names)})")
    if isinstance(ref, int) and not isinstance(ref, bool):
        if 1 <= ref <= len(names):
            return ref - 1
        return ctx.error(where, f"vehicle index {ref} out of range 1..{len(names)}")
    return ctx.error(
        where, f"got {_type_name(ref)} {_show(ref)}, expected a vehicle name or 1-based index"
    )


def _read_network(ctx: _Context, data: Any, names: Sequence[str], base: FilePath) -> Any:
    net = _read_table(ctx, "network", data, "network", base)
    if net is None:
        return INVALID
    topologies = []
    if net["topologies"] is not INVALID:
        for g, graph in enumerate(net["topologies"]):
            gw = f"network.topologies[{g + 1}]"
            if not isinstance(graph, list) or len(graph) > MAX_ITEMS:
                ctx.error(gw, f"got {_show(graph)}, expected an array of edges [a, b]")
                continue
            edges = []
            for e, edge in enumerate(graph):
                ew = f"{gw}[{e + 1}]"
                if not isinstance(edge, list) or len(edge) != 2:
                    ctx.error(ew, f"got {_show(edge)}, expected an edge [a, b]")
                    continue
                a = _vehicle_ref(ctx, f"{ew}[1]", edge[0], names)
                b = _vehicle_ref(ctx, f"{ew}[2]", edge[1], names)
                if _bad(a, b):
                    continue
                if a == b:
                    ctx.error(
                        ew, f"self-loop on vehicle {names[a]!r}, expected two different vehicles"
                    )
                    continue
                edges.append((a, b))
            topologies.append(tuple(edges))
    schedule: Any = INVALID
    if net["schedule"] is not INVALID:
        s = _kind_table(ctx, "network.schedule", net["schedule"], "network.schedule", base)
        if s is not None and not _bad(*s.values()):
            if s["kind"] == "periodic":
                seq = s["sequence"]
                for i, k in enumerate(seq or ()):
                    if k > len(net["topologies"] or ()):
                        ctx.error(
                            f"network.schedule.sequence[{i + 1}]",
                            f"topology {k} does not exist ({len(topologies)} topologies)",
                        )
                schedule = PeriodicSchedule(
                    s["dwell"], None if seq is None else tuple(k - 1 for k in seq)
                )
            elif s["kind"] == "random":
                schedule = RandomSchedule(s["period"], s["seed"], s["rule"])
            else:
                schedule = LogSchedule(s["file"])
    dropouts = []
    if net["dropouts"] is not INVALID:
        for i, raw in enumerate(net["dropouts"]):
            dw = f"network.dropouts[{i + 1}]"
            d = _read_table(ctx, dw, raw, "network.dropouts", base)
            if d is None or _bad(*d.values()):
                continue
            vs = [
                _vehicle_ref(ctx, f"{dw}.vehicles[{j + 1}]", r, names)
                for j, r in enumerate(d["vehicles"])
            ]
            if not d["stop"] > d["start"]:
                ctx.error(
                    f"{dw}.stop", f"= {d['stop']:g} s, expected after start = {d['start']:g} s"
                )
                continue
            if not _bad(*vs):
                dropouts.append(Dropout(d["start"], d["stop"], tuple(vs)))
    if _bad(net["T"], schedule) or net["topologies"] is INVALID:
        return INVALID
    return Network(tuple(topologies), net["T"], schedule, tuple(dropouts))


def _simple(ctx: _Context, name: str, data: Any, cls: Callable[..., Any], base: FilePath) -> Any:
    t = _read_table(ctx, name, data, name, base)
    if t is None or _bad(*t.values()):
        return INVALID
    return cls(**t)


def _parse(ctx: _Context, data: dict[str, Any], base: FilePath) -> dict[str, Any]:
    for name in data:
        if name not in TOP_LEVEL:
            ctx.error(name, f"unknown table (expected: {', '.join(TOP_LEVEL)})")
    for name in ("mission", "vehicles", "gains"):
        if name not in data:
            ctx.error(name, f"missing required {TOP_LEVEL[name].split(':')[0]}")
    out: dict[str, Any] = {}
    info = _read_mission(ctx, data["mission"], base) if "mission" in data else None
    lim_raw = data.get("limits", {})
    limits = _read_table(ctx, "limits", lim_raw, "limits", base) or {}
    limits = {k: (None if v is INVALID else v) for k, v in limits.items()}
    vehicles = _read_vehicles(ctx, data["vehicles"], limits, base) if "vehicles" in data else []
    names = [
        v["name"] if isinstance(v["name"], str) else f"#{i + 1}" for i, v in enumerate(vehicles)
    ]
    seen: dict[str, int] = {}
    for i, nm in enumerate(names):
        if nm in seen:
            ctx.error(
                f"vehicles[{i + 1}].name",
                f"{nm!r} is already the name of vehicles[{seen[nm] + 1}]; names must be unique",
            )
        seen.setdefault(nm, i)
    if vehicles and not any(v["leader"] is True for v in vehicles):
        ctx.error("vehicles", "no leader: set leader = true on at least one vehicle (Sec. 4.2)")
    n = len(vehicles)
    if info is not None and info["kind"] == "sequential" and n:
        if info["arrival_times"] not in (None, INVALID) and len(info["arrival_times"]) != n:
            ctx.error(
                "mission.arrival_times",
                f"has {len(info['arrival_times'])} entries, expected one per vehicle ({n})",
            )
    out["network"] = None
    if "network" in data:
        out["network"] = _read_network(ctx, data["network"], names, base)
    elif len(vehicles) >= 2:
        ctx.error("network", "missing: a mission with two or more vehicles needs [network]")
    out["gains"] = _simple(ctx, "gains", data["gains"], Gains, base) if "gains" in data else None
    if n >= 2 and isinstance(out["gains"], Gains):
        for k in ("k_P", "k_I"):
            if getattr(out["gains"], k) is None:
                ctx.error(
                    f"gains.{k}",
                    "missing: needed by the coordination law (4.4) with two or more vehicles",
                )
    for name, cls in (
        ("design", Design),
        ("quantizer", Quantizer),
        ("planning", Planning),
        ("dispersions", Dispersions),
    ):
        out[name] = _simple(ctx, name, data[name], cls, base) if name in data else None
    out["autopilot"] = _simple(ctx, "autopilot", data.get("autopilot", {}), Autopilot, base)
    out["coordination"] = _simple(
        ctx, "coordination", data.get("coordination", {}), Coordination, base
    )
    sim = _read_table(ctx, "simulation", data.get("simulation", {}), "simulation", base)
    out["approach"] = None
    if "approach" in data:
        a = _read_table(ctx, "approach", data["approach"], "approach", base)
        if a is not None and not _bad(*a.values()):
            path = _path_spec(ctx, "approach.path", a["path"], base)
            out["approach"] = INVALID if path is INVALID else Approach(a["speed"], path)
        else:
            out["approach"] = INVALID
        if info is not None and info["kind"] != "sequential":
            ctx.error("approach", "only a sequential mission has a common approach path")
    out.update(info=info, vehicles=vehicles, sim=sim)
    return out


MAPPING_NAMES = (
    "q_cmd", "r_cmd", "v_cmd", "x", "y", "z", "vx", "vy", "vz", "q", "r", "v",
    "qw", "qx", "qy", "qz", *(f"R{i}{j}" for i in (1, 2, 3) for j in (1, 2, 3)),
    "x0", "y0", "z0", "psi0", "gamma0", "v0",
    "wind_n", "wind_e", "wind_d", "alpha", "beta", "wind_out_n", "wind_out_e", "wind_out_d",
)  # fmt: skip
"""Keys of [vehicles.mapping]: the FMU interface convention, its initial-state parameters and
the signals of [vehicles.adapter] (wind inputs, alpha, beta, wind outputs)."""


def _mapping(ctx: _Context, where: str, raw: Any) -> Any:
    """[vehicles.mapping] as ((name, variable, unit or None), ...), or None when absent."""
    if raw is None or raw is INVALID:
        return raw
    out = []
    for name, value in raw.items():
        if name not in MAPPING_NAMES:
            ctx.error(
                f"{where}.{name}", f"unknown name (expected one of: {', '.join(MAPPING_NAMES)})"
            )
            continue
        if isinstance(value, str) and value:
            out.append((name, value, None))
        elif (
            isinstance(value, list)
            and len(value) == 2
            and all(isinstance(x, str) and x for x in value)
        ):
            out.append((name, value[0], value[1]))
        else:
            ctx.error(
                f"{where}.{name}",
                f"got {_type_name(value)} {_show(value)}, expected a variable name or "
                "[variable, unit]",
            )
    return tuple(out)


def _parameters(ctx: _Context, where: str, raw: Any) -> Any:
    """[vehicles.parameters] as ((name, value), ...), or None when absent."""
    if raw is None or raw is INVALID:
        return raw
    out = []
    for name, value in raw.items():
        if isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value):
            out.append((name, float(value)))
        else:
            ctx.error(
                f"{where}.{name}",
                f"got {_type_name(value)} {_show(value)}, expected a finite number",
            )
    return tuple(out)


def _arrival_times(info: dict[str, Any], n: int) -> list[float]:
    if info["kind"] == "simultaneous":
        return [info["t_d_final"]] * n
    if info["arrival_times"] is not None:
        return list(info["arrival_times"])
    return [info["t_d_final"] + k * info["arrival_interval"] for k in range(n)]


def parse_mission(data: dict[str, Any], file: FilePath | str = "<mission>") -> Mission:
    """Validate a parsed TOML document and return the ``Mission`` (paths not yet built)."""
    file = FilePath(file)
    ctx = _Context(file)
    base = file.parent
    out = _parse(ctx, data, base)
    ctx.raise_if_any()
    info = MissionInfo(
        **{
            k: out["info"][k]
            for k in ("name", "description", "kind", "t_d_final", "arrival_times", "deconfliction")
        }
    )
    times = _arrival_times(out["info"], len(out["vehicles"]))
    info = MissionInfo(
        info.name,
        info.description,
        info.kind,
        info.t_d_final,
        tuple(times) if info.kind == "sequential" else None,
        info.deconfliction,
    )
    vehicles = tuple(
        Vehicle(
            name=v["name"],
            index=i,
            leader=v["leader"],
            virtual=v["virtual"],
            model=v["model"],
            limits=Limits(**v["limits"]),
            initial=v["initial"],
            path=v["path"],
            speed=v["speed"],
            arrival_time=times[i],
            boundary=v["boundary"],
            mapping=v["mapping"],
            adapter=v["adapter"],
            parameters=v["parameters"],
        )
        for i, v in enumerate(out["vehicles"])
    )
    sim = out["sim"]
    t_final = sim["t_final"] if sim["t_final"] is not None else max(times) + 10.0
    engine = sim["engine"]
    if engine is None:
        engine = "fmu" if any(v.model != "builtin" and not v.virtual for v in vehicles) else "batch"
    return Mission(
        file=file,
        info=info,
        vehicles=vehicles,
        gains=out["gains"],
        network=out["network"],
        approach=out["approach"],
        design=out["design"],
        quantizer=out["quantizer"],
        autopilot=out["autopilot"],
        coordination=out["coordination"],
        simulation=Simulation(t_final, sim["dt"], engine, sim["transient"]),
        planning=out["planning"],
        dispersions=out["dispersions"],
    )


def read_toml(file: FilePath | str) -> dict[str, Any]:
    """Parse a TOML file; unreadable or malformed files raise ``MissionError``."""
    file = FilePath(file)
    text = read_text(file, "mission file", MISSION_MAX_BYTES)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise MissionError(f"{file}: not valid TOML: {exc}") from None
    except RecursionError:
        raise MissionError(f"{file}: not valid TOML: nested too deeply") from None


def load_mission(file: FilePath | str, *, build: bool = True) -> Mission:
    """Read, validate and (``build=True``) build paths and speed profiles of a mission file."""
    file = FilePath(file)
    mission = parse_mission(read_toml(file), file)
    return build_mission(mission) if build else mission

"""Mission files (TOML): schema, defaults, loading and validation.

A mission file describes one time-critical cooperative mission (Chapter 2): the vehicles with
their paths, desired speed profiles and bounds (2.3)/(2.12), the communication network (2.14),
the gains of the path-following (3.1)-(3.2) and coordination (4.2)-(4.4) laws, the design
constants of Theorems 1-2, the quantizer of Chapter 5, the autopilot bounds (2.15)/(2.17) and
simulation settings.

The schema is data: ``SCHEMA`` maps each table to its keys (type, dimension, default, range,
documentation); ``DEFAULTS`` maps ``"table.key"`` to the default used when a key is absent. The
loader and ``docs/mission-format.md`` (``python -m analysis.missions --markdown``) are both
generated from them. Every table has one dataclass and one reader routine; unknown keys are
errors. All problems found are collected and raised as one ``MissionError`` whose message has one
line per problem, each naming the file, the key path (indices count from 1, as the thesis counts
vehicles) and what was expected.
"""

from __future__ import annotations

import math
import sys
import tomllib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path as FilePath
from typing import Any

from analysis.errors import MissionError
from analysis.units import DIMENSIONS, UnitError, to_si

# --------------------------------------------------------------------------------------------
# Schema
# --------------------------------------------------------------------------------------------


class _Required:
    def __repr__(self) -> str:
        return "REQUIRED"


REQUIRED: Any = _Required()
"""Marks a key without a default."""

MAX_ITEMS = 100_000
"""Largest number of entries accepted in one array (points, breakpoints, edges, ...)."""

MAX_MAGNITUDE = 1e12
"""Largest magnitude accepted for any number in SI units (mistakes, not missions, are larger)."""


@dataclass(frozen=True)
class Key:
    """One key of a mission table.

    ``type`` is one of ``number`` (a float, or a quantity string in ``dim``), ``int``, ``bool``,
    ``str``, ``choice`` (one of ``choices``), ``numbers`` (array of numbers), ``vec3`` (three
    numbers), ``points`` (array of vec3), ``file`` (a path relative to the mission file),
    ``edges`` (array of [a, b] vehicle references), ``names`` (array of vehicle references),
    ``ints`` (array of integers) or ``table``/``tables`` (described by another schema entry).
    ``default`` is ``REQUIRED``, ``None`` (optional, absent means "not given") or a value.
    """

    type: str
    doc: str
    dim: str = "dimensionless"
    default: Any = REQUIRED
    choices: tuple[str, ...] = ()
    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    min_items: int = 0
    max_items: int = 100_000

    def range_text(self) -> str:
        parts = []
        if self.gt is not None:
            parts.append(f"> {self.gt:g}")
        if self.ge is not None:
            parts.append(f">= {self.ge:g}")
        if self.lt is not None:
            parts.append(f"< {self.lt:.6g}")
        if self.le is not None:
            parts.append(f"<= {self.le:g}")
        return " and ".join(parts)


_SQRT1_2 = 1.0 / math.sqrt(2.0)

_LIMIT_KEYS: dict[str, Key] = {
    "v_min": Key("number", "minimum operating speed v_min (2.12)", "speed", None, gt=0.0),
    "v_max": Key("number", "maximum operating speed v_max (2.12)", "speed", None, gt=0.0),
    "vd_min": Key(
        "number",
        "lower bound v_d,min on desired speeds (2.3a); default v_min",
        "speed",
        None,
        gt=0.0,
    ),
    "vd_max": Key(
        "number",
        "upper bound v_d,max on desired speeds (2.3a); default v_max",
        "speed",
        None,
        gt=0.0,
    ),
    "a_max": Key(
        "number", "bound a_d,max on desired acceleration (2.3a)", "acceleration", None, gt=0.0
    ),
    "kappa_max": Key("number", "curvature bound kappa_d,max (2.3b)", "curvature", None, gt=0.0),
    "tau_max": Key("number", "torsion bound tau_d,max (2.3b)", "curvature", None, gt=0.0),
    "gamma_min": Key(
        "number",
        "lower flight-path-angle bound gamma_d,min (2.3b)",
        "angle",
        None,
        ge=-math.pi / 2,
        le=math.pi / 2,
    ),
    "gamma_max": Key(
        "number",
        "upper flight-path-angle bound gamma_d,max (2.3b)",
        "angle",
        None,
        ge=-math.pi / 2,
        le=math.pi / 2,
    ),
}

SCHEMA: dict[str, dict[str, Key]] = {
    "mission": {
        "name": Key("str", "mission name (used for report file names)"),
        "description": Key("str", "free text", default=""),
        "kind": Key(
            "choice",
            "simultaneous arrival (Sec. 4.4.1) or sequential arrival (Remark 2, Sec. 4.4.2)",
            default="simultaneous",
            choices=("simultaneous", "sequential"),
        ),
        "t_d_final": Key(
            "number",
            "desired mission duration t_d* (Sec. 2.2.1); for a sequential mission "
            "the first arrival time",
            "time",
            gt=0.0,
        ),
        "arrival_times": Key(
            "numbers",
            "sequential only: desired arrival time t_di* of each vehicle, in vehicle order",
            "time",
            None,
            gt=0.0,
            min_items=1,
        ),
        "arrival_interval": Key(
            "number",
            "sequential only: time between consecutive arrivals (vehicle order), "
            "first arrival at t_d_final; alternative to arrival_times",
            "time",
            None,
            gt=0.0,
        ),
        "deconfliction": Key(
            "choice",
            "deconfliction in space (paths apart everywhere) or in time (vehicles "
            "apart at equal t_d) (Sec. 2.2.1)",
            default="space",
            choices=("space", "time"),
        ),
    },
    "limits": dict(_LIMIT_KEYS),
    "vehicles": {
        "name": Key("str", "unique vehicle name (used in [network] edges)"),
        "leader": Key("bool", "vehicle is a coordination leader (Sec. 4.2)", default=False),
        "virtual": Key(
            "bool",
            "a virtual vehicle (e.g. the sensor target of Chapter 7): a path and a "
            "speed profile, no airframe",
            default=False,
        ),
        "model": Key(
            "str",
            "'builtin' (kinematics (3.10) + linear autopilot) or the path of an FMU "
            "relative to the mission file",
            default="builtin",
        ),
        **_LIMIT_KEYS,
        "initial": Key("table", "initial conditions, see [vehicles.initial]", default=None),
        "path": Key(
            "table",
            "the vehicle's path, see [vehicles.path]; required unless [vehicles.boundary] is "
            "given (a planning goal file, completed by `fleetcert plan`)",
            default=None,
        ),
        "speed": Key(
            "table",
            "the desired speed profile, see [vehicles.speed]; required with [vehicles.path]",
            default=None,
        ),
        "boundary": Key(
            "table",
            "planning goal instead of path and speed: boundary conditions, see "
            "[vehicles.boundary] (Sec. 2.2.1)",
            default=None,
        ),
    },
    "vehicles.boundary": {
        "initial_position": Key("vec3", "initial position [x, y, z] in {I} (NED)", "length"),
        "initial_heading": Key("number", "initial heading (from North, positive East)", "angle"),
        "initial_flight_path_angle": Key(
            "number",
            "initial flight-path angle (positive climbing)",
            "angle",
            0.0,
            ge=-math.pi / 2,
            le=math.pi / 2,
        ),
        "initial_speed": Key(
            "number",
            "initial desired speed; default: the profile starts at its cruise speed",
            "speed",
            None,
            gt=0.0,
        ),
        "final_position": Key(
            "vec3",
            "final position; default (sequential) the start of the [approach] path",
            "length",
            None,
        ),
        "final_heading": Key(
            "number", "final heading; default the heading of the [approach] path", "angle", None
        ),
        "final_flight_path_angle": Key(
            "number",
            "final flight-path angle; default that of the [approach] path, else 0",
            "angle",
            None,
            ge=-math.pi / 2,
            le=math.pi / 2,
        ),
        "final_speed": Key(
            "number", "final desired speed; default the [approach] speed", "speed", None, gt=0.0
        ),
    },
    "vehicles.initial": {
        "position": Key(
            "vec3",
            "initial position [x, y, z] in {I} (NED, z = -altitude); default the path start",
            "length",
            None,
        ),
        "heading": Key("number", "initial heading; default the path's", "angle", None),
        "flight_path_angle": Key(
            "number",
            "initial flight-path angle; default the path's",
            "angle",
            None,
            ge=-math.pi / 2,
            le=math.pi / 2,
        ),
        "speed": Key("number", "initial speed; default v_d(0)", "speed", None, gt=0.0),
    },
    "path.waypoints": {
        "kind": Key(
            "choice", "'waypoints': smooth interpolant through points", choices=("waypoints",)
        ),
        "points": Key("points", "waypoints [x, y, z] in {I} (NED)", "length", min_items=2),
    },
    "path.bezier": {
        "kind": Key("choice", "'bezier': one Bezier curve", choices=("bezier",)),
        "control_points": Key(
            "points",
            "control points [x, y, z] in {I} (NED); one curve of degree <= 24",
            "length",
            min_items=2,
            max_items=25,
        ),
    },
    "path.segments": {
        "kind": Key(
            "choice",
            "'segments': lines, arcs and helices joined tangentially",
            choices=("segments",),
        ),
        "start": Key("vec3", "start point [x, y, z] in {I} (NED)", "length"),
        "heading": Key("number", "initial heading (from north, positive east)", "angle", 0.0),
        "gamma": Key(
            "number",
            "initial flight-path angle (positive climbing)",
            "angle",
            0.0,
            ge=-math.pi / 2,
            le=math.pi / 2,
        ),
        "segments": Key(
            "tables",
            "[[vehicles.path.segments]] entries, in order",
            min_items=1,
            max_items=1000,
        ),
    },
    "path.csv": {
        "kind": Key("choice", "'csv': sampled points x,y,z per line", choices=("csv",)),
        "file": Key("file", "CSV file relative to the mission file"),
    },
    "segment.line": {
        "kind": Key("choice", "straight segment", choices=("line",)),
        "length": Key("number", "segment length", "length", gt=0.0),
    },
    "segment.arc": {
        "kind": Key(
            "choice", "circular arc about the vertical, optionally climbing", choices=("arc",)
        ),
        "radius": Key("number", "horizontal turn radius", "length", gt=0.0),
        "angle": Key(
            "number",
            "heading change; positive turns right (a full turn or more is a helix)",
            "angle",
            ge=-2 * math.pi,
            le=2 * math.pi,
        ),
        "climb": Key(
            "number",
            "altitude gained over the arc; default keeps the current flight-path angle",
            "length",
            None,
        ),
    },
    "segment.helix": {
        "kind": Key("choice", "helix of whole or fractional turns", choices=("helix",)),
        "radius": Key("number", "helix radius", "length", gt=0.0),
        "turns": Key(
            "number",
            "number of turns; positive turns right",
            "dimensionless",
            ge=-100.0,
            le=100.0,
        ),
        "climb": Key("number", "altitude gained over the helix", "length"),
    },
    "segment.pullup": {
        "kind": Key(
            "choice",
            "arc in the vertical plane changing the flight-path angle",
            choices=("pullup",),
        ),
        "radius": Key("number", "radius of the vertical arc", "length", gt=0.0),
        "gamma": Key(
            "number",
            "flight-path angle at the end of the arc",
            "angle",
            gt=-math.pi / 2,
            lt=math.pi / 2,
        ),
    },
    "speed.constant": {
        "kind": Key(
            "choice",
            "constant desired speed; the path is flown in ell_f / speed, "
            "which must match the vehicle's arrival time",
            choices=("constant",),
        ),
        "speed": Key("number", "desired speed v_d", "speed", gt=0.0),
    },
    "speed.piecewise_linear": {
        "kind": Key(
            "choice",
            "piecewise-linear v_d(t_d); must cover ell_f by the arrival time",
            choices=("piecewise_linear",),
        ),
        "times": Key(
            "numbers",
            "breakpoints t_d, starting at 0, increasing, ending at the arrival time",
            "time",
            ge=0.0,
            min_items=2,
        ),
        "speeds": Key("numbers", "v_d at the breakpoints", "speed", gt=0.0, min_items=2),
    },
    "speed.smooth": {
        "kind": Key(
            "choice",
            "v_d(t_d) through breakpoints with smoothstep transitions (zero "
            "acceleration at each breakpoint); must cover ell_f by the arrival time",
            choices=("smooth",),
        ),
        "times": Key(
            "numbers",
            "breakpoints t_d, starting at 0, increasing, ending at the arrival time",
            "time",
            ge=0.0,
            min_items=2,
        ),
        "speeds": Key("numbers", "v_d at the breakpoints", "speed", gt=0.0, min_items=2),
        "continuity": Key(
            "int", "1: C1 speed (cubic), 2: C2 speed (quintic)", default=2, ge=1, le=2
        ),
    },
    "speed.arrival": {
        "kind": Key(
            "choice",
            "generated: cruise at the constant speed that covers ell_f in "
            "the arrival time, then a smooth transition to final_speed",
            choices=("arrival",),
        ),
        "final_speed": Key("number", "desired speed at arrival", "speed", gt=0.0),
        "transition": Key("number", "duration of the final transition", "time", 10.0, gt=0.0),
        "initial_speed": Key(
            "number", "desired speed at t_d = 0; default the cruise speed", "speed", None, gt=0.0
        ),
        "initial_transition": Key(
            "number",
            "duration of the initial transition (with initial_speed)",
            "time",
            10.0,
            gt=0.0,
        ),
        "continuity": Key(
            "int", "1: C1 speed (cubic), 2: C2 speed (quintic)", default=2, ge=1, le=2
        ),
    },
    "approach": {
        "speed": Key(
            "number", "constant approach speed along the common final path", "speed", gt=0.0
        ),
        "path": Key("table", "the common final path (e.g. the glide slope), as [vehicles.path]"),
    },
    "network": {
        "topologies": Key(
            "tables",
            "list of graphs; each graph is an array of edges [a, b] naming vehicles "
            "by name or 1-based index",
            min_items=1,
        ),
        "T": Key("number", "window T of the PE-like condition (2.14)", "time", gt=0.0),
        "schedule": Key("table", "switching among the topologies, see [network.schedule]"),
        "dropouts": Key("tables", "[[network.dropouts]] intervals without links", default=()),
    },
    "network.schedule.periodic": {
        "kind": Key("choice", "cycle through topologies", choices=("periodic",)),
        "sequence": Key(
            "ints",
            "1-based topology indices in cycle order; default all in order",
            default=None,
            min_items=1,
        ),
        "dwell": Key("number", "time each topology is held", "time", gt=0.0),
    },
    "network.schedule.random": {
        "kind": Key("choice", "random switching", choices=("random",)),
        "period": Key("number", "switching period", "time", gt=0.0),
        "seed": Key("int", "random seed", default=0, ge=0),
        "rule": Key(
            "choice",
            "'uniform' draws any topology; 'no-repeat' never repeats the active one",
            default="no-repeat",
            choices=("uniform", "no-repeat"),
        ),
    },
    "network.schedule.log": {
        "kind": Key("choice", "recorded link log", choices=("log",)),
        "file": Key("file", "log file relative to the mission file"),
    },
    "network.dropouts": {
        "start": Key("number", "start of the dropout", "time", ge=0.0),
        "stop": Key("number", "end of the dropout", "time", gt=0.0),
        "vehicles": Key(
            "names", "vehicles whose links all drop (names or 1-based indices)", min_items=1
        ),
    },
    "gains": {
        "k_ell": Key("number", "path-following gain k_ell (3.1)", "inverse_time", gt=0.0),
        "k_R": Key("number", "attitude gain k_R~ (3.2)", "inverse_time", gt=0.0),
        "d": Key("number", "characteristic distance d (3.2)", "length", gt=0.0),
        "k_P": Key(
            "number",
            "coordination proportional gain k_P (4.4); needed with n >= 2",
            "inverse_time",
            None,
            gt=0.0,
        ),
        "k_I": Key(
            "number",
            "coordination integral gain k_I (4.4); needed with n >= 2",
            "inverse_time2",
            None,
            gt=0.0,
        ),
        "rho_k": Key("number", "rho_k of (4.9)/(4.17)", "dimensionless", 2.0, ge=2.0),
        "k_aw": Key(
            "number", "anti-windup gain k_aw (Sec. 4.4); 0 = none", "inverse_length", 0.0, ge=0.0
        ),
        "aw_bandwidth": Key(
            "number", "a in G_aw(s) = a/(s + a) (Sec. 4.4: 1/(s+1))", "inverse_time", 1.0, gt=0.0
        ),
    },
    "planning": {
        "degree": Key("int", "Bezier degree of every planned path", default=8, ge=6, le=12),
        "arrival_margin": Key(
            "number", "required arrival margin delta W_am of (2.4)/(2.5)", "time", 10.0, ge=0.0
        ),
        "clearance": Key(
            "number", "clearance E of (2.4)/(2.5); default [design].E", "length", None, gt=0.0
        ),
        "smoothness_weight": Key(
            "number",
            "weight w of the smoothness term of the planning cost",
            default=1.0,
            ge=0.0,
            le=1e6,
        ),
        "transition": Key("number", "duration of the final speed transition", "time", 10.0, gt=0.0),
        "initial_transition": Key(
            "number",
            "duration of the initial speed transition (with initial_speed)",
            "time",
            10.0,
            gt=0.0,
        ),
        "grid": Key("int", "constraint grid points per path", default=100, ge=20, le=2000),
        "max_iterations": Key("int", "SLSQP iteration limit", default=400, ge=1, le=100_000),
        "design_margin": Key(
            "number",
            "fraction by which the optimizer tightens every bound",
            default=0.01,
            ge=0.0,
            le=0.2,
        ),
        "torsion_floor": Key(
            "number",
            "fraction f of kappa_max below which the optimizer constrains kappa abs(tau) <= "
            "f kappa_max tau_max instead of abs(tau) <= tau_max; the plan is accepted only "
            "if the feasibility check of fleetcert paths (2.3b) passes",
            default=0.001,
            gt=0.0,
            le=1.0,
        ),
    },
    "design": {
        "c": Key("number", "c of (3.7); Lemma 1 needs 0 < c < 1/sqrt(2)", gt=0.0, lt=_SQRT1_2),
        "c1": Key("number", "c1 of (3.7)", "length", gt=0.0),
        "delta_lambda": Key("number", "delta_lambda of Lemma 2", gt=0.0, lt=1.0),
        "theta_lambda": Key("number", "theta_lambda of Lemma 4", gt=0.0, lt=1.0),
        "E": Key("number", "required clearance E between vehicles (Theorem 1)", "length", gt=0.0),
    },
    "quantizer": {
        "Delta": Key(
            "number", "quantization step Delta of the coordination states (Ch. 5)", "time", gt=0.0
        ),
        "law": Key(
            "choice",
            "which states are quantized: 'partial' (5.1) or 'full' (5.9)",
            default="partial",
            choices=("partial", "full"),
        ),
    },
    "autopilot": {
        "gamma_q": Key(
            "number",
            "pitch-rate tracking bound gamma_q (2.15); absent = not yet measured",
            "angular_rate",
            None,
            ge=0.0,
        ),
        "gamma_r": Key(
            "number",
            "yaw-rate tracking bound gamma_r (2.15); absent = not yet measured",
            "angular_rate",
            None,
            ge=0.0,
        ),
        "gamma_v": Key(
            "number",
            "speed tracking bound gamma_v (2.17); absent = not yet measured",
            "speed",
            None,
            ge=0.0,
        ),
        "rate_limit": Key(
            "number",
            "saturation of q_c, r_c (Secs. 3.3, 4.4: 0.3 rad/s)",
            "angular_rate",
            0.3,
            gt=0.0,
        ),
    },
    "simulation": {
        "t_final": Key(
            "number",
            "simulated time; default t_d_final (last arrival) + 10 s",
            "time",
            None,
            gt=0.0,
        ),
        "dt": Key("number", "integration step", "time", 0.01, gt=0.0),
        "engine": Key(
            "choice",
            "'batch' (numpy engine) or 'fmu' (co-simulation)",
            default="batch",
            choices=("batch", "fmu"),
        ),
    },
}

TOP_LEVEL: dict[str, str] = {
    "mission": "required table",
    "limits": "optional table: fleet-wide defaults of the per-vehicle bounds",
    "vehicles": "required array of tables, one per vehicle",
    "approach": "optional table (sequential missions): common final path and speed",
    "planning": "optional table: options of `fleetcert plan` for a goal file (Sec. 2.2.1)",
    "network": "optional table (required with two or more vehicles)",
    "gains": "required table",
    "design": "optional table",
    "quantizer": "optional table",
    "autopilot": "optional table",
    "simulation": "optional table",
}

DEFAULTS: dict[str, Any] = {
    f"{table}.{name}": key.default
    for table, keys in SCHEMA.items()
    for name, key in keys.items()
    if key.default is not REQUIRED
}
"""Default of every optional key, ``"table.key" -> value`` (``None``: not given)."""

# --------------------------------------------------------------------------------------------
# Dataclasses: one per table
# --------------------------------------------------------------------------------------------

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class MissionInfo:
    """[mission]."""

    name: str
    description: str
    kind: str
    t_d_final: float
    arrival_times: tuple[float, ...] | None
    deconfliction: str


@dataclass(frozen=True)
class Limits:
    """Bounds of one vehicle, (2.3) and (2.12), after [limits] defaults are applied."""

    v_min: float
    v_max: float
    vd_min: float
    vd_max: float
    a_max: float
    kappa_max: float
    tau_max: float
    gamma_min: float
    gamma_max: float


@dataclass(frozen=True)
class InitialState:
    """[vehicles.initial]; ``None`` fields take the value at the start of the path."""

    position: Vec3 | None = None
    heading: float | None = None
    flight_path_angle: float | None = None
    speed: float | None = None


@dataclass(frozen=True)
class Segment:
    """One [[vehicles.path.segments]] entry (line, arc, helix or pullup)."""

    kind: str
    length: float | None = None
    radius: float | None = None
    angle: float | None = None
    turns: float | None = None
    climb: float | None = None
    gamma: float | None = None

    def as_dict(self) -> dict[str, float | str]:
        """The segment in the form taken by ``analysis.paths.path_from_segments``."""
        out: dict[str, float | str] = {"kind": self.kind}
        for name in ("length", "radius", "angle", "turns", "climb", "gamma"):
            value = getattr(self, name)
            if value is not None:
                out[name] = value
        return out


@dataclass(frozen=True)
class PathSpec:
    """[vehicles.path]: ``kind`` selects which of the other fields are set."""

    kind: str
    points: tuple[Vec3, ...] | None = None
    control_points: tuple[Vec3, ...] | None = None
    start: Vec3 | None = None
    heading: float = 0.0
    gamma: float = 0.0
    segments: tuple[Segment, ...] = ()
    file: FilePath | None = None


@dataclass(frozen=True)
class SpeedSpec:
    """[vehicles.speed]: ``kind`` selects which of the other fields are set."""

    kind: str
    speed: float | None = None
    times: tuple[float, ...] | None = None
    speeds: tuple[float, ...] | None = None
    continuity: int = 2
    final_speed: float | None = None
    transition: float | None = None
    initial_speed: float | None = None
    initial_transition: float | None = None


@dataclass(frozen=True)
class BoundarySpec:
    """[vehicles.boundary]: boundary conditions of a path to plan (None: not given)."""

    initial_position: Vec3
    initial_heading: float
    initial_flight_path_angle: float = 0.0
    initial_speed: float | None = None
    final_position: Vec3 | None = None
    final_heading: float | None = None
    final_flight_path_angle: float | None = None
    final_speed: float | None = None


@dataclass(frozen=True)
class Planning:
    """[planning]: options of the trajectory generation (see analysis.planning)."""

    degree: int = 8
    arrival_margin: float = 10.0
    clearance: float | None = None
    smoothness_weight: float = 1.0
    transition: float = 10.0
    initial_transition: float = 10.0
    grid: int = 100
    max_iterations: int = 400
    design_margin: float = 0.01
    torsion_floor: float = 0.001


@dataclass(frozen=True)
class Vehicle:
    """One [[vehicles]] entry; ``index`` is 0-based, ``arrival_time`` is t_di*. A planning goal
    has ``boundary`` and no ``path``/``speed`` (None)."""

    name: str
    index: int
    leader: bool
    virtual: bool
    model: str
    limits: Limits
    initial: InitialState
    path: PathSpec | None
    speed: SpeedSpec | None
    arrival_time: float
    boundary: BoundarySpec | None = None


@dataclass(frozen=True)
class Approach:
    """[approach]: the common final path (e.g. a glide slope) flown at constant speed."""

    speed: float
    path: PathSpec


@dataclass(frozen=True)
class Schedule:
    """[network.schedule]; topology indices are 0-based."""

    kind: str
    sequence: tuple[int, ...] | None = None
    dwell: float | None = None
    period: float | None = None
    seed: int | None = None
    rule: str | None = None
    file: FilePath | None = None


@dataclass(frozen=True)
class Dropout:
    """[[network.dropouts]]: every link of ``vehicles`` (0-based) is lost on [start, stop)."""

    start: float
    stop: float
    vehicles: tuple[int, ...]


@dataclass(frozen=True)
class Network:
    """[network]; edges are 0-based vehicle index pairs."""

    topologies: tuple[tuple[tuple[int, int], ...], ...]
    T: float
    schedule: Schedule
    dropouts: tuple[Dropout, ...] = ()


@dataclass(frozen=True)
class Gains:
    """[gains]."""

    k_ell: float
    k_R: float
    d: float
    k_P: float | None
    k_I: float | None
    rho_k: float
    k_aw: float
    aw_bandwidth: float


@dataclass(frozen=True)
class Design:
    """[design]."""

    c: float
    c1: float
    delta_lambda: float
    theta_lambda: float
    E: float


@dataclass(frozen=True)
class Quantizer:
    """[quantizer]."""

    Delta: float
    law: str


@dataclass(frozen=True)
class Autopilot:
    """[autopilot]; ``None`` bounds are not yet measured."""

    gamma_q: float | None
    gamma_r: float | None
    gamma_v: float | None
    rate_limit: float


@dataclass(frozen=True)
class Simulation:
    """[simulation]."""

    t_final: float
    dt: float
    engine: str


@dataclass(frozen=True)
class Mission:
    """A validated mission file; ``paths``/``profiles`` hold the built objects (vehicle order)."""

    file: FilePath
    info: MissionInfo
    vehicles: tuple[Vehicle, ...]
    gains: Gains
    network: Network | None = None
    approach: Approach | None = None
    design: Design | None = None
    quantizer: Quantizer | None = None
    autopilot: Autopilot = field(default_factory=lambda: Autopilot(None, None, None, 0.3))
    simulation: Simulation | None = None
    planning: Planning | None = None
    paths: tuple[Any, ...] = ()
    profiles: tuple[Any, ...] = ()
    approach_path: Any = None

    @property
    def n(self) -> int:
        return len(self.vehicles)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(v.name for v in self.vehicles)

    @property
    def leaders(self) -> tuple[int, ...]:
        """0-based indices of the leaders."""
        return tuple(v.index for v in self.vehicles if v.leader)

    @property
    def is_goal(self) -> bool:
        """True for a planning goal file (some vehicle has boundary conditions, no path)."""
        return any(v.path is None for v in self.vehicles)


# --------------------------------------------------------------------------------------------
# Reading
# --------------------------------------------------------------------------------------------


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
            raise _mission_error(self.problems)


def _mission_error(problems: list[str]) -> MissionError:
    if len(problems) == 1:
        err = MissionError(problems[0])
    else:
        err = MissionError(f"{len(problems)} problems:\n" + "\n".join(problems))
    err.problems = list(problems)  # type: ignore[attr-defined]
    return err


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
                return ctx.error(where, f"file {value!r} not found (looked for {resolved})")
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
        given = [k for k in ("arrival_times", "arrival_interval") if m[k] is not None]
        if len(given) != 1:
            ctx.error(
                "mission",
                "a sequential mission needs exactly one of arrival_times or "
                f"arrival_interval (got {', '.join(given) or 'neither'})",
            )
    return m


def _path_spec(ctx: _Context, where: str, data: Any, base: FilePath) -> Any:
    p = _kind_table(ctx, where, data, "path", base)
    if p is None or _bad(*p.values()):
        return INVALID
    kind = p["kind"]
    if kind == "waypoints":
        for i in range(1, len(p["points"])):
            if p["points"][i] == p["points"][i - 1]:
                ctx.error(f"{where}.points[{i + 1}]", "repeats the previous waypoint")
        return PathSpec(kind, points=p["points"])
    if kind == "bezier":
        return PathSpec(kind, control_points=p["control_points"])
    if kind == "csv":
        return PathSpec(kind, file=p["file"])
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
        segments.append(Segment(**seg))
    if len(segments) != len(p["segments"]):
        return INVALID
    return PathSpec(
        kind, start=p["start"], heading=p["heading"], gamma=p["gamma"], segments=tuple(segments)
    )


def _speed_spec(ctx: _Context, where: str, data: Any, base: FilePath) -> Any:
    s = _kind_table(ctx, where, data, "speed", base)
    if s is None or _bad(*s.values()):
        return INVALID
    kind = s["kind"]
    if kind == "constant":
        return SpeedSpec(kind, speed=s["speed"])
    if kind == "arrival":
        return SpeedSpec(**s)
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
    return (
        SpeedSpec(kind, times=times, speeds=speeds, continuity=s.get("continuity", 2))
        if ok
        else INVALID
    )


_RESOLVE_LIMITS = tuple(_LIMIT_KEYS)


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
        resolved = {}
        for name in _RESOLVE_LIMITS:
            value = v[name] if v[name] is not None else limits.get(name)
            if value is None and name in ("vd_min", "vd_max"):
                value = resolved.get("v" + name[2:])
            if value is None:
                value = ctx.error(
                    f"{w}.{name}", f"missing ({_LIMIT_KEYS[name].doc}); give it here or in [limits]"
                )
            resolved[name] = value
        _check_limits(ctx, w, resolved)
        v["limits"] = resolved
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
                    f"{w}.model", f"FMU {v['model']!r} not found (looked for {fmu})"
                )
            else:
                v["model"] = str(fmu)
        out.append(v)
    return out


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
            if s.get("sequence") is not None:
                seq = []
                for i, k in enumerate(s["sequence"]):
                    if k > len(net["topologies"] or ()):
                        ctx.error(
                            f"network.schedule.sequence[{i + 1}]",
                            f"topology {k} does not exist ({len(topologies)} topologies)",
                        )
                    seq.append(k - 1)
                s["sequence"] = tuple(seq)
            schedule = Schedule(**s)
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
    for name, cls in (("design", Design), ("quantizer", Quantizer), ("planning", Planning)):
        out[name] = _simple(ctx, name, data[name], cls, base) if name in data else None
    out["autopilot"] = _simple(ctx, "autopilot", data.get("autopilot", {}), Autopilot, base)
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
        )
        for i, v in enumerate(out["vehicles"])
    )
    sim = out["sim"]
    t_final = sim["t_final"] if sim["t_final"] is not None else max(times) + 10.0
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
        simulation=Simulation(t_final, sim["dt"], sim["engine"]),
        planning=out["planning"],
    )


def read_toml(file: FilePath | str) -> dict[str, Any]:
    """Parse a TOML file; unreadable or malformed files raise ``MissionError``."""
    file = FilePath(file)
    try:
        raw = file.read_bytes()
    except OSError as exc:
        raise MissionError(
            f"{file}: cannot read the mission file ({exc.strerror or exc})"
        ) from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise MissionError(f"{file}: not UTF-8 text (byte {exc.start})") from None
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


# --------------------------------------------------------------------------------------------
# Building the Path and SpeedProfile objects
# --------------------------------------------------------------------------------------------


def build_path(spec: PathSpec, name: str) -> Any:
    """The ``analysis.paths.Path`` described by ``spec``."""
    from analysis import paths

    if spec.kind == "waypoints":
        return paths.path_from_waypoints(spec.points, name=name)
    if spec.kind == "bezier":
        return paths.path_from_bezier(spec.control_points, name=name)
    if spec.kind == "csv":
        return paths.path_from_csv(spec.file, name=name)
    return paths.path_from_segments(
        spec.start, spec.heading, spec.gamma, [s.as_dict() for s in spec.segments], name=name
    )


COVER_RTOL = 1e-6
"""Relative tolerance on int v_d = ell_f ((2.4)/(2.5)) and on the arrival time of a profile."""


def build_profile(spec: SpeedSpec, ell_f: float, arrival_time: float) -> Any:
    """The ``analysis.timing.SpeedProfile`` described by ``spec`` for a path of length ell_f
    flown in ``arrival_time`` = t_di*; raises ValueError when the profile does not cover ell_f
    by t_di* (the relation ell_f = int_0^{t_d*} v_d of Sec. 2.2.1)."""
    from analysis import timing

    if spec.kind == "constant":
        t_f = ell_f / spec.speed
        if abs(t_f - arrival_time) > 1e-3 * arrival_time:
            raise ValueError(
                f"a constant {spec.speed:g} m/s flies the {ell_f:.1f} m path in {t_f:.3f} s, but "
                f"the arrival time is {arrival_time:g} s (set mission.t_d_final = {t_f:.3f} or "
                f"speed = {ell_f / arrival_time:.4f})"
            )
        return timing.SpeedProfile.constant(spec.speed, t_final=t_f)
    if spec.kind == "arrival":
        return timing.profile_for_arrival(
            ell_f,
            arrival_time,
            spec.final_speed,
            transition=spec.transition,
            v_initial=spec.initial_speed,
            initial_transition=spec.initial_transition if spec.initial_speed else 0.0,
            continuity=spec.continuity,
        )
    if spec.kind == "piecewise_linear":
        profile = timing.SpeedProfile.piecewise_linear(spec.times, spec.speeds)
    else:
        profile = timing.SpeedProfile.smoothstep(spec.times, spec.speeds, spec.continuity)
    if abs(profile.t_final - arrival_time) > COVER_RTOL * arrival_time:
        raise ValueError(
            f"the last breakpoint is t_d = {profile.t_final:g} s, expected the "
            f"arrival time {arrival_time:g} s"
        )
    if abs(profile.distance - ell_f) > COVER_RTOL * ell_f:
        raise ValueError(
            f"the profile covers int v_d = {profile.distance:.3f} m, but the path is "
            f"ell_f = {ell_f:.3f} m long (Sec. 2.2.1 requires them equal)"
        )
    return profile


def build_mission(mission: Mission) -> Mission:
    """A copy of ``mission`` with ``paths`` and ``profiles`` built; failures are MissionErrors."""
    from analysis.errors import PathError

    problems: list[str] = []
    built_paths: list[Any] = []
    profiles: list[Any] = []
    goals = [v for v in mission.vehicles if v.path is None]
    if goals:
        raise MissionError(
            f"{mission.file}: vehicles[{goals[0].index + 1}].path: missing: this is a planning "
            "goal file ([vehicles.boundary] instead of paths); run `fleetcert plan "
            f"{mission.file} -o planned.toml` first and use the planned mission"
        )
    for v in mission.vehicles:
        w = f"{mission.file}: vehicles[{v.index + 1}]"
        try:
            path = build_path(v.path, v.name)
        except (PathError, ValueError) as exc:
            problems.append(f"{w}.path: {exc}")
            built_paths.append(None)
            profiles.append(None)
            continue
        built_paths.append(path)
        try:
            profiles.append(build_profile(v.speed, path.length, v.arrival_time))
        except ValueError as exc:
            problems.append(f"{w}.speed: {exc}")
            profiles.append(None)
    approach_path = None
    if mission.approach is not None:
        try:
            approach_path = build_path(mission.approach.path, "approach")
        except (PathError, ValueError) as exc:
            problems.append(f"{mission.file}: approach.path: {exc}")
    if problems:
        raise _mission_error(problems)
    return _replace(
        mission, paths=tuple(built_paths), profiles=tuple(profiles), approach_path=approach_path
    )


def _replace(mission: Mission, **changes: Any) -> Mission:
    from dataclasses import replace

    return replace(mission, **changes)


# --------------------------------------------------------------------------------------------
# Documentation
# --------------------------------------------------------------------------------------------


def _default_text(key: Key) -> str:
    if key.default is REQUIRED:
        return "required"
    if key.default is None:
        return "optional"
    if isinstance(key.default, bool):
        return "`true`" if key.default else "`false`"
    if isinstance(key.default, str):
        return f'`"{key.default}"`'
    if isinstance(key.default, tuple):
        return "`[]`"
    return f"`{key.default:g}`"


def schema_markdown() -> str:
    """The key reference of docs/mission-format.md, generated from ``SCHEMA`` and ``DEFAULTS``."""
    lines = ["| table | meaning |", "|---|---|"]
    lines += [f"| `[{k}]` | {v} |" for k, v in TOP_LEVEL.items()]
    for table, keys in SCHEMA.items():
        lines += [
            "",
            f"### `{table}`",
            "",
            "| key | type | unit (SI) | default | range | meaning |",
            "|---|---|---|---|---|---|",
        ]
        for name, key in keys.items():
            unit = (
                DIMENSIONS[key.dim].si
                if key.type in ("number", "numbers", "vec3", "points")
                else ""
            )
            kind = key.type if not key.choices else " \\| ".join(f'`"{c}"`' for c in key.choices)
            lines.append(
                f"| `{name}` | {kind} | {unit} | {_default_text(key)} | "
                f"{key.range_text()} | {key.doc} |"
            )
    return "\n".join(lines) + "\n"


DOCS_MARKER = "<!-- generated from analysis.missions.SCHEMA below this line; do not edit -->"


def update_docs(file: str | FilePath) -> None:
    """Rewrite the generated part of ``file`` (after ``DOCS_MARKER``) from the schema."""
    f = FilePath(file)
    head = f.read_text().split(DOCS_MARKER)[0]
    f.write_text(head + DOCS_MARKER + "\n\n" + schema_markdown())


def _main(argv: Sequence[str]) -> int:
    args = list(argv)
    if args == ["--markdown"]:
        sys.stdout.write(schema_markdown())
        return 0
    if len(args) == 2 and args[0] == "--update-docs":
        update_docs(args[1])
        return 0
    print("usage: python -m analysis.missions --markdown | --update-docs FILE", file=sys.stderr)
    return 2


if __name__ == "__main__":
    raise SystemExit(_main(sys.argv[1:]))


__all__ = [
    "DEFAULTS",
    "SCHEMA",
    "Approach",
    "Autopilot",
    "BoundarySpec",
    "Design",
    "Dropout",
    "Gains",
    "InitialState",
    "Key",
    "Limits",
    "Mission",
    "MissionInfo",
    "Network",
    "PathSpec",
    "Planning",
    "Quantizer",
    "Schedule",
    "Segment",
    "Simulation",
    "SpeedSpec",
    "Vehicle",
    "build_mission",
    "build_path",
    "build_profile",
    "load_mission",
    "parse_mission",
    "read_toml",
    "schema_markdown",
]

"""The mission-file schema as data: ``SCHEMA`` (tables and their keys), ``DEFAULTS``, the
top-level tables, and the key reference of docs/mission-format.md generated from them."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path as FilePath
from typing import Any

from analysis.units import DIMENSIONS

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

MAX_DURATION = 1e5
"""Longest desired mission time accepted, s (about 28 h; the checks sample time every 0.1 s)."""

MAX_PATH_LENGTH = 1e5
"""Longest path accepted, m (100 km; the checks sample paths every 5 m)."""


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

# the keys of [limits], which [vehicles.limits] may override vehicle by vehicle
LIMIT_KEYS: dict[str, Key] = {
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
    "roll_rate_max": Key(
        "number",
        "bound on the roll rate a coordinated turn along the path asks for, "
        "(v_d^3/g) |d(k1, k2)/d ell| (beyond the thesis; checked by `fleetcert paths`); "
        "default 30 deg/s (ROLL_RATE_DEFAULT: half the ~60 deg/s full-aileron roll rate of "
        "a small tactical UAV, so the autopilot keeps authority for disturbances)",
        "angular_rate",
        None,
        gt=0.0,
    ),
}

ROLL_RATE_DEFAULT = math.radians(30.0)
"""Default of [limits].roll_rate_max (rad/s), see its key."""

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
            le=MAX_DURATION,
        ),
        "arrival_times": Key(
            "numbers",
            "sequential only: desired arrival time t_di* of each vehicle, in vehicle order",
            "time",
            None,
            gt=0.0,
            le=MAX_DURATION,
            min_items=1,
        ),
        "arrival_interval": Key(
            "number",
            "sequential only: time between consecutive arrivals (vehicle order), "
            "first arrival at t_d_final; alternative to arrival_times",
            "time",
            None,
            gt=0.0,
            le=MAX_DURATION,
        ),
        "deconfliction": Key(
            "choice",
            "deconfliction in space (paths apart everywhere) or in time (vehicles "
            "apart at equal t_d) (Sec. 2.2.1)",
            default="space",
            choices=("space", "time"),
        ),
    },
    "limits": dict(LIMIT_KEYS),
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
        **LIMIT_KEYS,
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
        "adapter": Key(
            "table",
            "command adapters of the FMU master for a vendor FMU, see [vehicles.adapter] "
            "(Secs. 3.2, 4.3); absent: the FMU follows the interface convention",
            default=None,
        ),
        "parameters": Key(
            "table",
            "FMU parameters set at instantiation: variable name = number (in the FMU's unit)",
            default=None,
        ),
        "mapping": Key(
            "table",
            "a vendor FMU's variables: convention name (q_cmd, r_cmd, v_cmd, x, y, z, vx, vy, "
            "vz, q, r, v, qw..qz or R11..R33) or initial-state parameter (x0, y0, z0, psi0, "
            "gamma0, v0) = variable name, or [variable, unit]; declared units are converted, "
            "unknown units are an error",
            default=None,
        ),
    },
    "vehicles.adapter": {
        "rate_frame": Key(
            "choice",
            "frame of the FMU's rate inputs: 'wind' sends the {W} commands (3.2) as they are, "
            "'body' converts them to body rates through the FMU's attitude and alpha, beta "
            "(Sec. 3.2)",
            default="body",
            choices=("wind", "body"),
        ),
        "speed": Key(
            "choice",
            "what the FMU's speed input is: 'groundspeed' sends the command (4.2) as it is, "
            "'airspeed' converts it through a wind estimate (Sec. 4.3)",
            default="airspeed",
            choices=("groundspeed", "airspeed"),
        ),
        "wind_estimate": Key(
            "choice",
            "wind estimate of the speed adapter: 'fmu' (its wind outputs wind_n/e/d of the "
            "mapping) or 'estimator' (ground velocity minus airspeed along the body x axis)",
            default="estimator",
            choices=("fmu", "estimator"),
        ),
        "attitude": Key(
            "choice",
            "what the FMU's attitude outputs are: 'body' (R_B^I; {W} is built from the ground "
            "velocity) or 'wind' (R_W^I, the convention)",
            default="body",
            choices=("body", "wind"),
        ),
        "secondary_loop": Key(
            "bool",
            "outside Omega_pf (3.7) fly a heading-to-target law, hand back to (3.2) inside "
            "(Sec. 3.2); every switch is logged",
            default=True,
        ),
        "wind": Key(
            "vec3",
            "steady wind [north, east, down] fed to the FMU's wind inputs (wind_n/e/d of the "
            "mapping)",
            "speed",
            default=(0.0, 0.0, 0.0),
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
    "path.bezier_chain": {
        "kind": Key(
            "choice",
            "'bezier_chain': Bezier pieces joined end to end with a continuous tangent",
            choices=("bezier_chain",),
        ),
        "pieces": Key(
            "tables",
            "[[vehicles.path.pieces]] entries, in order, each with control_points",
            min_items=1,
            max_items=1000,
        ),
    },
    "bezier_piece": {
        "control_points": Key(
            "points",
            "control points [x, y, z] in {I} (NED) of one piece, degree <= 24; its first "
            "point is the last point of the previous piece",
            "length",
            min_items=2,
            max_items=25,
        ),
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
        "family": Key(
            "choice",
            "path family: 'bezier' (one Bezier curve per vehicle), 'chain' (planar "
            "turn-climb-turn Bezier pieces, for level end tangents), 'auto' (chain for goals "
            "that change altitude between level ends, falling back to bezier)",
            default="auto",
            choices=("auto", "bezier", "chain"),
        ),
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
    "coordination": {
        "law": Key(
            "choice",
            "coordination law flown: 'pi' (4.4), or the Chapter 6 law of Sec. 6.1.2 with "
            "local estimators (6.1) and 'hybrid' link weights or 'edge' snapping",
            default="pi",
            choices=("pi", "hybrid", "edge"),
        ),
        "k_P_hat": Key(
            "number", "estimator consensus gain k^_P (6.1a)", "inverse_time", 0.1, gt=0.0
        ),
        "k_I_hat": Key(
            "number", "estimator consensus gain k^_I (6.1b)", "inverse_time2", 0.02, gt=0.0
        ),
        "l_P_hat": Key(
            "number", "estimator learning gain l^_P (6.1a)", "inverse_time", 1.0, gt=0.0
        ),
        "l_I_hat": Key(
            "number", "estimator learning gain l^_I (6.1b)", "inverse_time2", 0.1, gt=0.0
        ),
        "T_mu": Key(
            "number",
            "characteristic time T_mu of the link quality mu_ij (Sec. 6.1.2)",
            "time",
            5.0,
            gt=0.0,
        ),
        "mu_min": Key(
            "number", "lower activation threshold mu_min (Sec. 6.2)", default=0.05, ge=0.0, le=1.0
        ),
        "mu_max": Key(
            "number", "upper activation threshold mu_max (Sec. 6.2)", default=0.6, ge=0.0, le=1.0
        ),
        "d_sigma": Key(
            "number",
            "damping d_sigma of the edge-snapping dynamics (Sec. 6.2)",
            "inverse_time",
            4.0,
            gt=0.0,
        ),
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
        "gain_margin_min_db": Key(
            "number",
            "classical requirement on the gain margin of each autopilot channel's loop, in dB "
            "(checked by `fleetcert report`)",
            default=6.0,
            gt=0.0,
        ),
        "phase_margin_min": Key(
            "number",
            "classical requirement on the phase margin of each autopilot channel's loop "
            "(checked by `fleetcert report`); default 45 deg",
            "angle",
            math.radians(45.0),
            gt=0.0,
            lt=math.pi,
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
            "'batch' (compiled batch engine on the built-in model) or 'fmu' (co-simulation); "
            "default 'fmu' when a vehicle names an FMU model, else 'batch'",
            default=None,
            choices=("batch", "fmu"),
        ),
        "transient": Key(
            "number",
            "end of the initial transient: measured tracking bounds are also reported over "
            "t >= transient (the ultimate-boundedness reading of Remark 4); the Sec. 4.4 "
            "errors settle within about 30-40 s",
            "time",
            30.0,
            ge=0.0,
        ),
    },
    "dispersions": {
        "position": Key(
            "number",
            "initial north and east offsets drawn uniformly in [-position, position]",
            "length",
            0.0,
            ge=0.0,
        ),
        "altitude": Key(
            "number",
            "initial altitude offset drawn uniformly in [-altitude, altitude]",
            "length",
            0.0,
            ge=0.0,
        ),
        "heading": Key(
            "number",
            "initial heading offset drawn uniformly in [-heading, heading]",
            "angle",
            0.0,
            ge=0.0,
            le=math.pi,
        ),
        "speed": Key(
            "number",
            "initial speed offset drawn uniformly in [-speed, speed]",
            "speed",
            0.0,
            ge=0.0,
        ),
        "schedule_phase": Key(
            "bool",
            "start a periodic schedule at a phase drawn uniformly over its period",
            default=False,
        ),
        "schedule_seed": Key(
            "bool",
            "give a random schedule a seed of its own in every configuration",
            default=False,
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
    "coordination": "optional table: the coordination law flown (Chapter 6 estimators)",
    "quantizer": "optional table",
    "autopilot": "optional table",
    "simulation": "optional table",
    "dispersions": "optional table: dispersed configurations of `fleetcert simulate --configs`",
}

DEFAULTS: dict[str, Any] = {
    f"{table}.{name}": key.default
    for table, keys in SCHEMA.items()
    for name, key in keys.items()
    if key.default is not REQUIRED
}
"""Default of every optional key, ``"table.key" -> value`` (``None``: not given)."""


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

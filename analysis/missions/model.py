"""The validated mission: one frozen dataclass per table of the schema, and ``Mission``."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path as FilePath
from typing import TYPE_CHECKING, Literal

if TYPE_CHECKING:
    from analysis.paths import Path as PathModel
    from analysis.timing import SpeedProfile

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
    roll_rate_max: float = 0.5235987755982988  # 30 deg/s, schema.ROLL_RATE_DEFAULT


@dataclass(frozen=True)
class InitialState:
    """[vehicles.initial]; ``None`` fields take the value at the start of the path."""

    position: Vec3 | None = None
    heading: float | None = None
    flight_path_angle: float | None = None
    speed: float | None = None


@dataclass(frozen=True)
class LineSegment:
    """[[vehicles.path.segments]] kind 'line'."""

    kind: Literal["line"] = field(default="line", init=False)
    length: float


@dataclass(frozen=True)
class ArcSegment:
    """[[vehicles.path.segments]] kind 'arc'; ``climb`` None keeps the flight-path angle."""

    kind: Literal["arc"] = field(default="arc", init=False)
    radius: float
    angle: float
    climb: float | None = None


@dataclass(frozen=True)
class HelixSegment:
    """[[vehicles.path.segments]] kind 'helix'."""

    kind: Literal["helix"] = field(default="helix", init=False)
    radius: float
    turns: float
    climb: float


@dataclass(frozen=True)
class PullupSegment:
    """[[vehicles.path.segments]] kind 'pullup'."""

    kind: Literal["pullup"] = field(default="pullup", init=False)
    radius: float
    gamma: float


Segment = LineSegment | ArcSegment | HelixSegment | PullupSegment
"""One [[vehicles.path.segments]] entry: one dataclass per ``kind``."""


@dataclass(frozen=True)
class WaypointsPath:
    """[vehicles.path] kind 'waypoints'."""

    kind: Literal["waypoints"] = field(default="waypoints", init=False)
    points: tuple[Vec3, ...]


@dataclass(frozen=True)
class BezierPath:
    """[vehicles.path] kind 'bezier'."""

    kind: Literal["bezier"] = field(default="bezier", init=False)
    control_points: tuple[Vec3, ...]


@dataclass(frozen=True)
class BezierChainPath:
    """[vehicles.path] kind 'bezier_chain': the control points of each piece."""

    kind: Literal["bezier_chain"] = field(default="bezier_chain", init=False)
    pieces: tuple[tuple[Vec3, ...], ...]


@dataclass(frozen=True)
class CsvPath:
    """[vehicles.path] kind 'csv'."""

    kind: Literal["csv"] = field(default="csv", init=False)
    file: FilePath


@dataclass(frozen=True)
class SegmentsPath:
    """[vehicles.path] kind 'segments'."""

    kind: Literal["segments"] = field(default="segments", init=False)
    start: Vec3
    segments: tuple[Segment, ...]
    heading: float = 0.0
    gamma: float = 0.0


PathSpec = WaypointsPath | BezierPath | BezierChainPath | CsvPath | SegmentsPath
"""[vehicles.path]: one dataclass per ``kind``."""


@dataclass(frozen=True)
class ConstantSpeed:
    """[vehicles.speed] kind 'constant'."""

    kind: Literal["constant"] = field(default="constant", init=False)
    speed: float


@dataclass(frozen=True)
class ArrivalSpeed:
    """[vehicles.speed] kind 'arrival': cruise, then a transition to ``final_speed``."""

    kind: Literal["arrival"] = field(default="arrival", init=False)
    final_speed: float
    transition: float
    initial_speed: float | None
    initial_transition: float
    continuity: int = 2


@dataclass(frozen=True)
class PiecewiseLinearSpeed:
    """[vehicles.speed] kind 'piecewise_linear': v_d at breakpoints t_d, linear between."""

    kind: Literal["piecewise_linear"] = field(default="piecewise_linear", init=False)
    times: tuple[float, ...]
    speeds: tuple[float, ...]


@dataclass(frozen=True)
class SmoothSpeed:
    """[vehicles.speed] kind 'smooth': v_d at breakpoints t_d, smoothstep between."""

    kind: Literal["smooth"] = field(default="smooth", init=False)
    times: tuple[float, ...]
    speeds: tuple[float, ...]
    continuity: int = 2


SpeedSpec = ConstantSpeed | ArrivalSpeed | PiecewiseLinearSpeed | SmoothSpeed
"""[vehicles.speed]: one dataclass per ``kind``."""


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
    family: str = "auto"


@dataclass(frozen=True)
class Adapter:
    """[vehicles.adapter]: the FMU master's command adapters for a vendor FMU (Secs. 3.2, 4.3)."""

    rate_frame: str = "body"
    speed: str = "airspeed"
    wind_estimate: str = "estimator"
    attitude: str = "body"
    secondary_loop: bool = True
    wind: tuple[float, float, float] = (0.0, 0.0, 0.0)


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
    mapping: tuple[tuple[str, str, str | None], ...] | None = None  # (name, variable, unit)
    adapter: Adapter | None = None
    parameters: tuple[tuple[str, float], ...] | None = None  # FMU parameters (name, value)


@dataclass(frozen=True)
class Approach:
    """[approach]: the common final path (e.g. a glide slope) flown at constant speed."""

    speed: float
    path: PathSpec


@dataclass(frozen=True)
class PeriodicSchedule:
    """[network.schedule] kind 'periodic'; ``sequence`` (0-based topology indices) None
    cycles through all topologies in order."""

    kind: Literal["periodic"] = field(default="periodic", init=False)
    dwell: float
    sequence: tuple[int, ...] | None = None


@dataclass(frozen=True)
class RandomSchedule:
    """[network.schedule] kind 'random'."""

    kind: Literal["random"] = field(default="random", init=False)
    period: float
    seed: int
    rule: str


@dataclass(frozen=True)
class LogSchedule:
    """[network.schedule] kind 'log': a recorded link log."""

    kind: Literal["log"] = field(default="log", init=False)
    file: FilePath


Schedule = PeriodicSchedule | RandomSchedule | LogSchedule
"""[network.schedule]: one dataclass per ``kind``."""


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
class Coordination:
    """[coordination]: the law flown; Sec. 6.2's gains and settings by default (the thesis
    prints the learning gains as a second k^_P, k^_I: they are l^_P = 1, l^_I = 0.1)."""

    law: str = "pi"
    k_P_hat: float = 0.1
    k_I_hat: float = 0.02
    l_P_hat: float = 1.0
    l_I_hat: float = 0.1
    T_mu: float = 5.0
    mu_min: float = 0.05
    mu_max: float = 0.6
    d_sigma: float = 4.0


@dataclass(frozen=True)
class Quantizer:
    """[quantizer]."""

    Delta: float
    law: str


@dataclass(frozen=True)
class Autopilot:
    """[autopilot]; ``None`` bounds are not yet measured. The margins are the classical
    single-loop requirement the report checks each channel against (dB, rad)."""

    gamma_q: float | None
    gamma_r: float | None
    gamma_v: float | None
    rate_limit: float
    gain_margin_min_db: float = 6.0
    phase_margin_min: float = math.radians(45.0)


@dataclass(frozen=True)
class Simulation:
    """[simulation]."""

    t_final: float
    dt: float
    engine: str
    transient: float = 30.0


@dataclass(frozen=True)
class Dispersions:
    """[dispersions]: half-widths of the uniform draws of ``simulate --configs``."""

    position: float = 0.0
    altitude: float = 0.0
    heading: float = 0.0
    speed: float = 0.0
    schedule_phase: bool = False
    schedule_seed: bool = False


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
    coordination: Coordination = field(default_factory=Coordination)
    autopilot: Autopilot = field(default_factory=lambda: Autopilot(None, None, None, 0.3))
    simulation: Simulation | None = None
    planning: Planning | None = None
    dispersions: Dispersions | None = None
    paths: tuple[PathModel, ...] = ()
    profiles: tuple[SpeedProfile, ...] = ()
    approach_path: PathModel | None = None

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

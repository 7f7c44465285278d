"""The fleet system both engines fly: vehicles, their plants and initial conditions, the
controller set-up and the communication schedule, read from one mission (Sec. 2.2).

The description is data (in the spirit of an SSP system structure): each flying vehicle is a
plant component with the convention interface of ``docs``/models/README.md (inputs q_cmd,
r_cmd, v_cmd; outputs position, attitude of {W}, rates and speed), connected to the one
fleet-wide guidance block; virtual vehicles (Remark 12) have no plant.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path as FilePath

import numpy as np
from numpy.typing import NDArray

from analysis.engines.controller import ControllerSetup
from analysis.engines.tables import FleetTables, build_tables
from analysis.errors import MissionError
from analysis.fmu.build import sha256_file
from analysis.guidance.coordination import ESTIMATORS, QUANTIZERS
from analysis.mission_feasibility import mission_chains
from analysis.missions.model import Mission
from analysis.network import Schedule, flown_schedule

Array = NDArray[np.float64]

CONNECTIONS: tuple[tuple[str, str, str], ...] = (
    ("guidance.q_cmd", "plant.q_cmd", "rad/s"),
    ("guidance.r_cmd", "plant.r_cmd", "rad/s"),
    ("guidance.v_cmd", "plant.v_cmd", "m/s"),
    ("plant.x,y,z", "guidance.position", "m"),
    ("plant.qw,qx,qy,qz", "guidance.R_W_I", "1"),
    ("plant.q,r", "guidance.rates", "rad/s"),
    ("plant.v", "guidance.v", "m/s"),
)
"""Connections of every flying vehicle's plant to the fleet guidance (with units)."""


@dataclass(frozen=True)
class InitialConditions:
    """Initial states of the n vehicles (virtual rows unused): position (n, 3) NED, heading,
    flight-path angle and speed (n,)."""

    position: Array
    heading: Array
    flight_path_angle: Array
    speed: Array


@dataclass(frozen=True)
class Fleet:
    """A mission ready to fly: names in mission order, which vehicles fly and with what model,
    the controller set-up, initial conditions, the schedule and the time grid."""

    mission: Mission
    names: tuple[str, ...]
    models: tuple[str, ...]  # "builtin" or the FMU path (virtual vehicles: "virtual")
    setup: ControllerSetup
    initial: InitialConditions
    schedule: Schedule | None
    dt: float
    t_final: float
    transient: float
    mission_sha256: str
    law: str = "pi"

    @property
    def n(self) -> int:
        return len(self.names)

    @property
    def flying(self) -> NDArray[np.intp]:
        """Indices of the vehicles with an airframe."""
        return np.flatnonzero(~self.setup.virtual)

    @property
    def ticks(self) -> int:
        """Communication steps of dt that cover [0, t_final]."""
        return int(math.ceil(self.t_final / self.dt - 1e-9))


def _initial_conditions(mission: Mission, tables: FleetTables) -> InitialConditions:
    n = mission.n
    pos, psi, gam, spd = np.zeros((n, 3)), np.zeros(n), np.zeros(n), np.zeros(n)
    for i, v in enumerate(mission.vehicles):
        t = tables.frame[i, 0, :, 0]
        ini = v.initial
        pos[i] = ini.position if ini.position is not None else tables.pos[i, 0]
        psi[i] = ini.heading if ini.heading is not None else math.atan2(t[1], t[0])
        gam[i] = (
            ini.flight_path_angle
            if ini.flight_path_angle is not None
            else math.asin(max(-1.0, min(1.0, -t[2])))
        )
        spd[i] = ini.speed if ini.speed is not None else tables.vd[i, 0]
    return InitialConditions(pos, psi, gam, spd)


def resolve_model(mission: Mission, model: str) -> str:
    """'builtin', or the absolute path of the vehicle's FMU (relative to the mission file)."""
    if model == "builtin":
        return model
    path = (FilePath(mission.file).parent / model).resolve()
    if not path.is_file():
        raise MissionError(f"{mission.file}: vehicles.model = {model!r}: no FMU file at {path}")
    return str(path)


LAWS = ("pi", "partial", "full", "hybrid", "edge")
"""Coordination laws a fleet can fly: PI (4.4), partially (5.1) and fully (5.9) quantized,
and the Chapter 6 law with estimators and hybrid or edge-snapping link weights."""


def mission_law(mission: Mission) -> str:
    """The law the mission asks for: [coordination].law, or the [quantizer]'s law (5.1)/(5.9)."""
    if mission.coordination.law != "pi":
        return mission.coordination.law
    return mission.quantizer.law if mission.quantizer is not None else "pi"


def fleet_from_mission(
    mission: Mission, *, dt: float | None = None, law: str | None = None
) -> Fleet:
    """The fleet system of a built mission (``load_mission(..., build=True)``); ``law``
    overrides the coordination law of the mission (one of :data:`LAWS`)."""
    if mission.is_goal:
        raise MissionError(f"{mission.file}: a planning goal file; run `fleetcert plan` first")
    if all(v.virtual for v in mission.vehicles):
        raise MissionError(f"{mission.file}: every vehicle is virtual; nothing flies")
    sim = mission.simulation
    assert sim is not None  # parse_mission always fills [simulation]
    step = sim.dt if dt is None else dt
    paths, profiles = mission_chains(mission)
    parts = [tuple(getattr(p, "parts", (p,))) for p in paths]
    tables = build_tables(parts, profiles)
    n = mission.n
    g = mission.gains
    coordinated = n >= 2
    law = mission_law(mission) if law is None else law
    if law not in LAWS:
        raise MissionError(f"coordination law {law!r}: expected one of {', '.join(LAWS)}")
    if law in ("partial", "full") and mission.quantizer is None:
        raise MissionError(f"{mission.file}: the {law} quantized law needs [quantizer].Delta")
    co = mission.coordination
    setup = ControllerSetup(
        tables=tables,
        k_ell=g.k_ell,
        k_R=g.k_R,
        d=g.d,
        k_P=g.k_P if coordinated and g.k_P is not None else 0.0,
        k_I=g.k_I if coordinated and g.k_I is not None else 0.0,
        k_aw=g.k_aw,
        aw_bandwidth=g.aw_bandwidth,
        rate_limit=mission.autopilot.rate_limit,
        v_min=np.array([v.limits.v_min for v in mission.vehicles]),
        v_max=np.array([v.limits.v_max for v in mission.vehicles]),
        leader=np.array([v.leader for v in mission.vehicles]),
        virtual=np.array([v.virtual for v in mission.vehicles]),
        coordinated=coordinated,
        quantizer=QUANTIZERS.get(law, 0),
        Delta=mission.quantizer.Delta if mission.quantizer is not None else 1.0,
        estimator=ESTIMATORS.get(law, 0),
        estimator_gains=np.array(
            [co.k_P_hat, co.k_I_hat, co.l_P_hat, co.l_I_hat, co.mu_min, co.mu_max, co.d_sigma]
        ),
        T_mu=co.T_mu,
    )
    models = tuple(
        "virtual" if v.virtual else resolve_model(mission, v.model) for v in mission.vehicles
    )
    return Fleet(
        mission=mission,
        names=mission.names,
        models=models,
        setup=setup,
        initial=_initial_conditions(mission, tables),
        schedule=flown_schedule(mission) if coordinated else None,
        dt=float(step),
        t_final=float(sim.t_final),
        transient=float(sim.transient),
        mission_sha256=sha256_file(FilePath(mission.file)),
        law=law,
    )


def fleet_system(fleet: Fleet) -> dict:
    """The system structure flown, as data: one plant component per flying vehicle (its model)
    and the connections of each to the fleet guidance, with units (stored with the results)."""
    return {
        "components": [
            {"name": name, "model": model}
            for name, model in zip(fleet.names, fleet.models, strict=True)
            if model != "virtual"
        ],
        "guidance": {"law": fleet.law, "dt": fleet.dt},
        "connections": [{"from": a, "to": b, "unit": u} for a, b, u in CONNECTIONS],
    }


def with_builtin_models(fleet: Fleet) -> Fleet:
    """The same fleet with every flying vehicle on the built-in model (for the batch engine)."""
    return replace(fleet, models=tuple(m if m == "virtual" else "builtin" for m in fleet.models))

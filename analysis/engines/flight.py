"""The tick loop both engines share: plant outputs -> arrays; the schedule delivers each
vehicle its neighbours' xi; one guidance call for the fleet; commands held over [t_k, t_k+1);
step the plants; record. A failure at t keeps everything recorded up to t.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from analysis.engines.controller import (
    SIGNALS,
    Measurement,
    control_tick,
    initial_controller_state,
    signal_views,
)
from analysis.engines.dispersions import Configurations, topology_ids
from analysis.engines.fleet import Fleet
from analysis.engines.results import ResultsWriter, Signal
from analysis.engines.summary import FlightSummary
from analysis.errors import FleetcertError

Array = NDArray[np.float64]


class Plant(Protocol):
    """The airframes of the flying vehicles, batch shape (B, m); outputs are SI arrays
    ``position`` (B, m, 3), ``R_W_I`` (B, m, 3, 3), ``v``, ``p``, ``q``, ``r`` (B, m)."""

    plant_seconds: float

    def start(self, initial: dict[str, Array]) -> dict[str, Array]: ...

    def step(self, t: float, dt: float, commands: Array) -> dict[str, Array]: ...

    def close(self) -> None: ...


class FlightError(FleetcertError):
    """A flight stopped early; ``t`` is the last time recorded, ``reason`` says why."""

    def __init__(self, t: float, reason: str) -> None:
        super().__init__(f"the flight stopped at t = {t:.6g} s: {reason}")
        self.t = t
        self.reason = reason


VEHICLE_SIGNALS: tuple[Signal, ...] = (
    Signal("position", (3,), "m", "position in {I} (NED)"),
    Signal("R_W_I", (3, 3), "1", "attitude R_W^I of the velocity frame {W}"),
    Signal("v", (), "m/s", "speed"),
    Signal("q", (), "rad/s", "pitch rate in {W}"),
    Signal("r", (), "rad/s", "yaw rate in {W}"),
    Signal("q_c", (), "rad/s", "pitch-rate command (3.2) before saturation"),
    Signal("r_c", (), "rad/s", "yaw-rate command (3.2) before saturation"),
    Signal("v_c", (), "m/s", "speed command (4.2) before saturation"),
    Signal("q_cmd", (), "rad/s", "pitch-rate command sent (saturated at rate_limit)"),
    Signal("r_cmd", (), "rad/s", "yaw-rate command sent (saturated at rate_limit)"),
    Signal("v_cmd", (), "m/s", "speed command sent (saturated to [v_min, v_max])"),
    Signal("ell", (), "m", "virtual-target abscissa along the flown path"),
    Signal("ell_dot", (), "m/s", "rate of progression (3.1)"),
    Signal("target", (3,), "m", "virtual-target position p_d(ell)"),
    Signal("p_F", (3,), "m", "path-following position error in {F}"),
    Signal("e_R", (2,), "1", "attitude error e_R~ (Sec. 2.2.2)"),
    Signal("Psi", (), "1", "attitude error function Psi(R~) (2.8)"),
    Signal("xi", (), "s", "coordination state (2.13)"),
    Signal("xi_dot", (), "1", "rate of the coordination state"),
    Signal("chi_I", (), "1", "integral state of (4.4) (followers)"),
    Signal("u_coord", (), "1", "coordination control u_coord (4.4)"),
    Signal("v_d", (), "m/s", "desired speed v_d(xi)"),
    Signal("q_sat", (), "1", "pitch-rate command saturated", "u1"),
    Signal("r_sat", (), "1", "yaw-rate command saturated", "u1"),
    Signal("v_sat", (), "1", "speed command saturated", "u1"),
)
FLEET_SIGNALS: tuple[Signal, ...] = (
    Signal(
        "graph",
        (),
        "1",
        "active graph: its 0-based index in [network].topologies "
        "(-1: a link set outside the list, e.g. one thinned by a dropout)",
        "i4",
    ),  # fmt: skip
    Signal("mu_hat", (), "1", "QoS estimate (4.29) over the trailing window T"),
)
_PLANT_ONLY = ("v", "q", "r", "q_c", "r_c", "v_c", "q_cmd", "r_cmd", "v_cmd", "p_F", "e_R", "Psi")


@dataclass
class FlightResult:
    """How a flight ended and what it measured."""

    completed: bool
    reason: str
    t_stop: float
    summary: FlightSummary
    timing: dict[str, float] = field(default_factory=dict)


def _plant_initial(fleet: Fleet, cfg: Configurations) -> dict[str, Array]:
    f = fleet.flying
    return {
        "position": cfg.position[:, f],
        "heading": cfg.heading[:, f],
        "flight_path_angle": cfg.flight_path_angle[:, f],
        "speed": cfg.speed[:, f],
    }


def fly(
    fleet: Fleet,
    plant: Plant,
    cfg: Configurations,
    *,
    writer: ResultsWriter | None = None,
    progress: Callable[[float], None] | None = None,
) -> FlightResult:
    """Fly ``fleet`` for every configuration of ``cfg`` on ``plant`` from t = 0 to t_final.

    Records every tick to ``writer`` (if given). A plant failure or an interruption ends the
    flight: the result says ``completed: False`` and why; nothing recorded before is lost.
    """
    setup, n, B = fleet.setup, fleet.n, cfg.count
    fly_idx = fleet.flying
    flying = np.zeros(n, dtype=bool)
    flying[fly_idx] = True
    arrival_ell = np.array([prof_end for prof_end in _arrival_abscissae(fleet)])
    desired = np.array([v.arrival_time for v in fleet.mission.vehicles])
    summary = FlightSummary(arrival_ell, desired, flying, fleet.transient, B, leader=setup.leader)
    state = initial_controller_state(setup, (B, n), fleet.dt)
    Ls, graph_idx = cfg.laplacians, cfg.graph_index
    topo = topology_ids(fleet, Ls) if writer is not None and Ls is not None else None
    mu_hat = cfg.mu_hat
    meas = {
        "position": np.zeros((B, n, 3)),
        "R_W_I": np.tile(np.eye(3), (B, n, 1, 1)),
        "v": np.zeros((B, n)),
        "q": np.zeros((B, n)),
        "r": np.zeros((B, n)),
    }
    dt, K = fleet.dt, fleet.ticks
    cmds, sig_arr = np.empty((B, n, 3)), np.empty((B, n, len(SIGNALS)))
    sig = signal_views(sig_arr)
    zero_L = np.zeros((B, n, n))
    gains = setup.gains(dt)
    all_fly = len(fly_idx) == n
    t_guid = t_other = 0.0
    wall0 = time.perf_counter()
    t, reason, completed = 0.0, "", False
    try:
        out = plant.start(_plant_initial(fleet, cfg))
        for k in range(K + 1):
            t = k * dt
            a = time.perf_counter()
            if all_fly:
                meas = out
            else:
                for key in meas:
                    meas[key][:, fly_idx] = out[key]
            L = Ls[graph_idx[k]] if Ls is not None else zero_L
            g0 = time.perf_counter()
            control_tick(setup, state, Measurement(meas["position"], meas["R_W_I"], meas["v"]),
                         L, dt, out=(cmds, sig_arr), gains=gains)  # fmt: skip
            g1 = time.perf_counter()
            t_guid += g1 - g0
            summary.update(t, sig, meas)
            if writer is not None:
                rec = _vehicle_record(sig, meas, setup)
                fleet_rec = _fleet_record(
                    topo[graph_idx[k]] if topo is not None else -1,
                    mu_hat[k] if mu_hat is not None else np.nan,
                    B,
                )
                if cfg.is_nominal:
                    rec = {key: val[0] for key, val in rec.items()}
                    fleet_rec = {key: val[0] for key, val in fleet_rec.items()}
                writer.append(t, rec, fleet_rec)
            if progress is not None:
                progress(t)
            t_other += time.perf_counter() - a - (g1 - g0)
            if k == K:
                break
            out = plant.step(t, dt, cmds if all_fly else cmds[:, fly_idx])
        completed = True
    except KeyboardInterrupt:
        reason = "interrupted (Ctrl-C)"
    except FleetcertError as exc:
        reason = str(exc)
    finally:
        plant.close()
    wall = time.perf_counter() - wall0
    fmu = plant.plant_seconds
    timing = {
        "wall_s": wall,
        "fmu_s": fmu,
        "guidance_s": t_guid,
        "other_s": max(0.0, wall - fmu - t_guid),
        "real_time_factor": (t / wall) if wall > 0 else float("inf"),
        "ticks": K,
    }
    return FlightResult(completed, reason, t, summary, timing)


def _arrival_abscissae(fleet: Fleet) -> list[float]:
    """The abscissa whose crossing is the arrival: the transition end of a sequential mission
    (the vehicles 'reach the glide slope', Sec. 4.4.2), else the path end."""
    m = fleet.mission
    return [float(p.length) for p in m.paths] if m.paths else list(fleet.setup.tables.length)


def _vehicle_record(sig: dict[str, Array], meas: dict[str, Array], setup: Any) -> dict[str, Array]:
    rec = dict(sig)
    rec.update(meas)
    rec["q_sat"] = np.abs(sig["q_c"]) > setup.rate_limit
    rec["r_sat"] = np.abs(sig["r_c"]) > setup.rate_limit
    rec["v_sat"] = sig["v_cmd"] != sig["v_c"]
    if setup.virtual.any():
        for key in _PLANT_ONLY:
            rec[key] = np.where(
                setup.virtual.reshape((1, -1) + (1,) * (rec[key].ndim - 2)), np.nan, rec[key]
            )
        for key in ("position", "R_W_I"):
            rec[key] = rec[key].copy()
        v = setup.virtual
        rec["position"][:, v] = sig["target"][:, v]
        rec["R_W_I"][:, v] = np.nan
    return {s.name: rec[s.name] for s in VEHICLE_SIGNALS}


def _fleet_record(graph: Any, mu: Any, B: int) -> dict[str, Array]:
    return {
        "graph": np.broadcast_to(np.asarray(graph, dtype=np.int32), (B,)),
        "mu_hat": np.broadcast_to(np.asarray(mu, dtype=float), (B,)),
    }

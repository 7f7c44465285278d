"""The tick loop both engines share: plant outputs -> arrays; the schedule delivers each
vehicle its neighbours' xi; one guidance call for the fleet; commands held over [t_k, t_k+1);
step the plants; record. A failure at t keeps everything recorded up to t.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cache
from typing import Any, Protocol, cast

import numpy as np
from numpy.typing import NDArray

from analysis import interrupts
from analysis.engines.batch import NO_BATCH, step_batch
from analysis.engines.controller import (
    control_tick,
    control_tick_estimating,
    initial_controller_state,
)
from analysis.engines.cosim import NO_FMI2, NO_ISOLATED, step_fmi2, step_isolated
from analysis.engines.dispersions import Configurations, topology_ids
from analysis.engines.fleet import Fleet
from analysis.engines.native import address, call_plant, clock_address, monotonic, plant_callback
from analysis.engines.results import ResultsWriter, Signal
from analysis.engines.signals import SIGNALS, signal_views
from analysis.engines.summary import FlightSummary, summary_tick
from analysis.errors import FleetcertError
from analysis.kernels import kernel

Array = NDArray[np.float64]


class Plant(Protocol):
    """The airframes of the flying vehicles, batch shape (B, m); outputs are SI arrays
    ``position`` (B, m, 3), ``R_W_I`` (B, m, 3, 3), ``v``, ``p``, ``q``, ``r`` (B, m)."""

    plant_seconds: float

    def start(self, initial: dict[str, Array]) -> dict[str, Array]: ...

    def step(self, t: float, dt: float, commands: Array) -> dict[str, Array]: ...

    def close(self) -> None: ...


class CompiledPlant(Plant, Protocol):
    """A plant the compiled tick loop steps itself: ``compiled(dt)`` gives its kind and the
    arguments of its compiled step; ``compiled_finish`` finishes a tick the step handed back
    (code, instance, index): the measurement, or the error the tick ends in."""

    def compiled(self, dt: float) -> tuple[int, tuple | None]: ...

    def compiled_finish(self, err: int, k: int, what: int, t: float) -> dict[str, Array]: ...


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


EXTERNAL, BATCH, FMI2, ISOLATED = 0, 1, 2, 3
"""Plant kinds of the compiled loop: a Python plant behind a C callback, the batch model
(:func:`analysis.engines.batch.step_batch`), in-process FMI 2.0 instances
(:func:`analysis.engines.cosim.step_fmi2`), the instances of one isolated worker
(:func:`analysis.engines.cosim.step_isolated`)."""
EXTERNAL_FAILED = 5
"""The error code of the compiled loop when the Python plant's step raised."""


def fly(
    fleet: Fleet,
    plant: Plant,
    cfg: Configurations,
    *,
    writer: ResultsWriter | None = None,
    progress: Callable[[float], None] | None = None,
    extremes: bool = True,
    compiling: Callable[[], None] | None = None,
) -> FlightResult:
    """Fly ``fleet`` for every configuration of ``cfg`` on ``plant`` from t = 0 to t_final.

    The tick loop is compiled and runs in chunks of ticks; a plant that offers ``compiled()``
    (the batch model, trusted in-process FMI 2.0 FMUs) is stepped inside it, any other plant
    through a C callback into its Python ``step``. Records every tick to ``writer`` (if given).
    A plant failure or an interruption ends the flight: the result says ``completed: False``
    and why; nothing recorded before is lost. ``extremes`` False folds only the coordination
    outcomes into the summary (:class:`analysis.engines.summary.FlightSummary`).

    The tick loop is compiled (or loaded from numba's cache) by a call over no ticks before the
    flight: ``timing["compile_s"]`` is that time, apart from the wall time and the real-time
    factor. ``compiling`` is called if that takes more than ``COMPILE_NOTICE_S`` (a cold
    cache: the terminal can say so while it lasts).
    """
    setup, n, B = fleet.setup, fleet.n, cfg.count
    fly_idx = np.asarray(fleet.flying, dtype=np.intp)
    flying = np.zeros(n, dtype=bool)
    flying[fly_idx] = True
    arrival_ell = np.array(arrival_abscissae(fleet))
    desired = np.array([v.arrival_time for v in fleet.mission.vehicles])
    summary = FlightSummary(arrival_ell, desired, flying, fleet.transient, B, leader=setup.leader,
                            extremes=extremes)  # fmt: skip
    state = initial_controller_state(setup, (B, n), fleet.dt)
    dt, K = fleet.dt, fleet.ticks
    Ls = cfg.laplacians if cfg.laplacians is not None else np.zeros((1, n, n))
    gidx = cfg.graph_index if cfg.laplacians is not None else np.zeros((K + 1, B), np.intp)
    topo = topology_ids(fleet, cfg.laplacians) if writer and cfg.laplacians is not None else None
    meas = (np.zeros((B, n, 3)), np.tile(np.eye(3), (B, n, 1, 1)), np.zeros((B, n)),
            np.zeros((B, n)), np.zeros((B, n)))  # fmt: skip
    cmds, sig = np.zeros((B, n, 3)), np.zeros((B, n, len(SIGNALS)))
    chunk = max(1, min(500, 20000 // (B * n))) if writer is None else 256
    rec = tuple(np.zeros((chunk if writer else 0, *a.shape)) for a in (sig, *meas))
    timing, clock = np.zeros(2), (clock_address(), np.zeros(2, dtype=np.int64))
    args = (setup.compiled(dt), state.arrays(), meas, Ls, cmds, sig, summary.arrays(), rec,
            timing, clock)  # fmt: skip
    wall0, compile_s = time.perf_counter(), 0.0
    t, reason, completed = 0.0, "", False
    failure: list[BaseException] = []

    def external_step(t: float) -> int:
        """The Python plant's step over [t, t + dt), called from the compiled loop."""
        try:
            _measured(plant.step(t, dt, cmds[:, fly_idx]), meas, fly_idx)
        except BaseException as exc:  # re-raised below, once the loop has returned
            failure.append(exc)
            return 1
        return 0

    try:
        _measured(plant.start(_plant_initial(fleet, cfg)), meas, fly_idx)
        compiled = getattr(plant, "compiled", None)
        kind, native = compiled(dt) if compiled is not None else (EXTERNAL, None)
        # only a Python plant is called back; the object lives as long as this frame
        callback = plant_callback(external_step) if kind == EXTERNAL else None
        step_at = address(callback) if callback is not None else 0
        batch_args = native if kind == BATCH else NO_BATCH
        fmi_args = native if kind == FMI2 else NO_FMI2
        isolated_args = native if kind == ISOLATED else NO_ISOLATED
        tick_loop = flight_kernel(kind, setup.estimator != 0)
        loop_args = (*args, gidx, fly_idx, batch_args, fmi_args, isolated_args, step_at)
        compile_s = _compile(tick_loop, K, dt, loop_args, compiling)
        wall0 = time.perf_counter()
        k = 0
        while k <= K:
            stop = min(K + 1, k + chunk)
            done, err, who, what = tick_loop(k, stop, K, dt, *loop_args)
            t = (done - 1) * dt
            if writer is not None:
                _record(writer, fleet, cfg, rec, k, done, dt, topo, gidx)
            if progress is not None:
                progress(t)
            interrupts.check()  # a Ctrl-C whose exception a plant callback swallowed
            if failure:
                raise failure[0]
            if err:
                finished = cast(CompiledPlant, plant).compiled_finish(err, who, what, t)
                _measured(finished, meas, fly_idx)
            k = done
        completed = True
    except KeyboardInterrupt:
        reason = "interrupted (Ctrl-C)"
    except FleetcertError as exc:
        reason = str(exc)
    finally:
        plant.close()
    wall = time.perf_counter() - wall0
    fmu = plant.plant_seconds + timing[0]
    timing_out = {
        "wall_s": wall,
        "fmu_s": fmu,
        "guidance_s": float(timing[1]),
        "other_s": max(0.0, wall - fmu - timing[1]),
        "real_time_factor": (t / wall) if wall > 0 else float("inf"),
        "ticks": K,
        "compile_s": compile_s,
    }
    return FlightResult(completed, reason, t, summary, timing_out)


#: seconds of compiling after which ``fly`` calls its ``compiling`` notice
COMPILE_NOTICE_S = 1.0


def _compile(
    tick_loop: Any, K: int, dt: float, loop_args: tuple, compiling: Callable[[], None] | None
) -> float:
    """Compile (or load) ``tick_loop`` for these arguments by running it over no ticks; the
    seconds it took. ``compiling`` runs on a timer thread if it takes long."""
    timer = threading.Timer(COMPILE_NOTICE_S, compiling) if compiling is not None else None
    start = time.perf_counter()
    if timer is not None:
        timer.daemon = True
        timer.start()
    try:
        tick_loop(0, 0, K, dt, *loop_args)
    finally:
        if timer is not None:
            timer.cancel()
    return time.perf_counter() - start


@cache
def flight_kernel(kind: int, estimating: bool) -> Any:
    """The compiled tick loop for one plant kind (EXTERNAL, BATCH, FMI2 or ISOLATED), with or
    without the Chapter 6 estimators (``control_tick_estimating`` or ``control_tick``).

    Both are constants of the kernel, so a run compiles the step of its own plant and the laws
    it flies only (each variant is cached on disk apart: its closure holds numbers only)."""

    @kernel
    def _flight(k0, k1, K, dt, guidance, state, meas, Ls, cmds, sig, summary, rec, timing, clock,
                gidx, fly, batch, fmi, isolated,
                external):  # pragma: no cover - compiled  # fmt: skip
        """Ticks k0 <= k < k1: guidance, summary, record (row k - k0 of ``rec`` if it has
        rows), then the plant step over [t_k, t_k+1): compiled, or an EXTERNAL plant through
        the C callback at ``external``, which times itself. Returns (next tick, error code,
        instance, variable): code 0 when all went well, EXTERNAL_FAILED when the callback
        failed."""
        for k in range(k0, k1):
            t = k * dt
            c0 = monotonic(clock)
            if estimating:
                control_tick_estimating(guidance, state, meas, Ls, gidx[k], cmds, sig)
            else:
                control_tick(guidance, state, meas, Ls, gidx[k], cmds, sig)
            c1 = monotonic(clock)
            timing[1] += c1 - c0
            summary_tick(t, k == 0, summary, sig, meas)
            if rec[0].shape[0]:
                j = k - k0
                _put(rec[0][j], sig)
                _put(rec[1][j], meas[0])
                _put(rec[2][j], meas[1])
                _put(rec[3][j], meas[2])
                _put(rec[4][j], meas[3])
                _put(rec[5][j], meas[4])
            if k == K:
                return k + 1, 0, 0, 0
            if kind == EXTERNAL:
                if call_plant(external, t):
                    return k + 1, EXTERNAL_FAILED, 0, 0
                continue
            c2 = monotonic(clock)
            err, who, what = 0, 0, 0
            if kind == BATCH:
                step_batch(batch, cmds, meas, fly)
            elif kind == FMI2:
                err, who, what = step_fmi2(fmi, t, dt, cmds, meas, fly)
            else:
                err, who, what = step_isolated(isolated, clock, t, dt, cmds, meas, fly)
            timing[0] += monotonic(clock) - c2
            if err:
                return k + 1, err, who, what
        return k1, 0, 0, 0

    return _flight


@kernel
def _put(dst, src):  # pragma: no cover - compiled
    """dst[...] = src for C-contiguous arrays of one shape (element by element: no broadcasting
    machinery to compile)."""
    d, s = dst.reshape(-1), src.reshape(-1)
    for i in range(s.shape[0]):
        d[i] = s[i]


def _measured(out: dict[str, Array], meas: tuple[Array, ...], fly_idx: NDArray[np.intp]) -> None:
    """Plant outputs (B, m, ...) into the fleet's measurement arrays (B, n, ...)."""
    every = len(fly_idx) == meas[2].shape[1]  # all vehicles fly, in order
    for a, key in zip(meas, ("position", "R_W_I", "v", "q", "r"), strict=True):
        if every:
            np.copyto(a, out[key])
        else:
            a[:, fly_idx] = out[key]


def _record(
    writer: ResultsWriter,
    fleet: Fleet,
    cfg: Configurations,
    rec: tuple[Array, ...],
    k0: int,
    k1: int,
    dt: float,
    topo: Any,
    gidx: NDArray[np.intp],
) -> None:
    """Write the ticks k0 <= k < k1 held in rows 0.. of ``rec``."""
    C, B = k1 - k0, rec[0].shape[1]
    flat = [a[:C].reshape(C * B, *a.shape[2:]) for a in rec]
    sig = signal_views(flat[0])
    meas = dict(zip(("position", "R_W_I", "v", "q", "r"), flat[1:], strict=True))
    flat_rec = _vehicle_record(sig, meas, fleet.setup)
    vehicle = {k: v.reshape(C, B, *v.shape[1:]) for k, v in flat_rec.items()}
    graph = topo[gidx[k0:k1]] if topo is not None else np.full((C, B), -1, np.int32)
    mu = cfg.mu_hat[k0:k1, None] if cfg.mu_hat is not None else np.full((C, 1), np.nan)
    fleet_rec = {"graph": graph.astype(np.int32), "mu_hat": np.broadcast_to(mu, (C, B))}
    if cfg.is_nominal:
        vehicle = {key: val[:, 0] for key, val in vehicle.items()}
        fleet_rec = {key: val[:, 0] for key, val in fleet_rec.items()}
    writer.extend(np.arange(k0, k1) * dt, vehicle, fleet_rec)


def arrival_abscissae(fleet: Fleet) -> list[float]:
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

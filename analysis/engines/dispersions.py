"""Configurations to fly: the nominal one, or N draws from the mission's [dispersions]
(initial position, altitude, heading and speed offsets, schedule phase or random-schedule
seed), deterministic for a seed (``numpy.random.default_rng``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from analysis.engines.fleet import Fleet
from analysis.errors import MissionError
from analysis.network import Schedule, laplacian, qos_estimate, random_schedule

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Configurations:
    """``count`` configurations: initial conditions (count, n, ...), the Laplacian stack and
    the index of the graph active at each tick (ticks + 1, count); mu_hat (4.29) per tick for
    the nominal schedule (None when the configurations fly different schedules)."""

    count: int
    position: Array
    heading: Array
    flight_path_angle: Array
    speed: Array
    laplacians: Array | None
    graph_index: NDArray[np.intp]
    mu_hat: Array | None
    seed: int | None = None

    def subset(self, start: int, stop: int) -> Configurations:
        """Configurations start..stop-1 of this draw (a chunk of a campaign)."""
        if not 0 <= start < stop <= self.count:
            raise ValueError(f"subset [{start}, {stop}) of {self.count} configurations")
        return Configurations(
            stop - start, self.position[start:stop], self.heading[start:stop],
            self.flight_path_angle[start:stop], self.speed[start:stop], self.laplacians,
            self.graph_index[:, start:stop], self.mu_hat, self.seed,
        )  # fmt: skip

    @property
    def is_nominal(self) -> bool:
        """The mission as written (one configuration, nothing drawn)."""
        return self.seed is None


def topology_ids(fleet: Fleet, L: Array) -> NDArray[np.intp]:
    """Index in [network].topologies of each Laplacian of L (-1: a graph outside the set,
    e.g. one thinned by a dropout)."""
    net = fleet.mission.network
    assert net is not None
    topo = [laplacian(fleet.n, edges) for edges in net.topologies]
    ids = [next((j for j, T in enumerate(topo) if np.array_equal(T, Lk)), -1) for Lk in L]
    return np.array(ids, dtype=np.intp)


def _tick_times(fleet: Fleet) -> Array:
    return np.arange(fleet.ticks + 1, dtype=np.float64) * fleet.dt


def _mu_hat(fleet: Fleet, sched: Schedule, t: Array) -> Array:
    """(4.29) at the tick times t >= T (NaN before T, and after the end of a finite log)."""
    net = fleet.mission.network
    assert net is not None
    out = np.full(t.shape, np.nan)
    ok = t >= net.T
    if not sched.periodic:
        ok &= t <= sched.duration
    if ok.any():
        step = max(1, int(round(0.1 / fleet.dt)))  # every 0.1 s, held in between
        idx = np.flatnonzero(ok)
        grid = idx[::step]
        vals = qos_estimate(sched.L, sched.dt, net.T, t[grid], periodic=sched.periodic)
        out[idx] = vals[np.searchsorted(grid, idx, side="right") - 1]
    return out


def nominal(fleet: Fleet) -> Configurations:
    """The mission as written: one configuration."""
    ini = fleet.initial
    t = _tick_times(fleet)
    sched = fleet.schedule
    if sched is None:
        return Configurations(
            1,
            ini.position[None],
            ini.heading[None],
            ini.flight_path_angle[None],
            ini.speed[None],
            None,
            np.zeros((t.size, 1), dtype=np.intp),
            None,
        )
    idx = sched.active(t)[:, None]
    return Configurations(
        1,
        ini.position[None],
        ini.heading[None],
        ini.flight_path_angle[None],
        ini.speed[None],
        sched.L,
        idx,
        _mu_hat(fleet, sched, t),
    )


def draw(
    fleet: Fleet, count: int, seed: int, part: tuple[int, int] | None = None
) -> Configurations:
    """``count`` dispersed configurations of the fleet, drawn from [dispersions]. With
    ``part`` = (start, stop), configurations start..stop-1 of that draw: the same as
    ``draw(fleet, count, seed).subset(start, stop)``, without building the other
    configurations' switching schedules (a chunk of a campaign)."""
    mission = fleet.mission
    disp = mission.dispersions
    if disp is None:
        raise MissionError(f"{mission.file}: --configs needs a [dispersions] table")
    if not (isinstance(count, int) and count >= 1):
        raise MissionError(f"--configs {count!r}: expected a positive number of configurations")
    a, b = (0, count) if part is None else part
    if not 0 <= a < b <= count:
        raise ValueError(f"part [{a}, {b}) of {count} configurations")
    rng = np.random.default_rng(seed)
    n = fleet.n
    ini = fleet.initial

    def uniform(half: float, shape: tuple[int, ...]) -> Array:
        return rng.uniform(-half, half, shape) if half > 0 else np.zeros(shape)

    pos = np.repeat(ini.position[None], count, axis=0)
    pos[..., :2] += uniform(disp.position, (count, n, 2))
    pos[..., 2] += uniform(disp.altitude, (count, n))
    heading = ini.heading + uniform(disp.heading, (count, n))
    speed = ini.speed + uniform(disp.speed, (count, n))
    gam = np.repeat(ini.flight_path_angle[None], count, axis=0)
    pos, heading, speed, gam = pos[a:b], heading[a:b], speed[a:b], gam[a:b]
    m = b - a
    t = _tick_times(fleet)
    sched = fleet.schedule
    if sched is None:
        return Configurations(
            m, pos, heading, gam, speed, None, np.zeros((t.size, m), dtype=np.intp), None, seed
        )
    net = mission.network
    assert net is not None
    s = net.schedule
    if disp.schedule_seed and s.kind == "random":
        horizon = max(fleet.t_final, 2.0 * net.T) + fleet.dt
        graphs = np.stack([laplacian(n, edges) for edges in net.topologies])
        seeds = rng.integers(0, 2**31 - 1, count)[a:b]
        stacks, idx = [], np.empty((t.size, m), dtype=np.intp)
        offset = 0
        for k in range(m):
            sb = random_schedule(graphs, s.period, horizon, int(seeds[k]), rule=s.rule)
            stacks.append(sb.L)
            idx[:, k] = offset + sb.active(t)
            offset += len(sb.L)
        return Configurations(m, pos, heading, gam, speed, np.concatenate(stacks), idx, None, seed)
    if disp.schedule_phase and sched.periodic:
        phase = rng.uniform(0.0, sched.duration, count)[a:b]
        idx = sched.active(t[:, None] + phase[None])
        return Configurations(m, pos, heading, gam, speed, sched.L, idx, None, seed)
    idx = np.repeat(sched.active(t)[:, None], m, axis=1)
    return Configurations(m, pos, heading, gam, speed, sched.L, idx, _mu_hat(fleet, sched, t), seed)

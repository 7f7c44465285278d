"""The flights a report carries by default: the nominal flight and a dispersion campaign.

``fly_nominal`` flies the mission as ``fleetcert simulate`` does (its engine and models) into a
results file; the report certifies with the bounds it measured, beside the certificate on
paper. ``fly_dispersions`` flies the configurations drawn from ``[dispersions]`` in the batch
engine and keeps each configuration's summary. Flights are deterministic, so a report with
flights is reproducible; what identifies a flight is the sha256 of its recorded histories (a
results file also holds wall-clock timings).
"""

from __future__ import annotations

import hashlib
import math
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from analysis.certify.certificate import Certificate
from analysis.certify.conditions import certifying_route
from analysis.engines.dispersions import nominal
from analysis.engines.results import SimulationResults
from analysis.engines.simulate import simulate
from analysis.missions import Mission

#: dispersed configurations of a report by default (``fleetcert report --configs``)
CONFIGS = 256


@dataclass(frozen=True)
class NominalFlight:
    """The nominal flight of a report: where its results are, what flew and the sha256 of its
    histories (set once they are read, ``histories_sha256``)."""

    path: Path
    engine: str
    models: str
    histories_sha256: str = ""


@dataclass(frozen=True)
class DispersedFlights:
    """N dispersed configurations flown in the batch engine: their summaries and draws."""

    count: int
    seed: int
    per_config: list[dict[str, Any]]
    offsets: dict[str, np.ndarray]  # position (N, n, 3), heading (N, n) ... minus the nominal
    names: list[str]
    warnings: list[str]


def histories_sha256(results: SimulationResults) -> str:
    """sha256 of a flight's recorded time histories (time, then every signal of every vehicle
    and of the fleet, in name order): equal for equal flights, whatever the file's timings."""
    h = hashlib.sha256(np.ascontiguousarray(results.time).tobytes())
    for vehicle in sorted(results.vehicle):
        for name in sorted(results.vehicle[vehicle]):
            h.update(f"{vehicle}/{name}".encode())
            h.update(np.ascontiguousarray(results.vehicle[vehicle][name]).tobytes())
    for name in sorted(results.fleet):
        h.update(name.encode())
        h.update(np.ascontiguousarray(results.fleet[name]).tobytes())
    return h.hexdigest()


def models_line(mission: Mission) -> str:
    """The models flown: ``built-in UAV model`` or the FMU files by name."""
    from analysis.report.traceability import mission_fmus

    fmus = sorted({p.name for p in mission_fmus(mission)})
    return ", ".join(fmus) if fmus else "built-in UAV model"


def fly_nominal(mission: Mission, folder: Path) -> NominalFlight:
    """Fly ``mission`` with its own engine and models into ``folder``/nominal.npz."""
    path = folder / "nominal.npz"
    run = simulate(mission, output=path)
    return NominalFlight(path, run.engine, models_line(mission))


def fly_configuration(mission: Mission, count: int, seed: int, k: int, folder: Path) -> Path:
    """Configuration k of the draw (``count``, ``seed``) flown alone in the batch engine, its
    histories recorded into ``folder``/dispersed-k.npz."""
    path = folder / f"dispersed-{k}.npz"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # said once, for the whole draw
        simulate(mission, engine="batch", configs=count, seed=seed, only=k, output=path)
    return path


def fly_dispersions(mission: Mission, count: int, seed: int) -> DispersedFlights:
    """``count`` configurations drawn from [dispersions] with ``seed``, batch engine, summary
    only (no histories are recorded)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        run = simulate(mission, engine="batch", configs=count, seed=seed)
    per = run.result.summary.per_config(run.fleet.names)
    cfg, base = run.configs, nominal(run.fleet)
    flying = list(run.fleet.flying)
    offsets = {
        "position": cfg.position[:, flying] - base.position[:, flying],
        "heading": cfg.heading[:, flying] - base.heading[:, flying],
        "speed": cfg.speed[:, flying] - base.speed[:, flying],
    }
    names = [run.fleet.names[i] for i in flying]
    return DispersedFlights(count, seed, per, offsets, names, [str(w.message) for w in caught])


@dataclass(frozen=True)
class Envelopes:
    """The certified bounds a flight is checked against, from the certificate on paper (the
    route that certifies, else the sharp route when it was computed, else the thesis's)."""

    route: str
    gamma_omega: float
    gamma_v: float
    domain_p_F: float  # c c1: |p_F| on Omega_pf
    v_limits: dict[str, tuple[float, float]]

    @property
    def speed_bounds(self) -> tuple[float, float]:
        """The fleet's speed limits (3.3): the lowest v_min and the highest v_max."""
        return (min(a for a, _ in self.v_limits.values()),
                max(b for _, b in self.v_limits.values()))  # fmt: skip


def envelopes(mission: Mission, paper: Certificate) -> Envelopes:
    q = paper.values
    route = certifying_route(paper.conditions) or (
        "sharp" if math.isfinite(q.get("lambda_pf_sharp", math.nan)) else "thesis"
    )
    if route == "sharp":
        g_om = q.get("gamma_omega_admissible_sharp", math.nan)
        g_v = q.get("gamma_v_admissible_sharp", math.inf if mission.n < 2 else math.nan)
        c, c1 = q.get("c_sharp", math.nan), q.get("c1_sharp", math.nan)
    else:
        design = mission.design
        g_om = q.get("gamma_omega_max", math.nan)
        g_v = q.get("gamma_v_max", math.inf if mission.n < 2 else math.nan)
        c, c1 = (design.c, design.c1) if design is not None else (math.nan, math.nan)
    limits = {v.name: (v.limits.v_min, v.limits.v_max) for v in mission.vehicles if not v.virtual}
    return Envelopes(route, g_om, g_v, c * c1, limits)


@dataclass(frozen=True)
class BoundCheck:
    """One certified bound against one configuration's flight: ``margin`` says how far inside
    it the flight stayed (bound / measured for an upper bound, measured / bound for a lower one:
    > 1 inside; NaN when the bound is unknown); ``text`` is what a report says when it is left."""

    inside: bool
    margin: float
    text: str


def bound_checks(run: dict[str, Any], env: Envelopes) -> list[BoundCheck]:
    """Each certified bound against one configuration's summary ``run``: the admissible
    gamma_omega (3.8) and gamma_v (4.23) over all t, the speed limits (3.3), and |p_F| <= c c1
    of Omega_pf after the transient (not measured: inside)."""

    def ratio(bound: float, measured: float) -> float:
        return bound / measured if measured > 0 else math.inf

    g_om = math.hypot(run["gamma_q"]["all_t"] or 0.0, run["gamma_r"]["all_t"] or 0.0)
    g_v = run["gamma_v"]["all_t"] or 0.0
    lo, hi = run["speed_range"]
    v_lo, v_hi = env.speed_bounds
    p = run["max_p_F_after_transient"]
    return [
        BoundCheck(g_om < env.gamma_omega, ratio(env.gamma_omega, g_om),
                   f"gamma_omega {g_om:.3g} >= {env.gamma_omega:.3g} rad/s"),
        BoundCheck(g_v < env.gamma_v, ratio(env.gamma_v, g_v),
                   f"gamma_v {g_v:.3g} >= {env.gamma_v:.3g} m/s"),
        BoundCheck(v_lo <= lo and hi <= v_hi, min(lo / v_lo, v_hi / hi),
                   f"speed {lo:.4g}-{hi:.4g} m/s outside [{v_lo:g}, {v_hi:g}]"),
        BoundCheck(p is None or p <= env.domain_p_F, ratio(env.domain_p_F, p or 0.0),
                   f"|p_F| {p or 0.0:.3g} m > c c1 = {env.domain_p_F:.3g} m"),
    ]  # fmt: skip


def outside(run: dict[str, Any], env: Envelopes) -> list[str]:
    """The certified bounds (:func:`bound_checks`) one configuration's flight left (empty:
    inside every one)."""
    return [check.text for check in bound_checks(run, env) if not check.inside]


def closest(d: DispersedFlights, env: Envelopes) -> int:
    """The configuration whose flight came closest to a certified bound: the smallest margin
    of :func:`bound_checks` (unknown bounds aside)."""

    def margin(run: dict[str, Any]) -> float:
        known = [c.margin for c in bound_checks(run, env) if not math.isnan(c.margin)]
        return min(known) if known else math.inf

    return min(range(d.count), key=lambda k: margin(d.per_config[k]))

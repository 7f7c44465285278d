"""fleetcert: certify gains, co-simulate fleets and report margins for time-critical
cooperative path following (E. Xargay, *Time-Critical Cooperative Path-Following Control of
Multiple UAVs*).

The library's entry point: everything a Python user needs is importable from ``analysis``.

- ``load_mission(file)``: read and check a mission file (TOML) into a ``Mission``;
- ``certify_mission(mission)``: every certified quantity and condition (a ``Certificate``);
- ``load_goal(file)`` and ``plan(goal)``: cooperative trajectory generation (Sec. 2.2.1);
- ``simulate(mission, engine=..., output=...)``: fly the fleet (a ``SimulationRun``);
- ``examples_dir()``: the bundled example missions and planning goals.

The certification kernels themselves are in ``analysis.certify`` (``path_following_rate``,
``coordination_rate``, ``quantizer_bounds``, ``zero_speed_equilibria``, ...).

Worked example: certify the simultaneous-arrival mission of Section 4.4.1, then fly a single
UAV for 10 s with the batch engine.

>>> import dataclasses
>>> import analysis
>>> mission = analysis.load_mission(analysis.examples_dir() / "simultaneous_arrival.toml")
>>> [v.name for v in mission.vehicles]
['uav1', 'uav2', 'uav3']
>>> certificate = analysis.certify_mission(mission)
>>> certificate.verdict.value  # the thesis's own gains: k_I is not admissible (README)
'FAIL'
>>> print(f"mu = {certificate.values['mu']:.3f}")
mu = 0.300
>>> print(f"prescribed k_I = {certificate.values['k_I_prescribed']:.3e}")
prescribed k_I = 1.234e-03
>>> [c.id for c in certificate.conditions if c.id.startswith("k_I")]
['k_I_admissible']
>>> single = analysis.load_mission(analysis.examples_dir() / "single_uav.toml")
>>> short = dataclasses.replace(
...     single, simulation=dataclasses.replace(single.simulation, t_final=10.0)
... )
>>> run = analysis.simulate(short, engine="batch")
>>> summary = run.summary()
>>> summary["completed"], summary["t_stop"], summary["speed_range"]
(True, 10.0, [20.0, 20.0])

Names are imported on first use, so ``import analysis`` stays light.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

# public name -> module that defines it (imported on first access, PEP 562)
_EXPORTS = {
    "Certificate": "analysis.certify.certificate",
    "certify_mission": "analysis.certify.certificate",
    "Mission": "analysis.missions",
    "load_mission": "analysis.missions",
    "Goal": "analysis.planning",
    "Plan": "analysis.planning",
    "PlanInfeasible": "analysis.planning",
    "load_goal": "analysis.planning",
    "plan": "analysis.planning",
    "planned_mission": "analysis.planning",
    "SimulationRun": "analysis.engines.simulate",
    "simulate": "analysis.engines.simulate",
    "FleetcertError": "analysis.errors",
    "MissionError": "analysis.errors",
    "examples_dir": "analysis.resources",
}

__all__ = [
    "__version__",
    "Certificate",
    "FleetcertError",
    "Goal",
    "Mission",
    "MissionError",
    "Plan",
    "PlanInfeasible",
    "SimulationRun",
    "certify_mission",
    "examples_dir",
    "load_goal",
    "load_mission",
    "plan",
    "planned_mission",
    "simulate",
]

if TYPE_CHECKING:
    from analysis.certify.certificate import Certificate, certify_mission
    from analysis.engines.simulate import SimulationRun, simulate
    from analysis.errors import FleetcertError, MissionError
    from analysis.missions import Mission, load_mission
    from analysis.planning import Goal, Plan, PlanInfeasible, load_goal, plan, planned_mission
    from analysis.resources import examples_dir


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'analysis' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))

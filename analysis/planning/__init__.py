"""Cooperative trajectory generation (Section 2.2.1, problems (2.4)/(2.5)).

``bezier``: Bernstein-form curves and certified derivative bounds; ``goals``: the goal file
([planning] and [vehicles.boundary]) and the planned mission document; ``speeds``: the speed
profile algebra; ``optimize``: the driver (``plan``, the choice of path family, rounds of
tightening); ``bezier_problem`` + ``kernels``: the single-Bézier family; ``chain``: planar
turn-climb-turn pieces for 3D goals; ``precheck``: proven infeasibility; ``verify``: the exact
independent checks; ``result``: ``Plan`` and ``PlanInfeasible``; ``samples``: random 3D goals.
"""

from analysis.planning.goals import (
    Goal,
    goal_from_mission,
    load_goal,
    parse_goal,
    planned_mission,
)
from analysis.planning.kernels import effective_torsion
from analysis.planning.optimize import plan
from analysis.planning.precheck import precheck
from analysis.planning.result import Plan, PlanInfeasible
from analysis.planning.verify import torsion_check, verify

__all__ = [
    "Goal",
    "Plan",
    "PlanInfeasible",
    "effective_torsion",
    "goal_from_mission",
    "load_goal",
    "parse_goal",
    "plan",
    "planned_mission",
    "precheck",
    "torsion_check",
    "verify",
]

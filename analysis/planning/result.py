"""The planner's answers: a verified ``Plan`` or ``PlanInfeasible`` naming the binding
constraint, the vehicle(s), the worst value and the bound in physical units."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from analysis.errors import FleetcertError
from analysis.feasibility import BoundCheck
from analysis.planning.bezier import ControlPoints
from analysis.planning.goals import Goal

Array = np.ndarray


class PlanInfeasible(FleetcertError):
    """No plan for a goal; names the binding constraint, the vehicle(s), the worst value and the
    bound.

    ``proven`` is True when the goal is proven infeasible (``precheck``: message "infeasible
    plan: ..."), False when the optimizer merely found no feasible point (message "no feasible
    plan found (<why>): ..."), which proves nothing about the goal.
    """

    def __init__(
        self,
        constraint: str,
        vehicles: tuple[str, ...],
        worst: float,
        bound: float,
        equation: str,
        detail: str = "",
        *,
        proven: bool = True,
        unit: str = "",
    ) -> None:
        self.constraint = constraint
        self.unit = unit
        self.vehicles = vehicles
        self.worst = worst
        self.bound = bound
        self.equation = equation
        self.proven = proven
        who = ", ".join(vehicles)
        what = f"{constraint} {equation}" if equation else constraint
        scale = 180.0 / math.pi if unit in ("deg", "deg/s") else 1.0
        u = f" {unit}" if unit else ""
        body = f"{what} for {who}: worst value {worst * scale:.6g}{u}, bound {bound * scale:.6g}{u}"
        if proven:
            msg = f"infeasible plan: {body}" + (f"; {detail}" if detail else "")
        else:
            msg = "no feasible plan found" + (f" ({detail})" if detail else "") + f": {body}"
        super().__init__(msg)


@dataclass(frozen=True)
class Plan:
    """A verified plan: per vehicle control points, Path and SpeedProfile; the independent
    checks (all passed), the worst separation and the arrival margin delta w_am."""

    goal: Goal
    control_points: tuple[ControlPoints, ...]
    paths: tuple[Any, ...]
    profiles: tuple[Any, ...]
    checks: tuple[BoundCheck, ...]
    separation: Any
    arrival_margin: float
    objective: float
    iterations: int
    converged: bool
    message: str
    seconds: float
    rounds: int = 1
    names: tuple[str, ...] = field(default=())
    check_vehicles: tuple[tuple[str, ...], ...] = field(default=())  # per check
    family: str = "bezier"

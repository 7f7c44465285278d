"""The verdict of one theorem condition: value, threshold, margin and status, with its equation."""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum


class Status(StrEnum):
    PASS = "PASS"
    FAIL = "FAIL"
    UNKNOWN = "UNKNOWN"  # a solver failed, a re-check failed, or an input is missing


@dataclass(frozen=True)
class Condition:
    """``value <relation> threshold`` for one condition; ``relation`` is "<", "<=", ">" or ">=".

    The margin is the ratio that is > 1 exactly when the condition holds with room to spare:
    threshold/value for upper bounds, value/threshold for lower bounds (both sides negated
    first when the threshold is negative). For "=" it is value/threshold.
    """

    id: str
    description: str
    equation: str
    value: float
    relation: str
    threshold: float
    status: Status
    note: str = ""

    @property
    def margin(self) -> float:
        v, t = self.value, self.threshold
        if not (math.isfinite(v) and math.isfinite(t)):
            return math.nan
        upper = self.relation in ("<", "<=")
        if t < 0.0:  # x >= -b reads -x <= b: the ratio is taken on the positive side
            v, t, upper = -v, -t, not upper
        num, den = (t, v) if upper else (v, t)
        if den == 0.0:
            return math.inf if num > 0 else math.nan
        return num / den


def holds(value: float, relation: str, threshold: float) -> bool:
    """Whether ``value relation threshold``; a non-finite side never holds."""
    if not (math.isfinite(value) and math.isfinite(threshold)):
        return False
    return {
        "<": value < threshold,
        "<=": value <= threshold,
        ">": value > threshold,
        ">=": value >= threshold,
    }[relation]


def check(
    id: str,
    description: str,
    equation: str,
    value: float,
    relation: str,
    threshold: float,
    note: str = "",
) -> Condition:
    """A Condition whose status is PASS when it holds, FAIL otherwise (UNKNOWN if not finite)."""
    if not (math.isfinite(value) and math.isfinite(threshold)):
        status = Status.UNKNOWN
    else:
        status = Status.PASS if holds(value, relation, threshold) else Status.FAIL
    return Condition(
        id, description, equation, float(value), relation, float(threshold), status, note
    )

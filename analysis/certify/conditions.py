"""The verdict of one theorem condition: value, threshold, margin and status, with its equation.

Every condition has a role: a "hypothesis" row is one the certificate's verdict rests on (a
hypothesis of the lemma or theorem it certifies, a feasibility condition, a certificate of the
schedule flown); an "advisory" row is reported for information only and never enters the verdict.

Every condition also has a route: "thesis" (the proof of Appendix C with its closed-form
constants), "sharp" (the same arguments with computed, verified constants; see
``sharp_certificate``) or "both" (a hypothesis both proofs rest on, e.g. the feasibility of the
paths). A route certifies when every hypothesis row of that route and of "both" passes; the
certificate's verdict is PASS when one route certifies. Rows of two routes are never mixed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

RELATIONS = ("<", "<=", ">", ">=", "=")
HYPOTHESIS, ADVISORY = "hypothesis", "advisory"
ROLES = (HYPOTHESIS, ADVISORY)
THESIS, SHARP, BOTH = "thesis", "sharp", "both"
ROUTES = (THESIS, SHARP, BOTH)


class Status(StrEnum):
    PASS = "PASS"
    FAIL = "FAIL"
    UNKNOWN = "UNKNOWN"  # a solver failed, a re-check failed, or an input is missing


@dataclass(frozen=True)
class Condition:
    """``value <relation> threshold`` for one condition, ``relation`` one of ``RELATIONS``.

    "=" means equality within the relative tolerance ``rtol``. The margin is a ratio that is
    > 1 when the condition holds with room to spare, = 1 on the boundary and < 1 when it fails:
    for ``x <= b`` it is b/x (b > 0), x/b (b < 0) or, for b = 0, 1 when x = 0; a lower bound
    ``x >= b`` is read as ``-x <= -b``; for "=" it is ``rtol / |x/b - 1|``. ``role`` is one of
    ``ROLES``: only "hypothesis" rows decide a certificate's verdict. ``route`` is one of
    ``ROUTES``.
    """

    id: str
    description: str
    equation: str
    value: float
    relation: str
    threshold: float
    status: Status
    note: str = ""
    rtol: float = 0.0
    role: str = HYPOTHESIS
    route: str = BOTH

    def __post_init__(self) -> None:
        if self.relation not in RELATIONS:
            raise ValueError(f"relation must be one of {RELATIONS}, got {self.relation!r}")
        if self.role not in ROLES:
            raise ValueError(f"role must be one of {ROLES}, got {self.role!r}")
        if self.route not in ROUTES:
            raise ValueError(f"route must be one of {ROUTES}, got {self.route!r}")

    @property
    def margin(self) -> float:
        return margin(self.value, self.relation, self.threshold, self.rtol)


def margin(value: float, relation: str, threshold: float, rtol: float = 0.0) -> float:
    """The margin ratio of ``value relation threshold`` (see :class:`Condition`)."""
    x, b = float(value), float(threshold)
    if not (math.isfinite(x) and math.isfinite(b)):
        return math.nan
    if relation == "=":
        err = abs(x / b - 1.0) if b != 0.0 else abs(x)
        return math.inf if err == 0.0 else rtol / err
    if relation in (">", ">="):
        x, b = -x, -b
    if b > 0.0:
        return b / x if x > 0.0 else math.inf
    if b < 0.0:
        return x / b if x < 0.0 else 0.0
    return math.inf if x < 0.0 else (1.0 if x == 0.0 else 0.0)


def holds(value: float, relation: str, threshold: float, rtol: float = 0.0) -> bool:
    """Whether ``value relation threshold``; a non-finite side never holds."""
    if relation not in RELATIONS:
        raise ValueError(f"relation must be one of {RELATIONS}, got {relation!r}")
    if not (math.isfinite(value) and math.isfinite(threshold)):
        return False
    if relation == "=":
        scale = abs(threshold) if threshold != 0.0 else 1.0
        return abs(value - threshold) <= rtol * scale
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
    rtol: float = 0.0,
    role: str = HYPOTHESIS,
    route: str = BOTH,
) -> Condition:
    """A Condition whose status is PASS when it holds, FAIL otherwise (UNKNOWN if not finite)."""
    if not (math.isfinite(value) and math.isfinite(threshold)):
        status = Status.UNKNOWN
    else:
        status = Status.PASS if holds(value, relation, threshold, rtol) else Status.FAIL
    return Condition(
        id,
        description,
        equation,
        float(value),
        relation,
        float(threshold),
        status,
        note,
        rtol,
        role,
        route,
    )


def unknown(
    id: str,
    description: str,
    equation: str,
    relation: str,
    note: str,
    role: str = HYPOTHESIS,
    route: str = BOTH,
) -> Condition:
    """A condition that cannot be decided (a missing input, an unmet hypothesis)."""
    return Condition(
        id,
        description,
        equation,
        math.nan,
        relation,
        math.nan,
        Status.UNKNOWN,
        note,
        role=role,
        route=route,
    )


def route_verdicts(conditions: list[Condition]) -> dict[str, Status]:
    """The verdict of each route that has rows of its own ("thesis", "sharp"), from its rows and
    the "both" rows; with no route rows at all, {"both": verdict of every row}."""
    routes = [r for r in (THESIS, SHARP) if any(c.route == r for c in conditions)]
    if not routes:
        return {BOTH: route_verdict(conditions, BOTH)}
    return {r: route_verdict(conditions, r) for r in routes}


def route_rows(conditions: list[Condition], route: str) -> list[Condition]:
    """The rows a route rests on: its own and those of "both"."""
    return [c for c in conditions if c.route in (route, BOTH)]


def route_verdict(conditions: list[Condition], route: str) -> Status:
    """PASS when every hypothesis row of ``route`` and of "both" passes, FAIL when one fails,
    UNKNOWN otherwise (no hypothesis row at all is UNKNOWN). Advisory rows never enter."""
    return _verdict(route_rows(conditions, route))


def verdict(conditions: list[Condition]) -> Status:
    """PASS when one route certifies (``route_verdicts``); otherwise FAIL when a route fails
    (one of its hypotheses is violated), UNKNOWN when every route is undecided.

    Within a route, advisory rows never enter: an advisory FAIL does not fail the verdict, and
    an advisory PASS cannot make it PASS. No hypothesis row at all is UNKNOWN.
    """
    verdicts = set(route_verdicts(conditions).values())
    if Status.PASS in verdicts:
        return Status.PASS
    if Status.FAIL in verdicts:
        return Status.FAIL
    return Status.UNKNOWN


def certifying_route(conditions: list[Condition]) -> str | None:
    """The route that certifies (the thesis's first), or None."""
    for route, status in route_verdicts(conditions).items():
        if status is Status.PASS:
            return route
    return None


def _verdict(conditions: list[Condition]) -> Status:
    statuses = {c.status for c in conditions if c.role == HYPOTHESIS}
    if Status.FAIL in statuses:
        return Status.FAIL
    if not statuses or Status.UNKNOWN in statuses:
        return Status.UNKNOWN
    return Status.PASS

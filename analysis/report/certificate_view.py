"""The certificate as the report shows it: conditions grouped by lemma or theorem, each with its
equation in Typst math, and the front-page summary (verdict, failing and unknown rows, smallest
margin). Every number is the certificate's own, formatted by :func:`format_number`.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any

from analysis.certify.certificate import Certificate
from analysis.certify.conditions import (
    HYPOTHESIS,
    Condition,
    Status,
    certifying_route,
    route_rows,
    route_verdicts,
)
from analysis.report.formatting import RELATION_SYMBOLS, format_number

#: verdict of the certificate -> the word on the front page
VERDICT_WORDS = {
    Status.PASS: "CERTIFIED",
    Status.FAIL: "NOT CERTIFIED",
    Status.UNKNOWN: "UNKNOWN",
}

#: (title, base ids) in the order of the thesis; a row whose id is in no group goes last
GROUPS: tuple[tuple[str, tuple[str, ...]], ...] = (
    (
        "Lemmas 1-2 (Chapter 3): path following of one vehicle",
        ("design_constraint", "initial_domain", "rate_tracking", "speed_min", "speed_max",
         "rate_verified_sharp", "initial_domain_sharp", "rate_tracking_sharp",
         "speed_min_sharp", "speed_max_sharp"),
    ),
    ("Theorem 1 (Chapter 4): path following of the fleet", ("d_lower_bound", "c1_upper_bound",
                                                            "c2_positive", "c1_upper_bound_sharp",
                                                            "c2_positive_sharp")),
    (
        "Theorem 2 (Chapter 4): time coordination",
        ("pe_condition", "k_I_admissible", "speed_tracking", "initial_coordination",
         "time_deconfliction", "speed_command_jump", "speed_command_jump_measured",
         "speed_tracking_sharp", "time_deconfliction_sharp"),
    ),
    ("Flown schedule (4.7)-(4.8): exact certificate", ("flown_schedule_rate",
                                                       "flown_schedule_rate_sdp")),
    ("Lemmas 5-6 (Chapter 5): quantized coordination", ("quantizer_topology",
                                                        "quantizer_partial", "quantizer_full")),
)  # fmt: skip
FEASIBILITY_GROUP = "Feasibility and clearance (2.3)-(2.5)"

#: base id -> the condition in Typst math (the thesis's notation)
EQUATIONS = {
    "design_constraint": "k_R tilde(k)_ell > v_max^2 / (c_1^2 (1 - 2c^2)^2)",
    "initial_domain": "Psi(tilde(R)(0)) + |p_F (0)|^2 / c_1^2 <= c^2",
    "rate_tracking": "gamma_omega = sqrt(gamma_q^2 + gamma_r^2) < macron(gamma)_omega",
    "speed_min": "v(t) >= v_min",
    "speed_max": "v(t) <= v_max",
    "d_lower_bound": "d > (2 sqrt(1 - c^2) thin c thin c_1) / (1 - 2c^2)",
    "c1_upper_bound": "c_1 < E / (2c)",
    "c2_positive": "w_1 dot t >= c_2 > 0",
    "pe_condition": "1/n 1/T integral_t^(t+T) Q L(tau) Q^top dif tau >= mu I, quad mu > 0",
    "k_I_admissible": "rho'_k >= 2",
    "speed_tracking": "gamma_v < macron(gamma)_v",
    "initial_coordination": "|zeta(0)| <= macron(zeta)_0",
    "time_deconfliction": "|zeta(0)| < macron(zeta)_0^E",
    "speed_command_jump": "Delta v_c < gamma_v",
    "flown_schedule_rate": 'lambda_(c d)^"flown" > 0',
    "flown_schedule_rate_sdp": 'lambda_(c d)^"flown" > 0',
    "quantizer_topology": '"network hypothesis" = 1',
    "quantizer_partial": "Delta < (2 n_l) / ((3n - 2n_l)(n - 1) k_P)",
    "quantizer_full": "Delta < 1 / (2 (n - n_l) k_P)",
    "curvature_kappa": "|kappa| <= kappa_max",
    "torsion_tau": "|tau| <= tau_max",
    "flight_path_angle_gamma_min": "gamma >= gamma_min",
    "flight_path_angle_gamma_max": "gamma <= gamma_max",
    "arrival_speed_ell_f_t_d_min": "ell_f / t_d^* >= v_min",
    "arrival_speed_ell_f_t_d_max": "ell_f / t_d^* <= v_max",
    "minimum_desired_speed": "v_d >= v_min",
    "maximum_desired_speed": "v_d <= v_max",
    "maximum_desired_acceleration": "|dot(v)_d| <= a_max",
    "clearance": "min_(i != j) |p_(d,i) - p_(d,j)| >= E",
    "roll_rate_v_d_3_g_d_k1_k2_dl": "v_d^3 / g thin lr(|(dif (k_1, k_2)) / (dif ell)|) <= p_max",
    "rate_verified_sharp": "inf_(Omega_(p f)) -dot(V)_(p f) / (2 V_(p f)) = lambda_(p f) > 0",
    "initial_domain_sharp": "Psi(tilde(R)(0)) + |p_F (0)|^2 / c_1^2 <= c^2",
    "rate_tracking_sharp": "gamma_omega < 2 c lambda_(p f)",
    "speed_min_sharp": "v(t) >= v_min",
    "speed_max_sharp": "v(t) <= v_max",
    "c1_upper_bound_sharp": "c_1 < E / (2c)",
    "c2_positive_sharp": "min_(Omega_(p f)) w_1 dot t = c_2 > 0",
    "speed_tracking_sharp": "gamma_v < macron(gamma)_v",
    "time_deconfliction_sharp": "2 c c_1 + v_(d,max) |xi_i - xi_j| < E",
}

#: the longest reason shown on the front page; the certificate section has the whole note
FRONT_REASON = 110

#: the longest equation reference shown in its table column; longer text goes to a note
REF_WIDTH = 16


def base_id(condition_id: str) -> str:
    """``speed_min[uav1]`` -> ``speed_min``."""
    return re.sub(r"\[.*\]$", "", condition_id)


def group_of(c: Condition) -> str:
    """The lemma or theorem a condition belongs to."""
    b = base_id(c.id)
    for title, ids in GROUPS:
        if b in ids:
            return title
    return FEASIBILITY_GROUP


def reason(c: Condition) -> str:
    """One line saying why a condition is not met: its note, or the relation that fails."""
    if c.note:
        return c.note.split("; ")[0] if len(c.note) > 160 else c.note
    rel = RELATION_SYMBOLS[c.relation]
    return (
        f"{format_number(c.value)} {rel} {format_number(c.threshold)} does not hold"
        if c.status is Status.FAIL
        else "cannot be decided"
    )


def _clipped(text: str) -> str:
    return text if len(text) <= FRONT_REASON else text[: FRONT_REASON - 1].rstrip() + "…"


def short_reference(equation: str) -> tuple[str, str]:
    """An equation reference that fits its column, and the text moved to a note:
    ``(beyond 2.3; excludes 4 curvature jumps)`` -> ``(beyond 2.3)``, ``excludes 4 ...``."""
    if len(equation) <= REF_WIDTH:
        return equation, ""
    head, _, rest = equation.partition("; ")
    if rest and head.startswith("(") and rest.endswith(")") and len(head) < REF_WIDTH:
        return head + ")", rest[:-1]
    return "see note", equation


def row(c: Condition) -> dict[str, Any]:
    """One condition as the template reads it (numbers already formatted); ``remark`` is the
    note under the table: the part of a long reference that does not fit its column and, for a
    row not met, the condition's note."""
    ref, ref_note = short_reference(c.equation)
    remark = "; ".join(t for t in (ref_note, c.note if c.status is not Status.PASS else "") if t)
    return {
        "id": c.id,
        "description": c.description,
        "math": EQUATIONS.get(base_id(c.id), ""),
        "equation": ref,
        "remark": remark,
        "value": format_number(c.value),
        "relation": RELATION_SYMBOLS[c.relation],
        "threshold": format_number(c.threshold),
        "margin": format_number(c.margin),
        "status": c.status.value,
        "role": c.role,
        "route": c.route,
    }


@dataclass(frozen=True)
class Smallest:
    """The hypothesis row with the smallest finite margin."""

    id: str
    margin: float
    equation: str
    group: str


def smallest_margin(cert: Certificate, route: str | None = None) -> Smallest | None:
    """Among hypothesis rows with a finite margin (of ``route`` and "both", if given), the
    smallest (first in order on ties)."""
    best: Condition | None = None
    rows = cert.conditions if route is None else route_rows(cert.conditions, route)
    for c in rows:
        if c.role == HYPOTHESIS and math.isfinite(c.margin):
            if best is None or c.margin < best.margin:
                best = c
    if best is None:
        return None
    return Smallest(best.id, best.margin, short_reference(best.equation)[0], group_of(best))


def merged(rows: list[Condition]) -> list[dict[str, str]]:
    """Front-page lines: rows with the same route, role and reason in one line, ids joined."""
    lines: dict[tuple[str, str, str], dict[str, str]] = {}
    refs: dict[tuple[str, str, str], list[str]] = {}
    for c in rows:
        key = (c.route, c.role, reason(c))
        ref = short_reference(c.equation)[0]
        if key not in lines:
            lines[key] = {"id": c.id, "equation": ref, "role": c.role, "route": c.route,
                          "reason": _clipped(key[2])}  # fmt: skip
            refs[key] = [ref]
            continue
        lines[key]["id"] += ", " + c.id
        if ref not in refs[key]:
            refs[key].append(ref)
            lines[key]["equation"] += "; " + ref
    return list(lines.values())


def certificate_view(cert: Certificate) -> dict[str, Any]:
    """Verdict, front-page lists and grouped rows of a certificate, ready for the template."""
    groups: dict[str, list[dict[str, Any]]] = {t: [] for t, _ in GROUPS}
    groups[FEASIBILITY_GROUP] = []
    for c in cert.conditions:
        groups[group_of(c)].append(row(c))
    route = certifying_route(cert.conditions)
    not_met = [c for c in cert.conditions if c.status is not Status.PASS]
    decisive = not_met if route is None else route_rows(not_met, route)
    small = smallest_margin(cert, route)

    def listed(status: Status) -> list[dict[str, str]]:
        return merged([c for c in decisive if c.status is status])

    def route_line(route: str, status: Status) -> dict[str, Any]:
        rows = [c for c in route_rows(cert.conditions, route) if c.role == HYPOTHESIS]
        return {
            "route": route,
            "verdict": status.value,
            "word": VERDICT_WORDS[status],
            "hypotheses": len(rows),
            "not_met": sum(c.status is not Status.PASS for c in rows),
        }

    return {
        "verdict": cert.verdict.value,
        "verdict_word": VERDICT_WORDS[cert.verdict],
        "routes": [route_line(r, st) for r, st in route_verdicts(cert.conditions).items()],
        "certifying_route": route,
        "other_routes": merged([c for c in not_met if c not in decisive]),
        "hypotheses": sum(c.role == HYPOTHESIS for c in cert.conditions),
        "conditions": len(cert.conditions),
        "failed": listed(Status.FAIL),
        "unknown": listed(Status.UNKNOWN),
        "smallest": None
        if small is None
        else {
            "id": small.id,
            "margin": format_number(small.margin),
            "equation": small.equation,
            "group": small.group,
        },
        "groups": [{"title": t, "rows": r} for t, r in groups.items() if r],
        "notes": list(cert.notes),
    }

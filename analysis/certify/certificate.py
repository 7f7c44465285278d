"""The certificate of a mission: every certified quantity and every condition of the thesis.

``certify_mission`` evaluates, for the gains, fleet, paths, network and autopilot bounds of a
mission file, the hypotheses of Lemmas 1-2 and Theorems 1-2 (Chapters 3-4), the PE condition
(2.14), the quantizer bounds of Chapter 5, the feasibility and clearance conditions (2.3)-(2.5),
and the certificate of the schedule actually flown (see ``coordination_certificate``). Each
condition carries its value, threshold, margin, status and equation; the verdict is PASS only
when every condition passes.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from analysis.certify import path_following as pf
from analysis.certify.conditions import Condition, Status, check, unknown
from analysis.certify.coordination_certificate import coordination_conditions, flying
from analysis.errors import MissionError
from analysis.feasibility import BoundCheck
from analysis.guidance.path_following import path_following_errors, velocity_frame
from analysis.mission_feasibility import mission_feasibility
from analysis.missions import Mission


@dataclass(frozen=True)
class Certificate:
    """Quantities (name -> value) and conditions of one mission, with the overall verdict."""

    mission: str
    quantities: dict[str, float]
    conditions: list[Condition]
    notes: list[str] = field(default_factory=list)

    @property
    def verdict(self) -> Status:
        statuses = {c.status for c in self.conditions}
        if not self.conditions or Status.UNKNOWN in statuses:
            return Status.UNKNOWN if Status.FAIL not in statuses else Status.FAIL
        return Status.FAIL if Status.FAIL in statuses else Status.PASS

    def as_dict(self) -> dict[str, Any]:
        return {
            "mission": self.mission,
            "verdict": self.verdict.value,
            "quantities": {k: _json_number(v) for k, v in self.quantities.items()},
            "conditions": [
                {
                    "id": c.id,
                    "description": c.description,
                    "equation": c.equation,
                    "value": _json_number(c.value),
                    "relation": c.relation,
                    "threshold": _json_number(c.threshold),
                    "margin": _json_number(c.margin),
                    "status": c.status.value,
                    "note": c.note,
                }
                for c in self.conditions
            ],
            "notes": self.notes,
        }


def _json_number(x: float) -> float | str | None:
    x = float(x)
    if math.isnan(x):
        return None
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return x


def _slug(name: str) -> str:
    return re.sub(r"[^a-z0-9]+", "_", name.lower()).strip("_")


def _from_bound(id: str, b: BoundCheck) -> Condition:
    relation = "<=" if b.kind == "upper" else ">="
    note = f"worst at {b.where_name} = {b.where:.6g}"
    return check(id, b.name, b.equation, b.worst, relation, b.bound, note)


def _initial_domain(mission: Mission, c: float, c1: float) -> list[Condition]:
    """(4.18)/(4.24): each vehicle starts in Omega_pf (3.7) of its virtual target at ell = 0."""
    out = []
    for v, path in zip(mission.vehicles, mission.paths, strict=True):
        if v.virtual:
            continue
        ini = v.initial
        p0 = path.position(0.0)
        position = np.asarray(ini.position if ini.position is not None else p0, dtype=float)
        heading, gamma = ini.heading, ini.flight_path_angle
        t0 = path.tangent(0.0)
        if heading is None:
            heading = math.atan2(t0[1], t0[0])
        if gamma is None:
            gamma = math.asin(-float(np.clip(t0[2], -1.0, 1.0)))
        p_F, R_tilde = path_following_errors(
            position, velocity_frame(heading, gamma), p0, path.frame(0.0), mission.gains.d
        )
        V = float(pf.pf_lyapunov(p_F, R_tilde, c1))
        out.append(
            check(
                f"initial_domain[{v.name}]",
                f"{v.name} starts in Omega_pf: Psi + |p_F|^2/c1^2 <= c^2",
                "(3.7), (4.18)",
                V,
                "<=",
                c * c,
                f"|p_F(0)| = {float(np.linalg.norm(p_F)):.3g} m",
            )
        )
    return out


def _feasibility(mission: Mission) -> list[Condition]:
    """(2.3) per vehicle and for the approach path, and the clearance of (2.4) or (2.5) over the
    whole mission (transition then approach path), exactly as `fleetcert paths` checks them."""
    rep = mission_feasibility(mission)
    out: list[Condition] = []
    for v in rep.vehicles:
        out += [_from_bound(f"{_slug(b.name)}[{v.name}]", b) for b in v.checks]
    out += [_from_bound(f"{_slug(b.name)}[approach]", b) for b in rep.approach]
    if rep.clearance_check is not None:
        out.append(_from_bound("clearance", rep.clearance_check))
    return out


def certify_mission(mission: Mission) -> Certificate:
    """Every certified quantity and condition of Lemmas 1-2, Theorems 1-2 and Chapter 5."""
    g, design, ap = mission.gains, mission.design, mission.autopilot
    if design is None:
        raise MissionError(f"{mission.file}: [design] (c, c1, delta_lambda, ...) is needed")
    if not flying(mission):
        raise MissionError(
            f"{mission.file}: vehicles: every vehicle is virtual; at least one vehicle with an "
            "airframe is needed to certify"
        )
    c, c1, E = design.c, design.c1, design.E
    q: dict[str, float] = {}
    conds: list[Condition] = []
    notes: list[str] = []

    # --- path following: Lemma 1, Lemma 2, Theorem 1 (4.16) ----------------------------------
    lam_pf_all = []
    real = flying(mission)
    for v in real:
        lim = v.limits
        lhs, rhs = pf.path_following_design_margin(g.k_ell, g.k_R, g.d, c, c1, lim.v_min, lim.v_max)
        conds.append(
            check(
                f"design_constraint[{v.name}]",
                "k_R k~_ell > v_max^2 / (c1^2 (1 - 2c^2)^2)",
                "(3.4), (4.16)",
                lhs,
                ">",
                rhs,
            )
        )
        if lhs > rhs:
            lam_pf_all.append(
                pf.path_following_rate(g.k_ell, g.k_R, g.d, c, c1, lim.v_min, lim.v_max)
            )
    lam_pf = min(lam_pf_all) if len(lam_pf_all) == len(real) else math.nan
    q["lambda_pf"] = lam_pf
    conds.append(
        check(
            "d_lower_bound",
            "d > 2 (1-c^2)^(1/2) c c1 / (1 - 2c^2)",
            "(4.16)",
            g.d,
            ">",
            pf.theorem1_d_lower_bound(c, c1),
        )
    )
    if mission.info.deconfliction == "space":
        conds.append(
            check(
                "c1_upper_bound",
                "c1 < E / (2c) (spatially deconflicted paths)",
                "Theorem 1",
                c1,
                "<",
                pf.theorem1_c1_upper_bound(E, c),
            )
        )
    c2 = pf.alignment_bound_c2(g.d, c, c1)
    q["c2"] = c2
    conds.append(
        check("c2_positive", "w1 . t >= c2 > 0 inside Omega_pf", "(4.1), (C.37)", c2, ">", 0.0)
    )
    conds += _initial_domain(mission, c, c1)

    gamma_omega_max = (
        pf.max_rate_tracking_error(lam_pf, c, design.delta_lambda) if lam_pf > 0 else math.nan
    )
    q["gamma_omega_max"] = gamma_omega_max
    if ap.gamma_q is None or ap.gamma_r is None:
        conds.append(
            unknown(
                "rate_tracking",
                "gamma_omega = (gamma_q^2 + gamma_r^2)^(1/2)",
                "(3.8), (4.22)",
                "<",
                "autopilot gamma_q, gamma_r not given",
            )
        )
    else:
        gamma_omega = pf.rate_tracking_error(ap.gamma_q, ap.gamma_r)
        q["gamma_omega"] = gamma_omega
        conds.append(
            check(
                "rate_tracking",
                "gamma_omega = (gamma_q^2 + gamma_r^2)^(1/2)",
                "(3.8), (4.22)",
                gamma_omega,
                "<",
                gamma_omega_max,
            )
        )
        if lam_pf > 0:
            e_R, p_F = pf.pf_ultimate_bounds(gamma_omega, lam_pf, c, c1, design.delta_lambda)
            q["ultimate_e_R"], q["ultimate_p_F"] = e_R, p_F

    if mission.network is not None and mission.n >= 2:
        conds += coordination_conditions(mission, c2, q, notes)
    else:
        notes.append("one vehicle or no [network]: coordination (Chapters 4-5) is not certified")
    conds += _feasibility(mission)
    return Certificate(mission.info.name, q, conds, notes)

"""The certificate of a mission: every certified quantity and every condition of the thesis.

``certify_mission`` evaluates, for the gains, fleet, paths, network and autopilot bounds of a
mission file, the hypotheses of Lemmas 1-2 and Theorems 1-2 (Chapters 3-4), the PE condition
(2.14), the quantizer bounds of Chapter 5, the feasibility and clearance conditions (2.3)-(2.5),
and the certificate of the schedule actually flown (monodromy and Lyapunov, Section 4.1). Each
condition carries its value, threshold, margin, status and equation; the verdict is PASS only
when every condition passes.

Two readings of coordination are reported side by side: the worst-case guarantee lambda_bar_cd
of (4.9), valid for every schedule with PE level (mu, T) when k_I is set by (4.17), and the exact
rate of the periodic schedule flown, valid for that schedule and the mission's own k_I.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from analysis.certify import coordination as cd
from analysis.certify import path_following as pf
from analysis.certify.conditions import Condition, Status, check
from analysis.certify.flown_schedule import flown_schedule_certificate, speed_error_gain
from analysis.certify.quantization import quantizer_bounds
from analysis.errors import MissionError
from analysis.feasibility import BoundCheck
from analysis.guidance.path_following import path_following_errors, velocity_frame
from analysis.missions import Mission
from analysis.network import (
    incident_edges,
    laplacian,
    pe_mu,
    periodic_schedule,
    random_schedule,
    repeat,
    schedule_from_log,
    with_dropouts,
)
from analysis.paths import path_feasibility
from analysis.timing import (
    clearance_check,
    min_separation_space,
    min_separation_time,
    speed_feasibility,
)

#: relative tolerance within which k_I is taken to equal the value (4.17) prescribes
K_I_RTOL = 1e-3
#: the SDP cross-check of the flown schedule runs for fleets up to this size
SDP_MAX_N = 10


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


def _unknown(id: str, description: str, equation: str, relation: str, note: str) -> Condition:
    return Condition(id, description, equation, math.nan, relation, math.nan, Status.UNKNOWN, note)


def _slug(name: str) -> str:
    return re.sub(r"[^a-z0-9]+", "_", name.lower()).strip("_")


def _from_bound(id: str, b: BoundCheck) -> Condition:
    relation = "<=" if b.kind == "upper" else ">="
    note = f"worst at {b.where_name} = {b.where:.6g}"
    return check(id, b.name, b.equation, b.worst, relation, b.bound, note)


def flown_schedule(mission: Mission) -> tuple[np.ndarray, np.ndarray, bool]:
    """(L (m, n, n), dt (m,), periodic) of the mission's communication schedule (Sec. 2.2.3).

    A periodic schedule with dropouts is written out over the simulated time and the dropouts
    are applied to it; it is then no longer periodic.
    """
    net = mission.network
    if net is None:
        raise MissionError(f"{mission.file}: [network] is needed to certify coordination")
    n = mission.n
    graphs = [laplacian(n, edges) for edges in net.topologies]
    s = net.schedule
    horizon = max(mission.simulation.t_final, 2.0 * net.T)
    if s.kind == "periodic":
        seq = s.sequence if s.sequence is not None else tuple(range(len(graphs)))
        sched = periodic_schedule([graphs[k] for k in seq], s.dwell)
        periodic = not net.dropouts
        if net.dropouts:
            sched = repeat(sched, math.ceil(horizon / float(np.sum(sched.dt))))
    elif s.kind == "random":
        sched = random_schedule(graphs, s.period, horizon, s.seed, rule=s.rule)
        periodic = False
    else:
        sched = schedule_from_log(s.file, n)
        periodic = False
    if net.dropouts:
        sched = with_dropouts(
            sched,
            [(d.start, d.stop, incident_edges(n, d.vehicles)) for d in net.dropouts],
        )
    return np.asarray(sched.L), np.asarray(sched.dt), periodic


def _leaders_first(mission: Mission, L: np.ndarray) -> np.ndarray:
    """The thesis numbers leaders 1..n_l (Section 4.1.1): permute the Laplacians accordingly."""
    order = list(mission.leaders) + [v.index for v in mission.vehicles if not v.leader]
    return L[:, order][:, :, order]


def _initial_domain(mission: Mission, c: float, c1: float) -> list[Condition]:
    """(4.18)/(4.24): each vehicle starts in Omega_pf (3.7) of its virtual target at ell = 0."""
    out = []
    for v, path in zip(mission.vehicles, mission.paths, strict=True):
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
    """(2.3) per vehicle and the clearance of (2.4) or (2.5)."""
    out: list[Condition] = []
    for v, path, prof in zip(mission.vehicles, mission.paths, mission.profiles, strict=True):
        lim = v.limits
        checks = path_feasibility(
            path,
            kappa_max=lim.kappa_max,
            tau_max=lim.tau_max,
            gamma_min=lim.gamma_min,
            gamma_max=lim.gamma_max,
        )
        if lim.a_max is not None:
            checks += speed_feasibility(prof, vd_min=lim.vd_min, vd_max=lim.vd_max, a_max=lim.a_max)
        out += [_from_bound(f"{_slug(b.name)}[{v.name}]", b) for b in checks]
    if mission.n >= 2 and mission.design is not None:
        if mission.info.deconfliction == "space":
            sep = min_separation_space(mission.paths)
        else:
            sep = min_separation_time(mission.paths, mission.profiles)
        out.append(_from_bound("clearance", clearance_check(sep, mission.design.E, mission.names)))
    return out


def certify_mission(mission: Mission) -> Certificate:
    """Every certified quantity and condition of Lemmas 1-2, Theorems 1-2 and Chapter 5."""
    g, design, ap = mission.gains, mission.design, mission.autopilot
    if design is None:
        raise MissionError(f"{mission.file}: [design] (c, c1, delta_lambda, ...) is needed")
    c, c1, E = design.c, design.c1, design.E
    q: dict[str, float] = {}
    conds: list[Condition] = []
    notes: list[str] = []

    # --- path following: Lemma 1, Lemma 2, Theorem 1 (4.16) ----------------------------------
    lam_pf_all = []
    for v in mission.vehicles:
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
    lam_pf = min(lam_pf_all) if len(lam_pf_all) == mission.n else math.nan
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
            _unknown(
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
        _coordination(mission, conds, q, notes)
    else:
        notes.append("one vehicle or no [network]: coordination (Chapters 4-5) is not certified")
    conds += _feasibility(mission)
    return Certificate(mission.info.name, q, conds, notes)


def _coordination(
    mission: Mission, conds: list[Condition], q: dict[str, float], notes: list[str]
) -> None:
    """(2.14), Lemmas 3-4, Theorems 1-2, the flown schedule and Chapter 5."""
    g = mission.gains
    # --- network: PE condition (2.14) --------------------------------------------------------
    n, n_l = mission.n, len(mission.leaders)
    q["n"], q["n_leaders"] = float(n), float(n_l)
    L, dt, periodic = flown_schedule(mission)
    L = _leaders_first(mission, L)
    T = mission.network.T
    mu = pe_mu(L, dt, T, periodic=periodic)
    q["mu"], q["T"] = mu, T
    conds.append(
        check(
            "pe_condition",
            "(1/T) int Q L Q^T >= mu I with mu > 0 for window T",
            "(2.14)",
            mu,
            ">",
            0.0,
            f"T = {T:g} s, exact minimum over window starts",
        )
    )

    # --- coordination: Lemma 3/4, Theorem 1/2 ------------------------------------------------
    if g.k_P is None:
        raise MissionError(f"{mission.file}: [gains].k_P is needed to certify coordination")
    k_P = g.k_P
    if mu > 0:
        consts = cd.lemma3_constants(k_P, n, n_l, mu, T, g.rho_k)
        lam_cd = consts.lambda_cd
        q["lambda_cd"] = lam_cd
        q["lambda_cd_p"] = consts.lambda_cd_p
        q["k_I_prescribed"] = consts.k_I
        q["kappa_zeta0"] = consts.kappa_zeta0
        q["k_P_optimal"] = cd.optimal_k_P(n, T)
        q["lambda_cd_optimal"] = cd.optimal_coordination_rate(n, n_l, mu, T, g.rho_k)
    else:
        lam_cd = math.nan
        q["lambda_cd"] = math.nan
    k_I = g.k_I if g.k_I is not None else q.get("k_I_prescribed", math.nan)
    q["k_I"] = k_I
    if mu > 0:
        rel = abs(k_I / consts.k_I - 1.0)
        status = Status.PASS if rel <= K_I_RTOL else Status.FAIL
        conds.append(
            Condition(
                "k_I_prescription",
                "k_I / k_P as (4.17) prescribes",
                "(4.17), (C.18)",
                k_I,
                "=",
                consts.k_I,
                status,
                f"equality within {K_I_RTOL:g} relative; lambda_cd (4.9) assumes it",
            )
        )
        _theorem2(mission, consts, q["c2"], conds, q)
    else:
        conds.append(
            _unknown(
                "k_I_prescription",
                "k_I / k_P as (4.17) prescribes",
                "(4.17), (C.18)",
                "=",
                "no PE level: (4.17) is undefined",
            )
        )

    # --- the schedule actually flown ---------------------------------------------------------
    if periodic:
        _flown(mission, L, dt, n_l, k_P, k_I, lam_cd, conds, q)
    else:
        notes.append(
            "the schedule is not periodic: the flown-schedule certificate (monodromy) applies "
            "to periodic schedules only; the coordination verdict rests on (2.14)/(4.9)"
        )

    # --- quantization: Chapter 5 -------------------------------------------------------------
    partial, full = quantizer_bounds(n, n_l, k_P)
    q["Delta_max_partial"], q["Delta_max_full"] = partial, full
    if mission.quantizer is not None:
        Dq = mission.quantizer
        bound, eq = (partial, "(5.5)") if Dq.law == "partial" else (full, "(5.12)")
        q["Delta"] = Dq.Delta
        conds.append(
            check(
                "quantizer_step",
                f"quantizer step Delta ({Dq.law}ly quantized law)",
                eq,
                Dq.Delta,
                "<",
                bound,
            )
        )


def _theorem2(
    mission: Mission,
    consts: cd.Lemma3Constants,
    c2: float,
    conds: list[Condition],
    q: dict[str, float],
) -> None:
    """(4.19)/(4.23)/(4.25), Remarks 13/14 and the speed-command jump condition of Sec. 4.2.2."""
    g, design, ap = mission.gains, mission.design, mission.autopilot
    n, n_l, c, c1 = mission.n, len(mission.leaders), design.c, design.c1
    if c2 <= 0:
        return
    k1 = cd.kappa_1(g.k_P, n)
    vd_min = min(v.limits.vd_min for v in mission.vehicles)
    vd_max = max(v.limits.vd_max for v in mission.vehicles)
    v_min = max(v.limits.v_min for v in mission.vehicles)
    v_max = min(v.limits.v_max for v in mission.vehicles)
    kz1 = cd.kappa_zeta1(g.k_P, n, n_l, consts.mu, consts.T, vd_min, design.theta_lambda, g.rho_k)
    kx1 = cd.kappa_xi1(kz1, n)
    q["kappa_1"], q["kappa_zeta1"] = k1, kz1
    args = (g.k_ell, c, c1, c2, v_min, v_max, vd_min, vd_max)
    gv_max = cd.max_speed_tracking_error(k1, kz1, n, *args)
    q["gamma_v_max"] = gv_max
    zeta0 = 0.0  # every virtual target starts at ell = 0: xi = 0 and chi_I = 1
    if ap.gamma_v is None:
        conds.append(
            _unknown(
                "speed_tracking",
                "speed tracking bound gamma_v",
                "(4.23)",
                "<",
                "autopilot gamma_v not given",
            )
        )
        bound0 = cd.max_initial_coordination_error_kinematic(consts.kappa_zeta0, k1, *args)
        conds.append(
            check(
                "initial_coordination",
                "|zeta(0)| within the admissible set",
                "(4.19)",
                zeta0,
                "<=",
                bound0,
            )
        )
        return
    gv = ap.gamma_v
    conds.append(check("speed_tracking", "speed tracking bound gamma_v", "(4.23)", gv, "<", gv_max))
    bound = cd.max_initial_coordination_error(consts.kappa_zeta0, k1, kz1, n, *args, gv)
    conds.append(
        check(
            "initial_coordination",
            "|zeta(0)| within the admissible set",
            "(4.25)",
            zeta0,
            "<=",
            bound,
        )
    )
    if mission.info.deconfliction == "time":
        tb = cd.max_initial_coordination_error_time_deconflicted(
            design.E, c, c1, consts.kappa_xi0, vd_max, consts.kappa_zeta0, kz1, n, gv
        )
        conds.append(
            check(
                "time_deconfliction",
                "|zeta(0)| keeps vehicles apart in time",
                "Remark 14",
                zeta0,
                "<",
                tb,
            )
        )
    jump = cd.speed_command_jump_bound(g.k_P, n, consts.kappa_xi0, kx1, zeta0, gv, vd_max, c2)
    q["speed_command_jump"] = jump
    conds.append(
        check(
            "speed_command_jump",
            "jump Delta v_c of the speed command < gamma_v",
            "Sec. 4.2.2",
            jump,
            "<",
            gv,
            "necessary condition for (4.21)",
        )
    )


def _flown(
    mission: Mission,
    L: np.ndarray,
    dt: np.ndarray,
    n_l: int,
    k_P: float,
    k_I: float,
    lam_cd: float,
    conds: list[Condition],
    q: dict[str, float],
) -> None:
    """The exact certificate of the periodic schedule flown, its SDP cross-check and e_v gain."""
    cert = flown_schedule_certificate(L, dt, n_l, k_P, k_I)
    q["lambda_cd_flown"] = cert.exact_rate
    q["lambda_cd_flown_certified"] = cert.certified_rate
    if lam_cd > 0 and math.isfinite(lam_cd):
        q["lambda_cd_flown_over_guaranteed"] = cert.exact_rate / lam_cd
    conds.append(cert.condition(lam_cd if math.isfinite(lam_cd) else None))
    if mission.n <= SDP_MAX_N:
        sdp = flown_schedule_certificate(L, dt, n_l, k_P, k_I, method="sdp")
        q["lambda_cd_flown_sdp"] = sdp.certified_rate
        c = sdp.condition()
        conds.append(
            Condition(
                "flown_schedule_rate_sdp",
                c.description,
                c.equation,
                c.value,
                c.relation,
                c.threshold,
                c.status,
                c.note,
            )
        )
    if cert.status is Status.PASS:
        vd_min = min(v.limits.vd_min for v in mission.vehicles)
        gain = speed_error_gain(L, dt, n_l, k_P, k_I)
        q["kappa_zeta1_flown"] = gain.gain_ev(vd_min)

"""The certificate of a mission: every certified quantity and every condition of the thesis.

``certify_mission`` evaluates, for the gains, fleet, paths, network and autopilot bounds of a
mission file, the hypotheses of Lemmas 1-2 and Theorems 1-2 (Chapters 3-4), the PE condition
(2.14), the quantizer bounds of Chapter 5, the feasibility and clearance conditions (2.3)-(2.5),
and the certificate of the schedule actually flown (see ``coordination_certificate``). Each
condition carries its value, threshold, margin, status, equation and role; the verdict is PASS
only when every hypothesis row passes (advisory rows are reported, never decisive).
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from analysis.certify import path_following as pf
from analysis.certify import sharp_certificate as sharp
from analysis.certify.conditions import (
    SHARP,
    THESIS,
    Condition,
    Status,
    check,
    unknown,
    verdict,
)
from analysis.certify.coordination_certificate import (
    coordination_conditions,
    flying,
    leaders_first,
    measured_jump_conditions,
)
from analysis.certify.flown_speed_command import speed_command_gain
from analysis.certify.quantities import Quantity, typed
from analysis.certify.verified_cache import cached
from analysis.errors import MissionError
from analysis.feasibility import BoundCheck
from analysis.guidance.path_following import path_following_errors, velocity_frame
from analysis.mission_feasibility import ARRIVAL_SPEED_CHECKS, mission_feasibility
from analysis.missions import Mission, Vehicle
from analysis.network import flown_schedule

#: a measured speed range: (min, max) of v over a run in m/s, for the fleet or per vehicle name
SpeedRange = tuple[float, float] | Mapping[str, tuple[float, float]]


@dataclass(frozen=True)
class Certificate:
    """Typed quantities (key -> :class:`Quantity`) and conditions of one mission, with the
    overall verdict."""

    mission: str
    quantities: dict[str, Quantity]
    conditions: list[Condition]
    notes: list[str] = field(default_factory=list)

    @classmethod
    def of(
        cls,
        mission: str,
        values: Mapping[str, float],
        conditions: list[Condition],
        notes: list[str] | None = None,
    ) -> Certificate:
        """A certificate from the computed numbers (key -> value) of registered quantities."""
        return cls(mission, typed(values), conditions, list(notes or []))

    @property
    def values(self) -> dict[str, float]:
        """key -> value of every quantity."""
        return {k: q.value for k, q in self.quantities.items()}

    @property
    def verdict(self) -> Status:
        """From the hypothesis rows only (see :func:`analysis.certify.conditions.verdict`)."""
        return verdict(self.conditions)


def _slug(name: str) -> str:
    return re.sub(r"[^a-z0-9]+", "_", name.lower()).strip("_")


def _from_bound(id: str, b: BoundCheck, note: str | None = None) -> Condition:
    relation = "<=" if b.kind == "upper" else ">="
    note = f"worst at {b.where_name} = {b.where:.6g}" if note is None else note
    return check(id, b.name, b.equation, b.worst, relation, b.bound, note)


def _initial_errors(mission: Mission) -> list[tuple[Vehicle, np.ndarray, np.ndarray]]:
    """(vehicle, p_F(0), R~(0)) of each flying vehicle against its virtual target at ell = 0."""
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
        out.append((v, p_F, R_tilde))
    return out


def initial_errors_sharp(mission: Mission) -> list[sharp.InitialError]:
    """Psi(R~(0)) and |p_F(0)| of each flying vehicle, for the sharp route's domain."""
    return [
        sharp.InitialError(v.name, float(pf.psi(R)), float(np.linalg.norm(p)))
        for v, p, R in _initial_errors(mission)
    ]


def _initial_domain(mission: Mission, c: float, c1: float) -> list[Condition]:
    """(4.18)/(4.24): each vehicle starts in Omega_pf (3.7) of its virtual target at ell = 0."""
    out = []
    for v, p_F, R_tilde in _initial_errors(mission):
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
        cover = f"{v.name} flies ell_f = {v.length:.6g} m in t_d* = {v.arrival_time:g} s"
        out += [
            _from_bound(
                f"{_slug(b.name)}[{v.name}]", b, cover if b.name in ARRIVAL_SPEED_CHECKS else None
            )
            for b in v.checks
        ]
    out += [_from_bound(f"{_slug(b.name)}[approach]", b) for b in rep.approach]
    if rep.clearance_check is not None:
        out.append(_from_bound("clearance", rep.clearance_check))
    return out


def _measured_range(measured: SpeedRange, v: Vehicle) -> tuple[float, float]:
    """The measured (min, max) of v for vehicle ``v``; checks the values (m/s)."""
    pair = measured[v.name] if isinstance(measured, Mapping) else measured
    try:
        lo, hi = (float(x) for x in pair)
    except (TypeError, ValueError):
        raise ValueError(
            f"measured speed range of {v.name} = {pair!r}, but (min, max) in m/s was expected"
        ) from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):  # v <= 0 fails (3.3)
        raise ValueError(
            f"measured speed range of {v.name} = ({lo!r}, {hi!r}), but finite min <= max"
            " (m/s) was expected"
        )
    return lo, hi


def speed_range_conditions(
    mission: Mission,
    command_ranges: dict[str, tuple[float, float]] | None,
    measured: SpeedRange | None = None,
) -> list[Condition]:
    """Hypothesis (3.3) of Lemmas 1-2, v_min <= v(t) <= v_max, for every flying vehicle.

    The speed stays within gamma_v (2.17) of its command, so it lies in the command range widened
    by gamma_v: with coordination (``command_ranges`` not None), the bounds on v_c of the proof of
    Theorem 2 (``coordination.speed_command_range``; (4.26)); without it (one vehicle), the range
    of the desired speed profile, the vehicle being flown at v_c = v_d(t) (Chapter 3). UNKNOWN
    without gamma_v. A ``measured`` (min, max) of v over a run (fleet-wide, or per vehicle name)
    discharges the row instead, for that run.
    """
    gv = mission.autopilot.gamma_v
    real = flying(mission)
    names = [v.name for v in real]
    if isinstance(measured, Mapping):
        extra = sorted(set(measured) - set(names))
        if extra:
            raise ValueError(
                f"measured speed range for {', '.join(map(str, extra))}, but the flying vehicles"
                f" are {', '.join(names)}"
            )
    out: list[Condition] = []
    for v in real:
        lim = v.limits
        ids = (f"speed_min[{v.name}]", f"speed_max[{v.name}]")
        descs = ("speed v(t) >= v_min", "speed v(t) <= v_max")
        widened = None
        if gv is not None and command_ranges is None:
            (vd_lo, _), (vd_hi, _) = mission.profiles[v.index].speed_extremes()
            widened = (vd_lo - gv, vd_hi + gv)
            eq, how = (
                "(3.3), (2.17)",
                (
                    f"flown at v_c = v_d(t) (Chapter 3): v_d in [{vd_lo:.6g}, {vd_hi:.6g}] m/s"
                    f" widened by gamma_v = {gv:g} m/s"
                ),
            )
        elif gv is not None and command_ranges is not None and v.name in command_ranges:
            c_lo, c_hi = command_ranges[v.name]
            widened = (c_lo - gv, c_hi + gv)
            eq, how = (
                "(3.3), (4.26)",
                (
                    f"v_c in [{c_lo:.6g}, {c_hi:.6g}] m/s by the proof of Theorem 2 (C.6), widened"
                    f" by gamma_v = {gv:g} m/s"
                ),
            )
        if measured is not None and (not isinstance(measured, Mapping) or v.name in measured):
            m_lo, m_hi = _measured_range(measured, v)
            note = f"measured over the run: v in [{m_lo:.6g}, {m_hi:.6g}] m/s" + (
                f"; gamma_v bound: [{widened[0]:.6g}, {widened[1]:.6g}] m/s" if widened else ""
            )
            out.append(check(ids[0], descs[0], "(3.3)", m_lo, ">=", lim.v_min, note))
            out.append(check(ids[1], descs[1], "(3.3)", m_hi, "<=", lim.v_max, note))
        elif widened is not None:
            out.append(check(ids[0], descs[0], eq, widened[0], ">=", lim.v_min, how))
            out.append(check(ids[1], descs[1], eq, widened[1], "<=", lim.v_max, how))
        else:
            why = (
                "autopilot gamma_v not given and no measured speed range"
                if gv is None
                else "the bounds on v_c of the proof of Theorem 2 need the constants of "
                "Lemma 4, which are not available (see the k_I_admissible and Theorem 2 rows)"
            )
            out.append(unknown(ids[0], descs[0], "(3.3)", ">=", why))
            out.append(unknown(ids[1], descs[1], "(3.3)", "<=", why))
    return out


def certify_mission(
    mission: Mission,
    *,
    measured_speed_range: SpeedRange | None = None,
    measured_speed_command_jump: float | Mapping[str, float] | None = None,
    route: str = "both",
) -> Certificate:
    """Every certified quantity and condition of Lemmas 1-2, Theorems 1-2 and Chapter 5.

    ``route``: "thesis" (the closed-form constants of Appendix C), "sharp" (the computed,
    verified constants of ``sharp_certificate``) or "both" (default), side by side; the rows of
    (2.3)-(2.5), (2.14), the flown schedule and Chapter 5 belong to both.

    ``measured_speed_range``: (min, max) of the speed v over a run in m/s, one pair for the whole
    fleet or a mapping from vehicle names to pairs; it discharges hypothesis (3.3) of Lemmas 1-2
    (rows ``speed_min[...]``/``speed_max[...]``) for that run, in place of the bound from gamma_v.
    ``measured_speed_command_jump``: the largest jump of v_c measured over a run (m/s, fleet-wide
    or per vehicle name), checked against 2 gamma_v beside the Sec. 4.2.2 row (necessary for
    (4.21)). Both come from a co-simulation (``certify --measured``); None: not measured.
    """
    if route not in ("thesis", "sharp", "both"):
        raise ValueError(f"route = {route!r}, but one of thesis, sharp, both was expected")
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

    coordinated = mission.network is not None and mission.n >= 2
    ranges: dict[str, tuple[float, float]] = {}
    if coordinated:
        coordination = coordination_conditions(
            mission, design, c2, q, notes, ranges, measured_speed_command_jump
        )
    else:
        notes.append("one vehicle or no [network]: coordination (Chapters 4-5) is not certified")
        coordination = measured_jump_conditions(mission, measured_speed_command_jump)
    conds += speed_range_conditions(mission, ranges if coordinated else None, measured_speed_range)
    conds += coordination
    conds = [_on_thesis_route(c) for c in conds]
    if route == "sharp":
        conds = [c for c in conds if c.route != THESIS]
    if route != "thesis":
        conds += _sharp_route(mission, coordinated, q, notes, measured_speed_range)
    conds += _feasibility(mission)
    return Certificate.of(mission.info.name, q, conds, notes)


#: the rows of the thesis's own proofs (closed-form constants), by id before any "[...]"
THESIS_ROWS = frozenset(
    {"design_constraint", "d_lower_bound", "c1_upper_bound", "c2_positive", "initial_domain",
     "rate_tracking", "speed_min", "speed_max", "k_I_admissible", "speed_tracking",
     "initial_coordination", "time_deconfliction", "speed_command_jump"}
)  # fmt: skip


def _on_thesis_route(c: Condition) -> Condition:
    if c.id.split("[")[0] in THESIS_ROWS:
        return dataclasses.replace(c, route=THESIS)
    return c


def _sharp_route(
    mission: Mission,
    coordinated: bool,
    q: dict[str, float],
    notes: list[str],
    measured: SpeedRange | None,
) -> list[Condition]:
    """The rows of the sharp route (``sharp_certificate``) and its speed hypothesis (3.3)."""
    initial = initial_errors_sharp(mission)
    k_u, kz1, why_not = math.nan, math.nan, ""
    if coordinated:
        k_u, kz1, why_not = _flown_gains(mission, q)
    design = sharp.choose_design(mission, initial, coordinated, k_u)
    notes.append(f"sharp route: {design.how}; V_pf = Psi + |p_F|^2/c1^2 (weights [1, 1]: a"
                 " weighted a Psi + b |p_F|^2/c1^2 is the same family, c1 scaled)")  # fmt: skip
    rows, _, c2 = sharp.path_following_sharp(mission, initial, design, coordinated, q)
    ranges: dict[str, tuple[float, float]] = {}
    if coordinated:
        rows += sharp.coordination_sharp(mission, design, c2, k_u, kz1, why_not, q, ranges)
    gv = mission.autopilot.gamma_v
    if not coordinated and gv is not None:  # flown at v_c = v_d(t) (Chapter 3)
        extremes = [mission.profiles[v.index].speed_extremes() for v in flying(mission)]
        q["speed_range_sharp_lo"] = min(lo for (lo, _), _ in extremes) - gv
        q["speed_range_sharp_hi"] = max(hi for _, (hi, _) in extremes) + gv
    speed = speed_range_conditions(mission, ranges if coordinated else None, measured)
    if coordinated and not ranges:
        speed = [_undecided_sharp(c) for c in speed]
    rows += [dataclasses.replace(c, id=c.id.replace("[", "_sharp[", 1), route=SHARP) for c in speed]
    return rows


def _flown_gains(mission: Mission, q: dict[str, float]) -> tuple[float, float, str]:
    """(e_v -> u_coord - 1 gain per n^(1/2), e_v -> zeta gain, why not) of the flown schedule,
    in s/m (``flown_speed_command``, ``flown_schedule.speed_error_gain``)."""
    sched = flown_schedule(mission)
    if not sched.periodic:
        return math.nan, math.nan, "the schedule is not periodic: no flown-schedule gain"
    kz1 = q.get("kappa_zeta1_flown", math.nan)
    if not math.isfinite(kz1):
        return math.nan, math.nan, "the flown schedule is not certified: no e_v -> zeta gain"
    g, n_l = mission.gains, len(mission.leaders)
    assert g.k_P is not None
    k_I = g.k_I if g.k_I is not None and n_l < mission.n else 1.0  # no integrators: k_I unused
    vd_min = min(v.limits.vd_min for v in flying(mission))
    L = leaders_first(mission, np.asarray(sched.L))
    gain = cached("speed_command_gain", speed_command_gain,
                  L, np.asarray(sched.dt, dtype=float), n_l, float(g.k_P), float(k_I),
                  float(kz1 * vd_min))  # fmt: skip
    return gain / vd_min, kz1, "the flown schedule's sums did not converge"


def _undecided_sharp(c: Condition) -> Condition:
    """A speed row whose command range the sharp route could not bound (no gamma_v, no gain)."""
    if c.status is Status.UNKNOWN or "measured" in c.note:
        return c
    return unknown(c.id, c.description, "(3.3)", c.relation,
                   "no bound on v_c by the sharp route (see speed_tracking_sharp)")  # fmt: skip

"""Coordination part of a mission's certificate: (2.14), Lemmas 3-4, Theorems 1-2, Chapter 5.

Two readings are reported side by side: the worst-case guarantee lambda_bar_cd of (4.9), valid
for every schedule with PE level (mu, T) when k_I is set by (4.17), and the exact rate of the
periodic schedule actually flown, valid for that schedule and the mission's own k_I.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping

import numpy as np

from analysis.certify import coordination as cd
from analysis.certify.conditions import ADVISORY, Condition, Status, check, unknown
from analysis.certify.flown_schedule import flown_schedule_certificate, speed_error_gain
from analysis.certify.quantization import quantizer_bounds, quantizer_conditions
from analysis.certify.verified_cache import cached
from analysis.errors import MissionError
from analysis.missions import Design, Mission, Quantizer, Schedule, Vehicle
from analysis.network import (
    WindowScan,
    flown_schedule,
    is_connected,
    pe_mu,
    scan_window,
)

#: mu must exceed this to count as positive in (2.14) (rounding of the window eigenvalues)
PE_TOL = 1e-9
#: the SDP cross-check of the flown schedule runs up to this fleet size
SDP_MAX_N = 10
#: the e_v -> zeta gain bound of the flown schedule runs up to this size (~8 s at n = 50)
GAIN_MAX_N = 50
#: why the Sec. 4.2.2 jump row is advisory (docs/thesis-errata.md, E6)
JUMP_ROW_NOTE = (
    "advisory, not a hypothesis of Theorem 2 nor a necessary condition for (4.21): Delta v_c is"
    " only an upper bound on the jump of v_c, so the bound exceeding gamma_v does not mean the"
    " jump does, and v is continuous, so (4.21) only forces the actual jump to be <= 2 gamma_v;"
    " with zeta(0) = 0 the row reads k_P (n-1) kappa_xi1 n^(1/2) v_d,max < c2, which fails for"
    " every fleet of two or more (kappa_zeta1 >= 1/(v_d,min lambda_bar_cd theta_lambda));"
    " the flown evidence for (4.21) is the measured jumps of v_c against 2 gamma_v"
)


#: windows scanned for Remark 10, as multiples of the mission's T
T_SCAN = np.linspace(0.1, 4.0, 40)


def window_scan(
    L: np.ndarray, dt: np.ndarray, periodic: bool, T: float, n_leaders: int, rho_k: float
) -> WindowScan:
    """mu(T') of (2.14) for T' = T_SCAN * T (and T itself): the T' maximizing Remark 10's rate."""
    windows = np.union1d(T_SCAN * T, [T])
    if not periodic:
        windows = windows[windows <= float(np.sum(dt))]
    return scan_window(L, dt, windows, periodic=periodic, n_leaders=n_leaders, rho_k=rho_k)


def leaders_first(mission: Mission, L: np.ndarray) -> np.ndarray:
    """The thesis numbers leaders 1..n_l (Section 4.1.1): permute the Laplacians accordingly."""
    order = list(mission.leaders) + [v.index for v in mission.vehicles if not v.leader]
    return L[:, order][:, :, order]


def flying(mission: Mission) -> list[Vehicle]:
    """The vehicles with an airframe; virtual vehicles (Remark 12) have no tracking errors."""
    return [v for v in mission.vehicles if not v.virtual]


def coordination_conditions(
    mission: Mission,
    design: Design,
    c2: float,
    q: dict[str, float],
    notes: list[str],
    command_ranges: dict[str, tuple[float, float]] | None = None,
    measured_jump: float | Mapping[str, float] | None = None,
) -> list[Condition]:
    """(2.14), (4.17), Theorems 1-2, the flown schedule and the quantizer bounds of Chapter 5.

    The constants of Lemmas 3-4 are those of the flown k_I, at the rho_k' that solves (4.17) for
    it (``k_I_admissible`` checks rho_k' >= 2); with n_l = n, those of the proportional-only
    system (C.13). ``command_ranges`` (if given) receives, per flying vehicle, the bounds on v_c
    of the proof of Theorem 2 (``coordination.speed_command_range``) when they are available.
    ``measured_jump`` is the largest jump of v_c measured over a run (one number for the fleet,
    or one per vehicle name): it is checked against 2 gamma_v beside the Sec. 4.2.2 row.
    """
    g = mission.gains
    if g.k_P is None:
        raise MissionError(f"{mission.file}: [gains].k_P is needed to certify coordination")
    n, n_l = mission.n, len(mission.leaders)
    if g.k_I is None and n_l < n:
        raise MissionError(f"{mission.file}: [gains].k_I is needed to certify coordination")
    q["n"], q["n_leaders"] = float(n), float(n_l)
    sched = flown_schedule(mission)
    net = mission.network
    assert net is not None  # flown_schedule raised otherwise
    L, dt, periodic = np.asarray(sched.L), np.asarray(sched.dt), sched.periodic
    L = leaders_first(mission, L)
    T = net.T
    mu = pe_mu(L, dt, T, periodic=periodic)
    q["mu"], q["T"] = mu, T
    scan = window_scan(L, dt, periodic, T, n_l, g.rho_k)
    q["T_best"], q["mu_at_T_best"] = scan.T_best, scan.mu_best
    assert scan.lambda_cd_star is not None  # window_scan passes n_leaders
    q["lambda_cd_star_at_T_best"] = float(scan.lambda_cd_star[scan.best])
    conds = [
        Condition(
            "pe_condition",
            "(1/n)(1/T) int Q L Q^T >= mu I with mu > 0 for window T",
            "(2.14)",
            mu,
            ">",
            0.0,
            Status.PASS if mu > PE_TOL else Status.FAIL,
            f"T = {T:g} s, exact minimum over window starts; mu <= {PE_TOL:g} counts as 0"
            + _schedule_note(net.schedule, dt, periodic),
        )
    ]
    k_I = float(g.k_I) if g.k_I is not None else math.nan
    q["k_I"] = k_I
    consts: cd.Lemma3Constants | None = None
    if mu <= PE_TOL:
        reason = "no PE level (2.14): Lemmas 3-4 give no constants"
        conds.append(
            unknown(
                "k_I_admissible",
                K_I_ROW,
                "(4.17), (C.18)",
                ">=",
                "no PE level: (4.17) is undefined",
            )
        )
    elif n_l == n:
        consts = cd.lemma3_constants(g.k_P, n, n_l, mu, T)
        reason = ""
        conds.append(
            Condition(
                "k_I_admissible",
                "no integral states: every vehicle is a leader (n_l = n)",
                "(4.4), (C.13)",
                0.0,
                "=",
                0.0,
                Status.PASS,
                "n - n_l = 0 followers: k_I and rho_k do not enter (4.4)-(4.8)",
            )
        )
        notes.append(
            "every vehicle is a leader (n_l = n): no integral states, (4.7) is the "
            "proportional-only system (C.13); lambda_cd is its rate lambda_bar_cd^p = "
            "k_P n mu/(1 + k_P n T)^2 (Remark 10, Appendix C.3), not (4.9), and kappa_zeta0, "
            "kappa_zeta1 come from P_cd = P_cd0 of (C.14)"
        )
    else:
        row, consts, reason = _k_I_admissible(mission, g.k_P, k_I, mu, T, q)
        conds.append(row)
    q["lambda_cd_p"] = cd.coordination_rate_nominal(g.k_P, n, mu, T) if mu > PE_TOL else math.nan
    if mu > PE_TOL:
        q["k_P_optimal"] = cd.optimal_k_P(n, T)
        q["lambda_cd_optimal"] = cd.optimal_coordination_rate(n, n_l, mu, T, g.rho_k)
    if consts is not None:
        q["lambda_cd"] = consts.lambda_cd
        q["kappa_zeta0"] = consts.kappa_zeta0
        conds += theorem2_conditions(mission, design, consts, c2, q, command_ranges)
    else:
        q["lambda_cd"] = math.nan
        conds += theorem2_undecided(mission, reason)
    conds += measured_jump_conditions(mission, measured_jump)
    lam_cd = q["lambda_cd"]
    if periodic:
        # with n_l = n, k_I does not enter A_zeta (4.8): any positive value gives the same Phi
        k_I_flown = k_I if n_l < n else (k_I if math.isfinite(k_I) else 1.0)
        conds += flown_schedule_conditions(mission, L, dt, g.k_P, k_I_flown, lam_cd, q)
    else:
        notes.append(
            "the schedule is not periodic: the flown-schedule certificate (monodromy) applies "
            "to periodic schedules only; the coordination verdict rests on (2.14)/(4.9)"
        )
    q["Delta_max_partial"], q["Delta_max_full"] = quantizer_bounds(n, n_l, g.k_P)
    if mission.quantizer is not None:
        q["Delta"] = mission.quantizer.Delta
        conds += _quantizer_conditions(mission, mission.quantizer, g.k_P, L)
        notes.append(
            "lambda_cd and the flown-schedule rate are those of the unquantized law (4.2)-(4.4)"
        )
    return conds


K_I_ROW = "k_I admissible: (4.17) holds for the flown k_I with rho_k' >= 2"


def _k_I_admissible(
    mission: Mission, k_P: float, k_I: float, mu: float, T: float, q: dict[str, float]
) -> tuple[Condition, cd.Lemma3Constants | None, str]:
    """The k_I row (rho_k' >= 2), the constants at rho_k' when it holds, else why not.

    (4.17) is an equality in k_I and rho_k: the flown k_I fixes rho_k' (``effective_rho_k``),
    and (4.9), (C.20) and Lemma 4 hold at rho_k' only, for rho_k' >= 2 ((C.30a)). The mission's
    rho_k only selects the suggested k_I_prescribed.
    """
    g, n, n_l = mission.gains, mission.n, len(mission.leaders)
    lam_p = cd.coordination_rate_nominal(k_P, n, mu, T)
    k_min, k_sup = cd.prescribed_k_I(k_P, n, n_l, mu, T, 2.0), k_P * lam_p
    q["k_I_prescribed"] = cd.prescribed_k_I(k_P, n, n_l, mu, T, g.rho_k)
    q["lambda_cd_prescribed"] = cd.coordination_rate(k_P, n, n_l, mu, T, g.rho_k)
    q["k_I_min"], q["k_I_sup"] = k_min, k_sup
    rho = cd.effective_rho_k(k_P, k_I, n, n_l, mu, T)
    q["rho_k_effective"] = rho
    admissible = f"admissible: {k_min:.6g} <= k_I < {k_sup:.6g} (rho_k' from 2 to infinity)"
    suggestion = f"(4.17) at rho_k = {g.rho_k:g} prescribes k_I = {q['k_I_prescribed']:.6g}"
    if math.isnan(rho):
        note = (
            f"k_I/k_P = {k_I / k_P:.4g} >= lambda_bar_cd^p = {lam_p:.4g}: no rho_k solves (4.17)"
            f" (its right side stays below lambda_bar_cd^p); {admissible}; {suggestion}"
        )
        reason = f"k_I = {k_I:.4g} is not admissible: no rho_k solves (4.17)"
        row = Condition(
            "k_I_admissible", K_I_ROW, "(4.17), (C.18)", math.nan, ">=", 2.0, Status.FAIL, note
        )
        return row, None, reason
    # rho_k' >= 2 exactly when k_I >= (4.17) at rho_k = 2 (rho_k' grows with k_I); decided on
    # k_I, so that a k_I set by (4.17) itself passes, and rho_k' (ill-conditioned in k_I by the
    # factor 1 + rho_k n/n_l) is kept on the side of 2 that decision gives
    ok = k_I >= k_min
    rho = max(rho, 2.0) if ok else min(rho, math.nextafter(2.0, 0.0))
    q["rho_k_effective"] = rho
    note = f"rho_k' = {rho:.6g} from (4.17) with k_I = {k_I:.6g}; {admissible}; {suggestion}"
    row = Condition(
        "k_I_admissible",
        K_I_ROW,
        "(4.17), (C.18)",
        rho,
        ">=",
        2.0,
        Status.PASS if ok else Status.FAIL,
        note,
    )
    if not ok:
        reason = f"k_I = {k_I:.4g} is not admissible: rho_k' = {rho:.6g} < 2 ((C.30a))"
        return row, None, reason
    return row, cd.lemma3_constants(k_P, n, n_l, mu, T, rho), ""


def _schedule_note(s: Schedule, dt: np.ndarray, periodic: bool) -> str:
    """What the PE level covers: one period of a periodic schedule, or the record evaluated."""
    if periodic:
        return ""
    span = f"{float(np.sum(dt)):g} s"
    if s.kind == "random":
        return f"; one draw (seed {s.seed}, rule {s.rule}) over {span}"
    if s.kind == "log":
        return f"; the logged {span} only"
    return f"; the schedule with dropouts written out over {span}"


def _quantizer_conditions(
    mission: Mission, Dq: Quantizer, k_P: float, L: np.ndarray
) -> list[Condition]:
    """(5.5) or (5.12) for the mission's law, with the network hypothesis of its lemma.

    Lemma 5 (5.5) assumes one static connected graph, Lemma 6 (5.12) connected graphs: when the
    schedule does not meet that, the Delta condition is UNKNOWN.
    """
    law = "quantizer_partial" if Dq.law == "partial" else "quantizer_full"
    (row,) = [
        c
        for c in quantizer_conditions(mission.n, len(mission.leaders), k_P, Dq.Delta)
        if c.id == law
    ]
    graphs = np.unique(L, axis=0)
    connected = bool(np.all(is_connected(graphs)))
    if Dq.law == "partial":
        holds, text = connected and len(graphs) == 1, "one static connected graph (Lemma 5)"
    else:
        holds, text = connected, "every graph of the schedule connected (Lemma 6)"
    topo = Condition(
        "quantizer_topology",
        f"network hypothesis of the quantized law: {text}",
        row.equation,
        float(holds),
        "=",
        1.0,
        Status.PASS if holds else Status.FAIL,
        f"{len(graphs)} distinct graph(s), {'all' if connected else 'not all'} connected",
    )
    if not holds:
        row = _undecided(row, "the lemma's network hypothesis does not hold")
    return [topo, row]


def _undecided(c: Condition, note: str) -> Condition:
    if c.status is Status.UNKNOWN:
        return c
    return dataclasses.replace(
        c, status=Status.UNKNOWN, note="; ".join(filter(None, [note, c.note]))
    )


def theorem2_conditions(
    mission: Mission,
    design: Design,
    consts: cd.Lemma3Constants,
    c2: float,
    q: dict[str, float],
    command_ranges: dict[str, tuple[float, float]] | None = None,
) -> list[Condition]:
    """(4.19)/(4.23)/(4.25), Remarks 13/14 and the speed-command jump row of Sec. 4.2.2.

    ``consts`` are the constants of Lemma 3 for the flown gains (at rho_k', or of (C.13) when
    n_l = n). The speed bounds enter per vehicle (each with its own v_min, v_max, v_d,min,
    v_d,max); the fleet value is the worst vehicle's. zeta(0) = 0: every virtual target starts
    at ell = 0, so xi(0) = 0, and chi_I(0) = 1 (4.5). With gamma_v given and c2 > 0,
    ``command_ranges`` receives each flying vehicle's bounds on v_c from the proof of Theorem 2.
    The jump row is advisory (``JUMP_ROW_NOTE``).
    """
    g, gv = mission.gains, mission.autopilot.gamma_v
    n, n_l, c, c1 = mission.n, len(mission.leaders), design.c, design.c1
    if c2 <= 0:
        return theorem2_undecided(mission, "c2 <= 0: (4.1) is not guaranteed")
    real = flying(mission)
    vd_min = min(v.limits.vd_min for v in real)
    vd_max = max(v.limits.vd_max for v in real)
    k1 = cd.kappa_1(consts.k_P, n)
    kz1 = cd.kappa_zeta1(
        consts.k_P, n, n_l, consts.mu, consts.T, vd_min, design.theta_lambda, consts.rho_k
    )
    kx1 = cd.kappa_xi1(kz1, n)
    q["kappa_1"], q["kappa_zeta1"] = k1, kz1

    def limits(v: Vehicle) -> tuple[float, float, float, float, float, float, float, float]:
        lim = v.limits
        return (g.k_ell, c, c1, c2, lim.v_min, lim.v_max, lim.vd_min, lim.vd_max)

    gv_max = min(cd.max_speed_tracking_error(k1, kz1, n, *limits(v)) for v in real)
    q["gamma_v_max"] = gv_max
    zeta0 = 0.0
    out = []
    if gv is None:
        out.append(
            unknown(
                "speed_tracking",
                "speed tracking bound gamma_v",
                "(4.23)",
                "<",
                "autopilot gamma_v not given",
            )
        )
        bound = min(
            cd.max_initial_coordination_error_kinematic(consts.kappa_zeta0, k1, *limits(v))
            for v in real
        )
        eq = "(4.19)"
    else:
        out.append(
            check("speed_tracking", "speed tracking bound gamma_v", "(4.23)", gv, "<", gv_max)
        )
        bound = min(
            cd.max_initial_coordination_error(consts.kappa_zeta0, k1, kz1, n, *limits(v), gv)
            for v in real
        )
        eq = "(4.25)"
        if command_ranges is not None:
            for v in real:
                command_ranges[v.name] = cd.speed_command_range(
                    k1,
                    consts.kappa_zeta0,
                    kz1,
                    n,
                    zeta0,
                    gv,
                    g.k_ell,
                    c,
                    c1,
                    c2,
                    v.limits.vd_min,
                    v.limits.vd_max,
                )
    out.append(
        check(
            "initial_coordination",
            "|zeta(0)| within the admissible set",
            eq,
            zeta0,
            "<=",
            bound,
            "zeta(0) = 0: targets start at ell = 0, chi_I(0) = 1",
        )
    )
    if mission.info.deconfliction == "time":
        tb = cd.max_initial_coordination_error_time_deconflicted(
            design.E, c, c1, consts.kappa_xi0, vd_max, consts.kappa_zeta0, kz1, n, gv or 0.0
        )
        out.append(
            check(
                "time_deconfliction",
                "|zeta(0)| keeps vehicles apart in time",
                "Remark 13" if gv is None else "Remark 14",
                zeta0,
                "<",
                tb,
            )
        )
    if gv is None:
        out.append(
            unknown(
                "speed_command_jump",
                JUMP_ROW,
                "Sec. 4.2.2",
                "<",
                "autopilot gamma_v not given; " + JUMP_ROW_NOTE,
                role=ADVISORY,
            )
        )
    else:
        jump = cd.speed_command_jump_bound(
            consts.k_P, n, consts.kappa_xi0, kx1, zeta0, gv, vd_max, c2
        )
        q["speed_command_jump"] = jump
        out.append(
            check(
                "speed_command_jump",
                JUMP_ROW,
                "Sec. 4.2.2",
                jump,
                "<",
                gv,
                JUMP_ROW_NOTE,
                role=ADVISORY,
            )
        )
    return out


JUMP_ROW = "jump bound Delta v_c of the speed command < gamma_v"


def theorem2_undecided(mission: Mission, reason: str) -> list[Condition]:
    """The rows of ``theorem2_conditions``, UNKNOWN because ``reason`` leaves no constants."""
    gv = mission.autopilot.gamma_v
    out = [
        unknown("speed_tracking", "speed tracking bound gamma_v", "(4.23)", "<", reason),
        unknown(
            "initial_coordination",
            "|zeta(0)| within the admissible set",
            "(4.19)" if gv is None else "(4.25)",
            "<=",
            reason,
        ),
    ]
    if mission.info.deconfliction == "time":
        out.append(
            unknown(
                "time_deconfliction",
                "|zeta(0)| keeps vehicles apart in time",
                "Remark 13" if gv is None else "Remark 14",
                "<",
                reason,
            )
        )
    out.append(
        unknown(
            "speed_command_jump",
            JUMP_ROW,
            "Sec. 4.2.2",
            "<",
            f"{reason}; {JUMP_ROW_NOTE}",
            role=ADVISORY,
        )
    )
    return out


def measured_jump_conditions(
    mission: Mission, measured_jump: float | Mapping[str, float] | None
) -> list[Condition]:
    """Measured jumps of v_c against 2 gamma_v: the flown evidence for (4.21) (Sec. 4.2.2).

    v is continuous, so |v_c - v| <= gamma_v just before and just after a jump of v_c bounds the
    jump by 2 gamma_v: a larger measured jump shows that (4.21) failed in that run (FAIL); a
    smaller one is necessary for (4.21), not sufficient. One row for a fleet-wide number, one
    per vehicle for a mapping from vehicle names.
    """
    if measured_jump is None:
        return []
    gv = mission.autopilot.gamma_v
    if isinstance(measured_jump, Mapping):
        names = [v.name for v in flying(mission)]
        unknown_names = sorted(set(measured_jump) - set(names))
        if unknown_names:
            raise ValueError(
                f"measured speed-command jumps for {', '.join(unknown_names)}, but the flying "
                f"vehicles are {', '.join(names)}"
            )
        items = [(f"[{k}]", measured_jump[k]) for k in names if k in measured_jump]
    else:
        items = [("", measured_jump)]
    out = []
    for suffix, value in items:
        value = float(value)
        if not (math.isfinite(value) and value >= 0.0):
            raise ValueError(
                f"measured speed-command jump{suffix} = {value!r}, but a finite value >= 0 (m/s)"
                " was expected"
            )
        id = f"speed_command_jump_measured{suffix}"
        desc = "measured jump of v_c <= 2 gamma_v (necessary for (4.21))"
        if gv is None:
            out.append(unknown(id, desc, "(4.21)", "<=", "autopilot gamma_v not given"))
        else:
            note = "measured over the run; necessary for (4.21) since v is continuous"
            out.append(check(id, desc, "(4.21)", value, "<=", 2.0 * gv, note))
    return out


def _speed_error_gain(L: np.ndarray, dt: np.ndarray, n_l: int, k_P: float, k_I: float) -> float:
    """``speed_error_gain(...).gain``: the e'_v -> zeta gain (dimensionless), for the cache."""
    return speed_error_gain(L, dt, n_l, k_P, k_I).gain


def flown_schedule_conditions(
    mission: Mission,
    L: np.ndarray,
    dt: np.ndarray,
    k_P: float,
    k_I: float,
    lam_cd: float,
    q: dict[str, float],
) -> list[Condition]:
    """The exact certificate of the periodic schedule flown, its SDP cross-check and e_v gain."""
    n_l = len(mission.leaders)
    cert = flown_schedule_certificate(L, dt, n_l, k_P, k_I)
    q["lambda_cd_flown"] = cert.exact_rate
    q["lambda_cd_flown_certified"] = cert.certified_rate
    if lam_cd > 0 and math.isfinite(lam_cd):
        q["lambda_cd_flown_over_guaranteed"] = cert.exact_rate / lam_cd
    out = [cert.condition(lam_cd if math.isfinite(lam_cd) else None)]
    if mission.n <= SDP_MAX_N:
        sdp = flown_schedule_certificate(L, dt, n_l, k_P, k_I, method="sdp")
        q["lambda_cd_flown_sdp"] = sdp.certified_rate
        out.append(dataclasses.replace(sdp.condition(), id="flown_schedule_rate_sdp"))
    if cert.status is Status.PASS and mission.n <= GAIN_MAX_N:
        vd_min = min(v.limits.vd_min for v in flying(mission))
        gain = cached("speed_error_gain", _speed_error_gain, L, dt, n_l, k_P, k_I)
        q["kappa_zeta1_flown"] = gain / vd_min
    return out

"""Cooperative trajectory generation, problems (2.4) (space) and (2.5) (time) of Section 2.2.1.

Representation
--------------
Each path is one Bézier curve of degree d (default 8) in Bernstein form. The boundary conditions
fix five of the d + 1 control points up to four scalars: P0 = p0 and P_d = p_f (positions); P1 =
p0 + a0 t0, P2 = p0 + c0 t0 and P_{d-1} = p_f - a_f t_f, P_{d-2} = p_f - c_f t_f (direction t =
heading/flight-path angle, and zero curvature at both ends, since r'' is parallel to r' there).
The decision variables of a vehicle are (a0, c0, a_f, c_f), kept balanced (1.5 a <= c <= 3 a, so
|r'| varies slowly near the ends and the arc-length reparameterization of ``analysis.paths``
stays accurate there), and the d - 5 interior points. Coplanar boundary data (p0, t0, p_f, t_f
in one plane) keep every control point in that plane: the path is planar and its torsion
vanishes identically. Other boundary data (turning while climbing) give non-planar paths, whose
torsion is constrained. Why Bézier: every derivative on a fixed grid is a linear map of the
control points (``bezier.derivative_matrices``), so curvature, torsion and flight-path angle on
the grid have exact, cheap Jacobians; the boundary conditions are affine in the variables; the
result is written to the mission file as exact control points (kind 'bezier'); zero end
curvature joins a straight glide slope with continuous curvature; and the Bernstein coefficients
give certified bounds (``bezier.curvature_bound``).

Speed profiles are those of ``timing.profile_for_arrival``: an optional C2 transition from the
initial speed, constant cruise v_c, a C2 transition to the final speed. Covering ell_f in t_di*
((2.4)/(2.5): ell_f = int v_d) fixes v_c as an affine function of ell_f, so the speed and
acceleration bounds of (2.3a) become an interval [ell_lo, ell_hi] on each path length, and the
arrival windows delta w_i = [ell_fi / vd_max, ell_fi / vd_min] and the margin delta w_am are
functions of the lengths only.

Optimization
------------
min  J = sum_i (ell_fi + w R_i^2 int kappa_i^2 d ell) / sum_i S_i, R_i = 1 / kappa_max,i, (total
length plus w times a smoothness term; S_i is a length scale) with SLSQP, subject to: (2.3b) on
a grid of u (curvature; flight-path angle; torsion, on a finer grid clustered towards the ends,
as 1 -+ s(kappa) tau / (kappa_floor tau_max) >= 0 with tau = (r' x r'') . r''' / |r' x r''|^2
and s a smooth upper bound of min(kappa, kappa_floor), the conservative smooth form of
``effective_torsion`` <= tau_max, which has no 1/kappa^2 singularity); (2.3a) through ell_lo <=
ell_fi <= ell_hi; delta w_am >= delta W_am (for a schedule, on the windows shifted by the
scheduled offsets t_di* - t_d1*); and clearance E: in space (2.4), for each grid point of path j
the distance to the nearest grid point of path k; in time (2.5), the distance between desired
positions on a grid of t_d (analytic Jacobian through the arc length and the coordination of the
profile; for a sequential mission the vehicles continue along the approach path after their
arrival). Every bound is tightened by ``design_margin``.

Verification
------------
The optimizer works on grids, so its answer is never trusted: the result (control points
exactly as written, repr floats) is checked with the independent functions of
``analysis.paths`` and ``analysis.timing`` (``path_feasibility`` for curvature, torsion and
flight-path angle with the foundation's torsion rule, the one ``fleetcert paths`` applies to the
written mission: tau counts as 0 only where kappa < ``paths.TORSION_KAPPA_FLOOR`` x max kappa;
``speed_feasibility``, ``min_separation_space``/``min_separation_time``, ``arrival_margin``).
As an extra, never a replacement, torsion is also checked on ``effective_torsion`` (kappa_floor =
torsion_floor kappa_max) with the exact Bézier formula on 4001 points of u plus a local
refinement (``torsion_check``); a planar path is recorded with tau = 0. A failed
check tightens that family of constraints (by at most half the bound; torsion also refines
its grid) and re-solves (at most three times); if it still fails, or SLSQP stops on an
infeasible point, ``PlanInfeasible(proven=False)`` ("no feasible plan found") names the binding
constraint: a local failure, no proof. Goals that are infeasible for a reason that can be
proven without optimizing (a vehicle that cannot reach its final point by its arrival time even
in a straight line, an arrival margin larger than any pair of windows allows, two end points
closer than E, incompatible speed transitions) are rejected before optimizing by ``precheck``
with ``PlanInfeasible(proven=True)`` ("infeasible plan").

All initial guesses are fixed functions of the goal (no randomness): two runs give identical
control points.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from scipy.optimize import minimize
from threadpoolctl import threadpool_limits

from analysis.errors import FleetcertError
from analysis.feasibility import BoundCheck, check_unit
from analysis.planning.bezier_problem import BezierProblem
from analysis.planning.goals import Goal
from analysis.planning.precheck import precheck
from analysis.planning.result import Plan, PlanInfeasible
from analysis.planning.speeds import cruise_interval, speed_transitions
from analysis.planning.verify import FAMILIES, relative_violation, tighten, unmet, verify

Array = np.ndarray


# --------------------------------------------------------------------------------------------
# Driver
# --------------------------------------------------------------------------------------------


FTOL = 1e-6
"""SLSQP's tolerance on the objective (and on the sum of constraint violations). J is
normalized to about 1, so 1e-6 is a millimetre per kilometre of path; a tighter tolerance only
polishes J: on ``plan_ring10`` the 176 iterations after the 20th changed it by < 1e-5."""


def _solve(problem: BezierProblem, x0: Array, max_iter: int):
    def fun(x):
        f, df, _, _ = problem.evaluate(x)
        return f, df

    cons = {
        "type": "ineq",
        "fun": lambda x: problem.evaluate(x)[2],
        "jac": lambda x: problem.evaluate(x)[3],
    }
    return minimize(
        fun,
        x0,
        jac=True,
        method="SLSQP",
        bounds=problem.bounds(),
        constraints=[cons],
        options={"maxiter": max_iter, "ftol": FTOL},
    )


def family(goal: Goal) -> str:
    """'chain' (``analysis.planning.chain``: planar turn-climb-turn pieces) for goals that
    change altitude between level end tangents, else 'bezier' (one curve per vehicle)."""
    from analysis.planning import chain

    level = all(chain.applies(vg) for vg in goal.vehicles)
    if goal.family == "chain" and not level:
        bad = next(vg.name for vg in goal.vehicles if not chain.applies(vg))
        raise FleetcertError(
            f"{goal.file}: planning.family = 'chain' needs level initial and final tangents "
            f"(flight-path angle 0); {bad} has a climbing or descending one"
        )
    if goal.family != "auto":
        return goal.family
    climbs = any(abs(vg.boundary.pf[2] - vg.boundary.p0[2]) > 1e-6 for vg in goal.vehicles)
    return "chain" if level and climbs else "bezier"


def plan(goal: Goal, *, rounds: int = 4) -> Plan:
    """Solve (2.4) or (2.5) for ``goal`` and return a plan that passed every independent check,
    or raise ``PlanInfeasible`` naming the binding constraint. Goals of the 'chain'
    ``family`` are planned with planar pieces first and, failing that, with one Bézier curve
    per vehicle; the first failure is reported.

    BLAS runs single-threaded meanwhile: the optimizer's dense algebra is on small matrices
    (tens to hundreds of variables), where threads cost more than they save."""
    start = time.perf_counter()
    precheck(goal)
    with threadpool_limits(limits=1, user_api="blas"):
        if family(goal) != "chain":
            return _plan_bezier(goal, start, rounds)
        from analysis.planning.chain import plan_chain

        try:
            return plan_chain(goal, start)
        except PlanInfeasible as first:
            if goal.family == "chain":
                raise
            try:
                return _plan_bezier(goal, start, rounds)
            except PlanInfeasible:
                raise first from None


def _plan_bezier(goal: Goal, start: float, rounds: int) -> Plan:
    base = goal.design_margin
    margins = {fam: base for fam in FAMILIES}
    margins["margin"] = 0.05  # s
    refine = 2
    names = tuple(vg.name for vg in goal.vehicles)
    res = None
    iterations = 0
    problem = BezierProblem(goal, margins, refine=refine)
    x = problem.x0()
    # Clearance rows only for the pairs that come within 5 E on the initial guess; the exact
    # verification checks every pair, and a pair it finds too close is added for the next round.
    pairs = problem.close_pairs(x)
    if not all(v.planar for v in problem.veh):
        # Phase 1 without the torsion constraints, whose linearization is poor far from a
        # solution; phase 2 (below) adds them, starting from the phase-1 optimum.
        phase1 = BezierProblem(goal, margins, frozenset({"torsion"}), pairs=pairs)
        first = _solve(phase1, x, goal.max_iterations)
        iterations += int(first.nit)
        x = first.x
    for rnd in range(1, rounds + 1):
        problem = BezierProblem(goal, margins, refine=refine, pairs=pairs)
        res = _solve(problem, x, goal.max_iterations)
        iterations += int(res.nit)
        x = res.x
        ctrl = [
            v.ctrl(x[problem.offsets[i] : problem.offsets[i + 1]])
            for i, v in enumerate(problem.veh)
        ]
        ver = verify(goal, ctrl)
        failed = ver.failed
        if not failed:
            return ver.plan(goal, ctrl, res, iterations, time.perf_counter() - start, rounds=rnd)
        worst = max(failed, key=lambda c: relative_violation(c[0]))
        fam_g, veh_g, val_g = problem.worst_group(x)
        if not res.success and val_g < -1e-6:
            # SLSQP stopped on an infeasible point: a local failure, not a proof. Report the
            # optimizer's most violated constraint group as the binding one.
            raise _optimizer_stopped(
                goal, names, failed, fam_g, veh_g, val_g, str(res.message), problem, x
            )
        # a violation between grid points: tighten the bound and, for torsion, refine its grid
        refine = min(refine * 2 ** tighten(margins, pairs, failed).count("torsion"), 16)
    assert res is not None
    raise unmet(
        goal, worst, f"still violated after {rounds} rounds of tightening the grid constraints"
    )


# optimizer constraint group -> (family of the verification checks, equation)
_GROUPS = {
    "curvature": ("curvature", "(2.3b)"),
    "torsion": ("torsion", "(2.3b)"),
    "flight-path angle": ("gamma", "(2.3b)"),
    "desired speed": ("speed", "(2.3a)"),
    "end parameterization": ("", ""),
    "arrival margin": ("margin", ""),
    "roll rate": ("roll", "(beyond 2.3)"),
    "spatial clearance": ("clearance", "(2.4)"),
    "clearance in time": ("clearance", "(2.5)"),
}


def _optimizer_stopped(
    goal: Goal,
    names: tuple[str, ...],
    failed: list[tuple[BoundCheck, tuple[int, ...], str]],
    group: str,
    vehicles: tuple[int, ...],
    value: float,
    message: str,
    problem: Any = None,
    x: Array | None = None,
) -> PlanInfeasible:
    """``PlanInfeasible(proven=False)`` naming the optimizer's most violated constraint group;
    worst value and bound come from the exact check of that family when it failed too, else the
    group's normalized grid value (>= 0 required) is reported."""
    family, eq = _GROUPS.get(group, ("", ""))
    if group == "arrival margin":
        eq = "(2.4)" if goal.deconfliction == "space" else "(2.5)"
    why = f"optimizer stopped: {message}"
    same = [f for f in failed if f[2] == family and set(f[1]) & set(vehicles)]
    same = same or [f for f in failed if f[2] == family]
    who = tuple(names[i] for i in vehicles)
    if same:
        c, _, _ = max(same, key=lambda f: relative_violation(f[0]))
        return PlanInfeasible(
            group, who, c.worst, c.bound, c.equation, why, proven=False, unit=check_unit(c)
        )
    if group == "desired speed" and problem is not None and x is not None and vehicles:
        # the length rows of (2.3a): report the cruise speed the path length asks for
        i = vehicles[0]
        v = problem.veh[i]
        ell = v.length(v.ctrl(x[problem.offsets[i] : problem.offsets[i + 1]]))
        vg = goal.vehicles[i]
        v0, T0, vf, T1 = speed_transitions(goal, vg)
        v_c = (ell - 0.5 * (v0 * T0 + vf * T1)) / (vg.arrival_time - 0.5 * (T0 + T1))
        lo, hi = cruise_interval(goal, vg)
        low = v_c < lo
        return PlanInfeasible(
            "minimum desired speed" if low else "maximum desired speed",
            who,
            v_c,
            lo if low else hi,
            "(2.3a)",
            f"{why}; the path of {ell:.1f} m asks for this cruise speed",
            proven=False,
            unit="m/s",
        )
    return PlanInfeasible(
        f"{group} (normalized grid constraint)", who, value, 0.0, eq, why, proven=False
    )

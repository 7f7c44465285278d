"""Cooperative trajectory generation (Sec. 2.2.1): every plan is re-checked here with the
independent checks of analysis.paths / analysis.timing, not with the planner's own records."""

from __future__ import annotations

import copy
import tomllib
from pathlib import Path

import numpy as np
import pytest

from analysis import paths as P
from analysis import timing as T
from analysis.missions import load_mission
from analysis.planning import PlanInfeasible, effective_torsion, parse_goal, plan, precheck
from analysis.planning.bezier import (
    bernstein_product,
    curvature,
    curvature_bound,
    derivative_matrices,
    evaluate,
    torsion,
)
from analysis.planning.samples import random_goal
from analysis.roll_rate import roll_rate_check

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _raw(name: str) -> dict:
    return tomllib.loads((EXAMPLES / name).read_text())


@pytest.fixture(scope="module")
def simultaneous():
    raw = _raw("plan_simultaneous_arrival.toml")
    goal = parse_goal(raw, "plan_simultaneous_arrival.toml")
    return goal, plan(goal)


# --- Bernstein form ---------------------------------------------------------------------------


def test_derivative_matrices_match_finite_differences():
    rng = np.random.default_rng(0)
    ctrl = rng.normal(size=(8, 3)) * 100
    u = np.linspace(0.05, 0.95, 7)
    M = derivative_matrices(7, u, 3)
    h = 1e-5
    for k in range(1, 4):
        up = derivative_matrices(7, u + h, 3)[k - 1] @ ctrl
        dn = derivative_matrices(7, u - h, 3)[k - 1] @ ctrl
        fd = (up - dn) / (2 * h)
        scale = np.abs(M[k] @ ctrl).max()
        np.testing.assert_allclose(M[k] @ ctrl, fd, rtol=0, atol=1e-6 * scale)


def test_bernstein_product_equals_pointwise_product():
    a, b = np.array([1.0, -2.0, 0.5]), np.array([3.0, 1.0, -1.0, 2.0])
    u = np.linspace(0, 1, 11)
    prod = bernstein_product(a, b)
    np.testing.assert_allclose(
        evaluate(prod[:, None], u)[:, 0],
        evaluate(a[:, None], u)[:, 0] * evaluate(b[:, None], u)[:, 0],
        atol=1e-12,
    )


def test_curvature_bound_is_certified_and_tight():
    ctrl = np.array(
        [[0, 0, 0], [300, 0, 0], [600, 100, -20], [800, 400, -40], [900, 800, -40]], dtype=float
    )
    dense = curvature(ctrl, np.linspace(0, 1, 20001)).max()
    path = P.path_from_bezier(ctrl)
    assert path.curvature(path.sample(4001)).max() == pytest.approx(dense, rel=1e-4)
    b4, b10 = curvature_bound(ctrl, depth=4), curvature_bound(ctrl, depth=10)
    assert b4 >= b10 >= dense
    assert b10 <= 1.01 * dense


def test_bezier_torsion_matches_twisted_cubic_closed_form():
    # r(u) = (u, u^2, u^3): r' x r'' = (6u^2, -6u, 2), tau = 3 / (9u^4 + 9u^2 + 1),
    # kappa = |r' x r''| / |r'|^3
    ctrl = np.array([[0, 0, 0], [1 / 3, 0, 0], [2 / 3, 1 / 3, 0], [1, 1, 1]], dtype=float)
    u = np.linspace(0, 1, 11)
    k, t = torsion(ctrl, u)
    np.testing.assert_allclose(t, 3 / (9 * u**4 + 9 * u**2 + 1), rtol=1e-12)
    c = np.stack([6 * u**2, -6 * u, 2 + 0 * u], axis=1)
    rp = np.stack([1 + 0 * u, 2 * u, 3 * u**2], axis=1)
    np.testing.assert_allclose(
        k, np.linalg.norm(c, axis=1) / np.linalg.norm(rp, axis=1) ** 3, rtol=1e-12
    )
    # a straight line has no osculating plane: tau reported as 0
    _, t_line = torsion(np.array([[0, 0, 0], [1, 1, 0], [2, 2, 0.0]]), u)
    assert np.all(t_line == 0.0)


def test_effective_torsion_is_tau_above_the_floor_and_kappa_tau_below():
    kf = 1e-3
    kappa = np.array([0.0, 0.5e-3, 1e-3, 5e-3])
    tau = np.array([7.0, -0.02, 0.004, -0.004])
    np.testing.assert_allclose(effective_torsion(kappa, tau, kf), [0.0, 0.01, 0.004, 0.004])


# --- plans --------------------------------------------------------------------------------------


def test_simultaneous_arrival_plan_passes_independent_checks(simultaneous):
    goal, result = simultaneous
    assert goal.n == 3
    E = goal.clearance
    lengths = []
    for vg, ctrl in zip(goal.vehicles, result.control_points, strict=True):
        path = P.path_from_bezier(ctrl, name=vg.name)
        lengths.append(path.length)
        lim = vg.limits
        for c in P.path_feasibility(
            path,
            kappa_max=lim["kappa_max"],
            tau_max=lim["tau_max"],
            gamma_min=lim["gamma_min"],
            gamma_max=lim["gamma_max"],
        ):
            assert c.ok, c
        prof = T.profile_for_arrival(
            path.length,
            vg.arrival_time,
            vg.boundary.vf,
            transition=goal.transition,
            v_initial=vg.boundary.v0,
            initial_transition=goal.initial_transition,
        )
        for c in T.speed_feasibility(
            prof, vd_min=lim["vd_min"], vd_max=lim["vd_max"], a_max=lim["a_max"]
        ):
            assert c.ok, c
        # the planner's profile is that of profile_for_arrival for the same length
        t = np.linspace(0, vg.arrival_time, 101)
        planned = result.profiles[goal.vehicles.index(vg)]
        np.testing.assert_allclose(planned.speed(t), prof.speed(t), rtol=1e-12)
        # boundary conditions: end points, directions, zero end curvature
        b = vg.boundary
        np.testing.assert_allclose(path.position(0.0), b.p0, atol=1e-9)
        np.testing.assert_allclose(path.position(path.length), b.pf, atol=1e-6)
        np.testing.assert_allclose(path.tangent(0.0), b.t0, atol=1e-9)
        np.testing.assert_allclose(path.tangent(path.length), b.tf, atol=1e-9)
        assert curvature(ctrl, [0.0, 1.0]).max() < 1e-12
    sep = T.min_separation_space([P.path_from_bezier(c) for c in result.control_points])
    assert sep.distance >= E
    vmin = [vg.limits["vd_min"] for vg in goal.vehicles]
    vmax = [vg.limits["vd_max"] for vg in goal.vehicles]
    assert T.arrival_margin(lengths, vmin, vmax) >= goal.arrival_margin
    lo, hi = T.arrival_window(lengths, vmin, vmax)
    assert np.all(lo <= 85.0) and np.all(hi >= 85.0)  # t_d* in every arrival window
    assert 1500 < min(lengths) and max(lengths) < 2300  # Sec. 4.4.1: paths of ~1.8-2.2 km


def test_plan_is_deterministic(simultaneous):
    goal, first = simultaneous
    second = plan(goal)
    for a, b in zip(first.control_points, second.control_points, strict=True):
        assert np.array_equal(a, b)


def _sim_goal(changes: dict):
    raw = copy.deepcopy(_raw("plan_simultaneous_arrival.toml"))
    for (i, key), value in changes.items():
        if i is None:
            raw["planning"][key] = value
        else:
            raw["vehicles"][i]["boundary"][key] = value
    return parse_goal(raw, "goal.toml")


def test_arrival_window_that_misses_t_d_star_is_infeasible():
    goal = _sim_goal({(2, "initial_position"): [-3000.0, -300.0, -350.0]})
    with pytest.raises(PlanInfeasible) as exc:
        plan(goal)
    err = exc.value
    assert err.proven and str(err).startswith("infeasible plan: arrival window")
    assert err.constraint.startswith("arrival window")
    assert err.vehicles == ("uav3",)
    assert err.worst > err.bound == 85.0


def test_arrival_margin_larger_than_windows_allow_is_infeasible():
    goal = _sim_goal({(None, "arrival_margin"): "120 s"})
    with pytest.raises(PlanInfeasible) as exc:
        plan(goal)
    err = exc.value
    assert err.constraint == "arrival margin delta w_am"
    # hand bound: (longest admissible path)/vd_min - (shortest)/vd_max < 120 s
    assert err.worst < 120.0 == err.bound


def test_same_final_point_makes_spatial_clearance_infeasible():
    goal = _sim_goal({(1, "final_position"): [1955.701504, -126.0, -300.0]})
    with pytest.raises(PlanInfeasible) as exc:
        plan(goal)
    err = exc.value
    assert err.constraint == "spatial clearance"
    assert err.vehicles == ("uav1", "uav2")
    assert err.worst == 0.0  # the same final point
    assert err.bound == 125.0


def test_incompatible_speed_transitions_are_infeasible():
    goal = _sim_goal(
        {
            (0, "initial_speed"): "32 m/s",
            (None, "transition"): "2 s",
            (None, "initial_transition"): "2 s",
        }
    )
    with pytest.raises(PlanInfeasible) as exc:
        plan(goal)
    assert exc.value.constraint == "maximum |desired acceleration|"
    assert exc.value.vehicles == ("uav1",)
    assert exc.value.worst == pytest.approx(1.875 * 12 / 4)


def test_goal_errors_name_file_and_key():
    raw = copy.deepcopy(_raw("plan_simultaneous_arrival.toml"))
    del raw["vehicles"][1]["boundary"]["final_speed"]
    with pytest.raises(Exception, match=r"goal.toml: vehicles\[2\].boundary.final_speed"):
        parse_goal(raw, "goal.toml")
    raw = copy.deepcopy(_raw("plan_simultaneous_arrival.toml"))
    raw["planning"]["degre"] = 7
    with pytest.raises(Exception, match=r"planning.degre: unknown key"):
        parse_goal(raw, "goal.toml")


# --- ten vehicles: line abreast to a ring (deconfliction in time) -------------------------------


def test_ring10_simultaneous_arrival_in_time_passes_independent_checks():
    goal = parse_goal(_raw("plan_ring10.toml"), "plan_ring10.toml")
    result = plan(goal)
    assert goal.n == 10 and goal.deconfliction == "time"
    paths, profiles = [], []
    for vg, ctrl in zip(goal.vehicles, result.control_points, strict=True):
        path = P.path_from_bezier(ctrl, name=vg.name)
        lim = vg.limits
        for c in P.path_feasibility(
            path,
            kappa_max=lim["kappa_max"],
            tau_max=lim["tau_max"],  # level paths: tau = 0
            gamma_min=lim["gamma_min"],
            gamma_max=lim["gamma_max"],
        ):
            assert c.ok, c
        prof = T.profile_for_arrival(path.length, 87.0, 20.0, transition=goal.transition)
        for c in T.speed_feasibility(prof, vd_min=18.0, vd_max=32.0, a_max=1.0):
            assert c.ok, c
        np.testing.assert_allclose(path.position(path.length), vg.boundary.pf, atol=1e-6)
        assert prof.distance == pytest.approx(path.length, rel=1e-9)
        paths.append(path)
        profiles.append(prof)
    # clearance in time (2.5) with the timing module, on its own grid and refinement
    sep = T.min_separation_time(paths, profiles)
    assert sep.distance >= goal.clearance == 100.0
    # simultaneous arrival: every window contains t_d* = 87 s with the required margin
    lengths = [p.length for p in paths]
    lo, hi = T.arrival_window(lengths, [18.0] * 10, [32.0] * 10)
    assert np.all(lo <= 87.0) and np.all(hi >= 87.0)
    assert T.arrival_margin(lengths, [18.0] * 10, [32.0] * 10) >= 5.0
    # the shortest chords (1407.5 m) had to be lengthened to keep the cruise >= 18 m/s:
    # ell >= 18 (87 - 12.5) + 20 * 12.5 = 1591 m
    assert min(lengths) >= 1591.0


# --- non-planar boundary data (Fig. 3.4 style: left then right turn, climbing) ---------------


def test_climbing_left_right_turns_are_planned_as_planar_pieces_with_zero_torsion():
    goal = parse_goal(_raw("plan_climbing_turns.toml"), "plan_climbing_turns.toml")
    result = plan(goal)
    assert result.family == "chain"
    (pieces,) = result.control_points
    vg = goal.vehicles[0]
    lim = vg.limits
    assert lim["tau_max"] == 0.01  # the ordinary torsion bound: no relaxed tau_max
    path = P.path_from_bezier(pieces)
    # boundary data: 200 m -> 400 m, north -> north-east
    np.testing.assert_allclose(path.position(0.0), [0, 0, -200], atol=1e-9)
    np.testing.assert_allclose(path.tangent(0.0), [1, 0, 0], atol=1e-9)
    np.testing.assert_allclose(path.position(path.length), [2400, -600, -400], atol=1e-6)
    np.testing.assert_allclose(path.tangent(path.length), [0.5**0.5, 0.5**0.5, 0], atol=1e-9)
    # every piece is planar (its control points in one plane) and the whole path is not
    for Q in pieces:
        assert np.linalg.svd(Q - Q.mean(axis=0), compute_uv=False)[-1] < 1e-6
    allp = np.vstack(pieces)
    assert np.linalg.svd(allp - allp.mean(axis=0), compute_uv=False)[-1] > 10.0
    # turns are level, the climb is on a straight stretch in plan view
    assert np.ptp(pieces[0][:, 2]) == 0.0 and np.ptp(pieces[2][:, 2]) == 0.0
    c = pieces[1][:, :2] - pieces[1][0, :2]
    assert np.abs(c[:, 0] * c[-1, 1] - c[:, 1] * c[-1, 0]).max() < 1e-6 * np.hypot(*c[-1]) ** 2
    # pieces meet where the curvature is zero (so the osculating plane may switch there)
    for Q in pieces:
        assert curvature(Q, [0.0, 1.0]).max() < 1e-12
    # left turn first, then right: the heading psi falls on the first turn only, to the
    # climb's heading (more than 5 deg left of north), stays there along the climb and rises
    # to 45 deg on the second turn only. (psi is constant along the climb to round-off,
    # ~1e-13 deg over ~1.9 km, so *where* on it psi.min() falls is decided by the last bits
    # of the optimum and changes with the SLSQP build: no argmin of psi here.)
    ell = path.sample(4001)
    t = path.tangent(ell)
    psi = np.degrees(np.arctan2(t[:, 1], t[:, 0]))
    ends = np.cumsum([P.path_from_bezier([Q]).length for Q in pieces])
    np.testing.assert_allclose(ends[-1], path.length, rtol=1e-9)
    dpsi = np.diff(psi)  # on the sample steps [ell[i], ell[i + 1]]
    falls, rises = ell[:-1][dpsi < -1e-6], ell[1:][dpsi > 1e-6]  # their first, last ends
    assert falls.size and rises.size
    assert falls.max() < ends[0] < ends[1] < rises.min()
    climb = psi[(ell > ends[0]) & (ell < ends[1])]
    assert np.ptp(climb) < 1e-6 and climb.max() < -5.0 and psi.min() > climb.min() - 1e-6
    for chk in P.path_feasibility(
        path,
        kappa_max=lim["kappa_max"],
        tau_max=lim["tau_max"],
        gamma_min=lim["gamma_min"],
        gamma_max=lim["gamma_max"],
    ):
        assert chk.ok, chk
    assert np.abs(path.torsion(ell)).max() == 0.0
    k_b, t_b = torsion(pieces[0], np.linspace(0, 1, 2001))
    assert np.abs(t_b).max() < 1e-9  # exact Bezier torsion of a level turn
    prof = result.profiles[0]
    rr = roll_rate_check(path, prof, lim["roll_rate_max"])
    assert rr.ok and rr.worst > 0.0


def _assert_plan_passes_independent_checks(goal, result):
    paths = [P.path_from_bezier(c, name=vg.name)
             for vg, c in zip(goal.vehicles, result.control_points, strict=True)]  # fmt: skip
    for vg, path, prof in zip(goal.vehicles, paths, result.profiles, strict=True):
        lim = vg.limits
        for chk in P.path_feasibility(
            path,
            kappa_max=lim["kappa_max"],
            tau_max=lim["tau_max"],
            gamma_min=lim["gamma_min"],
            gamma_max=lim["gamma_max"],
        ):
            assert chk.ok, (vg.name, chk)
        for chk in T.speed_feasibility(
            prof, vd_min=lim["vd_min"], vd_max=lim["vd_max"], a_max=lim["a_max"]
        ):
            assert chk.ok, (vg.name, chk)
        assert roll_rate_check(path, prof, lim["roll_rate_max"]).ok
        np.testing.assert_allclose(path.position(path.length), vg.boundary.pf, atol=1e-6)
        np.testing.assert_allclose(path.tangent(0.0), vg.boundary.t0, atol=1e-9)
    if goal.deconfliction == "space":
        sep = T.min_separation_space(paths)
    else:
        sep = T.min_separation_time(paths, list(result.profiles))
    assert sep.distance >= goal.clearance
    vmin = [vg.limits["vd_min"] for vg in goal.vehicles]
    vmax = [vg.limits["vd_max"] for vg in goal.vehicles]
    assert T.arrival_margin([p.length for p in paths], vmin, vmax) >= goal.arrival_margin


@pytest.mark.parametrize("mode, seed", [("space", 3), ("time", 0)])
def test_random_3d_goal_with_three_vehicles_is_planned(mode, seed):
    """A goal of the issue-13 family (analysis.planning.samples): altitude changes up to
    +-120 m and heading changes up to +-50 deg over 2-2.6 km, deconflicted in space or time."""
    goal = parse_goal(random_goal(3, seed, deconfliction=mode), f"random{seed}.toml")
    dz = [abs(vg.boundary.pf[2] - vg.boundary.p0[2]) for vg in goal.vehicles]
    assert max(dz) > 20.0
    result = plan(goal)
    assert result.family == "chain"
    _assert_plan_passes_independent_checks(goal, result)
    for pieces in result.control_points:
        assert all(np.linalg.svd(Q - Q.mean(axis=0), compute_uv=False)[-1] < 1e-6
                   for Q in pieces)  # fmt: skip


def test_random_goals_follow_the_stated_family():
    for n in (3, 5, 10):
        for seed in range(5):
            goal = parse_goal(random_goal(n, seed), "g.toml")
            assert goal.n == n
            for vg in goal.vehicles:
                b = vg.boundary
                assert abs(b.pf[2] - b.p0[2]) <= 120.0
                chord = np.linalg.norm((b.pf - b.p0)[:2])
                assert 2000.0 <= chord <= 2600.0
                cr = b.t0[0] * b.tf[1] - b.t0[1] * b.tf[0]
                dpsi = np.degrees(np.arctan2(cr, b.t0[:2] @ b.tf[:2]))
                assert abs(dpsi) <= 50.0 + 1e-9
            precheck(goal)  # not provably infeasible


def test_roll_rate_of_a_planar_bezier_matches_the_derivative_of_its_curvature():
    ctrl = np.array([[0, 0, 0], [300, 0, 0], [600, 0, 0], [900, 200, 0], [1000, 600, 0.0]])
    path = P.path_from_bezier(ctrl)
    ell = np.linspace(50.0, path.length - 50.0, 401)
    from analysis.roll_rate import curvature_rate

    _, rate = curvature_rate(path, ell)
    k1, k2 = path.k1k2(ell)
    h = 1e-3
    k1p, k2p = path.k1k2(ell + h)
    k1m, k2m = path.k1k2(ell - h)
    fd = np.hypot(k1p - k1m, k2p - k2m) / (2 * h)
    np.testing.assert_allclose(rate, fd, rtol=1e-4, atol=1e-12)
    chk = roll_rate_check(path, 25.0, np.radians(30.0))
    assert chk.worst == pytest.approx(25.0**3 / 9.80665 * curvature_rate(path)[1].max(), rel=1e-3)


def test_failure_messages_carry_physical_units():
    err = PlanInfeasible("roll rate", ("uav2",), np.radians(40.0), np.radians(30.0), "",
                         proven=False, unit="deg/s")  # fmt: skip
    assert "for uav2: worst value 40 deg/s, bound 30 deg/s" in str(err)
    err = PlanInfeasible("minimum desired speed", ("uav1",), 12.443, 18.0, "(2.3a)", unit="m/s")
    assert "worst value 12.443 m/s, bound 18 m/s" in str(err)


def test_sequential_landing_from_the_hand_built_boundary_conditions():
    goal = parse_goal(_raw("plan_sequential_landing.toml"), "plan_sequential_landing.toml")
    hand = load_mission(EXAMPLES / "sequential_landing.toml")
    for vg, path in zip(goal.vehicles, hand.paths, strict=True):
        np.testing.assert_allclose(vg.boundary.p0, path.position(0.0), atol=1e-5)
        np.testing.assert_allclose(vg.boundary.t0, path.tangent(0.0), atol=1e-9)
        np.testing.assert_allclose(vg.boundary.pf, path.position(path.length), atol=1e-5)
        np.testing.assert_allclose(vg.boundary.tf, path.tangent(path.length), atol=1e-9)
    assert [vg.arrival_time for vg in goal.vehicles] == [65.0, 95.0, 125.0]
    result = plan(goal)
    for vg, ctrl in zip(goal.vehicles, result.control_points, strict=True):
        q = ctrl - ctrl.mean(axis=0)
        assert np.linalg.svd(q, compute_uv=False)[-1] > 1.0  # turning while descending
        k_b, t_b = torsion(ctrl, np.linspace(0, 1, 20001))
        kf = goal.torsion_floor * vg.limits["kappa_max"]
        assert effective_torsion(k_b, t_b, kf).max() <= vg.limits["tau_max"]
    # determinism in time mode (two phases, several rounds possible)
    again = plan(goal)
    for a, b in zip(result.control_points, again.control_points, strict=True):
        assert np.array_equal(a, b)


def test_simultaneous_goal_matches_the_hand_built_boundary_conditions():
    goal = parse_goal(_raw("plan_simultaneous_arrival.toml"), "plan_simultaneous_arrival.toml")
    hand = load_mission(EXAMPLES / "simultaneous_arrival.toml")
    for vg, path in zip(goal.vehicles, hand.paths, strict=True):
        np.testing.assert_allclose(vg.boundary.p0, path.position(0.0), atol=1e-5)
        np.testing.assert_allclose(vg.boundary.pf, path.position(path.length), atol=1e-5)
        np.testing.assert_allclose(vg.boundary.tf, path.tangent(path.length), atol=1e-9)


def test_time_clearance_larger_than_the_initial_spacing_is_infeasible():
    raw = _raw("plan_ring10.toml")
    raw["planning"]["clearance"] = "200 m"  # the line abreast is 150 m apart at t_d = 0
    with pytest.raises(PlanInfeasible) as exc:
        plan(parse_goal(raw, "ring.toml"))
    err = exc.value
    assert err.constraint == "clearance in time" and err.equation == "(2.5)"
    assert err.vehicles == ("uav1", "uav2")
    assert err.worst == pytest.approx(150.0) and err.bound == 200.0


def test_optimizer_stop_is_reported_as_no_plan_found_naming_its_most_violated_group(monkeypatch):
    """A local SLSQP failure proves nothing about the goal: the message must not say
    "infeasible", and headline and values name the optimizer's most violated group."""
    from scipy.optimize import OptimizeResult

    from analysis.planning import optimize as O

    goal = parse_goal(_raw("plan_simultaneous_arrival.toml"), "goal.toml")
    seen = {}

    def stopped(problem, x0, max_iter):
        x = x0.copy()
        rng = np.random.default_rng(0)
        for i in range(len(problem.veh)):  # kink the interior control points
            a, b = problem.offsets[i] + 4, problem.offsets[i + 1]
            x[a:b] += rng.normal(size=b - a) * np.abs(x[a:b]).max() * 0.3
        seen["group"] = problem.worst_group(x)
        seen["ctrl"] = [
            v.ctrl(x[problem.offsets[i] : problem.offsets[i + 1]])
            for i, v in enumerate(problem.veh)
        ]
        return OptimizeResult(x=x, success=False, nit=1, message="Iteration limit reached", fun=0)

    monkeypatch.setattr(O, "_solve", stopped)
    with pytest.raises(PlanInfeasible) as exc:
        plan(goal)
    err = exc.value
    group, veh, _ = seen["group"]
    assert not err.proven and "infeasible" not in str(err)
    assert (group, veh) == ("flight-path angle", (1,))
    assert err.constraint == group and err.vehicles == ("uav2",)
    assert str(err).startswith(
        "no feasible plan found (optimizer stopped: Iteration limit reached): "
        "flight-path angle (2.3b) for uav2: worst value"
    )
    # independent: the steepest descent of uav2's Bezier curve, gamma = -asin(r'_z / |r'|) (NED)
    u = np.linspace(0.0, 1.0, 200_001)
    d1 = derivative_matrices(goal.degree, u, 1)[1] @ seen["ctrl"][1]
    gamma = -np.arcsin(d1[:, 2] / np.linalg.norm(d1, axis=1))
    assert err.worst == pytest.approx(gamma.min(), abs=1e-6)
    assert err.worst < err.bound == pytest.approx(np.radians(-15.0))


def test_chain_family_needs_level_end_tangents():
    from analysis.errors import FleetcertError

    raw = _raw("plan_sequential_landing.toml")
    raw["planning"]["family"] = "chain"
    with pytest.raises(FleetcertError, match=r"family = 'chain' needs level .* uav1"):
        plan(parse_goal(raw, "seq.toml"))

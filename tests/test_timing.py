"""Speed profiles, coordination maps (2.13), Appendix B.1, arrival windows and deconfliction."""

from __future__ import annotations

import time

import numpy as np
import pytest
from scipy import integrate

from analysis import timing
from analysis.errors import MissionError
from analysis.timing import (
    ChainedPath,
    Separation,
    SpeedProfile,
    _min_squared_distance,
    arrival_margin,
    arrival_schedule,
    arrival_window,
    clearance_check,
    coordination_map,
    coordination_state,
    coordination_state_rate,
    desired_position,
    min_separation_pruned,
    min_separation_space,
    min_separation_time,
    normalized_abscissa,
    profile_for_arrival,
    sequential_coordination_state,
    space_separation,
    speed_feasibility,
    time_separation,
)


class Line:
    """Straight path p(ell) = start + ell * u (unit u)."""

    def __init__(self, start, direction, length, name="line"):
        self.start = np.asarray(start, float)
        u = np.asarray(direction, float)
        self.u = u / np.linalg.norm(u)
        self.length = float(length)
        self.name = name

    def position(self, ell):
        ell = np.asarray(ell, float)
        return self.start + ell[..., None] * self.u


class Circle:
    """Horizontal circular arc of radius R about center, starting at angle phase."""

    def __init__(self, center, radius, angle=2 * np.pi, phase=0.0):
        self.c, self.R, self.phase = np.asarray(center, float), float(radius), phase
        self.length = self.R * angle

    def position(self, ell):
        th = self.phase + np.asarray(ell, float) / self.R
        z = np.full_like(th, self.c[2])
        return np.stack([self.c[0] + self.R * np.cos(th), self.c[1] + self.R * np.sin(th), z], -1)


def smooth_example() -> SpeedProfile:
    return SpeedProfile.smoothstep([0, 20, 50, 70, 85], [28, 28, 22, 22, 20], continuity=2)


# --- profiles -------------------------------------------------------------------------------
def test_constant_profile_gives_linear_abscissa_and_linear_eta():
    p = SpeedProfile.constant(24.0, 80.0)
    t = np.linspace(0, 80, 17)
    np.testing.assert_allclose(p.abscissa(t), 24.0 * t, rtol=1e-15)
    np.testing.assert_allclose(normalized_abscissa(p, 1920.0, t), t / 80.0, rtol=1e-15)
    x = np.linspace(0, 1, 13)
    np.testing.assert_allclose(coordination_map(p, 1920.0, x), 80.0 * x, rtol=1e-14, atol=1e-13)
    assert p.acceleration_extreme()[0] == 0.0


def test_piecewise_linear_abscissa_is_hand_quadratic_and_inverse_is_its_root():
    # v = 20 + t on [0, 10], then v = 30 - 2 (t - 10) on [10, 20]
    p = SpeedProfile.piecewise_linear([0, 10, 20], [20, 30, 10])
    t = np.array([0.0, 3.0, 10.0, 14.0, 20.0])
    s = np.where(t <= 10, 20 * t + t**2 / 2, 250 + 30 * (t - 10) - (t - 10) ** 2)
    np.testing.assert_allclose(p.abscissa(t), s, rtol=1e-15)
    assert p.distance == pytest.approx(450.0, rel=1e-15)
    np.testing.assert_allclose(p.acceleration([5.0, 15.0]), [1.0, -2.0])
    # eta by the quadratic formula on each piece
    x = np.array([0.1, 0.5, 0.9])
    sx = 450.0 * x
    t1 = -20 + np.sqrt(400 + 2 * sx)
    t2 = 10 + (30 - np.sqrt(900 - 4 * (sx - 250))) / 2
    np.testing.assert_allclose(
        coordination_map(p, 450.0, x), np.where(sx <= 250, t1, t2), rtol=1e-14
    )


@pytest.mark.parametrize("continuity, peak", [(1, 1.5), (2, 1.875)])
def test_smoothstep_transition_continuity_peak_acceleration_and_exact_integral(continuity, peak):
    p = SpeedProfile.smoothstep([0, 20, 50, 85], [28, 28, 22, 20], continuity=continuity)
    eps = 1e-7
    for tk in (20.0, 50.0):  # speed continuous, acceleration zero on both sides of every knot
        assert p.speed(tk - eps) == pytest.approx(p.speed(tk + eps), abs=1e-5)
        assert abs(p.acceleration(tk - eps)) < 1e-5 and abs(p.acceleration(tk + eps)) < 1e-5
    amax, ta = p.acceleration_extreme()
    assert amax == pytest.approx(peak * 6.0 / 30.0, rel=1e-12)
    assert ta == pytest.approx(35.0, rel=1e-9)  # mid-transition
    quad = integrate.quad(lambda t: float(p.speed(t)), 0, 85, points=[20, 50], epsabs=1e-11)[0]
    assert p.distance == pytest.approx(quad, rel=1e-12)
    # a smoothstep covers the mean of its end speeds
    assert p.distance == pytest.approx(28 * 20 + 25 * 30 + 21 * 35, rel=1e-14)
    t = np.linspace(0, 85, 9)
    num = [
        integrate.quad(lambda s: float(p.speed(s)), 0, ti, points=[k for k in (20, 50) if k < ti])[
            0
        ]
        for ti in t
    ]
    np.testing.assert_allclose(p.abscissa(t), num, rtol=1e-10, atol=1e-9)
    # the second method: acceleration is the derivative of the speed
    tt = np.array([27.0, 41.0, 66.0])
    fd = (p.speed(tt + 1e-5) - p.speed(tt - 1e-5)) / 2e-5
    np.testing.assert_allclose(p.acceleration(tt), fd, atol=1e-7)


def test_then_concatenates_two_phases():
    a, b = SpeedProfile.constant(25.0, 40.0), SpeedProfile.piecewise_linear([0, 10], [20, 30])
    c = a.then(b)
    assert c.t_final == 50.0 and c.distance == pytest.approx(1000.0 + 250.0)
    assert c.speed(45.0) == pytest.approx(25.0)
    assert c.abscissa(45.0) == pytest.approx(1000.0 + 20 * 5 + 5**2 / 2)


def test_profile_validation_errors_name_the_variable():
    with pytest.raises(MissionError, match="strictly increasing.*times\\[2\\]"):
        SpeedProfile.piecewise_linear([0, 10, 10], [20, 20, 20])
    with pytest.raises(MissionError, match="nonnegative.*v_d"):
        SpeedProfile.piecewise_linear([0, 10, 20], [20, -5, 20])
    with pytest.raises(MissionError, match="times\\[0\\] must be 0"):
        SpeedProfile.piecewise_linear([1, 10], [20, 20])
    with pytest.raises(MissionError, match="t_d must lie in"):
        SpeedProfile.constant(20.0, 10.0).speed(11.0)
    with pytest.raises(MissionError, match="continuity"):
        SpeedProfile.smoothstep([0, 1], [1, 2], continuity=3)
    with pytest.raises(MissionError, match="ell' must lie in"):
        coordination_map(SpeedProfile.constant(20.0, 10.0), 200.0, 1.5)
    with pytest.raises(MissionError, match="ell_f = 250.*covers"):
        coordination_map(SpeedProfile.constant(20.0, 10.0), 250.0, 0.5)
    with pytest.raises(MissionError, match="v_d > 0"):
        coordination_map(SpeedProfile.piecewise_linear([0, 10, 20], [20, 0, 20]), 200.0, 0.5)


# --- coordination maps (2.13) and Appendix B.1 -----------------------------------------------
@pytest.mark.parametrize(
    "profile",
    [smooth_example(), SpeedProfile.piecewise_linear([0, 30, 60, 85], [30, 18, 26, 20])],
    ids=["smoothstep", "piecewise_linear"],
)
def test_appendix_b1_eta_slope_is_ell_f_over_vd_and_maps_are_inverse(profile):
    ell_f = profile.distance
    x = np.linspace(0.02, 0.98, 49)
    eta = coordination_map(profile, ell_f, x)
    np.testing.assert_allclose(normalized_abscissa(profile, ell_f, eta), x, rtol=1e-13)
    t = np.linspace(0, profile.t_final, 31)
    back = coordination_map(profile, ell_f, normalized_abscissa(profile, ell_f, t))
    np.testing.assert_allclose(back, t, atol=1e-11)
    h = 1e-6
    slope = (coordination_map(profile, ell_f, x + h) - coordination_map(profile, ell_f, x - h)) / (
        2 * h
    )
    np.testing.assert_allclose(slope, ell_f / profile.speed(eta), rtol=1e-6)
    assert coordination_map(profile, ell_f, 0.0) == 0.0
    assert coordination_map(profile, ell_f, 1.0) == pytest.approx(profile.t_final, rel=1e-14)


def test_coordination_state_is_eta_of_ell_over_ell_f_and_rate_is_one_at_desired_speed():
    p = smooth_example()
    ell_f = p.distance
    ell = np.array([100.0, 900.0, 1500.0])
    np.testing.assert_allclose(
        coordination_state(p, ell_f, ell), coordination_map(p, ell_f, ell / ell_f)
    )
    # a virtual target on the desired schedule, ell(t) = int_0^t v_d: xi(t) = t, xi_dot = 1
    t = np.array([10.0, 35.0, 60.0, 80.0])
    xi = coordination_state(p, ell_f, p.abscissa(t))
    np.testing.assert_allclose(xi, t, atol=1e-11)
    np.testing.assert_allclose(coordination_state_rate(p, xi, p.speed(t)), 1.0, rtol=1e-12)
    # a target flying at 1.1 v_d(xi): xi_dot = 1.1, checked by finite differences of xi(ell(t))
    ell0, ell_dot = 800.0, 1.1 * float(p.speed(coordination_state(p, ell_f, 800.0)))
    dt = 1e-4
    fd = (
        coordination_state(p, ell_f, ell0 + ell_dot * dt)
        - coordination_state(p, ell_f, ell0 - ell_dot * dt)
    ) / (2 * dt)
    assert fd == pytest.approx(1.1, rel=1e-6)


def test_extrapolated_eta_continues_at_the_end_speeds():
    p = smooth_example()
    ell_f = p.distance
    assert coordination_map(p, ell_f, 1.1, extrapolate=True) == pytest.approx(
        85.0 + 0.1 * ell_f / 20.0, rel=1e-12
    )
    assert coordination_map(p, ell_f, -0.01, extrapolate=True) == pytest.approx(
        -0.01 * ell_f / 28.0, rel=1e-12
    )


# --- generator and feasibility (2.3a) ---------------------------------------------------------
def test_profile_for_arrival_covers_ell_f_and_ends_at_v_final_sec_4_4_1():
    # Section 4.4.1: ell_f = 2084.8 m, t_d* = 85 s, final speed 20 m/s
    p = profile_for_arrival(2084.8, 85.0, 20.0, transition=20.0, vd_min=18, vd_max=32, a_max=1)
    assert p.t_final == 85.0
    assert p.distance == pytest.approx(2084.8, rel=1e-14)
    quad = integrate.quad(lambda t: float(p.speed(t)), 0, 85, points=[65], epsabs=1e-10)[0]
    assert quad == pytest.approx(2084.8, rel=1e-11)
    assert p.speed(85.0) == pytest.approx(20.0, rel=1e-14)
    assert p.speed(0.0) == pytest.approx((2084.8 - 200.0) / 75.0, rel=1e-14)  # hand closed form
    q = profile_for_arrival(
        1609.0, 65.0, 20.0, transition=15.0, v_initial=22.0, initial_transition=10.0
    )
    assert q.distance == pytest.approx(1609.0, rel=1e-14)
    assert q.speed(0.0) == 22.0 and q.speed(65.0) == pytest.approx(20.0)
    v_c = (1609.0 - (22.0 * 10 + 20.0 * 15) / 2) / (65.0 - 12.5)
    assert q.speed(30.0) == pytest.approx(v_c, rel=1e-14)


def test_profile_for_arrival_errors_name_the_violated_bound():
    with pytest.raises(MissionError, match="vd_max = 32"):
        profile_for_arrival(2221.0, 60.0, 20.0, transition=20.0, vd_max=32.0)
    with pytest.raises(MissionError, match="vd_min = 18"):
        profile_for_arrival(1806.4, 120.0, 20.0, transition=20.0, vd_min=18.0)
    with pytest.raises(MissionError, match="a_max"):
        profile_for_arrival(2221.0, 70.0, 20.0, transition=2.0, a_max=1.0)
    with pytest.raises(MissionError, match="no positive cruise speed"):
        profile_for_arrival(100.0, 85.0, 20.0, transition=20.0)
    with pytest.raises(MissionError, match="transition"):
        profile_for_arrival(2000.0, 85.0, 20.0, transition=0.0)


def test_speed_feasibility_eq_2_3a_reports_worst_values_and_times():
    p = SpeedProfile.piecewise_linear([0, 30, 60, 85], [30, 18, 26, 20])
    vmin, vmax, acc = speed_feasibility(p, vd_min=18.5, vd_max=32.0, a_max=0.3)
    assert (vmin.worst, vmin.where, vmin.ok) == (18.0, 30.0, False)
    assert (vmax.worst, vmax.where, vmax.ok) == (30.0, 0.0, True)
    assert acc.worst == pytest.approx(0.4) and acc.where == 0.0 and not acc.ok
    assert all(c.equation == "(2.3a)" for c in (vmin, vmax, acc))
    with pytest.raises(MissionError, match="vd_min"):
        speed_feasibility(p, vd_min=0.0, vd_max=32.0, a_max=1.0)


# --- arrival windows and margin (Sec. 2.2.1) ---------------------------------------------------
def test_arrival_margin_of_sec_4_4_1_paths_by_hand():
    lengths = [2084.8, 1806.4, 2221.0]
    t_min, t_max = arrival_window(lengths, 18.0, 32.0)
    np.testing.assert_allclose(t_min, [65.15, 56.45, 69.40625])
    np.testing.assert_allclose(t_max, [2084.8 / 18, 1806.4 / 18, 2221.0 / 18])
    margin = arrival_margin(lengths, 18.0, 32.0)
    assert margin == pytest.approx(1806.4 / 18 - 2221.0 / 32, rel=1e-14)  # ≈ 30.95 s
    assert t_min.max() < 85.0 < t_max.min()  # t_d* = 85 s lies in every window
    # per-vehicle bounds; disjoint windows give a negative margin
    assert arrival_margin([1000.0, 3000.0], [20.0, 25.0], [25.0, 30.0]) == pytest.approx(-50.0)
    with pytest.raises(MissionError, match="vd_min <= vd_max"):
        arrival_window(1000.0, 30.0, 20.0)


# --- deconfliction -------------------------------------------------------------------------
def test_space_separation_parallel_lines_equals_offset():
    a = Line([0, 0, -100], [1, 0.2, 0], 1500.0)
    off = np.cross(a.u, [0, 0, 1])
    b = Line(a.start + 125.0 * off + 300 * a.u, a.u, 900.0)
    d, la, lb = space_separation(a, b)
    assert d == pytest.approx(125.0, rel=1e-12)
    np.testing.assert_allclose(a.position(la), b.position(lb) - 125.0 * off, atol=1e-6)


def test_space_separation_concentric_circles_and_skew_lines():
    a, b = Circle([10, -5, -200], 400.0), Circle([10, -5, -230], 525.0, angle=5.0, phase=1.0)
    d, _, _ = space_separation(a, b)
    assert d == pytest.approx(np.hypot(125.0, 30.0), rel=1e-10)
    # skew lines: distance |(p2 - p1) . (u1 x u2)| / |u1 x u2| at interior points
    p1, u1, p2, u2 = (
        np.array([0, 0, 0.0]),
        np.array([1, 0, 0.0]),
        np.array([500, -400, -80.0]),
        np.array([0.3, 1, 0.1]),
    )
    n = np.cross(u1, u2 / np.linalg.norm(u2))
    expected = abs((p2 - p1) @ n) / np.linalg.norm(n)
    d, la, lb = space_separation(Line(p1, u1, 1000.0), Line(p2, u2, 1000.0))
    assert d == pytest.approx(expected, rel=1e-9)
    assert 0 < la < 1000 and 0 < lb < 1000
    # the closest point is an end point: segment ends 50 m short of the other line's start
    d, la, lb = space_separation(
        Line([0, 0, 0], [1, 0, 0], 100.0), Line([150, 0, 0], [0, 1, 0], 80)
    )
    assert (d, la, lb) == pytest.approx((50.0, 100.0, 0.0), abs=1e-7)


def test_space_separation_of_concentric_circles_built_by_paths_module():
    from analysis.paths import path_from_segments

    a = path_from_segments(
        [0, 0, -300], 0.0, 0.0, [{"kind": "arc", "radius": 400.0, "angle": 2 * np.pi}]
    )
    b = path_from_segments(
        [0, -125, -300], 0.0, 0.0, [{"kind": "arc", "radius": 525.0, "angle": 2 * np.pi}]
    )
    for spacing in (None, 50.0):
        d, la, lb = space_separation(a, b, spacing=spacing)
        assert d == pytest.approx(125.0, rel=1e-9)
        assert np.linalg.norm(a.position(la) - b.position(lb)) == pytest.approx(d, rel=1e-12)


def test_time_separation_crossing_lines_closest_approach_closed_form():
    # a flies east at 25 m/s from (-1000, 0), b flies north at 20 m/s from (0, -700)
    a, b = Line([-1000, 0, 0], [1, 0, 0], 2500.0), Line([0, -700, 0], [0, 1, 0], 2000.0)
    pa, pb = SpeedProfile.constant(25.0, 100.0), SpeedProfile.constant(20.0, 100.0)
    r0, vrel = np.array([-1000.0, 700.0]), np.array([25.0, -20.0])
    t_star = -(r0 @ vrel) / (vrel @ vrel)
    d_star = np.linalg.norm(r0 + vrel * t_star)
    for samples in (4001, 11):  # refinement recovers the closed form from a coarse grid
        d, t = time_separation(a, pa, b, pb, samples=samples)
        assert d == pytest.approx(d_star, rel=1e-10)
        assert t == pytest.approx(t_star, rel=1e-7)
    # the paths intersect in space, the schedule keeps them apart in time
    assert space_separation(a, b)[0] == pytest.approx(0.0, abs=1e-6)


def test_fleet_worst_pair_and_clearance_checks():
    paths = [
        Line([0, 0, 0], [1, 0, 0], 1000.0),
        Line([0, 300, 0], [1, 0, 0], 1000.0),
        Line([0, 420, 0], [1, 0, 0], 1000.0),
    ]
    sep = min_separation_space(paths)
    assert sep.pair == (1, 2) and sep.distance == pytest.approx(120.0, rel=1e-12)
    check = clearance_check(sep, 125.0)
    assert check.equation == "(2.4)" and not check.ok and check.bound == 125.0
    profiles = [SpeedProfile.constant(20.0, 50.0) for _ in paths]
    sep_t = min_separation_time(paths, profiles)
    assert sep_t.pair == (1, 2) and sep_t.distance == pytest.approx(120.0, rel=1e-12)
    assert clearance_check(sep_t, 100.0, names=["a", "b", "c"]).ok
    assert isinstance(sep_t, Separation)
    with pytest.raises(MissionError, match="covers"):
        min_separation_time(paths, [SpeedProfile.constant(20.0, 40.0)] * 3)


@pytest.mark.parametrize("seed", range(4))
def test_pruned_worst_pair_is_the_worst_of_every_pair(seed):
    """The pruned search (only pairs whose sampled lower bound can beat the best found) gives
    the pair and distance of running the exact routine on every pair: 8 random lines and arcs,
    in space and in time (random constant speeds)."""
    rng = np.random.default_rng(seed)
    paths = []
    for k in range(8):
        if k % 2:
            paths.append(Line(rng.uniform(-400, 400, 3), rng.normal(size=3), rng.uniform(500, 900)))
        else:
            paths.append(Circle(rng.uniform(-300, 300, 3), rng.uniform(150, 400),
                                angle=rng.uniform(1.0, 3.0), phase=rng.uniform(0, 6)))  # fmt: skip
    profiles = [SpeedProfile.constant(v, p.length / v) for p, v in
                zip(paths, rng.uniform(18, 32, 8), strict=True)]  # fmt: skip
    for got, every in ((min_separation_pruned(paths), min_separation_space(paths)),
                       (min_separation_pruned(paths, profiles),
                        min_separation_time(paths, profiles))):  # fmt: skip
        assert got.pair == every.pair
        assert got.distance == pytest.approx(every.distance, rel=1e-12, abs=1e-9)
    with pytest.raises(ValueError, match="at least two"):
        min_separation_pruned(paths[:1])


def test_pruned_search_of_a_large_fleet_runs_few_pairs(monkeypatch):
    """120 parallel lanes (7140 pairs): the box bounds rule out most pairs at once, without
    their sample bounds, and the exact routine runs only on the pairs that can be the worst,
    which it still finds."""
    rng = np.random.default_rng(0)
    gaps = 150.0 + rng.uniform(0.0, 30.0, 119)
    gaps[57] = 131.0  # the worst pair: lanes 57 and 58
    y = np.concatenate([[0.0], np.cumsum(gaps)])
    x = rng.uniform(0, 50, 120)
    paths = [Line([xk, yk, -300.0], [1, 0, 0], 1800.0) for xk, yk in zip(x, y, strict=True)]
    profiles = [SpeedProfile.constant(20.0, 90.0) for _ in paths]
    ran: list[int] = []
    exact = timing.min_separation_space

    def counted(pair, **kw):
        ran.append(1)
        return exact(pair, **kw)

    monkeypatch.setattr(timing, "min_separation_space", counted)
    t0 = time.perf_counter()
    sep = min_separation_pruned(paths)
    assert sep.pair == (57, 58) and sep.distance == pytest.approx(131.0, abs=1e-6)
    assert len(ran) <= 3
    sep_t = min_separation_pruned(paths, profiles)  # at the same speed: offset by the x starts
    in_time = np.hypot(gaps, np.diff(x))
    k = int(np.argmin(in_time))
    assert sep_t.pair == (k, k + 1) and sep_t.distance == pytest.approx(in_time[k], abs=1e-6)
    # a sample bound for each of the 7140 pairs took 21 s; the box bounds leave about 0.4 s
    assert time.perf_counter() - t0 < 5.0


# --- sequential arrival (Remark 2, Section 4.4.2) ---------------------------------------------
def sec_4_4_2_mission():
    lengths, glide_len, v_app = [1609.0, 1962.7, 2836.7], 1500.0, 20.0
    arrivals = arrival_schedule(65.0, 30.0, 3)
    transitions = [
        profile_for_arrival(ell, t, v_app, transition=15.0, vd_min=18, vd_max=32)
        for ell, t in zip(lengths, arrivals, strict=True)
    ]
    glide = SpeedProfile.constant(v_app, glide_len / v_app)
    return lengths, glide_len, arrivals, transitions, glide


def test_sec_4_4_2_sequential_coordination_state_is_continuous_with_slope_one_over_vd():
    lengths, glide_len, arrivals, transitions, glide = sec_4_4_2_mission()
    np.testing.assert_array_equal(arrivals, [65.0, 95.0, 125.0])
    for ell_f, t_arr, tr in zip(lengths, arrivals, transitions, strict=True):
        xi = lambda s, tr=tr, ell_f=ell_f, t_arr=t_arr: sequential_coordination_state(  # noqa: E731
            tr, ell_f, glide, glide_len, s, arrival_time=t_arr
        )
        assert xi(ell_f) == pytest.approx(t_arr, rel=1e-14)  # eta_i(1) = t_di*
        h = 1e-4
        assert xi(ell_f + h) - xi(ell_f - h) == pytest.approx(2 * h / 20.0, rel=1e-6)
        for s in (0.3 * ell_f, ell_f - 1.0, ell_f + 1.0, ell_f + 700.0):
            slope = (xi(s + h) - xi(s - h)) / (2 * h)
            assert slope == pytest.approx(1.0 / float(tr.then(glide).speed(xi(s))), rel=1e-6)
        # on the glide path xi = eta_gs(ell'_gs) + t_di* = t_di* + (ell - ell_fi) / v_app
        assert xi(ell_f + 700.0) == pytest.approx(t_arr + 700.0 / 20.0, rel=1e-13)
        # the redefinition is the coordination map of the concatenated two-phase profile
        s = np.linspace(0, ell_f + glide_len, 41)
        np.testing.assert_allclose(
            xi(s), coordination_state(tr.then(glide), ell_f + glide_len, s), atol=1e-10
        )
    with pytest.raises(MissionError, match="arrival_time = 70"):
        sequential_coordination_state(
            transitions[0], lengths[0], glide, glide_len, 10.0, arrival_time=70.0
        )


def test_sec_4_4_2_glide_separation_is_interval_times_approach_speed():
    lengths, glide_len, arrivals, transitions, glide = sec_4_4_2_mission()
    start = np.array([0.0, 0.0, -300.0])
    gs = Line(start, [np.cos(np.radians(3)), 0, np.sin(np.radians(3))], glide_len)
    paths = [
        ChainedPath((Line(start - ell * np.array([0, 1, 0.0]), [0, 1, 0], ell), gs))
        for ell in lengths
    ]
    profiles = [tr.then(glide) for tr in transitions]
    t = np.linspace(96.0, arrivals[0] + glide.t_final, 20)
    p1, p2 = desired_position(paths[0], profiles[0], t), desired_position(paths[1], profiles[1], t)
    np.testing.assert_allclose(np.linalg.norm(p1 - p2, axis=1), 30.0 * 20.0, rtol=1e-12)
    np.testing.assert_allclose(paths[0].position(lengths[0] + 10.0), gs.position(10.0))


def test_sec_4_4_2_fleet_time_separation_matches_brute_force_sampling():
    lengths, glide_len, arrivals, transitions, glide = sec_4_4_2_mission()
    start = np.array([0.0, 0.0, -300.0])
    gs = Line(start, [1, 0, np.tan(np.radians(3))], glide_len)
    dirs = [np.array([np.cos(a), np.sin(a), 0.0]) for a in np.radians([150.0, 200.0, 260.0])]
    paths = [
        ChainedPath((Line(start + ell * u, -u, ell), gs))
        for ell, u in zip(lengths, dirs, strict=True)
    ]
    profiles = [tr.then(glide) for tr in transitions]
    sep = min_separation_time(paths, profiles)
    t = np.linspace(0.0, min(p.t_final for p in profiles), 200001)
    brute = min(
        (
            np.linalg.norm(
                desired_position(paths[i], profiles[i], t)
                - desired_position(paths[j], profiles[j], t),
                axis=1,
            ).min(),
            (i, j),
        )
        for i, j in ((0, 1), (0, 2), (1, 2))
    )
    assert sep.pair == brute[1]
    assert sep.distance <= brute[0] + 1e-9
    assert brute[0] - sep.distance < 1e-3
    # the transition paths meet where the glide path begins, so in space they touch
    assert min_separation_space(paths).distance == pytest.approx(0.0, abs=1e-6)


def test_the_blocked_minimum_distance_of_two_point_sets_is_the_full_one() -> None:
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=(2500, 3)) * 100.0, rng.normal(size=(700, 3)) * 100.0 + 30.0
    full = ((a[:, None, :] - b[None, :, :]) ** 2).sum(-1).min()
    for rows in (1, 7, 1024, 5000):
        assert _min_squared_distance(a, b, rows) == pytest.approx(full, rel=1e-9)
    assert _min_squared_distance(a[:1], a[:1]) == 0.0

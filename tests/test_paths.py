"""Framed paths (Sec. 2.2.2, 3.2) against closed forms: lines, circles, helices, Bézier curves."""

from math import comb

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import brentq

from analysis.errors import PathError
from analysis.geometry import hat, rotation_about
from analysis.paths import (
    omega_F_I,
    path_feasibility,
    path_from_bezier,
    path_from_csv,
    path_from_segments,
    path_from_waypoints,
)


def _orthonormality_error(F):
    return np.abs(np.swapaxes(F, -1, -2) @ F - np.eye(3)).max()


def _helix(R, c, turns, turn_sign, heading=0.3):
    """Helix of horizontal radius R climbing c metres per radian of turn."""
    gamma = np.arctan2(c, R)
    seg = {"kind": "helix", "radius": R, "turns": turn_sign * turns, "climb": 2 * np.pi * turns * c}
    return path_from_segments([10.0, -20.0, -100.0], heading, gamma, [seg]), gamma


# ---- straight lines ------------------------------------------------------------------------


@pytest.mark.parametrize(
    "make",
    [
        lambda: path_from_segments([1, 2, 3], 0.7, 0.2, [{"kind": "line", "length": 250.0}]),
        lambda: path_from_waypoints([[0, 0, 0], [150, 200, 0]]),
        # collinear control points at uneven spacing: nonuniform speed, same straight line
        lambda: path_from_bezier([[0, 0, 0], [10, 0, -1], [200, 0, -20], [250, 0, -25]]),
    ],
)
def test_straight_line_has_zero_development_and_constant_frame(make):
    path = make()
    ell = path.sample(501)
    k1, k2 = path.k1k2(ell)
    assert np.abs(k1).max() < 1e-12 and np.abs(k2).max() < 1e-12
    F = path.frame(ell)
    np.testing.assert_allclose(F, np.broadcast_to(F[0], F.shape), atol=1e-12)
    chord = np.linalg.norm(path.position(path.length) - path.position(0.0))
    assert abs(path.length / chord - 1) < 1e-12


def test_line_length_and_initial_frame_convention_level_north():
    path = path_from_segments([0, 0, 0], 0.0, 0.0, [{"kind": "line", "length": 100.0}])
    assert abs(path.length - 100.0) < 1e-12
    # t = North, n1 = horizontal right of t = East, n2 = t x n1 = Down
    np.testing.assert_allclose(path.frame(0.0), np.eye(3), atol=1e-15)


# ---- circles ------------------------------------------------------------------------------


def test_circle_curvature_torsion_length_closed_form():
    R = 80.0
    path = path_from_segments(
        [0, 0, -50], 0.0, 0.0, [{"kind": "arc", "radius": R, "angle": 2 * np.pi}]
    )
    assert abs(path.length / (2 * np.pi * R) - 1) < 1e-12
    ell = path.sample(2001)
    np.testing.assert_allclose(path.curvature(ell), 1 / R, rtol=1e-10)
    assert np.abs(path.torsion(ell)).max() < 1e-10
    # right turn from heading North: centre is East of the start
    np.testing.assert_allclose(
        np.linalg.norm(path.position(ell) - [0, R, -50], axis=1), R, rtol=1e-12
    )
    # exact position at ell: angle ell/R around the centre
    phi = ell / R
    exact = np.stack([R * np.sin(phi), R - R * np.cos(phi), np.full_like(phi, -50)], axis=1)
    np.testing.assert_allclose(path.position(ell), exact, atol=1e-9)
    # level right turn: t' points to the centre = +n1 (right), so k1 = 1/R and k2 = 0
    k1, k2 = path.k1k2(ell)
    np.testing.assert_allclose(k1, 1 / R, rtol=1e-10)
    assert np.abs(k2).max() < 1e-10


def test_quarter_right_turn_from_north_ends_heading_east():
    R = 100.0
    path = path_from_segments(
        [0, 0, 0], 0.0, 0.0, [{"kind": "arc", "radius": R, "angle": np.pi / 2}]
    )
    np.testing.assert_allclose(path.position(path.length), [R, R, 0], atol=1e-9)
    np.testing.assert_allclose(path.tangent(path.length), [0, 1, 0], atol=1e-12)


# ---- helices ------------------------------------------------------------------------------


@pytest.mark.parametrize("turn_sign", [1, -1])
def test_helix_curvature_torsion_gamma_length_closed_form(turn_sign):
    R, c, turns = 120.0, 25.0, 3
    path, gamma = _helix(R, c, turns, turn_sign)
    assert abs(path.length / (2 * np.pi * turns * np.hypot(R, c)) - 1) < 1e-12
    ell = path.sample(20001)
    np.testing.assert_allclose(path.curvature(ell), R / (R**2 + c**2), rtol=1e-9)
    # climbing left turn (turn_sign = -1) rotates positively about the direction of advance
    # ("up"): a right-handed helix, positive torsion. A climbing right turn is left-handed.
    np.testing.assert_allclose(path.torsion(ell), -turn_sign * c / (R**2 + c**2), rtol=1e-9)
    np.testing.assert_allclose(path.flight_path_angle(ell), gamma, atol=1e-12)


def test_right_handed_helix_has_positive_torsion_independent_of_segment_conventions():
    # r(s) = (R cos s, R sin s, b s) sampled densely, interpolated by the waypoint spline
    R, b = 50.0, 10.0
    s = np.linspace(0, 4 * np.pi, 801)
    path = path_from_waypoints(np.stack([R * np.cos(s), R * np.sin(s), b * s], axis=1))
    ell = np.linspace(0.2, 0.8, 101) * path.length
    # tolerance: the spline through samples 0.9 deg apart approximates the helix to ~2e-5
    np.testing.assert_allclose(path.torsion(ell), b / (R**2 + b**2), rtol=1e-4)
    np.testing.assert_allclose(path.curvature(ell), R / (R**2 + b**2), rtol=1e-4)


def test_helix_frame_is_rotation_minimizing_against_closed_form():
    """n1 = cos(th) N - sin(th) B with th = th0 + tau ell (Frenet N, B), and dn/dell || t."""
    R, c = 60.0, 15.0
    path, _ = _helix(R, c, 2, -1)
    ell = path.sample(4001)
    F = path.frame(ell)
    assert _orthonormality_error(F) < 1e-9
    h = 1e-2  # Frenet frame by an independent route: central differences of the tangent
    kv = (path.tangent(ell[1:-1] + h) - path.tangent(ell[1:-1] - h)) / (2 * h)
    ell, F = ell[1:-1], F[1:-1]
    t = F[..., 0]
    N = kv / np.linalg.norm(kv, axis=1, keepdims=True)
    B = np.cross(t, N)
    tau = c / (R**2 + c**2)
    th0 = np.arctan2(-np.dot(F[0, :, 1], B[0]), np.dot(F[0, :, 1], N[0]))
    th = th0 + tau * (ell - ell[0])
    n1_exact = np.cos(th)[:, None] * N - np.sin(th)[:, None] * B
    np.testing.assert_allclose(F[:, :, 1], n1_exact, atol=1e-9)
    # no twist: dn1/dell and dn2/dell are parallel to t (finite differences of the frame)
    h = 1e-3
    mid = ell[10:-10:50]
    dF = (path.frame(mid + h) - path.frame(mid - h)) / (2 * h)
    tm = path.tangent(mid)
    for col in (1, 2):
        d = dF[..., col]
        perp = d - np.sum(d * tm, axis=1, keepdims=True) * tm
        assert np.abs(perp).max() < 1e-8 * (R / (R**2 + c**2))


def test_frame_equations_and_omega_F_I_by_finite_differences():
    """dR_F^I/dell = R_F^I hat([0, -k2, k1]) (Sec. 2.2.2) on a generic 3D spline."""
    pts = [[0, 0, 0], [200, 50, -30], [350, 250, -80], [300, 500, -60], [100, 600, -120]]
    path = path_from_waypoints(pts)
    ell = np.linspace(10, path.length - 10, 37)
    h = 1e-3
    dR = (path.frame(ell + h) - path.frame(ell - h)) / (2 * h)
    k1, k2 = path.k1k2(ell)
    ell_dot = 23.0
    w = omega_F_I(k1, k2, ell_dot) / ell_dot
    np.testing.assert_allclose(dR, path.frame(ell) @ hat(w), atol=1e-8)
    np.testing.assert_allclose(path.omega_F_I(ell, ell_dot), omega_F_I(k1, k2, ell_dot))
    # dp/dell = t
    dp = (path.position(ell + h) - path.position(ell - h)) / (2 * h)
    np.testing.assert_allclose(dp, path.tangent(ell), atol=1e-8)


# ---- inflection ---------------------------------------------------------------------------


def test_s_curve_inflection_frenet_flips_parallel_transport_smooth():
    path = path_from_bezier([[0, 0, 0], [100, 120, 0], [200, -120, 0], [300, 0, 0]])
    ell = path.sample(4001)
    k1, k2 = path.k1k2(ell)
    assert k1.max() > 1e-3 and k1.min() < -1e-3  # k1 changes sign
    assert np.abs(k2).max() < 1e-12  # horizontal plane: n2 stays Down
    F = path.frame(ell)
    np.testing.assert_allclose(F[:, :, 2], np.broadcast_to([0, 0, 1.0], (len(ell), 3)), atol=1e-12)
    # Frenet normal flips across the inflection (middle, by symmetry)
    L = path.length
    kv_a, kv_b = (
        np.gradient(path.tangent(x), x, axis=0)[1]
        for x in ([0.4 * L - 1, 0.4 * L, 0.4 * L + 1], [0.6 * L - 1, 0.6 * L, 0.6 * L + 1])
    )
    assert np.dot(kv_a, kv_b) / np.linalg.norm(kv_a) / np.linalg.norm(kv_b) < -0.99
    # parallel transport frame changes smoothly: consecutive frames differ by O(kappa d ell)
    step = np.abs(np.diff(F, axis=0)).max()
    assert step < 2 * path.curvature(ell).max() * (ell[1] - ell[0])
    assert abs(k1[len(ell) // 2]) < 1e-9


def _s_curves():
    """Planar S-curves (one inflection): level, and the same rotated into a tilted plane as a
    Bézier curve and as a waypoint spline."""
    P = np.array([[0, 0, 0], [100, 120, 0], [200, -120, 0], [300, 0, 0.0]])
    Rot = rotation_about([1, 2, 3], 0.7)
    s = np.linspace(0, 2 * np.pi, 50)
    W = np.stack([100 * s, 80 * np.sin(s), 0 * s], axis=1)
    return [
        path_from_bezier(P),
        path_from_bezier(P @ Rot.T + [5, -3, 7]),
        path_from_waypoints(W @ Rot.T),
    ]


@pytest.mark.parametrize("k", range(3))
def test_planar_s_curve_has_zero_torsion_through_the_inflection(k):
    path = _s_curves()[k]
    kap = path.curvature(path.sample(20001))
    assert kap.min() < 1e-4 * kap.max()  # the curvature (nearly) vanishes at the inflection
    ell = np.r_[path.sample(20001), np.linspace(0.45, 0.55, 20001) * path.length]
    assert np.abs(path.torsion(ell)).max() < 1e-9
    assert max(abs(path.torsion(float(x))) for x in ell[::97]) < 1e-9
    (chk,) = path_feasibility(path, tau_max=1e-6)
    assert abs(chk.worst) < 1e-9 and chk.ok


def test_torsion_of_nonplanar_bezier_matches_derivative_of_development_angle():
    """tau = d/dell atan2(k2, k1) (Sec. 2.2.2; sign: docs/thesis-errata.md, E7) by central
    differences of the normal development, on a cubic Bézier curve without inflection."""
    path = path_from_bezier([[0, 0, 0], [100, 50, -30], [200, -40, 20], [300, 60, -10.0]])
    ell = np.linspace(0.02, 0.98, 1001) * path.length
    assert path.curvature(ell).min() > 0.05 * path.curvature(ell).max()  # away from inflections
    h = 2e-3

    def angle(x):
        k1, k2 = path.k1k2(x)
        return np.arctan2(k2, k1)

    fd = np.angle(np.exp(1j * (angle(ell + h) - angle(ell - h)))) / (2 * h)
    tau = path.torsion(ell)
    assert np.abs(tau).max() > 0.05  # genuinely non-planar
    # tolerance: differentiating the cubic Hermite interpolants of k1, k2 is accurate to ~1e-7
    np.testing.assert_allclose(tau, fd, rtol=0, atol=3e-6 * np.abs(tau).max())


def test_torsion_of_nonplanar_bezier_matches_frenet_formula_at_arc_length():
    """tau = (B' x B'') . B''' / |B' x B''|^2 at the parameter u whose arc length is ell
    (scipy quad + brentq on the Bernstein derivatives)."""
    P = np.array([[0, 0, 0], [100, 50, -30], [200, -40, 20], [300, 60, -10.0]])
    path = path_from_bezier(P)

    def deriv(u, k):
        c = P
        for _ in range(k):
            c = (len(c) - 1) * np.diff(c, axis=0)
        m = len(c) - 1
        return sum(comb(m, i) * u**i * (1 - u) ** (m - i) * c[i] for i in range(m + 1))

    def speed(u):
        return np.linalg.norm(deriv(u, 1))

    for frac in (0.1, 0.3, 0.5, 0.7, 0.9):
        ell = frac * path.length
        u = brentq(lambda u, e=ell: quad(speed, 0, u, epsabs=1e-12)[0] - e, 0, 1, xtol=1e-14)
        x = np.cross(deriv(u, 1), deriv(u, 2))
        exact = x @ deriv(u, 3) / (x @ x)
        assert abs(path.torsion(ell) / exact - 1) < 2e-6


def test_torsion_is_zero_below_the_curvature_threshold():
    """A natural waypoint spline has kappa = 0 at its ends: torsion is reported as 0 there."""
    path = path_from_waypoints([[0, 0, 0], [200, 50, -30], [350, 250, -80], [300, 500, -60]])
    ell = path.sample(4001)
    kap = path.curvature(ell)
    assert path.torsion_kappa_min == pytest.approx(max(1e-6 * kap.max(), 1e-9), rel=1e-3)
    tau = path.torsion(ell)
    low = kap < path.torsion_kappa_min
    assert low[0] and low[-1] and np.all(tau[low] == 0.0)
    # the middle piece is not planar (the end pieces are: a natural spline's end control
    # points a0, a0 + a1/3, a0 + 2 a1/3 are collinear)
    mid = (ell > path.junctions[0]) & (ell < path.junctions[1])
    assert np.all(np.abs(tau[mid]) > 1e-4)
    assert np.all(tau[ell < path.junctions[0]] == 0.0)


# ---- accuracy of length and frames --------------------------------------------------------


def _quadratic_bezier_length(P0, P1, P2):
    A = 2 * (P1 - P0)
    B = 2 * (P2 - 2 * P1 + P0)
    a, b, c = B @ B, 2 * A @ B, A @ A

    def F(t):
        q = np.sqrt(a * t * t + b * t + c)
        return (2 * a * t + b) * q / (4 * a) + (4 * a * c - b * b) / (8 * a**1.5) * np.log(
            2 * a * t + b + 2 * np.sqrt(a) * q
        )

    return F(1.0) - F(0.0)


def test_quadratic_bezier_length_closed_form():
    P = np.array([[0.0, 0.0, 0.0], [300.0, 40.0, -80.0], [120.0, 500.0, -20.0]])
    path = path_from_bezier(P)
    exact = _quadratic_bezier_length(*P)
    assert abs(path.length / exact - 1) < 1e-12


def test_frames_orthonormal_to_1e_9_on_every_kind_of_path(tmp_path):
    rng = np.random.default_rng(0)
    pts = np.cumsum(rng.normal(size=(30, 3)) * [100, 100, 10], axis=0)
    paths = [
        path_from_waypoints(pts),
        path_from_bezier(rng.normal(size=(9, 3)) * 100),
        _helix(40.0, 30.0, 5, 1)[0],
        path_from_segments(
            [0, 0, 0],
            1.0,
            0.0,
            [
                {"kind": "line", "length": 100},
                {"kind": "pullup", "radius": 300, "gamma": 0.3},
                {"kind": "arc", "radius": 150, "angle": -2.0},
                {"kind": "pullup", "radius": 300, "gamma": -0.1},
                {"kind": "arc", "radius": 90, "angle": 3.0},
            ],
        ),
    ]
    for path in paths:
        F = path.frame(path.sample(20001))
        assert _orthonormality_error(F) < 1e-9
        assert np.allclose(np.linalg.det(F), 1.0, atol=1e-9)


def test_vertical_tangent_is_handled():
    # starts straight down, bends to horizontal North
    path = path_from_bezier([[0, 0, 0], [0, 0, 100], [0, 0, 150], [50, 0, 200]])
    F0 = path.frame(0.0)
    np.testing.assert_allclose(F0[:, 0], [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(F0[:, 1], [0, 1, 0], atol=1e-12)  # n1 = East by convention
    F = path.frame(path.sample(1001))
    assert np.all(np.isfinite(F)) and _orthonormality_error(F) < 1e-9
    np.testing.assert_allclose(path.flight_path_angle(0.0), -np.pi / 2, atol=1e-7)


def test_waypoint_spline_passes_through_waypoints():
    pts = np.array([[0, 0, -100], [300, 100, -120], [500, 400, -150], [450, 800, -150.0]])
    path = path_from_waypoints(pts)
    ell_wp = np.r_[0.0, path.junctions, path.length]
    np.testing.assert_allclose(path.position(ell_wp), pts, atol=1e-9)
    # natural spline: zero curvature at both ends
    assert path.curvature(0.0) < 1e-12 and path.curvature(path.length) < 1e-12


def test_segments_are_g1_and_curvature_jumps_at_junctions():
    path = path_from_segments(
        [0, 0, 0],
        0.0,
        0.0,
        [{"kind": "line", "length": 100}, {"kind": "arc", "radius": 50, "angle": 1.0}],
    )
    (j,) = path.junctions
    assert abs(j - 100.0) < 1e-12
    np.testing.assert_allclose(path.tangent(j - 1e-9), path.tangent(j), atol=1e-9)
    assert path.curvature(j - 1e-6) < 1e-12 and abs(path.curvature(j) - 1 / 50) < 1e-12


def test_out_of_range_ell_raises_naming_ell_and_range():
    path = path_from_waypoints([[0, 0, 0], [100, 0, 0]])
    with pytest.raises(ValueError, match=r"ell = 100\.5 m is outside the range \[0, 99\.9+\d*\]"):
        path.position([10.0, 100.5])
    with pytest.raises(ValueError, match="ell = -1.0"):
        path.frame(-1.0)
    with pytest.raises(ValueError, match="nan"):
        path.k1k2(np.nan)
    assert path.position(5.0).shape == (3,) and path.frame(np.zeros((2, 4))).shape == (2, 4, 3, 3)


# ---- constructor errors -------------------------------------------------------------------


def test_segment_errors_name_segment_and_key():
    with pytest.raises(PathError, match=r"segments\[1\].radius"):
        path_from_segments(
            [0, 0, 0],
            0,
            0,
            [{"kind": "line", "length": 1}, {"kind": "arc", "radius": -5, "angle": 1}],
        )
    with pytest.raises(PathError, match=r"segments\[0\].kind = 'spiral'"):
        path_from_segments([0, 0, 0], 0, 0, [{"kind": "spiral"}])
    with pytest.raises(PathError, match=r"segments\[0\]: climb .* G1"):
        path_from_segments(
            [0, 0, 0], 0, 0, [{"kind": "helix", "radius": 50, "turns": 1, "climb": 100}]
        )
    with pytest.raises(PathError, match="unknown key"):
        path_from_segments([0, 0, 0], 0, 0, [{"kind": "line", "length": 5, "radius": 3}])


def test_bezier_chain_must_be_g1():
    a = [[0, 0, 0], [100, 0, 0], [200, 50, 0]]
    ok = [[200, 50, 0], [300, 100, 0], [400, 0, 0]]
    bad = [[200, 50, 0], [300, 50, 0], [400, 0, 0]]
    path = path_from_bezier([a, ok])
    assert len(path.junctions) == 1
    with pytest.raises(PathError, match="G1"):
        path_from_bezier([a, bad])
    with pytest.raises(PathError, match="cusp"):
        path_from_bezier([[0, 0, 0], [0, 0, 0], [100, 0, 0]])


def _write(tmp_path, text):
    f = tmp_path / "p.csv"
    f.write_text(text)
    return f


def test_csv_path_matches_waypoints(tmp_path):
    f = _write(tmp_path, "t,x,y,z\n0,0,0,-100\n1,300,100,-120\n2,500,400,-150\n")
    path = path_from_csv(f)
    ref = path_from_waypoints([[0, 0, -100], [300, 100, -120], [500, 400, -150]])
    assert abs(path.length - ref.length) < 1e-12
    assert path.name == str(f)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("a,b,c\n1,2,3\n4,5,6\n", r"p\.csv:1: header .* lacks column"),
        ("x,y,z\n0,0,0\n1,2\n", r"p\.csv:3: 2 fields"),
        ("x,y,z\n0,0,0\n1,north,3\n", r"p\.csv:3: x, y, z = .* not all numbers"),
        ("x,y,z\n0,0,0\n0,0,0\n", r"p\.csv:3: waypoint repeats the one on line 2"),
        ("x,y,z\n0,0,0\n", r"p\.csv: 1 waypoint row"),
        ("x,y,z\n0,0,0\n1,inf,0\n", r"p\.csv:3: .* not all finite"),
    ],
)
def test_csv_errors_name_file_and_line(tmp_path, text, match):
    with pytest.raises(PathError, match=match):
        path_from_csv(_write(tmp_path, text))


def test_csv_missing_file():
    with pytest.raises(PathError, match="nowhere.csv: cannot read"):
        path_from_csv("nowhere.csv")


# ---- feasibility (2.3b) -------------------------------------------------------------------


def test_feasibility_helix_curvature_torsion_gamma_closed_form():
    R, c = 100.0, 20.0
    path, gamma = _helix(R, c, 2, -1)
    checks = {
        b.name: b
        for b in path_feasibility(
            path, kappa_max=0.01, tau_max=0.01, gamma_min=-0.1, gamma_max=0.15
        )
    }
    kap = checks["curvature |kappa|"]
    assert abs(kap.worst - R / (R**2 + c**2)) < 1e-10 and kap.ok
    tau = checks["torsion |tau|"]
    assert abs(tau.worst - c / (R**2 + c**2)) < 1e-9 * c / (R**2 + c**2)
    assert abs(checks["flight-path angle gamma (min)"].worst - gamma) < 1e-12
    gmax = checks["flight-path angle gamma (max)"]
    assert abs(gmax.worst - gamma) < 1e-12 and not gmax.ok  # gamma = 0.197 > 0.15
    assert all(b.equation == "(2.3b)" and b.where_name == "ell" for b in checks.values())


def test_feasibility_locates_curvature_peak_of_symmetric_bezier():
    P = np.array([[0.0, 0, 0], [100, 150, 0], [200, 150, 0], [300, 0, 0]])
    path = path_from_bezier(P)
    # at u = 1/2 (the symmetry point, ell = L/2): kappa = |B' x B''| / |B'|^3
    d1 = 3 * (0.25 * (P[1] - P[0]) + 0.5 * (P[2] - P[1]) + 0.25 * (P[3] - P[2]))
    d2 = 6 * (0.5 * (P[2] - 2 * P[1] + P[0]) + 0.5 * (P[3] - 2 * P[2] + P[1]))
    kappa_mid = np.linalg.norm(np.cross(d1, d2)) / np.linalg.norm(d1) ** 3
    (chk,) = path_feasibility(path, kappa_max=0.001)
    assert abs(chk.worst / kappa_mid - 1) < 1e-8
    assert abs(chk.where - path.length / 2) < 1e-4
    assert not chk.ok


def test_feasibility_climb_angle_of_pullup_path():
    g1 = 0.25
    path = path_from_segments(
        [0, 0, 0],
        0.0,
        0.0,
        [
            {"kind": "line", "length": 200},
            {"kind": "pullup", "radius": 400, "gamma": g1},
            {"kind": "line", "length": 300},
            {"kind": "pullup", "radius": 400, "gamma": -0.05},
        ],
    )
    gmin, gmax = path_feasibility(path, gamma_min=-0.1, gamma_max=0.2)
    assert abs(gmax.worst - g1) < 1e-12 and not gmax.ok
    assert 200 + 400 * g1 - 1e-6 <= gmax.where <= 200 + 400 * g1 + 300 + 1e-6
    assert abs(gmin.worst + 0.05) < 1e-12 and gmin.ok
    assert abs(gmin.where - path.length) < 1e-3
    # pullup length is R * delta gamma
    assert abs(path.length - (200 + 400 * g1 + 300 + 400 * 0.3)) < 1e-9


# ---- scalar fast path ---------------------------------------------------------------------


def test_scalar_fast_path_equals_vectorized_evaluation_everywhere():
    """A Python-number ell (bisect + Horner in floats) gives the values of the array path,
    including at both ends and exactly at the junctions (value of the following piece)."""
    path = path_from_segments(
        [0, 0, 0],
        0.4,
        0.0,
        [
            {"kind": "line", "length": 100},
            {"kind": "pullup", "radius": 300, "gamma": 0.2},
            {"kind": "arc", "radius": 150, "angle": -2.0},
            {"kind": "arc", "radius": 80, "angle": 5.0},
        ],
    )
    rng = np.random.default_rng(3)
    ell = np.r_[0.0, path.length, path.junctions, rng.uniform(0, path.length, 300)]
    for meth in ("position", "tangent", "frame", "curvature", "torsion", "flight_path_angle"):
        vec = getattr(path, meth)(ell)
        one = np.array([getattr(path, meth)(float(x)) for x in ell])
        np.testing.assert_allclose(one, vec, rtol=1e-15, atol=1e-15, err_msg=meth)
    k1, k2 = path.k1k2(ell)
    one = np.array([path.k1k2(float(x)) for x in ell])
    np.testing.assert_array_equal(one, np.stack([k1, k2], axis=1))
    np.testing.assert_array_equal(
        np.array([path.omega_F_I(float(x), 21.0) for x in ell]), path.omega_F_I(ell, 21.0)
    )
    # np.float64 and int take the same path; shapes are those of a scalar ell
    assert path.frame(np.float64(5.0)).shape == (3, 3) and path.position(7).shape == (3,)
    assert np.shape(path.curvature(3.0)) == () and np.shape(path.k1k2(3.0)[0]) == ()


def test_scalar_fast_path_rejects_out_of_range_like_array_path():
    path = path_from_waypoints([[0, 0, 0], [100, 0, 0]])
    for bad in (-1e-3, 100.5, float("nan"), float("inf")):
        for meth in ("position", "tangent", "frame", "k1k2", "curvature", "flight_path_angle"):
            with pytest.raises(ValueError, match=r"ell = .* m is outside the range \[0, "):
                getattr(path, meth)(bad)
    # the range tolerance is the same for both paths: rounding past ell_f is accepted
    np.testing.assert_array_equal(path.position(path.length + 1e-10), path.position([100.0])[0])


# ---- accuracy next to zero-curvature Bézier end points ---------------------------------------

# A planned-style path (degree 9, after `fleetcert plan examples/plan_climbing_turns.toml`): the
# first and last three control points are collinear, so kappa = 0 at both ends and rises to half
# its maximum within a few metres; the curve is non-planar (climbing left-right turn).
_PLANNED = np.array(
    [
        [0.0, 0.0, -200.0],
        [5.5, 0.0, -200.0],
        [16.5, 0.0, -200.0],
        [425.0, -2.0, -200.6],
        [-72.9, -5.6, -201.3],
        [2304.3, -545.4, -386.5],
        [2030.7, -964.8, -399.6],
        [2388.3, -611.7, -400.0],
        [2396.1, -603.9, -400.0],
        [2400.0, -600.0, -400.0],
    ]
)


def _bezier_derivs(P, u, k):
    """k-th u-derivative of the Bézier curve P at the points u, from its hodograph."""
    c = P
    for _ in range(k):
        c = (len(c) - 1) * np.diff(c, axis=0)
    m = len(c) - 1
    i = np.arange(m + 1)
    B = np.array([comb(m, j) for j in i]) * u[:, None] ** i * (1 - u[:, None]) ** (m - i)
    return B @ c


def _arc_length_at(P, u):
    """Arc length at the sorted parameters u (composite 16-point Gauss-Legendre of |B'|)."""
    x, w = np.polynomial.legendre.leggauss(16)
    a, b = u[:-1], u[1:]
    uu = (0.5 * (b - a)[:, None] * (x + 1) + a[:, None]).ravel()
    sp = np.linalg.norm(_bezier_derivs(P, uu, 1), axis=1).reshape(len(a), -1)
    return np.concatenate([[0.0], np.cumsum(0.5 * (b - a) * (sp @ w))])


def test_curvature_of_planned_bezier_matches_exact_formula_up_to_the_end_points():
    """kappa = |B' x B''| / |B'|^3 at u, against Path.curvature at the arc length of u, on a
    grid that clusters geometrically towards both ends (down to 1e-9 of the parameter): within
    1e-6 of max kappa everywhere, ends included."""
    P = _PLANNED
    path = path_from_bezier(P)
    ends = np.logspace(-9, -1, 300)
    u = np.unique(np.concatenate([np.linspace(0, 1, 20001), ends, 1 - ends]))
    ell = _arc_length_at(P, u)
    assert ell[-1] == pytest.approx(path.length, rel=1e-12)
    d1, d2 = _bezier_derivs(P, u, 1), _bezier_derivs(P, u, 2)
    exact = np.linalg.norm(np.cross(d1, d2), axis=1) / np.linalg.norm(d1, axis=1) ** 3
    kmax = exact.max()
    # the steep rises that the node placement has to resolve: from 0 to 0.2 kmax within the
    # first 10 m, and to half the maximum within the last 1 m
    assert np.interp(10.0, ell, exact) > 0.2 * kmax
    assert path.length - ell[::-1][np.argmax(exact[::-1] > 0.5 * kmax)] < 1.0
    got = path.curvature(np.minimum(ell, path.length))
    np.testing.assert_allclose(got, exact, rtol=0, atol=1e-6 * kmax)


def test_torsion_next_to_zero_curvature_end_points_tends_to_its_closed_form_limit():
    """Where kappa(0) = 0 (B'' parallel to B'), B' x B'' = u B' x B''' + O(u^2) and the Frenet
    torsion tends to tau(0) = ((B' x B''') . B'''') / (2 |B' x B'''|^2) (derivatives at the end;
    the same formula at u = 1). Path.torsion must approach it, not rounding noise amplified by
    1 / kappa^2, down to the curvature threshold."""
    P = _PLANNED
    path = path_from_bezier(P)
    for u_end, ell_end, sign in ((0.0, 0.0, 1.0), (1.0, path.length, -1.0)):
        d1, d3, d4 = (_bezier_derivs(P, np.array([u_end]), k)[0] for k in (1, 3, 4))
        a = np.cross(d1, d3)
        limit = (a @ d4) / (2 * (a @ a))
        assert abs(limit) > 1e-3  # genuinely twisted at the end
        delta = np.logspace(-6, -4.5, 16)
        ell = ell_end + sign * delta
        kap = path.curvature(ell)
        assert kap.min() > path.torsion_kappa_min  # torsion is reported (not cut to 0) here
        # to 2e-4 of the path's max |tau| (~0.105 1/m, at the plan-view inflection): the cubic
        # interpolation of w = kappa^2 tau on the first cell and tau's own variation
        np.testing.assert_allclose(path.torsion(ell), limit, rtol=0, atol=2e-5)
    # and away from the ends it matches the Frenet formula (where that is well conditioned)
    u = np.linspace(1e-3, 1 - 1e-3, 4001)
    ell = _arc_length_at(P, np.concatenate([[0.0], u]))[1:]
    d1, d2, d3 = (_bezier_derivs(P, u, k) for k in (1, 2, 3))
    c = np.cross(d1, d2)
    tau = np.einsum("ij,ij->i", c, d3) / np.einsum("ij,ij->i", c, c)
    kap = np.linalg.norm(c, axis=1) / np.linalg.norm(d1, axis=1) ** 3
    ok = kap > 1e-3 * kap.max()
    # interior 1e-6, within a few metres of the ends up to 5e-5 of max |tau| (w is not refined)
    tol = 1e-4 * np.abs(tau).max()
    np.testing.assert_allclose(path.torsion(ell)[ok], tau[ok], rtol=0, atol=tol)


def test_torsion_kappa_floor_bounds_tau_only_where_kappa_is_above_it():
    """path_feasibility(torsion_kappa_floor=f): worst |tau| over kappa >= f max kappa, against
    the Frenet formula on a fine grid of u; the default keeps the name 'torsion |tau|'."""
    P = _PLANNED
    path = path_from_bezier(P)
    u = np.linspace(1e-4, 1 - 1e-4, 400001)
    d1, d2, d3 = (_bezier_derivs(P, u, k) for k in (1, 2, 3))
    c = np.cross(d1, d2)
    tau = np.abs(np.einsum("ij,ij->i", c, d3) / np.einsum("ij,ij->i", c, c))
    kap = np.linalg.norm(c, axis=1) / np.linalg.norm(d1, axis=1) ** 3
    (default,) = path_feasibility(path, tau_max=0.2)
    assert default.name == "torsion |tau|"
    # the plan-view inflection (kappa ~ 1e-6 1/m, about 1e-4 max kappa) twists fastest
    assert default.worst == pytest.approx(tau.max(), rel=1e-3) and default.worst > 0.1
    for f in (1e-3, 1e-2, 0.05):
        (chk,) = path_feasibility(path, tau_max=0.2, torsion_kappa_floor=f)
        assert chk.name.startswith("torsion |tau| (where kappa >= ")
        exact = tau[kap >= f * kap.max()].max()
        assert chk.worst == pytest.approx(exact, rel=1e-3)
        assert chk.worst < 0.02  # the inflection is exempt
    for bad in (0.0, 1e-9, 2.0, "0.1"):
        with pytest.raises(ValueError, match="torsion_kappa_floor"):
            path_feasibility(path, tau_max=0.2, torsion_kappa_floor=bad)

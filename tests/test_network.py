"""Graphs, schedules, the exact PE level mu of (2.14), the QoS estimate (4.29), Remark 10's scan.

Independent references: closed forms derived by hand, and a window integral computed directly
by summing interval overlaps (``direct_window``), never through the module's prefix sums.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from analysis import network as nw
from analysis.errors import FleetcertError

E12 = nw.laplacian(2, [(0, 1)])
ZERO2 = np.zeros((2, 2))
SINGLE_EDGES3 = [nw.laplacian(3, [e]) for e in [(0, 1), (1, 2), (0, 2)]]


def direct_window(L, dt, a, b, periodic):
    """int_a^b L(tau) dtau (n x n) by summing overlaps with every (periodic copy of an) interval."""
    L, dt = np.asarray(L, float), np.asarray(dt, float)
    s = np.concatenate(([0.0], np.cumsum(dt)))
    P = s[-1]
    copies = range(math.floor(a / P) - 1, math.floor(b / P) + 2) if periodic else [0]
    W = np.zeros(L.shape[1:])
    for c in copies:
        for k in range(len(dt)):
            lo, hi = max(a, s[k] + c * P), min(b, s[k + 1] + c * P)
            if hi > lo:
                W += (hi - lo) * L[k]
    return W


def direct_mu(L, dt, T, t, periodic, Q=None):
    n = np.asarray(L).shape[-1]
    Q = nw.coordination_projection(n) if Q is None else Q
    W = direct_window(L, dt, t, t + T, periodic)
    return np.linalg.eigvalsh(Q @ W @ Q.T)[0] / (n * T)


def triangle_mu(a, b, c, T):
    """lambda_min of (1/3)(1/T)(a L12 + b L23 + c L13): nonzero eigenvalues S -+ sqrt(...)."""
    S = a + b + c
    return (S - math.sqrt(S * S - 3.0 * (a * b + b * c + c * a))) / (3.0 * T)


def random_orthogonal(k, rng):
    q, r = np.linalg.qr(rng.standard_normal((k, k)))
    return q * np.sign(np.diag(r))


def random_weighted_schedule(n, m, rng, p=0.4):
    Ls = []
    for _ in range(m):
        A = np.triu((rng.random((n, n)) < p) * rng.uniform(0.2, 2.0, (n, n)), 1)
        A = A + A.T
        Ls.append(np.diag(A.sum(1)) - A)
    return np.array(Ls), rng.uniform(0.1, 1.0, m)


# ------------------------------------------------------------------------------------- graphs


def test_laplacian_is_degree_minus_adjacency():
    edges = [(0, 1), (1, 2), (2, 3), (3, 0), (0, 2)]
    A = nw.adjacency(4, edges)
    np.testing.assert_array_equal(nw.degree(A), np.diag([3.0, 2.0, 3.0, 2.0]))
    np.testing.assert_array_equal(nw.degree(A) - A, nw.laplacian(4, edges))
    assert nw.edge_list(nw.laplacian(4, edges)) == sorted(tuple(sorted(e)) for e in edges)
    with pytest.raises(ValueError, match="vertices 0..3"):
        nw.adjacency(4, [(0, 4)])


def test_algebraic_connectivity_of_path_and_complete_graphs():
    n = 6
    path = nw.laplacian(n, [(i, i + 1) for i in range(n - 1)])
    complete = nw.laplacian(n, [(i, j) for i in range(n) for j in range(i + 1, n)])
    lam = nw.algebraic_connectivity(np.stack([path, complete]))
    np.testing.assert_allclose(lam, [2.0 * (1.0 - math.cos(math.pi / n)), n], atol=1e-12)
    # lambda_2(L) = lambda_min(Q L Q^T) for any valid Q (Section 4.1.1)
    Q = nw.coordination_projection(n, random_orthogonal(n - 1, np.random.default_rng(3)))
    assert np.linalg.eigvalsh(Q @ path @ Q.T)[0] == pytest.approx(lam[0], abs=1e-12)


def test_is_connected_by_graph_search():
    two_parts = nw.laplacian(4, [(0, 1), (2, 3)])
    weak_link = two_parts + 1e-9 * nw.laplacian(4, [(1, 2)])
    assert nw.is_connected(two_parts) is False
    assert nw.is_connected(weak_link) is True
    np.testing.assert_array_equal(nw.is_connected(np.stack([two_parts, weak_link])), [False, True])


def test_union_graph_over_a_window_including_wraparound():
    L, dt = nw.periodic_schedule(SINGLE_EDGES3, 0.5)
    np.testing.assert_array_equal(
        nw.union_laplacian(L, dt, 0.0, 1.0), nw.laplacian(3, [(0, 1), (1, 2)])
    )
    # [1.2, 1.8] wraps: edge {1,3} until 1.5, then edge {1,2} of the next period
    np.testing.assert_array_equal(
        nw.union_laplacian(L, dt, 1.2, 1.8), nw.laplacian(3, [(0, 2), (0, 1)])
    )
    assert not nw.is_connected(nw.union_laplacian(L, dt, 0.1, 0.5))
    with pytest.raises(ValueError, match="leaves the schedule"):
        nw.union_laplacian(L, dt, 1.2, 1.8, periodic=False)


# ----------------------------------------------------------------------------- PE level (2.14)


@pytest.mark.parametrize("f", [0.2, 0.5, 0.9])
@pytest.mark.parametrize("T", [0.3, 1.0, 1.7, 2.0, 3.6])
def test_two_vehicles_edge_on_fraction_f_closed_form(f, T):
    # Q L Q^T = 2 when the edge is on, so (1/n)(1/T) int = (on-time in window)/T.  The worst
    # periodic window of length T = j P + r starts where the off-time begins:
    # on-time = j f P + max(0, r - (1 - f) P).
    P = 1.0
    L, dt = np.stack([E12, ZERO2]), np.array([f * P, (1 - f) * P])
    j, r = divmod(T, P)
    expected = (j * f * P + max(0.0, r - (1 - f) * P)) / T
    mu, t_min = nw.pe_mu_argmin(L, dt, T)
    assert mu == pytest.approx(expected, abs=1e-12)
    assert direct_mu(L, dt, T, t_min, periodic=True) == pytest.approx(mu, abs=1e-12)


@pytest.mark.parametrize("f", [0.2, 0.5, 0.9])
def test_two_vehicles_non_periodic_window_stays_inside_the_schedule(f):
    # One pass of [on f, off 1 - f], T = 0.6: windows start in [0, 0.4]; the last one has the
    # least on-time, max(0, f - 0.4).
    L, dt = np.stack([E12, ZERO2]), np.array([f, 1 - f])
    mu, t_min = nw.pe_mu_argmin(L, dt, 0.6, periodic=False)
    assert mu == pytest.approx(max(0.0, f - 0.4) / 0.6, abs=1e-12)
    assert 0.0 <= t_min <= 0.4 + 1e-12


def test_three_single_edge_graphs_cycled_every_half_second_mu_0_3_for_T_5():
    # docs/reference-results.md: edges {1,2},{2,3},{1,3} cycled every 0.5 s, T = 5 s gives
    # mu = 0.3.  A window of 10 slots holds one edge 4 times and the others 3 times: times
    # (2, 1.5, 1.5).
    L, dt = nw.periodic_schedule(SINGLE_EDGES3, 0.5)
    mu, t_min = nw.pe_mu_argmin(L, dt, 5.0)
    assert triangle_mu(2.0, 1.5, 1.5, 5.0) == pytest.approx(0.3, abs=1e-15)
    assert mu == pytest.approx(0.3, abs=1e-12)
    assert t_min / 0.5 == pytest.approx(round(t_min / 0.5), abs=1e-9)  # a switching instant


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("periodic", [True, False])
def test_exact_mu_against_dense_brute_force_scan(seed, periodic):
    rng = np.random.default_rng(seed)
    n, m = 4, 7
    L, dt = random_weighted_schedule(n, m, rng)
    P = dt.sum()
    T = rng.uniform(0.3, 2.5) * P if periodic else rng.uniform(0.2, 0.7) * P
    mu, t_min = nw.pe_mu_argmin(L, dt, T, periodic=periodic)
    h = P / 2500.0
    grid = np.arange(0.0, P, h) if periodic else np.linspace(0.0, P - T, int((P - T) / h) + 2)
    sampled = np.array([direct_mu(L, dt, T, t, periodic) for t in grid])
    # lambda_min(t) is Lipschitz with constant max_k ||L_k|| * 2 / (n T)
    lip = 2.0 * max(np.linalg.eigvalsh(Lk)[-1] for Lk in L) / (n * T)
    assert mu <= sampled.min() + 1e-12  # a certificate: never above a sampled window
    assert mu >= sampled.min() - lip * h  # and as low as the grid allows
    assert direct_mu(L, dt, T, t_min, periodic) == pytest.approx(mu, abs=1e-12)


@pytest.mark.parametrize("n", [5, 20])
def test_mu_does_not_depend_on_the_choice_of_Q(n):
    rng = np.random.default_rng(n)
    L, dt = random_weighted_schedule(n, 9, rng, p=0.15)
    T = 0.8 * dt.sum()
    mu, t_min = nw.pe_mu_argmin(L, dt, T)
    for _ in range(3):
        Q = nw.coordination_projection(n, rotation=random_orthogonal(n - 1, rng))
        assert nw.pe_mu(L, dt, T, Q=Q) == pytest.approx(mu, abs=1e-12)
    # second method: lambda_2 of the n x n window integral, no Q at all
    W = direct_window(L, dt, t_min, t_min + T, periodic=True)
    assert nw.algebraic_connectivity(W) / (n * T) == pytest.approx(mu, abs=1e-12)


@pytest.mark.parametrize("periodic", [True, False])
def test_exact_mu_of_a_large_fleet_is_the_minimum_over_all_switching_windows(periodic):
    # n >= 16 and more than 64 candidate windows: the screened search must still return the
    # minimum over every window that starts or ends at a switching instant (computed directly)
    rng = np.random.default_rng(5)
    n = 17
    L, dt = random_weighted_schedule(n, 50, rng, p=0.12)
    s = np.concatenate(([0.0], np.cumsum(dt)))
    T = 0.13 * s[-1]
    starts = np.concatenate((s, s - T))
    if periodic:
        starts = np.mod(starts, s[-1])
    else:
        starts = starts[(starts >= 0) & (starts <= s[-1] - T + 1e-12)]
    ref = min(direct_mu(L, dt, T, t, periodic) for t in starts)
    mu, t_min = nw.pe_mu_argmin(L, dt, T, periodic=periodic)
    assert mu == pytest.approx(ref, abs=1e-12)
    assert direct_mu(L, dt, T, t_min, periodic) == pytest.approx(mu, abs=1e-12)
    Q = nw.coordination_projection(n, rotation=random_orthogonal(n - 1, rng))
    assert nw.pe_mu(L, dt, T, periodic=periodic, Q=Q) == pytest.approx(mu, abs=1e-12)


def test_ring_edges_one_at_a_time_ties_every_window():
    # The n ring edges switched on one at a time for 0.25 s; a window of one ring cycle holds
    # each edge for 0.25 s wherever it starts, so mu = 0.25 lambda_2(ring)/(n T) at every t.
    n = 16
    ring = [nw.laplacian(n, [(i, (i + 1) % n)]) for i in range(n)]
    L, dt = nw.periodic_schedule(ring, 0.25, cycles=8)
    T = 0.25 * n
    expected = 0.25 * 2.0 * (1.0 - math.cos(2.0 * math.pi / n)) / (n * T)
    assert nw.pe_mu(L, dt, T) == pytest.approx(expected, rel=1e-10)
    # n - 1 consecutive edges form a path P_n (lambda_2 = 2 (1 - cos(pi/n))); n - 2 do not connect
    path = 0.25 * 2.0 * (1.0 - math.cos(math.pi / n)) / (n * 0.25 * (n - 1))
    assert nw.pe_mu(L, dt, 0.25 * (n - 1)) == pytest.approx(path, rel=1e-10)
    assert nw.pe_mu(L, dt, 0.25 * (n - 2)) == pytest.approx(0.0, abs=1e-14)


def test_periodic_windows_wrap_around_the_end_of_the_period():
    # [off 1, on 2, off 1]: repeated, the two off-blocks join into 2 s without a link.
    L, dt = np.stack([ZERO2, E12, ZERO2]), np.array([1.0, 2.0, 1.0])
    mu, t_min = nw.pe_mu_argmin(L, dt, 2.0, periodic=True)
    assert mu == pytest.approx(0.0, abs=1e-15)
    assert t_min == pytest.approx(3.0)
    assert nw.pe_mu(L, dt, 2.0, periodic=False) == pytest.approx(0.5, abs=1e-12)
    # windows of 2.5 periods (10 s): two whole periods (4 s of link) plus 2 s that can fall
    # entirely in the joined gap; with 11 s, 1 s of that remainder must overlap the link
    assert nw.pe_mu(L, dt, 10.0, periodic=True) == pytest.approx(4.0 / 10.0, abs=1e-12)
    assert nw.pe_mu(L, dt, 11.0, periodic=True) == pytest.approx(5.0 / 11.0, abs=1e-12)


def test_zero_length_dwell_intervals_change_nothing():
    L, dt = nw.periodic_schedule(SINGLE_EDGES3, 0.5)
    L2 = np.concatenate((L[:1], nw.laplacian(3, [(0, 1), (1, 2), (0, 2)])[None], L[1:]))
    dt2 = np.array([0.5, 0.0, 0.5, 0.5])
    assert nw.pe_mu(L2, dt2, 1.0) == pytest.approx(nw.pe_mu(L, dt, 1.0), abs=1e-15)


def test_bad_schedules_and_windows_are_rejected_with_the_variable_named():
    L, dt = nw.periodic_schedule(SINGLE_EDGES3, 0.5)
    with pytest.raises(ValueError, match="exceeds the schedule duration"):
        nw.pe_mu(L, dt, 2.0, periodic=False)
    with pytest.raises(ValueError, match="T must be a positive"):
        nw.pe_mu(L, dt, 0.0)
    with pytest.raises(ValueError, match=r"dt must have shape \(3,\)"):
        nw.pe_mu(L, dt[:2], 1.0)
    with pytest.raises(ValueError, match="non-negative"):
        nw.pe_mu(L, -dt, 1.0)
    with pytest.raises(ValueError, match="symmetric"):
        nw.pe_mu(L + np.triu(np.ones((3, 3)), 1) - np.diag([2.0, 1.0, 0.0]), dt, 1.0)
    with pytest.raises(ValueError, match="sum to zero"):
        nw.pe_mu(L + np.eye(3), dt, 1.0)
    with pytest.raises(ValueError, match=r"Q Q\^T = I"):
        nw.pe_mu(L, dt, 1.0, Q=2.0 * nw.coordination_projection(3))


# --------------------------------------------------------------------------- QoS estimate (4.29)


def test_qos_estimate_is_the_trailing_window_of_eq_4_29():
    rng = np.random.default_rng(11)
    L, dt = random_weighted_schedule(3, 12, rng)
    T = 2.0
    t_grid = np.linspace(T, dt.sum(), 37)
    q = nw.qos_estimate(L, dt, T, t_grid, periodic=False)
    ref = [direct_mu(L, dt, T, t - T, periodic=False) for t in t_grid]
    np.testing.assert_allclose(q, ref, atol=1e-12)
    assert q.min() >= nw.pe_mu(L, dt, T, periodic=False) - 1e-12
    with pytest.raises(ValueError, match="t >= T"):
        nw.qos_estimate(L, dt, T, [1.0, 3.0])
    with pytest.raises(ValueError, match="must lie in"):
        nw.qos_estimate(L, dt, T, [dt.sum() + 1.0], periodic=False)


def test_qos_estimate_of_the_cycled_single_edges_stays_at_or_above_0_3():
    # For this cycle the sliding estimate touches mu = 0.3 at every switching instant.
    L, dt = nw.periodic_schedule(SINGLE_EDGES3, 0.5)
    t = np.arange(5.0, 20.0, 0.01)
    q = nw.qos_estimate(L, dt, 5.0, t)
    assert q.min() == pytest.approx(0.3, abs=1e-12)
    on_switch = np.isclose(np.mod(t, 0.5), 0.0, atol=1e-9) | np.isclose(np.mod(t, 0.5), 0.5)
    np.testing.assert_allclose(q[on_switch], 0.3, atol=1e-12)
    assert np.all(q[~on_switch] > 0.3)


# ------------------------------------------------------------------------ Remark 10 window scan


def test_scan_window_picks_the_T_maximizing_mu_over_4T_remark_10():
    # Hand values for the single-edge cycle (dwell 0.5 s, period 1.5 s):
    #   T = 0.5: one edge, mu = 0;  T = 1: two edges, times (.5, .5, 0), mu = 1/6;
    #   T = 1.5 and 3: every edge equally long, mu = 1/3;  T = 5: mu = 0.3.
    L, dt = nw.periodic_schedule(SINGLE_EDGES3, 0.5)
    T = np.array([0.5, 1.0, 1.5, 3.0, 5.0])
    scan = nw.scan_window(L, dt, T, n_leaders=1, rho_k=2.0)
    mu = np.array([0.0, triangle_mu(0.5, 0.5, 0.0, 1.0), 1 / 3, 1 / 3, 0.3])
    np.testing.assert_allclose(scan.mu, mu, atol=1e-12)
    np.testing.assert_allclose(scan.rate, mu / (4 * T), atol=1e-12)
    np.testing.assert_allclose(scan.k_P, 1.0 / (3 * T))
    np.testing.assert_allclose(scan.lambda_cd_star, mu / (4 * T) / (1 + 2.0 * 3 / 1), atol=1e-15)
    assert scan.T_best == 1.5 and scan.mu_best == pytest.approx(1 / 3)
    assert scan.rate_best == pytest.approx(1 / 18) and scan.k_P_best == pytest.approx(2 / 9)
    assert nw.scan_window(L, dt, T).lambda_cd_star is None
    with pytest.raises(ValueError, match="rho_k must be >= 2"):
        nw.scan_window(L, dt, T, rho_k=1.0)


# ---------------------------------------------------------------------------------- schedules


def test_periodic_schedule_cycles_and_repeats():
    L, dt = nw.periodic_schedule(SINGLE_EDGES3, [0.5, 1.0, 0.25], cycles=2)
    assert L.shape == (6, 3, 3)
    np.testing.assert_array_equal(dt, [0.5, 1.0, 0.25] * 2)
    np.testing.assert_array_equal(L[3], SINGLE_EDGES3[0])
    S = nw.repeat(nw.periodic_schedule(SINGLE_EDGES3, 0.5), 3)
    assert S.duration == pytest.approx(4.5) and S.times[-1] == pytest.approx(4.5)


def test_random_schedules_are_reproducible_by_seed_and_follow_their_rule():
    a = nw.random_schedule(SINGLE_EDGES3, 0.5, 1000.0, seed=7)
    b = nw.random_schedule(SINGLE_EDGES3, 0.5, 1000.0, seed=7)
    c = nw.random_schedule(SINGLE_EDGES3, 0.5, 1000.0, seed=8)
    np.testing.assert_array_equal(a.L, b.L)
    assert not np.array_equal(a.L, c.L)
    assert a.L.shape[0] == 2000 and np.all(a.dt == 0.5)

    def which(S):
        return np.array([[np.array_equal(Lk, G) for G in SINGLE_EDGES3] for Lk in S.L]).argmax(1)

    uniform = which(a)
    counts = np.bincount(uniform, minlength=3)
    assert np.all(np.abs(counts - 2000 / 3) < 5 * math.sqrt(2000 * 2 / 9))  # 5 sigma
    assert np.mean(uniform[1:] == uniform[:-1]) == pytest.approx(1 / 3, abs=0.05)
    no_repeat = which(nw.random_schedule(SINGLE_EDGES3, 0.5, 1000.0, seed=7, rule="no-repeat"))
    assert np.all(no_repeat[1:] != no_repeat[:-1])
    assert np.all(np.abs(np.bincount(no_repeat) - 2000 / 3) < 120)
    short = nw.random_schedule(SINGLE_EDGES3, 0.5, 1.2, seed=0)
    np.testing.assert_allclose(short.dt, [0.5, 0.5, 0.2])
    with pytest.raises(ValueError, match="rule must be"):
        nw.random_schedule(SINGLE_EDGES3, 0.5, 10.0, seed=0, rule="round-robin")
    with pytest.raises(ValueError, match="at least two graphs"):
        nw.random_schedule(SINGLE_EDGES3[:1], 0.5, 10.0, seed=0, rule="no-repeat")


def test_design_md_uniform_random_switching_misses_0_15_no_repeat_does_not():
    # docs/reference-results.md: uniform switching among the three single-edge graphs every
    # 0.5 s gives mu(T = 5 s) of only about 0.05-0.15; avoiding a repeat of the active graph
    # does better.
    # Hand bound for the no-repeat rule: a 10-slot window holds one graph at most 5 times, and
    # the worst split (5, 5, 0) gives triangle_mu(2.5, 2.5, 0, 5) = 1/6.
    uniform, no_repeat = [], []
    for seed in range(40):
        for rule, out in (("uniform", uniform), ("no-repeat", no_repeat)):
            S = nw.random_schedule(SINGLE_EDGES3, 0.5, 85.0, seed=seed, rule=rule)
            out.append(nw.pe_mu(*S, 5.0, periodic=False))
    uniform, no_repeat = np.array(uniform), np.array(no_repeat)
    assert triangle_mu(2.5, 2.5, 0.0, 5.0) == pytest.approx(1 / 6)
    assert np.all((uniform > 0.04) & (uniform < 0.15))
    assert np.all(no_repeat >= 1 / 6 - 1e-12)
    assert np.any(np.isclose(no_repeat, 1 / 6, atol=1e-12))


# -------------------------------------------------------------------------------- network logs


LOG = """# time [s], edges (1-based)
12.00, 1-2 2-3
12.50, 1-3   # a comment
13.00,
13.50, 3-2, 1-2
14.00, end
"""


def test_network_log_becomes_a_schedule(tmp_path):
    f = tmp_path / "net.log"
    f.write_text(LOG)
    L, dt = nw.schedule_from_log(f, 3)
    np.testing.assert_allclose(dt, [0.5, 0.5, 0.5, 0.5])
    np.testing.assert_array_equal(L[0], nw.laplacian(3, [(0, 1), (1, 2)]))
    np.testing.assert_array_equal(L[1], nw.laplacian(3, [(0, 2)]))
    np.testing.assert_array_equal(L[2], np.zeros((3, 3)))
    np.testing.assert_array_equal(L[3], nw.laplacian(3, [(1, 2), (0, 1)]))
    # without the end line the last record holds until t_end
    L2, dt2 = nw.parse_network_log(LOG.replace("14.00, end\n", ""), 3, t_end=15.0)
    np.testing.assert_allclose(dt2, [0.5, 0.5, 0.5, 1.5])


@pytest.mark.parametrize(
    ("text", "line", "message"),
    [
        ("0.0, 1-2\nx, 1-2\n1.0, end\n", 2, "time 'x' is not a number"),
        ("0.0, 1-2\n0.0, 2-3\n1.0, end\n", 2, "does not increase"),
        ("0.0, 1-4\n1.0, end\n", 1, "vehicle id 4 in '1-4' is outside 1..3"),
        ("0.0, 2-2\n1.0, end\n", 1, "joins vehicle 2 to itself"),
        ("0.0, 1_2\n1.0, end\n", 1, "edge '1_2' is not of the form"),
        ("0.0 1-2\n1.0, end\n", 1, "expected 'time, edge list'"),
        ("0.0, 1-2\n1.0, end\n2.0, 1-2\n", 3, "after the 'end' line"),
    ],
)
def test_network_log_errors_name_file_and_line(tmp_path, text, line, message):
    f = tmp_path / "bad.log"
    f.write_text(text)
    with pytest.raises(FleetcertError, match=rf"bad\.log:{line}: .*{message}"):
        nw.schedule_from_log(f, 3)


def test_network_log_without_an_end_needs_t_end(tmp_path):
    f = tmp_path / "open.log"
    f.write_text("0.0, 1-2\n")
    with pytest.raises(nw.NetworkLogError, match="open.log: no 'end' line"):
        nw.schedule_from_log(f, 2)
    with pytest.raises(nw.NetworkLogError, match="cannot read"):
        nw.schedule_from_log(tmp_path / "missing.log", 2)


# ---------------------------------------------------------------------------- packet dropouts


def test_dropouts_split_dwell_intervals_and_lower_mu_as_derived():
    # Two vehicles linked on [0, 10] except during the dropout [2, 5).  mu(T) = worst on-time/T:
    # T = 3 fits in the gap (mu = 0); T = 4 keeps at least 1 s of link (mu = 1/4).
    S = nw.with_dropouts(nw.Schedule(E12[None], np.array([10.0])), [(2.0, 5.0, [(0, 1)])])
    np.testing.assert_allclose(S.dt, [2.0, 3.0, 5.0])
    np.testing.assert_array_equal(S.L[1], ZERO2)
    assert nw.pe_mu(*S, 3.0, periodic=False) == pytest.approx(0.0, abs=1e-15)
    assert nw.pe_mu(*S, 4.0, periodic=False) == pytest.approx(0.25, abs=1e-12)


def test_dropouts_remove_weighted_edges_and_clip_to_the_schedule():
    L, dt = nw.periodic_schedule([2.0 * nw.laplacian(3, [(0, 1), (1, 2)])], 1.0, cycles=3)
    S = nw.with_dropouts((L, dt), [(0.5, 1.25, [(1, 0)]), (2.5, 9.0, None)])
    np.testing.assert_allclose(S.times, [0.0, 0.5, 1.0, 1.25, 2.0, 2.5, 3.0])
    np.testing.assert_array_equal(S.L[1], 2.0 * nw.laplacian(3, [(1, 2)]))
    np.testing.assert_array_equal(S.L[2], 2.0 * nw.laplacian(3, [(1, 2)]))
    np.testing.assert_array_equal(S.L[3], L[0])
    np.testing.assert_array_equal(S.L[5], np.zeros((3, 3)))
    # mu of the new schedule against the brute-force reference
    mu, t_min = nw.pe_mu_argmin(*S, 1.0, periodic=False)
    grid = np.linspace(0.0, 2.0, 801)
    assert mu == pytest.approx(min(direct_mu(*S, 1.0, t, False) for t in grid), abs=1e-12)
    with pytest.raises(ValueError, match="not an edge"):
        nw.with_dropouts((L, dt), [(0.0, 1.0, [(0, 3)])])
    with pytest.raises(ValueError, match="t_start < t_end"):
        nw.with_dropouts((L, dt), [(1.0, 1.0, None)])


def test_vehicle_dropout_removes_every_link_of_that_vehicle():
    full = nw.laplacian(4, [(i, j) for i in range(4) for j in range(i + 1, 4)])
    assert nw.incident_edges(4, [1]) == [(0, 1), (1, 2), (1, 3)]
    S = nw.with_dropouts(
        nw.Schedule(full[None], np.array([3.0])), [(1.0, 2.0, nw.incident_edges(4, [1]))]
    )
    np.testing.assert_array_equal(S.L[1], nw.laplacian(4, [(0, 2), (0, 3), (2, 3)]))
    assert not nw.is_connected(S.L[1]) and nw.is_connected(S.L[0])
    with pytest.raises(ValueError, match="0..3"):
        nw.incident_edges(4, [4])


def test_schedule_active_graph_lookup_periodic_and_held():
    s = nw.periodic_schedule(SINGLE_EDGES3, 0.5)
    assert s.periodic
    np.testing.assert_array_equal(
        s.active([0.0, 0.49, 0.5, 1.0, 1.49, 1.5, 1.6, 100.25]), [0, 0, 1, 2, 2, 0, 0, 2]
    )
    held = nw.Schedule(s.L, s.dt)  # not periodic: the last graph is held after the end
    np.testing.assert_array_equal(held.active([1.4, 1.5, 50.0]), [2, 2, 2])
    L, dt = s  # unpacks as the two arrays
    assert L.shape == (3, 3, 3) and dt.shape == (3,)


def test_flown_schedule_of_the_bundled_missions():
    from pathlib import Path

    from analysis.missions import load_mission

    ex = Path(__file__).resolve().parents[1] / "examples"
    s = nw.flown_schedule(load_mission(ex / "simultaneous_arrival.toml"))
    assert s.periodic and s.duration == pytest.approx(1.5)
    assert nw.pe_mu(s.L, s.dt, 5.0, periodic=True) == pytest.approx(0.3)
    road = nw.flown_schedule(load_mission(ex / "road_search.toml"))
    assert not road.periodic  # the dropout is written out
    k = road.active([100.0, 150.0])
    assert np.abs(road.L[k[0]]).sum() > 0 and road.L[k[1]][0, 0] == 0.0  # uav1 cut off at 150 s

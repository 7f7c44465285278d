"""Flown-schedule certificates: time of the exact (Lyapunov) route for a 50-vehicle fleet, the SDP
route for n = 3 and n = 10, and the flown rate / e_v gain beside the thesis guarantees.

Run: python benchmarks/bench_flown_schedule.py
Targets: the 50-vehicle certificate well under 5 s (issue 3); the 50-vehicle e'_v -> zeta gain
under 20 s, its anchored route within 3x of the default bound on the 10-ring.
"""

from __future__ import annotations

import time

import numpy as np

from analysis.certify import coordination
from analysis.certify.flown_schedule import (
    exact_certificate,
    flown_schedule_certificate,
    monodromy,
    sdp_certificate,
    speed_error_gain,
)
from analysis.network import laplacian, pe_mu

K_P, K_I = 0.1, 0.01


def ring_schedule(n: int, m: int, dwell: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """m topologies per period: each a random half of the ring edges plus two random chords."""
    rng = np.random.default_rng(seed)
    ring = [(i, (i + 1) % n) for i in range(n)]
    Ls = []
    for _ in range(m):
        keep = [e for e in ring if rng.random() < 0.5]
        chords = [tuple(rng.choice(n, 2, replace=False)) for _ in range(2)]
        Ls.append(laplacian(n, keep + chords))
    return np.stack(Ls), np.full(m, dwell)


def timed(f, repeat: int = 3):
    best, out = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = f()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main() -> None:
    # -- exact route, 50 vehicles, 20 topologies per period ------------------------------------
    L50, dt50 = ring_schedule(50, 20, 0.5, seed=1)
    t_exact50, cert50 = timed(lambda: flown_schedule_certificate(L50, dt50, 1, K_P, K_I))
    print(f"exact route, n = 50, 20 topologies: {t_exact50 * 1e3:8.1f} ms  (target < 5000 ms)")
    print(f"    {cert50.status}, rate {cert50.certified_rate:.4g} 1/s, {cert50.solves} solves")

    # -- SDP route beside the exact route, n = 3 and n = 10 -----------------------------------
    for n in (3, 10):
        L, dt = ring_schedule(n, 20 if n == 10 else 3, 0.5, seed=2)
        Phi = monodromy(L, dt, 1, K_P, K_I)
        P = float(dt.sum())
        t_ex, ex = timed(lambda Phi=Phi, P=P: exact_certificate(Phi, P))
        t_sdp, sd = timed(lambda Phi=Phi, P=P: sdp_certificate(Phi, P), repeat=1)
        print(
            f"n = {n:2d}: exact {t_ex * 1e3:8.2f} ms ({ex.status}, rho {ex.rho:.6f}) | "
            f"SDP {t_sdp * 1e3:8.1f} ms ({sd.status}, rho {sd.rho:.6f}, {sd.solves} solves) | "
            f"SDP/exact time ratio {t_sdp / t_ex:7.0f}x | spectral radius {ex.spectral_radius:.6f}"
        )
    print(f"exact route n = 50 vs SDP n = 10 time ratio: {t_exact50 / t_sdp:.3f}")

    # -- the Sec. 4.4 example (docs/reference-results.md) beside the thesis guarantees ---------
    L3 = np.stack([laplacian(3, [e]) for e in [(0, 1), (1, 2), (0, 2)]])
    dt3 = np.full(3, 0.5)
    T = 5.0
    mu = pe_mu(L3, dt3, T)
    lam_cd = coordination.coordination_rate(K_P, 3, 1, mu, T)
    cert = flown_schedule_certificate(L3, dt3, 1, K_P, K_I)
    print(
        f"n = 3 cycled single edges, mu(T = 5 s) = {mu:.3f}: flown rate {cert.exact_rate:.4g} 1/s,"
        f" certified {cert.certified_rate:.4g} 1/s, lambda_cd (4.9) = {lam_cd:.3g} 1/s,"
        f" ratio {cert.exact_rate / lam_cd:.1f}"
    )
    v_d_min, theta = 18.0, 0.5  # assumed for the comparison only
    k_I_417 = coordination.prescribed_k_I(K_P, 3, 1, mu, T)
    for k_I, label in ((K_I, "flown k_I = 0.01"), (k_I_417, f"(4.17) k_I = {k_I_417:.3g}")):
        t_g, g = timed(lambda k_I=k_I: speed_error_gain(L3, dt3, 1, K_P, k_I), repeat=1)
        print(
            f"    e_v -> zeta gain bound, {label}: {g.gain_ev(v_d_min):.4g} s/m "
            f"(v_d_min = {v_d_min} m/s; {t_g:.2f} s)"
        )
    kz1 = coordination.kappa_zeta1(K_P, 3, 1, mu, T, v_d_min, theta)
    print(f"    kappa_zeta1 (C.4) with the (4.17) k_I, theta_lambda = {theta}: {kz1:.4g} s/m")

    # -- e'_v -> zeta gain on rings cycling their single-edge graphs every 0.5 s --------------
    # (before the batched tail bound: n = 3 took 0.5 s, n = 10 took 216 s; before the anchored
    # route: n = 20 took 27 s, n = 50 was out of reach)
    for n in (3, 10, 20):
        Lr = np.stack([laplacian(n, [(i, (i + 1) % n)]) for i in range(n)])
        dtr = np.full(n, 0.5)
        t_g, g = timed(lambda Lr=Lr, dtr=dtr: speed_error_gain(Lr, dtr, 1, K_P, K_I), repeat=1)
        print(
            f"speed_error_gain, ring of {n:2d}, single edges: {t_g:6.2f} s; gain "
            f"{g.gain:.4g}, {g.grid_points} grid points, {g.periods_summed} periods"
        )
    # -- anchored route alone beside the default on the 10-ring, and n = 50 -------------------
    Lr = np.stack([laplacian(10, [(i, (i + 1) % 10)]) for i in range(10)])
    dtr = np.full(10, 0.5)
    t_a, ga = timed(
        lambda: speed_error_gain(Lr, dtr, 1, K_P, K_I, exact_budget=0, last_period_budget=0), 1
    )
    t_d, gd = timed(lambda: speed_error_gain(Lr, dtr, 1, K_P, K_I), repeat=1)
    print(
        f"ring of 10: anchored route alone {ga.gain:.4g} ({t_a:.2f} s) vs default {gd.gain:.4g} "
        f"({t_d:.2f} s), ratio {ga.gain / gd.gain:.2f} (goal <= 3)"
    )
    t_g, g = timed(lambda: speed_error_gain(L50, dt50, 1, K_P, K_I), repeat=1)
    print(
        f"speed_error_gain, n = 50, 20 ring-plus-chords topologies: {t_g:6.2f} s (target < 20 s);"
        f" gain {g.gain:.4g}, {g.grid_points} grid points"
    )


if __name__ == "__main__":
    main()

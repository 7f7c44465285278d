"""Exact PE level mu of (2.14) on a 10,000-switch, 50-vehicle schedule versus dense sampling.

Run: ``python benchmarks/bench_network.py`` (options: ``--help``).  Prints the time of the
exact ``pe_mu`` and, in the same run, of two sampled estimates of the same quantity on a grid
of window starts: a naive loop (integrate each window directly, then ``eigvalsh``) and a
vectorized one (``window_mu`` on the grid).  Sampling only gives an upper bound on mu; the
printed gap shows what a sampled "certificate" would overstate.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from analysis import network as nw


def topology_set(n: int, k: int, p: float, rng: np.random.Generator) -> np.ndarray:
    """k random undirected graphs on n vertices, each edge present with probability p."""
    out = []
    for _ in range(k):
        A = np.triu(rng.random((n, n)) < p, 1).astype(float)
        A = A + A.T
        out.append(np.diag(A.sum(1)) - A)
    return np.array(out)


def naive_sampled_mu(L, dt, T, starts, Q) -> float:
    """min over the grid of lambda_min((1/n)(1/T) int_t^{t+T} Q L Q^T), one window at a time."""
    s = np.concatenate(([0.0], np.cumsum(dt)))
    n = L.shape[-1]
    best = np.inf
    for t in starts:
        a, b = t, t + T
        k0 = np.searchsorted(s, a, side="right") - 1
        k1 = np.searchsorted(s, b, side="left")
        W = np.zeros((n, n))
        for k in range(k0, k1):
            W += (min(b, s[k + 1]) - max(a, s[k])) * L[k]
        best = min(best, np.linalg.eigvalsh(Q @ W @ Q.T)[0])
    return best / (n * T)


def timed(f: Callable[[], Any]) -> tuple[Any, float, float]:
    """f(), its wall-clock time and its CPU time (the machine may be shared)."""
    w0, c0 = time.perf_counter(), time.process_time()
    out = f()
    return out, time.perf_counter() - w0, time.process_time() - c0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vehicles", type=int, default=50)
    ap.add_argument("--switches", type=int, default=10_000)
    ap.add_argument("--dwell", type=float, default=0.5, help="switching period [s]")
    ap.add_argument("--T", type=float, default=5.25, help="PE window [s]")
    ap.add_argument("--grid", type=float, default=0.1, help="sampling step of window starts [s]")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()

    rng = np.random.default_rng(args.seed)
    n, m = args.vehicles, args.switches
    topo = topology_set(n, 20, 4.0 / n, rng)
    S = nw.random_schedule(topo, args.dwell, m * args.dwell, seed=args.seed, rule="no-repeat")
    T = args.T
    duration = S.duration
    print(
        f"schedule: n = {n} vehicles, m = {S.L.shape[0]} dwell intervals of {args.dwell} s "
        f"({duration:.0f} s), 20 random graphs (edge probability {4.0 / n:.3f}), "
        f"window T = {T} s, non-periodic"
    )

    (mu, t_min), w_ex, c_ex = timed(lambda: nw.pe_mu_argmin(*S, T, periodic=False))
    print(f"exact pe_mu      : mu  = {mu:.6e} (worst window starts at t = {t_min:.2f} s)")
    print(f"{'':19}wall {w_ex:6.2f} s, cpu {c_ex:6.2f} s")

    grid = np.arange(0.0, duration - T + 1e-9, args.grid)
    mu_vec, w_vec, c_vec = timed(lambda: float(nw.window_mu(*S, T, grid, periodic=False).min()))
    print(f"sampled, batched : mu <= {mu_vec:.6e} on {grid.size} starts (step {args.grid} s)")
    print(f"{'':19}wall {w_vec:6.2f} s, cpu {c_vec:6.2f} s, cpu ratio to exact {c_vec / c_ex:.1f}x")

    Q = nw.coordination_projection(n)
    mu_nv, w_nv, c_nv = timed(lambda: naive_sampled_mu(S.L, S.dt, T, grid, Q))
    print(f"sampled, naive   : mu <= {mu_nv:.6e} on {grid.size} starts (step {args.grid} s)")
    print(f"{'':19}wall {w_nv:6.2f} s, cpu {c_nv:6.2f} s, cpu ratio to exact {c_nv / c_ex:.1f}x")
    print(
        f"the sampled minimum overstates the exact mu by {mu_vec - mu:.3e} "
        f"({(mu_vec - mu) / mu:.2e} relative); exact <= sampled: "
        f"{mu <= min(mu_vec, mu_nv) + 1e-12}"
    )


if __name__ == "__main__":
    main()

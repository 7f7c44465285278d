"""Build and evaluation times of framed paths, and their accuracy against closed forms.

Run: python benchmarks/bench_paths.py
"""

from __future__ import annotations

import time

import numpy as np

from analysis.paths import path_from_segments, path_from_waypoints


def best_of(f, n: int = 7) -> float:
    ts = []
    for _ in range(n):
        t0 = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t0)
    return min(ts)


def main() -> None:
    R, c, turns = 120.0, 25.0, 3
    gamma = float(np.arctan2(c, R))
    seg = {"kind": "helix", "radius": R, "turns": -turns, "climb": 2 * np.pi * turns * c}
    t_build = best_of(lambda: path_from_segments([0, 0, 0], 0.3, gamma, [seg]), 3)
    helix = path_from_segments([0, 0, 0], 0.3, gamma, [seg])
    rng = np.random.default_rng(1)
    # a sampled flight track (as from a CSV file): figure-eight with climb, 2000 points
    s = np.linspace(0, 2 * np.pi, 2000)
    pts = np.stack([1500 * np.sin(s), 700 * np.sin(2 * s), -200 - 30 * s], axis=1)
    t_build_wp = best_of(lambda: path_from_waypoints(pts), 1)
    wp = path_from_waypoints(pts)
    print(
        f"build: helix ({len(helix.ell_nodes)} nodes) {t_build * 1e3:.1f} ms; "
        f"2000-waypoint figure-eight spline ({len(wp.ell_nodes)} nodes) {t_build_wp * 1e3:.0f} ms"
    )

    n = 100_000
    for name, path in (("helix", helix), ("spline", wp)):
        ell = rng.uniform(0, path.length, n)
        for meth in ("position", "tangent", "frame", "k1k2", "torsion", "flight_path_angle"):
            t = best_of(lambda m=meth, p=path, e=ell: getattr(p, m)(e))
            print(f"{name:6s} {meth:18s} 1e5 random ell: {t * 1e3:6.2f} ms")
        t = best_of(lambda p=path: p.frame(0.5 * p.length), 50)
        print(f"{name:6s} frame, one scalar ell: {t * 1e6:6.1f} us")

    exact_len = 2 * np.pi * turns * np.hypot(R, c)
    ell = helix.sample(200_001)
    print(f"helix length relative error: {helix.length / exact_len - 1:.2e}")
    kap = np.abs(helix.curvature(ell) / (R / (R**2 + c**2)) - 1).max()
    tau = np.abs(helix.torsion(ell) / (c / (R**2 + c**2)) - 1).max()
    print(f"helix max relative error: curvature {kap:.2e}, torsion {tau:.2e}")
    F = helix.frame(ell)
    orth = np.abs(np.swapaxes(F, -1, -2) @ F - np.eye(3)).max()
    print(f"frame orthonormality error: {orth:.2e}")


if __name__ == "__main__":
    main()

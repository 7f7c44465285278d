"""Build and evaluation times of framed paths, and their accuracy against closed forms.

Scalar evaluation (one ell per call, as a path-following law in a co-simulation loop calls it)
is timed side by side for the scalar fast path (a Python float), the array path called with a
1-element array, and a plain ``scipy.interpolate.CubicSpline`` evaluation of the position at one
point as a reference; the printed ratios compare them in the same run.

Run: python benchmarks/bench_paths.py
"""

from __future__ import annotations

import time

import numpy as np
from scipy.interpolate import CubicSpline

from analysis.paths import path_from_segments, path_from_waypoints


def best_of(f, n: int = 7) -> float:
    ts = []
    for _ in range(n):
        t0 = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t0)
    return min(ts)


def per_call(f, args, repeat: int = 5) -> float:
    """Best-of-``repeat`` mean time (s) of f(x) over the values in ``args``."""

    def loop() -> None:
        for x in args:
            f(x)

    return best_of(loop, repeat) / len(args)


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

    # reference: scipy CubicSpline of the same waypoints (chord-length parameter), one point
    chord = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))]
    cs = CubicSpline(chord, pts, bc_type="natural")

    print("\nscalar evaluation, one ell per call (us per call; ratio = 1-element array / float):")
    for name, path in (("helix", helix), ("spline", wp)):
        xs = rng.uniform(0, path.length, 2000).tolist()
        arrs = [np.array([x]) for x in xs]
        if name == "spline":
            u = rng.uniform(0, chord[-1], 2000).tolist()
            t_cs = per_call(cs, u)
            print(f"  {name:6s} scipy CubicSpline(u) position reference: {t_cs * 1e6:6.2f} us")
        for meth in ("position", "frame", "k1k2", "torsion", "omega_F_I"):
            f = getattr(path, meth)
            if meth == "omega_F_I":
                f = lambda x, g=f: g(x, 20.0)  # noqa: E731
            t_f = per_call(f, xs)
            t_a = per_call(f, arrs)
            ref = f"  vs CubicSpline x{t_f / t_cs:4.2f}" if name == "spline" else ""
            print(
                f"  {name:6s} {meth:10s} float {t_f * 1e6:6.2f} us   1-element array "
                f"{t_a * 1e6:6.1f} us   ratio {t_a / t_f:5.1f}{ref}"
            )

    n = 100_000
    print(f"\nvectorized evaluation, {n} random ell (ms):")
    for name, path in (("helix", helix), ("spline", wp)):
        ell = rng.uniform(0, path.length, n)
        for meth in ("position", "tangent", "frame", "k1k2", "torsion", "flight_path_angle"):
            t = best_of(lambda m=meth, p=path, e=ell: getattr(p, m)(e))
            print(f"  {name:6s} {meth:18s} {t * 1e3:6.2f} ms")
        t_cs = best_of(lambda p=path, e=ell: cs(e * (chord[-1] / p.length)))
        if name == "spline":
            print(f"  {name:6s} scipy CubicSpline(u) position reference {t_cs * 1e3:6.2f} ms")

    exact_len = 2 * np.pi * turns * np.hypot(R, c)
    ell = helix.sample(200_001)
    print(f"\nhelix length relative error: {helix.length / exact_len - 1:.2e}")
    kap = np.abs(helix.curvature(ell) / (R / (R**2 + c**2)) - 1).max()
    tau = np.abs(helix.torsion(ell) / (c / (R**2 + c**2)) - 1).max()
    print(f"helix max relative error: curvature {kap:.2e}, torsion {tau:.2e}")
    F = helix.frame(ell)
    orth = np.abs(np.swapaxes(F, -1, -2) @ F - np.eye(3)).max()
    print(f"frame orthonormality error: {orth:.2e}")


if __name__ == "__main__":
    main()

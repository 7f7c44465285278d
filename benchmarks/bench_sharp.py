"""The sharp route: proven vs sampled rate, proven vs closed-form constants, and its time.

Run: python benchmarks/bench_sharp.py
Targets (issue 23): the sharp certificate of a 3-vehicle mission <= 60 s cold on 2 cores, a
re-run (verified results cached) <= 2 s. Side by side, in this run: the verified lambda_pf
against the best of a dense sample and against (3.6); the whole `fleetcert certify` process
cold (cache off) against warm.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from analysis.certify.path_following import path_following_rate
from analysis.certify.sharp_path_following import rate_ratio, verified_path_following_rate

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
#: (label, k_ell, k_R, d, c, c1, v_min, v_max)
GAINS = [
    ("thesis gains, c = 0.3, c1 = 150 m", 0.2, 0.5, 125.0, 0.3, 150.0, 18.0, 32.0),
    ("thesis gains, c = 0.6, c1 = 300 m", 0.2, 0.5, 125.0, 0.6, 300.0, 18.0, 32.0),
    ("k_R = 1, d = 60 m, c = 0.5, c1 = 120 m", 0.3, 1.0, 60.0, 0.5, 120.0, 18.0, 32.0),
    ("certified_arrival's gains and domain", 0.0794, 0.25, 158.0, 0.141, 223.4, 18.0, 32.0),
]


def dense_minimum(k_ell, k_R, d, c, c1, v_min, v_max, n=1500) -> float:
    r = np.linspace(0.0, c, n)[:, None]
    th = np.linspace(0.0, np.pi / 2, n)[None, :]
    return min(k_ell, *(float(rate_ratio(r, th, v, k_R, d, c1).min()) for v in (v_min, v_max)))


def process_seconds(mission: Path, env: dict[str, str]) -> float:
    t = time.perf_counter()
    subprocess.run([sys.executable, "-m", "analysis", "certify", str(mission)], env=env,
                   stdout=subprocess.DEVNULL, check=False)  # fmt: skip
    return time.perf_counter() - t


def main() -> None:
    print(f"{'gains':<40} {'proven':>9} {'dense':>9} {'gap':>8} {'(3.6)':>10} {'ratio':>8}"
          f" {'boxes':>6} {'s':>6}")  # fmt: skip
    for label, *g in GAINS:
        res = verified_path_following_rate(*g)
        dense = dense_minimum(*g)
        closed = path_following_rate(*g)
        print(f"{label:<40} {res.lower:9.5f} {dense:9.5f} {(dense - res.lower) / dense:8.2%}"
              f" {closed:10.3g} {res.lower / closed if closed > 0 else float('nan'):8.0f}"
              f" {res.boxes:6d} {res.seconds:6.2f}")  # fmt: skip
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "XDG_CACHE_HOME": cache}
        for name in ("certified_arrival", "simultaneous_arrival"):
            mission = EXAMPLES / f"{name}.toml"
            cold = process_seconds(mission, {**env, "FLEETCERT_VERIFIED_CACHE": "0"})
            first = process_seconds(mission, env)
            warm = process_seconds(mission, env)
            print(f"fleetcert certify {name}: cold {cold:.2f} s (cache off), first {first:.2f} s,"
                  f" warm {warm:.2f} s, warm/cold {warm / cold:.2f}")  # fmt: skip


if __name__ == "__main__":
    main()

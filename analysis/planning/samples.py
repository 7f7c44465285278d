"""Random 3D planning goals for tests and benchmarks (the family of issue 13, part 1).

``random_goal(n, seed)`` returns a goal document (the TOML tables as a dict, for
``parse_goal``): n vehicles in line abreast (``spacing`` apart, at random altitudes between
150 m and 450 m) fly chords of 2.0-2.6 km (draws with a chord outside are rejected) to a
line abreast ``spacing`` apart whose heading differs from the initial one by up to +-50 deg
(each vehicle adds up to +-5 deg of its own, within the +-50 deg), each changing altitude by
up to +-120 m, to arrive simultaneously at t_d* = 1.1 x the mean chord / 24 m/s, level, at
24 m/s, deconflicted in space or in time by E = 100 m. Limits: 18-32 m/s, 1 m/s^2,
kappa_max = 0.0094 1/m, tau_max = 0.01 1/m, gamma in [-15, 15] deg, the default roll-rate
limit.

Why these goals are feasible: the chord, at most 2.6 km, leaves a straight stretch of at least
1.2 km between turns of at most 55 deg; climbing 120 m on it needs a slope of at most
1.875 x 120 / 1200 = 0.19 < tan 15 deg; turns of 55 deg over 400 m need a mean curvature of
0.0024 1/m, a quarter of kappa_max; t_d* gives cruise speeds near 24 m/s for lengths 1.0-1.2
chords, inside 18-32 m/s with a 10 s arrival margin; the line abreast keeps the order of the
vehicles, so the straight-line paths of neighbours stay ``spacing`` x cos(55 deg) > E apart.
The planner's success rate on them is therefore a lower bound of its rate on feasible goals.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def random_goal(
    n: int, seed: int, *, deconfliction: str = "space", spacing: float = 300.0
) -> dict[str, Any]:
    rng = np.random.default_rng(seed)
    for _ in range(10_000):  # rejection: every vehicle's chord in [2000, 2600] m
        doc = _draw(rng, n, seed, deconfliction, spacing)
        if all(2000.0 <= _chord(v) <= 2600.0 for v in doc["vehicles"]):
            return doc
    raise RuntimeError(f"random_goal: no draw with chords in 2.0-2.6 km for n = {n}")


def _chord(v: dict[str, Any]) -> float:
    b = v["boundary"]
    p0, pf = b["initial_position"], b["final_position"]
    return math.hypot(pf[0] - p0[0], pf[1] - p0[1])


def _draw(
    rng: np.random.Generator, n: int, seed: int, deconfliction: str, spacing: float
) -> dict[str, Any]:
    psi0 = rng.uniform(0.0, 2 * math.pi)
    dpsi = rng.uniform(-math.radians(45.0), math.radians(45.0))  # formation heading change
    bearing = psi0 + rng.uniform(-0.3, 0.3) * dpsi  # chord direction, between the headings
    chord = rng.uniform(2000.0, 2600.0)
    e0 = np.array([math.cos(psi0), math.sin(psi0)])
    l0 = np.array([-e0[1], e0[0]])
    psif = psi0 + dpsi
    ef = np.array([math.cos(psif), math.sin(psif)])
    lf = np.array([-ef[1], ef[0]])
    c = np.array([math.cos(bearing), math.sin(bearing)]) * chord
    t_arr = 1.1 * chord / 24.0
    vehicles = []
    for k in range(n):
        off = k - 0.5 * (n - 1)
        h0 = rng.uniform(150.0, 450.0)
        hf = h0 + rng.uniform(-120.0, 120.0)
        p0 = off * spacing * l0
        pf = c + off * spacing * lf
        own = rng.uniform(-math.radians(5.0), math.radians(5.0))
        dk = max(-math.radians(50.0), min(math.radians(50.0), dpsi + own))
        vehicles.append(
            {
                "name": f"uav{k + 1}",
                "leader": k == 0,
                "boundary": {
                    "initial_position": [float(p0[0]), float(p0[1]), -h0],
                    "initial_heading": psi0 % (2 * math.pi),
                    "initial_speed": 24.0,
                    "final_position": [float(pf[0]), float(pf[1]), -hf],
                    "final_heading": (psi0 + dk) % (2 * math.pi),
                    "final_speed": 24.0,
                },
            }
        )
    return {
        "mission": {
            "name": f"random3d_n{n}_seed{seed}",
            "kind": "simultaneous",
            "t_d_final": t_arr,
            "deconfliction": deconfliction,
        },
        "planning": {"arrival_margin": 10.0, "clearance": 100.0, "transition": 10.0},
        "limits": {
            "v_min": 18.0,
            "v_max": 32.0,
            "a_max": 1.0,
            "kappa_max": 0.0094,
            "tau_max": 0.01,
            "gamma_min": math.radians(-15.0),
            "gamma_max": math.radians(15.0),
        },
        "vehicles": vehicles,
        "gains": {"k_ell": 0.2, "k_R": 0.5, "d": 125.0, "k_P": 0.1, "k_I": 0.01},
    } | (
        {
            "network": {
                "topologies": [[[f"uav{k + 1}", f"uav{k + 2}"] for k in range(n - 1)]],
                "T": 5.0,
                "schedule": {"kind": "periodic", "dwell": 0.5},
            }
        }
        if n >= 2
        else {}
    )

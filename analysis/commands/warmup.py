"""`fleetcert warm-up`: compile the flight kernels ahead of time.

numba compiles the tick loops on their first use and keeps them on disk (in the package's
`__pycache__`, or in the user cache when that is not writable, or in $NUMBA_CACHE_DIR), so the
first `simulate` after an install waits for them. This command flies the bundled
simultaneous-arrival mission for one second in each kind of run: the batch engine with the
PI law (4.4) and with a Chapter 6 law, and the in-process built-in FMU when it is built.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

from analysis import resources
from analysis.engines.simulate import simulate
from analysis.errors import FleetcertError
from analysis.missions import load_mission

#: (what, engine, coordination law) of each run
RUNS = (
    ("batch engine, PI law (4.4)", "batch", None),
    ("batch engine, Chapter 6 estimators", "batch", "hybrid"),
    ("built-in FMU in-process", "fmu", None),
)


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add `warm-up` to the `fleetcert` parser."""
    p = subparsers.add_parser(
        "warm-up",
        help="compile the flight kernels ahead of time (once per install)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    mission = load_mission(resources.examples_dir() / "simultaneous_arrival.toml")
    sim = mission.simulation
    assert sim is not None
    short = dataclasses.replace(mission, simulation=dataclasses.replace(sim, t_final=1.0))
    for what, engine, law in RUNS:
        start = time.perf_counter()
        try:
            result = simulate(short, engine=engine, law=law)
        except FleetcertError as exc:
            print(f"{what}: skipped ({exc}); `fleetcert fmus build` builds the FMUs")
            continue
        compile_s = result.result.timing.get("compile_s", 0.0)
        print(f"{what}: ready in {time.perf_counter() - start:.1f} s (compiling {compile_s:.1f} s)")
    return 0

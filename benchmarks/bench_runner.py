"""Cost per step of the isolated FMU runner beside a direct in-process fmpy call.

Usage: python benchmarks/bench_runner.py [FILE.fmu] [--steps N]

Default FMU: fmus/UAV_fmi2.fmu when present, else the kinematic test UAV compiled from
tests/broken_models/uav_kinematic.c. Both sides exchange the same convention inputs and outputs
each step (set inputs, doStep, get outputs); the isolated side sends one message each way.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def default_fmu(workdir: Path) -> Path:
    project = ROOT / "fmus" / "UAV_fmi2.fmu"
    if project.is_file():
        return project
    sys.path.insert(0, str(ROOT / "tests"))
    from broken_fmus import build_fmu

    return build_fmu("good", workdir)


def bench_direct(path: Path, vr_in, vr_out, u, steps: int, dt: float) -> float:
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(path))
    folder = extract(str(path))
    try:
        fmu = FMU2Slave(
            guid=md.guid,
            unzipDirectory=folder,
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName="direct",
        )
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        u_list = list(u)
        start = time.perf_counter()
        for k in range(steps):
            fmu.setReal(vr_in, u_list)
            fmu.doStep(k * dt, dt)
            fmu.getReal(vr_out)
        elapsed = time.perf_counter() - start
        fmu.terminate()
        fmu.freeInstance()
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    return elapsed / steps


def bench_isolated(path: Path, steps: int, dt: float, use_dict: bool) -> tuple[float, list, list]:
    from analysis.fmu.runner import FMURunner

    with FMURunner(path) as runner:
        y0 = runner.instantiate(0.0)
        u = np.array([0.0, 0.0, y0["v"]])
        vr_in = [s.value_reference for s in runner.interface.inputs]
        vr_out = [s.value_reference for s in runner.interface.outputs]
        named = dict(zip(runner.input_names, u.tolist(), strict=True))
        start = time.perf_counter()
        if use_dict:
            for k in range(steps):
                runner.step(k * dt, dt, named)
        else:
            for k in range(steps):
                runner.step_array(k * dt, dt, u)
        elapsed = time.perf_counter() - start
    return elapsed / steps, vr_in, vr_out, u


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("fmu", nargs="?", type=Path)
    parser.add_argument("--steps", type=int, default=5000)
    parser.add_argument("--dt", type=float, default=0.01)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        path = args.fmu or default_fmu(Path(tmp))
        iso_array, vr_in, vr_out, u = bench_isolated(path, args.steps, args.dt, use_dict=False)
        iso_dict, *_ = bench_isolated(path, args.steps, args.dt, use_dict=True)
        direct = bench_direct(path, vr_in, vr_out, u, args.steps, args.dt)
    print(
        f"FMU: {path}  ({args.steps} steps of {args.dt:g} s, {len(vr_in)} in / {len(vr_out)} out)"
    )
    print(f"{'':28s}{'us/step':>10s}{'ratio':>8s}")
    print(f"{'direct fmpy FMU2Slave':28s}{direct * 1e6:10.1f}{1.0:8.2f}")
    print(f"{'isolated step_array':28s}{iso_array * 1e6:10.1f}{iso_array / direct:8.2f}")
    print(f"{'isolated step (dict)':28s}{iso_dict * 1e6:10.1f}{iso_dict / direct:8.2f}")
    print(f"isolation overhead: {(iso_array - direct) * 1e6:.1f} us per step (array messages)")


if __name__ == "__main__":
    main()

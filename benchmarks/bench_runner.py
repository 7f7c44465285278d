"""Cost per step of the isolated FMU runner beside a direct in-process fmpy call.

Usage: python benchmarks/bench_runner.py [FILE.fmu] [--steps N] [--instances K] [--ticks N]

Default FMU: the project UAV FMU (FMI 2.0, built by ensure_fmu when missing or out of date), else
the kinematic test UAV compiled from tests/broken_models/uav_kinematic.c. Every side exchanges
the same convention inputs and outputs each step (set inputs, doStep, get outputs).

Single instance: FMURunner (one message each way per step) against one fmpy FMU2Slave.
Fleet (default 3 instances, dt = 0.01 s, 9500 ticks): one FMUInstances worker hosting all
instances (one message each way per tick) against one FMURunner worker per instance (one message
each way per instance and tick) and against in-process fmpy; best of --repeat runs, in us per
tick, with ratios to in-process fmpy, and a check that all sides end with the same outputs.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from contextlib import ExitStack
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def default_fmu(workdir: Path) -> Path:
    from analysis.errors import FMUError
    from analysis.fmu.build import ensure_fmu

    try:
        return ensure_fmu("UAV", "2.0")
    except FMUError as exc:
        print(f"cannot build the project UAV FMU ({exc}); using the kinematic test UAV")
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


def fleet_inputs(count: int) -> np.ndarray:
    """Different constant commands (q_cmd, r_cmd, v_cmd) per instance."""
    return np.array([[0.01 * k, -0.02 * k, 20.0 + k] for k in range(count)])


def fleet_one_worker(path: Path, count: int, steps: int, dt: float) -> tuple[float, np.ndarray]:
    from analysis.fmu.runner import FMUInstances

    u = fleet_inputs(count)
    with FMUInstances(path, count) as fleet:
        y = fleet.instantiate(0.0)
        start = time.perf_counter()
        for k in range(steps):
            y = fleet.step_array(k * dt, dt, u)
        elapsed = time.perf_counter() - start
    return elapsed / steps, y


def fleet_workers(path: Path, count: int, steps: int, dt: float) -> tuple[float, np.ndarray]:
    from analysis.fmu.runner import FMURunner

    u = fleet_inputs(count)
    with ExitStack() as stack:
        runners = [stack.enter_context(FMURunner(path)) for _ in range(count)]
        for runner in runners:
            runner.instantiate(0.0)
        start = time.perf_counter()
        for k in range(steps):
            y = [r.step_array(k * dt, dt, u[i]) for i, r in enumerate(runners)]
        elapsed = time.perf_counter() - start
    return elapsed / steps, np.array(y)


def fleet_direct(
    path: Path, count: int, steps: int, dt: float, vr_in: list, vr_out: list
) -> tuple[float, np.ndarray]:
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(path))
    folder = extract(str(path))
    u = fleet_inputs(count).tolist()
    try:
        fmus = []
        for i in range(count):
            fmu = FMU2Slave(
                guid=md.guid,
                unzipDirectory=folder,
                modelIdentifier=md.coSimulation.modelIdentifier,
                instanceName=f"direct_{i}",
            )
            fmu.instantiate()
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
            fmu.exitInitializationMode()
            fmus.append(fmu)
        start = time.perf_counter()
        for k in range(steps):
            t = k * dt
            y = []
            for i, fmu in enumerate(fmus):
                fmu.setReal(vr_in, u[i])
                fmu.doStep(t, dt)
                y.append(fmu.getReal(vr_out))
        elapsed = time.perf_counter() - start
        for fmu in fmus:
            fmu.terminate()
            fmu.freeInstance()
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    return elapsed / steps, np.array(y)


def bench_fleet(path: Path, count: int, steps: int, dt: float, repeat: int, vr_in, vr_out) -> None:
    sides = {
        f"in-process fmpy, {count} FMU2Slave": lambda: fleet_direct(
            path, count, steps, dt, vr_in, vr_out
        ),
        f"1 worker, {count} instances": lambda: fleet_one_worker(path, count, steps, dt),
        f"{count} workers, 1 instance each": lambda: fleet_workers(path, count, steps, dt),
    }
    best = {name: float("inf") for name in sides}
    final = {}
    for _ in range(repeat):  # interleaved, so that drifts of the machine hit every side alike
        for name, run in sides.items():
            per_tick, final[name] = run()
            best[name] = min(best[name], per_tick)
    direct = next(iter(best.values()))
    one, many = list(best.values())[1:]
    print(f"\nfleet: {count} instances, {steps} ticks of {dt:g} s, best of {repeat}")
    print(f"{'':36s}{'us/tick':>10s}{'us/inst':>10s}{'ratio':>8s}")
    for name, value in best.items():
        print(f"{name:36s}{value * 1e6:10.1f}{value * 1e6 / count:10.1f}{value / direct:8.2f}")
    print(f"{count} workers / 1 worker: {many / one:.2f}")
    same = all(np.array_equal(y, next(iter(final.values()))) for y in final.values())
    print(f"final outputs bitwise equal on all sides: {same}")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("fmu", nargs="?", type=Path)
    parser.add_argument("--steps", type=int, default=5000)
    parser.add_argument("--dt", type=float, default=0.01)
    parser.add_argument("--instances", type=int, default=3, help="fleet size (default 3)")
    parser.add_argument("--ticks", type=int, default=9500, help="fleet ticks (default 9500)")
    parser.add_argument("--repeat", type=int, default=3, help="fleet runs per side (best)")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        path = args.fmu or default_fmu(Path(tmp))
        iso_array, vr_in, vr_out, u = bench_isolated(path, args.steps, args.dt, use_dict=False)
        iso_dict, *_ = bench_isolated(path, args.steps, args.dt, use_dict=True)
        direct = bench_direct(path, vr_in, vr_out, u, args.steps, args.dt)
        print(f"FMU: {path}  ({len(vr_in)} in / {len(vr_out)} out)")
        print(f"\nsingle instance: {args.steps} steps of {args.dt:g} s")
        print(f"{'':28s}{'us/step':>10s}{'ratio':>8s}")
        print(f"{'direct fmpy FMU2Slave':28s}{direct * 1e6:10.1f}{1.0:8.2f}")
        print(f"{'isolated step_array':28s}{iso_array * 1e6:10.1f}{iso_array / direct:8.2f}")
        print(f"{'isolated step (dict)':28s}{iso_dict * 1e6:10.1f}{iso_dict / direct:8.2f}")
        print(f"isolation overhead: {(iso_array - direct) * 1e6:.1f} us per step (array messages)")
        bench_fleet(path, args.instances, args.ticks, args.dt, args.repeat, vr_in, vr_out)


if __name__ == "__main__":
    main()

"""Microseconds per doStep of the combined UAV FMU through fmpy, beside the same step in C alone.

Run: /tmp/venv0/bin/python benchmarks/bench_fmu_step.py [--steps N] [--h H]
The C figure comes from benchmarks/uav_step_driver.c compiled (gcc -O3, as fmpy's CMake Release
build) against the same model sources and generated model_vars.h as the FMU.
"""

from __future__ import annotations

import argparse
import subprocess
import tempfile
import time
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

from analysis.fmu.build import FMU_DIR, MODELS_DIR, ensure_fmu

HERE = Path(__file__).resolve().parent


def python_step_us(version: str, steps: int, h: float, with_io: bool) -> float:
    path = ensure_fmu("UAV", version)
    md = read_model_description(str(path))
    with tempfile.TemporaryDirectory() as tmp:
        unzip = extract(str(path), tmp)
        cls = FMU2Slave if version == "2.0" else FMU3Slave
        fmu = cls(
            guid=md.guid,
            unzipDirectory=unzip,
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName="bench",
        )
        fmu.instantiate()
        vrs = {v.name: v.valueReference for v in md.modelVariables}
        if version == "2.0":
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
            set_, get = fmu.setReal, fmu.getReal
        else:
            fmu.enterInitializationMode(startTime=0.0)
            set_, get = fmu.setFloat64, fmu.getFloat64
        fmu.exitInitializationMode()
        inputs = [vrs["q_cmd"], vrs["r_cmd"], vrs["v_cmd"]]
        outputs = [vrs[n] for n in ("x", "y", "z", "qw", "qx", "qy", "qz", "q", "r", "v")]
        set_(inputs, [0.05, 0.1, 25.0])
        t = 0.0
        start = time.perf_counter()
        for _ in range(steps):
            if with_io:
                set_(inputs, [0.05, 0.1, 25.0])
            fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
            if with_io:
                get(outputs)
            t += h
        elapsed = time.perf_counter() - start
        fmu.terminate()
        fmu.freeInstance()
    return elapsed / steps * 1e6


def c_step_us(steps: int, h: float) -> float:
    ensure_fmu("UAV", "2.0")
    generated = FMU_DIR / ".build" / "UAV_fmi2" / "fmu" / "sources"
    with tempfile.TemporaryDirectory() as tmp:
        exe = Path(tmp) / "uav_step_driver"
        sources = [
            HERE / "uav_step_driver.c",
            MODELS_DIR / "UAV" / "model.c",
            MODELS_DIR / "common" / "autopilot_core.c",
            MODELS_DIR / "common" / "uav_core.c",
        ]
        includes = [f"-I{generated}", f"-I{MODELS_DIR / 'common'}"]
        cmd = ["gcc", "-O3", "-DNDEBUG", *includes, *map(str, sources), "-lm", "-o", str(exe)]
        subprocess.run(cmd, check=True)
        out = subprocess.run([str(exe), str(steps), str(h)], check=True, capture_output=True)
    return float(out.stdout.split()[0]) / 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20000)
    parser.add_argument("--h", type=float, default=0.01, help="communication step [s]")
    args = parser.parse_args()
    c_us = c_step_us(args.steps * 10, args.h)
    print(f"UAV step h = {args.h} s (internal dt = 0.01 s), {args.steps} steps")
    print(f"  C alone (model_do_step + model_evaluate): {c_us:9.3f} us/step")
    for version in ("2.0", "3.0"):
        for with_io in (False, True):
            us = python_step_us(version, args.steps, args.h, with_io)
            label = "doStep + set 3 inputs + get 10 outputs" if with_io else "doStep only"
            print(
                f"  fmpy FMI {version} {label:<40s}: {us:9.3f} us/step  "
                f"(ratio to C: {us / c_us:7.1f}x)"
            )


if __name__ == "__main__":
    main()

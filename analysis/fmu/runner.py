"""Whole runs of one FMU in the isolated runner (:mod:`analysis.fmu.host`): from its start time
to an end time, with inputs held, given by a function, or the convention's neutral ones; and
campaigns of such runs, each in its own worker.

A run whose inputs are known before it starts (held) goes to the worker in batches of ticks:
one request per :data:`BATCH_TICKS` communication points instead of one per point.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Iterable, Mapping
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from analysis.errors import FMUError
from analysis.fmu.host import (
    DEFAULT_MEMORY_LIMIT,
    DEFAULT_STARTUP_TIMEOUT,
    DEFAULT_TIMEOUT,
    FMUInstances,
    FMURunner,
    HostOptions,
)
from analysis.fmu.protocol import ISOLATED_INPUT, FMURunError

__all__ = [
    "BATCH_TICKS", "DEFAULT_MEMORY_LIMIT", "DEFAULT_STARTUP_TIMEOUT", "DEFAULT_TIMEOUT",
    "FMUInstances", "FMURunError", "FMURunner", "HostOptions", "ISOLATED_INPUT", "RunResult",
    "RunInterrupted", "RunSpec", "neutral_inputs", "run_isolated", "run_many",
]  # fmt: skip

BATCH_TICKS = 4096
"""Communication points per request of a run with held inputs."""


@dataclass
class RunResult:
    """Samples of one run: ``values[k]`` are the outputs at ``times[k]`` (SI, ``names`` order);
    ``exact`` holds the 64-bit integer outputs exactly (``values`` has their nearest floats);
    ``skipped`` the outputs not read (String, Binary, Clock)."""

    fmu: str
    names: tuple[str, ...]
    times: np.ndarray
    values: np.ndarray
    completed: bool
    failure: str | None = None
    exact: dict[str, np.ndarray] = field(default_factory=dict)
    skipped: tuple[str, ...] = ()

    @property
    def outputs(self) -> dict[str, np.ndarray]:
        return {n: self.values[:, i] for i, n in enumerate(self.names)}


InputsFn = Callable[[float, Mapping[str, float]], Mapping[str, float]]


class RunInterrupted(KeyboardInterrupt):
    """Ctrl-C ended a run; ``result`` holds its samples so far (``completed`` False)."""

    def __init__(self, result: RunResult) -> None:
        super().__init__(result.failure)
        self.result = result


def neutral_inputs(runner: FMURunner, initial: Mapping[str, float]) -> dict[str, float]:
    """Inputs that hold the vehicle in its initial state: zero rate commands, the initial speed."""
    if runner.interface.attitude is None:
        return dict(zip(runner.input_names, runner._inputs[0].tolist(), strict=True))
    return {"q_cmd": 0.0, "r_cmd": 0.0, "v_cmd": float(initial.get("v", 0.0))}


def run_isolated(
    path: str | os.PathLike,
    t_end: float,
    dt: float,
    inputs_fn: InputsFn | None = None,
    *,
    start_time: float = 0.0,
    parameters: Mapping[str, float] | None = None,
    **runner_options,
) -> RunResult:
    """Step an FMU from ``start_time`` to ``t_end`` in a worker; never raises for FMU failures.

    ``inputs_fn(t, outputs)`` gives the inputs for the step starting at t (default: neutral
    inputs held constant, stepped in batches). The n-th communication point is
    start_time + n*dt exactly. A failure (crash, timeout, FMI status, non-finite output) gives
    ``completed=False`` with the reason and every sample up to the last successful
    communication point. Ctrl-C raises :class:`RunInterrupted` with the samples so far.
    """
    n_steps = int(round((t_end - start_time) / dt)) if dt > 0 else -1
    if n_steps < 0 or not math.isclose(
        start_time + n_steps * dt, t_end, rel_tol=0, abs_tol=1e-9 * max(1.0, abs(t_end))
    ):
        raise FMUError(
            "run_isolated: (t_end - start_time) / dt must be a whole number >= 0, got "
            f"start_time={start_time!r}, t_end={t_end!r}, dt={dt!r}"
        )
    name = Path(path).name
    slots: list[np.ndarray] = []
    runner: FMURunner | None = None
    failure = None
    if inputs_fn is None:
        runner_options.setdefault("batch_rows", max(1, min(n_steps, BATCH_TICKS)))
    try:
        with FMURunner(path, **runner_options) as runner:
            y0 = runner.instantiate(start_time, parameters, stop_time=t_end)
            slots.append(runner.output_slots.copy())
            if inputs_fn is None and n_steps:
                runner.step(start_time, dt, neutral_inputs(runner, y0))  # the inputs to hold
                slots.append(runner.output_slots.copy())
                k = 1
                while k < n_steps:
                    ticks = min(runner.batch_rows, n_steps - k)
                    try:
                        slots.append(runner.run_batch(start_time, dt, k, ticks)[:, 0])
                    except FMURunError as exc:
                        empty = np.empty((0, 1, slots[0].shape[-1]), np.int64)
                        slots.append(getattr(exc, "batch", empty)[:, 0])
                        raise
                    k += ticks
            elif inputs_fn is not None:
                outputs = y0
                for k in range(n_steps):
                    t = start_time + k * dt
                    outputs = runner.step(t, dt, inputs_fn(t, outputs))
                    slots.append(runner.output_slots.copy())
    except FMUError as exc:
        failure = str(exc)
    except KeyboardInterrupt:
        kept = sum(len(x.reshape(-1, x.shape[-1])) for x in slots)
        at = f" at t = {start_time + (kept - 1) * dt:.9g} s" if kept else ""
        raise RunInterrupted(_result(name, runner, start_time, dt, slots,
                                     f"interrupted (Ctrl-C){at}")) from None  # fmt: skip
    return _result(name, runner, start_time, dt, slots, failure)


def _result(name: str, runner: FMURunner | None, start: float, dt: float,
            slots: list[np.ndarray], failure: str | None) -> RunResult:  # fmt: skip
    """The RunResult of the output slots recorded (rows of each piece) by ``runner``."""
    opened = runner is not None and hasattr(runner, "interface")  # past the XML checks
    names = runner.output_names if opened and runner is not None else ()
    skipped = runner.interface.skipped if opened and runner is not None else ()
    if not slots or runner is None:
        return RunResult(name, names, np.empty(0), np.empty((0, len(names))), False, failure,
                         skipped=skipped)  # fmt: skip
    rows = np.concatenate([s.reshape(-1, s.shape[-1]) for s in slots])
    values = runner._signals(rows, start) if len(rows) else np.empty((0, len(names)))
    times = start + dt * np.arange(len(rows))
    return RunResult(name, names, times, values, failure is None, failure,
                     runner.exact_outputs(rows), skipped)  # fmt: skip


@dataclass
class RunSpec:
    """Arguments of one ``run_isolated`` call in a campaign."""

    path: str | os.PathLike
    t_end: float
    dt: float
    inputs_fn: InputsFn | None = None
    start_time: float = 0.0
    parameters: Mapping[str, float] | None = None
    options: dict = field(default_factory=dict)


def run_many(specs: Iterable[RunSpec], *, max_workers: int = 2) -> list[RunResult]:
    """Run each spec in its own worker process, at most ``max_workers`` at a time, in order.

    Threads only wait on pipes; a worker that dies ends its own run (recorded as failed) and
    the others go on, unlike a process pool, which breaks as a whole when one worker dies.
    """
    specs = list(specs)
    if max_workers < 1:
        raise FMUError(f"run_many: max_workers = {max_workers}, expected >= 1")

    def one(spec: RunSpec) -> RunResult:
        try:
            return run_isolated(
                spec.path,
                spec.t_end,
                spec.dt,
                spec.inputs_fn,
                start_time=spec.start_time,
                parameters=spec.parameters,
                **spec.options,
            )
        except Exception as exc:  # a bad spec or input function fails that run only
            return RunResult(
                Path(spec.path).name, (), np.empty(0), np.empty((0, 0)), False, str(exc)
            )

    with ThreadPoolExecutor(max_workers=max_workers) as pool:
        return list(pool.map(one, specs))

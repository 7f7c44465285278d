"""Run an FMU in its own worker process, so that its native code cannot take the caller down.

One worker process per FMU instance (``python -m analysis.fmu.runner``) talks to the caller over
two private pipes; one step is one message each way: ``t, dt`` and the input vector go in, the
output vector comes back as raw float64. A segmentation fault, an abort, a call that does not
return within the per-call timeout (the worker is then killed) or runaway memory (the worker's
address space is capped with RLIMIT_AS) ends the run with an ``FMURunError`` naming FMU, FMI
function, simulated time and the signal or timeout; everything recorded before stays with the
caller. The FMU's own writes to stdout/stderr go to a log whose tail is quoted in the error.

FMI status semantics (FMI 2.0.4 §2.1.3, §4.2.3; FMI 3.0 §2.2.3, §4.2.1): after Fatal no further
call is made; after Error only fmi2FreeInstance; Discard on a step queries fmi2Terminated and
fmi2LastSuccessfulTime (FMI 3.0: the doStep outputs), the run stops there — the step is never
retried — and the run is reported as not completed. Non-finite outputs end the run with an error
naming the variable and its value.
"""

from __future__ import annotations

import json
import math
import mmap
import os
import select
import signal
import struct
import subprocess
import sys
import tempfile
import time as _time
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from contextlib import ExitStack
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from analysis.errors import FMUError
from analysis.fmu.archive import (
    DEFAULT_LIMITS,
    ArchiveLimits,
    extracted,
    inspect_archive,
    read_description_bytes,
)
from analysis.fmu.description import (
    Interface,
    MappingTable,
    check_kind,
    convention_interface,
    raw_interface,
    read_description,
)

GiB = 1 << 30
DEFAULT_TIMEOUT = 10.0  # seconds per FMI call (instantiate counts as one call)
DEFAULT_STARTUP_TIMEOUT = 60.0  # seconds for the worker to start and load the library
DEFAULT_MEMORY_LIMIT = 2 * GiB  # bytes of address space the FMU may add to the worker's own

# Function codes written by the worker into the shared status page before each FMI call.
FUNCTIONS = (
    "(starting worker)",
    "loading the shared library",
    "Instantiate",
    "SetupExperiment",
    "EnterInitializationMode",
    "SetReal",
    "ExitInitializationMode",
    "GetReal",
    "DoStep",
    "GetBooleanStatus(fmi2Terminated)",
    "GetRealStatus(fmi2LastSuccessfulTime)",
    "Terminate",
    "FreeInstance",
)
_STATUS = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")
_HEADER = struct.Struct("<I")
_STEP = struct.Struct("<cdd")
_MAX_REPLY = 1 << 20


class FMURunError(FMUError):
    """An FMU run ended abnormally; names FMU, function, simulated time and the cause."""

    def __init__(
        self,
        fmu: str,
        function: str,
        time: float | None,
        reason: str,
        *,
        status: int | None = None,
        terminated: bool | None = None,
        last_successful_time: float | None = None,
    ) -> None:
        at = "" if time is None else f" at t = {time:.9g} s"
        super().__init__(f"FMU {fmu}: {function}{at}: {reason}")
        self.fmu = fmu
        self.function = function
        self.time = time
        self.reason = reason
        self.status = status
        self.terminated = terminated
        self.last_successful_time = last_successful_time


def _signal_name(number: int) -> str:
    try:
        name = signal.Signals(number).name
    except ValueError:
        return f"signal {number}"
    text = {
        "SIGSEGV": "segmentation fault",
        "SIGABRT": "abort",
        "SIGBUS": "bus error",
        "SIGFPE": "floating-point exception",
        "SIGILL": "illegal instruction",
        "SIGKILL": "killed",
    }.get(name)
    return f"{name} ({text})" if text else name


class FMURunner:
    """One FMU instance in a worker process; a context manager.

    ``interface="convention"`` exchanges the DESIGN.md convention signals in SI units (through
    ``mapping`` for a vendor FMU); ``"raw"`` exchanges all real inputs and outputs of the FMU
    under their own names, unconverted. ``timeout`` bounds each call in seconds, ``memory_limit``
    the bytes of address space the FMU may allocate (None: unlimited).
    """

    def __init__(
        self,
        path: str | os.PathLike,
        *,
        timeout: float = DEFAULT_TIMEOUT,
        memory_limit: int | None = DEFAULT_MEMORY_LIMIT,
        startup_timeout: float = DEFAULT_STARTUP_TIMEOUT,
        interface: str = "convention",
        mapping: MappingTable | None = None,
        limits: ArchiveLimits = DEFAULT_LIMITS,
    ) -> None:
        if not (isinstance(timeout, int | float) and timeout > 0 and math.isfinite(timeout)):
            raise FMUError(f"timeout = {timeout!r}, expected a positive number of seconds")
        if memory_limit is not None and not memory_limit > 0:
            raise FMUError(f"memory_limit = {memory_limit!r}, expected a positive byte count")
        if interface not in ("convention", "raw"):
            raise FMUError(f"interface = {interface!r}, expected 'convention' or 'raw'")
        self.path = Path(path)
        self.name = self.path.name
        self.timeout = float(timeout)
        self.memory_limit = memory_limit
        self._stack = ExitStack()
        self._proc: subprocess.Popen | None = None
        self._failed: FMURunError | None = None
        self._instantiated = False
        self._time: float | None = None
        self.exit_code: int | None = None
        try:
            self._open(interface, mapping, limits, startup_timeout)
        except BaseException:
            self.close()
            raise

    # -- set-up -------------------------------------------------------------------------------
    def _open(self, interface, mapping, limits, startup_timeout) -> None:
        problems = inspect_archive(self.path, limits)
        if problems:
            raise FMUError("unsafe or unreadable FMU archive:\n  " + "\n  ".join(problems))
        data = read_description_bytes(self.path, limits)
        md, problems = read_description(data, f"{self.name}: modelDescription.xml")
        if md is None:
            raise FMUError("; ".join(problems))
        kind = check_kind(md, f"{self.name}: modelDescription.xml")
        if kind.problems:
            raise FMUError("; ".join(kind.problems))
        self.model_description = md
        if interface == "raw" and mapping is None:
            self.interface: Interface = raw_interface(md)
        else:
            iface, problems = convention_interface(md, mapping)
            if iface is None:
                raise FMUError(f"FMU {self.name}: " + "; ".join(problems))
            self.interface = iface
        self.input_names = self.interface.input_names
        self.output_names = self.interface.output_names
        self._in_index = {n: i for i, n in enumerate(self.input_names)}
        ins, outs = self.interface.inputs, self.interface.outputs
        self._in_factor = np.array([s.factor for s in ins])
        self._in_offset = np.array([s.offset for s in ins])
        self._out_factor = np.array([s.factor for s in outs])
        self._out_offset = np.array([s.offset for s in outs])
        self._convert = not (
            np.all(self._in_factor == 1) and np.all(self._in_offset == 0)
            and np.all(self._out_factor == 1) and np.all(self._out_offset == 0)
        )  # fmt: skip
        starts = [s.factor * s.start + s.offset if s.start is not None else 0.0 for s in ins]
        self._inputs = np.array(starts, dtype=float)
        self._fmi3 = str(md.fmiVersion).startswith("3")
        self._prefix = "fmi3" if self._fmi3 else "fmi2"

        folder = self._stack.enter_context(extracted(self.path, limits))
        self.folder = folder
        fd, status_path = tempfile.mkstemp(prefix="fleetcert-status-")
        self._stack.callback(os.unlink, status_path)
        os.write(fd, b"\0" * 64)
        self._status_map = mmap.mmap(fd, 64)
        os.close(fd)
        self._stack.callback(self._status_map.close)
        self._log = tempfile.TemporaryFile(prefix="fleetcert-fmu-log-")
        self._stack.callback(self._log.close)

        cmd_r, cmd_w = os.pipe()
        rep_r, rep_w = os.pipe()
        env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
        argv = [
            sys.executable,
            "-m",
            "analysis.fmu.runner",
            str(cmd_r),
            str(rep_w),
            status_path,
            str(self.memory_limit or 0),
        ]
        try:
            self._proc = subprocess.Popen(
                argv,
                pass_fds=(cmd_r, rep_w),
                stdin=subprocess.DEVNULL,
                stdout=self._log,
                stderr=self._log,
                cwd=folder,
                env=env,
                start_new_session=True,
            )
        finally:
            os.close(cmd_r)
            os.close(rep_w)
        self._cmd = cmd_w
        self._rep = rep_r
        self._stack.callback(os.close, cmd_w)
        self._stack.callback(os.close, rep_r)
        cs = md.coSimulation
        request = {
            "folder": str(folder),
            "fmi_version": str(md.fmiVersion),
            "guid": md.guid,
            "model_identifier": cs.modelIdentifier,
            "instance_name": self.path.stem,
        }
        self._request(b"O" + json.dumps(request).encode(), None, startup_timeout)

    # -- protocol -----------------------------------------------------------------------------
    def _request(self, message: bytes, t: float | None, timeout: float) -> bytes:
        if self._failed is not None:
            raise FMUError(f"FMU {self.name}: the run has already failed ({self._failed})")
        if self._proc is None:
            raise FMUError(f"FMU {self.name}: the runner is closed")
        try:
            os.write(self._cmd, _HEADER.pack(len(message)) + message)
            reply = self._receive(timeout)
        except _Timeout:
            self._fail(
                t, f"no reply within {timeout:g} s (timeout); the worker was killed", kill=True
            )
        except (_Dead, BrokenPipeError):
            self._fail(t, None)
        except _Malformed:
            self._fail(t, "malformed reply from the worker; the worker was killed", kill=True)
        if reply[:1] == b"K":
            return reply[1:]
        try:
            info = json.loads(reply[1:])
            if not isinstance(info, dict) or not {"function", "reason"} <= info.keys():
                raise ValueError("missing keys")
        except ValueError:
            self._fail(t, "malformed reply from the worker; the worker was killed", kill=True)
        self._failed = FMURunError(
            self.name,
            f"{self._prefix}{info['function']}",
            t,
            info["reason"],
            status=info.get("status"),
            terminated=info.get("terminated"),
            last_successful_time=info.get("last_successful_time"),
        )
        raise self._failed

    def _receive(self, timeout: float) -> bytes:
        """One length-prefixed reply; usually a single read."""
        deadline = _time.monotonic() + timeout
        data = b""
        need = _HEADER.size
        while True:
            remaining = deadline - _time.monotonic()
            if remaining <= 0 or not select.select([self._rep], [], [], remaining)[0]:
                raise _Timeout
            chunk = os.read(self._rep, 1 << 16)
            if not chunk:
                raise _Dead
            data += chunk
            if len(data) >= _HEADER.size:
                need = _HEADER.size + _HEADER.unpack_from(data)[0]
                if need > _MAX_REPLY:
                    raise _Malformed
            if len(data) >= need:
                return data[_HEADER.size : need]

    def _function(self) -> str:
        name = FUNCTIONS[min(self._status_map[0], len(FUNCTIONS) - 1)]
        return name if name[0] == "(" or " " in name else f"{self._prefix}{name}"

    def _fail(self, t: float | None, reason: str | None, kill: bool = False) -> None:
        function = self._function()
        proc = self._proc
        assert proc is not None
        if kill:
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        _, status, usage = os.wait4(proc.pid, 0)
        proc.returncode = self.exit_code = os.waitstatus_to_exitcode(status)
        if reason is None:
            if os.WIFSIGNALED(status):
                reason = f"the worker died from {_signal_name(os.WTERMSIG(status))}"
            else:
                reason = f"the worker exited with status {os.WEXITSTATUS(status)}"
            peak = usage.ru_maxrss * 1024
            if self.memory_limit and peak >= 0.75 * self.memory_limit:
                reason += (
                    f"; peak memory {peak / 2**20:.0f} MiB reached the memory limit of "
                    f"{self.memory_limit / 2**20:.0f} MiB"
                )
        tail = self.log_tail()
        if tail:
            reason += f"; FMU output: {tail}"
        self._proc = None
        self._failed = FMURunError(self.name, function, t, reason)
        raise self._failed

    def log_tail(self, lines: int = 3) -> str:
        """The last lines the FMU wrote to stdout/stderr."""
        try:
            self._log.seek(0)
            text = self._log.read()[-4096:].decode("utf-8", errors="replace")
        except (OSError, ValueError):
            return ""
        return " | ".join(text.strip().splitlines()[-lines:])

    # -- public API ---------------------------------------------------------------------------
    def instantiate(
        self,
        start_time: float = 0.0,
        parameters: Mapping[str, float] | None = None,
        stop_time: float | None = None,
    ) -> dict[str, float]:
        """Instantiate and initialize at ``start_time``; return the initial outputs (SI)."""
        if self._instantiated:
            raise FMUError(f"FMU {self.name}: instantiate() called twice")
        by_name = {v.name: v for v in self.model_description.modelVariables}
        params = []
        for name, value in (parameters or {}).items():
            v = by_name.get(name)
            if v is None or v.type not in ("Real", "Float64"):
                raise FMUError(f"FMU {self.name}: parameter {name!r} is not a real variable")
            if v.causality != "parameter" or v.variability not in ("fixed", "tunable"):
                raise FMUError(f"FMU {self.name}: {name!r} is {v.causality!r}, not a parameter")
            params.append((int(v.valueReference), float(value)))
        request = {
            "start_time": float(start_time),
            "stop_time": None if stop_time is None else float(stop_time),
            "parameters": params,
            "inputs": [s.value_reference for s in self.interface.inputs],
            "input_values": self._to_fmu(self._inputs).tolist(),
            "outputs": [s.value_reference for s in self.interface.outputs],
        }
        reply = self._request(b"I" + json.dumps(request).encode(), start_time, self.timeout)
        self._instantiated = True
        self._time = float(start_time)
        out = self._outputs(reply, start_time)
        return dict(zip(self.output_names, out.tolist(), strict=True))

    def _to_fmu(self, u: np.ndarray) -> np.ndarray:
        return (u - self._in_offset) / self._in_factor if self._convert else u

    def _outputs(self, reply: bytes, t: float) -> np.ndarray:
        y = np.frombuffer(reply, dtype="<f8")
        if self._convert:
            y = self._out_factor * y + self._out_offset
        if not np.isfinite(y).all():
            i = int(np.flatnonzero(~np.isfinite(y))[0])
            self._failed = FMURunError(
                self.name,
                f"{self._prefix}Get{'Float64' if self._fmi3 else 'Real'}",
                t,
                f"output {self.output_names[i]!r} = {float(y[i])!r} is not finite",
            )
            raise self._failed
        return y

    def step_array(self, t: float, dt: float, inputs: np.ndarray | None = None) -> np.ndarray:
        """Set ``inputs`` (SI, in ``input_names`` order), step from t to t+dt, return outputs."""
        if not self._instantiated:
            raise FMUError(f"FMU {self.name}: step() before instantiate()")
        if not (dt > 0 and math.isfinite(dt) and math.isfinite(t)):
            raise FMUError(f"FMU {self.name}: step(t={t!r}, dt={dt!r}); expected finite t, dt > 0")
        if inputs is not None:
            u = np.asarray(inputs, dtype=float)
            if u.shape != self._inputs.shape:
                raise FMUError(
                    f"FMU {self.name}: {u.shape[0] if u.ndim else 0} inputs, expected "
                    f"{len(self.input_names)} ({', '.join(self.input_names)})"
                )
            if not np.isfinite(u).all():
                i = int(np.flatnonzero(~np.isfinite(u))[0])
                raise FMUError(
                    f"FMU {self.name}: input {self.input_names[i]!r} = {float(u[i])!r}, "
                    "expected a finite number"
                )
            self._inputs = u
        message = _STEP.pack(b"S", t, dt) + self._to_fmu(self._inputs).astype("<f8").tobytes()
        reply = self._request(message, t, self.timeout)
        self._time = t + dt
        return self._outputs(reply, t + dt)

    def step(
        self, t: float, dt: float, inputs: Mapping[str, float] | None = None
    ) -> dict[str, float]:
        """Set the named inputs (others keep their values), step t -> t+dt, return outputs."""
        u = self._inputs.copy()
        for name, value in (inputs or {}).items():
            i = self._in_index.get(name)
            if i is None:
                raise FMUError(
                    f"FMU {self.name}: no input {name!r}; inputs are {', '.join(self.input_names)}"
                )
            u[i] = value
        y = self.step_array(t, dt, u)
        return dict(zip(self.output_names, y.tolist(), strict=True))

    def close(self) -> None:
        """End the instance as the FMI status allows, stop the worker, remove the folder."""
        proc = self._proc
        if proc is not None:
            try:
                if proc.poll() is None:
                    try:
                        os.write(self._cmd, _HEADER.pack(1) + b"C")
                        self._receive(self.timeout)
                    except (OSError, _Timeout, _Dead):
                        pass
                    try:
                        proc.wait(timeout=self.timeout)
                    except subprocess.TimeoutExpired:
                        os.killpg(proc.pid, signal.SIGKILL)
                        proc.wait()
                self.exit_code = proc.returncode
            finally:
                self._proc = None
        self._stack.close()

    def __enter__(self) -> FMURunner:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:
        proc = getattr(self, "_proc", None)
        if proc is not None and proc.poll() is None:
            proc.kill()


class _Timeout(Exception):
    pass


class _Dead(Exception):
    pass


class _Malformed(Exception):
    pass


# -- whole runs ---------------------------------------------------------------------------------
@dataclass
class RunResult:
    """Samples of one run: ``values[k]`` are the outputs at ``times[k]`` (SI, ``names`` order)."""

    fmu: str
    names: tuple[str, ...]
    times: np.ndarray
    values: np.ndarray
    completed: bool
    failure: str | None = None

    @property
    def outputs(self) -> dict[str, np.ndarray]:
        return {n: self.values[:, i] for i, n in enumerate(self.names)}


InputsFn = Callable[[float, Mapping[str, float]], Mapping[str, float]]


def neutral_inputs(runner: FMURunner, initial: Mapping[str, float]) -> dict[str, float]:
    """Inputs that hold the vehicle in its initial state: zero rate commands, the initial speed."""
    if runner.interface.attitude is None:
        return dict(zip(runner.input_names, runner._inputs.tolist(), strict=True))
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
    inputs held constant). The n-th communication point is start_time + n*dt exactly. A failure
    (crash, timeout, FMI status, non-finite output) gives ``completed=False`` with the reason and
    every sample up to the last successful communication point.
    """
    n_steps = int(round((t_end - start_time) / dt)) if dt > 0 else -1
    if n_steps < 0 or not math.isclose(
        start_time + n_steps * dt, t_end, rel_tol=0, abs_tol=1e-9 * max(1.0, abs(t_end))
    ):
        raise FMUError(
            "run_isolated: (t_end - start_time) / dt must be a whole number >= 0, got "
            f"start_time={start_time!r}, t_end={t_end!r}, dt={dt!r}"
        )
    times: list[float] = []
    values: list[np.ndarray] = []
    names: tuple[str, ...] = ()
    name = Path(path).name
    try:
        with FMURunner(path, **runner_options) as runner:
            names = runner.output_names
            y0 = runner.instantiate(start_time, parameters, stop_time=t_end)
            times.append(start_time)
            values.append(np.array(list(y0.values())))
            held = neutral_inputs(runner, y0)
            outputs = y0
            for k in range(n_steps):
                t = start_time + k * dt
                u = inputs_fn(t, outputs) if inputs_fn is not None else held
                outputs = runner.step(t, dt, u)
                times.append(start_time + (k + 1) * dt)
                values.append(np.fromiter(outputs.values(), float, len(names)))
    except FMUError as exc:
        return RunResult(name, names, np.array(times), _stack(values, names), False, str(exc))
    return RunResult(name, names, np.array(times), _stack(values, names), True, None)


def _stack(values: list[np.ndarray], names: tuple[str, ...]) -> np.ndarray:
    return np.array(values) if values else np.empty((0, len(names)))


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


# -- the worker ---------------------------------------------------------------------------------
class _Failure(Exception):
    def __init__(self, function: str, status: int, reason: str, **extra) -> None:
        super().__init__(reason)
        self.payload = {"function": function, "status": status, "reason": reason, **extra}


class _Worker:
    """Runs inside the worker process; one FMU instance, driven by messages on a pipe."""

    def __init__(self, status_path: str) -> None:
        fd = os.open(status_path, os.O_RDWR)
        self.status = mmap.mmap(fd, 64)
        os.close(fd)
        self.state = "new"  # new, loaded, ok, discard, error, fatal
        self.fmu = None

    def mark(self, function: str) -> None:
        self.status[0] = FUNCTIONS.index(function)

    def call(self, function: str, fn, *args):
        from fmpy.fmi1 import FMICallException

        self.mark(function)
        try:
            return fn(*args)
        except FMICallException as exc:
            status = int(exc.status)
            label = _STATUS[status] if 0 <= status < len(_STATUS) else str(status)
            self.state = {2: "discard", 4: "fatal"}.get(status, "error")
            raise _Failure(function, status, f"returned {self.prefix}{label}") from None
        except Exception as exc:
            self.state = "error" if self.state != "loaded" else "loaded"
            raise _Failure(function, 3, str(exc)) from None

    def open(self, request: dict) -> None:
        import ctypes

        from fmpy.fmi2 import FMU2Slave
        from fmpy.fmi3 import FMU3Slave

        self.fmi3 = request["fmi_version"].startswith("3")
        self.prefix = "fmi3" if self.fmi3 else "fmi2"
        cls = FMU3Slave if self.fmi3 else FMU2Slave
        self.mark("loading the shared library")
        try:
            self.fmu = cls(
                guid=request["guid"],
                unzipDirectory=request["folder"],
                modelIdentifier=request["model_identifier"],
                instanceName=request["instance_name"],
            )
        except Exception as exc:
            raise _Failure("loading the shared library", 3, str(exc)) from None
        self.ctypes = ctypes
        self.state = "loaded"

    def instantiate(self, request: dict) -> bytes:
        ct = self.ctypes
        fmu = self.fmu
        t0 = request["start_time"]
        self.vr_in = (ct.c_uint32 * len(request["inputs"]))(*request["inputs"])
        self.vr_out = (ct.c_uint32 * len(request["outputs"]))(*request["outputs"])
        self.u = (ct.c_double * len(self.vr_in))(*request["input_values"])
        self.y = (ct.c_double * len(self.vr_out))()
        self.u_view = memoryview(self.u).cast("B")
        pvr = [p[0] for p in request["parameters"]]
        pval = [p[1] for p in request["parameters"]]
        self.call("Instantiate", fmu.instantiate)
        self.state = "ok"
        if self.fmi3:
            self.call(
                "EnterInitializationMode",
                fmu.enterInitializationMode,
                None,
                t0,
                request["stop_time"],
            )
        else:
            self.call("SetupExperiment", fmu.setupExperiment, None, t0, request["stop_time"])
            self.call("EnterInitializationMode", fmu.enterInitializationMode)
        if pvr:
            self.set_values(pvr, pval)
        self.set_inputs()
        self.call("ExitInitializationMode", fmu.exitInitializationMode)
        return self.get_outputs()

    def set_values(self, vrs, values) -> None:
        ct = self.ctypes
        vr = (ct.c_uint32 * len(vrs))(*vrs)
        val = (ct.c_double * len(vrs))(*values)
        if self.fmi3:
            self.call(
                "SetReal", self.fmu.fmi3SetFloat64, self.fmu.component, vr, len(vr), val, len(val)
            )
        else:
            self.call("SetReal", self.fmu.fmi2SetReal, self.fmu.component, vr, len(vr), val)

    def set_inputs(self) -> None:
        n = len(self.vr_in)
        if n == 0:
            return
        if self.fmi3:
            self.call(
                "SetReal", self.fmu.fmi3SetFloat64, self.fmu.component, self.vr_in, n, self.u, n
            )
        else:
            self.call("SetReal", self.fmu.fmi2SetReal, self.fmu.component, self.vr_in, n, self.u)

    def get_outputs(self) -> bytes:
        n = len(self.vr_out)
        if n:
            if self.fmi3:
                self.call(
                    "GetReal",
                    self.fmu.fmi3GetFloat64,
                    self.fmu.component,
                    self.vr_out,
                    n,
                    self.y,
                    n,
                )
            else:
                self.call(
                    "GetReal", self.fmu.fmi2GetReal, self.fmu.component, self.vr_out, n, self.y
                )
        return b"K" + bytes(self.y)

    def step(self, message: bytes) -> bytes:
        if self.state != "ok":
            raise _Failure("DoStep", 3, f"refused: the instance is in state {self.state!r}")
        _, t, dt = _STEP.unpack_from(message)
        self.u_view[:] = message[_STEP.size :]
        self.set_inputs()
        fmu = self.fmu
        if self.fmi3:
            ct = self.ctypes
            event, terminate, early, last = ct.c_bool(), ct.c_bool(), ct.c_bool(), ct.c_double()
            args = (fmu.component, t, dt, True, ct.byref(event), ct.byref(terminate))
            args += (ct.byref(early), ct.byref(last))
            try:
                self.call("DoStep", fmu.fmi3DoStep, *args)
            except _Failure as exc:
                if exc.payload["status"] == 2:
                    exc.payload.update(
                        terminated=bool(terminate.value), last_successful_time=last.value
                    )
                    exc.payload["reason"] += self._discard_text(bool(terminate.value), last.value)
                raise
            if terminate.value:
                self.state = "discard"
                reason = (
                    f"the FMU asked to terminate (terminateSimulation) at t = {last.value:.9g} s"
                )
                raise _Failure(
                    "DoStep", 0, reason, terminated=True, last_successful_time=last.value
                )
            if early.value:
                self.state = "discard"
                raise _Failure("DoStep", 0, f"returned early at t = {last.value:.9g} s",
                               last_successful_time=last.value)  # fmt: skip
        else:
            try:
                self.call("DoStep", fmu.fmi2DoStep, fmu.component, t, dt, 1)
            except _Failure as exc:
                if exc.payload["status"] == 2:
                    terminated = last = None
                    try:
                        terminated = self.call(
                            "GetBooleanStatus(fmi2Terminated)", fmu.getBooleanStatus, 3
                        )
                        last = self.call(
                            "GetRealStatus(fmi2LastSuccessfulTime)", fmu.getRealStatus, 2
                        )
                    except _Failure:
                        pass
                    self.state = "discard"
                    exc.payload.update(terminated=terminated, last_successful_time=last)
                    exc.payload["reason"] += self._discard_text(terminated, last)
                    exc.payload["function"] = "DoStep"
                raise
        return self.get_outputs()

    @staticmethod
    def _discard_text(terminated, last) -> str:
        parts = []
        if terminated is not None:
            parts.append(f"terminated = {bool(terminated)}")
        if last is not None:
            parts.append(f"last successful time = {last:.9g} s")
        text = ", ".join(parts) if parts else "status could not be queried"
        return f" ({text}); the step is not retried and the run is incomplete"

    def close(self) -> None:
        fmu = self.fmu
        if fmu is None or self.state in ("fatal", "new", "loaded"):
            return  # after Fatal no further call (FMI 2.0.4 §2.1.3)
        if self.state in ("ok", "discard"):
            try:
                self.call("Terminate", fmu.terminate)
            except _Failure:
                pass
        if self.state != "fatal":
            self.mark("FreeInstance")
            fmu.fmi2FreeInstance(fmu.component) if not self.fmi3 else fmu.fmi3FreeInstance(
                fmu.component
            )
        self.fmu = None


def _serve(cmd_fd: int, reply_fd: int, status_path: str, memory_limit: int) -> None:
    import resource

    resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
    import fmpy.fmi2  # noqa: F401  (imported before the address-space cap)
    import fmpy.fmi3  # noqa: F401

    if memory_limit > 0:
        try:
            with open("/proc/self/statm") as f:
                baseline = int(f.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
        except OSError:
            baseline = 0
        _, hard = resource.getrlimit(resource.RLIMIT_AS)
        limit = baseline + memory_limit
        if hard != resource.RLIM_INFINITY:
            limit = min(limit, hard)
        resource.setrlimit(resource.RLIMIT_AS, (limit, hard))
    worker = _Worker(status_path)
    pending = b""

    def read_message() -> bytes:
        nonlocal pending
        while True:
            if len(pending) >= _HEADER.size:
                end = _HEADER.size + _HEADER.unpack_from(pending)[0]
                if len(pending) >= end:
                    message, pending = pending[_HEADER.size : end], pending[end:]
                    return message
            chunk = os.read(cmd_fd, 1 << 16)
            if not chunk:
                raise EOFError
            pending += chunk

    def send(payload: bytes) -> None:
        data = _HEADER.pack(len(payload)) + payload
        while data:
            data = data[os.write(reply_fd, data) :]

    while True:
        try:
            message = read_message()
        except EOFError:
            worker.close()
            return
        op = message[:1]
        try:
            if op == b"S":
                send(worker.step(message))
            elif op == b"I":
                send(worker.instantiate(json.loads(message[1:])))
            elif op == b"O":
                worker.open(json.loads(message[1:]))
                send(b"K")
            elif op == b"C":
                worker.close()
                send(b"K")
                return
            else:
                raise _Failure("(protocol)", 3, f"unknown request {op!r}")
        except _Failure as exc:
            send(b"E" + json.dumps(exc.payload).encode())


def _main(argv: Sequence[str]) -> int:
    if len(argv) != 4:
        print("usage: python -m analysis.fmu.runner CMD_FD REPLY_FD STATUS_FILE MEMORY_LIMIT",
              file=sys.stderr)  # fmt: skip
        return 2
    _serve(int(argv[0]), int(argv[1]), argv[2], int(argv[3]))
    return 0


if __name__ == "__main__":
    # The FMU may write to fd 1/2; the protocol uses only the two private pipes.
    sys.exit(_main(sys.argv[1:]))

"""Run FMUs in worker processes, so that their native code cannot take the caller down.

One worker process (``python -m analysis.fmu.runner``) per FMU file loads the shared library once
and hosts one instance (``FMURunner``) or several (``FMUInstances``, for a fleet of the same
vehicle); it talks to the caller over two private pipes and one shared page. One tick is one
message each way for all the worker's instances: ``S`` goes in once ``t, dt`` and the input
matrix are in the page, ``K`` comes back once the output matrix is (raw float64). The page is a
sealed memfd, so that the worker cannot shrink it under the caller. The engines' compiled tick
loop speaks this protocol itself (``FMUInstances.compiled``). A segmentation fault, an abort,
an instance whose calls do not return within the per-call timeout (the worker is then killed)
or runaway memory (the worker's address space is capped with RLIMIT_AS) ends the run with an
``FMURunError`` naming FMU, instance, FMI function, simulated time and the signal or timeout;
everything recorded before stays with the caller. The FMU's own writes to stdout/stderr go to a
log whose tail is quoted in the error.

FMI status semantics (FMI 2.0.4 §2.1.3, §4.2.3; FMI 3.0 §2.2.3, §4.2.1): after Fatal no further
call is made to any instance; after Error only fmi2FreeInstance; Discard on a step queries
fmi2Terminated and fmi2LastSuccessfulTime (FMI 3.0: the doStep outputs), the run stops there —
the step is never retried — and the run is reported as not completed. Non-finite outputs end the
run with an error naming the variable, its value and the instance. A failure of one instance ends
the run of all instances of its worker.
"""

from __future__ import annotations

import fcntl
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
from functools import partial
from pathlib import Path
from typing import Any, NoReturn, Self, TypedDict, Unpack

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
from analysis.fmu.model_exchange import ModelExchangeStepper, TerminateRequest
from analysis.fmu.tick import CONTEXT, FLAGGED, compile_tick

GiB = 1 << 30
DEFAULT_TIMEOUT = 10.0  # seconds per instance and request (a step: set, doStep, get; or init)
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
    "EnterContinuousTimeMode",
    "NewDiscreteStates",
    "UpdateDiscreteStates",
    "EnterEventMode",
    "SetTime",
    "CompletedIntegratorStep",
    "(integrating with CVode)",
    "(compiling the tick)",
)
_CODE = {name: i for i, name in enumerate(FUNCTIONS)}
_STATUS = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")
_HEADER = struct.Struct("<I")
_MAX_REPLY = 1 << 20
# Shared page: byte 0 the function code; at _SLOT_OFFSET the instance being worked on (-1: none)
# and the monotonic time its current work began (the per-call timeout runs from there); from
# _DATA_OFFSET float64 t, dt, the inputs (count, n_in) and the outputs (count, n_out) of a tick.
_SLOT = struct.Struct("<id")
_SLOT_OFFSET = 4
_DATA_OFFSET = 64
STEP_REQUEST = _HEADER.pack(1) + b"S"
"""A tick's whole request, once t, dt and the inputs are in the shared page."""
STEP_REPLY = _HEADER.pack(1) + b"K"
"""A tick's whole reply, once the outputs are in the shared page."""
# What the compiled tick of FMUInstances.compiled hands back to FMUInstances.finish_compiled:
ISOLATED_INPUT = 1  # a non-finite input: nothing was sent
ISOLATED_SEND = 2  # the request was not written whole
ISOLATED_REPLY = 3  # no whole STEP_REPLY within the timeout (or poll was interrupted)
ISOLATED_OUTPUT = 4  # a non-finite output


def _rebuild(cls: type, args: tuple, kwargs: dict) -> Exception:
    return cls(*args, **kwargs)


class FMURunError(FMUError):
    """An FMU run ended abnormally; names FMU, instance, function, simulated time and the cause.

    ``instance`` is the index of the failed instance in an ``FMUInstances`` worker (None for
    ``FMURunner`` and for failures of the worker as a whole). Survives pickling.
    """

    def __init__(
        self,
        fmu: str,
        function: str,
        time: float | None,
        reason: str,
        *,
        instance: int | None = None,
        status: int | None = None,
        terminated: bool | None = None,
        last_successful_time: float | None = None,
    ) -> None:
        at = "" if time is None else f" at t = {time:.9g} s"
        which = "" if instance is None else f" instance {instance}"
        super().__init__(f"FMU {fmu}{which}: {function}{at}: {reason}")
        self.fmu = fmu
        self.function = function
        self.time = time
        self.reason = reason
        self.instance = instance
        self.status = status
        self.terminated = terminated
        self.last_successful_time = last_successful_time

    def __reduce__(self) -> tuple[Any, ...]:
        kwargs = {
            "instance": self.instance,
            "status": self.status,
            "terminated": self.terminated,
            "last_successful_time": self.last_successful_time,
        }
        args = (self.fmu, self.function, self.time, self.reason)
        return _rebuild, (type(self), args, kwargs), self.__dict__.copy()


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


def _wait_exit(proc: subprocess.Popen, timeout: float) -> None:
    """Wait up to ``timeout`` s for ``proc`` to exit: on its pidfd where the system has one
    (woken at the exit itself, where ``Popen.wait`` polls in sleeps of up to 50 ms)."""
    try:
        fd = os.pidfd_open(proc.pid)
    except (AttributeError, OSError):
        proc.wait(timeout=timeout)
        return
    try:
        if not select.select([fd], [], [], timeout)[0]:
            raise subprocess.TimeoutExpired(proc.args, timeout)
    finally:
        os.close(fd)
    proc.wait()


def _address(x: Any) -> int:
    """The address of a ctypes function or buffer (0 for NULL)."""
    import ctypes

    return ctypes.cast(x, ctypes.c_void_p).value or 0


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view) :]


class HostOptions(TypedDict, total=False):
    """The keyword options of ``FMURunner`` and ``FMUInstances``."""

    timeout: float
    memory_limit: int | None
    startup_timeout: float
    interface: str
    mapping: MappingTable | None
    limits: ArchiveLimits


class _WorkerHost:
    """The caller's side of one worker process hosting ``count`` instances of one FMU.

    Validates archive and XML, extracts the archive, starts the worker and speaks the protocol;
    ``FMURunner`` and ``FMUInstances`` add the public, shape-checked API on top.
    """

    _names_instances = True  # errors name the instance index (False: a single instance)

    def __init__(
        self,
        path: str | os.PathLike,
        count: int,
        *,
        timeout: float = DEFAULT_TIMEOUT,
        memory_limit: int | None = DEFAULT_MEMORY_LIMIT,
        startup_timeout: float = DEFAULT_STARTUP_TIMEOUT,
        interface: str = "convention",
        mapping: MappingTable | None = None,
        limits: ArchiveLimits = DEFAULT_LIMITS,
    ) -> None:
        if isinstance(count, bool) or not isinstance(count, int) or count < 1:
            raise FMUError(f"count = {count!r}, expected a whole number of instances >= 1")
        if not (isinstance(timeout, int | float) and timeout > 0 and math.isfinite(timeout)):
            raise FMUError(f"timeout = {timeout!r}, expected a positive number of seconds")
        if memory_limit is not None and not memory_limit > 0:
            raise FMUError(f"memory_limit = {memory_limit!r}, expected a positive byte count")
        if interface not in ("convention", "raw"):
            raise FMUError(f"interface = {interface!r}, expected 'convention' or 'raw'")
        self.path = Path(path)
        self.name = self.path.name
        self.count = count
        self.timeout = float(timeout)
        self.memory_limit = memory_limit
        self._stack = ExitStack()
        self._proc: subprocess.Popen | None = None
        self._failed: FMURunError | None = None
        self._instantiated = False
        self._sent = 0.0  # monotonic time of the last request
        self._pending: tuple[float, float] | None = None  # (t, dt) of a step sent, not read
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
        cs = md.coSimulation or md.modelExchange
        self.model_exchange = md.coSimulation is None
        if self.count > 1 and cs.canBeInstantiatedOnlyOncePerProcess:
            raise FMUError(
                f"FMU {self.name}: canBeInstantiatedOnlyOncePerProcess is set, so one worker "
                f"cannot host {self.count} instances; use one FMURunner per instance"
            )
        self.model_description = md
        self._by_name = {v.name: v for v in md.modelVariables}
        if interface == "raw" and mapping is None:
            self.interface: Interface = raw_interface(md)
        else:
            iface, problems = convention_interface(md, mapping)
            if iface is None:
                raise FMUError(f"FMU {self.name}: " + "; ".join(problems))
            self.interface = iface
        self.input_names = self.interface.input_names
        self.output_names = self.interface.output_names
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
        self._inputs = np.tile(np.array(starts, dtype=float), (self.count, 1))
        self._fmi3 = str(md.fmiVersion).startswith("3")
        self._prefix = "fmi3" if self._fmi3 else "fmi2"
        stem = self.path.stem
        if self._names_instances:
            self.instance_names = tuple(f"{stem}_{k}" for k in range(self.count))
        else:
            self.instance_names = (stem,)

        folder = self._stack.enter_context(extracted(self.path, limits))
        self.folder = folder
        page_fd = self._shared_page(len(ins), len(outs))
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
            str(page_fd),
            str(self.memory_limit or 0),
        ]
        try:
            self._proc = subprocess.Popen(
                argv,
                pass_fds=(cmd_r, rep_w, page_fd),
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
            os.close(page_fd)
        self._cmd = cmd_w
        self._rep = rep_r
        self._stack.callback(os.close, cmd_w)
        self._stack.callback(os.close, rep_r)
        request = {
            "folder": str(folder),
            "fmi_version": str(md.fmiVersion),
            "guid": md.guid,
            "model_identifier": cs.modelIdentifier,
            "instance_names": list(self.instance_names),
            "model_exchange": self.model_exchange,
            "states": int(md.numberOfContinuousStates or 0),
            "event_indicators": int(md.numberOfEventIndicators or 0),
            "completed_integrator_step": bool(
                self.model_exchange and cs.needsCompletedIntegratorStep
            ),
        }
        self._request(b"O" + json.dumps(request).encode(), None, startup_timeout)

    def _shared_page(self, n_in: int, n_out: int) -> int:
        """Map the page shared with the worker (module docstring) and its views; return its fd.

        A memfd sealed against shrinking and growing: a worker that truncated a shared file
        would make the caller's next access to it fault.
        """
        c = self.count
        size = _DATA_OFFSET + 8 * (2 + c * (n_in + n_out))
        fd = os.memfd_create("fleetcert-fmu-page", os.MFD_CLOEXEC | os.MFD_ALLOW_SEALING)
        try:
            os.ftruncate(fd, size)
            fcntl.fcntl(fd, fcntl.F_ADD_SEALS,
                        fcntl.F_SEAL_SHRINK | fcntl.F_SEAL_GROW | fcntl.F_SEAL_SEAL)  # fmt: skip
            # never closed explicitly: numpy views (also handed to compiled code) keep it mapped
            self._status_map = mmap.mmap(fd, size)
        except BaseException:
            os.close(fd)
            raise
        _SLOT.pack_into(self._status_map, _SLOT_OFFSET, -1, 0.0)
        data = np.frombuffer(self._status_map, dtype=np.float64, offset=_DATA_OFFSET)
        self._page_time = data[:2]
        self._page_inputs = data[2 : 2 + c * n_in].reshape(c, n_in)
        self._page_outputs = data[2 + c * n_in :].reshape(c, n_out)
        return fd

    # -- protocol -----------------------------------------------------------------------------
    def _label(self, instance: int | None) -> str:
        """``FMU X.fmu`` or ``FMU X.fmu instance k``, the prefix of the caller's errors."""
        k = self._instance(instance)
        return f"FMU {self.name}" if k is None else f"FMU {self.name} instance {k}"

    def _instance(self, k: int | None) -> int | None:
        return k if self._names_instances and k is not None and k >= 0 else None

    def _request(self, message: bytes, t: float | None, timeout: float) -> bytes:
        """Send one request, return the whole ``K`` reply; failures raise ``FMURunError``."""
        self._send(message, t)
        return self._reply(t, timeout)

    def _send(self, message: bytes, t: float | None) -> None:
        """Send one request; its reply is read by :meth:`_reply`."""
        if self._failed is not None:
            raise FMUError(f"FMU {self.name}: the run has already failed ({self._failed})")
        if self._proc is None:
            raise FMUError(f"FMU {self.name}: the runner is closed")
        self._sent = _time.monotonic()
        try:
            _write_all(self._cmd, _HEADER.pack(len(message)) + message)
        except BrokenPipeError:
            self._fail(t, None)

    def _reply(self, t: float | None, timeout: float, received: bytes = b"") -> bytes:
        """The ``K`` reply to the request sent last, of which ``received`` was read already;
        failures raise ``FMURunError``."""
        try:
            reply = self._receive(timeout, self._sent, received)
        except _Timeout:
            self._fail(
                t, f"no reply within {timeout:g} s (timeout); the worker was killed", kill=True
            )
        except _Dead:
            self._fail(t, None)
        except _Malformed:
            self._fail(t, "malformed reply from the worker; the worker was killed", kill=True)
        if reply[:1] == b"K":
            return reply
        try:
            info = json.loads(reply[1:])
            if not isinstance(info, dict) or not {"function", "reason"} <= info.keys():
                raise ValueError("missing keys")
        except ValueError:
            self._fail(t, "malformed reply from the worker; the worker was killed", kill=True)
        reason, said = str(info["reason"]), self.log_tail()
        self._failed = FMURunError(
            self.name,
            f"{self._prefix}{info['function']}",
            t,
            f"{reason}; FMU output: {said}" if said else reason,
            instance=self._instance(info.get("instance")),
            status=info.get("status"),
            terminated=info.get("terminated"),
            last_successful_time=info.get("last_successful_time"),
        )
        raise self._failed

    def _receive(self, timeout: float, sent: float, data: bytes = b"") -> bytes:
        """One length-prefixed reply, of which ``data`` was read already; usually one read.

        The deadline is ``timeout`` after the later of ``sent`` and the time the worker began
        the work of its current instance (shared page), so each instance gets its own timeout.
        """
        deadline = sent + timeout
        need = _HEADER.size
        while True:
            if len(data) >= _HEADER.size:
                need = _HEADER.size + _HEADER.unpack_from(data)[0]
                if need > _HEADER.size + _MAX_REPLY:
                    raise _Malformed
            if len(data) >= need:
                return data[_HEADER.size : need]
            remaining = deadline - _time.monotonic()
            if remaining <= 0 or not select.select([self._rep], [], [], remaining)[0]:
                _, began = _SLOT.unpack_from(self._status_map, _SLOT_OFFSET)
                if began > sent and began + timeout > _time.monotonic():
                    deadline = began + timeout
                    continue
                raise _Timeout
            chunk = os.read(self._rep, 1 << 16)
            if not chunk:
                raise _Dead
            data += chunk

    def _function(self) -> str:
        name = FUNCTIONS[min(self._status_map[0], len(FUNCTIONS) - 1)]
        return name if name[0] == "(" or " " in name else f"{self._prefix}{name}"

    def _fail(self, t: float | None, reason: str | None, kill: bool = False) -> None:
        function = self._function()
        instance, _ = _SLOT.unpack_from(self._status_map, _SLOT_OFFSET)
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
        self._failed = FMURunError(
            self.name, function, t, reason, instance=self._instance(instance)
        )
        raise self._failed

    def log_tail(self, lines: int = 3) -> str:
        """The last lines the FMU wrote to stdout/stderr."""
        try:
            self._log.seek(0)
            text = self._log.read()[-4096:].decode("utf-8", errors="replace")
        except (OSError, ValueError):
            return ""
        return " | ".join(text.strip().splitlines()[-lines:])

    # -- shared steps of the public API -------------------------------------------------------
    def _parameter_values(
        self, parameters: Mapping[str, float] | None, instance: int
    ) -> list[tuple[int, float]]:
        """(value reference, value) of real parameters, each checked against the XML."""
        by_name = self._by_name
        params = []
        for name, value in (parameters or {}).items():
            v = by_name.get(name)
            if v is None or v.type not in ("Real", "Float64"):
                raise FMUError(
                    f"{self._label(instance)}: parameter {name!r} is not a real variable"
                )
            if v.causality != "parameter" or v.variability not in ("fixed", "tunable"):
                raise FMUError(
                    f"{self._label(instance)}: {name!r} is {v.causality!r}, not a parameter"
                )
            try:
                params.append((int(v.valueReference), float(value)))
            except (TypeError, ValueError):
                raise FMUError(
                    f"{self._label(instance)}: parameter {name!r} = {value!r}, expected a number"
                ) from None
        return params

    def _instantiate(
        self, start_time: float, params: list[list[tuple[int, float]]], stop_time: float | None
    ) -> np.ndarray:
        """Instantiate and initialize every instance; initial outputs (count, n_outputs), SI."""
        if self._instantiated:
            raise FMUError(f"FMU {self.name}: instantiate() called twice")
        if not all(math.isfinite(x) for x in (start_time, stop_time or 0.0)):
            raise FMUError(
                f"FMU {self.name}: instantiate(start_time={start_time!r}, stop_time="
                f"{stop_time!r}); expected finite times"
            )
        request = {
            "start_time": float(start_time),
            "stop_time": None if stop_time is None else float(stop_time),
            "parameters": params,
            "inputs": [s.value_reference for s in self.interface.inputs],
            "outputs": [s.value_reference for s in self.interface.outputs],
        }
        self._page_inputs[:] = self._to_fmu(self._inputs)
        reply = self._request(b"I" + json.dumps(request).encode(), start_time, self.timeout)
        self._instantiated = True
        return self._outputs(reply, start_time)

    def _check_step(self, t: float, dt: float) -> None:
        if not self._instantiated:
            raise FMUError(f"FMU {self.name}: step() before instantiate()")
        if not (dt > 0 and math.isfinite(dt) and math.isfinite(t)):
            raise FMUError(f"FMU {self.name}: step(t={t!r}, dt={dt!r}); expected finite t, dt > 0")

    def _check_finite_inputs(self, u: np.ndarray) -> None:
        """``u`` (count, n_inputs) must be finite; the error names instance and input."""
        if not np.isfinite(u).all():
            k, i = (int(j) for j in np.argwhere(~np.isfinite(u))[0])
            self._not_finite_input(k, i, float(u[k, i]))

    def _not_finite_input(self, k: int, i: int, value: float) -> NoReturn:
        raise FMUError(
            f"{self._label(k)}: input {self.input_names[i]!r} = {value!r}, expected a finite number"
        )

    def _exchange(self, t: float, dt: float) -> np.ndarray:
        """One tick: the held inputs of all instances out, all outputs (count, n_outputs) back."""
        self._send_inputs(t, dt)
        return self._step_outputs(t, dt)

    def _send_inputs(self, t: float, dt: float) -> None:
        self._page_time[:] = (t, dt)
        self._page_inputs[:] = self._to_fmu(self._inputs)
        self._send(b"S", t)

    def _step_outputs(self, t: float, dt: float, received: bytes = b"") -> np.ndarray:
        return self._outputs(self._reply(t, self.timeout, received), t + dt)

    def _to_fmu(self, u: np.ndarray) -> np.ndarray:
        return (u - self._in_offset) / self._in_factor if self._convert else u

    def _outputs(self, reply: bytes, t: float) -> np.ndarray:
        """The outputs (count, n_outputs), SI, the ``K`` reply left in the shared page."""
        if reply != b"K":
            self._fail(t, "malformed reply from the worker; the worker was killed", kill=True)
        y = self._page_outputs.copy()  # copied once: the worker can still write to the page
        if self._convert:
            y = self._out_factor * y + self._out_offset
        if not np.isfinite(y).all():
            k, i = (int(j) for j in np.argwhere(~np.isfinite(y))[0])
            self._not_finite_output(k, i, float(y[k, i]), t)
        return y

    def _not_finite_output(self, k: int, i: int, value: float, t: float) -> NoReturn:
        self._failed = FMURunError(
            self.name,
            f"{self._prefix}Get{'Float64' if self._fmi3 else 'Real'}",
            t,
            f"output {self.output_names[i]!r} = {value!r} is not finite",
            instance=self._instance(k),
        )
        raise self._failed

    # -- end ----------------------------------------------------------------------------------
    def close(self) -> None:
        """End the instances as the FMI status allows, stop the worker, remove the folder."""
        proc = self._proc
        if proc is not None:
            try:
                if proc.poll() is None:
                    try:
                        sent = _time.monotonic()
                        _write_all(self._cmd, _HEADER.pack(1) + b"C")
                        self._receive(self.timeout, sent)
                    except (OSError, _Timeout, _Dead, _Malformed):
                        pass
                    try:
                        _wait_exit(proc, self.timeout)
                    except subprocess.TimeoutExpired:
                        os.killpg(proc.pid, signal.SIGKILL)
                        proc.wait()
                self.exit_code = proc.returncode
            finally:
                self._proc = None
        self._stack.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:
        proc = getattr(self, "_proc", None)
        if proc is not None and proc.poll() is None:
            proc.kill()


class FMURunner(_WorkerHost):
    """One FMU instance in a worker process; a context manager.

    ``interface="convention"`` exchanges the signals of the interface convention
    (docs/fmu-interface.md) in SI units (through ``mapping`` for a vendor FMU); ``"raw"``
    exchanges all real inputs and outputs of the FMU under their own names, unconverted.
    ``timeout`` bounds each call in seconds, ``memory_limit`` the bytes of address space the FMU
    may allocate (None: unlimited).
    """

    _names_instances = False

    def __init__(self, path: str | os.PathLike, **options: Unpack[HostOptions]) -> None:
        super().__init__(path, 1, **options)
        self._in_index = {n: i for i, n in enumerate(self.input_names)}

    def instantiate(
        self,
        start_time: float = 0.0,
        parameters: Mapping[str, float] | None = None,
        stop_time: float | None = None,
    ) -> dict[str, float]:
        """Instantiate and initialize at ``start_time``; return the initial outputs (SI)."""
        params = [self._parameter_values(parameters, 0)]
        y = self._instantiate(start_time, params, stop_time)[0]
        return dict(zip(self.output_names, y.tolist(), strict=True))

    def step_array(self, t: float, dt: float, inputs: np.ndarray | None = None) -> np.ndarray:
        """Set ``inputs`` (SI, in ``input_names`` order), step from t to t+dt, return outputs."""
        self._check_step(t, dt)
        if inputs is not None:
            u = np.array(inputs, dtype=float)
            if u.shape != (len(self.input_names),):
                raise FMUError(
                    f"FMU {self.name}: {u.shape[0] if u.ndim else 0} inputs, expected "
                    f"{len(self.input_names)} ({', '.join(self.input_names)})"
                )
            u = u.reshape(1, -1)
            self._check_finite_inputs(u)
            self._inputs = u
        return self._exchange(t, dt)[0]

    def step(
        self, t: float, dt: float, inputs: Mapping[str, float] | None = None
    ) -> dict[str, float]:
        """Set the named inputs (others keep their values), step t -> t+dt, return outputs."""
        u = self._inputs[0].copy()
        for name, value in (inputs or {}).items():
            i = self._in_index.get(name)
            if i is None:
                raise FMUError(
                    f"FMU {self.name}: no input {name!r}; inputs are {', '.join(self.input_names)}"
                )
            u[i] = value
        y = self.step_array(t, dt, u)
        return dict(zip(self.output_names, y.tolist(), strict=True))


class FMUInstances(_WorkerHost):
    """``count`` instances of one FMU in ONE worker process; one message each way per tick.

    The shared library is loaded once; instance k is named ``<stem>_<k>``. Inputs and outputs
    are (count, n) arrays in SI, rows in instance order, columns in ``input_names`` /
    ``output_names`` order. ``timeout`` bounds each call of each instance; ``memory_limit`` is
    the address space all instances together may add. A failure of any instance ends the run of
    all (``FMURunError.instance`` names it); other options as ``FMURunner``.
    """

    def instantiate(
        self,
        start_time: float = 0.0,
        parameters: Sequence[Mapping[str, float]] | None = None,
        stop_time: float | None = None,
    ) -> np.ndarray:
        """Instantiate and initialize all instances at ``start_time`` (``parameters[k]`` for
        instance k); return the initial outputs, shape (count, n_outputs), SI."""
        if parameters is None:
            parameters = [{}] * self.count
        if isinstance(parameters, Mapping) or not isinstance(parameters, Sequence):
            raise FMUError(
                f"FMU {self.name}: parameters must be a sequence of {self.count} mappings "
                f"(one per instance), got {type(parameters).__name__}"
            )
        if len(parameters) != self.count:
            raise FMUError(
                f"FMU {self.name}: {len(parameters)} parameter mappings for {self.count} "
                "instances, expected one per instance"
            )
        for k, p in enumerate(parameters):
            if not isinstance(p, Mapping):
                raise FMUError(
                    f"FMU {self.name} instance {k}: parameters are a {type(p).__name__}, "
                    "expected a mapping of names to values"
                )
        params = [self._parameter_values(p, k) for k, p in enumerate(parameters)]
        return self._instantiate(start_time, params, stop_time)

    def step_array(self, t: float, dt: float, inputs: np.ndarray | None = None) -> np.ndarray:
        """Set ``inputs`` (count, n_inputs; SI; None: hold the last ones), step every instance
        from t to t+dt in one message, return the outputs (count, n_outputs), SI."""
        self.step_begin(t, dt, inputs)
        return self.step_end()

    def step_begin(self, t: float, dt: float, inputs: np.ndarray | None = None) -> None:
        """The first half of :meth:`step_array`: the request sent, so that the workers of
        several FMUs step at once; :meth:`step_end` returns the outputs."""
        self._check_step(t, dt)
        if inputs is not None:
            try:
                u = np.array(inputs, dtype=float)
            except (TypeError, ValueError) as exc:
                raise FMUError(f"FMU {self.name}: inputs are not a numeric array ({exc})") from None
            shape = (self.count, len(self.input_names))
            if u.shape != shape:
                raise FMUError(
                    f"FMU {self.name}: inputs of shape {u.shape}, expected {shape}: one row per "
                    f"instance, columns {', '.join(self.input_names)}"
                )
            self._check_finite_inputs(u)
            self._inputs = u
        self._send_inputs(t, dt)
        self._pending = (t, dt)

    def step_end(self) -> np.ndarray:
        """The outputs (count, n_outputs), SI, of the step :meth:`step_begin` sent."""
        if self._pending is None:
            raise FMUError(f"FMU {self.name}: step_end() without step_begin()")
        (t, dt), self._pending = self._pending, None
        return self._step_outputs(t, dt)

    def compiled(self) -> tuple:
        """This worker's side of a tick as compiled code makes it (after :meth:`instantiate`):
        the inputs (SI) converted into the shared page, :data:`STEP_REQUEST` written, the reply
        awaited with poll(2) for the timeout and read, the outputs converted back to SI.

        Returns (io, page t/dt, page inputs, page outputs, outputs (count, n_out), input
        factor, offset, output factor, offset, request, reply buffer, expected reply, pollfd,
        stamp): ``io`` holds the command and reply fds, the timeout in ms and the addresses of
        the C library's write, poll and read; ``stamp`` (2,) receives the send time
        (CLOCK_MONOTONIC) and a non-finite input's value. Whatever that code cannot finish
        (see :data:`ISOLATED_INPUT` ...) it hands to :meth:`finish_compiled`. The held inputs
        of :meth:`step_array` are not updated by it.
        """
        import ctypes

        if not self._instantiated or self._proc is None:
            raise FMUError(f"FMU {self.name}: compiled() before instantiate() or after close()")
        libc = ctypes.CDLL(None)
        fns = [_address(getattr(libc, f)) for f in ("write", "poll", "read")]
        timeout_ms = min(int(math.ceil(self.timeout * 1000)), 2**31 - 1)
        io = np.array([self._cmd, self._rep, timeout_ms, *fns], dtype=np.intp)
        self._compiled_outputs = np.zeros(self._page_outputs.shape)
        self._compiled_reply = np.zeros(len(STEP_REPLY), np.uint8)
        self._stamp = np.zeros(2)
        return (io, self._page_time, self._page_inputs, self._page_outputs,
                self._compiled_outputs, self._in_factor, self._in_offset, self._out_factor,
                self._out_offset, np.frombuffer(STEP_REQUEST, np.uint8).copy(),
                self._compiled_reply, np.frombuffer(STEP_REPLY, np.uint8).copy(),
                np.zeros(2, np.int32), self._stamp)  # fmt: skip

    def finish_compiled(self, code: int, k: int, j: int, t: float, dt: float) -> np.ndarray:
        """Finish the tick over [t, t + dt) that the compiled code of :meth:`compiled` handed
        back with ``code`` (instance ``k``; an input or output index ``j``, or the number of
        reply bytes read): the outputs (count, n_outputs), SI, or the error the tick ends in."""
        if code == ISOLATED_INPUT:
            self._not_finite_input(k, j, float(self._stamp[1]))
        if code == ISOLATED_OUTPUT:
            self._not_finite_output(k, j, float(self._compiled_outputs[k, j]), t + dt)
        if code == ISOLATED_SEND:
            self._send(b"S", t)  # t, dt and the inputs are in the page
            return self._step_outputs(t, dt)
        if code != ISOLATED_REPLY:
            raise ValueError(f"finish_compiled: code {code!r}")
        self._sent = float(self._stamp[0])
        return self._step_outputs(t, dt, self._compiled_reply[:j].tobytes())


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
    def __init__(self, instance: int, function: str, status: int, reason: str, **extra) -> None:
        super().__init__(reason)
        self.payload = {
            "instance": instance,
            "function": function,
            "status": status,
            "reason": reason,
            **extra,
        }


class _Worker:
    """Runs inside the worker process: the FMU's library loaded once, its instances driven by
    messages on a pipe. ``states[k]`` is new, ok, discard, error or fatal."""

    def __init__(self, page_fd: int) -> None:
        from fmpy.fmi1 import FMICallException

        self.fmi_error = FMICallException  # imported once: an import per call costs microseconds
        self.status = mmap.mmap(page_fd, 0)  # the shared page, whole
        os.close(page_fd)
        self.fmu: Any = None  # fmpy's FMU2Slave or FMU3Slave, once the library is loaded
        self.names: list[str] = []
        self.components: list = []
        self.states: list[str] = []
        self.keep: list = []  # the callbacks of each instance, alive as long as it is
        self.fatal = False  # after Fatal no call to any instance (FMI 2.0.4 §2.1.3)
        self.n_in = self.n_out = 0
        self.tick: Any = None  # the compiled Co-Simulation tick, once instantiated

    def begin(self, k: int) -> None:
        """Instance k starts a piece of work: the caller's timeout runs from now."""
        _SLOT.pack_into(self.status, _SLOT_OFFSET, k, _time.monotonic())
        if self.fmu is not None and k >= 0:
            self.fmu.component = self.components[k]  # for fmpy's methods that use it

    def call(self, k: int, function: str, fn, *args):
        """``fn(*args)`` for instance k, an fmpy method (which raises on a status worse than
        Warning); any failure becomes a ``_Failure`` naming the function."""
        self.status[0] = _CODE[function]
        try:
            return fn(*args)
        except self.fmi_error as exc:
            self._status_failure(k, function, int(exc.status))
        except Exception as exc:
            if self.states[k] == "ok":
                self.states[k] = "error"
            raise _Failure(k, function, 3, str(exc)) from None

    def call_raw(self, k: int, function: str, fn, *args) -> None:
        """``fn(*args)`` for instance k, a function of the library itself (no wrapper: these
        run every tick) whose status worse than Warning is a ``_Failure``."""
        status = self.call(k, function, fn, *args)
        if status > 1:
            self._status_failure(k, function, status)

    def _status_failure(self, k: int, function: str, status: int) -> NoReturn:
        label = _STATUS[status] if 0 <= status < len(_STATUS) else str(status)
        self.states[k] = {2: "discard", 4: "fatal"}.get(status, "error")
        self.fatal = self.fatal or status == 4
        raise _Failure(k, function, status, f"returned {self.prefix}{label}") from None

    def open(self, request: dict) -> None:
        import ctypes

        from fmpy.fmi2 import FMU2Model, FMU2Slave
        from fmpy.fmi3 import FMU3Model, FMU3Slave

        self.fmi3 = request["fmi_version"].startswith("3")
        self.model_exchange = bool(request.get("model_exchange"))
        self.me_states = int(request.get("states", 0))
        self.me_indicators = int(request.get("event_indicators", 0))
        self.me_completed = bool(request.get("completed_integrator_step"))
        self.prefix = "fmi3" if self.fmi3 else "fmi2"
        self.names = list(request["instance_names"])
        count = len(self.names)
        self.components = [None] * count
        self.states = ["new"] * count
        self.keep = [None] * count
        self.steppers: list[ModelExchangeStepper | None] = [None] * count
        if self.model_exchange:
            cls = FMU3Model if self.fmi3 else FMU2Model
        else:
            cls = FMU3Slave if self.fmi3 else FMU2Slave
        self.begin(-1)
        self.status[0] = _CODE["loading the shared library"]
        try:
            self.fmu = cls(
                guid=request["guid"],
                unzipDirectory=request["folder"],
                modelIdentifier=request["model_identifier"],
                instanceName=self.names[0],
            )
        except Exception as exc:
            raise _Failure(-1, "loading the shared library", 3, str(exc)) from None
        self.ctypes = ctypes

    def instantiate(self, request: dict) -> bytes:
        ct = self.ctypes
        fmu = self.fmu
        if fmu is None or any(s != "new" for s in self.states):
            reason = "refused: the library is not loaded or the instances exist already"
            raise _Failure(-1, "Instantiate", 3, reason)
        count = len(self.names)
        t0, stop = request["start_time"], request["stop_time"]
        self.n_in, self.n_out = n_in, n_out = len(request["inputs"]), len(request["outputs"])
        self.vr_in = (ct.c_uint32 * n_in)(*request["inputs"])
        self.vr_out = (ct.c_uint32 * n_out)(*request["outputs"])
        # t, dt, all instances' inputs and outputs in the shared page, one view per instance
        page, u0 = self.status, _DATA_OFFSET + 16
        y0 = u0 + 8 * count * n_in
        if len(page) != y0 + 8 * count * n_out:
            reason = f"refused: a shared page of {len(page)} bytes for {count} instances"
            raise _Failure(-1, "Instantiate", 3, reason)
        self.tdt = (ct.c_double * 2).from_buffer(page, _DATA_OFFSET)
        self.u = [(ct.c_double * n_in).from_buffer(page, u0 + 8 * k * n_in) for k in range(count)]
        self.y = [(ct.c_double * n_out).from_buffer(page, y0 + 8 * k * n_out) for k in range(count)]
        self.set_args: list[tuple] = [()] * count
        self.get_args: list[tuple] = [()] * count
        lib = fmu.dll  # its functions carry the argument types fmpy gave them
        self.setter = lib.fmi3SetFloat64 if self.fmi3 else lib.fmi2SetReal
        self.getter = lib.fmi3GetFloat64 if self.fmi3 else lib.fmi2GetReal
        for k in range(count):
            self.begin(k)
            fmu.instanceName = self.names[k]
            self.call(k, "Instantiate", fmu.instantiate)
            self.components[k] = fmu.component
            self.bind(k)
            self.keep[k] = tuple(
                getattr(fmu, a, None) for a in ("callbacks", "logMessage", "intermediateUpdate")
            )
            self.states[k] = "ok"
            if self.fmi3:
                enter = fmu.enterInitializationMode
                self.call(k, "EnterInitializationMode", enter, None, t0, stop)
            else:
                self.call(k, "SetupExperiment", fmu.setupExperiment, None, t0, stop)
                self.call(k, "EnterInitializationMode", fmu.enterInitializationMode)
            params = request["parameters"][k]
            if params:
                self.set_values(k, [p[0] for p in params], [p[1] for p in params])
            self.set_inputs(k)
            self.call(k, "ExitInitializationMode", fmu.exitInitializationMode)
            if self.model_exchange:
                self.steppers[k] = stepper = ModelExchangeStepper(
                    fmu,
                    self.components[k],
                    fmi3=self.fmi3,
                    call=partial(self.call, k),
                    call_raw=partial(self.call_raw, k),
                    fail=partial(self._status_failure, k),
                    states=self.me_states,
                    event_indicators=self.me_indicators,
                    completed_integrator_step=self.me_completed,
                )
                self.model_exchange_call(k, stepper.start, t0)
            self.get_outputs(k)
        if not self.model_exchange:
            self.compile_tick()
        return b"K"

    def compile_tick(self) -> None:
        """The Co-Simulation tick of all instances as native code (:mod:`analysis.fmu.tick`)."""
        ct, lib, count = self.ctypes, self.fmu.dll, len(self.names)
        self.begin(-1)
        self.status[0] = _CODE["(compiling the tick)"]
        try:
            self.tick = compile_tick(self.fmi3, _CODE, _SLOT_OFFSET, _DATA_OFFSET)
        except Exception as exc:  # noqa: BLE001 - reported, the worker stays usable
            raise _Failure(-1, "(compiling the tick)", 3, str(exc)) from None
        self.tick_components = (ct.c_int64 * count)(*(int(c or 0) for c in self.components))
        self.tick_result = (ct.c_int32 * 3)()
        self.tick_flags = (ct.c_uint8 * 16)()
        page = ct.addressof(ct.c_char.from_buffer(self.status))
        fields = {
            "count": count,
            "n_in": self.n_in,
            "n_out": self.n_out,
            "set": _address(self.setter),
            "do_step": _address(getattr(lib, f"{self.prefix}DoStep")),
            "get": _address(self.getter),
            "components": _address(self.tick_components),
            "vr_in": _address(self.vr_in),
            "inputs": ct.addressof(self.u[0]) if self.n_in else page,
            "vr_out": _address(self.vr_out),
            "outputs": ct.addressof(self.y[0]) if self.n_out else page,
            "page": page,
            "clock_gettime": _address(ct.CDLL(None).clock_gettime),
            "result": _address(self.tick_result),
            "flags": _address(self.tick_flags),
        }
        self.tick_context = (ct.c_int64 * len(CONTEXT))(*(fields[name] for name in CONTEXT))

    def model_exchange_call(self, k: int, fn, *args) -> None:
        """A Model Exchange stepper's ``fn(*args)`` for instance k; a termination request
        ends the run like a discarded step."""
        try:
            fn(*args)
        except TerminateRequest as exc:
            self.states[k] = "discard"
            raise _Failure(k, exc.function, 0, str(exc), terminated=True,
                           last_successful_time=exc.t) from None  # fmt: skip

    def set_values(self, k: int, vrs: list[int], values: list[float]) -> None:
        ct = self.ctypes
        vr = (ct.c_uint32 * len(vrs))(*vrs)
        val = (ct.c_double * len(vrs))(*values)
        self.set_reals(k, vr, val)

    def set_reals(self, k: int, vr, val) -> None:
        n, c = len(vr), self.components[k]
        if self.fmi3:
            self.call(k, "SetReal", self.fmu.fmi3SetFloat64, c, vr, n, val, n)
        else:
            self.call(k, "SetReal", self.fmu.fmi2SetReal, c, vr, n, val)

    def bind(self, k: int) -> None:
        """The argument tuples of instance k's input and output calls, built once."""
        c, n_in, n_out = self.components[k], self.n_in, self.n_out
        self.set_args[k] = (c, self.vr_in, n_in, self.u[k]) + ((n_in,) if self.fmi3 else ())
        self.get_args[k] = (c, self.vr_out, n_out, self.y[k]) + ((n_out,) if self.fmi3 else ())

    def set_inputs(self, k: int) -> None:
        if self.n_in:
            self.call_raw(k, "SetReal", self.setter, *self.set_args[k])

    def get_outputs(self, k: int) -> None:
        if self.n_out:
            self.call_raw(k, "GetReal", self.getter, *self.get_args[k])

    def step(self) -> bytes:
        """One tick of every instance: t, dt and the inputs are in the shared page, and so
        are the outputs when it returns ``K``. Co-Simulation: the compiled tick; Model
        Exchange: each instance's integration between the ticks."""
        if not self.components or self.components[-1] is None:
            raise _Failure(-1, "DoStep", 3, "refused: the instances are not instantiated")
        for k, state in enumerate(self.states):
            if self.fatal or state != "ok":
                state = "fatal" if self.fatal else state
                raise _Failure(k, "DoStep", 3, f"refused: the instance is in state {state!r}")
        if self.tick is not None:
            code = self.tick(self.tick_context)
            if code:
                self.tick_failure(code)
            return b"K"
        t, dt = self.tdt
        for k, stepper in enumerate(self.steppers):
            assert stepper is not None  # Model Exchange: every instance has one
            self.begin(k)
            self.set_inputs(k)
            self.model_exchange_call(k, stepper.step, t, dt)
            self.get_outputs(k)
        return b"K"

    def tick_failure(self, code: int) -> NoReturn:
        """Raise the failure the compiled tick stopped at (:mod:`analysis.fmu.tick`)."""
        k, function_code, status = self.tick_result
        self.fmu.component = self.components[k]  # for fmpy's status queries
        if code == FLAGGED:
            self.step3_flagged(k)
        function = FUNCTIONS[function_code]
        try:
            self._status_failure(k, function, status)
        except _Failure as exc:
            if function == "DoStep" and status == 2:
                if self.fmi3:
                    self.step3_discarded(exc)
                else:
                    self.step2_discarded(k, exc)
            raise

    def step2_discarded(self, k: int, exc: _Failure) -> None:
        """fmi2Discard from fmi2DoStep: what fmi2Terminated and fmi2LastSuccessfulTime say."""
        fmu = self.fmu
        terminated = last = None
        try:
            terminated = self.call(k, "GetBooleanStatus(fmi2Terminated)", fmu.getBooleanStatus, 3)
            last = self.call(k, "GetRealStatus(fmi2LastSuccessfulTime)", fmu.getRealStatus, 2)
        except _Failure:
            pass
        self.states[k] = "discard"
        exc.payload.update(terminated=terminated, last_successful_time=last)
        exc.payload["reason"] += self._discard_text(terminated, last)
        exc.payload["function"] = "DoStep"

    def _step3_outputs(self) -> tuple[bool, bool, float]:
        """(terminateSimulation, earlyReturn, lastSuccessfulTime) of the last fmi3DoStep."""
        flags = self.tick_flags
        return bool(flags[1]), bool(flags[2]), self.ctypes.c_double.from_buffer(flags, 8).value

    def step3_discarded(self, exc: _Failure) -> None:
        """fmi3Discard from fmi3DoStep: what its outputs say."""
        terminate, _, last = self._step3_outputs()
        exc.payload.update(terminated=terminate, last_successful_time=last)
        exc.payload["reason"] += self._discard_text(terminate, last)

    def step3_flagged(self, k: int) -> NoReturn:
        """fmi3DoStep returned OK but asked to terminate or returned early."""
        terminate, early, last = self._step3_outputs()
        self.states[k] = "discard"
        if terminate:
            reason = f"the FMU asked to terminate (terminateSimulation) at t = {last:.9g} s"
            raise _Failure(k, "DoStep", 0, reason, terminated=True, last_successful_time=last)
        reason = f"returned early at t = {last:.9g} s"
        raise _Failure(k, "DoStep", 0, reason, last_successful_time=last)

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
        """Terminate and free each instance as its state allows; after Fatal no call at all."""
        fmu = self.fmu
        if fmu is None:
            return
        for k, state in enumerate(self.states):
            if self.fatal:
                break
            if state == "new":
                continue
            self.begin(k)
            if state in ("ok", "discard"):
                try:
                    self.call(k, "Terminate", fmu.terminate)
                except _Failure:
                    if self.fatal:
                        break
            self.status[0] = _CODE["FreeInstance"]
            if self.fmi3:
                fmu.fmi3FreeInstance(self.components[k])
            else:
                fmu.fmi2FreeInstance(self.components[k])
            self.states[k] = "new"
            self.components[k] = None
        self.fmu = None


def _serve(cmd_fd: int, reply_fd: int, page_fd: int, memory_limit: int) -> None:
    import resource

    resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
    import fmpy.fmi2  # noqa: F401  (imported before the address-space cap)
    import fmpy.fmi3  # noqa: F401
    import llvmlite.binding  # noqa: F401  (the tick's compiler: not the FMU's memory)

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
    worker = _Worker(page_fd)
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
        _write_all(reply_fd, _HEADER.pack(len(payload)) + payload)

    while True:
        try:
            message = read_message()
        except EOFError:
            worker.close()
            return
        op = message[:1]
        try:
            if message == b"S":
                send(worker.step())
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
                raise _Failure(-1, "(protocol)", 3, f"unknown request {op!r}")
        except _Failure as exc:
            sys.stdout.flush()  # what the FMU logged (fmpy prints it) is in the log before the
            sys.stderr.flush()  # reply, which quotes its tail
            send(b"E" + json.dumps(exc.payload).encode())


def _main(argv: Sequence[str]) -> int:
    if len(argv) != 4:
        print("usage: python -m analysis.fmu.runner CMD_FD REPLY_FD PAGE_FD MEMORY_LIMIT",
              file=sys.stderr)  # fmt: skip
        return 2
    _serve(int(argv[0]), int(argv[1]), int(argv[2]), int(argv[3]))
    return 0


if __name__ == "__main__":
    # The FMU may write to fd 1/2; the protocol uses only the two private pipes. The instances
    # are freed by then: exit without the interpreter's teardown (a tenth of a second).
    status = _main(sys.argv[1:])
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(status)

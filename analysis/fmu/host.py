"""The caller's side of the isolated runner: FMUs run in worker processes
(:mod:`analysis.fmu.worker`), so that their native code cannot take the caller down.

One worker process per FMU file loads the shared library once and hosts one instance
(``FMURunner``) or several (``FMUInstances``, for a fleet of the same vehicle); it talks to the
caller over two private pipes and one shared page (:mod:`analysis.fmu.protocol`). One tick is
one message each way for all the worker's instances; a run with inputs known in advance goes in
batches of ticks (``FMURunner.run_batch``). The worker is started first, so that its start-up
overlaps the validation of the archive and its XML. The page is a sealed memfd, so that the
worker cannot shrink it under the caller. The engines' compiled tick loop speaks this protocol
itself (``FMUInstances.compiled``). A segmentation fault, an abort, an instance whose calls do
not return within the per-call timeout (the worker is then killed) or runaway memory (the
worker's address space is capped with RLIMIT_AS) ends the run with an ``FMURunError`` naming
FMU, instance, FMI function, simulated time and the signal or timeout; everything recorded
before stays with the caller. The FMU's own writes to stdout/stderr go to a log whose tail is
quoted in the error.

Inputs and outputs are exchanged with the functions of their FMI types, arrays whole
(:mod:`analysis.fmu.variables`); the caller sees floats in SI (the convention) or the FMU's own
units (raw), and 64-bit integer outputs exactly through ``RunResult.exact``.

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
import subprocess
import sys
import tempfile
import time as _time
from collections.abc import Mapping, Sequence
from contextlib import ExitStack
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
    parameter_problem,
    raw_interface,
    read_description,
)
from analysis.fmu.protocol import (
    BATCH,
    DATA_OFFSET,
    FUNCTIONS,
    HEADER,
    ISOLATED_INPUT,
    ISOLATED_OUTPUT,
    ISOLATED_REPLY,
    ISOLATED_SEND,
    MAX_REPLY,
    SLOT,
    SLOT_OFFSET,
    STEP_REPLY,
    STEP_REQUEST,
    FMURunError,
    address,
    page_size,
    write_all,
)
from analysis.fmu.signals import Signals
from analysis.fmu.variables import check_value, is_fmi3
from analysis.fmu.variables import fmi_type as fmi_type_of

GiB = 1 << 30
DEFAULT_TIMEOUT = 10.0  # seconds per instance and request (a step: set, doStep, get; or init)
DEFAULT_STARTUP_TIMEOUT = 60.0  # seconds for the worker to start and load the library
DEFAULT_MEMORY_LIMIT = 2 * GiB  # bytes of address space the FMU may add to the worker's own
BATCH_BYTES = 64 << 20  # most bytes of the page's batch region
FMI_TYPES = ("auto", "CoSimulation", "ModelExchange")
"""Which interface of the FMU the runner uses: auto is Co-Simulation where offered."""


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


class HostOptions(TypedDict, total=False):
    """The keyword options of ``FMURunner`` and ``FMUInstances``."""

    timeout: float
    memory_limit: int | None
    startup_timeout: float
    interface: str
    mapping: MappingTable | None
    limits: ArchiveLimits
    fmi_type: str
    batch_rows: int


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
        fmi_type: str = "auto",
        batch_rows: int = 0,
    ) -> None:
        if isinstance(count, bool) or not isinstance(count, int) or count < 1:
            raise FMUError(f"count = {count!r}, expected a whole number of instances >= 1")
        if not (isinstance(timeout, int | float) and timeout > 0 and math.isfinite(timeout)):
            raise FMUError(f"timeout = {timeout!r}, expected a positive number of seconds")
        if memory_limit is not None and not memory_limit > 0:
            raise FMUError(f"memory_limit = {memory_limit!r}, expected a positive byte count")
        if interface not in ("convention", "raw"):
            raise FMUError(f"interface = {interface!r}, expected 'convention' or 'raw'")
        if fmi_type not in FMI_TYPES:
            raise FMUError(f"fmi_type = {fmi_type!r}, expected one of {', '.join(FMI_TYPES)}")
        if not (isinstance(batch_rows, int) and 0 <= batch_rows <= 1 << 20):
            raise FMUError(f"batch_rows = {batch_rows!r}, expected a whole number 0..{1 << 20}")
        self.batch_rows = batch_rows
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
        self._batch: tuple[float, float, int] | None = None  # (start, dt, first) of a batch sent
        self._status_map: mmap.mmap | None = None
        self.exit_code: int | None = None
        try:
            self._spawn()
            self._open(interface, mapping, limits, startup_timeout, fmi_type)
        except BaseException:
            self.close()
            raise

    # -- set-up -------------------------------------------------------------------------------
    def _spawn(self) -> None:
        """Start the worker, with the page (sized later, before ``O``) and two pipes: its
        interpreter and imports start while the caller validates the FMU."""
        self._log = tempfile.TemporaryFile(prefix="fleetcert-fmu-log-")
        self._stack.callback(self._log.close)
        self._page_fd = os.memfd_create("fleetcert-fmu-page", os.MFD_CLOEXEC | os.MFD_ALLOW_SEALING)
        self._stack.callback(os.close, self._page_fd)
        cmd_r, cmd_w = os.pipe()
        rep_r, rep_w = os.pipe()
        env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
        argv = [sys.executable, "-m", "analysis.fmu.worker", str(cmd_r), str(rep_w),
                str(self._page_fd), str(self.memory_limit or 0)]  # fmt: skip
        try:
            self._proc = subprocess.Popen(
                argv,
                pass_fds=(cmd_r, rep_w, self._page_fd),
                stdin=subprocess.DEVNULL,
                stdout=self._log,
                stderr=self._log,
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

    def _open(self, interface, mapping, limits, startup_timeout, fmi_type) -> None:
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
        self.model_exchange = md.coSimulation is None or fmi_type == "ModelExchange"
        cs = md.modelExchange if self.model_exchange else md.coSimulation
        if cs is None or (fmi_type == "CoSimulation" and md.coSimulation is None):
            offered = "Model Exchange" if md.modelExchange is not None else "Co-Simulation"
            raise FMUError(f"FMU {self.name}: fmi_type {fmi_type} asked for, but the FMU offers "
                           f"{offered} only")  # fmt: skip
        if self.count > 1 and cs.canBeInstantiatedOnlyOncePerProcess:
            raise FMUError(
                f"FMU {self.name}: canBeInstantiatedOnlyOncePerProcess is set, so one worker "
                f"cannot host {self.count} instances; use one FMURunner per instance"
            )
        self.model_description = md
        self._by_name = {v.name: v for v in md.modelVariables}
        self._fmi3 = is_fmi3(md)
        self._prefix = "fmi3" if self._fmi3 else "fmi2"
        try:
            if interface == "raw" and mapping is None:
                self.interface: Interface = raw_interface(md)
            else:
                iface, problems = convention_interface(md, mapping)
                if iface is None:
                    raise FMUError("; ".join(problems))
                self.interface = iface
            self._io = Signals(md, self.interface)
        except FMUError as exc:
            raise FMUError(f"FMU {self.name}: {exc}") from None
        self.input_names = self.interface.input_names
        self.output_names = self.interface.output_names
        # the numba engine's compiled tick reads the conversions (FMUInstances.compiled)
        self._in_factor, self._in_offset = self._io.in_factor, self._io.in_offset
        self._out_factor, self._out_offset = self._io.out_factor, self._io.out_offset
        self._inputs = np.tile(self._io.start, (self.count, 1))
        self._held = np.tile(self._io.inputs.start_slots, (self.count, 1))
        stem = self.path.stem
        if self._names_instances:
            self.instance_names = tuple(f"{stem}_{k}" for k in range(self.count))
        else:
            self.instance_names = (stem,)

        folder = self._stack.enter_context(extracted(self.path, limits))
        self.folder = folder
        self._shared_page(self._io.inputs.size, self._io.outputs.size)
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

    def _shared_page(self, n_in: int, n_out: int) -> None:
        """Size, seal and map the page shared with the worker (:mod:`analysis.fmu.protocol`).

        A memfd sealed against shrinking and growing: a worker that truncated a shared file
        would make the caller's next access to it fault.
        """
        c = self.count
        # the batch region holds at most BATCH_BYTES: rows of wide arrays are fewer
        rows = self.batch_rows = min(self.batch_rows, BATCH_BYTES // (8 * c * (n_in + n_out) or 1))
        size = page_size(c, n_in, n_out, rows)
        fd = self._page_fd
        os.ftruncate(fd, size)
        fcntl.fcntl(fd, fcntl.F_ADD_SEALS,
                    fcntl.F_SEAL_SHRINK | fcntl.F_SEAL_GROW | fcntl.F_SEAL_SEAL)  # fmt: skip
        # never closed explicitly: numpy views (also handed to compiled code) keep it mapped
        self._status_map = mmap.mmap(fd, size)
        SLOT.pack_into(self._status_map, SLOT_OFFSET, -1, 0.0)
        slots = np.frombuffer(self._status_map, dtype=np.int64, offset=DATA_OFFSET)
        self._page_time = slots[:2].view(np.float64)
        at = 2
        self._page_in_slots = slots[at : at + c * n_in].reshape(c, n_in)
        self._page_inputs = self._page_in_slots.view(np.float64)
        at += c * n_in
        self._page_out_slots = slots[at : at + c * n_out].reshape(c, n_out)
        self._page_outputs = self._page_out_slots.view(np.float64)
        at += c * n_out
        self._batch_in = slots[at : at + rows * c * n_in].reshape(rows, c, n_in)
        self._batch_out = slots[at + rows * c * n_in :].reshape(rows, c, n_out)

    @property
    def direct(self) -> bool:
        """The page rows are the signal vectors (float64, in order), as compiled code needs."""
        return self._io.direct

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
            write_all(self._cmd, HEADER.pack(len(message)) + message)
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
        ticks = info.get("ticks")
        if self._batch is not None and isinstance(ticks, int):
            start, dt, first = self._batch
            t = start + (first + ticks) * dt
        self._failed = FMURunError(
            self.name,
            self._qualified(str(info["function"])),
            t,
            f"{reason}; FMU output: {said}" if said else reason,
            instance=self._instance(info.get("instance")),
            status=info.get("status"),
            terminated=info.get("terminated"),
            last_successful_time=info.get("last_successful_time"),
            ticks=ticks if self._batch is not None else None,
        )
        raise self._failed

    def _receive(self, timeout: float, sent: float, data: bytes = b"") -> bytes:
        """One length-prefixed reply, of which ``data`` was read already; usually one read.

        The deadline is ``timeout`` after the later of ``sent`` and the time the worker began
        the work of its current instance (shared page), so each instance gets its own timeout.
        """
        deadline = sent + timeout
        need = HEADER.size
        while True:
            if len(data) >= HEADER.size:
                need = HEADER.size + HEADER.unpack_from(data)[0]
                if need > HEADER.size + MAX_REPLY:
                    raise _Malformed
            if len(data) >= need:
                return data[HEADER.size : need]
            remaining = deadline - _time.monotonic()
            if remaining <= 0 or not select.select([self._rep], [], [], remaining)[0]:
                began = -math.inf
                if self._status_map is not None:
                    _, began = SLOT.unpack_from(self._status_map, SLOT_OFFSET)
                if began > sent and began + timeout > _time.monotonic():
                    deadline = began + timeout
                    continue
                raise _Timeout
            chunk = os.read(self._rep, 1 << 16)
            if not chunk:
                raise _Dead
            data += chunk

    def _function(self) -> str:
        assert self._status_map is not None
        return self._qualified(FUNCTIONS[min(self._status_map[0], len(FUNCTIONS) - 1)])

    def _qualified(self, name: str) -> str:
        """``fmi2DoStep`` for an FMI function's name; what the worker was doing otherwise."""
        return name if not name or name[0] == "(" or " " in name else f"{self._prefix}{name}"

    def _fail(self, t: float | None, reason: str | None, kill: bool = False) -> None:
        assert self._status_map is not None  # requests are sent once the page is mapped
        function = self._function()
        instance, _ = SLOT.unpack_from(self._status_map, SLOT_OFFSET)
        ticks = None
        if self._batch is not None:  # the tick the worker was at
            start, dt, first = self._batch
            t = float(self._page_time[0])
            ticks = max(0, round((t - start) / dt) - first)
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
            self.name, function, t, reason, instance=self._instance(instance), ticks=ticks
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
    def _parameter_values(self, parameters: Mapping[str, float] | None, instance: int) -> list:
        """[value reference, function, C dtype, value] of each parameter to set, checked
        against the XML: a scalar parameter of a numeric type, the value of that type and
        within the declared range."""
        by_name = self._by_name
        params = []
        for name, value in (parameters or {}).items():
            v = by_name.get(name)
            if v is None:
                raise FMUError(f"{self._label(instance)}: no parameter {name!r} in the FMU")
            if v.causality == "structuralParameter":
                raise FMUError(
                    f"{self._label(instance)}: {name!r} is a structural parameter; "
                    f"array sizes keep their start values ({name} = {v.start})"
                )
            try:
                number = float(value)
            except (TypeError, ValueError):
                raise FMUError(
                    f"{self._label(instance)}: parameter {name!r} = {value!r}, expected a number"
                ) from None
            if v.causality == "input":
                self._hold_start(instance, v, value)
                continue
            problem = parameter_problem(v, number, self._fmi3)
            if problem is not None:
                raise FMUError(f"{self._label(instance)}: parameter {name!r} {problem}")
            kind = fmi_type_of(v, self._fmi3)
            assert kind is not None  # parameter_problem refuses the others
            exact = value if isinstance(value, int) and kind.integral else number
            params.append([int(v.valueReference), kind.function, kind.native,
                           check_value(exact, kind, name)])  # fmt: skip
        return params

    def _hold_start(self, k: int, v: Any, value: float) -> None:
        """The start value of the scalar input ``v`` of instance k: held from initialization on
        (the run sets it in initialization mode and every step after)."""
        try:
            column, slot, readers = self._io.start_slot(v, value)
        except FMUError as exc:
            raise FMUError(f"{self._label(k)}: input {v.name!r} {exc}") from None
        self._held[k, column] = slot
        for i, si in readers:
            self._inputs[k, i] = si

    def _instantiate(self, start_time: float, params: list, stop_time: float | None) -> np.ndarray:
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
            "inputs": self._io.inputs.groups(),
            "outputs": self._io.outputs.groups(),
            "n_in": self._io.inputs.size,
            "n_out": self._io.outputs.size,
            "batch_rows": self.batch_rows,
        }
        self._page_in_slots[:] = self._held
        reply = self._request(b"I" + json.dumps(request).encode(), start_time, self.timeout)
        self._instantiated = True
        return self._outputs(reply, start_time)

    def _check_step(self, t: float, dt: float) -> None:
        if not self._instantiated:
            raise FMUError(f"FMU {self.name}: step() before instantiate()")
        if not (dt > 0 and math.isfinite(dt) and math.isfinite(t)):
            raise FMUError(f"FMU {self.name}: step(t={t!r}, dt={dt!r}); expected finite t, dt > 0")

    def _check_finite_inputs(self, u: np.ndarray) -> None:
        """``u`` (count, n_inputs) must be finite, and of its variables' types (whole numbers
        within range, Booleans 0 or 1); the error names instance and input."""
        problem = self._io.input_problem(u)
        if problem is not None:
            raise FMUError(f"{self._label(problem[0])}: {problem[2]}")

    def _not_finite_input(self, k: int, i: int, value: float) -> NoReturn:
        raise FMUError(f"{self._label(k)}: {self._io.not_finite_input(i, value)}")

    def _exchange(self, t: float, dt: float) -> np.ndarray:
        """One tick: the held inputs of all instances out, all outputs (count, n_outputs) back."""
        self._send_inputs(t, dt)
        return self._step_outputs(t, dt)

    def _send_inputs(self, t: float, dt: float) -> None:
        self._page_time[:] = (t, dt)
        self._page_in_slots[:] = self._held
        self._send(b"S", t)

    def _hold(self, u: np.ndarray) -> None:
        """Hold the checked inputs ``u`` (count, n_inputs), SI, from the next tick on."""
        self._held = self._io.input_slots(u, self._inputs, self._held)
        self._inputs = u

    def _step_outputs(self, t: float, dt: float, received: bytes = b"") -> np.ndarray:
        return self._outputs(self._reply(t, self.timeout, received), t + dt)

    def _outputs(self, reply: bytes, t: float) -> np.ndarray:
        """The outputs (count, n_outputs), SI, the ``K`` reply left in the shared page."""
        if reply != b"K":
            self._fail(t, "malformed reply from the worker; the worker was killed", kill=True)
        # copied once: the worker can still write to the page
        self.output_slots = self._page_out_slots.copy()
        return self._signals(self.output_slots, t)

    def _signals(self, slots: np.ndarray, t: float) -> np.ndarray:
        """The output signals (..., count, n_outputs), SI, of output slots (..., count, n_out);
        a non-finite value is an error at ``t``."""
        y = self._io.values(slots)
        if not np.isfinite(y).all():
            k, i = (int(j) for j in np.argwhere(~np.isfinite(y.reshape(-1, y.shape[-1])))[0])
            self._not_finite_output(k % self.count, i, float(y.reshape(-1, y.shape[-1])[k, i]),
                                    t)  # fmt: skip
        return y

    def exact_outputs(self, slots: np.ndarray) -> dict[str, np.ndarray]:
        """The integer and Boolean outputs of output slots, exactly, by name."""
        return self._io.exact(slots)

    def _not_finite_output(self, k: int, i: int, value: float, t: float) -> NoReturn:
        self._failed = FMURunError(
            self.name,
            f"{self._prefix}Get{self._io.getter(i)}",
            t,
            f"output {self.output_names[i]!r} = {value!r} is not finite",
            instance=self._instance(k),
        )
        raise self._failed

    def run_batch(
        self, start: float, dt: float, first: int, ticks: int, inputs: np.ndarray | None = None
    ) -> np.ndarray:
        """Ticks ``first`` .. ``first + ticks - 1`` from ``start`` (tick j from start + j*dt)
        in one request, with ``inputs`` (ticks, count, n_inputs), SI, or the held ones; their
        output slots (ticks, count, n_out) (:meth:`signals` gives the outputs). ``ticks`` is
        at most ``batch_rows``, which the page's batch region (at most :data:`BATCH_BYTES`)
        may make less than asked for. A failure raises ``FMURunError`` with ``ticks`` the
        ticks completed and ``batch`` their output slots."""
        self._check_step(start + first * dt, dt)
        if not 0 < ticks <= self.batch_rows:
            raise FMUError(
                f"FMU {self.name}: a batch of {ticks} ticks, expected "
                f"1..{self.batch_rows} (batch_rows)"
            )
        if inputs is None:
            self._batch_in[:ticks] = self._held
        else:
            u = np.asarray(inputs, dtype=float)
            shape = (ticks, self.count, len(self.input_names))
            if u.shape != shape:
                raise FMUError(f"FMU {self.name}: batch inputs of shape {u.shape}, expected "
                               f"{shape}")  # fmt: skip
            for j in range(ticks):
                self._check_finite_inputs(u[j])
                self._hold(u[j])
                self._batch_in[j] = self._held
        self._batch = (float(start), float(dt), int(first))
        try:
            self._request(b"R" + BATCH.pack(start, dt, first, ticks), start + first * dt,
                          self.timeout)  # fmt: skip
        except FMURunError as exc:
            done = min(exc.ticks or 0, ticks)
            exc.batch = self._batch_out[:done].copy()  # type: ignore[attr-defined]
            raise
        finally:
            self._batch = None
        slots = self._batch_out[:ticks].copy()
        self._check_batch(slots, start, dt, first)
        return slots

    def signals(self, slots: np.ndarray) -> np.ndarray:
        """The outputs (..., n_outputs), SI, of output slots (..., n_out) of this FMU."""
        return self._signals(slots, math.nan)

    def _check_batch(self, slots: np.ndarray, start: float, dt: float, first: int) -> None:
        """Raise the non-finite-output error of the first bad tick of a batch (at its time),
        with the ticks before it kept in the error's ``batch``."""
        y = self._io.values(slots)
        bad = ~np.isfinite(y).all(axis=(1, 2))
        if not bad.any():
            return
        row = int(np.argmax(bad))
        k, i = (int(j) for j in np.argwhere(~np.isfinite(y[row]))[0])
        try:
            self._not_finite_output(k, i, float(y[row, k, i]), start + (first + row + 1) * dt)
        except FMURunError as exc:
            exc.ticks = row
            exc.batch = slots[:row]  # type: ignore[attr-defined]
            raise

    # -- end ----------------------------------------------------------------------------------
    def close(self) -> None:
        """End the instances as the FMI status allows, stop the worker, remove the folder."""
        proc = self._proc
        if proc is not None:
            try:
                if proc.poll() is None:
                    try:
                        sent = _time.monotonic()
                        write_all(self._cmd, HEADER.pack(1) + b"C")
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
            self._hold(u)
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
            self._hold(u)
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
        if not self.direct:
            raise FMUError(f"FMU {self.name}: compiled() needs float64 signals in page order "
                           "(see direct)")  # fmt: skip
        libc = ctypes.CDLL(None)
        fns = [address(getattr(libc, f)) for f in ("write", "poll", "read")]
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

"""The isolated runner's worker process (``python -m analysis.fmu.worker``): loads one FMU's
shared library and drives its instances as the caller's requests say (:mod:`analysis.fmu.protocol`).

Every call of an input or output is made with the function of its FMI type, on all the
variables of that type at once (:mod:`analysis.fmu.variables`); values the FMU takes as float64
are read and written in the shared page itself, the others are converted between the page's
slots and a buffer of their C type around each tick. A Co-Simulation tick runs as native code
(:mod:`analysis.fmu.tick`); a Model Exchange step is integrated by
:mod:`analysis.fmu.model_exchange`, which sets discrete inputs in event mode.
"""

from __future__ import annotations

import ctypes as ct
import json
import mmap
import os
import sys
import time as _time
from collections.abc import Sequence
from functools import partial
from typing import Any, NoReturn

import numpy as np

from analysis.fmu.model_exchange import ModelExchangeStepper, TerminateRequest
from analysis.fmu.protocol import (
    BATCH,
    CODE,
    DATA_OFFSET,
    FUNCTIONS,
    HEADER,
    SLOT,
    SLOT_OFFSET,
    STATUS,
    address,
    page_size,
    write_all,
)
from analysis.fmu.tick import CONTEXT, FLAGGED, GROUP, compile_tick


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


def _values_function(fmi3: bool, function: Any) -> Any:
    """A library's get or set function (instance, vr[], nvr, values[] (, nValues)), called with
    addresses (no argument conversion by ctypes on the way)."""
    extra = [ct.c_size_t] if fmi3 else []
    prototype = ct.CFUNCTYPE(ct.c_int, ct.c_void_p, ct.c_void_p, ct.c_size_t, ct.c_void_p, *extra)
    return prototype(address(function))


class _Call:
    """One set or get call of one FMI type on ``count`` instances: its function, value
    references, the page columns of its values and, unless the page itself is its buffer
    (float64 values in consecutive columns), a buffer of the type's C values."""

    def __init__(self, worker: _Worker, op: str, group: dict, page: np.ndarray) -> None:
        self.name = f"{op}{group['function']}"
        self.code = CODE[self.name]
        self.function = getattr(worker.fmu.dll, f"{worker.prefix}{self.name}")
        vrs = group["value_references"]
        self.vr = (ct.c_uint32 * len(vrs))(*vrs)
        self.columns = np.array(group["columns"], dtype=np.intp)
        self.discrete = bool(group["discrete"])
        self.page = page  # (count, n) int64 slots of this direction
        self.slot = np.dtype(group["slot"])
        n = len(self.columns)
        first = int(self.columns[0])
        self.direct = group["native"] == "f8" == group["slot"] and np.array_equal(
            self.columns, np.arange(first, first + n)
        )
        if self.direct:
            self.buffer = None
            self.base = page.ctypes.data + 8 * first
            self.stride = page.strides[0]
        else:
            self.buffer = np.zeros((page.shape[0], n), dtype=group["native"])
            self.base, self.stride = self.buffer.ctypes.data, self.buffer.strides[0]
        self.n_values = n
        self.raw = _values_function(worker.fmi3, self.function)
        self.tail = (n,) if worker.fmi3 else ()
        self.vr_address = address(self.vr)

    def context(self) -> list[int]:
        fields = {"function": address(self.function), "value_references": address(self.vr),
                  "n_references": len(self.vr), "values": self.base, "stride": self.stride,
                  "n_values": self.n_values, "code": self.code}  # fmt: skip
        return [fields[name] for name in GROUP]

    def to_buffer(self) -> None:
        """Set calls: the page's slots into the C buffer (all instances)."""
        if self.buffer is not None:
            self.buffer[:] = self.page.view(self.slot)[:, self.columns]

    def from_buffer(self) -> None:
        """Get calls: the C buffer into the page's slots (all instances)."""
        if self.buffer is not None:
            self.page.view(self.slot)[:, self.columns] = self.buffer

    def __call__(self, component: Any, k: int) -> int:
        return self.raw(component, self.vr_address, len(self.vr), self.base + k * self.stride,
                        *self.tail)  # fmt: skip


class _Worker:
    """Runs inside the worker process: the FMU's library loaded once, its instances driven by
    messages on a pipe. ``states[k]`` is new, ok, discard, error or fatal."""

    def __init__(self, page_fd: int) -> None:
        from fmpy.fmi1 import FMICallException

        self.fmi_error = FMICallException  # imported once: an import per call costs microseconds
        self.page_fd = page_fd  # sized by the caller before it sends O
        self.status: Any = None  # the shared page, whole, once mapped
        self.fmu: Any = None  # fmpy's FMU2Slave or FMU3Slave, once the library is loaded
        self.names: list[str] = []
        self.components: list = []
        self.states: list[str] = []
        self.keep: list = []  # the callbacks of each instance, alive as long as it is
        self.fatal = False  # after Fatal no call to any instance (FMI 2.0.4 §2.1.3)
        self.tick: Any = None  # the compiled Co-Simulation tick, once instantiated
        self.sets: list[_Call] = []
        self.gets: list[_Call] = []

    def begin(self, k: int) -> None:
        """Instance k starts a piece of work: the caller's timeout runs from now."""
        SLOT.pack_into(self.status, SLOT_OFFSET, k, _time.monotonic())
        if self.fmu is not None and k >= 0:
            self.fmu.component = self.components[k]  # for fmpy's methods that use it

    def call(self, k: int, function: str, fn, *args):
        """``fn(*args)`` for instance k, an fmpy method (which raises on a status worse than
        Warning); any failure becomes a ``_Failure`` naming the function."""
        self.status[0] = CODE[function]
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
        label = STATUS[status] if 0 <= status < len(STATUS) else str(status)
        self.states[k] = {2: "discard", 4: "fatal"}.get(status, "error")
        self.fatal = self.fatal or status == 4
        raise _Failure(k, function, status, f"returned {self.prefix}{label}") from None

    def open(self, request: dict) -> None:
        from fmpy.fmi2 import FMU2Model, FMU2Slave
        from fmpy.fmi3 import FMU3Model, FMU3Slave

        if self.status is None:
            self.status = mmap.mmap(self.page_fd, 0)
            os.close(self.page_fd)
        os.chdir(request["folder"])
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
        self.status[0] = CODE["loading the shared library"]
        try:
            self.fmu = cls(
                guid=request["guid"],
                unzipDirectory=request["folder"],
                modelIdentifier=request["model_identifier"],
                instanceName=self.names[0],
            )
        except Exception as exc:
            raise _Failure(-1, "loading the shared library", 3, str(exc)) from None

    def _page(self, request: dict) -> None:
        """Views of the shared page: t/dt, the tick's inputs and outputs, the batch region."""
        count = len(self.names)
        n_in, n_out, rows = request["n_in"], request["n_out"], request["batch_rows"]
        need = page_size(count, n_in, n_out, rows)
        if len(self.status) != need:
            reason = f"refused: a shared page of {len(self.status)} bytes, expected {need}"
            raise _Failure(-1, "Instantiate", 3, reason)
        slots = np.frombuffer(self.status, dtype=np.int64, offset=DATA_OFFSET)
        self.tdt = slots[:2].view(np.float64)
        at = 2
        self.page_in = slots[at : at + count * n_in].reshape(count, n_in)
        at += count * n_in
        self.page_out = slots[at : at + count * n_out].reshape(count, n_out)
        at += count * n_out
        self.batch_in = slots[at : at + rows * count * n_in].reshape(rows, count, n_in)
        at += rows * count * n_in
        self.batch_out = slots[at:].reshape(rows, count, n_out)

    def instantiate(self, request: dict) -> bytes:
        fmu = self.fmu
        if fmu is None or any(s != "new" for s in self.states):
            reason = "refused: the library is not loaded or the instances exist already"
            raise _Failure(-1, "Instantiate", 3, reason)
        self._page(request)
        t0, stop = request["start_time"], request["stop_time"]
        self.sets = [_Call(self, "Set", g, self.page_in) for g in request["inputs"]]
        self.gets = [_Call(self, "Get", g, self.page_out) for g in request["outputs"]]
        for k in range(len(self.names)):
            self.begin(k)
            fmu.instanceName = self.names[k]
            self.call(k, "Instantiate", fmu.instantiate)
            self.components[k] = fmu.component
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
            for vr, function, native, value in request["parameters"][k]:
                self.set_parameter(k, vr, function, native, value)
            self.set_inputs(k, discrete=None)
            self.call(k, "ExitInitializationMode", fmu.exitInitializationMode)
            if self.model_exchange:
                self.steppers[k] = stepper = ModelExchangeStepper(
                    fmu,
                    self.components[k],
                    fmi3=self.fmi3,
                    call=partial(self.call, k),
                    call_raw=partial(self.call_raw, k),
                    fail=partial(self._status_failure, k),
                    set_inputs=partial(self.set_inputs, k),
                    states=self.me_states,
                    event_indicators=self.me_indicators,
                    completed_integrator_step=self.me_completed,
                )
                self.model_exchange_call(k, stepper.start, t0)
            self.get_outputs(k)
        if self.model_exchange:
            self.inputs_set = self.page_in.copy()
            self.discrete_columns = np.zeros(self.page_in.shape[1], dtype=bool)
            for c in self.sets:
                self.discrete_columns[c.columns] = c.discrete
        else:
            self.compile_tick()
        return b"K"

    def set_parameter(self, k: int, vr: int, function: str, native: str, value) -> None:
        """One scalar parameter of any numeric type, with its type's set function."""
        name = f"Set{function}"
        values = np.array([value], dtype=native)
        raw = _values_function(self.fmi3, getattr(self.fmu.dll, f"{self.prefix}{name}"))
        vrs = (ct.c_uint32 * 1)(vr)
        args = (self.components[k], address(vrs), 1, values.ctypes.data) + (
            (1,) if self.fmi3 else ()
        )
        self.call_raw(k, name, raw, *args)

    def compile_tick(self) -> None:
        """The Co-Simulation tick of all instances as native code (:mod:`analysis.fmu.tick`)."""
        count = len(self.names)
        self.begin(-1)
        self.status[0] = CODE["(compiling the tick)"]
        try:
            self.tick = compile_tick(self.fmi3, len(self.sets), len(self.gets), SLOT_OFFSET,
                                     DATA_OFFSET)  # fmt: skip
        except Exception as exc:  # noqa: BLE001 - reported, the worker stays usable
            raise _Failure(-1, "(compiling the tick)", 3, str(exc)) from None
        self.tick_components = (ct.c_int64 * count)(*(int(c or 0) for c in self.components))
        self.tick_result = (ct.c_int32 * 3)()
        self.tick_flags = (ct.c_uint8 * 16)()
        fields = {
            "count": count,
            "do_step": address(getattr(self.fmu.dll, f"{self.prefix}DoStep")),
            "do_step_code": CODE["DoStep"],
            "components": address(self.tick_components),
            "page": ct.addressof(ct.c_char.from_buffer(self.status)),
            "clock_gettime": address(ct.CDLL(None).clock_gettime),
            "result": address(self.tick_result),
            "flags": address(self.tick_flags),
        }
        context = [fields[name] for name in CONTEXT]
        for c in (*self.sets, *self.gets):
            context += c.context()
        self.tick_context = (ct.c_int64 * len(context))(*context)
        self.converted_sets = [c for c in self.sets if c.buffer is not None]
        self.converted_gets = [c for c in self.gets if c.buffer is not None]

    def model_exchange_call(self, k: int, fn, *args) -> None:
        """A Model Exchange stepper's ``fn(*args)`` for instance k; a termination request
        ends the run like a discarded step."""
        try:
            fn(*args)
        except TerminateRequest as exc:
            self.states[k] = "discard"
            raise _Failure(k, exc.function, 0, str(exc), terminated=True,
                           last_successful_time=exc.t) from None  # fmt: skip

    def set_inputs(self, k: int, discrete: bool | None) -> None:
        """Set instance k's inputs from the page: the discrete ones (``discrete`` True), the
        continuous ones (False) or all (None)."""
        for c in self.sets:
            if discrete is None or c.discrete == discrete:
                c.to_buffer()
                self.call_raw(k, c.name, c, self.components[k], k)

    def get_outputs(self, k: int) -> None:
        for c in self.gets:
            self.call_raw(k, c.name, c, self.components[k], k)
            c.from_buffer()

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
            for c in self.converted_sets:
                c.to_buffer()
            code = self.tick(self.tick_context)
            if code:
                self.tick_failure(code)
            for c in self.converted_gets:
                c.from_buffer()
            return b"K"
        t, dt = self.tdt
        changed = self.page_in != self.inputs_set
        for k, stepper in enumerate(self.steppers):
            assert stepper is not None  # Model Exchange: every instance has one
            self.begin(k)
            discrete = bool(changed[k, self.discrete_columns].any())
            continuous = bool(changed[k, ~self.discrete_columns].any())
            self.model_exchange_call(k, stepper.step, float(t), float(dt), discrete, continuous)
            self.inputs_set[k] = self.page_in[k]
            self.get_outputs(k)
        return b"K"

    def batch(self, request: bytes) -> bytes:
        """Ticks ``first`` .. ``first + rows - 1`` (:data:`BATCH`), their inputs and outputs
        in the page's batch region; a failure says how many ticks were completed."""
        start, dt, first, rows = BATCH.unpack(request)
        if not 0 < rows <= len(self.batch_in):
            raise _Failure(-1, "DoStep", 3, f"refused: a batch of {rows} ticks")
        for j in range(rows):
            self.tdt[0], self.tdt[1] = start + (first + j) * dt, dt
            self.page_in[:] = self.batch_in[j]
            try:
                self.step()
            except _Failure as exc:
                exc.payload["ticks"] = j
                raise
            self.batch_out[j] = self.page_out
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
        return bool(flags[1]), bool(flags[2]), ct.c_double.from_buffer(flags, 8).value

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
            self.status[0] = CODE["FreeInstance"]
            if self.fmi3:
                fmu.fmi3FreeInstance(self.components[k])
            else:
                fmu.fmi2FreeInstance(self.components[k])
            self.states[k] = "new"
            self.components[k] = None
        self.fmu = None


def _limit_memory(memory_limit: int) -> None:
    """Cap the address space at what the worker uses now plus ``memory_limit`` bytes."""
    import resource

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


def _serve(cmd_fd: int, reply_fd: int, page_fd: int, memory_limit: int) -> None:
    import resource

    resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
    import fmpy.fmi2  # noqa: F401  (imported before the address-space cap)
    import fmpy.fmi3  # noqa: F401
    import fmpy.sundials  # noqa: F401  (Model Exchange's solver)
    import llvmlite.binding  # noqa: F401  (the tick's compiler: not the FMU's memory)

    if memory_limit > 0:
        _limit_memory(memory_limit)
    worker = _Worker(page_fd)
    pending = b""

    def read_message() -> bytes:
        nonlocal pending
        while True:
            if len(pending) >= HEADER.size:
                end = HEADER.size + HEADER.unpack_from(pending)[0]
                if len(pending) >= end:
                    message, pending = pending[HEADER.size : end], pending[end:]
                    return message
            chunk = os.read(cmd_fd, 1 << 16)
            if not chunk:
                raise EOFError
            pending += chunk

    def send(payload: bytes) -> None:
        write_all(reply_fd, HEADER.pack(len(payload)) + payload)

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
            elif op == b"R":
                send(worker.batch(message[1:]))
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
        print("usage: python -m analysis.fmu.worker CMD_FD REPLY_FD PAGE_FD MEMORY_LIMIT",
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

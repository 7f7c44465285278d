"""The protocol between the isolated runner's caller and its worker process.

Two private pipes carry length-prefixed messages (a little-endian uint32 length, then the
message); one shared page (a sealed memfd) carries the numbers. Requests: ``O`` + JSON (load the
library), ``I`` + JSON (instantiate and initialize), ``S`` (one tick: t, dt and the inputs are
in the page), ``R`` + :data:`BATCH` (many ticks: their inputs and outputs in the page's batch
region), ``C`` (close). Replies: ``K`` (done; the outputs are in the page) or ``E`` + JSON (the
failure: function, status, reason, instance, and for a batch the ticks completed).

The page: byte 0 the code (:data:`FUNCTIONS`) of the FMI function being called; at
:data:`SLOT_OFFSET` the instance being worked on (-1: none) and the monotonic time its current
work began (the per-call timeout runs from there); from :data:`DATA_OFFSET` the slots of t, dt,
the inputs (count, n_in) and the outputs (count, n_out) of a tick, then the batch region
(rows, count, n_in) and (rows, count, n_out). A value slot is 8 bytes
(:mod:`analysis.fmu.variables`).
"""

from __future__ import annotations

import os
import struct
from typing import Any

from analysis.errors import FMUError
from analysis.fmu.variables import FMI2_TYPES, FMI3_TYPES

# Function codes written by the worker into the shared status page before each FMI call.
FUNCTIONS = (
    "(starting worker)",
    "loading the shared library",
    "Instantiate",
    "SetupExperiment",
    "EnterInitializationMode",
    "ExitInitializationMode",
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
    *sorted(
        {
            f"{op}{t.function}"
            for t in (*FMI2_TYPES.values(), *FMI3_TYPES.values())
            for op in ("Set", "Get")
        }
    ),
)
CODE = {name: i for i, name in enumerate(FUNCTIONS)}
STATUS = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")
HEADER = struct.Struct("<I")
MAX_REPLY = 1 << 20
SLOT = struct.Struct("<id")
SLOT_OFFSET = 4
DATA_OFFSET = 64
BATCH = struct.Struct("<ddqq")
"""A batch request after its ``R``: start time, dt, the index of its first tick, its ticks; tick
j runs from start + (first + j) * dt."""
STEP_REQUEST = HEADER.pack(1) + b"S"
"""A tick's whole request, once t, dt and the inputs are in the shared page."""
STEP_REPLY = HEADER.pack(1) + b"K"
"""A tick's whole reply, once the outputs are in the shared page."""
# What the compiled tick of FMUInstances.compiled hands back to FMUInstances.finish_compiled:
ISOLATED_INPUT = 1  # a non-finite input: nothing was sent
ISOLATED_SEND = 2  # the request was not written whole
ISOLATED_REPLY = 3  # no whole STEP_REPLY within the timeout (or poll was interrupted)
ISOLATED_OUTPUT = 4  # a non-finite output


def page_size(count: int, n_in: int, n_out: int, batch_rows: int) -> int:
    """Bytes of the shared page of ``count`` instances (module docstring)."""
    return DATA_OFFSET + 8 * (2 + (1 + batch_rows) * count * (n_in + n_out))


def write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view) :]


def address(x: Any) -> int:
    """The address of a ctypes function or buffer (0 for NULL)."""
    import ctypes

    return ctypes.cast(x, ctypes.c_void_p).value or 0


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
        ticks: int | None = None,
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
        self.ticks = ticks  # of a batch: the ticks completed before the failure

    def __reduce__(self) -> tuple[Any, ...]:
        kwargs = {
            "instance": self.instance,
            "status": self.status,
            "terminated": self.terminated,
            "last_successful_time": self.last_successful_time,
            "ticks": self.ticks,
        }
        args = (self.fmu, self.function, self.time, self.reason)
        return _rebuild, (type(self), args, kwargs), self.__dict__.copy()

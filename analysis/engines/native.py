"""Compiled-code helpers of the engines: C calls by function address (the FMI 2.0 functions
the co-simulation master calls every tick, FMI 2.0.4 Secs. 2.1.7 and 4.2.2, the POSIX read,
write and poll of the isolated runner's pipes, a monotonic clock, and a plant step written in
Python behind a C callback), so that the tick loop runs without returning to Python.

The addresses are plain integers taken with ctypes from the loaded library; the compiled
functions stay cacheable because no address is baked into them.
"""

from __future__ import annotations

import ctypes
import time
from collections.abc import Callable
from typing import Any

from llvmlite import ir
from numba import types
from numba.extending import intrinsic, overload

_VOID_P = ir.IntType(8).as_pointer()
_I32 = ir.IntType(32)
_I64 = ir.IntType(64)
_F64 = ir.DoubleType()


def address(function: Any) -> int:
    """The address of a ctypes function (a loaded library's symbol)."""
    return int(ctypes.cast(function, ctypes.c_void_p).value or 0)


def _call(builder, fn, argtypes, args, ret=_I32):
    fnty = ir.FunctionType(ret, argtypes)
    return builder.call(builder.inttoptr(fn, fnty.as_pointer()), args)


@intrinsic
def fmi2_real_array(typingctx, fn, component, vr, nvr, values):
    """fmi2SetReal / fmi2GetReal(component, vr[], nvr, values[]) at address ``fn``; ``vr`` and
    ``values`` are addresses of uint32 and float64 buffers. Returns the fmi2Status."""
    sig = types.int32(types.intp, types.intp, types.intp, types.intp, types.intp)

    def codegen(context, builder, signature, args):
        fn, c, vr, n, val = args
        ptrs = [builder.inttoptr(a, _VOID_P) for a in (c, vr, val)]
        return _call(builder, fn, [_VOID_P, _VOID_P, _I64, _VOID_P],
                     [ptrs[0], ptrs[1], n, ptrs[2]])  # fmt: skip

    return sig, codegen


@intrinsic
def fmi2_do_step(typingctx, fn, component, t, h):
    """fmi2DoStep(component, t, h, noSetFMUStatePriorToCurrentPoint = fmi2True) at ``fn``."""
    sig = types.int32(types.intp, types.intp, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        fn, c, t, h = args
        return _call(builder, fn, [_VOID_P, _F64, _F64, _I32],
                     [builder.inttoptr(c, _VOID_P), t, h, ir.Constant(_I32, 1)])  # fmt: skip

    return sig, codegen


@intrinsic
def clock_gettime(typingctx, fn, clock, timespec):
    """clock_gettime(clock, timespec) at ``fn`` (POSIX); ``timespec`` is the address of two
    int64 (seconds, nanoseconds)."""
    sig = types.int32(types.intp, types.int32, types.intp)

    def codegen(context, builder, signature, args):
        fn, clk, ts = args
        return _call(builder, fn, [_I32, _VOID_P], [clk, builder.inttoptr(ts, _VOID_P)])

    return sig, codegen


@intrinsic
def transfer(typingctx, fn, fd, buffer, size):
    """read(fd, buffer, size) or write(fd, buffer, size) at ``fn`` (POSIX); ``buffer`` is an
    address. Returns the byte count, -1 on error."""
    sig = types.int64(types.intp, types.intp, types.intp, types.intp)

    def codegen(context, builder, signature, args):
        fn, fd, buf, n = args
        fd, buf = builder.trunc(fd, _I32), builder.inttoptr(buf, _VOID_P)
        return _call(builder, fn, [_I32, _VOID_P, _I64], [fd, buf, n], _I64)

    return sig, codegen


@intrinsic
def poll(typingctx, fn, fds, count, timeout_ms):
    """poll(fds, count, timeout_ms) at ``fn`` (POSIX); ``fds`` is the address of ``count``
    struct pollfd (int fd; short events, revents). Returns the ready count, 0 on timeout."""
    sig = types.int32(types.intp, types.intp, types.intp, types.intp)

    def codegen(context, builder, signature, args):
        fn, fds, n, ms = args
        return _call(builder, fn, [_VOID_P, _I64, _I32],
                     [builder.inttoptr(fds, _VOID_P), n, builder.trunc(ms, _I32)])  # fmt: skip

    return sig, codegen


POLLIN = 1
"""poll(2)'s event: data to read."""

CLOCK_MONOTONIC = 1
"""Linux's CLOCK_MONOTONIC."""


def monotonic(clock: tuple[int, Any]) -> float:
    """Seconds on a monotonic clock; compiled, clock_gettime at ``clock`` = (its address
    (:func:`clock_address`), an int64 (2,) buffer)."""
    return time.perf_counter()


@overload(monotonic)
def _monotonic_compiled(clock):  # pragma: no cover - compiled
    def impl(clock):
        clock_gettime(clock[0], CLOCK_MONOTONIC, clock[1].ctypes.data)
        return clock[1][0] + 1e-9 * clock[1][1]

    return impl


def plant_callback(step: Callable[[float], int]) -> Any:
    """``step(t) -> status`` as a C function ``int (*)(double)``; keep the returned object alive
    while its address (:func:`address`) is in use."""
    return _PLANT_STEP(step)


_PLANT_STEP = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_double)


def call_plant(fn: int, t: float) -> int:
    """The plant step at address ``fn`` (:func:`plant_callback`) for [t, t + dt); its status."""
    return int(ctypes.cast(fn, _PLANT_STEP)(t))


@intrinsic
def _call_plant(typingctx, fn, t):
    sig = types.int32(types.intp, types.float64)

    def codegen(context, builder, signature, args):
        return _call(builder, args[0], [_F64], [args[1]])

    return sig, codegen


@overload(call_plant)
def _call_plant_compiled(fn, t):  # pragma: no cover - compiled
    def impl(fn, t):
        return _call_plant(fn, t)

    return impl


def clock_address() -> int:
    """The address of the C library's clock_gettime."""
    return address(ctypes.CDLL(None).clock_gettime)

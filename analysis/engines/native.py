"""Compiled-code helpers of the engines: C calls by function address (the FMI 2.0 functions
the co-simulation master calls every tick, FMI 2.0.4 Secs. 2.1.7 and 4.2.2, and a monotonic
clock), so that the whole tick loop of a trusted in-process FMU runs without returning to
Python.

The addresses are plain integers taken with ctypes from the loaded library; the compiled
functions stay cacheable because no address is baked into them.
"""

from __future__ import annotations

import ctypes
import time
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


def clock_address() -> int:
    """The address of the C library's clock_gettime."""
    return address(ctypes.CDLL(None).clock_gettime)

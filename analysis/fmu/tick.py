"""The isolated worker's tick as native code: for every Co-Simulation instance in turn the
set calls of its inputs (one per FMI type: fmi2SetReal, fmi3SetInt32, ...), DoStep, then the get
calls of its outputs (FMI 2.0.4 Secs. 2.1.7, 4.2.2; FMI 3.0 Secs. 2.2.6, 4.2.1), with the
function code and the instance's start time written into the shared page before each call, as
the worker's Python calls do. Compiled once per worker with llvmlite's JIT (no interpreter per
tick, and no numba start-up in the worker).

The compiled function is ``int tick(int64 *context)``; :data:`CONTEXT` names the context's
fields, followed by :data:`GROUP`'s fields for each set call, then for each get call. A call's
values for instance k start at ``values + k * stride`` (bytes). It returns 0 when every call
returned OK or Warning; otherwise it stops at the first call that did not, writes (instance,
function code, status) to the result buffer and returns :data:`FAILED`; an FMI 3.0 step that
asks to terminate or returns early gives :data:`FLAGGED`, its doStep outputs left in the flags
buffer (event handling, terminate, early return as bytes; the last successful time as a
float64 at byte 8).
"""

from __future__ import annotations

import ctypes
from typing import Any

CONTEXT = (
    "count", "do_step", "do_step_code", "components", "page", "clock_gettime", "result", "flags",
)  # fmt: skip
"""The int64 fields of the context: the instance count, doStep's address and function code, then
buffer addresses (the components as an int64 array of instance addresses; the page as the shared
page's first byte)."""
GROUP = ("function", "value_references", "n_references", "values", "stride", "n_values", "code")
"""The int64 fields of one set or get call: its address, the value references and their count,
the values of instance 0, the bytes from one instance's values to the next, the number of values
(FMI 3.0 nValues: array elements included) and the function code written to the page."""
FAILED = 1
FLAGGED = 2
CLOCK_MONOTONIC = 1  # Linux; the clock of Python's time.monotonic


def compile_tick(fmi3: bool, n_set: int, n_get: int, slot_offset: int, data_offset: int) -> Any:
    """The tick for FMI 3.0 (``fmi3``) or 2.0 instances with ``n_set`` set calls and ``n_get``
    get calls, as a ctypes function of one argument (the context's address). Keep the returned
    object alive while the function is in use."""
    import llvmlite.binding as llvm

    llvm.initialize_native_target()
    llvm.initialize_native_asmprinter()
    module = llvm.parse_assembly(str(_module(fmi3, n_set, n_get, slot_offset, data_offset)))
    module.verify()
    machine = llvm.Target.from_default_triple().create_target_machine(opt=2)
    engine = llvm.create_mcjit_compiler(module, machine)
    engine.finalize_object()
    function = ctypes.CFUNCTYPE(ctypes.c_int32, ctypes.c_void_p)(
        engine.get_function_address("tick")
    )
    function.engine = engine  # type: ignore[attr-defined]  # the code lives with its engine
    return function


def _module(fmi3: bool, n_set: int, n_get: int, slot_offset: int, data_offset: int):
    from llvmlite import ir

    i8, i32, i64, f64 = ir.IntType(8), ir.IntType(32), ir.IntType(64), ir.DoubleType()
    p8, p32, p64, pf = i8.as_pointer(), i32.as_pointer(), i64.as_pointer(), f64.as_pointer()
    module = ir.Module(name="fleetcert_tick")
    module.triple = ""
    fn = ir.Function(module, ir.FunctionType(i32, [p64]), name="tick")
    b = ir.IRBuilder(fn.append_basic_block("entry"))

    def load(j: int) -> ir.Value:
        return b.load(b.gep(fn.args[0], [ir.Constant(i32, j)]))

    field = {name: load(j) for j, name in enumerate(CONTEXT)}
    groups = [{name: load(len(CONTEXT) + len(GROUP) * g + j) for j, name in enumerate(GROUP)}
              for g in range(n_set + n_get)]  # fmt: skip

    def ptr(value: ir.Value, ty: ir.Type) -> ir.Value:
        return b.inttoptr(value, ty)

    array_type = ir.FunctionType(i32, [p8, p32, i64, p8] + ([i64] if fmi3 else []))
    step_args = [p8, f64, f64, i8, p8, p8, p8, pf] if fmi3 else [p8, f64, f64, i32]
    step_fn = ptr(field["do_step"], ir.FunctionType(i32, step_args).as_pointer())
    clock = ptr(field["clock_gettime"], ir.FunctionType(i32, [i32, p64]).as_pointer())
    page, components = ptr(field["page"], p8), ptr(field["components"], p64)
    result, flags = ptr(field["result"], p32), ptr(field["flags"], p8)
    data = b.bitcast(b.gep(page, [ir.Constant(i64, data_offset)]), pf)
    t, dt = b.load(data), b.load(b.gep(data, [ir.Constant(i64, 1)]))
    slot_k = b.bitcast(b.gep(page, [ir.Constant(i64, slot_offset)]), p32)
    slot_began = b.bitcast(b.gep(page, [ir.Constant(i64, slot_offset + 4)]), pf)
    timespec = b.alloca(i64, 2)

    loop, body, done = (fn.append_basic_block(n) for n in ("loop", "body", "done"))
    entry = b.block
    b.branch(loop)
    b.position_at_end(loop)
    k = b.phi(i64)
    k.add_incoming(ir.Constant(i64, 0), entry)
    b.cbranch(b.icmp_signed("<", k, field["count"]), body, done)
    b.position_at_end(done)
    b.ret(ir.Constant(i32, 0))

    b.position_at_end(body)
    component = b.inttoptr(b.load(b.gep(components, [k])), p8)
    # the instance's work begins: the caller's per-instance timeout runs from now
    b.call(clock, [ir.Constant(i32, CLOCK_MONOTONIC), timespec])
    seconds = b.sitofp(b.load(timespec), f64)
    nanoseconds = b.sitofp(b.load(b.gep(timespec, [ir.Constant(i64, 1)])), f64)
    b.store(b.trunc(k, i32), slot_k)
    b.store(b.fadd(seconds, b.fmul(nanoseconds, ir.Constant(f64, 1e-9))), slot_began)

    def checked(name: str, code: ir.Value, call: ir.Value) -> None:
        """Stop at a status worse than Warning: (k, code, status) to the result buffer."""
        bad, ok = fn.append_basic_block(f"{name}_failed"), fn.append_basic_block(f"{name}_ok")
        b.cbranch(b.icmp_signed(">", call, ir.Constant(i32, 1)), bad, ok)
        b.position_at_end(bad)
        for j, value in enumerate((b.trunc(k, i32), code, call)):
            b.store(value, b.gep(result, [ir.Constant(i32, j)]))
        b.ret(ir.Constant(i32, FAILED))
        b.position_at_end(ok)

    def array_call(g: int) -> None:
        group = groups[g]
        b.store(b.trunc(group["code"], i8), page)
        values = b.gep(ptr(group["values"], p8), [b.mul(k, group["stride"])])
        args = [component, ptr(group["value_references"], p32), group["n_references"], values]
        call = b.call(ptr(group["function"], array_type.as_pointer()),
                      args + ([group["n_values"]] if fmi3 else []))  # fmt: skip
        checked(f"group{g}", b.trunc(group["code"], i32), call)

    for g in range(n_set):
        array_call(g)
    step_code = field["do_step_code"]
    b.store(b.trunc(step_code, i8), page)
    if fmi3:
        outs = [flags, b.gep(flags, [ir.Constant(i64, 1)]), b.gep(flags, [ir.Constant(i64, 2)]),
                b.bitcast(b.gep(flags, [ir.Constant(i64, 8)]), pf)]  # fmt: skip
        checked("step", b.trunc(step_code, i32),
                b.call(step_fn, [component, t, dt, ir.Constant(i8, 1), *outs]))  # fmt: skip
        stop = b.or_(b.load(outs[1]), b.load(outs[2]))
        flagged, go_on = fn.append_basic_block("flagged"), fn.append_basic_block("go_on")
        b.cbranch(b.icmp_unsigned("!=", stop, ir.Constant(i8, 0)), flagged, go_on)
        b.position_at_end(flagged)
        b.store(b.trunc(k, i32), result)
        b.ret(ir.Constant(i32, FLAGGED))
        b.position_at_end(go_on)
    else:
        checked("step", b.trunc(step_code, i32),
                b.call(step_fn, [component, t, dt, ir.Constant(i32, 1)]))  # fmt: skip
    for g in range(n_set, n_set + n_get):
        array_call(g)
    k.add_incoming(b.add(k, ir.Constant(i64, 1)), b.block)
    b.branch(loop)
    return module

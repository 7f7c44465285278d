"""A conformance set of small FMUs (FMI 2.0 and FMI 3.0) for testing an FMU runner.

Every FMU offers both ModelExchange and CoSimulation in one modelDescription.xml; its shared
library is compiled with gcc from an own generic FMI layer (tests/conformance_models/
fmi_layer2.c or fmi_layer3.c, which share layer_common.h) and one model file (<model>.c) per
model.  The variables of a model are declared here, once: this module generates the
modelDescription.xml and the C header vars.h (struct Vars, the table of value references, start
values, states) from the same table.

Models and value references (FMI 3.0 declares ``time``, causality independent, as vr 0):

Decay       k 1 (fixed parameter, 1.0), x0 2 (fixed parameter, 1.0), u 3 (continuous input, 0.0),
            x 4 (state, output), der(x) 5 (local).  der(x) = -k*x + u, x(t0) = x0.
Clock       x 1 (state, output), y 2 (output, y = 2*x), der(x) 3.  der(x) = 1, x(t0) = t0;
            DefaultExperiment startTime 2.5 (option ``start_time``), stopTime startTime + 2.5.
Arrays      FMI 3.0: n 1 (UInt64 structural parameter, 3), u 2 (input [n], "1 2 3"),
            gain 3 (fixed parameter [3], "1 2 3"), y 4 (output [n], gain*u), s 5 (output, sum y),
            M 6 (output [2, 2] row-major, [[t, 1], [2, 3]]), iy 7 (Int32 discrete output [2],
            [1, 2]), xs 8 (state output [2], "1 2", der(xs) = -xs), der(xs) 9 (local [2]).
            FMI 2.0 (scalarized, structured names): u[1..3] 1-3, gain[1..3] 4-6, y[1..3] 7-9,
            s 10, M[1,1] M[1,2] M[2,1] M[2,2] 11-14, iy[1..2] 15-16 (Integer), xs[1..2] 17-18,
            der(xs[1..2]) 19-20.
Types       FMI 3.0: inputs u_f32 1, u_f64 2 (continuous), u_i8 3, u_u8 4, u_i16 5, u_u16 6,
            u_i32 7, u_u32 8, u_i64 9, u_u64 10, u_bool 11, u_str 12, u_bin 13 (discrete); the
            output y_<t> of each has vr + 100 (101 ... 113).  FMI 2.0: u_real 1, u_int 2,
            u_bool 3, u_str 4, outputs y_real 101, y_int 102, y_bool 103, y_str 104.
            Numbers y = u + 1 (Float32 y = 2*u), Boolean y = not u, String "echo:" + u, Binary
            reversed bytes (see TYPES_START and types_outputs()).
Discrete    k 1 (Integer / Int32 discrete input, 1), level 2 (Real / Float64 discrete input,
            0.5), x 3 (state, output), k_seen 4 (Integer / Int32 discrete output), der(x) 5.
            der(x) = k*level, x(t0) = 0.
Events      g 1 (9.81), e 2 (0.7), h0 3 (1.0) fixed parameters, h 4, v 5 (states, outputs),
            bounces 6, ticks 7 (Integer / Int32 discrete outputs), der(h) 8, der(v) 9, z 10
            (local event indicator: z = h in flight, 1 once the ball rests).  Time events at
            t0 + 0.25*n, n >= 1.
Scheduled   FMI 3.0 only: offers only ScheduledExecution (time 0, an output x 1); any library.

Refused calls (fmiError and a message through the logger, category "logStatusError"; the
instance stays usable): unknown value reference ("<fn>: unknown value reference <vr>"), the
wrong type ("<fn>: variable <name> (vr <vr>) is of type Int32, not Float64"), a fixed
parameter set after initialization ("... fixed parameter k (vr 1) may be set only before or
during initialization (step mode)"), a discrete input set in ME continuous-time mode ("...
discrete input k (vr 1) may be set only in initialization or event mode (continuous-time
mode)"), outputs and locals ("output x (vr 4) cannot be set"), a structural parameter outside
configuration mode, a count nValues that does not match the element counts ("<fn>: nValues = 2
does not match the 3 values of the 1 requested variables"), and ME/CS functions called in the
wrong mode ("<fn>: not allowed in <mode> mode").  LOG_MESSAGES lists the fixed parts.
"""

from __future__ import annotations

import math
import shutil
import subprocess
import uuid
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np
from fmpy import platform, platform_tuple, sharedLibraryExtension

SOURCES = Path(__file__).parent / "conformance_models"

MODELS = ("Decay", "Clock", "Arrays", "Types", "Discrete", "Events", "Scheduled")
VERSIONS = ("2.0", "3.0")

LOG_MESSAGES = {
    "unknown": "unknown value reference",
    "type": "is of type",
    "fixed": "may be set only before or during initialization",
    "discrete": "may be set only in initialization or event mode",
    "output": "cannot be set",
    "structural": "may be set only in configuration mode",
    "nvalues": "does not match the",
    "mode": "not allowed in",
}

TICK = 0.25
REST_SPEED = 0.5

# C storage of each type (Bool, Str, Bin: see model.h)
C_TYPES = {
    "Float64": "double",
    "Float32": "float",
    "Int8": "int8_t",
    "UInt8": "uint8_t",
    "Int16": "int16_t",
    "UInt16": "uint16_t",
    "Int32": "int32_t",
    "UInt32": "uint32_t",
    "Int64": "int64_t",
    "UInt64": "uint64_t",
    "Boolean": "Bool",
    "String": "Str",
    "Binary": "Bin",
}
C_TAGS = {
    "Float64": "T_F64",
    "Float32": "T_F32",
    "Int8": "T_I8",
    "UInt8": "T_U8",
    "Int16": "T_I16",
    "UInt16": "T_U16",
    "Int32": "T_I32",
    "UInt32": "T_U32",
    "Int64": "T_I64",
    "UInt64": "T_U64",
    "Boolean": "T_BOOL",
    "String": "T_STR",
    "Binary": "T_BIN",
}
FMI2_TYPES = {"Float64": "Real", "Int32": "Integer", "Boolean": "Boolean", "String": "String"}


@dataclass
class Var:
    """One model variable (for FMI 2.0 ``type`` is the FMI 3.0 name: Float64 = Real etc.).

    ``member`` is the member of struct Vars (default: the name), ``index`` the element of an
    array member that a scalarized FMI 2.0 variable is; ``dims`` the FMI 3.0 dimensions, each an
    int (``<Dimension start>``) or ``"vr:<n>"`` (``<Dimension valueReference>``, then ``size``
    elements); ``derivative`` the value reference of the state of a derivative."""

    name: str
    vr: int
    type: str
    causality: str
    variability: str
    initial: str | None = None
    start: object = None
    member: str | None = None
    index: int | None = None
    dims: tuple = ()
    size: int | None = None
    derivative: int | None = None

    @property
    def c_member(self) -> str:
        return self.member or self.name

    @property
    def count(self) -> int:
        if not self.dims:
            return 1
        return self.size or math.prod(d for d in self.dims if isinstance(d, int))


@dataclass
class Spec:
    model: str
    version: str
    variables: list[Var]
    experiment: tuple[float, float, float]  # startTime, stopTime - startTime, stepSize
    nz: int = 0
    private: str = ""
    structured: bool = False
    interfaces: tuple[str, ...] = ("ModelExchange", "CoSimulation")
    source: str = ""
    structural_checks: dict[int, str] = field(default_factory=dict)


def _time() -> Var:
    return Var("time", 0, "Float64", "independent", "continuous", member="time")


def _fixed(name, vr, start, type_="Float64", **kw) -> Var:
    return Var(name, vr, type_, "parameter", "fixed", "exact", start, **kw)


def _parameters(starts: dict[str, float]) -> list[Var]:
    """Fixed Float64 parameters (name: start value) with the value references 1, 2, ..."""
    return [_fixed(name, vr, start) for vr, (name, start) in enumerate(starts.items(), 1)]


def _output(name, vr, type_="Float64", variability="continuous", **kw) -> Var:
    return Var(name, vr, type_, "output", variability, "calculated", **kw)


def _local(name, vr, member, **kw) -> Var:
    return Var(name, vr, "Float64", "local", "continuous", "calculated", member=member, **kw)


def _input(name, vr, start, type_="Float64", variability="continuous", **kw) -> Var:
    return Var(name, vr, type_, "input", variability, None, start, **kw)


TYPES_START = {
    "f32": ("Float32", 0.5),
    "f64": ("Float64", 0.25),
    "i8": ("Int8", -5),
    "u8": ("UInt8", 200),
    "i16": ("Int16", -300),
    "u16": ("UInt16", 60000),
    "i32": ("Int32", -70000),
    "u32": ("UInt32", 4000000000),
    "i64": ("Int64", -4611686018427387904),
    "u64": ("UInt64", 18446744073709551614),
    "bool": ("Boolean", True),
    "str": ("String", "abc"),
    "bin": ("Binary", bytes.fromhex("0a0b0c")),
}
TYPES_VR = {suffix: i + 1 for i, suffix in enumerate(TYPES_START)}
TYPES2_START = {
    "real": ("Float64", 0.25),
    "int": ("Int32", -70000),
    "bool": ("Boolean", True),
    "str": ("String", "abc"),
}
TYPES2_VR = {suffix: i + 1 for i, suffix in enumerate(TYPES2_START)}


def types_outputs(inputs: dict[str, object]) -> dict[str, object]:
    """The outputs y_<t> of the Types model for the inputs u_<t> (either version)."""
    out = {}
    for suffix, u in inputs.items():
        if suffix == "f32":
            out[suffix] = float(np.float32(2 * np.float32(u)))
        elif suffix in ("f64", "real"):
            out[suffix] = u + 1.0
        elif suffix == "bool":
            out[suffix] = not u
        elif suffix == "str":
            out[suffix] = "echo:" + u
        elif suffix == "bin":
            out[suffix] = bytes(reversed(u))
        else:
            bits = {"i8": 8, "u8": 8, "i16": 16, "u16": 16, "i32": 32, "int": 32}
            bits |= {"u32": 32, "i64": 64, "u64": 64}
            n, y = bits[suffix], u + 1
            y %= 1 << n
            if not suffix.startswith("u") and y >= 1 << (n - 1):
                y -= 1 << n
            out[suffix] = y
    return out


def spec(model: str, version: str) -> Spec:
    """The variables and experiment of one model in one FMI version."""
    fmi3 = version == "3.0"
    head = [_time()] if fmi3 else []
    if model == "Decay":
        variables = _parameters({"k": 1.0, "x0": 1.0}) + [
            _input("u", 3, 0.0),
            _output("x", 4),
            _local("der(x)", 5, "der_x", derivative=4),
        ]
        return Spec(model, version, head + variables, (0.0, 10.0, 0.1), source="decay.c")
    if model == "Clock":
        variables = [_output("x", 1), _output("y", 2), _local("der(x)", 3, "der_x", derivative=1)]
        return Spec(model, version, head + variables, (2.5, 2.5, 0.05), source="clock.c")
    if model == "Arrays":
        if fmi3:
            variables = [
                Var("n", 1, "UInt64", "structuralParameter", "fixed", "exact", 3),
                _input("u", 2, [1.0, 2.0, 3.0], dims=("vr:1",), size=3),
                _fixed("gain", 3, [1.0, 2.0, 3.0], dims=(3,)),
                _output("y", 4, dims=("vr:1",), size=3),
                _output("s", 5),
                _output("M", 6, dims=(2, 2)),
                _output("iy", 7, "Int32", "discrete", dims=(2,)),
                _output("xs", 8, dims=(2,)),
                _local("der(xs)", 9, "der_xs", dims=(2,), derivative=8),
            ]
            return Spec(
                model,
                version,
                head + variables,
                (0.0, 2.0, 0.1),
                source="arrays.c",
                structural_checks={1: "*(const uint64_t *)value == 3"},
            )
        variables = []
        for i in range(3):
            variables.append(_input(f"u[{i + 1}]", 1 + i, float(i + 1), member="u", index=i))
        for i in range(3):
            variables.append(_fixed(f"gain[{i + 1}]", 4 + i, float(i + 1), member="gain", index=i))
        for i in range(3):
            variables.append(_output(f"y[{i + 1}]", 7 + i, member="y", index=i))
        variables.append(_output("s", 10))
        for i, (r, c) in enumerate(((1, 1), (1, 2), (2, 1), (2, 2))):
            variables.append(_output(f"M[{r},{c}]", 11 + i, member="M", index=i))
        for i in range(2):
            variables.append(
                _output(f"iy[{i + 1}]", 15 + i, "Int32", "discrete", member="iy", index=i)
            )
        for i in range(2):
            variables.append(_output(f"xs[{i + 1}]", 17 + i, member="xs", index=i))
        for i in range(2):
            variables.append(
                _local(f"der(xs[{i + 1}])", 19 + i, "der_xs", index=i, derivative=17 + i)
            )
        private = "uint64_t n;"
        return Spec(
            model,
            version,
            variables,
            (0.0, 2.0, 0.1),
            private=private,
            structured=True,
            source="arrays.c",
        )
    if model == "Types":
        starts, vrs = (TYPES_START, TYPES_VR) if fmi3 else (TYPES2_START, TYPES2_VR)
        variables = []
        for suffix, (type_, start) in starts.items():
            var = "continuous" if type_ in ("Float32", "Float64") else "discrete"
            variables.append(_input(f"u_{suffix}", vrs[suffix], start, type_, var))
        for suffix, (type_, _) in starts.items():
            var = "continuous" if type_ in ("Float32", "Float64") else "discrete"
            variables.append(_output(f"y_{suffix}", vrs[suffix] + 100, type_, var))
        return Spec(model, version, head + variables, (0.0, 1.0, 0.1), source="types.c")
    if model == "Discrete":
        variables = [
            _input("k", 1, 1, "Int32", "discrete"),
            _input("level", 2, 0.5, "Float64", "discrete"),
            _output("x", 3),
            _output("k_seen", 4, "Int32", "discrete"),
            _local("der(x)", 5, "der_x", derivative=3),
        ]
        return Spec(model, version, head + variables, (0.0, 3.0, 0.1), source="discrete.c")
    if model == "Events":
        variables = _parameters({"g": 9.81, "e": 0.7, "h0": 1.0}) + [
            _output("h", 4),
            _output("v", 5),
            _output("bounces", 6, "Int32", "discrete"),
            _output("ticks", 7, "Int32", "discrete"),
            _local("der(h)", 8, "der_h", derivative=4),
            _local("der(v)", 9, "der_v", derivative=5),
            _local("z", 10, "z"),
        ]
        return Spec(
            model,
            version,
            head + variables,
            (0.0, 3.0, 0.01),
            nz=1,
            private="int resting; double t0;",
            source="events.c",
        )
    if model == "Scheduled":
        if not fmi3:
            raise ValueError("Scheduled exists only for FMI 3.0")
        variables = [_output("x", 1, variability="discrete")]
        return Spec(
            model,
            version,
            head + variables,
            (0.0, 1.0, 0.1),
            interfaces=("ScheduledExecution",),
            source="scheduled.c",
        )
    raise ValueError(f"unknown model {model!r}")


def identifier(model: str, version: str) -> str:
    return f"{model}_fmi{version[0]}"


def guid(model: str, version: str) -> str:
    return (
        "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, f"fleetcert/conformance/{model}/{version}")) + "}"
    )


# ---------------------------------------------------------------- vars.h


def _c_value(type_: str, value) -> str:
    if type_ in ("Float64", "Float32"):
        return repr(float(value)) + ("f" if type_ == "Float32" else "")
    if type_ == "Boolean":
        return "1" if value else "0"
    if type_ == "UInt64":
        return f"{value}ull"
    if type_ == "Int64":
        return f"({value + 1}ll - 1)" if value < 0 else f"{value}ll"
    if type_ == "UInt32":
        return f"{value}u"
    return str(int(value))


def vars_header(s: Spec) -> str:
    """The generated C header: struct Vars, VARS[], start values, states, GUID."""
    members: dict[str, tuple[str, int]] = {"time": ("double", 0)}
    for v in s.variables:
        ctype = C_TYPES[v.type]
        size = v.count if v.dims else (v.index + 1 if v.index is not None else 0)
        old = members.get(v.c_member, (ctype, 0))[1]
        members[v.c_member] = (ctype, max(old, size))
    lines = [f"/* generated by tests/conformance_fmus.py: {s.model}, FMI {s.version} */"]
    lines.append(f"#define GUID {quoteattr(guid(s.model, s.version))}".replace("'", '"'))
    lines.append("typedef struct Vars {")
    for name, (ctype, size) in members.items():
        lines.append(f"    {ctype} {name}{f'[{size}]' if size else ''};")
    if s.private:
        lines.append(f"    {s.private}")
    lines.append("} Vars;")
    kinds = {
        ("parameter", "fixed"): "K_FIXED",
        ("structuralParameter", "fixed"): "K_STRUCTURAL",
        ("input", "continuous"): "K_INPUT_CONTINUOUS",
        ("input", "discrete"): "K_INPUT_DISCRETE",
    }
    rows = []
    defaults = []
    for v in s.variables:
        kind = kinds.get((v.causality, v.variability))
        if kind is None:
            kind = {"output": "K_OUTPUT", "independent": "K_INDEPENDENT"}.get(
                v.causality, "K_LOCAL"
            )
        element = f"{v.c_member}[{v.index}]" if v.index is not None else v.c_member
        if v.dims:
            element = f"{v.c_member}[0]"
        rows.append(
            f'    {{"{v.name}", {v.vr}u, {C_TAGS[v.type]}, {kind}, offsetof(Vars, {element}), '
            f"{v.count}}},"
        )
        if v.start is None:
            continue
        starts = v.start if isinstance(v.start, list) else [v.start]
        for i, value in enumerate(starts):
            target = f"v->{element}" if not v.dims else f"v->{v.c_member}[{i}]"
            if v.type == "String":
                defaults.append(f'    snprintf({target}, sizeof(Str), "%s", "{value}");')
            elif v.type == "Binary":
                data = ", ".join(str(b) for b in value)
                defaults.append(
                    f"    {{ static const uint8_t b[] = {{{data}}}; {target}.size = sizeof b; "
                    f"memcpy({target}.data, b, sizeof b); }}"
                )
            else:
                defaults.append(f"    {target} = {_c_value(v.type, value)};")
    lines.append("static const VarInfo VARS[] = {")
    lines += rows
    lines.append("};")
    lines.append(f"#define NVARS {len(rows)}")
    states = []
    for d in s.variables:
        if d.derivative is None:
            continue
        state = next(v for v in s.variables if v.vr == d.derivative)
        for i in range(d.count):
            se = f"{state.c_member}[{state.index if state.index is not None else i}]"
            de = f"{d.c_member}[{d.index if d.index is not None else i}]"
            if not state.dims and state.index is None:
                se, de = state.c_member, d.c_member
            states.append((se, de))
    lines.append(f"#define NX {len(states)}")
    lines.append(f"#define NZ {s.nz}")
    lines.append("static void vars_defaults(Vars *v) {")
    lines += defaults
    lines.append("}")
    body = "".join(f" x[{i}] = v->{se};" for i, (se, _) in enumerate(states))
    lines.append(f"static void vars_get_x(const Vars *v, double x[]) {{{body} }}")
    body = "".join(f" v->{se} = x[{i}];" for i, (se, _) in enumerate(states))
    lines.append(f"static void vars_set_x(Vars *v, const double x[]) {{{body} }}")
    body = "".join(f" dx[{i}] = v->{de};" for i, (_, de) in enumerate(states))
    lines.append(f"static void vars_get_dx(const Vars *v, double dx[]) {{{body} }}")
    checks = "".join(f" if (vr == {vr}u) return {c};" for vr, c in s.structural_checks.items())
    lines.append(
        f"static int model_check_structural(uint32_t vr, const void *value) {{{checks} return 1; }}"
    )
    pragma = "#pragma GCC diagnostic ignored"
    return (
        f'{pragma} "-Wunused-function"\n{pragma} "-Wunused-parameter"\n' + "\n".join(lines) + "\n"
    )


# ---------------------------------------------------------------- modelDescription.xml


def _xml_start(type_: str, value, fmi3: bool) -> str:
    values = value if isinstance(value, list) else [value]
    if type_ == "Boolean":
        return " ".join("true" if x else "false" for x in values)
    if type_ == "Binary":
        return value.hex()
    if type_ == "String":
        return value
    if type_ in ("Float64", "Float32"):
        return " ".join(repr(float(x)) for x in values)
    return " ".join(str(x) for x in values)


def model_description(model: str, version: str, start_time: float | None = None) -> str:
    """modelDescription.xml of ``model`` in FMI ``version``; ``start_time`` overrides the
    DefaultExperiment startTime (stopTime moves with it)."""
    s = spec(model, version)
    fmi3 = version == "3.0"
    ident = identifier(model, version)
    start, duration, step = s.experiment
    if start_time is not None:
        start = float(start_time)
    interfaces = ""
    for kind in s.interfaces:
        extra = ' canHandleVariableCommunicationStepSize="true"' if kind == "CoSimulation" else ""
        interfaces += f'  <{kind} modelIdentifier="{ident}"{extra}/>\n'
    categories = "".join(
        f'    <Category name="{c}"/>\n'
        for c in ("logStatusWarning", "logStatusDiscard", "logStatusError")
    )
    rows = []
    index = {v.vr: i + 1 for i, v in enumerate(s.variables)}
    for v in s.variables:
        attrs = f"name={quoteattr(v.name)} valueReference={quoteattr(str(v.vr))}"
        attrs += f' causality="{v.causality}" variability="{v.variability}"'
        if v.initial:
            attrs += f' initial="{v.initial}"'
        if fmi3:
            inner = ""
            if v.start is not None and v.type in ("String", "Binary"):
                inner += f"<Start value={quoteattr(_xml_start(v.type, v.start, True))}/>"
            elif v.start is not None:
                attrs += f" start={quoteattr(_xml_start(v.type, v.start, True))}"
            if v.derivative is not None:
                attrs += f' derivative="{v.derivative}"'
            for d in v.dims:
                if isinstance(d, int):
                    inner += f'<Dimension start="{d}"/>'
                else:
                    inner += f'<Dimension valueReference="{d[3:]}"/>'
            rows.append(f"    <{v.type} {attrs}" + (f">{inner}</{v.type}>" if inner else "/>"))
        else:
            tattrs = ""
            if v.start is not None:
                tattrs += f" start={quoteattr(_xml_start(v.type, v.start, False))}"
            if v.derivative is not None:
                tattrs += f' derivative="{index[v.derivative]}"'
            rows.append(
                f"    <ScalarVariable {attrs}><{FMI2_TYPES[v.type]}{tattrs}/></ScalarVariable>"
            )
    outputs = [v for v in s.variables if v.causality == "output"]
    derivatives = [v for v in s.variables if v.derivative is not None]
    states = {v.derivative for v in derivatives}
    initial = sorted(
        {v.vr for v in outputs if v.initial in ("approx", "calculated")}
        | {v.vr for v in derivatives}
        | {v.vr for v in s.variables if v.vr in states and v.initial in ("approx", "calculated")},
        key=lambda vr: index[vr],
    )
    indicators = [v for v in s.variables if v.name == "z"]
    if fmi3:
        structure = "".join(f'    <Output valueReference="{v.vr}"/>\n' for v in outputs)
        structure += "".join(
            f'    <ContinuousStateDerivative valueReference="{v.vr}"/>\n' for v in derivatives
        )
        structure += "".join(f'    <InitialUnknown valueReference="{vr}"/>\n' for vr in initial)
        structure += "".join(f'    <EventIndicator valueReference="{v.vr}"/>\n' for v in indicators)
        header = (
            f'<fmiModelDescription fmiVersion="3.0" modelName="{model}" '
            f'instantiationToken="{guid(model, version)}" '
            f'variableNamingConvention="{"structured" if s.structured else "flat"}" '
            'generationTool="fleetcert tests/conformance_fmus.py">\n'
        )
    else:

        def unknowns(tag, vs):
            if not vs:
                return ""
            body = "".join(f'      <Unknown index="{index[vr]}"/>\n' for vr in vs)
            return f"    <{tag}>\n{body}    </{tag}>\n"

        structure = unknowns("Outputs", [v.vr for v in outputs])
        structure += unknowns("Derivatives", [v.vr for v in derivatives])
        structure += unknowns("InitialUnknowns", initial)
        header = (
            f'<fmiModelDescription fmiVersion="2.0" modelName="{model}" '
            f'guid="{guid(model, version)}" '
            f'variableNamingConvention="{"structured" if s.structured else "flat"}" '
            f'numberOfEventIndicators="{s.nz}" '
            'generationTool="fleetcert tests/conformance_fmus.py">\n'
        )
    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        + header
        + interfaces
        + f"  <LogCategories>\n{categories}  </LogCategories>\n"
        + f'  <DefaultExperiment startTime="{start!r}" stopTime="{start + duration!r}" '
        f'stepSize="{step!r}"/>\n'
        + "  <ModelVariables>\n"
        + "\n".join(rows)
        + "\n  </ModelVariables>\n"
        + ("  <ModelStructure>\n" + structure + "  </ModelStructure>\n" if structure else "")
        + "</fmiModelDescription>\n"
    )


# ---------------------------------------------------------------- compile and zip

_LIBRARIES: dict[tuple[Path, str, str], Path] = {}


def _compile_command(model: str, version: str, workdir: Path) -> tuple[list[str], Path]:
    s = spec(model, version)
    ident = identifier(model, version)
    gen = workdir / "conformance_build" / ident
    gen.mkdir(parents=True, exist_ok=True)
    (gen / "vars.h").write_text(vars_header(s))
    out = gen / f"{ident}{sharedLibraryExtension}"
    layer = "fmi_layer3.c" if version == "3.0" else "fmi_layer2.c"
    command = [
        "gcc",
        "-shared",
        "-fPIC",
        "-O1",
        "-Wall",
        "-fvisibility=hidden",
        f"-DFMI_VERSION={version[0]}",
        f"-I{gen}",
        f"-I{SOURCES}",
        f"-I{SOURCES.parent / 'broken_models'}",  # fmi2_types.h, shared with uav_kinematic.c
        "-o",
        str(out),
        str(SOURCES / layer),
        str(SOURCES / s.source),
        "-lm",
    ]
    return command, out


def _check_gcc() -> None:
    if shutil.which("gcc") is None:
        raise RuntimeError("gcc is needed to build the conformance FMUs")


def compile_libraries(pairs, workdir: Path) -> dict[tuple[str, str], Path]:
    """Compile the libraries of the (model, version) pairs in parallel (once per workdir)."""
    _check_gcc()
    workdir = Path(workdir).resolve()
    result, running = {}, []
    for model, version in pairs:
        key = (workdir, model, version)
        if key in _LIBRARIES and _LIBRARIES[key].exists():
            result[model, version] = _LIBRARIES[key]
            continue
        command, out = _compile_command(model, version, workdir)
        proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        running.append((model, version, out, proc, command))
    for model, version, out, proc, command in running:
        stdout, stderr = proc.communicate()
        if proc.returncode != 0:
            raise RuntimeError(
                f"gcc failed for {model} FMI {version} ({' '.join(command)}):\n{stderr.decode()}"
            )
        _LIBRARIES[workdir, model, version] = out
        result[model, version] = out
    return result


def build(model: str, fmi_version: str, workdir: Path, **options) -> Path:
    """Build ``<workdir>/<model>_fmi2.fmu`` or ``_fmi3.fmu``; options: ``start_time`` (the
    DefaultExperiment startTime; the FMU is then named ``<model>_fmi<v>_t<start>.fmu``)."""
    if model not in MODELS:
        raise ValueError(f"unknown model {model!r}")
    if fmi_version not in VERSIONS:
        raise ValueError(f"unknown FMI version {fmi_version!r}")
    start_time = options.pop("start_time", None)
    if options:
        raise TypeError(f"unknown options {sorted(options)}")
    workdir = Path(workdir)
    library = compile_libraries([(model, fmi_version)], workdir)[model, fmi_version]
    ident = identifier(model, fmi_version)
    xml = model_description(model, fmi_version, start_time=start_time)
    suffix = "" if start_time is None else f"_t{start_time:g}".replace("-", "m")
    dest = workdir / f"{ident}{suffix}.fmu"
    folder = platform_tuple if fmi_version == "3.0" else platform
    with zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("modelDescription.xml", xml)
        zf.write(library, f"binaries/{folder}/{ident}{sharedLibraryExtension}")
    return dest


def combinations() -> list[tuple[str, str]]:
    """Every valid (model, version): all models in both versions, Scheduled only in 3.0."""
    return [(m, v) for m in MODELS for v in VERSIONS if not (m == "Scheduled" and v == "2.0")]


def build_all(workdir: Path) -> dict[tuple[str, str], Path]:
    """Build every valid combination; each library is compiled once (in parallel)."""
    compile_libraries(combinations(), workdir)
    return {(m, v): build(m, v, workdir) for m, v in combinations()}


# ---------------------------------------------------------------- exact solutions


def exact_decay(t, t0=0.0, x0=1.0, k=1.0, u=0.0):
    """x(t) of Decay with u held: u/k + (x0 - u/k) exp(-k (t - t0)) (x0 + u (t - t0) if k = 0)."""
    t = np.asarray(t, dtype=float)
    if k == 0:
        return x0 + u * (t - t0)
    return u / k + (x0 - u / k) * np.exp(-k * (t - t0))


def exact_clock(t):
    """(x, y) of Clock: x = t (x(t0) = t0, der(x) = 1), y = 2 t."""
    t = np.asarray(t, dtype=float)
    return t, 2 * t


def exact_arrays(t, t0=0.0, u=(1.0, 2.0, 3.0), gain=(1.0, 2.0, 3.0)):
    """Outputs of Arrays as a dict: y [3], s, M [..., 2, 2], iy [2], xs [..., 2]."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(gain, dtype=float) * np.asarray(u, dtype=float)
    decay = np.exp(-(t - t0))
    one = np.ones_like(t)
    M = np.stack([np.stack([t, one], -1), np.stack([2 * one, 3 * one], -1)], -2)
    return {
        "y": y,
        "s": float(y.sum()),
        "M": M,
        "iy": np.array([1, 2], dtype=np.int32),
        "xs": np.stack([decay, 2 * decay], -1),
    }


def exact_discrete(t, t0, schedule):
    """(x, k_seen) of Discrete; ``schedule`` is a sorted sequence of (time, k, level) with the
    first time <= t0: the inputs from that time on (right-continuous).  x(t0) = 0 and
    der(x) = k*level, so x is piecewise linear."""
    t = np.asarray(t, dtype=float)
    x = np.zeros_like(t)
    k_seen = np.zeros(t.shape, dtype=np.int64)
    for i, (ti, k, level) in enumerate(schedule):
        lo = max(ti, t0)
        hi = schedule[i + 1][0] if i + 1 < len(schedule) else np.inf
        x += k * level * np.clip(np.minimum(t, hi) - lo, 0, None)
        k_seen = np.where((t >= ti) & (t < hi), k, k_seen)
    return x, k_seen


def ball_events(g=9.81, e=0.7, h0=1.0, t0=0.0):
    """[(time, speed after the bounce)] of all bounces of Events; the last one is the one
    after which the ball rests (speed < REST_SPEED, reported as 0)."""
    t = t0 + math.sqrt(2 * h0 / g)
    v = math.sqrt(2 * g * h0)
    events = []
    while True:
        v = e * v
        if v < REST_SPEED:
            events.append((t, 0.0))
            return events
        events.append((t, v))
        t += 2 * v / g


def exact_ball(t, g=9.81, e=0.7, h0=1.0, t0=0.0):
    """(h, v, bounces) of Events at times ``t`` (arrays): ballistic arcs between the bounces
    of ball_events(); after a bounce at time t_b the state is the post-bounce one."""
    t = np.asarray(t, dtype=float)
    h = h0 - 0.5 * g * (t - t0) ** 2
    v = -g * (t - t0)
    bounces = np.zeros(t.shape, dtype=np.int64)
    for n, (tb, vb) in enumerate(ball_events(g, e, h0, t0), start=1):
        after = t >= tb
        s = t - tb
        h = np.where(after, vb * s - 0.5 * g * s**2 if vb else 0.0, h)
        v = np.where(after, vb - g * s if vb else 0.0, v)
        bounces = np.where(after, n, bounces)
    return h, v, bounces


def exact_ticks(t, t0=0.0, period=TICK):
    """ticks of Events: the number of time events t0 + period*n (n >= 1) at or before t."""
    t = np.asarray(t, dtype=float)
    return np.floor((t - t0 + 1e-10) / period).astype(np.int64).clip(0)

"""Safe parsing of modelDescription.xml and validation against the FMU interface convention.

The XML is parsed with entity expansion, DTD loading and network access disabled, and a
document whose DOCTYPE declares entities (a "billion laughs" bomb, an external entity reading
local files) or names an external DTD is refused outright. Only the re-serialized, entity-free
tree is handed to fmpy for schema and consistency validation.

The interface convention (docs/fmu-interface.md): inputs ``q_cmd``, ``r_cmd``
(rad/s) and ``v_cmd`` (m/s); outputs ``x``, ``y``, ``z`` (m, NED), ``vx``, ``vy``, ``vz`` (m/s),
the attitude of {W} as ``qw``, ``qx``, ``qy``, ``qz`` or ``R11``..``R33``, ``q``, ``r`` (rad/s),
``v`` (m/s). A vendor FMU is connected through a mapping {convention name -> (FMU variable, unit)};
declared units are converted to SI when known, an unknown unit is an error naming the variable.
"""

from __future__ import annotations

import io
import math
import re
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from lxml import etree

from analysis.errors import FMUError
from analysis.fmu.variables import (
    check_value,
    element_names,
    flat_index,
    fmi_type,
    is_fmi3,
    split_element,
    start_values,
    variable_shape,
)

CONVENTION_INPUTS: dict[str, str] = {"q_cmd": "rad/s", "r_cmd": "rad/s", "v_cmd": "m/s"}
CONVENTION_OUTPUTS: dict[str, str] = {
    "x": "m",
    "y": "m",
    "z": "m",
    "vx": "m/s",
    "vy": "m/s",
    "vz": "m/s",
    "q": "rad/s",
    "r": "rad/s",
    "v": "m/s",
}
REAL_TYPES = ("Real", "Float64", "Float32")
"""The variable types a real value is set to: FMI 2 Real, FMI 3 Float64 and Float32."""
ATTITUDE_QUATERNION: tuple[str, ...] = ("qw", "qx", "qy", "qz")
ATTITUDE_MATRIX: tuple[str, ...] = tuple(f"R{i}{j}" for i in (1, 2, 3) for j in (1, 2, 3))

# Known units: name -> (SI unit of the convention, factor, offset), si = factor * value + offset.
_DEG = math.pi / 180.0
KNOWN_UNITS: dict[str, tuple[str, float, float]] = {
    "m": ("m", 1.0, 0.0),
    "km": ("m", 1000.0, 0.0),
    "ft": ("m", 0.3048, 0.0),
    "m/s": ("m/s", 1.0, 0.0),
    "km/h": ("m/s", 1.0 / 3.6, 0.0),
    "kn": ("m/s", 1852.0 / 3600.0, 0.0),
    "kt": ("m/s", 1852.0 / 3600.0, 0.0),
    "knot": ("m/s", 1852.0 / 3600.0, 0.0),
    "ft/s": ("m/s", 0.3048, 0.0),
    "mph": ("m/s", 0.44704, 0.0),
    "rad/s": ("rad/s", 1.0, 0.0),
    "1/s": ("rad/s", 1.0, 0.0),
    "deg/s": ("rad/s", _DEG, 0.0),
    "rad": ("rad", 1.0, 0.0),
    "deg": ("rad", _DEG, 0.0),
    "1": ("1", 1.0, 0.0),
}
# SI units of the convention as FMI BaseUnit exponents (kg, m, s, A, K, mol, cd, rad).
_BASE_EXPONENTS: dict[str, tuple[tuple[int, ...], ...]] = {
    "m": ((0, 1, 0, 0, 0, 0, 0, 0),),
    "m/s": ((0, 1, -1, 0, 0, 0, 0, 0),),
    "rad/s": ((0, 0, -1, 0, 0, 0, 0, 1), (0, 0, -1, 0, 0, 0, 0, 0)),
    "rad": ((0, 0, 0, 0, 0, 0, 0, 1), (0, 0, 0, 0, 0, 0, 0, 0)),
    "1": ((0, 0, 0, 0, 0, 0, 0, 0),),
}

_ENTITY_DECL = re.compile(rb"<!ENTITY", re.IGNORECASE)


def _safe_parser() -> etree.XMLParser:
    return etree.XMLParser(
        resolve_entities=False,
        no_network=True,
        load_dtd=False,
        huge_tree=False,
        dtd_validation=False,
    )


def parse_xml_safely(data: bytes, source: str = "modelDescription.xml") -> etree._Element:
    """Parse XML bytes with entities disabled; refuse entity declarations and external DTDs."""
    if _ENTITY_DECL.search(data):
        raise FMUError(f"{source}: the DOCTYPE declares entities; refused (entity expansion)")
    try:
        tree = etree.parse(io.BytesIO(data), _safe_parser())
    except etree.XMLSyntaxError as exc:
        raise FMUError(f"{source}: not well-formed XML ({exc})") from None
    info = tree.docinfo
    dtd = info.internalDTD
    if dtd is not None and (list(dtd.iterentities()) or info.system_url or info.public_id):
        raise FMUError(f"{source}: the DOCTYPE declares entities or an external DTD; refused")
    if info.system_url or info.public_id:
        raise FMUError(f"{source}: the DOCTYPE names an external DTD {info.system_url!r}; refused")
    root = tree.getroot()
    for el in root.iter():
        if isinstance(el, etree._Entity):
            raise FMUError(f"{source}: unexpanded entity reference {el!s}; refused")
    return root


def read_description(data: bytes, source: str = "modelDescription.xml"):
    """Parse and validate modelDescription.xml bytes: ``(ModelDescription | None, problems)``.

    Unsafe XML raises FMUError. Schema, naming, model-structure and unit-definition problems
    found by fmpy are returned as strings prefixed with ``source``.
    """
    from fmpy.model_description import ValidationError, read_model_description

    root = parse_xml_safely(data, source)
    # the re-serialized root carries no DOCTYPE: fmpy never sees one
    clean = etree.tostring(root, xml_declaration=True, encoding="UTF-8")
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as zf:
        zf.writestr("modelDescription.xml", clean)
    problems: list[str] = []
    try:
        buffer.seek(0)
        read_model_description(
            buffer, validate=True, validate_variable_names=True, validate_model_structure=True
        )
    except ValidationError as exc:
        problems.extend(f"{source}: {p}" for p in exc.problems)
    except KeyError as exc:  # a reference fmpy cannot resolve
        return None, [f"{source}: it refers to {exc}, a value reference or name that no "
                      "variable declares"]  # fmt: skip
    except Exception as exc:  # fmpy raises bare Exception for unsupported versions etc.
        return None, [f"{source}: {exc}"]
    try:
        buffer.seek(0)
        md = read_model_description(buffer, validate=False)
    except Exception as exc:
        return None, problems + [f"{source}: {exc}"]
    return md, problems


@dataclass(frozen=True)
class Signal:
    """One convention signal bound to an FMU variable: ``si = factor * fmu_value + offset``."""

    name: str
    variable: str
    value_reference: int
    unit: str | None
    factor: float = 1.0
    offset: float = 0.0
    start: float | None = None
    element: int | None = None  # the row-major element of an array variable, None: a scalar


@dataclass(frozen=True)
class Interface:
    """The FMU variables exchanged each step, in order, with their conversions to SI."""

    inputs: tuple[Signal, ...]
    outputs: tuple[Signal, ...]
    attitude: str | None = None  # "quaternion", "matrix" or None for a raw interface
    skipped: tuple[str, ...] = ()  # inputs held at their start, outputs not read (String ...)

    @property
    def input_names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.inputs)

    @property
    def output_names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.outputs)


MappingTable = Mapping[str, "str | tuple[str, str | None]"]


def _declared_unit(variable) -> str | None:
    unit = variable.unit
    if unit is None and variable.declaredType is not None:
        unit = variable.declaredType.unit
    return unit or None


def unit_conversion(
    unit: str | None, expected: str, unit_definitions=(), what: str = "variable"
) -> tuple[float, float]:
    """``(factor, offset)`` taking a value in ``unit`` to the SI unit ``expected``.

    A unit defined in the FMU's UnitDefinitions with a BaseUnit is converted with its own factor
    and offset when its exponents match ``expected``; otherwise the table KNOWN_UNITS is used.
    No unit means the convention's SI unit. Raises FMUError naming ``what`` otherwise.
    """
    if unit is None or unit == expected:
        return 1.0, 0.0
    for definition in unit_definitions:
        base = definition.baseUnit
        if definition.name == unit and base is not None:
            exps = tuple(
                int(e)
                for e in (base.kg, base.m, base.s, base.A, base.K, base.mol, base.cd, base.rad)
            )
            if exps in _BASE_EXPONENTS[expected]:
                return float(base.factor), float(base.offset)
            if any(exps) or unit not in KNOWN_UNITS:
                raise FMUError(
                    f"{what}: unit {unit!r} (BaseUnit exponents kg,m,s,A,K,mol,cd,rad = {exps}) "
                    f"cannot be converted to {expected!r}"
                )
    known = KNOWN_UNITS.get(unit)
    if known is None:
        raise FMUError(
            f"{what}: unknown unit {unit!r}; expected {expected!r} or one of "
            f"{sorted(u for u, (si, _, _) in KNOWN_UNITS.items() if si == expected)}"
        )
    si, factor, offset = known
    if si != expected:
        raise FMUError(f"{what}: unit {unit!r} is a {si!r} unit, expected {expected!r}")
    return factor, offset


def _normalize_mapping(mapping: MappingTable | None) -> dict[str, tuple[str, str | None]]:
    out: dict[str, tuple[str, str | None]] = {}
    for key, value in (mapping or {}).items():
        if isinstance(value, str):
            out[key] = (value, None)
        elif isinstance(value, tuple | list) and len(value) == 2 and isinstance(value[0], str):
            out[key] = (value[0], value[1] or None)
        else:
            raise FMUError(
                f"mapping[{key!r}] = {value!r}, expected a variable name or (variable, unit)"
            )
    known = set(CONVENTION_INPUTS) | set(CONVENTION_OUTPUTS)
    known |= set(ATTITUDE_QUATERNION) | set(ATTITUDE_MATRIX)
    for key in out:
        if key not in known:
            raise FMUError(
                f"mapping: {key!r} is not a convention name; expected one of {sorted(known)}"
            )
    return out


def convention_interface(
    md, mapping: MappingTable | None = None
) -> tuple[Interface | None, list[str]]:
    """Bind the interface convention (or ``mapping``) to the variables of ``md``.

    Returns the Interface (None when a problem prevents it) and the list of problems: missing
    variables, wrong causality or type, unit mismatches and unknown units, each naming the
    convention name and the FMU variable.
    """
    table = _normalize_mapping(mapping)
    by_name = {v.name: v for v in md.modelVariables}
    problems: list[str] = []

    def bind(name: str, expected_unit: str, causality: str) -> Signal | None:
        variable_name, mapped_unit = table.get(name, (name, None))
        label = (
            f"{name!r}" if variable_name == name else f"{name!r} (FMU variable {variable_name!r})"
        )
        v, element = find_variable(md, variable_name, by_name)
        if v is None:
            problems.append(f"{causality} {label}: {element}")
            return None
        if v.type not in REAL_TYPES:
            problems.append(f"{causality} {label}: type {v.type}, expected a real")
            return None
        if v.causality != causality:
            problems.append(
                f"{causality} {label}: causality is {v.causality!r}, expected {causality!r}"
            )
            return None
        declared = _declared_unit(v)
        if mapped_unit is not None and declared is not None and mapped_unit != declared:
            problems.append(
                f"{causality} {label}: the mapping says unit {mapped_unit!r} but the FMU declares "
                f"{declared!r}"
            )
            return None
        unit = declared if declared is not None else mapped_unit
        try:
            factor, offset = unit_conversion(
                unit, expected_unit, md.unitDefinitions, f"{causality} {label}"
            )
        except FMUError as exc:
            problems.append(str(exc))
            return None
        start = _element_start(v, md, element)
        return Signal(
            name, variable_name if element is None else v.name, int(v.valueReference), unit,
            factor, offset, start, element,
        )  # fmt: skip

    inputs = [bind(n, u, "input") for n, u in CONVENTION_INPUTS.items()]
    outputs = [bind(n, u, "output") for n, u in CONVENTION_OUTPUTS.items()]

    def present(names: tuple[str, ...]) -> bool:
        return all(find_variable(md, table.get(n, (n, None))[0], by_name)[0] for n in names)

    if present(ATTITUDE_QUATERNION):
        attitude, names = "quaternion", ATTITUDE_QUATERNION
    elif present(ATTITUDE_MATRIX):
        attitude, names = "matrix", ATTITUDE_MATRIX
    else:
        attitude, names = None, ()
        problems.append(
            "output attitude: neither the quaternion qw, qx, qy, qz nor the matrix R11..R33 "
            "is fully present: missing "
            + ", ".join(
                repr(table.get(n, (n, None))[0])
                for n in ATTITUDE_QUATERNION
                if find_variable(md, table.get(n, (n, None))[0], by_name)[0] is None
            )
        )
    outputs += [bind(n, "1", "output") for n in names]
    problems += shared_variables([s for s in (*inputs, *outputs) if s is not None])
    if problems:
        return None, problems
    return Interface(tuple(inputs), tuple(outputs), attitude), []  # type: ignore[arg-type]


def shared_variables(signals: list[Signal]) -> list[str]:
    """A problem for every FMU variable (or value reference: FMI aliases share one) that two
    convention names are wired to: three commands on one input, or all outputs read from one,
    would fly nonsense (a zero quaternion, a plant that ignores two of its commands)."""
    by_ref: dict[tuple[int, int | None], list[Signal]] = {}
    for s in signals:
        by_ref.setdefault((s.value_reference, s.element), []).append(s)
    out = []
    for (ref, _), group in by_ref.items():
        if len(group) > 1:
            names = ", ".join(repr(s.name) for s in group)
            variables = sorted({s.variable for s in group})
            what = (f"the FMU variable {variables[0]!r}" if len(variables) == 1 else
                    f"the FMU variables {variables}, aliases of value reference {ref}")  # fmt: skip
            out.append(f"{names}: all wired to {what}; each convention name needs its own "
                       "variable")  # fmt: skip
    return out


def declared_range(variable) -> tuple[float, float]:
    """The declared (min, max) of a model variable: its own, else its declared type's; an
    absent bound is -inf or inf."""
    bounds = []
    for key, absent in (("min", -math.inf), ("max", math.inf)):
        text = getattr(variable, key, None)
        if text is None and variable.declaredType is not None:
            text = getattr(variable.declaredType, key, None)
        bounds.append(absent if text in (None, "") else float(text))
    return bounds[0], bounds[1]


def parameter_problem(variable, value: float, fmi3: bool) -> str | None:
    """Why ``value`` cannot be the start value of the model variable ``variable``, or None: it
    must be a fixed or tunable scalar parameter of a numeric type (Boolean: 0 or 1; integers:
    whole and within the type's range) within its declared range; ``fmi3``: of an FMI 3.0
    model description (else 2.0)."""
    if variable.causality != "parameter" or variable.variability not in ("fixed", "tunable"):
        return f"is a {variable.variability} {variable.causality} variable, not a parameter"
    kind = fmi_type(variable, fmi3)
    if kind is None:
        return f"is declared {variable.type}; only numeric and Boolean parameters can be set"
    if variable.dimensions:
        return "is an array parameter; only scalar parameters can be set"
    try:
        check_value(value, kind, "value")
    except FMUError as exc:
        return str(exc).removeprefix("value ")
    lo, hi = declared_range(variable)
    if not lo <= value <= hi:
        return f"= {value:.10g} is outside its declared range [{lo:.10g}, {hi:.10g}]"
    return None


def raw_interface(md) -> Interface:
    """Every input and output of ``md`` of a type the runner exchanges (all numeric types;
    arrays as their elements ``name[i]``), under their own names and without conversion; the
    others (String, Binary, Clock) are listed in ``skipped``."""
    fmi3 = is_fmi3(md)

    def signals(causality: str) -> tuple[Signal, ...]:
        out = []
        for v in md.modelVariables:
            kind = fmi_type(v, fmi3)
            if v.causality != causality or kind is None:
                continue
            shape = variable_shape(v)
            size = math.prod(shape)
            starts = start_values(v, kind, size)
            for j, name in enumerate(element_names(v.name, shape)):
                start = None if starts is None else float(starts[j])
                element = j if shape else None
                out.append(Signal(name, v.name, int(v.valueReference), _declared_unit(v),
                                  start=start, element=element))  # fmt: skip
        return tuple(out)

    skipped = tuple(
        f"{v.causality} {v.name} ({v.type})"
        for v in md.modelVariables
        if v.causality in ("input", "output") and fmi_type(v, fmi3) is None
    )
    return Interface(signals("input"), signals("output"), skipped=skipped)


def find_variable(md, name: str, by_name: Mapping | None = None) -> tuple[Any, Any]:
    """``(variable, element)`` named by ``name``: a variable (element None), or an element
    ``base[i,...]`` of an FMI 3.0 array (its row-major index); ``(None, reason)`` otherwise."""
    by_name = by_name if by_name is not None else {v.name: v for v in md.modelVariables}
    v = by_name.get(name)
    if v is not None:
        if v.dimensions:
            return None, "is an array variable; name one of its elements, such as " + repr(
                name + "[" + ",".join("1" for _ in v.dimensions) + "]"
            )
        return v, None
    parts = split_element(name)
    base = by_name.get(parts[0]) if parts else None
    if parts is None or base is None or not base.dimensions:
        return None, "no such variable in the FMU"
    try:
        return base, flat_index(name, parts[1], variable_shape(base))
    except FMUError as exc:
        return None, str(exc)


def _element_start(v, md, element: int | None) -> float | None:
    """The start value of ``v`` (of its ``element``), as a float; None when it has none."""
    kind = fmi_type(v, is_fmi3(md))
    if kind is None or v.start in (None, ""):
        return None
    starts = start_values(v, kind, math.prod(variable_shape(v)))
    return None if starts is None else float(starts[element or 0])


@dataclass
class KindReport:
    """Which FMI version and interface kinds a model description offers."""

    fmi_version: str
    co_simulation: bool
    model_identifier: str | None
    problems: list[str] = field(default_factory=list)


def check_kind(md, source: str = "modelDescription.xml") -> KindReport:
    """The FMU must be FMI 2.0 or 3.0 and offer Co-Simulation (the runner steps it with doStep)
    or, without it, Model Exchange (the runner integrates it with fmpy's CVode solver)."""
    problems = []
    version = str(md.fmiVersion)
    if not (version == "2.0" or version.startswith("3.")):
        problems.append(f"{source}: fmiVersion {version!r}; the runner supports FMI 2.0 and 3.0")
    kind = md.coSimulation or md.modelExchange
    if kind is None and getattr(md, "scheduledExecution", None) is not None:
        problems.append(
            f"{source}: the FMU offers only Scheduled Execution (FMI 3.0 Sec. 5), whose clocked "
            "model partitions need a scheduler; fleetcert runs Co-Simulation or Model Exchange"
        )
    elif kind is None:
        problems.append(
            f"{source}: neither Co-Simulation nor Model Exchange (offers none); one of them is "
            "required"
        )
    return KindReport(
        version, md.coSimulation is not None, kind.modelIdentifier if kind else None, problems
    )

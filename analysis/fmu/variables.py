"""The variables an FMU exchanges: their FMI types, array shapes, elements and start values, and
how their values travel in the runner's shared page.

Every FMI 2.0 type (Real, Integer, Enumeration, Boolean; FMI 2.0.4 Sec. 2.2.7) and FMI 3.0 type
(Float32/64, Int8..UInt64, Boolean, Enumeration; FMI 3.0 Sec. 2.4.7) is read and written with its
own function (fmi2GetInteger, fmi3SetUInt16, ...). String, Binary and Clock variables are not
exchanged; they are listed as such. An FMI 3.0 array variable (``<Dimension>``, Sec. 2.4.7.6) is
exchanged whole: one value reference, its elements in row-major order, its size from the
dimensions' ``start`` or from the structural parameters they name. Its elements are named
``name[i]`` (``name[i,j]`` ...), 1-based, as FMI 2.0's structured naming convention scalarizes
arrays, and a mapping may name one element.

The shared page holds one 8-byte slot per element: a float64, except for the 64-bit integer
types (Int64, UInt64, and Enumeration in FMI 3.0), whose slots hold the integer itself, so that
values beyond 2^53 are exchanged exactly.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from analysis.errors import FMUError


@dataclass(frozen=True)
class FMIType:
    """One FMI value type: the suffix of its get/set functions, its C value type (as a numpy
    dtype), the dtype of its page slot and, for integers, its range."""

    name: str
    function: str  # fmi2Set<function>, fmi3Get<function>, ...
    native: str  # numpy dtype of the C values the functions take
    slot: str = "f8"  # numpy dtype of the page slot: "f8", "i8" or "u8"
    lo: float = -math.inf
    hi: float = math.inf

    @property
    def integral(self) -> bool:
        return math.isfinite(self.lo)

    @property
    def boolean(self) -> bool:
        return self.function == "Boolean"


def _int(name: str, bits: int, signed: bool, fn: str | None = None) -> FMIType:
    lo, hi = (-(2 ** (bits - 1)), 2 ** (bits - 1) - 1) if signed else (0, 2**bits - 1)
    native = f"{'i' if signed else 'u'}{bits // 8}"
    slot = native if bits == 64 else "f8"
    return FMIType(name, fn or name, native, slot, lo, hi)


FMI2_TYPES: dict[str, FMIType] = {
    "Real": FMIType("Real", "Real", "f8"),
    "Integer": _int("Integer", 32, True, "Integer"),
    "Enumeration": _int("Enumeration", 32, True, "Integer"),
    "Boolean": FMIType("Boolean", "Boolean", "i4", "f8", 0, 1),
}
FMI3_TYPES: dict[str, FMIType] = {
    "Float32": FMIType("Float32", "Float32", "f4"),
    "Float64": FMIType("Float64", "Float64", "f8"),
    **{f"{s}Int{b}": _int(f"{s}Int{b}", b, s == "") for s in ("", "U") for b in (8, 16, 32, 64)},
    "Enumeration": _int("Enumeration", 64, True, "Int64"),
    "Boolean": FMIType("Boolean", "Boolean", "u1", "f8", 0, 1),
}
MAX_ELEMENTS = 1_000_000
"""Most elements an array variable may declare (its values travel in the shared page)."""


def fmi_type(variable, fmi3: bool) -> FMIType | None:
    """The FMIType of ``variable``, None for String, Binary and Clock."""
    return (FMI3_TYPES if fmi3 else FMI2_TYPES).get(variable.type)


def is_fmi3(md) -> bool:
    """Whether the model description ``md`` is FMI 3.0 (else 2.0)."""
    return str(md.fmiVersion).startswith("3")


def variable_shape(variable) -> tuple[int, ...]:
    """The array shape of ``variable`` (() for a scalar), as fmpy resolved it from each
    ``<Dimension>``'s start or the start of the structural parameter it names; refused when
    negative or larger than :data:`MAX_ELEMENTS`."""
    shape = tuple(int(n) for n in (variable.shape or ()))
    if any(n < 0 for n in shape):
        raise FMUError(f"variable {variable.name!r}: shape {shape}, expected sizes >= 0")
    if math.prod(shape) > MAX_ELEMENTS:
        raise FMUError(f"variable {variable.name!r}: shape {shape}, more than "
                       f"{MAX_ELEMENTS:,} elements")  # fmt: skip
    return shape


def element_names(name: str, shape: tuple[int, ...]) -> list[str]:
    """``name`` for a scalar, else ``name[i]``, ``name[i,j]`` ... (1-based, row-major)."""
    if not shape:
        return [name]
    return [f"{name}[{','.join(str(i + 1) for i in index)}]" for index in np.ndindex(*shape)]


_ELEMENT = re.compile(r"^(?P<base>.+)\[(?P<index>\s*\d+(\s*,\s*\d+)*\s*)\]$")


def split_element(name: str) -> tuple[str, tuple[int, ...]] | None:
    """``("y", (2,))`` for ``"y[2]"``, ``("M", (1, 2))`` for ``"M[1,2]"``; None otherwise."""
    match = _ELEMENT.match(name)
    if match is None:
        return None
    return match["base"], tuple(int(i) for i in match["index"].split(","))


def flat_index(name: str, index: tuple[int, ...], shape: tuple[int, ...]) -> int:
    """The row-major position of the 1-based ``index`` in an array of ``shape``."""
    if len(index) != len(shape) or not all(1 <= i <= n for i, n in zip(index, shape, strict=True)):
        raise FMUError(f"{name}: no such element; the variable has shape {shape} "
                       "(indices start at 1)")  # fmt: skip
    return int(np.ravel_multi_index(tuple(i - 1 for i in index), shape))


def parse_value(text: str, kind: FMIType, what: str) -> int | float:
    """One value of type ``kind`` written as text (an XML start value, a NAME=VALUE)."""
    text = text.strip()
    if kind.boolean:
        if text.lower() in ("true", "1", "1.0"):
            return 1
        if text.lower() in ("false", "0", "0.0"):
            return 0
        raise FMUError(f"{what} = {text!r}, expected true or false")
    if kind.integral:
        try:
            value: int | float = int(text)
        except ValueError:
            try:
                value = float(text)  # "1e3": whole, if check_value finds it so
            except ValueError:
                value = math.nan  # refused by check_value, naming the type
        return check_value(value, kind, what)
    try:
        return float(text)
    except ValueError:
        raise FMUError(f"{what} = {text!r}, expected a number ({kind.name})") from None


def check_value(value: float, kind: FMIType, what: str) -> int | float:
    """``value`` as an element of type ``kind``: integers must be whole and within range,
    Booleans 0 or 1; an FMUError naming ``what`` otherwise."""
    if kind.integral:
        if not (isinstance(value, int) or (math.isfinite(value) and value == int(value))):
            raise FMUError(f"{what} = {value!r}, expected a whole number ({kind.name})")
        if not kind.lo <= int(value) <= kind.hi:
            rng = "0 or 1" if kind.boolean else f"{int(kind.lo)}..{int(kind.hi)}"
            raise FMUError(f"{what} = {value!r} is outside the range of {kind.name} ({rng})")
        return int(value)
    return float(value)


def start_values(variable, kind: FMIType, size: int) -> list[int | float] | None:
    """The start values of the ``size`` elements of ``variable`` (None when it declares none)."""
    text = variable.start
    if text in (None, ""):
        return None
    words = str(text).split()
    if len(words) != size:
        raise FMUError(f"variable {variable.name!r}: {len(words)} start values for "
                       f"{size} elements")  # fmt: skip
    return [parse_value(w, kind, f"variable {variable.name!r} start") for w in words]


def from_slots(slots: np.ndarray, dtypes: tuple[str, ...]) -> np.ndarray:
    """Float values (the nearest float64 for 64-bit integers) of page slots."""
    out = np.ascontiguousarray(slots).view(np.float64).copy()
    for j, dtype in enumerate(dtypes):
        if dtype != "f8":
            out[..., j] = slots[..., j].view(dtype).astype(np.float64)
    return out


def slot_bits(value: int | float, dtype: str) -> int:
    """The page slot (an int64 bit pattern) holding ``value`` as a slot of ``dtype``."""
    return int(np.array([value], dtype=dtype).view(np.int64)[0])


@dataclass(frozen=True)
class Exchanged:
    """One FMU variable set or read every step: all its elements (``size``) with one call of
    its type; ``start`` holds the page slots of its start values (0 where it declares none)."""

    name: str
    value_reference: int
    kind: FMIType
    size: int
    start: tuple[int, ...]
    discrete: bool  # FMI: settable in Model Exchange only in initialization and event mode


@dataclass(frozen=True)
class Exchange:
    """The variables of one direction in page order; ``columns[i]`` is the page column of the
    i-th signal (an element of one of them)."""

    variables: tuple[Exchanged, ...]
    columns: tuple[int, ...]

    @property
    def size(self) -> int:
        return sum(v.size for v in self.variables)

    @property
    def slot_dtypes(self) -> tuple[str, ...]:
        return tuple(v.kind.slot for v in self.variables for _ in range(v.size))

    @property
    def start_slots(self) -> np.ndarray:
        return np.array([s for v in self.variables for s in v.start], dtype=np.int64)

    @property
    def direct(self) -> bool:
        """Each signal is its own float64 slot, in order: the page row is the signal vector."""
        return self.columns == tuple(range(self.size)) and set(self.slot_dtypes) <= {"f8"}

    def groups(self) -> list[dict]:
        """The calls of one step: one per (type, discrete) with its value references, its
        page columns and the types' C and slot dtypes (the worker's request)."""
        out: dict[tuple[str, bool], dict] = {}
        column = 0
        for v in self.variables:
            group = out.setdefault((v.kind.name, v.discrete), {
                "function": v.kind.function, "native": v.kind.native, "slot": v.kind.slot,
                "discrete": v.discrete, "value_references": [], "columns": [],
            })  # fmt: skip
            group["value_references"].append(v.value_reference)
            group["columns"] += list(range(column, column + v.size))
            column += v.size
        return list(out.values())


def exchange(md, references: list[tuple[str, int | None]]) -> Exchange:
    """The Exchange of the signals ``references`` ((FMU variable, element index or None)):
    every variable they name, whole, in the order first named."""
    fmi3 = is_fmi3(md)
    by_name = {v.name: v for v in md.modelVariables}
    variables: list[Exchanged] = []
    offsets: dict[str, int] = {}
    columns = []
    for name, element in references:
        if name not in offsets:
            v = by_name[name]
            kind = fmi_type(v, fmi3)
            if kind is None:
                raise FMUError(f"variable {name!r}: type {v.type} is not exchanged")
            size = math.prod(variable_shape(v))
            starts = start_values(v, kind, size) or [0] * size
            offsets[name] = sum(x.size for x in variables)
            variables.append(Exchanged(
                name, int(v.valueReference), kind, size,
                tuple(slot_bits(s, kind.slot) for s in starts),
                v.variability != "continuous" or kind.integral,
            ))  # fmt: skip
        columns.append(offsets[name] + (element or 0))
    return Exchange(tuple(variables), tuple(columns))


def declaration_problems(md) -> list[str]:
    """What keeps a variable of ``md`` from being exchanged as declared: a negative or too
    large shape, start values that are not of the variable's type or do not match its number
    of elements. (A dimension fmpy cannot resolve fails ``read_description`` already.)"""
    fmi3 = is_fmi3(md)
    problems = []
    for v in md.modelVariables:
        kind = fmi_type(v, fmi3)
        if kind is None:
            continue
        try:
            start_values(v, kind, math.prod(variable_shape(v)))
        except FMUError as exc:
            problems.append(str(exc))
    return problems

"""Quantities with units in mission files: "90 deg", "62 kn", "0.3 rad/s" -> SI floats.

Plain numbers are SI (m, s, m/s, rad, rad/s). A string is a number followed by a unit
expression made of the symbols in ``UNITS`` joined by ``*``, ``/`` or spaces, each with an
optional integer power (``m/s^2``, ``m/s2``, ``1/m``). The expression's dimension must match the
dimension of the key it is given for. Radians are dimensionless in SI, so a unit without an angle
(``1/s``) is accepted where an angle rate is expected; a unit with an angle (``deg``) is accepted
only where an angle is expected.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

# Dimension exponents (length, time, angle).
Dim = tuple[int, int, int]


@dataclass(frozen=True)
class Dimension:
    """A physical dimension of a mission key, with the SI unit a plain number is read in."""

    name: str
    exponents: Dim
    si: str


DIMENSIONS: dict[str, Dimension] = {
    d.name: d
    for d in (
        Dimension("dimensionless", (0, 0, 0), "1"),
        Dimension("length", (1, 0, 0), "m"),
        Dimension("time", (0, 1, 0), "s"),
        Dimension("speed", (1, -1, 0), "m/s"),
        Dimension("acceleration", (1, -2, 0), "m/s^2"),
        Dimension("angle", (0, 0, 1), "rad"),
        Dimension("angular_rate", (0, -1, 1), "rad/s"),
        Dimension("curvature", (-1, 0, 1), "rad/m"),
        Dimension("inverse_time", (0, -1, 0), "1/s"),
        Dimension("inverse_time2", (0, -2, 0), "1/s^2"),
        Dimension("inverse_length", (-1, 0, 0), "1/m"),
    )
}

# symbol -> (factor to SI, exponents)
UNITS: dict[str, tuple[float, Dim]] = {
    "1": (1.0, (0, 0, 0)),
    "m": (1.0, (1, 0, 0)),
    "km": (1000.0, (1, 0, 0)),
    "cm": (0.01, (1, 0, 0)),
    "mm": (0.001, (1, 0, 0)),
    "ft": (0.3048, (1, 0, 0)),
    "nmi": (1852.0, (1, 0, 0)),
    "mi": (1609.344, (1, 0, 0)),
    "s": (1.0, (0, 1, 0)),
    "ms": (0.001, (0, 1, 0)),
    "min": (60.0, (0, 1, 0)),
    "h": (3600.0, (0, 1, 0)),
    "rad": (1.0, (0, 0, 1)),
    "deg": (math.pi / 180.0, (0, 0, 1)),
    "kn": (1852.0 / 3600.0, (1, -1, 0)),
    "kt": (1852.0 / 3600.0, (1, -1, 0)),
    "kts": (1852.0 / 3600.0, (1, -1, 0)),
    "mph": (1609.344 / 3600.0, (1, -1, 0)),
    "kph": (1000.0 / 3600.0, (1, -1, 0)),
    "g": (9.80665, (1, -2, 0)),
}

_NUMBER = r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?"
_QUANTITY = re.compile(rf"^\s*({_NUMBER})\s*(.*?)\s*$")
_FACTOR = re.compile(r"^([A-Za-z]+|1)(?:\^?([+-]?\d+))?$")


class UnitError(ValueError):
    """A quantity string cannot be read, or its unit has the wrong dimension."""


def parse_unit(expr: str) -> tuple[float, Dim]:
    """Factor to SI and dimension exponents of a unit expression such as ``m/s^2``."""
    text = expr.strip()
    if not text:
        return 1.0, (0, 0, 0)
    tokens = re.split(r"\s*([*/])\s*|\s+", text)
    factor, dims, sign = 1.0, [0, 0, 0], 1
    expect_factor = True
    for tok in tokens:
        if tok is None or tok == "":
            continue
        if tok in ("*", "/"):
            if expect_factor:
                raise UnitError(f"unit {expr!r} has an operator without a unit before it")
            sign = 1 if tok == "*" else -1
            expect_factor = True
            continue
        m = _FACTOR.match(tok)
        if m is None or m.group(1) not in UNITS:
            known = ", ".join(sorted(UNITS))
            raise UnitError(f"unknown unit {tok!r} in {expr!r} (known units: {known})")
        power = int(m.group(2)) if m.group(2) else 1
        if abs(power) > 4:
            raise UnitError(f"unit power {power} in {expr!r} is out of range")
        f, d = UNITS[m.group(1)]
        factor *= f ** (sign * power)
        for k in range(3):
            dims[k] += sign * power * d[k]
        sign = 1
        expect_factor = False
    if expect_factor:
        raise UnitError(f"unit {expr!r} ends with an operator")
    return factor, (dims[0], dims[1], dims[2])


def dimension_matches(given: Dim, expected: Dim) -> bool:
    """True when a unit of dimension ``given`` may be used for a key of dimension ``expected``.

    Radians are dimensionless: a unit without an angle matches a key whose dimension has one
    (``1/s`` for ``rad/s``), but a unit with an angle must match exactly.
    """
    if given[:2] != expected[:2]:
        return False
    return given[2] == expected[2] or given[2] == 0


def to_si(value: str, dimension: str) -> float:
    """SI value of a quantity string such as ``"62 kn"`` for a key of the given dimension."""
    dim = DIMENSIONS[dimension]
    m = _QUANTITY.match(value)
    if m is None:
        raise UnitError(f"{value!r} is not a number followed by a unit, e.g. '3 {dim.si}'")
    number = float(m.group(1))
    factor, given = parse_unit(m.group(2))
    if not dimension_matches(given, dim.exponents):
        raise UnitError(
            f"{value!r} has the dimension of {describe(given)}, expected {dim.name} "
            f"(e.g. '{number:g} {dim.si}')"
        )
    result = number * factor
    if not math.isfinite(result):
        raise UnitError(f"{value!r} is not a finite quantity")
    return result


def describe(exponents: Dim) -> str:
    """Readable name of a dimension given by its exponents."""
    for d in DIMENSIONS.values():
        if d.exponents == exponents:
            return d.name
    parts = []
    for sym, e in zip(("m", "s", "rad"), exponents, strict=True):
        if e:
            parts.append(sym if e == 1 else f"{sym}^{e}")
    return " ".join(parts) or "dimensionless"

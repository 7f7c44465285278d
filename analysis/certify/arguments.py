"""Checks of the arguments of the certified formulas; each error names the variable and the
range the thesis requires."""

from __future__ import annotations

import math

C_MAX = 1.0 / math.sqrt(2.0)  # Lemma 1 needs 0 < c < 1/sqrt(2)


def positive(name: str, value: float) -> float:
    value = float(value)
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name} = {value!r}, but a finite positive number was expected")
    return value


def nonneg(name: str, value: float) -> float:
    value = float(value)
    if not (math.isfinite(value) and value >= 0.0):
        raise ValueError(f"{name} = {value!r}, but a finite number >= 0 was expected")
    return value


def finite(name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} = {value!r}, but a finite number was expected")
    return value


def unit_open(name: str, value: float) -> float:
    value = float(value)
    if not (0.0 < value < 1.0):
        raise ValueError(f"{name} = {value!r}, but 0 < {name} < 1 was expected")
    return value


def design_c(c: float) -> float:
    """The design constant c of Lemma 1: 0 < c < 1/sqrt(2)."""
    c = float(c)
    if not (0.0 < c < C_MAX):
        raise ValueError(f"c = {c!r}, but Lemma 1 needs 0 < c < 1/sqrt(2) ≈ 0.707")
    return c


def fleet(n: int, n_leaders: int) -> tuple[int, int]:
    """(n, n_leaders) with n >= 2 vehicles and 1 <= n_leaders <= n (Section 4.1.1)."""
    if isinstance(n, bool) or int(n) != n or n < 2:
        raise ValueError(f"n = {n!r}, but an integer number of vehicles n >= 2 was expected")
    if isinstance(n_leaders, bool) or int(n_leaders) != n_leaders or not 1 <= n_leaders <= n:
        raise ValueError(f"n_leaders = {n_leaders!r}, but an integer 1 <= n_leaders <= n = {n}")
    return int(n), int(n_leaders)


def check_rho_k(value: float) -> float:
    """The constant rho_k >= 2 of (4.9)."""
    value = float(value)
    if not (math.isfinite(value) and value >= 2.0):
        raise ValueError(f"rho_k = {value!r}, but (4.9) needs rho_k >= 2")
    return value

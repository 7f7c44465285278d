"""The caller's side of variable access: the signals of an interface (floats in SI or the FMU's
own units, in ``input_names`` / ``output_names`` order) against the page slots of the variables
the worker exchanges (:mod:`analysis.fmu.variables`). Pure functions on numpy arrays of shape
(..., n): the host (:mod:`analysis.fmu.host`) adds the instance and time to what they find.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from analysis.errors import FMUError
from analysis.fmu.description import Interface
from analysis.fmu.variables import (
    check_value,
    exchange,
    fmi_type,
    from_slots,
    is_fmi3,
    slot_bits,
)


class Signals:
    """The interface's signals of ``md`` and the exchanged variables they are elements of:
    ``si = factor * fmu_value + offset`` for each signal."""

    def __init__(self, md: Any, interface: Interface) -> None:
        fmi3 = is_fmi3(md)
        by_name = {v.name: v for v in md.modelVariables}
        ins, outs = interface.inputs, interface.outputs
        self.names_in, self.names_out = interface.input_names, interface.output_names
        self.inputs = exchange(md, [(s.variable, s.element) for s in ins])
        self.outputs = exchange(md, [(s.variable, s.element) for s in outs])
        self.in_factor = np.array([s.factor for s in ins])
        self.in_offset = np.array([s.offset for s in ins])
        self.out_factor = np.array([s.factor for s in outs])
        self.out_offset = np.array([s.offset for s in outs])
        self.convert = not (
            np.all(self.in_factor == 1) and np.all(self.in_offset == 0)
            and np.all(self.out_factor == 1) and np.all(self.out_offset == 0)
        )  # fmt: skip
        self.in_columns = np.array(self.inputs.columns, dtype=np.intp)
        self.out_columns = np.array(self.outputs.columns, dtype=np.intp)
        self.in_kinds = [fmi_type(by_name[s.variable], fmi3) for s in ins]
        self.out_kinds = [fmi_type(by_name[s.variable], fmi3) for s in outs]
        self.start = np.array(
            [s.factor * s.start + s.offset if s.start is not None else 0.0 for s in ins]
        )

    @property
    def direct(self) -> bool:
        """The page rows are the signal vectors (float64, in order), as compiled code needs."""
        return self.inputs.direct and self.outputs.direct

    def to_fmu(self, u: np.ndarray) -> np.ndarray:
        """Input signals in the FMU's units."""
        return (u - self.in_offset) / self.in_factor if self.convert else u

    def input_problem(self, u: np.ndarray) -> tuple[int, int, str] | None:
        """(row, signal, what is wrong) of the first input of ``u`` (rows, n_inputs) that is
        not finite or not a value of its variable's type (integers whole and within range,
        Booleans 0 or 1); None when there is none."""
        if not np.isfinite(u).all():
            k, i = (int(j) for j in np.argwhere(~np.isfinite(u))[0])
            return k, i, self.not_finite_input(i, float(u[k, i]))
        fmu = self.to_fmu(u)
        for i, kind in enumerate(self.in_kinds):
            if kind is not None and kind.integral:
                x = fmu[:, i]
                bad = (x != np.round(x)) | (x < kind.lo) | (x > kind.hi)
                if bad.any():
                    k = int(np.argmax(bad))
                    try:
                        check_value(float(x[k]), kind, f"input {self.names_in[i]!r}")
                    except FMUError as exc:
                        return k, i, str(exc)
        return None

    def not_finite_input(self, i: int, value: float) -> str:
        return f"input {self.names_in[i]!r} = {value!r}, expected a finite number"

    def input_slots(self, u: np.ndarray, previous: np.ndarray, held: np.ndarray) -> np.ndarray:
        """The page's input slots (rows, n_in) of the checked signals ``u`` (rows, n_inputs):
        ``held`` with the columns of the signals that changed since ``previous`` replaced (the
        others keep their slots, exact for 64-bit integers)."""
        fmu = np.asarray(self.to_fmu(u), dtype=np.float64)
        if self.inputs.direct:
            return fmu.view(np.int64).copy()
        out = held.copy()
        changed = fmu != self.to_fmu(previous)
        for i, column in enumerate(self.in_columns):
            kind = self.in_kinds[i]
            rows = changed[:, i]
            out[rows, column] = fmu[rows, i].astype(kind.slot if kind else "f8").view(np.int64)
        return out

    def start_slot(self, variable: Any, value: float) -> tuple[int, int, list[tuple[int, float]]]:
        """A start value of the scalar input ``variable``: (page column, slot, [(signal, SI
        value)] of the signals that read it); an FMUError says why it cannot be one."""
        column = 0
        for x in self.inputs.variables:
            if x.name == variable.name:
                kind = x.kind
                break
            column += x.size
        else:
            raise FMUError("is not exchanged by this interface")
        if variable.dimensions:
            raise FMUError("only scalar numeric inputs take a start value")
        exact = check_value(value, kind, "value")
        readers = [(i, float(self.in_factor[i] * float(exact) + self.in_offset[i]))
                   for i, c in enumerate(self.in_columns) if c == column]  # fmt: skip
        return column, slot_bits(exact, kind.slot), readers

    def values(self, slots: np.ndarray) -> np.ndarray:
        """The output signals (..., n_outputs), SI, of output slots (..., n_out)."""
        if self.outputs.direct:
            y = slots.view(np.float64)
        else:
            y = from_slots(slots, self.outputs.slot_dtypes)[..., self.out_columns]
        return self.out_factor * y + self.out_offset if self.convert else y

    def exact(self, slots: np.ndarray) -> dict[str, np.ndarray]:
        """The integer and Boolean outputs of output slots (..., n_out), exactly (64-bit ones
        beyond 2^53 too), by name."""
        out = {}
        dtypes = self.outputs.slot_dtypes
        for i, column in enumerate(self.out_columns):
            kind = self.out_kinds[i]
            if kind is not None and kind.integral:
                value = slots[..., column].view(dtypes[column])
                out[self.names_out[i]] = value.astype(np.int64) if dtypes[column] == "f8" else (
                    value.copy())  # fmt: skip
        return out

    def getter(self, i: int) -> str:
        """The get function's type of output signal i (``Float64``, ``Int32``, ...)."""
        kind = self.out_kinds[i]
        return kind.function if kind is not None else "Real"

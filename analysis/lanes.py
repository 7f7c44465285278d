"""Formulas on vectors of lanes: arithmetic written once with Python's operators and emitted
as LLVM vector instructions inside numba kernels (intrinsics), LANES rows at a time, on arrays
stored as columns (k, P), one row of the batch per column, P a multiple of LANES.

The arithmetic is IEEE lane by lane (no fast-math, no contraction), so every row gets the
values a row-by-row evaluation of the same formula gives, to the bit. The same formula
evaluates on float64 scalars and numpy arrays too (:func:`sqrt`, :func:`clamp`), which is how
it runs when numba is disabled.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.core.errors import TypingError

LANES = 8
"""Rows per vector: 8 float64 (one AVX-512 register, two AVX2 ones)."""

VECTOR = ir.VectorType(ir.DoubleType(), LANES)


def padded(rows: int) -> int:
    """The column length P for ``rows`` rows: the next multiple of LANES (at least one)."""
    return -(-max(rows, 1) // LANES) * LANES


def _arithmetic(instruction: str, reflected: bool = False) -> Callable[[Lanes, object], Lanes]:
    """The operator method emitting ``instruction`` (fadd, fsub, fmul, fdiv) on self and the
    other operand (a float constant on every lane, or lanes), ``reflected`` for x op self."""

    def method(self: Lanes, other: object) -> Lanes:
        a, b = (self._of(other), self.v) if reflected else (self.v, self._of(other))
        return Lanes(self.b, getattr(self.b, instruction)(a, b))

    return method


class Lanes:
    """LANES float64 in an LLVM builder, with Python's arithmetic operators."""

    __slots__ = ("b", "v")

    def __init__(self, builder, value) -> None:
        self.b, self.v = builder, value

    def _of(self, x):
        return x.v if isinstance(x, Lanes) else ir.Constant(VECTOR, [float(x)] * LANES)

    __add__, __radd__ = _arithmetic("fadd"), _arithmetic("fadd", reflected=True)
    __sub__, __rsub__ = _arithmetic("fsub"), _arithmetic("fsub", reflected=True)
    __mul__, __rmul__ = _arithmetic("fmul"), _arithmetic("fmul", reflected=True)
    __truediv__, __rtruediv__ = _arithmetic("fdiv"), _arithmetic("fdiv", reflected=True)

    def __neg__(self):
        return Lanes(self.b, self.b.fneg(self.v))

    def sqrt(self) -> Lanes:
        """The square root, correctly rounded like math.sqrt."""
        fn = cgutils.get_or_insert_function(
            self.b.module, ir.FunctionType(VECTOR, [VECTOR]), f"llvm.sqrt.v{LANES}f64"
        )
        return Lanes(self.b, self.b.call(fn, [self.v]))

    def clamp(self, lo: Lanes, hi: Lanes) -> Lanes:
        """min(max(x, lo), hi) as numba's max and min (the second argument if it compares
        greater, resp. less)."""
        b = self.b
        m = b.select(b.fcmp_ordered(">", lo.v, self.v), lo.v, self.v)
        return Lanes(b, b.select(b.fcmp_ordered("<", hi.v, m), hi.v, m))


def sqrt(x):
    """The square root of lanes, a numpy array or a float (correctly rounded in each)."""
    return x.sqrt() if isinstance(x, Lanes) else np.sqrt(x)


def clamp(x, lo, hi):
    """min(max(x, lo), hi) of lanes, or elementwise of numpy arrays, as numba's max and min."""
    if isinstance(x, Lanes):
        return x.clamp(lo, hi)
    m = np.where(lo > x, lo, x)
    return np.where(hi < m, hi, m)


def splat(builder, x) -> Lanes:
    """The float64 value ``x`` on every lane."""
    undef = ir.Constant(VECTOR, ir.Undefined)
    one = builder.insert_element(undef, x, ir.Constant(ir.IntType(32), 0))
    mask = ir.Constant(ir.VectorType(ir.IntType(32), LANES), [0] * LANES)
    return Lanes(builder, builder.shuffle_vector(one, undef, mask))


def check_columns(what: str, arrays: Sequence[types.Type]) -> None:
    """Typing check of an intrinsic's column arrays: C-contiguous float64."""
    if not all(isinstance(a, types.Array) and a.layout == "C" and a.dtype == types.float64
               for a in arrays):  # fmt: skip
        raise TypingError(f"{what}: C-contiguous float64 arrays expected")


class Columns:
    """A (k, P) C-contiguous float64 column array inside a kernel being emitted."""

    def __init__(self, context, builder, ty, value) -> None:
        self.array = context.make_array(ty)(context, builder, value)
        self.b, self.intp = builder, context.get_value_type(types.intp)
        self.rows = builder.extract_value(self.array.shape, 0)
        self.length = builder.extract_value(self.array.shape, 1)

    def _at(self, row: int, first):
        b = self.b
        at = b.add(b.mul(ir.Constant(self.intp, row), self.length), first)
        return b.bitcast(b.gep(self.array.data, [at]), VECTOR.as_pointer())

    def load(self, first, row: int, count: int) -> list[Lanes]:
        """Rows row .. row + count - 1 at the columns first .. first + LANES - 1."""
        return [Lanes(self.b, self.b.load(self._at(row + j, first), align=8))
                for j in range(count)]  # fmt: skip

    def store(self, first, row: int, values: Sequence[Lanes]) -> None:
        """``values`` into rows row, row + 1, ... at the columns first .. first + LANES - 1."""
        for j, x in enumerate(values):
            self.b.store(x.v, self._at(row + j, first), align=8)

    def scalar(self, flat: int) -> Lanes:
        """Element ``flat`` (row-major) of the array, on every lane."""
        return splat(self.b, self.b.load(self.b.gep(self.array.data,
                                                    [ir.Constant(self.intp, flat)])))  # fmt: skip


def for_blocks(builder, columns: Columns, body: Callable[[object], None]) -> None:
    """``body(first)`` for every block of LANES columns (first = its first column)."""
    width = ir.Constant(columns.intp, LANES)
    with cgutils.for_range(builder, builder.sdiv(columns.length, width)) as block:
        body(builder.mul(block.index, width))

"""Formulas on vectors of lanes: arithmetic written once with Python's operators and emitted
as LLVM vector instructions inside numba kernels (intrinsics), LANES rows at a time, on arrays
stored as columns (k, P), one row of the batch per column, P a multiple of LANES.

The arithmetic is IEEE lane by lane (no fast-math, no contraction), so every row gets the
values a row-by-row evaluation of the same formula gives, to the bit. The same formula
evaluates on float64 scalars and numpy arrays too (:func:`sqrt`, :func:`clamp`), which is how
it runs when numba is disabled.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.core.errors import TypingError
from numba.extending import overload

LANES = 8
"""Rows per vector: 8 float64 (one AVX-512 register, two AVX2 ones)."""

VECTOR = ir.VectorType(ir.DoubleType(), LANES)
INDEX = ir.VectorType(ir.IntType(64), LANES)
MASK = ir.VectorType(ir.IntType(1), LANES)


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

    def less(self, other) -> ir.Value:
        """The lanes where self < other (ordered, as Python's < on floats)."""
        return self.b.fcmp_ordered("<", self.v, self._of(other))

    def greater(self, other) -> ir.Value:
        """The lanes where self > other (ordered, as Python's > on floats)."""
        return self.b.fcmp_ordered(">", self.v, self._of(other))

    def clamp(self, lo: Lanes, hi: Lanes) -> Lanes:
        """min(max(x, lo), hi) as numba's max and min (the second argument if it compares
        greater, resp. less)."""
        b = self.b
        m = b.select(b.fcmp_ordered(">", lo.v, self.v), lo.v, self.v)
        return Lanes(b, b.select(b.fcmp_ordered("<", hi.v, m), hi.v, m))


def sqrt(x):
    """The square root of lanes, a numpy array or a float (correctly rounded in each)."""
    return x.sqrt() if isinstance(x, Lanes) else np.sqrt(x)


@overload(sqrt, inline="always")
def _sqrt_compiled(x):
    """:func:`sqrt` in compiled code: math.sqrt of a float, so that a formula written with it
    compiles as a scalar kernel and emits vector code on lanes."""
    if isinstance(x, types.Float):
        return lambda x: math.sqrt(x)
    return None


def clamp(x, lo, hi):
    """min(max(x, lo), hi) of lanes, or elementwise of numpy arrays, as numba's max and min."""
    if isinstance(x, Lanes):
        return x.clamp(lo, hi)
    m = np.where(lo > x, lo, x)
    return np.where(hi < m, hi, m)


def splat(builder, x) -> Lanes:
    """The float64 value ``x`` on every lane."""
    return Lanes(builder, _splat(builder, x, VECTOR))


def _splat(builder, x, vector: ir.VectorType) -> ir.Value:
    undef = ir.Constant(vector, ir.Undefined)
    one = builder.insert_element(undef, x, ir.Constant(ir.IntType(32), 0))
    mask = ir.Constant(ir.VectorType(ir.IntType(32), LANES), [0] * LANES)
    return builder.shuffle_vector(one, undef, mask)


def mask_splat(builder, flag: ir.Value) -> ir.Value:
    """The i1 value ``flag`` on every lane (a mask)."""
    return _splat(builder, flag, MASK)


def select(mask: ir.Value, a: Lanes, b: Lanes) -> Lanes:
    """a on the lanes of ``mask``, b elsewhere."""
    return Lanes(a.b, a.b.select(mask, a.v, b.v))


def index_splat(builder, k: ir.Value) -> ir.Value:
    """The i64 value ``k`` on every lane."""
    return _splat(builder, k, INDEX)


def cell_index(x: Lanes, last: ir.Value) -> tuple[ir.Value, Lanes]:
    """(j, float(j)) for j = min(max(int(math.floor(x)), 0), last) as numba computes it, lane
    by lane (``last`` an i64 vector)."""
    b = x.b
    fn = cgutils.get_or_insert_function(
        b.module, ir.FunctionType(VECTOR, [VECTOR]), f"llvm.floor.v{LANES}f64"
    )
    j = b.fptosi(b.call(fn, [x.v]), INDEX)
    zero = ir.Constant(INDEX, [0] * LANES)
    j = b.select(b.icmp_signed(">", j, zero), j, zero)
    j = b.select(b.icmp_signed("<", j, last), j, last)
    return j, Lanes(b, b.sitofp(j, VECTOR))


def gather(builder, data: ir.Value, bases: Sequence[ir.Value], offset: int = 0) -> Lanes:
    """Lane l: the float64 element bases[l] + offset of the array at ``data`` (scalar loads:
    vector gathers are microcoded, and slower than scalar loads, on many x86 cores)."""
    x = ir.Constant(VECTOR, ir.Undefined)
    for lane, base in enumerate(bases):
        at = builder.add(base, ir.Constant(base.type, offset))
        x = builder.insert_element(x, builder.load(builder.gep(data, [at])),
                                   ir.Constant(ir.IntType(32), lane))  # fmt: skip
    return Lanes(builder, x)


def _shuffle(builder, a: ir.Value, b: ir.Value, order: Sequence[int]) -> ir.Value:
    return builder.shuffle_vector(a, b, ir.Constant(ir.VectorType(ir.IntType(32), LANES), order))


def transpose(builder, rows: Sequence[ir.Value]) -> list[ir.Value]:
    """The columns of the LANES x LANES matrix whose rows are ``rows``. Stage w (4, 2, 1) moves
    every element whose row and column differ in bit w across the diagonal of its 2w x 2w block
    (row ^ w, column ^ w): after the three, (r, c) is at (c, r)."""
    x = list(rows)
    for w in (4, 2, 1):
        upper = [k + LANES - w if k & w else k for k in range(LANES)]
        lower = [k + LANES if k & w else k + w for k in range(LANES)]
        for a in (a for a in range(LANES) if not a & w):
            x[a], x[a + w] = (_shuffle(builder, x[a], x[a + w], upper),
                              _shuffle(builder, x[a], x[a + w], lower))  # fmt: skip
    return x


def _mask(valid: int) -> ir.Constant:
    return ir.Constant(MASK, [1 if k < valid else 0 for k in range(LANES)])


def _vector_at(builder, data: ir.Value, at: ir.Value) -> ir.Value:
    return builder.bitcast(builder.gep(data, [at]), VECTOR.as_pointer())


def load_rows(builder, data: ir.Value, bases: Sequence[ir.Value], count: int) -> list[Lanes]:
    """Lane l of value k (k < count): the float64 element bases[l] + k at ``data``; each lane's
    ``count`` elements are read as vectors (never past them) and transposed."""
    fn = cgutils.get_or_insert_function(
        builder.module,
        ir.FunctionType(VECTOR, [VECTOR.as_pointer(), ir.IntType(32), MASK, VECTOR]),
        f"llvm.masked.load.v{LANES}f64.p0",
    )
    undef = ir.Constant(VECTOR, ir.Undefined)
    out: list[Lanes] = []
    for first in range(0, count, LANES):
        valid = min(LANES, count - first)
        rows = [builder.call(fn, [_vector_at(builder, data, builder.add(base, ir.Constant(
            base.type, first))), ir.Constant(ir.IntType(32), 8), _mask(valid), undef])
            for base in bases]  # fmt: skip
        out += [Lanes(builder, c) for c in transpose(builder, rows)[:valid]]
    return out


def store_rows(builder, data: ir.Value, bases: Sequence[ir.Value], values: Sequence[Lanes]) -> None:
    """Store lane l of values[k] into the float64 element bases[l] + k at ``data`` (transposed,
    then written as vectors, never past the values)."""
    fn = cgutils.get_or_insert_function(
        builder.module,
        ir.FunctionType(ir.VoidType(), [VECTOR, VECTOR.as_pointer(), ir.IntType(32), MASK]),
        f"llvm.masked.store.v{LANES}f64.p0",
    )
    undef = ir.Constant(VECTOR, ir.Undefined)
    for first in range(0, len(values), LANES):
        block = [x.v for x in values[first : first + LANES]]
        valid = len(block)
        rows = transpose(builder, block + [undef] * (LANES - valid))
        for base, row in zip(bases, rows, strict=True):
            at = _vector_at(builder, data, builder.add(base, ir.Constant(base.type, first)))
            builder.call(fn, [row, at, ir.Constant(ir.IntType(32), 8), _mask(valid)])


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

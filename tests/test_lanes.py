"""analysis.lanes: a formula emitted on vectors of lanes gives, row by row, the bits of the same
formula on float64 scalars (numba's min/max for the clamp)."""

from __future__ import annotations

import numpy as np
import pytest
from llvmlite import ir
from numba import njit, types
from numba.core.errors import TypingError
from numba.extending import intrinsic

from analysis import lanes
from analysis.lanes import (
    LANES,
    Columns,
    Lanes,
    cell_index,
    check_columns,
    for_blocks,
    gather,
    load_rows,
    padded,
    select,
    splat,
    store_rows,
)


def _formula(a, b, c, sqrt):
    """Every operator of Lanes, with constants on either side."""
    return [a + b * c, 2.0 - a / b, sqrt(a * a + b * b),
            -a - 1.5 * c, 3.0 / (c - 0.25) + 1.0, a - (b + 0.5) * (2.0 + c)]  # fmt: skip


@intrinsic
def _apply(typingctx, inputs, outputs, lo, hi):
    check_columns("test columns", (inputs, outputs, lo, hi))

    def codegen(context, builder, signature, args):
        x, y, lo_c, hi_c = (
            Columns(context, builder, t, a) for t, a in zip(signature.args, args, strict=True)
        )
        low, high = lo_c.scalar(0), hi_c.scalar(0)

        def block(first):
            a, b, c = x.load(first, 0, 3)
            y.store(first, 0, [*_formula(a, b, c, Lanes.sqrt), a.clamp(low, high)])

        for_blocks(builder, x, block)
        return context.get_dummy_value()

    return types.void(inputs, outputs, lo, hi), codegen


@njit
def _run(inputs, outputs, lo, hi):
    _apply(inputs, outputs, lo, hi)


@njit
def _clamp(x, lo, hi):
    return min(max(x, lo), hi)


def test_lanes_give_the_bits_of_the_python_formula():
    rng = np.random.default_rng(5)
    P = padded(37)
    assert P == 40 and P % LANES == 0
    x = rng.normal(scale=3.0, size=(3, P))
    x[:, :4] = [[0.0, -0.0, 1e-300, np.nan], [1.0, -2.0, 1e300, 1.0], [0.25, 3.0, -1e-10, 0.5]]
    y = np.empty((7, P))
    lo, hi = np.array([[-1.0]]), np.array([[2.0]])
    _run(x, y, lo, hi)
    for col in range(P):  # numpy float64 scalars: IEEE division by zero, as in the kernel
        a, b, c = x[:, col]
        with np.errstate(all="ignore"):
            expected = [*_formula(a, b, c, np.sqrt), _clamp(a, -1.0, 2.0)]
        want = np.array(expected, dtype=np.float64)
        nan = np.isnan(want)  # a NaN's sign bit carries no meaning
        np.testing.assert_array_equal(np.isnan(y[:, col]), nan)
        np.testing.assert_array_equal(y[~nan, col].view(np.int64), want[~nan].view(np.int64))


def test_columns_must_be_c_contiguous_float64():
    with pytest.raises(TypingError, match="C-contiguous float64"):
        _run(np.zeros((3, 8), order="F"), np.zeros((7, 8)), np.zeros((1, 1)), np.zeros((1, 1)))
    with pytest.raises(TypingError, match="C-contiguous float64"):
        _run(np.zeros((3, 8), dtype=np.float32), np.zeros((7, 8)), np.zeros((1, 1)),
             np.zeros((1, 1)))  # fmt: skip


def _mover(width: int):
    """A kernel where lane l reads ``width`` values from src at src_at[l] and writes them to dst
    at dst_at[l]; cells[2 l] receives int(floor(x)) clamped to [0, 5] of x = src[src_at[l]],
    cells[2 l + 1] x where x < 0.5, else -1."""

    @intrinsic
    def move_rows(typingctx, src, src_at, dst, dst_at, cells):
        return types.void(src, src_at, dst, dst_at, cells), codegen

    def codegen(context, builder, signature, args):
        arrays = [context.make_array(t)(context, builder, a)
                  for t, a in zip(signature.args, args, strict=True)]  # fmt: skip
        s, s_at, d, d_at, out = arrays

        def bases(a):
            return [builder.load(builder.gep(a.data, [ir.Constant(ir.IntType(64), k)]))
                    for k in range(LANES)]  # fmt: skip

        values = load_rows(builder, s.data, bases(s_at), width)
        store_rows(builder, d.data, bases(d_at), values)
        first = gather(builder, s.data, bases(s_at))
        five = ir.Constant(lanes.INDEX, [5] * LANES)
        _, j = cell_index(first, five)
        half = splat(builder, ir.Constant(ir.DoubleType(), 0.5))
        minus = splat(builder, ir.Constant(ir.DoubleType(), -1.0))
        store_rows(builder, out.data, [ir.Constant(ir.IntType(64), 2 * k) for k in range(LANES)],
                   [j, select(first.less(half), first, minus)])  # fmt: skip
        return context.get_dummy_value()

    @njit
    def move(src, src_at, dst, dst_at, cells):
        move_rows(src, src_at, dst, dst_at, cells)

    return move


@pytest.mark.parametrize("count", [1, 3, 8, 9, 22, 46])
def test_rows_are_read_and_written_lane_by_lane_and_nowhere_else(count: int):
    """load_rows, transpose and store_rows move each lane's values to its own place, never
    past them (the masked tail); gather, cell_index (numba's clamped int(floor(x))) and select
    lane by lane."""
    rng = np.random.default_rng(count)
    src = rng.uniform(-2.0, 8.0, 8 * count + 40)
    src_at = rng.permutation(8 * count + 40 - count)[:LANES].astype(np.int64)
    dst_at = (np.arange(LANES) * (count + 3) + 1).astype(np.int64)
    dst = np.full(LANES * (count + 3) + 2, np.nan)
    cells = np.full(2 * LANES, np.nan)
    _mover(count)(src, src_at, dst, dst_at, cells)
    expected = np.full_like(dst, np.nan)
    for lane in range(LANES):
        expected[dst_at[lane] : dst_at[lane] + count] = src[src_at[lane] : src_at[lane] + count]
    assert np.array_equal(dst, expected, equal_nan=True)
    x = src[src_at]
    assert np.array_equal(cells[0::2], np.clip(np.floor(x), 0, 5))
    assert np.array_equal(cells[1::2], np.where(x < 0.5, x, -1.0))

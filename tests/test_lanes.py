"""analysis.lanes: a formula emitted on vectors of lanes gives, row by row, the bits of the same
formula on float64 scalars (numba's min/max for the clamp)."""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit, types
from numba.core.errors import TypingError
from numba.extending import intrinsic

from analysis.lanes import LANES, Columns, Lanes, check_columns, for_blocks, padded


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

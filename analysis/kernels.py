"""The options of the package's compiled (numba) kernels."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Literal

from numba import njit


def kernel(
    fn: Callable[..., Any] | None = None, *, inline: Literal["never", "always"] = "never"
) -> Any:
    """``numba.njit`` with the package's options, as ``@kernel`` or ``@kernel(inline=...)``.

    Cached on disk, and with numpy's error model: a float division by zero gives inf or nan,
    as in numpy, instead of raising ZeroDivisionError. The Python model's check of every
    divisor costs up to 10x in the table lookups of the tick loop; a non-finite value reaches
    the plant and ends the flight as a non-finite output instead.
    """
    jit = njit(cache=True, error_model="numpy", inline=inline)
    return jit if fn is None else jit(fn)

"""The options of the package's compiled (numba) kernels."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Literal

from numba import njit


def kernel(
    fn: Callable[..., Any] | None = None,
    *,
    inline: Literal["never", "always"] = "never",
    refcounts: bool = True,
) -> Any:
    """``numba.njit`` with the package's options, as ``@kernel`` or ``@kernel(inline=...)``.

    Cached on disk, and with numpy's error model: a float division by zero gives inf or nan,
    as in numpy, instead of raising ZeroDivisionError. The Python model's check of every
    divisor costs up to 10x in the table lookups of the tick loop; a non-finite value reaches
    the plant and ends the flight as a non-finite output instead.

    ``inline="always"`` for the small lookups and laws called per vehicle and tick (the path
    tables, (3.1)-(3.2), (4.2)-(4.4), the Chapter 6 estimators): a call numba does not inline
    passes its arguments (the tuple of table arrays among them) by value, which cost 45 % of
    the guidance tick.

    ``refcounts=False`` compiles without numba's reference counting, for a loop that slices
    its arrays per vehicle and tick: every array view otherwise costs two atomic operations,
    which also keep the processor from overlapping the work of consecutive vehicles. Such a
    kernel allocates nothing (numba refuses to compile an allocation there); the arrays it
    reads and slices are its caller's.
    """
    options: dict[str, Any] = {"_nrt": refcounts}  # numba's option, private by its name
    jit = njit(cache=True, error_model="numpy", inline=inline, **options)
    return jit if fn is None else jit(fn)

"""The columns of the guidance tick's signal array (B, n, len(SIGNALS)), which the tick
(``analysis.engines.controller.control_tick``) fills, the flight summary folds and the
recorder writes."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

SIGNALS = (
    "ell", "ell_dot", "target", "target", "target", "p_F", "p_F", "p_F", "e_R", "e_R", "Psi",
    "xi", "xi_dot", "chi_I", "u_coord", "v_d", "q_c", "r_c", "v_c", "q_cmd", "r_cmd", "v_cmd",
)  # fmt: skip
"""Columns of the signal array of a tick (vectors take consecutive columns)."""


def signal_views(sig: Array) -> dict[str, Array]:
    """Named views of the (B, n, len(SIGNALS)) signal array of a tick."""
    out: dict[str, Array] = {}
    for j, name in enumerate(SIGNALS):
        if name not in out:
            width = SIGNALS.count(name)
            out[name] = sig[..., j] if width == 1 else sig[..., j : j + width]
    return out

"""How numbers are printed, shared by the certificate's text table and the PDF report.

One function formats every number a reader sees, so that the table of ``fleetcert certify``, its
``--json`` values (formatted) and the PDF agree character for character.
"""

from __future__ import annotations

import math

#: the relation of a condition as typeset (``Condition.relation`` -> text)
RELATION_SYMBOLS = {"<": "<", "<=": "≤", ">": ">", ">=": "≥", "=": "="}


def format_number(x: float | int | str | None) -> str:
    """Four significant digits; NaN or None is "-", infinities are "inf"/"-inf"."""
    if x is None:
        return "-"
    if isinstance(x, str):  # the JSON spelling of infinities
        return x
    x = float(x)
    if math.isnan(x):
        return "-"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return f"{x + 0.0:.4g}"

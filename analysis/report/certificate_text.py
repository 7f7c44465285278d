"""The certificate as ``fleetcert certify`` prints it: a plain-text table, or one JSON object.

Both read the certificate's typed quantities (:class:`analysis.certify.quantities.Quantity`)
and conditions; numbers are formatted by :func:`analysis.report.formatting.format_number`, as
in the PDF.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from analysis import provenance
from analysis.certify.certificate import Certificate
from analysis.certify.conditions import (
    BOTH,
    HYPOTHESIS,
    Status,
    certifying_route,
    route_rows,
    route_verdicts,
)
from analysis.certify.quantities import Quantity
from analysis.missions import Mission
from analysis.report.formatting import format_number


def json_number(x: float) -> float | str | None:
    """A number as JSON has it: NaN is null, infinities are "inf"/"-inf"."""
    x = float(x)
    if math.isnan(x):
        return None
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return x


def certificate_json(cert: Certificate) -> dict[str, Any]:
    """The object of ``fleetcert certify --json``: verdict, quantities (key -> number),
    conditions and notes."""
    quantities: dict[str, Any] = {k: json_number(q.value) for k, q in cert.quantities.items()}
    for key, (a, b) in (
        ("lyapunov_weights_sharp", ("lyapunov_weight_a_sharp", "lyapunov_weight_b_sharp")),
        ("speed_range_sharp", ("speed_range_sharp_lo", "speed_range_sharp_hi")),
    ):
        if a in quantities and b in quantities:
            quantities[key] = [quantities[a], quantities[b]]
    return {
        "tool": provenance.tool(),
        "mission": cert.mission,
        "verdict": cert.verdict.value,
        "routes": {r: s.value for r, s in route_verdicts(cert.conditions).items()},
        "certifying_route": certifying_route(cert.conditions),
        "quantities": quantities,
        "conditions": [
            {
                "id": c.id,
                "description": c.description,
                "equation": c.equation,
                "value": json_number(c.value),
                "relation": c.relation,
                "threshold": json_number(c.threshold),
                "margin": json_number(c.margin),
                "status": c.status.value,
                "role": c.role,
                "route": c.route,
                "note": c.note,
            }
            for c in cert.conditions
        ],
        "notes": cert.notes,
    }


def quantity_line(q: Quantity) -> str:
    """One line of the table's quantities: label, value, unit, equation. An admissible bound
    that is <= 0 reads "none: no gamma_v > 0 satisfies (4.23)" instead of a negative number."""
    if q.admits_nothing:
        return f"  {q.label:<36} none: no {q.admissible_for} > 0 satisfies {q.equation}"
    return f"  {q.label:<36} {format_number(q.value):>12} {q.unit:<6} {q.equation}".rstrip()


def render_table(cert: Certificate) -> str:
    """The certificate as a plain-text table: conditions, quantities, notes and the verdict."""
    rows = [
        ("condition", "equation", "value", "rel", "threshold", "margin", "status", "role", "route")
    ]
    for c in cert.conditions:
        rows.append(
            (
                c.id,
                c.equation,
                format_number(c.value),
                c.relation,
                format_number(c.threshold),
                format_number(c.margin),
                c.status.value,
                c.role,
                c.route,
            )
        )
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = [f"Certificate of mission '{cert.mission}'", ""]
    for k, r in enumerate(rows):
        lines.append("  ".join(s.ljust(w) for s, w in zip(r, widths, strict=True)).rstrip())
        if k == 0:
            lines.append("  ".join("-" * w for w in widths))
    for c in cert.conditions:
        if c.note and c.status is not Status.PASS:
            lines.append(f"  {c.id}: {c.note}")
    lines += ["", "Quantities:"]
    lines += [quantity_line(q) for q in cert.quantities.values()]
    lines += [f"  note: {n}" for n in cert.notes]
    advisory = [
        c.id for c in cert.conditions if c.role != HYPOTHESIS and c.status is not Status.PASS
    ]
    lines.append("")
    for route, status in route_verdicts(cert.conditions).items():
        rows_of = [c for c in route_rows(cert.conditions, route) if c.role == HYPOTHESIS]
        failed = [c.id for c in rows_of if c.status is not Status.PASS]
        label = "all rows" if route == BOTH else f"{route} route"
        lines.append(
            f"{label}: {status.value}"
            + (f" ({len(failed)} of {len(rows_of)} hypothesis rows not met: "
               + ", ".join(failed) + ")" if failed else f" (all {len(rows_of)} hypothesis rows)")
        )  # fmt: skip
    by = certifying_route(cert.conditions)
    lines.append(
        f"VERDICT: {cert.verdict.value}"
        + (f" by the {by} route" if by is not None and by != BOTH else "")
    )
    if advisory:
        lines.append("advisory rows not met (not part of the verdict): " + ", ".join(advisory))
    return "\n".join(lines)


def suggestion_text(lines: list[str], cert: Certificate) -> str:
    """The ``--suggest`` part of the text output: the suggested gains and their certificate."""
    return (
        "\n\nSuggested gains:\n" + "\n".join(f"  {s}" for s in lines) + "\n\n" + render_table(cert)
    )


def suggestion_json(proposed: Mission, lines: list[str], cert: Certificate) -> dict[str, Any]:
    """The ``suggestion`` object of ``--suggest --json``."""
    return {
        "gains": dataclasses.asdict(proposed.gains),
        "certificate": certificate_json(cert),
        "notes": lines,
    }

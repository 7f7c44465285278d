"""Presentation of fleetcert results: figures and, later, reports."""

# the submodules (nothing is re-exported here)
__all__ = [
    "certificate_view",
    "document",
    "flight_figures",
    "formatting",
    "sections",
    "svg",
    "traceability",
]

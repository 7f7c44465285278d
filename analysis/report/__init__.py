"""Presentation of fleetcert results: figures and, later, reports."""

# the submodules (nothing is re-exported here)
__all__ = [
    "autopilot",
    "certificate_view",
    "document",
    "flight_figures",
    "formatting",
    "margin_charts",
    "mission_figures",
    "network_figures",
    "sections",
    "svg",
    "traceability",
]

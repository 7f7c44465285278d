"""Presentation of fleetcert results: the PDF report, figures, and the text and JSON the
commands print."""

# the submodules (nothing is re-exported here)
__all__ = [
    "autopilot",
    "axes",
    "certificate_text",
    "certificate_view",
    "document",
    "flight_figures",
    "fmu_text",
    "formatting",
    "margin_charts",
    "mission_figures",
    "network_figures",
    "paths_text",
    "sections",
    "svg",
    "traceability",
]

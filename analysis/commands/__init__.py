"""Sub-commands of `fleetcert`; each module registers one (see `analysis.cli`)."""

# the submodules (nothing is re-exported here)
__all__ = [
    "certify",
    "examples",
    "fmus",
    "montecarlo",
    "paths",
    "plan",
    "report",
    "simulate",
]

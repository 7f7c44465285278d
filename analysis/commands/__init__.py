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
    "sweep",
    "warmup",
]


def first_paragraph(doc: str | None) -> str:
    """The first paragraph of a module docstring as one line: a command's description."""
    return " ".join((doc or "").split("\n\n")[0].split())

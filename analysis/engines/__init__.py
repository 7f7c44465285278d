"""Flying the fleet: the batch numpy engine and the FMU co-simulation master, one set of laws."""

# the submodules (nothing is re-exported here)
__all__ = [
    "adapters",
    "batch",
    "controller",
    "cosim",
    "dispersions",
    "fleet",
    "flight",
    "plant",
    "results",
    "simulate",
    "summary",
    "tables",
]

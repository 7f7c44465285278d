"""Guidance laws: path following (3.1)-(3.2) and time-critical coordination (4.2)-(4.4)."""

# the submodules (nothing is re-exported here)
__all__ = [
    "coordination",
    "path_following",
]

"""Records of the feasibility conditions (2.3): each bound, its worst value and where it occurs."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class BoundCheck:
    """One inequality of (2.3) evaluated over a path or a speed profile.

    ``worst`` is the value closest to (or furthest past) the bound, ``where`` the arc length
    (m) or desired mission time (s) at which it occurs, named by ``where_name``.
    """

    name: str
    equation: str
    worst: float
    bound: float
    kind: str  # "upper" (worst <= bound) or "lower" (worst >= bound)
    where: float
    where_name: str

    def __post_init__(self) -> None:
        if self.kind not in ("upper", "lower"):
            raise ValueError(f"BoundCheck.kind must be 'upper' or 'lower', got {self.kind!r}")

    @property
    def ok(self) -> bool:
        return self.worst <= self.bound if self.kind == "upper" else self.worst >= self.bound

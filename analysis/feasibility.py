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


def check_unit(c: BoundCheck) -> str:
    """The physical unit a check's values are shown in (angles in rad are shown in deg)."""
    name = c.name
    if "roll rate" in name:
        return "deg/s"
    if "flight-path" in name:
        return "deg"
    if "curvature" in name or "torsion" in name:
        return "1/m"
    if "acceleration" in name:
        return "m/s^2"
    if "speed" in name:
        return "m/s"
    if "margin" in name:
        return "s"
    return "m"

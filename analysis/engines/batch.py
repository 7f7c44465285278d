"""The batch engine: the fleet's airframes as the thesis's model, kinematics (3.10) plus the
saturated second-order autopilot (models/README.md), in numpy over configurations x vehicles.

The step is the one of the built-in ``UAV`` FMU (exact autopilot channels, RK4 for (3.10) at
the internal substep dt of model.toml), with the parameters read from the same model.toml, so
the batch and FMU engines fly the same plant; the guidance runs at the mission's dt with
zero-order hold, as in the co-simulation.
"""

from __future__ import annotations

import time

import numpy as np
from numpy.typing import NDArray

from analysis.engines import plant as model
from analysis.engines.fleet import Fleet

Array = NDArray[np.float64]


def plant_parameters(fleet: Fleet, models_dir=None) -> model.PlantParameters:
    """The UAV model's parameters with the mission's rate limit and speed limits applied
    (the same values the co-simulation sets on the built-in FMU)."""
    lim = fleet.setup
    f = fleet.flying
    return model.PlantParameters.from_model(
        models_dir,
        q_max=lim.rate_limit,
        r_max=lim.rate_limit,
        v_min=float(np.min(lim.v_min[f])),
        v_max=float(np.max(lim.v_max[f])),
    )


class BatchPlant:
    """All flying vehicles of all configurations as one numpy state of shape (B, m)."""

    def __init__(self, params: model.PlantParameters) -> None:
        self.params = params
        self.plant_seconds = 0.0
        self._state: model.PlantState | None = None
        self._cmd: Array | None = None

    def start(self, initial: dict[str, Array]) -> dict[str, Array]:
        self._state = model.initial_state(
            initial["position"],
            initial["heading"],
            initial["flight_path_angle"],
            initial["speed"],
            self.params,
        )
        self._cmd = np.zeros(self._state.shape + (4,))
        return model.outputs(self._state)

    def step(self, t: float, dt: float, commands: Array) -> dict[str, Array]:
        assert self._state is not None and self._cmd is not None
        a = time.perf_counter()
        self._cmd[..., 1:] = commands
        model.step(self._state, self._cmd, None, dt, self.params)
        out = model.outputs(self._state)
        self.plant_seconds += time.perf_counter() - a
        return out

    def close(self) -> None:
        self._state = None

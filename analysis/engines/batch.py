"""The batch engine: the fleet's airframes as the thesis's model, kinematics (3.10) plus the
saturated second-order autopilot (models/README.md), compiled over configurations x vehicles.

The step is the one of the built-in ``UAV`` FMU (exact autopilot channels, RK4 for (3.10) at
the internal substep dt of model.toml), with the parameters read from the same model.toml, so
the batch and FMU engines fly the same plant; the guidance runs at the mission's dt with
zero-order hold, as in the co-simulation.
"""

from __future__ import annotations

import math
import time

import numpy as np
from numpy.typing import NDArray

from analysis.engines import plant as model
from analysis.engines.fleet import Fleet
from analysis.kernels import kernel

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
    """All flying vehicles of all configurations, B x m rows, as the plant's state columns
    (:func:`analysis.engines.plant.state_columns`)."""

    def __init__(self, params: model.PlantParameters) -> None:
        self.params = params
        self.plant_seconds = 0.0
        self._shape: tuple[int, ...] = ()
        self._state: Array | None = None

    def start(self, initial: dict[str, Array]) -> dict[str, Array]:
        state = model.initial_state(
            initial["position"],
            initial["heading"],
            initial["flight_path_angle"],
            initial["speed"],
            self.params,
        )
        self._shape, self._state = state.shape, model.state_columns(state)
        return model.outputs(state)

    def step(self, t: float, dt: float, commands: Array) -> dict[str, Array]:
        assert self._state is not None
        a = time.perf_counter()
        nsub, hs, phi = model.substep_scheme(self.params, dt)
        P = self._state.shape[1]
        cmd = np.zeros((4, P))
        n = math.prod(self._shape)
        cmd[1:, :n] = commands.reshape(n, 3).T
        out = np.empty((model.ATTITUDE_COLUMNS, P))
        model.step_columns(self._state, cmd, np.zeros((3, P)), out, nsub, hs, phi,
                           model.limits(self.params))  # fmt: skip
        result = model.column_outputs(self._state, out, self._shape)
        self.plant_seconds += time.perf_counter() - a
        return result

    def compiled(self, dt: float) -> tuple[int, tuple]:
        """The plant as the compiled tick loop steps it (kind 1, the arguments of
        :func:`step_batch`); valid after :meth:`start`."""
        assert self._state is not None
        nsub, hs, phi = model.substep_scheme(self.params, dt)
        P = self._state.shape[1]
        return 1, (self._state, np.zeros((4, P)), np.zeros((3, P)),
                   np.empty((model.ATTITUDE_COLUMNS, P)), nsub, hs, phi,
                   model.limits(self.params))  # fmt: skip

    def close(self) -> None:
        self._state = None


NO_BATCH = (np.zeros((model.STATE_COLUMNS, 0)), np.zeros((4, 0)), np.zeros((3, 0)),
            np.zeros((model.ATTITUDE_COLUMNS, 0)), 1, 0.0, np.zeros((4, 2, 4)),
            np.zeros((2, 4)))  # fmt: skip
"""The arguments of :func:`step_batch` when the compiled loop steps another plant."""


@kernel
def step_batch(plant, cmds, meas, fly):  # pragma: no cover - compiled
    """One communication step of the batch plant (:meth:`BatchPlant.compiled`) under the fleet's
    commands (B, n, 3) [q, r, v] of the flying vehicles ``fly`` (p_cmd = 0), then its outputs
    into the measurement arrays (position, R_W^I, v, q, r) (B, n, ...); the ground velocity,
    which the guidance does not read, is not computed."""
    state, u, wind, out, nsub, hs, phi, lim = plant
    B, m = cmds.shape[0], fly.shape[0]
    for b in range(B):
        for j in range(m):
            row = b * m + j
            for c in range(3):
                u[1 + c, row] = cmds[b, fly[j], c]
    model.step_columns(state, u, wind, out, nsub, hs, phi, lim)
    for b in range(B):
        for j in range(m):
            row, i = b * m + j, fly[j]
            for a in range(3):
                meas[0][b, i, a] = state[model.POSITION + a, row]
                for c in range(3):
                    meas[1][b, i, a, c] = out[3 * a + c, row]
            meas[2][b, i] = state[model.Y + 3, row]
            meas[3][b, i], meas[4][b, i] = state[model.Y + 1, row], state[model.Y + 2, row]

"""The batch engine: the fleet's airframes as the thesis's model, kinematics (3.10) plus the
saturated second-order autopilot (models/README.md), compiled over configurations x vehicles.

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

    def compiled(self, dt: float) -> tuple[int, tuple]:
        """The plant as the compiled tick loop steps it (kind 1, the arguments of
        :func:`step_batch`); valid after :meth:`start`."""
        assert self._state is not None
        nsub, hs, phi = model.substep_scheme(self.params, dt)
        rows = self._state.rows()
        N = rows[0].shape[0]
        return 1, (*rows, np.zeros((N, 4)), nsub, hs, phi, model.limits(self.params),
                   np.zeros((N, 3, 3)))  # fmt: skip

    def close(self) -> None:
        self._state = None


NO_BATCH = (*(np.zeros((0, k)) for k in (3, 4, 4, 4, 4)), 1, 0.0, np.zeros((4, 2, 4)),
            np.zeros((2, 4)), np.zeros((0, 3, 3)))  # fmt: skip
"""The arguments of :func:`step_batch` when the compiled loop steps another plant."""


@kernel
def step_batch(plant, cmds, meas, fly):  # pragma: no cover - compiled
    """One communication step of the batch plant (:meth:`BatchPlant.compiled`) under the fleet's
    commands (B, n, 3) [q, r, v] of the flying vehicles ``fly`` (p_cmd = 0), then its outputs
    into the measurement arrays (position, R_W^I, v, q, r) (B, n, ...); the ground velocity,
    which the guidance does not read, is not computed."""
    pos, quat, y, yd, u, nsub, hs, phi, lim, R = plant
    B, m = cmds.shape[0], fly.shape[0]
    for b in range(B):
        for j in range(m):
            row = b * m + j
            u[row, 0] = 0.0
            for c in range(3):
                u[row, 1 + c] = cmds[b, fly[j], c]
    model.step_rows(pos, quat, y, yd, u, model.NO_WIND, nsub, hs, phi, lim)
    model.attitude_rows(quat, R)
    for b in range(B):
        for j in range(m):
            row, i = b * m + j, fly[j]
            for a in range(3):
                meas[0][b, i, a] = pos[row, a]
                for c in range(3):
                    meas[1][b, i, a, c] = R[row, a, c]
            meas[2][b, i], meas[3][b, i], meas[4][b, i] = y[row, 3], y[row, 1], y[row, 2]

"""The `UAV` FMU (models/UAV/model.c) as compiled kernels (numba) over any leading batch axes S.

The scheme of the FMU's Co-Simulation step (models/README.md, "UAV"), operation for operation
and in the same order, so that a batch flight reproduces the FMU to the last bit (x86-64): per
communication step h, commands saturated as in `ap_saturate` and n = ceil(h/dt - 1e-9)
substeps hs = h/n; per substep the channels y'' = wn^2 (y_c - y) - 2 zeta wn y' (p, q, r, v)
are propagated exactly (held commands; expm(A hs), and expm(A hs/2) for the RK4 midpoint) and
(3.10) `p_dot = v w1 + wind, R_dot = R hat([p, q, r])` (q_dot = 1/2 q (x) (0, p, q, r)) is
integrated by RK4 on the quaternion of R_W^I with those exact stage rates, renormalizing after
every substep. Parameters: the start values of models/UAV/model.toml, read by
`analysis.fmu.build.load_model` like the FMU build. The kernels run on (N, k) row-major state
arrays, one configuration-vehicle per row, the rows in parallel.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from functools import lru_cache
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from analysis.errors import FleetcertError
from analysis.fmu.build import find_models_dir, load_model
from analysis.kernels import kernel

CHANNELS = ("p", "q", "r", "v")


class PlantParameterError(FleetcertError, ValueError):
    """A plant parameter is unknown or out of range (the FMU would reject it too)."""


@dataclass(frozen=True)
class PlantParameters:
    """Autopilot parameters and internal substep of the UAV FMU, by their FMU names."""

    wn_p: float
    zeta_p: float
    wn_q: float
    zeta_q: float
    wn_r: float
    zeta_r: float
    wn_v: float
    zeta_v: float
    p_max: float
    q_max: float
    r_max: float
    v_min: float
    v_max: float
    dt: float

    def __post_init__(self) -> None:  # the checks of model_check_parameters and ap_check
        positive = [f"wn_{c}" for c in CHANNELS] + [f"zeta_{c}" for c in CHANNELS]
        bad = [n for n in (*positive, "p_max", "q_max", "r_max", "dt") if not getattr(self, n) > 0]
        if not 0.0 < self.v_min < self.v_max:
            bad.append("v_min, v_max (0 < v_min < v_max)")
        if bad:
            raise PlantParameterError(f"plant parameters out of range (> 0 expected): {bad}")

    @classmethod
    def from_model(
        cls, models_dir: Path | str | None = None, **overrides: float
    ) -> PlantParameters:
        """Start values of models/UAV/model.toml (in `find_models_dir()` by default), with
        `overrides` by parameter name, e.g. `from_model(q_max=0.3, v_min=18.0)`."""
        names = [f.name for f in fields(cls)]
        unknown = sorted(set(overrides) - set(names))
        if unknown:
            raise PlantParameterError(
                f"unknown plant parameter(s) {unknown}; expected some of {names} (initial "
                "conditions such as v0, psi0 are arguments of initial_state)"
            )
        folder = find_models_dir() if models_dir is None else Path(models_dir)
        spec = load_model("UAV", folder)
        start = {
            v.name: v.start
            for v in spec.variables
            if v.causality == "parameter" and v.start is not None
        }
        missing = [n for n in names if n not in start]
        if missing:
            raise PlantParameterError(f"{folder / 'UAV' / 'model.toml'}: no parameter {missing}")
        return cls(**{n: float(overrides.get(n, start[n])) for n in names})

    def as_fmu_parameters(self) -> dict[str, float]:
        """The same values by FMU parameter name (to set on a UAV FMU instance)."""
        return {name: float(value) for name, value in asdict(self).items()}


@dataclass
class PlantState:
    """position (S,3) [NED, m], quat (S,4) unit quaternion (w, x, y, z) of R_W^I, y (S,4) the
    channel values (p, q, r [rad/s], v [m/s]) and yd (S,4) their time derivatives; row-major."""

    position: np.ndarray
    quat: np.ndarray
    y: np.ndarray
    yd: np.ndarray

    @property
    def shape(self) -> tuple[int, ...]:
        """The batch shape S."""
        return self.position.shape[:-1]

    def copy(self) -> PlantState:
        """A deep copy."""
        return PlantState(*(np.array(a) for a in (self.position, self.quat, self.y, self.yd)))

    def rows(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(N, k) views of position, quat, y, yd (N = prod S); a non-contiguous array is first
        replaced by a contiguous copy, so that the views write through to the state."""
        for name in ("position", "quat", "y", "yd"):
            a = getattr(self, name)
            if not a.flags.c_contiguous:
                setattr(self, name, np.ascontiguousarray(a))
        n = math.prod(self.shape)
        return tuple(getattr(self, k).reshape(n, -1) for k in ("position", "quat", "y", "yd"))


def _norm(q: np.ndarray) -> np.ndarray:
    """|q| of a (4, ...) quaternion, summed in the order of quat_normalize."""
    return np.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])


def _quat_from_euler(psi: np.ndarray, gamma: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """(4, ...) quaternion of Rz(psi) Ry(gamma) Rx(phi) (quat_from_euler: in NED, gamma > 0
    points w1 = (cos gamma cos psi, cos gamma sin psi, -sin gamma) upwards)."""
    cz, sz, cy, sy = np.cos(psi / 2), np.sin(psi / 2), np.cos(gamma / 2), np.sin(gamma / 2)
    cx, sx = np.cos(phi / 2), np.sin(phi / 2)
    tw, tx, ty, tz = cz * cy, -sz * sy, cz * sy, sz * cy  # qz (x) qy, then (x) qx
    q = np.stack([tw * cx - tx * sx, tw * sx + tx * cx, ty * cx + tz * sx, -ty * sx + tz * cx])
    return q / _norm(q)


def initial_state(
    position: ArrayLike,
    heading: ArrayLike,
    flight_path_angle: ArrayLike,
    speed: ArrayLike,
    params: PlantParameters,
    bank: ArrayLike = 0.0,
    rates: ArrayLike = (0.0, 0.0, 0.0),
) -> PlantState:
    """The state of `model_initialize`: position (...,3), attitude Rz(heading) Ry(flight-path
    angle, > 0 climbing) Rx(bank), channels at rates (...,3) [p, q, r] and airspeed `speed`
    with zero derivatives; the arguments broadcast over the leading axes. (`model_initialize`
    uses none of `params`; they are taken so that a state is made for its plant.)"""
    position, rates, *angles, speed = (
        np.asarray(a, dtype=float)
        for a in (position, rates, heading, flight_path_angle, bank, speed)
    )
    shape = np.broadcast_shapes(
        position.shape[:-1], rates.shape[:-1], speed.shape, *(a.shape for a in angles)
    )
    if not np.all(speed >= 0.0):  # model_check_parameters: v0 >= 0
        raise PlantParameterError("initial airspeed < 0 (or NaN), but v0 >= 0 is expected")
    y = np.zeros((*shape, 4))
    y[..., :3], y[..., 3] = rates, speed
    quat = np.moveaxis(_quat_from_euler(*angles) * np.ones(shape), 0, -1)
    return PlantState(np.array(np.broadcast_to(position, (*shape, 3))), np.ascontiguousarray(quat),
                      y, np.zeros((*shape, 4)))  # fmt: skip


def _transition(wn: float, zeta: float, h: float) -> tuple[float, float, float, float]:
    """expm(A h), A = [[0, 1], [-wn^2, -2 zeta wn]], row-major (second_order_transition)."""
    s, disc = -zeta * wn, wn * wn * (zeta * zeta - 1.0)
    x = disc * h * h
    if abs(x) < 1e-5:
        c, S = 1.0 + x / 2.0 + x * x / 24.0, h * (1.0 + x / 6.0 + x * x / 120.0)
    elif disc < 0.0:
        beta = math.sqrt(-disc)
        c, S = math.cos(beta * h), math.sin(beta * h) / beta
    else:
        beta = math.sqrt(disc)
        c, S = math.cosh(beta * h), math.sinh(beta * h) / beta
    e = math.exp(s * h)
    return e * (c + S * zeta * wn), e * S, -e * S * wn * wn, e * (c - S * zeta * wn)


@lru_cache(maxsize=256)
def substep_scheme(params: PlantParameters, h: float) -> tuple[int, float, np.ndarray]:
    """n substeps of hs = h/n (model_do_step) and phi (4 entries, 2 [hs/2, hs], 4 channels)."""
    if not (h > 0.0 and h / params.dt <= 1e7):
        raise PlantParameterError(
            f"communication step h = {h} s with dt = {params.dt} s: "
            "h > 0 and at most 1e7 substeps are expected"
        )
    n = max(1, math.ceil(h / params.dt - 1e-9))
    hs = h / n
    phi = np.empty((4, 2, 4))  # entry of expm(A t) (row-major), t in (hs/2, hs), channel
    for j, c in enumerate(CHANNELS):
        wn, zeta = getattr(params, f"wn_{c}"), getattr(params, f"zeta_{c}")
        phi[:, 0, j], phi[:, 1, j] = _transition(wn, zeta, 0.5 * hs), _transition(wn, zeta, hs)
    phi.flags.writeable = False
    return n, hs, phi


def step(
    state: PlantState,
    commands: ArrayLike,
    wind: ArrayLike | None,
    h: float,
    params: PlantParameters,
) -> PlantState:
    """Advance `state` IN PLACE by one communication step h (model_do_step) under commands
    (S,4) [p_cmd, q_cmd, r_cmd, v_cmd] and wind (S,3) [m/s, NED; None: calm], both held over
    the step and broadcast to S; returns `state`."""
    nsub, hs, phi = substep_scheme(params, float(h))
    shape = state.shape
    n = math.prod(shape)
    u = np.ascontiguousarray(np.broadcast_to(commands, (*shape, 4)).reshape(n, 4), dtype=float)
    w = NO_WIND if wind is None else np.broadcast_to(wind, (*shape, 3)).reshape(n, 3)
    step_rows(*state.rows(), u, np.ascontiguousarray(w, dtype=float), nsub, hs, phi, limits(params))
    return state


def limits(params: PlantParameters) -> np.ndarray:
    """(2, 4) lower and upper command limits of `ap_saturate` (p, q, r, v)."""
    return np.array(
        [[-params.p_max, -params.q_max, -params.r_max, params.v_min],
         [params.p_max, params.q_max, params.r_max, params.v_max]]
    )  # fmt: skip


def outputs(state: PlantState, wind: ArrayLike | None = None) -> dict[str, np.ndarray]:
    """The FMU's outputs (models/README.md, Conventions) as kin_model_evaluate computes them:
    position (S,3), R_W_I (S,3,3) (from the normalized quaternion), ground velocity (S,3)
    v w1 + wind (wind as in `step`), airspeed v and rates p, q, r (S,)."""
    shape, n = state.shape, math.prod(state.shape)
    _, quat, y, _ = state.rows()
    R, velocity = np.empty((n, 3, 3)), np.empty((n, 3))
    outputs_rows(quat, y, R, velocity)
    if wind is not None:
        velocity += np.broadcast_to(wind, (*shape, 3)).reshape(n, 3)
    out = {"position": state.position.copy(), "R_W_I": R.reshape(*shape, 3, 3)}
    out["velocity"] = velocity.reshape(*shape, 3)
    return out | {name: y[:, i].reshape(shape).copy() for i, name in enumerate(CHANNELS)}


NO_WIND = np.zeros((0, 3))
"""The wind argument of :func:`step_rows` in calm air."""


@kernel(inline="always")
def _kinematics(q, rates, v, wind, n, k):  # pragma: no cover - compiled
    """One RK4 stage of (3.10) as kin_derivatives (lambda = 0), into k (7,): the ground velocity
    v w1 + wind (row n of wind, none if empty), w1 from q/|q|, then 2 q_dot = q (x) (0, p, q, r)
    (the factor 1/2, exact in binary, is applied by the caller). Sums in the order of the C."""
    nq = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    u0, u1, u2, u3 = q[0] / nq, q[1] / nq, q[2] / nq, q[3] / nq  # quat_to_dcm normalizes a copy
    w1 = (1.0 - 2.0 * (u2 * u2 + u3 * u3), 2.0 * (u1 * u2 + u0 * u3), 2.0 * (u1 * u3 - u0 * u2))
    for a in range(3):
        k[a] = v * w1[a] + (wind[n, a] if wind.shape[0] else 0.0)
    p, qq, r = rates[0], rates[1], rates[2]
    k[3] = -(q[1] * p) - q[2] * qq - q[3] * r  # quat_mul(q, (0, omega))
    k[4] = q[0] * p + q[2] * r - q[3] * qq
    k[5] = q[0] * qq - q[1] * r + q[3] * p
    k[6] = q[0] * r + q[1] * qq - q[2] * p


def _step_rows(pos, quat, y, yd, cmd, wind, nsub, hs, phi, lim):  # pragma: no cover - compiled
    """model_do_step on N rows in place: pos (N,3), quat (N,4), y, yd (N,4), commands cmd (N,4)
    saturated to lim (2,4), wind (N,3) or (0,3) calm; nsub substeps of hs, phi of `substep_scheme`.
    Per substep: the channels exactly from the held commands (midpoint and end from the same
    start), then RK4 on (3.10) at stages 0, hs/2, hs/2, hs with acc = ((k1 + 2 k2) + 2 k3) + k4,
    and the quaternion renormalized."""
    u, yh, yf = np.empty(4), np.empty(4), np.empty(4)
    acc, k, qs = np.empty(7), np.empty(7), np.empty(4)
    for n in range(pos.shape[0]):
        for c in range(4):
            u[c] = min(max(cmd[n, c], lim[0, c]), lim[1, c])
        q0, yn, ydn = quat[n], y[n], yd[n]
        for _ in range(nsub):
            for c in range(4):  # second_order_step with u held
                e = yn[c] - u[c]
                yh[c] = phi[0, 0, c] * e + u[c] + phi[1, 0, c] * ydn[c]
                yf[c] = phi[0, 1, c] * e + u[c] + phi[1, 1, c] * ydn[c]
                ydn[c] = phi[2, 1, c] * e + phi[3, 1, c] * ydn[c]
            _kinematics(q0, yn, yn[3], wind, n, acc)
            for j in range(4):
                qs[j] = acc[3 + j] * (0.25 * hs) + q0[j]  # q0 + hs/2 q_dot
            for stage in range(3):
                rates = yf if stage == 2 else yh
                _kinematics(qs, rates, rates[3], wind, n, k)
                if stage < 2:
                    c = 0.25 * hs if stage == 0 else 0.5 * hs
                    for j in range(4):
                        qs[j] = k[3 + j] * c + q0[j]
                    for j in range(7):
                        k[j] *= 2.0
                for j in range(7):
                    acc[j] += k[j]
            for j in range(3):
                pos[n, j] += acc[j] * (hs / 6.0)
            for j in range(4):
                acc[3 + j] = acc[3 + j] * (hs / 12.0) + q0[j]
            nq = math.sqrt(acc[3] * acc[3] + acc[4] * acc[4] + acc[5] * acc[5] + acc[6] * acc[6])
            for j in range(4):
                q0[j] = acc[3 + j] / nq
            for c in range(4):
                yn[c] = yf[c]


step_rows = kernel(_step_rows)


@kernel(inline="always")
def _dcm(w, x, y, z, R):  # pragma: no cover - compiled
    """R (3,3) of quat_to_dcm, which normalizes (w, x, y, z) first."""
    s = math.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / s, x / s, y / s, z / s
    R[0, 0], R[0, 1] = 1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z)
    R[0, 2], R[1, 0] = 2.0 * (x * z + w * y), 2.0 * (x * y + w * z)
    R[1, 1], R[1, 2] = 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)
    R[2, 0], R[2, 1] = 2.0 * (x * z - w * y), 2.0 * (y * z + w * x)
    R[2, 2] = 1.0 - 2.0 * (x * x + y * y)


@kernel
def attitude_rows(quat, R):  # pragma: no cover - compiled
    """R (N,3,3) = quat_to_dcm of quat_normalize(q): the R_W_I output of kin_model_evaluate."""
    for n in range(quat.shape[0]):
        w, x, y, z = quat[n, 0], quat[n, 1], quat[n, 2], quat[n, 3]
        s = math.sqrt(w * w + x * x + y * y + z * z)
        _dcm(w / s, x / s, y / s, z / s, R[n])


@kernel
def outputs_rows(quat, y, R, velocity):  # pragma: no cover - compiled
    """kin_model_evaluate on N rows: velocity (N,3) = v w1 (calm air) from quat_to_dcm of q,
    R (N,3,3) of :func:`attitude_rows`."""
    for n in range(quat.shape[0]):
        _dcm(quat[n, 0], quat[n, 1], quat[n, 2], quat[n, 3], R[n])
        for a in range(3):
            velocity[n, a] = y[n, 3] * R[n, a, 0]
    attitude_rows(quat, R)

"""Numpy port of the `UAV` FMU (models/UAV/model.c), vectorized over any leading batch axes S.

The scheme of the FMU's Co-Simulation step (models/README.md, "UAV"), operation for operation
and in the same order, so that a batch flight reproduces the FMU to the last bit (x86-64): per
communication step h, commands saturated as in `ap_saturate` and n = ceil(h/dt - 1e-9)
substeps hs = h/n; per substep the channels y'' = wn^2 (y_c - y) - 2 zeta wn y' (p, q, r, v)
are propagated exactly (held commands; expm(A hs), and expm(A hs/2) for the RK4 midpoint) and
(3.10) `p_dot = v w1 + wind, R_dot = R hat([p, q, r])` (q_dot = 1/2 q (x) (0, p, q, r)) is
integrated by RK4 on the quaternion of R_W^I with those exact stage rates, renormalizing after
every substep. Parameters: the start values of models/UAV/model.toml, read by
`analysis.fmu.build.load_model` like the FMU build. State arrays are stored component-major
((k, *S) memory seen as (*S, k) views), so the per-component arithmetic runs on contiguous rows.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields
from functools import lru_cache
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from analysis.errors import FleetcertError
from analysis.fmu.build import find_models_dir, load_model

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
        start = {v.name: v.start for v in spec.variables if v.causality == "parameter"}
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
    channel values (p, q, r [rad/s], v [m/s]) and yd (S,4) their time derivatives."""

    position: np.ndarray
    quat: np.ndarray
    y: np.ndarray
    yd: np.ndarray
    _work: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    @property
    def shape(self) -> tuple[int, ...]:
        """The batch shape S."""
        return self.position.shape[:-1]

    def copy(self) -> PlantState:
        """A deep copy, component-major."""
        arrays = (self.position, self.quat, self.y, self.yd)
        return PlantState(*(np.moveaxis(_cm(a).copy(), 0, -1) for a in arrays))


def _cm(a: np.ndarray) -> np.ndarray:
    """(k, *S) view of an (*S, k) array."""
    return np.moveaxis(a, -1, 0)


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
    cm = [np.empty((k, *shape)) for k in (3, 4, 4, 4)]
    cm[0][...] = _cm(np.broadcast_to(position, (*shape, 3)))
    cm[1][...] = _quat_from_euler(*angles)
    cm[2][:3] = _cm(np.broadcast_to(rates, (*shape, 3)))
    cm[2][3] = speed
    cm[3][...] = 0.0
    return PlantState(*(np.moveaxis(a, 0, -1) for a in cm))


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
def _scheme(params: PlantParameters, h: float) -> tuple[int, float, np.ndarray]:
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


def _sum_squares(q: np.ndarray, sq: np.ndarray, out: np.ndarray) -> np.ndarray:
    """((w^2 + x^2) + y^2) + z^2 of a (4, N) q, as quat_normalize (sq: scratch)."""
    np.multiply(q, q, out=sq)
    np.add(sq[0], sq[1], out=out)
    out += sq[2]
    out += sq[3]
    return out


def _kinematics(q, rates, v, wind, k, work: dict[str, np.ndarray]) -> None:
    """One RK4 stage of (3.10) as kin_derivatives (lambda = 0), into k (7, ...): the ground
    velocity v w1 + wind, w1 from q/|q|, then 2 q_dot = q (x) (0, p, q, r) (the factor 1/2,
    exact in binary, is applied by the caller). Every sum is formed in the order of the C."""
    sq, t, tmp = work["sq"], work["t"], work["tmp"]
    o = work["o"].reshape(4, 3, -1)
    np.sqrt(_sum_squares(q, sq, tmp), out=tmp)
    u = np.divide(q, tmp, out=sq)  # quat_to_dcm normalizes a copy
    # w1 = first column of quat_to_dcm: 1 - 2 (yy + zz), 2 (xy + wz), 2 (xz - wy)
    np.multiply(u[2:0:-1], u[2], out=t[:2])
    t[:2] += np.multiply(u[3::-3], u[3], out=o[0, :2])
    np.subtract(np.multiply(u[1], u[3], out=t[2]), np.multiply(u[0], u[2], out=tmp), out=t[2])
    t *= 2.0
    np.subtract(1.0, t[0], out=t[0])
    np.multiply(v, t, out=k[:3])
    if wind is not None:
        k[:3] += wind
    # quat_mul(q, (0, omega)) from the products o[i, j] = q_i omega_j
    np.multiply(q[:, None], rates, out=o)
    np.negative(o[1, 0], out=k[3])
    k[3] -= o[2, 1]
    k[3] -= o[3, 2]
    np.add(o[0, 0], o[2, 2], out=k[4])
    k[4] -= o[3, 1]
    np.subtract(o[0, 1], o[1, 2], out=k[5])
    k[5] += o[3, 0]
    np.add(o[0, 2], o[1, 1], out=k[6])
    k[6] -= o[2, 0]


def _rows(state: PlantState, name: str, n: int) -> np.ndarray:
    """The (k, n) rows of state array `name` (S, k), as a view; an array that is not stored
    component-major is first replaced by a component-major copy."""
    a = getattr(state, name)
    rows = a.reshape(n, a.shape[-1]).T
    if not np.may_share_memory(rows, a) or not rows.flags.c_contiguous:
        setattr(state, name, np.moveaxis(np.array(_cm(a), order="C"), 0, -1))
        rows = getattr(state, name).reshape(n, a.shape[-1]).T
    return rows


def _workspace(state: PlantState, n: int) -> dict[str, np.ndarray]:
    """Scratch arrays of `step` for n elements, kept with the state (no allocation per step)."""
    if state._work.get("n") != n:
        sizes = dict(acc=7, k=7, qs=4, sq=4, t=3, tmp=1, sat=4, e=4, ys=8, o=12, wind=3)
        state._work = {name: np.empty((rows, n)) for name, rows in sizes.items()}
        state._work.update(n=n, tmp=state._work["tmp"][0], ys=state._work["ys"].reshape(2, 4, n))
    return state._work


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
    nsub, hs, phi = _scheme(params, float(h))
    shape = state.shape
    n = math.prod(shape)
    work = _workspace(state, n)
    lo = np.array([-params.p_max, -params.q_max, -params.r_max, params.v_min])[:, None]
    hi = np.array([params.p_max, params.q_max, params.r_max, params.v_max])[:, None]
    commands = np.broadcast_to(commands, (*shape, 4)).reshape(n, 4).T
    u = np.clip(commands, lo, hi, out=work["sat"])
    if wind is not None:
        np.copyto(work["wind"], np.broadcast_to(wind, (*shape, 3)).reshape(n, 3).T)
        wind = work["wind"]
    ph00, ph01, ph10, ph11 = phi[..., None]  # (2 [half, full], 4, 1)
    pos, q0, y, yd = (_rows(state, name, n) for name in ("position", "quat", "y", "yd"))
    acc, k, qs, e, ys = work["acc"], work["k"], work["qs"], work["e"], work["ys"]
    tmp = work["o"][:8].reshape(2, 4, n)
    weights = np.array([hs / 6.0] * 3 + [hs / 12.0] * 4)[:, None]  # hs/6, on 2 q_dot: hs/12
    for _ in range(nsub):
        # second_order_step with u held: midpoint (hs/2) and end (hs) from the same start
        np.subtract(y, u, out=e)
        np.multiply(ph00, e, out=ys)
        ys += u
        ys += np.multiply(ph01, yd, out=tmp)
        np.multiply(ph11[1], yd, out=tmp[0])
        np.multiply(ph10[1], e, out=yd)
        yd += tmp[0]
        # RK4 stages at 0, hs/2, hs/2, hs; acc = ((k1 + 2 k2) + 2 k3) + k4
        _kinematics(q0, y[:3], y[3], wind, acc, work)
        np.add(np.multiply(acc[3:], 0.25 * hs, out=qs), q0, out=qs)  # q0 + hs/2 q_dot
        for rates, c in ((ys[0], 0.25 * hs), (ys[0], 0.5 * hs), (ys[1], None)):
            _kinematics(qs, rates[:3], rates[3], wind, k, work)
            if c is not None:
                np.add(np.multiply(k[3:], c, out=qs), q0, out=qs)
                k *= 2.0
            acc += k
        acc *= weights
        pos += acc[:3]
        acc[3:] += q0
        np.divide(acc[3:], np.sqrt(_sum_squares(acc[3:], work["sq"], work["tmp"])), out=q0)
        y[...] = ys[1]
    return state


def _dcm(q: np.ndarray) -> np.ndarray:
    """(3, 3, n) R_W^I of the (4, n) q, normalized first, as quat_to_dcm."""
    w, x, y, z = q / _norm(q)
    R = [
        [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)],
        [2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)],
        [2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)],
    ]
    return np.array(R)


def outputs(state: PlantState, wind: ArrayLike | None = None) -> dict[str, np.ndarray]:
    """The FMU's outputs (models/README.md, Conventions) as kin_model_evaluate computes them:
    position (S,3), R_W_I (S,3,3) (from the normalized quaternion), ground velocity (S,3)
    v w1 + wind (wind as in `step`), airspeed v and rates p, q, r (S,)."""
    shape, n = state.shape, math.prod(state.shape)
    q = state.quat.reshape(n, 4).T
    y = state.y.reshape(n, 4).T
    velocity = y[3] * _dcm(q)[:, 0]  # kin_derivatives
    if wind is not None:
        velocity += np.broadcast_to(wind, (*shape, 3)).reshape(n, 3).T
    R = _dcm(q / _norm(q))  # quat_normalize, then quat_to_dcm (normalizing again)
    out = {"position": state.position.copy(), "R_W_I": np.moveaxis(R, 2, 0).reshape(*shape, 3, 3)}
    out["velocity"] = velocity.T.reshape(*shape, 3)
    return out | {name: y[i].reshape(shape).copy() for i, name in enumerate(CHANNELS)}

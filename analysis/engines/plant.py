"""The `UAV` FMU (models/UAV/model.c) as compiled kernels (numba) over any leading batch axes S.

The scheme of the FMU's Co-Simulation step (models/README.md, "UAV"), operation for operation
and in the same order, so that a batch flight reproduces the FMU to the last bit (x86-64): per
communication step h, commands saturated as in `ap_saturate` and n = ceil(h/dt - 1e-9)
substeps hs = h/n; per substep the channels y'' = wn^2 (y_c - y) - 2 zeta wn y' (p, q, r, v)
are propagated exactly (held commands; expm(A hs), and expm(A hs/2) for the RK4 midpoint) and
(3.10) `p_dot = v w1 + wind, R_dot = R hat([p, q, r])` (q_dot = 1/2 q (x) (0, p, q, r)) is
integrated by RK4 on the quaternion of R_W^I with those exact stage rates, renormalizing after
every substep. Parameters: the start values of models/UAV/model.toml, read by
`analysis.fmu.build.load_model` like the FMU build. The compiled step runs on the state as
columns, one configuration-vehicle per column (:func:`state_columns`), LANES columns per vector
instruction: the formulas are written once, below, with Python's operators on vectors of lanes,
and emitted as LLVM IR inside the numba kernel :func:`step_columns`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from functools import lru_cache
from pathlib import Path

import numpy as np
from llvmlite import ir
from numba import types
from numba.core import cgutils, config
from numba.extending import intrinsic
from numpy.typing import ArrayLike

from analysis.errors import FleetcertError
from analysis.fmu.build import find_models_dir, load_model
from analysis.kernels import kernel
from analysis.lanes import LANES, Columns, check_columns, clamp, for_blocks, padded, splat, sqrt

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


POSITION, QUAT, Y, YD = 0, 3, 7, 11
"""First column of each part of the state columns (:func:`state_columns`)."""
STATE_COLUMNS, OUTPUT_COLUMNS, ATTITUDE_COLUMNS = 15, 12, 9
"""The state as (15, P) columns: position (3), quat (4), y (4), yd (4); the outputs as (12, P):
R_W^I row-major (9), then the ground velocity (3), or the attitude alone (9, P). P is a
multiple of LANES."""


def state_columns(state: PlantState) -> np.ndarray:
    """The state as (15, P) columns, one row per column; the padding rows are at rest with the
    unit quaternion (finite values in every lane)."""
    n = math.prod(state.shape)
    cols = np.zeros((STATE_COLUMNS, padded(n)))
    cols[QUAT, n:] = 1.0
    for first, a in zip((POSITION, QUAT, Y, YD), _parts(state), strict=True):
        cols[first : first + a.shape[-1], :n] = a.reshape(n, -1).T
    return cols


def set_state_columns(state: PlantState, cols: np.ndarray) -> None:
    """Write (15, P) columns back into ``state`` (in place, any memory layout)."""
    n = math.prod(state.shape)
    for first, a in zip((POSITION, QUAT, Y, YD), _parts(state), strict=True):
        a[...] = cols[first : first + a.shape[-1], :n].T.reshape(a.shape)


def _parts(state: PlantState) -> tuple[np.ndarray, ...]:
    return state.position, state.quat, state.y, state.yd


def _input_columns(values: ArrayLike | None, shape: tuple[int, ...], k: int, P: int) -> np.ndarray:
    """(k, P) columns of (S, k) values broadcast to S (zeros for None and the padding)."""
    cols = np.zeros((k, P))
    if values is not None:
        n = math.prod(shape)
        cols[:, :n] = np.broadcast_to(np.asarray(values, dtype=float), (*shape, k)).reshape(n, k).T
    return cols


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
    cols = state_columns(state)
    P = cols.shape[1]
    u, w = _input_columns(commands, state.shape, 4, P), _input_columns(wind, state.shape, 3, P)
    step_columns(cols, u, w, np.empty((0, P)), nsub, hs, phi, limits(params))
    set_state_columns(state, cols)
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
    shape = state.shape
    cols = state_columns(state)
    P = cols.shape[1]
    out = np.empty((OUTPUT_COLUMNS, P))
    step_columns(cols, np.zeros((4, P)), _input_columns(wind, shape, 3, P), out, 0, 0.0,
                 np.zeros((4, 2, 4)), np.zeros((2, 4)))  # fmt: skip
    return column_outputs(cols, out, shape)


def column_outputs(
    cols: np.ndarray, out: np.ndarray, shape: tuple[int, ...]
) -> dict[str, np.ndarray]:
    """The outputs of the first prod(S) columns as :func:`outputs` names them, shape S: position
    and the channels from the state columns ``cols``, R_W_I (and the ground velocity if ``out``
    has its 12 rows) from the output columns ``out`` of :func:`step_columns`; copies."""
    n = math.prod(shape)
    s = cols[:, :n]
    result = {"position": np.array(s[POSITION : POSITION + 3].T.reshape(*shape, 3)),
              "R_W_I": np.array(out[:ATTITUDE_COLUMNS, :n].T.reshape(*shape, 3, 3))}  # fmt: skip
    if out.shape[0] == OUTPUT_COLUMNS:
        result["velocity"] = np.array(out[ATTITUDE_COLUMNS:, :n].T.reshape(*shape, 3))
    return result | {c: np.array(s[Y + i].reshape(shape)) for i, c in enumerate(CHANNELS)}


@kernel
def step_columns(state, cmd, wind, out, nsub, hs, phi, lim):  # pragma: no cover - compiled
    """model_do_step on the (15, P) state columns in place: ``nsub`` substeps of ``hs`` under
    the commands cmd (4, P) saturated to lim (2, 4) and the wind (3, P) (zeros: calm), phi of
    :func:`substep_scheme`; then the outputs into ``out``: R_W^I (9 rows) and the ground
    velocity (12 rows), R_W^I alone (9 rows), or none (0 rows)."""
    P = state.shape[1]
    if P % LANES or cmd.shape[1] != P or wind.shape[1] != P or out.shape[1] != P:
        raise ValueError("plant columns: one length P, a multiple of LANES, is expected")
    if state.shape[0] != STATE_COLUMNS or cmd.shape[0] != 4 or wind.shape[0] != 3:
        raise ValueError("plant columns: (15, P) state, (4, P) commands, (3, P) wind expected")
    if out.shape[0] not in (0, ATTITUDE_COLUMNS, OUTPUT_COLUMNS):
        raise ValueError("plant columns: (12, P), (9, P) or (0, P) outputs expected")
    _plant_step(state, cmd, wind, out, nsub, hs, phi, lim)


def _rates(q, rates, wind):
    """One RK4 stage of (3.10) as kin_derivatives (lambda = 0), 7 values: the ground velocity
    v w1 + wind with w1 from q/|q| (quat_to_dcm normalizes a copy), then 2 q_dot =
    q (x) (0, p, q, r) (the factor 1/2, exact in binary, is applied by the caller)."""
    nq = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    u0, u1, u2, u3 = q[0] / nq, q[1] / nq, q[2] / nq, q[3] / nq
    w1 = (1.0 - 2.0 * (u2 * u2 + u3 * u3), 2.0 * (u1 * u2 + u0 * u3), 2.0 * (u1 * u3 - u0 * u2))
    v, p, qq, r = rates[3], rates[0], rates[1], rates[2]
    return [v * w1[a] + wind[a] for a in range(3)] + [
        -(q[1] * p) - q[2] * qq - q[3] * r,  # quat_mul(q, (0, omega))
        q[0] * p + q[2] * r - q[3] * qq,
        q[0] * qq - q[1] * r + q[3] * p,
        q[0] * r + q[1] * qq - q[2] * p,
    ]


def _substep(pos, q, y, yd, u, wind, phi, hs):
    """One substep of model_do_step: the channels exactly from the held commands u (midpoint
    and end from the same start), then RK4 on (3.10) at stages 0, hs/2, hs/2, hs with
    acc = ((k1 + 2 k2) + 2 k3) + k4, and the quaternion renormalized. ``phi[i][t][c]``: entry i
    of expm(A t) (t: hs/2, hs) of channel c; ``hs`` = (hs/4, hs/2, hs/6, hs/12). Returns the
    new (pos, q, y, yd)."""
    yh, yf, yd_next = [], [], []
    for c in range(4):  # second_order_step
        e = y[c] - u[c]
        yh.append(phi[0][0][c] * e + u[c] + phi[1][0][c] * yd[c])
        yf.append(phi[0][1][c] * e + u[c] + phi[1][1][c] * yd[c])
        yd_next.append(phi[2][1][c] * e + phi[3][1][c] * yd[c])
    quarter, half, sixth, twelfth = hs
    acc = _rates(q, y, wind)
    k = _rates([acc[3 + j] * quarter + q[j] for j in range(4)], yh, wind)  # q0 + hs/2 q_dot
    acc = [acc[j] + k[j] * 2.0 for j in range(7)]
    k = _rates([k[3 + j] * quarter + q[j] for j in range(4)], yh, wind)
    acc = [acc[j] + k[j] * 2.0 for j in range(7)]
    k = _rates([k[3 + j] * half + q[j] for j in range(4)], yf, wind)
    acc = [acc[j] + k[j] for j in range(7)]
    qn = [acc[3 + j] * twelfth + q[j] for j in range(4)]
    nq = sqrt(qn[0] * qn[0] + qn[1] * qn[1] + qn[2] * qn[2] + qn[3] * qn[3])
    return [pos[j] + acc[j] * sixth for j in range(3)], [x / nq for x in qn], yf, yd_next


def _dcm(q):
    """R (row-major, 9) of quat_to_dcm, which normalizes q first."""
    s = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    w, x, y, z = q[0] / s, q[1] / s, q[2] / s, q[3] / s
    return [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y),
            2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x),
            2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)]  # fmt: skip


def _attitude(q):
    """The R_W_I output of kin_model_evaluate: quat_to_dcm of quat_normalize(q) (q is
    normalized twice)."""
    s = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    return _dcm([x / s for x in q])


@intrinsic
def _plant_lanes(typingctx, state, cmd, wind, out, nsub, hs, phi, lim):
    """:func:`step_columns` after its checks, LANES rows at a time."""
    check_columns("plant columns", (state, cmd, wind, out, phi, lim))
    sig = types.void(state, cmd, wind, out, types.intp, types.float64, phi, lim)

    def codegen(context, builder, signature, args):
        st, cm, wd, ot, ph, lm = (Columns(context, builder, signature.args[i], args[i])
                                  for i in (0, 1, 2, 3, 6, 7))  # fmt: skip
        n_sub, h = args[4], args[5]
        phi_l = [[[ph.scalar(8 * i + 4 * t + c) for c in range(4)] for t in range(2)]
                 for i in range(4)]  # fmt: skip
        lo, hi = [lm.scalar(c) for c in range(4)], [lm.scalar(4 + c) for c in range(4)]
        hl = splat(builder, h)
        hs_l = (hl * 0.25, hl * 0.5, hl / 6.0, hl / 12.0)
        zero = ir.Constant(ot.intp, 0)
        attitude = builder.icmp_signed("!=", ot.rows, zero)
        velocity = builder.icmp_signed("==", ot.rows, ir.Constant(ot.intp, OUTPUT_COLUMNS))

        def block(first):
            u = [clamp(x, lo[c], hi[c]) for c, x in enumerate(cm.load(first, 0, 4))]
            w = wd.load(first, 0, 3)
            with cgutils.for_range(builder, n_sub):
                new = _substep(st.load(first, POSITION, 3), st.load(first, QUAT, 4),
                               st.load(first, Y, 4), st.load(first, YD, 4), u, w, phi_l,
                               hs_l)  # fmt: skip
                for row, values in zip((POSITION, QUAT, Y, YD), new, strict=True):
                    st.store(first, row, values)
            with builder.if_then(attitude):
                ot.store(first, 0, _attitude(st.load(first, QUAT, 4)))
            with builder.if_then(velocity):  # kin_model_evaluate: v w1 + wind
                q, y = st.load(first, QUAT, 4), st.load(first, Y, 4)
                ot.store(first, ATTITUDE_COLUMNS, _rates(q, y, w)[:3])

        for_blocks(builder, st, block)
        return context.get_dummy_value()

    return sig, codegen


def _plant_columns(state, cmd, wind, out, nsub, hs, phi, lim) -> None:
    """:func:`step_columns` after its checks on numpy columns: the formulas of the vector code
    on float64 arrays, the same values to the bit (the plain-Python plant, numba disabled)."""
    u = [clamp(cmd[c], lim[0, c], lim[1, c]) for c in range(4)]
    w = [wind[a] for a in range(3)]
    phi_l = [[[phi[i, t, c] for c in range(4)] for t in range(2)] for i in range(4)]
    hs_l = (hs * 0.25, hs * 0.5, hs / 6.0, hs / 12.0)
    parts = ((POSITION, 3), (QUAT, 4), (Y, 4), (YD, 4))
    for _ in range(nsub):
        pos, q, y, yd = (list(state[r : r + k]) for r, k in parts)
        new = _substep(pos, q, y, yd, u, w, phi_l, hs_l)
        for (row, k), values in zip(parts, new, strict=True):
            state[row : row + k] = values
    if out.shape[0]:
        out[:ATTITUDE_COLUMNS] = _attitude(list(state[QUAT : QUAT + 4]))
    if out.shape[0] == OUTPUT_COLUMNS:
        q, y = list(state[QUAT : QUAT + 4]), list(state[Y : Y + 4])
        out[ATTITUDE_COLUMNS:] = _rates(q, y, w)[:3]


_plant_step = _plant_columns if config.DISABLE_JIT else _plant_lanes  # type: ignore[attr-defined]
"""The compiled vector code, or the same formulas on numpy arrays where numba is disabled."""

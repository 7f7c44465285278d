"""Command adapters of the FMU master for vendor autopilots (thesis Secs. 3.2 and 4.3).

The guidance (3.2) commands pitch and yaw rates of the velocity frame {W} and the coordination
law (4.2) a ground speed. A commercial autopilot takes body rates and an airspeed, and reports a
body attitude. Per vehicle ([vehicles.adapter]) the master

- builds R_W^I from the FMU's ground velocity and body attitude (`wind_frame`): w1 along the
  ground velocity, w2 the body y axis made orthogonal to w1, w3 = w1 x w2. With zero wind this
  is the classical wind-axes frame of alpha, beta (Beard & McLain (2.6)-(2.7)), so
  R_B^T R_W = `wind_to_body(alpha, beta)`;
- converts the {W} rate commands (0, q_c, r_c) to body rates with R_B^T R_W (`rates_to_body`);
  the roll about w1 is left to the autopilot's bank-to-turn loop;
- converts the ground-speed command to an airspeed through a wind estimate (the FMU's own
  wind outputs, or ``v_g - V_a R_B (cos a cos b, sin b, sin a cos b)``, `estimate_wind`):
  ``V_a,c = |v_c w1 - w_hat|`` (Sec. 4.3), saturated to the airspeed limits before it is sent;
  the ground-speed limits of the coordination law (4.2) become those the airspeed limits give
  in the estimated wind (`groundspeed_of_airspeed`, intersected with the mission's), so that
  its anti-windup signal v_cmd - v_c is the one of the saturated airspeed command;
- measures the {W} rates q, r from the change of R_W^I over a step (what the guidance sees);
- runs the secondary guidance loop of Sec. 3.2 (`SecondaryLoop`): when the distance d to the
  path exceeds c c1, the vehicle is outside Omega_pf of (3.7) (there |p_F| <= c c1, and
  |p_F| >= d), and a heading-to-target law steers it to a point of the path ahead; below
  c c1 / 2 the commands of (3.2) are handed back. Every switch is logged.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from analysis.errors import FMUError
from analysis.fmu.description import unit_conversion

Array = NDArray[np.float64]

BODY_QUATERNION = ("qw", "qx", "qy", "qz")
"""Mapping names of the attitude outputs (for an adapter: the body quaternion R_B^I)."""
SIGNAL_UNITS: dict[str, str] = {
    "q_cmd": "rad/s", "r_cmd": "rad/s", "v_cmd": "m/s",
    "wind_n": "m/s", "wind_e": "m/s", "wind_d": "m/s",
    "x": "m", "y": "m", "z": "m", "vx": "m/s", "vy": "m/s", "vz": "m/s", "v": "m/s",
    "qw": "1", "qx": "1", "qy": "1", "qz": "1", "alpha": "rad", "beta": "rad",
    "wind_out_n": "m/s", "wind_out_e": "m/s", "wind_out_d": "m/s",
}  # fmt: skip
INPUTS = ("q_cmd", "r_cmd", "v_cmd")
WIND_INPUTS = ("wind_n", "wind_e", "wind_d")
OUTPUTS = ("x", "y", "z", "vx", "vy", "vz", "v", *BODY_QUATERNION)
AIR_DATA = ("alpha", "beta")
"""Outputs the wind estimator needs (with the attitude, the airspeed and the ground velocity)."""
WIND_OUTPUTS = ("wind_out_n", "wind_out_e", "wind_out_d")


def quaternion_matrix(q: Array) -> Array:
    """R of unit quaternions (..., 4) (w, x, y, z; Hamilton), shape (..., 3, 3)."""
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def wind_to_body(alpha: Array | float, beta: Array | float) -> Array:
    """Wind axes to body axes, R_B^T R_W = R_y(alpha) R_z(-beta) (columns: w1, w2, w3 in body
    components; Beard & McLain (2.6)-(2.7))."""
    a, b = np.asarray(alpha, float), np.asarray(beta, float)
    ca, sa, cb, sb = np.cos(a), np.sin(a), np.cos(b), np.sin(b)
    return np.stack(
        [
            np.stack([ca * cb, -ca * sb, -sa], -1),
            np.stack([sb, cb, np.zeros_like(a)], -1),
            np.stack([sa * cb, -sa * sb, ca], -1),
        ],
        -2,
    )


def wind_frame(v_ground: Array, R_B: Array) -> Array:
    """R_W^I (..., 3, 3): w1 along the ground velocity (..., 3), w2 the body y axis made
    orthogonal to w1, w3 = w1 x w2. A ground speed below 1e-6 m/s takes w1 = body x."""
    speed = np.linalg.norm(v_ground, axis=-1, keepdims=True)
    w1 = np.where(speed > 1e-6, v_ground / np.maximum(speed, 1e-12), R_B[..., :, 0])
    b2 = R_B[..., :, 1]
    w2 = b2 - np.sum(b2 * w1, axis=-1, keepdims=True) * w1
    w2 = w2 / np.linalg.norm(w2, axis=-1, keepdims=True)
    w3 = np.cross(w1, w2)
    return np.stack([w1, w2, w3], axis=-1)


def rates_to_body(q_w: Array, r_w: Array, R_B: Array, R_W: Array) -> tuple[Array, Array, Array]:
    """Body rates (p_b, q_b, r_b) of the {W} command (0, q_w, r_w): R_B^T R_W (0, q_w, r_w)."""
    M = np.swapaxes(R_B, -1, -2) @ R_W
    omega = M[..., :, 1] * np.asarray(q_w)[..., None] + M[..., :, 2] * np.asarray(r_w)[..., None]
    return omega[..., 0], omega[..., 1], omega[..., 2]


def estimate_wind(v_ground: Array, airspeed: Array, alpha: Array, beta: Array, R_B: Array) -> Array:
    """Wind (..., 3) in {I}: ground velocity minus the air-relative velocity
    V_a R_B (cos a cos b, sin b, sin a cos b) (Beard & McLain (2.7))."""
    ca, sa, cb, sb = np.cos(alpha), np.sin(alpha), np.cos(beta), np.sin(beta)
    air_body = np.stack([ca * cb, sb, sa * cb], -1) * np.asarray(airspeed)[..., None]
    return v_ground - np.einsum("...ij,...j->...i", R_B, air_body)


def airspeed_command(v_c: Array, w1: Array, wind: Array) -> Array:
    """Airspeed that gives the ground velocity v_c w1 in the wind (Sec. 4.3): |v_c w1 - wind|."""
    return np.linalg.norm(np.asarray(v_c)[..., None] * w1 - wind, axis=-1)


def groundspeed_of_airspeed(airspeed: Array | float, w1: Array, wind: Array) -> Array:
    """Ground speed along w1 that an airspeed gives in the wind, the inverse of
    `airspeed_command`: w1.W + sqrt((w1.W)^2 - |W|^2 + V_a^2) (NaN if the wind is stronger)."""
    along = np.sum(w1 * wind, axis=-1)
    disc = along**2 - np.sum(wind * wind, axis=-1) + np.asarray(airspeed, float) ** 2
    return np.where(disc >= 0.0, along + np.sqrt(np.maximum(disc, 0.0)), np.nan)


def vee_log_rates(R_prev: Array, R_now: Array, dt: float) -> Array:
    """Angular velocity of a frame in its own components, from two attitudes dt apart."""
    A = np.swapaxes(R_prev, -1, -2) @ R_now
    cos = np.clip((np.trace(A, axis1=-2, axis2=-1) - 1.0) / 2.0, -1.0, 1.0)
    angle = np.arccos(cos)
    scale = np.where(angle > 1e-9, angle / np.maximum(np.sin(angle), 1e-12), 1.0)
    v = np.stack([A[..., 2, 1] - A[..., 1, 2], A[..., 0, 2] - A[..., 2, 0],
                  A[..., 1, 0] - A[..., 0, 1]], -1)  # fmt: skip
    return 0.5 * scale[..., None] * v / dt


class SecondaryLoop:
    """Heading-to-target guidance outside Omega_pf (3.7) (Sec. 3.2), per vehicle of a group.

    ``paths`` are the path samples (count_i, 3) of the vehicles (with the straight extensions
    beyond the ends that the guidance flies); ``radius`` = c c1 (m);
    ``lookahead`` (m) is how far along the path beyond the closest sample the target lies;
    ``gain`` (1/s) maps the angle between w1 and the line of sight to a {W} rate, saturated
    at ``rate_limit`` (rad/s).
    """

    def __init__(
        self,
        paths: Sequence[Array],
        radius: float,
        rate_limit: float,
        lookahead: float = 150.0,
        gain: float = 0.5,
    ) -> None:
        self.paths = [np.asarray(p, float) for p in paths]
        self._arc = [
            np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
            for p in self.paths
        ]
        self.radius, self.rate_limit = radius, rate_limit
        self.lookahead, self.gain = lookahead, gain
        self.active = np.zeros(len(self.paths), dtype=bool)

    def distance_and_target(self, k: int, position: Array) -> tuple[float, Array]:
        """Distance from ``position`` to path k (closest sample) and the target ahead of it."""
        pts, arc = self.paths[k], self._arc[k]
        j = int(np.argmin(np.sum((pts - position) ** 2, axis=1)))
        m = min(int(np.searchsorted(arc, arc[j] + self.lookahead)), len(pts) - 1)
        return float(np.linalg.norm(pts[j] - position)), pts[m]

    def rates(self, R_W: Array, position: Array, target: Array) -> tuple[float, float]:
        """{W} rates (q, r) turning w1 toward ``target``: gain * R_W^T (w1 x los), saturated."""
        los = target - position
        los = los / max(float(np.linalg.norm(los)), 1e-9)
        omega = R_W.T @ np.cross(R_W[:, 0], los) * self.gain
        q, r = np.clip(omega[1:], -self.rate_limit, self.rate_limit)
        return float(q), float(r)


@dataclass
class AdapterSwitch:
    """One logged adapter event (e.g. an airspeed command saturated)."""

    t: float
    vehicle: str
    what: str


class VendorAdapter:
    """The adapters of one FMU group (rows = its vehicles), over a raw interface.

    ``config`` is a mission's Adapter; ``mapping`` the group's {name: (variable, unit)};
    ``md`` the FMU's model description; ``input_names`` / ``output_names`` the raw interface.
    """

    def __init__(
        self,
        config: Any,
        mapping: Mapping[str, tuple[str, str | None]],
        md: Any,
        input_names: Sequence[str],
        output_names: Sequence[str],
        names: Sequence[str],
        airspeed_limits: tuple[float, float],
        secondary: SecondaryLoop | None = None,
    ) -> None:
        self.config = config
        self.secondary = secondary if config.secondary_loop else None
        self.ground_limits: tuple[Array, Array] | None = None
        self.names = list(names)
        self.va_min, self.va_max = airspeed_limits
        by_name = {v.name: v for v in md.modelVariables}

        def column(name: str, table: Sequence[str]) -> tuple[int, float, float]:
            variable, unit = mapping.get(name, (name, None))
            if variable not in table:
                raise FMUError(
                    f"[vehicles.adapter] needs {name!r}: FMU variable {variable!r} is not among "
                    f"its {'inputs' if table is input_names else 'outputs'} "
                    f"(map it in [vehicles.mapping])"
                )
            v = by_name[variable]
            declared = v.unit or (v.declaredType.unit if v.declaredType is not None else None)
            f, o = unit_conversion(declared or unit, SIGNAL_UNITS[name], md.unitDefinitions,
                                   f"{name!r} (FMU variable {variable!r})")  # fmt: skip
            return table.index(variable), f, o

        ins = INPUTS + (WIND_INPUTS if any(config.wind) else ())
        outs = OUTPUTS + (WIND_OUTPUTS if config.wind_estimate == "fmu" else AIR_DATA)
        self._in = {n: column(n, input_names) for n in ins}
        self._out = {n: column(n, output_names) for n in outs}
        self.n_inputs = len(input_names)
        self.R_W_prev: Array | None = None
        self.R_W: Array | None = None
        self.meas: dict[str, Array] = {}
        self.events: list[AdapterSwitch] = []
        self._saturated = np.zeros(len(self.names), dtype=bool)
        self._wind_hat: Array | None = None

    def _get(self, y: Array, name: str) -> Array:
        j, f, o = self._out[name]
        return f * y[:, j] + o

    def initial_inputs(self, start: Array) -> Array:
        """The raw inputs at instantiation: start values with the steady wind set."""
        u = np.array(start, dtype=float)
        if any(self.config.wind):
            for name, w in zip(WIND_INPUTS, self.config.wind, strict=True):
                j, f, o = self._in[name]
                u[:, j] = (w - o) / f
        return u

    def measure(self, y: Array, dt: float | None) -> dict[str, Array]:
        """Convention measurement (position, R_W_I, v, q, r) from raw outputs (count, n)."""
        pos = np.stack([self._get(y, n) for n in ("x", "y", "z")], -1)
        vg = np.stack([self._get(y, n) for n in ("vx", "vy", "vz")], -1)
        quat = np.stack([self._get(y, n) for n in BODY_QUATERNION], -1)
        R_B = quaternion_matrix(quat)
        airspeed = self._get(y, "v")
        if self.config.attitude == "body":
            R_W = wind_frame(vg, R_B)
            speed = np.linalg.norm(vg, axis=-1)
        else:
            R_W, speed = R_B, airspeed
        if self.config.wind_estimate == "fmu":
            wind = np.stack([self._get(y, n) for n in WIND_OUTPUTS], -1)
        else:
            alpha, beta = self._get(y, "alpha"), self._get(y, "beta")
            wind = estimate_wind(vg, airspeed, alpha, beta, R_B)
        if self._wind_hat is None or dt is None:
            self._wind_hat = wind
        else:  # first-order filter, 2 s: the estimate of the steady wind, not of the gusts
            self._wind_hat = self._wind_hat + min(1.0, dt / 2.0) * (wind - self._wind_hat)
        self.R_W_prev, self.R_W = self.R_W, R_W
        if self.config.speed == "airspeed":
            w1 = R_W[..., :, 0]
            self.ground_limits = (
                groundspeed_of_airspeed(self.va_min, w1, self._wind_hat),
                groundspeed_of_airspeed(self.va_max, w1, self._wind_hat),
            )
        if self.R_W_prev is None or dt is None:
            rates = np.zeros((len(speed), 3))
        else:
            rates = vee_log_rates(self.R_W_prev, R_W, dt)
        self._position = pos
        self.meas = {"R_B": R_B, "airspeed": airspeed}
        return {"position": pos, "R_W_I": R_W, "v": speed, "q": rates[:, 1], "r": rates[:, 2]}

    def inputs(self, t: float, commands: Array, base: Array) -> Array:
        """Raw FMU inputs (count, n_inputs) for the {W}/groundspeed commands (count, 3)."""
        assert self.R_W is not None and self._wind_hat is not None, "measure() comes first"
        u = np.array(base, dtype=float)
        q_c, r_c, v_c = commands[:, 0].copy(), commands[:, 1].copy(), commands[:, 2]
        if self.secondary is not None:
            self._secondary(t, q_c, r_c)
        if self.config.rate_frame == "body":
            _, q_c, r_c = rates_to_body(q_c, r_c, self.meas["R_B"], self.R_W)
        if self.config.speed == "airspeed":
            w1 = self.R_W[..., :, 0]
            v_air = airspeed_command(v_c, w1, self._wind_hat)
            sat = (v_air < self.va_min) | (v_air > self.va_max)
            for k in np.flatnonzero(sat != self._saturated):
                state = "saturated" if sat[k] else "back inside the limits"
                self.events.append(
                    AdapterSwitch(
                        t, self.names[k], f"airspeed command {state} ({v_air[k]:.2f} m/s)"
                    )
                )
            self._saturated = sat
            v_c = np.clip(v_air, self.va_min, self.va_max)
        for name, x in zip(INPUTS, (q_c, r_c, v_c), strict=True):
            j, f, o = self._in[name]
            u[:, j] = (x - o) / f
        return u

    def _secondary(self, t: float, q_c: Array, r_c: Array) -> None:
        """Replace (q_c, r_c) by the heading-to-target law where the vehicle is outside
        Omega_pf; log every switch (a warning and an AdapterSwitch)."""
        loop = self.secondary
        assert loop is not None and self.R_W is not None
        for k in range(len(q_c)):
            d, target = loop.distance_and_target(k, self._position[k])
            if not loop.active[k] and d > loop.radius:
                loop.active[k] = True
                what = (
                    f"secondary loop ON: {d:.1f} m from the path > c c1 = {loop.radius:.1f} m, "
                    "outside Omega_pf (3.7); heading to the path"
                )
            elif loop.active[k] and d < 0.5 * loop.radius:
                loop.active[k] = False
                what = f"secondary loop OFF: {d:.1f} m from the path; (3.2) resumes"
            else:
                what = ""
            if what:
                self.events.append(AdapterSwitch(t, self.names[k], what))
                warnings.warn(f"t = {t:.2f} s, vehicle {self.names[k]}: {what}", stacklevel=3)
            if loop.active[k]:
                q_c[k], r_c[k] = loop.rates(self.R_W[k], self._position[k], target)

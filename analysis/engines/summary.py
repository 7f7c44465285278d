"""What a flight measured, accumulated tick by tick for every configuration at once: arrival
times (2.4)/(2.5), coordination error, path-following errors, the tracking bounds gamma_q,
gamma_r (2.15) and gamma_v (2.17) over all t and after the transient, separation, speeds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from analysis.engines.signals import SIGNALS
from analysis.guidance.coordination import coordination_error_norm
from analysis.kernels import kernel

Array = NDArray[np.float64]

ZETA_BAND = 0.1
"""The 0.1-error band of ||zeta|| of Sec. 6.2 (a coordination error of about 0.2 s, (C.23))."""


@dataclass
class FlightSummary:
    """Running extremes of one flight over configurations (leading axis B) and vehicles n.

    ``arrival_ell`` (n,) is the abscissa whose crossing by the virtual target is the arrival
    (the path end, or the end of the transition path of a sequential mission, Sec. 4.4.2);
    the arrival spread is the spread of the arrival errors t_i - t_di* (for a simultaneous
    mission, of the arrival times themselves);
    ``flying`` masks the vehicles with an airframe. With ``extremes`` False only the
    coordination outcomes are folded (:meth:`coordination`: the zeta band, the final
    coordination error, the arrivals), which is all a campaign keeps of a flight; the tracking,
    path-following, speed, separation and post-transient extremes are then not recorded.
    """

    arrival_ell: Array
    desired_arrival: Array  # (n,) t_di*: t_d* of a simultaneous mission, the schedule else
    flying: NDArray[np.bool_]
    transient: float
    configs: int
    arrival: Array = field(init=False)
    gamma_all: Array = field(init=False)  # (3, B, n): q, r, v over all t
    gamma_after: Array = field(init=False)  # (3, B, n) over t >= transient
    pF_after: Array = field(init=False)  # (B, n) max |p_F|^2 after the transient
    min_sep: Array = field(init=False)  # (B,) min squared separation
    v_range: Array = field(init=False)  # (2, B, n) min and max of v
    v_jump: Array = field(init=False)  # (B, n) largest tick-to-tick jump of the speed command
    xi_final: Array = field(init=False)
    coord_after: Array = field(init=False)  # (B,) max_t max_ij |xi_i - xi_j| after the transient
    zeta_exit: Array = field(init=False)  # (B,) last t with |zeta| > ZETA_BAND (4.6)
    leader: NDArray[np.bool_] | None = None
    extremes: bool = True
    _last_vc: Array = field(init=False)
    _ell_prev: Array = field(init=False)
    _times: Array = field(init=False)  # [t of the previous tick, t of the last tick]

    def __post_init__(self) -> None:
        B, n = self.configs, len(self.arrival_ell)
        self.arrival = np.full((B, n), np.nan)
        self.gamma_all = np.zeros((3, B, n))
        self.gamma_after = np.full((3, B, n), -np.inf)  # -inf: no sample after the transient
        self.pF_after = np.full((B, n), -np.inf)
        self.min_sep = np.full(B, np.inf)
        self.v_range = np.stack([np.full((B, n), np.inf), np.full((B, n), -np.inf)])
        self.v_jump = np.zeros((B, n))
        self.xi_final = np.full((B, n), np.nan)
        self.coord_after = np.full(B, -np.inf)
        self.zeta_exit = np.zeros(B)
        if self.leader is None:
            self.leader = np.zeros(n, dtype=bool)
        self._last_vc, self._ell_prev = np.zeros((B, n)), np.zeros((B, n))
        self._times = np.zeros(2)

    @property
    def t_end(self) -> float:
        """The time of the last tick folded in."""
        return float(self._times[1])

    def arrays(self) -> tuple:
        """The summary as :func:`summary_tick` folds into it, in place."""
        return (float(self.transient), bool(self.extremes), self.arrival_ell, self.flying,
                self.leader, self._times, self._ell_prev, self._last_vc, self.zeta_exit,
                self.coord_after, self.arrival, self.gamma_all, self.gamma_after, self.pF_after,
                self.v_range, self.v_jump, self.min_sep, self.xi_final)  # fmt: skip

    def coordination(self) -> dict[str, Array]:
        """Per configuration (B,): ``zeta_convergence_time``, the last t with ||zeta|| (4.6)
        above ZETA_BAND (0 if never); ``final_coordination_error``, max_ij |xi_i - xi_j| at
        the last tick; ``arrival_spread``, the spread of the flying vehicles' arrival errors
        (nan unless all of them arrived)."""
        fly = np.flatnonzero(self.flying)
        arr = self.arrival[:, fly] - self.desired_arrival[fly]
        spread = (np.where(np.all(np.isfinite(arr), axis=1), np.ptp(arr, axis=1), np.nan)
                  if fly.size else np.full(self.configs, np.nan))  # fmt: skip
        xi = self.xi_final
        final = np.ptp(xi, axis=1) if xi.shape[1] > 1 else np.zeros(self.configs)
        return {"zeta_convergence_time": self.zeta_exit.copy(),
                "final_coordination_error": final, "arrival_spread": spread}  # fmt: skip

    def per_config(self, names: tuple[str, ...]) -> list[dict[str, Any]]:
        """One JSON-able summary per configuration (vehicles in mission order, flying only);
        the extremes only if they were folded (``extremes``)."""
        fly = [i for i in range(len(names)) if self.flying[i]]
        outcome = self.coordination()
        single = self.xi_final.shape[1] <= 1  # one vehicle: no coordination error
        out = []
        for b in range(self.configs):
            row: dict[str, Any] = {
                "arrival_times": {names[i]: _num(self.arrival[b, i]) for i in fly},
                "arrival_errors": {
                    names[i]: _num(self.arrival[b, i] - self.desired_arrival[i]) for i in fly
                },
                "arrival_spread": _num(outcome["arrival_spread"][b]),
                "final_coordination_error": _num(outcome["final_coordination_error"][b]),
                "zeta_convergence_time": float(outcome["zeta_convergence_time"][b]),
            }
            if self.extremes:
                row |= {
                    "max_coordination_error_after_transient": (
                        0.0 if single else _num(self.coord_after[b])
                    ),
                    "max_p_F_after_transient": _root(self.pF_after[b, fly].max()),
                    "gamma_q": _bounds(self.gamma_all[0, b, fly], self.gamma_after[0, b, fly]),
                    "gamma_r": _bounds(self.gamma_all[1, b, fly], self.gamma_after[1, b, fly]),
                    "gamma_v": _bounds(self.gamma_all[2, b, fly], self.gamma_after[2, b, fly]),
                    "min_separation": _root(self.min_sep[b]) if len(fly) > 1 else None,
                    "speed_range": [
                        _num(self.v_range[0, b, fly].min()),
                        _num(self.v_range[1, b, fly].max()),
                    ],
                    "max_speed": _num(self.v_range[1, b, fly].max()),
                    "max_speed_command_jump": _num(self.v_jump[b, fly].max()),
                }
            out.append(row)
        return out


def _num(x: float) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def _root(x: float) -> float | None:
    """sqrt of a squared extreme: sqrt is monotone and correctly rounded, so the root of the
    extreme of the squares is the extreme of the roots, to the bit, for one sqrt per flight."""
    x = float(x)
    return math.sqrt(x) if math.isfinite(x) else None


def _bounds(all_t: Array, after: Array) -> dict[str, Any]:
    return {"all_t": _num(all_t.max()), "after_transient": _num(after.max())}


def spread_statistics(per_config: list[dict[str, Any]], key: str) -> dict[str, float | None]:
    """Mean, standard deviation, minimum and maximum of one scalar summary over configurations."""
    x = np.array([c[key] for c in per_config if c[key] is not None], dtype=float)
    if x.size == 0:
        return {"mean": None, "std": None, "min": None, "max": None, "count": 0}
    return {
        "mean": float(x.mean()),
        "std": float(x.std()),
        "min": float(x.min()),
        "max": float(x.max()),
        "count": int(x.size),
    }


_ELL, _PF, _XI, _CHI = (SIGNALS.index(k) for k in ("ell", "p_F", "xi", "chi_I"))
_Q_CMD, _R_CMD, _V_CMD = (SIGNALS.index(k) for k in ("q_cmd", "r_cmd", "v_cmd"))


@kernel
def summary_tick(t, first, summary, sig, meas):  # pragma: no cover - compiled
    """Fold one tick into ``summary`` (:meth:`FlightSummary.arrays`): the controller signals
    ``sig`` (B, n, len(SIGNALS)) and the plant outputs ``meas`` (position, R_W^I, v, q, r)."""
    (
        transient,
        extremes,
        arrival_ell,
        flying,
        leader,
        times,
        ell_prev,
        last_vc,
        zeta_exit,
        coord_after,
        arrival,
        gamma_all,
        gamma_after,
        pF_after,
        v_range,
        v_jump,
        min_sep,
        xi_final,
    ) = summary
    B, n = sig.shape[0], sig.shape[1]
    if first:
        for b in range(B):
            for i in range(n):
                last_vc[b, i], ell_prev[b, i] = sig[b, i, _V_CMD], sig[b, i, _ELL]
        times[0] = t
    _fold(t, times[0], t >= transient, extremes, arrival_ell, flying, ell_prev, sig[:, :, _ELL],
          sig[:, :, _Q_CMD], sig[:, :, _R_CMD], sig[:, :, _V_CMD], sig[:, :, _PF : _PF + 3],
          meas[3], meas[4], meas[2], meas[0], sig[:, :, _XI], sig[:, :, _CHI], leader,
          zeta_exit, last_vc, coord_after, arrival, gamma_all, gamma_after, pF_after, v_range,
          v_jump, min_sep)  # fmt: skip
    times[0] = times[1] = t
    for b in range(B):
        for i in range(n):
            xi_final[b, i] = sig[b, i, _XI]


@kernel
def _fold(t, t_prev, after, extremes, arrival_ell, flying, ell_prev, ell, q_cmd, r_cmd, v_cmd,
          p_F, q, r, v, pos, xi, chi, leader, zeta_exit, last_vc, coord_after, arrival,
          gamma_all, gamma_after, pF_after, v_range, v_jump, min_sep):  # fmt: skip
    """One tick of the summary, in place (compiled: it runs every tick); the extremes only with
    ``extremes``."""
    B, n = ell.shape
    for b in range(B):
        if coordination_error_norm(xi[b], chi[b], leader) > ZETA_BAND:  # (4.6)
            zeta_exit[b] = t
        for i in range(n):
            l0, l1, end = ell_prev[b, i], ell[b, i], arrival_ell[i]
            if math.isnan(arrival[b, i]) and l0 < end <= l1:
                arrival[b, i] = t_prev + (end - l0) / (l1 - l0) * (t - t_prev)
            ell_prev[b, i] = l1
        if not extremes:
            continue
        if after:
            lo, hi = xi[b, 0], xi[b, 0]
            for i in range(1, n):
                lo, hi = min(lo, xi[b, i]), max(hi, xi[b, i])
            coord_after[b] = max(coord_after[b], hi - lo)
        for i in range(n):
            errs = (abs(q_cmd[b, i] - q[b, i]), abs(r_cmd[b, i] - r[b, i]),
                    abs(v_cmd[b, i] - v[b, i]))  # fmt: skip
            for c in range(3):
                gamma_all[c, b, i] = max(gamma_all[c, b, i], errs[c])
                if after:
                    gamma_after[c, b, i] = max(gamma_after[c, b, i], errs[c])
            if after:
                e2 = p_F[b, i, 0] ** 2 + p_F[b, i, 1] ** 2 + p_F[b, i, 2] ** 2
                pF_after[b, i] = max(pF_after[b, i], e2)
            v_range[0, b, i] = min(v_range[0, b, i], v[b, i])
            v_range[1, b, i] = max(v_range[1, b, i], v[b, i])
            v_jump[b, i] = max(v_jump[b, i], abs(v_cmd[b, i] - last_vc[b, i]))
            last_vc[b, i] = v_cmd[b, i]
            if flying[i]:
                for j in range(i + 1, n):
                    if flying[j]:
                        dx = pos[b, i, 0] - pos[b, j, 0]
                        dy = pos[b, i, 1] - pos[b, j, 1]
                        dz = pos[b, i, 2] - pos[b, j, 2]
                        min_sep[b] = min(min_sep[b], dx * dx + dy * dy + dz * dz)

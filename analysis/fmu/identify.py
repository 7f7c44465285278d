"""``fleetcert fmus identify``: what a vendor autopilot hides, as low-order linear models.

Each channel of the interface convention (q: q_cmd -> q, r: r_cmd -> r, v: v_cmd -> v) is
excited in the isolated runner (one worker, one instance per experiment, all flown at once),
the others held neutral (zero rates, the initial speed): a step and a doublet, each from
trim. A second-order model

    G(s) = K wn^2 / (s^2 + 2 zeta wn s + wn^2)

is fitted to both responses together (scipy least squares on the simulated response of G to
the same sampled input, zero-order hold). Reported per channel: K, wn, zeta, the normalized RMS
fit error ||y - y_hat|| / ||y - y(0)||, the -3 dB bandwidth of G and the gain and phase margins
of the equivalent unity-feedback loop L = G / (1 - G) (the open loop whose unity-feedback
closure is G; for K = 1, L = wn^2 / (s (s + 2 zeta wn)), python-control ``margin``).

The built-in UAV FMU is exactly such a model per channel (models/README.md): the fit recovers
its wn and zeta, a check of the method (tests/test_identify.py).
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from analysis.errors import FMUError
from analysis.fmu.runner import FMUInstances

Array = NDArray[np.float64]

CHANNELS: dict[str, tuple[str, str]] = {
    "q": ("q_cmd", "q"),
    "r": ("r_cmd", "r"),
    "v": ("v_cmd", "v"),
}
"""Channel -> (convention input, convention output)."""
AMPLITUDE = {"q": 0.05, "r": 0.05, "v": 2.0}
"""Excitation amplitudes (rad/s, rad/s, m/s): below the thesis's 0.3 rad/s rate limit and
inside the 18-32 m/s speed range, so that the responses are those of the linear part."""
DURATION = {"q": 8.0, "r": 12.0, "v": 40.0}
"""Length (s) of each experiment (the doublet's two halves each last a quarter of it)."""


@dataclass(frozen=True)
class ChannelModel:
    """The fitted second-order model of one channel and its loop properties."""

    channel: str
    gain: float
    wn: float
    zeta: float
    nrmse: float
    bandwidth: float
    gain_margin: float
    phase_margin: float
    crossover: float

    def format(self) -> str:
        gm = "inf" if not math.isfinite(self.gain_margin) else f"{self.gain_margin:.3g}"
        return (
            f"  {self.channel}: K = {self.gain:.4g}  wn = {self.wn:.4g} rad/s  zeta = "
            f"{self.zeta:.4g}  NRMSE = {100 * self.nrmse:.2f} %  bandwidth = "
            f"{self.bandwidth:.4g} rad/s  GM = {gm}  PM = {self.phase_margin:.1f} deg "
            f"(crossover {self.crossover:.3g} rad/s)"
        )


def second_order_response(
    u: Array, dt: float, gain: float, wn: float, zeta: float, y0: float = 0.0
) -> Array:
    """Response of K wn^2/(s^2 + 2 zeta wn s + wn^2) to samples u held over dt (exact ZOH
    discretization), from rest: y[0] = y0, y[k + 1] after u[0..k]."""
    from scipy.signal import cont2discrete, lfilter

    num, den, _ = cont2discrete(([gain * wn * wn], [1.0, 2.0 * zeta * wn, wn * wn]), dt, "zoh")
    y = lfilter(np.ravel(num), den, np.concatenate([u, [0.0]]))
    # y[k] of lfilter is the output at t_k (the ZOH numerator has no direct term)
    return y + y0


def fit_second_order(
    experiments: list[tuple[Array, Array]], dt: float
) -> tuple[float, float, float, float]:
    """(K, wn, zeta, NRMSE) fitted to [(u deviations (N,), y deviations (N + 1,)), ...]."""
    from scipy.optimize import least_squares

    def residual(theta: Array) -> Array:
        gain, log_wn, zeta = theta
        return np.concatenate(
            [second_order_response(u, dt, gain, math.exp(log_wn), zeta) - y for u, y in experiments]
        )

    best = None
    for wn0 in (0.3, 1.0, 3.0, 10.0):
        for z0 in (0.5, 1.0):
            sol = least_squares(
                residual,
                [1.0, math.log(wn0), z0],
                bounds=([-10.0, math.log(1e-3), 0.02], [10.0, math.log(200.0), 5.0]),
            )
            if best is None or sol.cost < best.cost:
                best = sol
    assert best is not None
    gain, log_wn, zeta = best.x
    scale = math.sqrt(sum(float(np.sum(y**2)) for _, y in experiments))
    nrmse = math.sqrt(2.0 * best.cost) / scale if scale > 0 else math.inf
    return float(gain), math.exp(log_wn), float(zeta), nrmse


def loop_properties(gain: float, wn: float, zeta: float) -> tuple[float, float, float, float]:
    """(bandwidth, gain margin, phase margin deg, crossover rad/s) of G and L = G / (1 - G)."""
    import control

    G = control.tf([gain * wn * wn], [1.0, 2.0 * zeta * wn, wn * wn])
    # a unit static gain (to fit accuracy) makes L of type 1: no spurious near-zero pole
    c0 = 0.0 if abs(1.0 - gain) < 1e-6 else wn * wn * (1.0 - gain)
    L = control.tf([gain * wn * wn], [1.0, 2.0 * zeta * wn, c0])
    bandwidth = float(control.bandwidth(G))
    gm, pm, _, wc = control.margin(L)
    return bandwidth, float(gm), float(pm), float(wc)


def _experiments(
    path: Path, mapping: Mapping | None, channels: tuple[str, ...], dt: float, timeout: float
) -> dict[tuple[str, str], tuple[Array, Array]]:
    """Fly a step and a doublet of every channel, all at once (one instance each, one worker);
    return {(channel, kind): (u deviations, y deviations)}."""
    runs = [(ch, kind) for ch in channels for kind in ("step", "doublet")]
    n = int(round(max(DURATION[ch] for ch in channels) / dt))
    with FMUInstances(path, len(runs), mapping=mapping, timeout=timeout) as fleet:
        y0 = fleet.instantiate(0.0)
        col_in = {name: j for j, name in enumerate(fleet.input_names)}
        col_out = {name: j for j, name in enumerate(fleet.output_names)}
        base = np.zeros((len(runs), len(fleet.input_names)))
        base[:, col_in["v_cmd"]] = y0[:, col_out["v"]]
        U = np.zeros((len(runs), n))
        start = int(round(0.5 / dt))
        for i, (ch, kind) in enumerate(runs):
            amp, length = AMPLITUDE[ch], int(round(DURATION[ch] / dt))
            if kind == "step":
                U[i, start:length] = amp
            else:
                quarter = length // 4
                U[i, start : start + quarter] = amp
                U[i, start + quarter : start + 2 * quarter] = -amp
        Y = np.empty((len(runs), n + 1))
        outs = [col_out[CHANNELS[ch][1]] for ch, _ in runs]
        ins = [col_in[CHANNELS[ch][0]] for ch, _ in runs]
        Y[:, 0] = y0[np.arange(len(runs)), outs]
        for k in range(n):
            u = base.copy()
            u[np.arange(len(runs)), ins] += U[:, k]
            y = fleet.step_array(k * dt, dt, u)
            Y[:, k + 1] = y[np.arange(len(runs)), outs]
    result = {}
    for i, (ch, kind) in enumerate(runs):
        length = int(round(DURATION[ch] / dt))
        result[(ch, kind)] = (U[i, :length], Y[i, : length + 1] - Y[i, 0])
    return result


def identify(
    path: str | Path,
    mapping: Mapping | None = None,
    *,
    channels: tuple[str, ...] = ("q", "r", "v"),
    dt: float = 0.01,
    timeout: float = 10.0,
) -> list[ChannelModel]:
    """Fit a second-order model to each channel of the FMU at ``path`` (module docstring)."""
    for ch in channels:
        if ch not in CHANNELS:
            raise FMUError(f"channel {ch!r}: expected one of {', '.join(CHANNELS)}")
    data = _experiments(Path(path), mapping, channels, dt, timeout)
    models = []
    for ch in channels:
        gain, wn, zeta, nrmse = fit_second_order([data[(ch, "step")], data[(ch, "doublet")]], dt)
        bw, gm, pm, wc = loop_properties(gain, wn, zeta)
        models.append(ChannelModel(ch, gain, wn, zeta, nrmse, bw, gm, pm, wc))
    return models


def add_identify_parser(subparsers) -> argparse.ArgumentParser:
    """Add ``identify`` to the sub-commands of ``fleetcert fmus``."""
    p = subparsers.add_parser(
        "identify",
        help="fit second-order models to an FMU's q, r, v channels (step + doublet, isolated)",
        description=__doc__.splitlines()[0],
    )
    p.add_argument("fmu", metavar="FILE.fmu", type=Path)
    p.add_argument("--mapping", metavar="FILE.toml", type=Path, default=None,
                   help="table {convention name -> variable, unit} for a vendor FMU")  # fmt: skip
    p.add_argument("--channels", default="q,r,v", help="comma-separated channels (default q,r,v)")
    p.add_argument("--dt", type=float, default=0.01, help="communication step (default 0.01 s)")
    p.set_defaults(run=run_identify)
    return p


def run_identify(args: argparse.Namespace) -> int:
    """Print one line per channel; exit status 0."""
    from analysis.fmu.check import load_mapping

    mapping = load_mapping(args.mapping) if args.mapping is not None else None
    channels = tuple(c.strip() for c in args.channels.split(",") if c.strip())
    models = identify(args.fmu, mapping, channels=channels, dt=args.dt)
    print(f"{args.fmu}: second-order fits K wn^2 / (s^2 + 2 zeta wn s + wn^2), step + doublet")
    for m in models:
        print(m.format())
    return 0

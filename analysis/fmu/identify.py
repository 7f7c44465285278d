"""``fleetcert fmus identify``: what a vendor autopilot hides, as low-order linear models.

Each channel of the interface convention (q: q_cmd -> q, r: r_cmd -> r, v: v_cmd -> v) is
excited in the isolated runner (one worker, one instance per experiment, all flown at once),
the others held neutral (zero rates, the initial speed): a step and a doublet, each from
trim. Two standard low-order structures are fitted to both responses together (scipy least
squares on the simulated response of G to the same sampled input, exact zero-order hold):

    second order           G(s) = K wn^2 / (s^2 + 2 zeta wn s + wn^2)
    second order + zero    G(s) = K wn^2 (T_z s + 1) / (s^2 + 2 zeta wn s + wn^2)

Reported per channel and structure: the parameters, the normalized RMS fit error
||y - y_hat|| / ||y - y(0)||, the -3 dB bandwidth of G and the gain and phase margins of the
equivalent unity-feedback loop L = G / (1 - G) (the open loop whose unity-feedback closure is
G; for K = 1 and T_z = 0, L = wn^2 / (s (s + 2 zeta wn)); python-control ``margin``).

The built-in UAV FMU is exactly second order per channel (models/README.md): the fit recovers
its wn and zeta, a check of the method (tests/test_identify.py).
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from analysis.commands import arguments
from analysis.errors import FMUError
from analysis.fmu.runner import BATCH_TICKS, FMUInstances

if TYPE_CHECKING:
    import control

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
DT = 0.01
"""Communication step (s) of the experiments."""
STEP_START = 0.5
"""Time (s) of the first input change of every experiment (trim before it)."""
STRUCTURES = {"second-order": False, "second-order+zero": True}
"""Fitted structure -> whether it has the zero (T_z s + 1)."""
_BOUNDS = {"gain": (-10.0, 10.0), "wn": (1e-3, 200.0), "zeta": (0.02, 5.0), "lead": (-10.0, 10.0)}
"""Search box of the fit (wn in rad/s, T_z in s)."""


@dataclass(frozen=True)
class ChannelModel:
    """A fitted model of one channel, G(s) = K wn^2 (T_z s + 1) / (s^2 + 2 zeta wn s + wn^2)
    (``lead`` = T_z, 0 for the second-order structure), and its loop properties."""

    channel: str
    structure: str
    gain: float
    wn: float
    zeta: float
    lead: float
    nrmse: float
    at_bound: tuple[str, ...]  # parameters on the edge of the search box (_BOUNDS)
    bandwidth: float
    gain_margin: float
    phase_margin: float
    crossover: float

    def loop(self) -> control.TransferFunction:
        """L(s) = G / (1 - G), the equivalent unity-feedback loop."""
        return unity_feedback_loop(self.gain, self.wn, self.zeta, self.lead)

    def parameters(self) -> str:
        """``K = 0.98  wn = 3.1 rad/s  zeta = 0.86  [T_z = 0.2 s]`` (4 significant digits)."""
        text = f"K = {self.gain:.4g}  wn = {self.wn:.4g} rad/s  zeta = {self.zeta:.4g}"
        return text + (f"  T_z = {self.lead:.4g} s" if STRUCTURES[self.structure] else "")

    def format(self) -> str:
        gm = "inf" if not math.isfinite(self.gain_margin) else f"{self.gain_margin:.3g}"
        bound = f"  (at the bound: {', '.join(self.at_bound)})" if self.at_bound else ""
        return (
            f"  {self.channel} {self.structure}: {self.parameters()}  NRMSE = "
            f"{100 * self.nrmse:.2f} %  bandwidth = {self.bandwidth:.4g} rad/s  GM = {gm}  "
            f"PM = {self.phase_margin:.1f} deg (crossover {self.crossover:.3g} rad/s){bound}"
        )


def zoh_second_order(h: float, wn: float, zeta: float) -> tuple[float, float, float, float]:
    """Phi = expm(A h) = [[p11, p12], [-wn^2 p12, p22]] of x' = A x + b u, A = [[0, 1],
    [-wn^2, -2 zeta wn]], b = (0, 1): Phi = e^{m h} (cosh(d h) I + sinh(d h)/d (A - m I)),
    m = -zeta wn, d^2 = wn^2 (zeta^2 - 1) (Cayley-Hamilton; cos/sin when d^2 < 0). Returns
    (p11, p12, p22, det Phi = e^{2 m h}); from Phi' = Phi A, the ZOH input matrix is
    Gamma = int_0^h expm(A s) b ds = ((1 - p11) / wn^2, p12)."""
    m = -zeta * wn
    x = (zeta * zeta - 1.0) * (wn * h) ** 2  # (d h)^2
    if abs(x) < 1e-8:  # critical damping: the series of cosh(sqrt x), sinh(sqrt x)/sqrt x
        c, s = 1.0 + x / 2.0 + x * x / 24.0, h * (1.0 + x / 6.0 + x * x / 120.0)
    elif x > 0.0:
        d = math.sqrt(x)
        c, s = math.cosh(d), h * math.sinh(d) / d
    else:
        d = math.sqrt(-x)
        c, s = math.cos(d), h * math.sin(d) / d
    e = math.exp(m * h)  # A - m I = [[-m, 1], [-wn^2, m]]
    return e * (c - m * s), e * s, e * (c + m * s), e * e


def discrete_coefficients(
    dt: float, gain: float, wn: float, zeta: float, lead: float = 0.0
) -> tuple[float, float, float, float]:
    """(b1, b2, a1, a2) of the exact ZOH transfer function (b1 z + b2) / (z^2 + a1 z + a2) of
    K wn^2 (T_z s + 1)/(s^2 + 2 zeta wn s + wn^2) (``lead`` = T_z): of the controllable form
    with Phi, Gamma of zoh_second_order and y = c x, c = K wn^2 (1, T_z), it is
    c adj(zI - Phi) Gamma / det(zI - Phi) = (z c Gamma + c adj(-Phi) Gamma) / (z^2 - tr(Phi) z
    + det Phi)."""
    p11, p12, p22, det = zoh_second_order(dt, wn, zeta)
    p21 = -wn * wn * p12
    g1, g2 = (1.0 - p11) / (wn * wn), p12
    c1, c2 = gain * wn * wn, gain * wn * wn * lead
    b1 = c1 * g1 + c2 * g2
    b2 = c1 * (-p22 * g1 + p12 * g2) + c2 * (p21 * g1 - p11 * g2)
    return b1, b2, -(p11 + p22), det


def second_order_response(
    u: Array, dt: float, gain: float, wn: float, zeta: float, lead: float = 0.0, y0: float = 0.0
) -> Array:
    """Response of K wn^2 (T_z s + 1)/(s^2 + 2 zeta wn s + wn^2) (``lead`` = T_z) to samples u
    held over dt, from rest: y[0] = y0, y[k + 1] after u[0..k] (discrete_coefficients: exact
    ZOH, no direct term)."""
    from scipy.signal import lfilter

    b1, b2, a1, a2 = discrete_coefficients(dt, gain, wn, zeta, lead)
    return lfilter([0.0, b1, b2], [1.0, a1, a2], np.concatenate([u, [0.0]])) + y0


def _delayed(x: Array, k: int) -> Array:
    """x[n - k] (zero before the start)."""
    return np.concatenate([np.zeros(k), x[: len(x) - k]])


def response_sensitivities(
    u: Array, dt: float, gain: float, wn: float, zeta: float, lead: float = 0.0
) -> Array:
    """d y / d (K, ln wn, zeta, T_z) (N + 1, 4) of second_order_response: y = B/A u gives
    dy/dp = (dB/dp u - dA/dp y) / A, the derivatives of the coefficients (discrete_coefficients,
    smooth, linear in K and T_z) by central differences."""
    from scipy.signal import lfilter

    theta = np.array([gain, math.log(wn), zeta, lead])

    def coefficients(t: Array) -> Array:
        return np.array(discrete_coefficients(dt, t[0], math.exp(t[1]), t[2], t[3]))

    d = np.empty((4, 4))
    for i in range(4):
        step = np.zeros(4)
        step[i] = 1e-6 * max(1.0, abs(theta[i]))
        d[i] = (coefficients(theta + step) - coefficients(theta - step)) / (2.0 * step[i])
    b1, b2, a1, a2 = coefficients(theta)
    u = np.concatenate([u, [0.0]])
    y = lfilter([0.0, b1, b2], [1.0, a1, a2], u)
    v = np.outer(d[:, 0], _delayed(u, 1)) + np.outer(d[:, 1], _delayed(u, 2))
    v -= np.outer(d[:, 2], _delayed(y, 1)) + np.outer(d[:, 3], _delayed(y, 2))
    return lfilter([1.0], [1.0, a1, a2], v, axis=1).T


def fit_second_order(
    experiments: list[tuple[Array, Array]], dt: float, zero: bool = False
) -> tuple[tuple[float, float, float, float], float, tuple[str, ...]]:
    """((K, wn, zeta, T_z), NRMSE, parameters at a bound) fitted to [(u deviations (N,),
    y deviations (N + 1,)), ...]; T_z = 0 unless ``zero``. Least squares on K, ln wn, zeta
    (, T_z) with the Jacobian of response_sensitivities, from 8 starts (wn in 0.3 .. 10 rad/s,
    zeta 0.5 and 1, K = 1, T_z = 0), the best kept."""
    from scipy.optimize import least_squares

    names = ("gain", "wn", "zeta", "lead")[: 4 if zero else 3]

    def params(theta: Array) -> tuple[float, float, float, float]:
        return (float(theta[0]), math.exp(theta[1]), float(theta[2]),
                float(theta[3]) if zero else 0.0)  # fmt: skip

    def residual(theta: Array) -> Array:
        p = params(theta)
        return np.concatenate([second_order_response(u, dt, *p) - y for u, y in experiments])

    def jacobian(theta: Array) -> Array:
        p = params(theta)
        return np.concatenate(
            [response_sensitivities(u, dt, *p)[:, : len(names)] for u, _ in experiments]
        )

    box = [_BOUNDS[n] for n in names]
    lower = [math.log(lo) if n == "wn" else lo for n, (lo, _) in zip(names, box, strict=True)]
    upper = [math.log(hi) if n == "wn" else hi for n, (_, hi) in zip(names, box, strict=True)]
    best = None
    for wn0 in (0.3, 1.0, 3.0, 10.0):
        for z0 in (0.5, 1.0):
            sol = least_squares(residual, [1.0, math.log(wn0), z0, 0.0][: len(names)],
                                jac=jacobian, bounds=(lower, upper))  # fmt: skip
            if best is None or sol.cost < best.cost:
                best = sol
    assert best is not None
    scale = math.sqrt(sum(float(np.sum(y**2)) for _, y in experiments))
    nrmse = math.sqrt(2.0 * best.cost) / scale if scale > 0 else math.inf
    edge = tuple(n for n, x, lo, hi in zip(names, best.x, lower, upper, strict=True)
                 if min(x - lo, hi - x) <= 1e-6 * (hi - lo))  # fmt: skip
    return params(best.x), nrmse, edge


def unity_feedback_loop(
    gain: float, wn: float, zeta: float, lead: float = 0.0
) -> control.TransferFunction:
    """L = G / (1 - G) = K wn^2 (T_z s + 1) / (s^2 + (2 zeta wn - K wn^2 T_z) s + wn^2 (1 - K))."""
    import control

    # a unit static gain (to fit accuracy) makes L of type 1: no spurious near-zero pole
    c0 = 0.0 if abs(1.0 - gain) < 1e-6 else wn * wn * (1.0 - gain)
    k = gain * wn * wn
    return control.tf([k * lead, k], [1.0, 2.0 * zeta * wn - k * lead, c0])


def bandwidth(wn: float, zeta: float, lead: float = 0.0) -> float:
    """The -3 dB bandwidth of G: with g = 10^(-3/10), |G(j w)|^2 = g |G(0)|^2 is, in w^2,
    w^4 - 2 b wn^2 w^2 - c wn^4 = 0 with b = 1 - 2 zeta^2 + (wn T_z)^2 / (2 g), c = 1/g - 1 > 0,
    whose one positive root gives w = wn sqrt(b + sqrt(b^2 + c)) (|G| crosses -3 dB once)."""
    g = 10.0 ** (-3.0 / 10.0)
    b = 1.0 - 2.0 * zeta * zeta + (wn * lead) ** 2 / (2.0 * g)
    return wn * math.sqrt(b + math.sqrt(b * b + 1.0 / g - 1.0))


def loop_properties(
    gain: float, wn: float, zeta: float, lead: float = 0.0
) -> tuple[float, float, float, float]:
    """(bandwidth, gain margin, phase margin deg, crossover rad/s) of G and L = G / (1 - G)."""
    import control

    gm, pm, _, wc = control.margin(unity_feedback_loop(gain, wn, zeta, lead))
    return bandwidth(wn, zeta, lead), float(gm), float(pm), float(wc)


def _experiments(
    path: Path, mapping: Mapping | None, channels: tuple[str, ...], dt: float, timeout: float
) -> dict[tuple[str, str], tuple[Array, Array]]:
    """Fly a step and a doublet of every channel, all at once (one instance each, one worker);
    return {(channel, kind): (u deviations, y deviations)}."""
    runs = [(ch, kind) for ch in channels for kind in ("step", "doublet")]
    n = int(round(max(DURATION[ch] for ch in channels) / dt))
    rows = min(n, BATCH_TICKS)
    with FMUInstances(path, len(runs), mapping=mapping, timeout=timeout, batch_rows=rows) as fleet:
        y0 = fleet.instantiate(0.0)
        col_in = {name: j for j, name in enumerate(fleet.input_names)}
        col_out = {name: j for j, name in enumerate(fleet.output_names)}
        base = np.zeros((len(runs), len(fleet.input_names)))
        base[:, col_in["v_cmd"]] = y0[:, col_out["v"]]
        U = np.zeros((len(runs), n))
        start = int(round(STEP_START / dt))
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
        inputs = np.repeat(base[None], n, axis=0)  # (tick, run, input)
        inputs[:, np.arange(len(runs)), ins] += U.T
        for k in range(0, n, fleet.batch_rows):  # the ticks in batches, one request each
            ticks = min(fleet.batch_rows, n - k)
            y = fleet.signals(fleet.run_batch(0.0, dt, k, ticks, inputs[k : k + ticks]))
            Y[:, k + 1 : k + 1 + ticks] = y[:, np.arange(len(runs)), outs].T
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
    dt: float = DT,
    timeout: float = 10.0,
    structures: tuple[str, ...] = tuple(STRUCTURES),
) -> list[ChannelModel]:
    """Fit each structure to each channel of the FMU at ``path`` (module docstring); the models
    in the order of ``channels``, then of ``structures``."""
    for ch in channels:
        if ch not in CHANNELS:
            raise FMUError(f"channel {ch!r}: expected one of {', '.join(CHANNELS)}")
    for s in structures:
        if s not in STRUCTURES:
            raise FMUError(f"structure {s!r}: expected one of {', '.join(STRUCTURES)}")
    data = _experiments(Path(path), mapping, channels, dt, timeout)
    models = []
    for ch in channels:
        for s in structures:
            experiments = [data[(ch, "step")], data[(ch, "doublet")]]
            p, nrmse, edge = fit_second_order(experiments, dt, zero=STRUCTURES[s])
            models.append(ChannelModel(ch, s, *p, nrmse, edge, *loop_properties(*p)))
    return models


def add_identify_parser(subparsers) -> argparse.ArgumentParser:
    """Add ``identify`` to the sub-commands of ``fleetcert fmus``."""
    p = subparsers.add_parser(
        "identify",
        help="fit low-order models to an FMU's q, r, v channels (step + doublet, isolated)",
        description=__doc__.splitlines()[0],
    )
    p.add_argument("fmu", metavar="FILE.fmu", type=Path)
    p.add_argument("--mapping", metavar="FILE.toml", type=Path, default=None,
                   help="table {convention name -> variable, unit} for a vendor FMU")  # fmt: skip
    p.add_argument("--channels", default="q,r,v", help="comma-separated channels (default q,r,v)")
    p.add_argument(
        "--structures",
        default=",".join(STRUCTURES),
        help=f"comma-separated model structures (default {','.join(STRUCTURES)})",
    )
    p.add_argument(
        "--dt", type=arguments.seconds, default=DT, help=f"communication step (default {DT:g} s)"
    )
    p.set_defaults(run=run_identify)
    return p


def run_identify(args: argparse.Namespace) -> int:
    """Print one line per channel; exit status 0."""
    from analysis.fmu.check import load_mapping

    mapping = load_mapping(args.mapping) if args.mapping is not None else None
    channels = tuple(c.strip() for c in args.channels.split(",") if c.strip())
    structures = tuple(s.strip() for s in args.structures.split(",") if s.strip())
    models = identify(args.fmu, mapping, channels=channels, dt=args.dt, structures=structures)
    print(f"{args.fmu}: fits K wn^2 (T_z s + 1) / (s^2 + 2 zeta wn s + wn^2), step + doublet")
    for m in models:
        print(m.format())
    return 0

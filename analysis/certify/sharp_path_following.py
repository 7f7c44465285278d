"""Sharp, verified constants of the path-following loop: Lemmas 1-2 by the sharp route.

The proof of Lemma 1 (Appendix C.1) bounds V_pf' of (C.8) by norm inequalities; this module
computes the same Lyapunov argument's constants on the closed loop itself and proves them by
interval arithmetic (``docs/sharp-certificate.md`` derives every step):

- Under ideal rate tracking, with u = sin(psi_e/2) (so Psi = u^2, |e_R| = u (1-u^2)^(1/2)),
  b = |p_x|/c1 and X = x_F^2/c1^2, (C.8) and the worst direction of w1 about b1D give
  -V_pf' >= 2 k_R u^2 (1-u^2) + 2 k_l X + (2v/s) (b^2 (1-2u^2) - (2d/c1) b u (1-u^2)^(1/2)),
  s = (d^2 + c1^2 b^2)^(1/2), with equality for the worst w1; V_pf = u^2 + b^2 + X <= c^2.
- The rate inf -V_pf'/(2 V_pf) over Omega_pf (3.7) is min(k_l, inf g) with g the ratio at X = 0;
  in polar coordinates u = r cos(theta), b = r sin(theta) the factor r^2 cancels, and
  g(r, theta) = (A cos^2 theta + B sin^2 theta - C sin theta cos theta)/2, A = 2 k_R (1-u^2),
  B = 2v (1-2u^2)/s, C = 4 v d (1-u^2)^(1/2)/(c1 s), is smooth on the rectangle
  [0, c] x [0, pi/2] (at r = 0 it is the Rayleigh quotient of the linearization). g is affine in
  v, so v_min and v_max bound it.
- The rate's lower bound is proven by branch and bound over that rectangle with python-flint's
  arb balls (rigorous outward rounding); the best sampled value is reported beside it.

Lemma 2 then follows from |e_R| <= V_pf^(1/2):
d/dt V_pf^(1/2) <= -lambda V_pf^(1/2) + gamma_omega/2.
"""

from __future__ import annotations

import heapq
import math
import time
from dataclasses import dataclass

import numpy as np
from flint import arb
from numpy.typing import ArrayLike, NDArray

from analysis.certify.arguments import design_c, nonneg, positive
from analysis.certify.conditions import Status
from analysis.certify.path_following import speed_bounds

Array = NDArray[np.float64]

#: relative gap between the verified bound and the best sample at which branch and bound stops
RATE_RTOL = 2e-3
#: boxes the branch and bound may split before it gives up (UNKNOWN)
MAX_BOXES = 40_000
#: seconds the branch and bound may take before it gives up (UNKNOWN)
TIME_BUDGET_S = 30.0


@dataclass(frozen=True)
class SharpRate:
    """A verified lower bound ``lower`` (1/s) on inf -V_pf'/(2 V_pf) over Omega_pf, beside the
    smallest sampled value ``sampled``; ``status`` is PASS only when the bound was proven within
    its budget (``boxes`` evaluated), UNKNOWN otherwise (``lower`` is then nan)."""

    lower: float
    sampled: float
    boxes: int
    seconds: float
    status: Status
    note: str = ""


def rate_ratio(
    r: ArrayLike, theta: ArrayLike, v: ArrayLike, k_R: float, d: float, c1: float
) -> Array:
    """g(r, theta) of the module docstring: -V_pf'/(2 V_pf) at X = 0, worst w1 (C.8), float."""
    r, th, v = (np.asarray(a, dtype=float) for a in (r, theta, v))
    u, b = r * np.cos(th), r * np.sin(th)
    s = np.sqrt(d * d + (c1 * b) ** 2)
    A = 2.0 * k_R * (1.0 - u * u)
    B = 2.0 * v * (1.0 - 2.0 * u * u) / s
    C = 4.0 * v * d * np.sqrt(1.0 - u * u) / (c1 * s)
    ct, st = np.cos(th), np.sin(th)
    return 0.5 * (A * ct * ct + B * st * st - C * st * ct)


def _ball(lo: float, hi: float) -> arb:
    """The arb ball that contains [lo, hi] (exact float endpoints)."""
    return arb(lo).union(arb(hi))


def _ratio_ball(r: arb, th: arb, v: float, k_R: arb, d: arb, c1: arb) -> arb:
    """g of ``rate_ratio`` on balls: an enclosure of its range over the box (r, th)."""
    u, b = r * th.cos(), r * th.sin()
    one = arb(1)
    uu = u * u
    s = (d * d + (c1 * b) ** 2).sqrt()
    A = 2 * k_R * (one - uu)
    B = 2 * arb(v) * (one - 2 * uu) / s
    C = 4 * arb(v) * d * (one - uu).sqrt() / (c1 * s)
    # cos^2 = (1 + cos 2t)/2, sin^2 = (1 - cos 2t)/2, sin cos = sin(2t)/2: one occurrence each
    c2t, s2t = (2 * th).cos(), (2 * th).sin()
    return ((A + B) + (A - B) * c2t - C * s2t) / 4


def verified_path_following_rate(
    k_ell: float,
    k_R: float,
    d: float,
    c: float,
    c1: float,
    v_min: float,
    v_max: float,
    *,
    rtol: float = RATE_RTOL,
    max_boxes: int = MAX_BOXES,
    time_budget: float = TIME_BUDGET_S,
) -> SharpRate:
    """Verified lambda_pf = inf over Omega_pf (3.7), v in [v_min, v_max] of -V_pf'/(2 V_pf).

    Under ideal rate tracking (Lemma 1). Branch and bound on g(r, theta) over [0, c] x [0, pi/2]
    (module docstring) until the proven lower bound is within ``rtol`` of the best sample, or
    proves k_l (the x_F direction's rate) is the smaller. Out of ``max_boxes`` or
    ``time_budget`` seconds: UNKNOWN.
    """
    k_ell, k_R, d, c1 = (
        positive(n, x) for n, x in (("k_ell", k_ell), ("k_R", k_R), ("d", d), ("c1", c1))
    )
    c = design_c(c)
    v_min, v_max = speed_bounds(v_min, v_max)
    start = time.perf_counter()
    kb, db, cb = arb(k_R), arb(d), arb(c1)
    speeds = (v_min, v_max) if v_min < v_max else (v_min,)

    def bound(r0: float, r1: float, t0: float, t1: float) -> float:
        r, th = _ball(r0, r1), _ball(t0, t1)
        return min(float(_ratio_ball(r, th, v, kb, db, cb).lower()) for v in speeds)

    def sample(r0: float, r1: float, t0: float, t1: float) -> float:
        rm, tm = 0.5 * (r0 + r1), 0.5 * (t0 + t1)
        return min(float(rate_ratio(rm, tm, v, k_R, d, c1)) for v in speeds)

    # a coarse grid of samples first: the best value bounds the answer from above
    rs, ts = np.linspace(0.0, c, 41), np.linspace(0.0, math.pi / 2, 41)
    grid = np.minimum.reduce([rate_ratio(rs[:, None], ts[None, :], v, k_R, d, c1) for v in speeds])
    best = min(float(grid.min()), k_ell)
    n0 = 8
    heap: list[tuple[float, float, float, float, float]] = []
    for i in range(n0):
        for j in range(n0):
            box = (c * i / n0, c * (i + 1) / n0, math.pi / 2 * j / n0, math.pi / 2 * (j + 1) / n0)
            heap.append((bound(*box), *box))
            best = min(best, sample(*box))
    heapq.heapify(heap)
    boxes = len(heap)
    while True:
        lb, r0, r1, t0, t1 = heap[0]
        if lb >= k_ell:  # every box is above k_l: the rate is k_l exactly
            lower = k_ell
            break
        if best - lb <= rtol * abs(best) and lb > -math.inf:
            lower = lb
            break
        if boxes >= max_boxes or time.perf_counter() - start > time_budget:
            return SharpRate(
                math.nan,
                best,
                boxes,
                time.perf_counter() - start,
                Status.UNKNOWN,
                f"budget exhausted ({boxes} boxes, {time.perf_counter() - start:.1f} s): proven"
                f" >= {lb:.6g} only, best sample {best:.6g}",
            )
        heapq.heappop(heap)
        rm, tm = 0.5 * (r0 + r1), 0.5 * (t0 + t1)
        # bisect the side whose halves prove the most (the smaller child bound is larger)
        split_r = [(bound(*b), *b) for b in ((r0, rm, t0, t1), (rm, r1, t0, t1))]
        split_t = [(bound(*b), *b) for b in ((r0, r1, t0, tm), (r0, r1, tm, t1))]
        children = max(split_r, split_t, key=lambda pair: min(pair[0][0], pair[1][0]))
        for child in children:
            heapq.heappush(heap, child)
            best = min(best, sample(*child[1:]))
        boxes += 4
    seconds = time.perf_counter() - start
    status = Status.PASS if lower > 0 else Status.FAIL
    note = f"proven by {boxes} interval boxes in {seconds:.2f} s; best sample {best:.6g} 1/s"
    return SharpRate(float(lower), best, boxes, seconds, status, note)


def alignment_bound_sharp(d: float, c: float, c1: float, pieces: int = 2000) -> float:
    """Verified lower bound on w1 . t over Omega_pf (3.7): the sharp c2 of (4.1), (C.37).

    The angle between w1 and t is at most psi_e + atan(|p_x|/d) (psi_e the angle between w1 and
    b1D, atan(|p_x|/d) that between b1D and t, (2.7)); on V_pf <= c^2 with Psi = sin^2(psi_e/2)
    the worst case has x_F = 0 and Psi = sig, |p_x| = c1 (c^2 - sig)^(1/2). Over each piece
    [sig_a, sig_b] of [0, c^2] the angle is below 2 asin(sig_b^(1/2)) + atan(c1 (c^2 -
    sig_a)^(1/2)/d) (one term increases in sig, the other decreases), evaluated on arb balls.
    A result <= 0 means (4.1) is not guaranteed.
    """
    d, c1, c = positive("d", d), positive("c1", c1), design_c(c)
    cc = arb(c) * arb(c)
    worst = arb(0)
    for k in range(pieces):
        sa, sb = cc * k / pieces, cc * (k + 1) / pieces
        angle = 2 * sb.sqrt().asin() + (arb(c1) * (cc - sa).sqrt() / arb(d)).atan()
        worst = worst.max(angle)  # type: ignore[attr-defined]
    return float(worst.cos().lower())


def max_rate_tracking_error_sharp(lambda_pf: float, c: float) -> float:
    """Admissible gamma_omega of the sharp Lemma 2: gamma_omega < 2 c lambda_pf.

    From V_pf' <= -2 lambda V_pf + |e_R| gamma_omega and |e_R| <= V_pf^(1/2): on the boundary
    V_pf = c^2 of Omega_pf, V_pf' < 0 exactly when gamma_omega < 2 c lambda (no delta_lambda).
    """
    return 2.0 * design_c(c) * positive("lambda_pf", lambda_pf)


def pf_envelope(V0: ArrayLike, t: ArrayLike, lambda_pf: float, gamma_omega: float) -> Array:
    """Certified envelope of V_pf(t)^(1/2) (sharp Lemma 2, comparison lemma):

    V_pf(t)^(1/2) <= V_pf(0)^(1/2) e^(-lambda t) + gamma_omega/(2 lambda) (1 - e^(-lambda t)).
    It implies (3.9a) with lambda (1 - delta) for every delta in (gamma_omega/(2 c lambda), 1)
    and the ultimate level gamma_omega^2/(4 lambda^2) of (3.9b) (with |e_R|^2 + |p_F|^2/c1^2 <=
    V_pf on the left).
    """
    lam, g = positive("lambda_pf", lambda_pf), nonneg("gamma_omega", gamma_omega)
    e = np.exp(-lam * np.asarray(t, dtype=float))
    return np.sqrt(np.asarray(V0, dtype=float)) * e + g / (2.0 * lam) * (1.0 - e)


def pf_ultimate_level_sharp(gamma_omega: float, lambda_pf: float) -> float:
    """Ultimate level of V_pf (and of |e_R|^2 + |p_F|^2/c1^2): gamma_omega^2 / (4 lambda^2)."""
    lam, g = positive("lambda_pf", lambda_pf), nonneg("gamma_omega", gamma_omega)
    return g * g / (4.0 * lam * lam)


def sampled_path_following_rate(
    k_ell: float, k_R: float, d: float, c: float, c1: float, v_min: float, v_max: float, n: int = 60
) -> float:
    """The smallest ratio on an n x n grid of (r, theta): a fast estimate, never a certificate."""
    rs, ts = np.linspace(0.0, c, n), np.linspace(0.0, math.pi / 2, n)
    g = min(
        float(rate_ratio(rs[:, None], ts[None, :], v, k_R, d, c1).min()) for v in (v_min, v_max)
    )
    return min(g, k_ell)

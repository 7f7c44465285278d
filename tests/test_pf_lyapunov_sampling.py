"""Falsification of the verified path-following rate (Ch. 3, Lemma 1, Appendix C.1) by sampling.

V = Psi + |p_F|^2/c1^2 (Omega_pf, (3.7)) is differentiated along the full kinematics, not along
any reduced error dynamics: the vehicle p_I' = v w1, R_W^I' = R_W^I hat([p_roll, q_c, r_c]) with
(q_c, r_c) of the flown law (3.2) held at the current state, the virtual target's ell' of (3.1),
and an explicit path (straight line, planar circle with its parallel-transport frame rotated by a
constant angle about t) whose frame R_F^I(ell) is evaluated at the moving ell. V is recomputed from
scratch from (p_I, R_W^I, ell) through (2.7); its time derivative at t = 0 is taken by the complex
step, Vdot = Im V(x0 + i h f(x0)) / h with h = 1e-30, the exact chain rule along the ODE vector
field f up to rounding (no subtractive cancellation; O(h^2) = 1e-60 truncation). A second, fully
independent derivative integrates the closed loop with RK4 forwards and backwards and takes a
4th-order central difference; the two agree to < 1e-7 relative (asserted; ~1e-10 typical).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import pytest
from numpy.typing import NDArray

from analysis.certify.conditions import Status
from analysis.guidance.path_following import approach_frame, path_following_law

if TYPE_CHECKING:
    from analysis.certify.sharp_path_following import SharpRate

Array = NDArray[np.float64]
CArray = NDArray[np.inexact[Any]]  # real, or complex under the complex step

H_CS = 1e-30  # complex step
# The complex-step Vdot has no truncation error, only rounding: the same relative state evaluated
# on five paths in random poses (|p_I| up to ~1e3 m) gives -Vdot/(2V) spread by <= 3e-12 1/s,
# also at V ~ 1e-6 c^2. TOL_RATIO (absolute, 1/s) leaves a factor > 300 over that.
TOL_RATIO = 1e-9

THESIS = {"k_ell": 0.2, "k_R": 0.5, "d": 125.0, "c": 0.3, "c1": 150.0, "v_min": 18.0, "v_max": 32.0}
GAIN_SETS = [
    THESIS,
    {"k_ell": 0.3, "k_R": 1.0, "d": 60.0, "c": 0.5, "c1": 120.0, "v_min": 18.0, "v_max": 32.0},
    {"k_ell": 0.05, "k_R": 0.3, "d": 200.0, "c": 0.6, "c1": 200.0, "v_min": 15.0, "v_max": 25.0},
]
# Not exponentially stable at the origin: with Psi ~ |w1 - b1D|^2/4 the quadratic part of Vdot
# is indefinite once v > k_R c1^2/d (= 2.9 m/s here), so Vdot > 0 is found near the origin.
UNSTABLE = {
    "k_ell": 0.05,
    "k_R": 0.2,
    "d": 250.0,
    "c": 0.6,
    "c1": 60.0,
    "v_min": 15.0,
    "v_max": 25.0,
}


def _hat(w: Array) -> Array:
    """hat(w) (..., 3, 3) with hat(w) x = w x x."""
    z = np.zeros_like(w[..., 0])
    return np.stack(
        [
            np.stack([z, -w[..., 2], w[..., 1]], axis=-1),
            np.stack([w[..., 2], z, -w[..., 0]], axis=-1),
            np.stack([-w[..., 1], w[..., 0], z], axis=-1),
        ],
        axis=-2,
    )


def _random_rotation(rng: np.random.Generator) -> Array:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


# ---------------------------------------------------------------- paths with a known {F}


@dataclass(frozen=True)
class Path:
    """A path p(ell) with its parallel-transport frame R_F^I(ell) = [t n1 n2] (analytic in ell,
    so complex ell works) and constant normal development k1, k2."""

    k1: float
    k2: float
    position: Callable[[CArray], CArray]  # (N,) -> (N, 3)
    frame: Callable[[CArray], CArray]  # (N,) -> (N, 3, 3)


def line_path(origin: Array, R0: Array) -> Path:
    """Straight line p = o + ell t with the constant frame R0 = [t n1 n2] (k1 = k2 = 0)."""

    def position(ell: CArray) -> CArray:
        return origin + ell[:, None] * R0[:, 0]

    def frame(ell: CArray) -> CArray:
        return np.broadcast_to(R0, ell.shape + (3, 3)).astype(np.result_type(ell, R0))

    return Path(0.0, 0.0, position, frame)


def circle_path(center: Array, E: Array, radius: float, angle: float) -> Path:
    """Planar circle of radius R in the plane (E[:, 0], E[:, 1]), normal E[:, 2].

    t = -s e1 + c e2, principal normal n = -(c e1 + s e2), t x n = e3; the transport frame is
    rotated by ``angle`` a about t: n1 = cos(a) n - sin(a) e3, n2 = sin(a) n + cos(a) e3, so that
    dt/dl = n/R = k1 n1 + k2 n2 with k1 = cos(a)/R, k2 = sin(a)/R, and dn_i/dl = -k_i t.
    """
    e1, e2, e3 = E[:, 0], E[:, 1], E[:, 2]
    ca, sa = math.cos(angle), math.sin(angle)

    def position(ell: CArray) -> CArray:
        th = (ell / radius)[:, None]
        return center + radius * (np.cos(th) * e1 + np.sin(th) * e2)

    def frame(ell: CArray) -> CArray:
        th = (ell / radius)[:, None]
        t = -np.sin(th) * e1 + np.cos(th) * e2
        n = -(np.cos(th) * e1 + np.sin(th) * e2)
        n1 = ca * n - sa * e3
        n2 = sa * n + ca * e3
        return np.stack([t, n1, n2], axis=-1)

    return Path(ca / radius, sa / radius, position, frame)


def _paths(rng: np.random.Generator) -> list[Path]:
    """A straight line and circles (k2 = 0 and k2 != 0) in random poses."""
    out = [line_path(rng.normal(size=3) * 100.0, _random_rotation(rng))]
    for radius, angle in [(400.0, 0.0), (150.0, 0.7), (90.0, -2.3), (1000.0, math.pi / 2)]:
        out.append(circle_path(rng.normal(size=3) * 300.0, _random_rotation(rng), radius, angle))
    return out


# ---------------------------------------------------------------- V and the kinematics


@dataclass
class State:
    """Inertial state of vehicle and virtual target: p_I (N, 3), R_W^I (N, 3, 3), ell (N,)."""

    p: CArray
    R_W: CArray
    ell: CArray


def relative(state: State, path: Path) -> tuple[CArray, CArray]:
    """(p_F, R_W^F): p_F = R_F^I^T (p - p_path(ell)), R_W^F = R_F^I^T R_W^I (Section 2.2.2)."""
    R_F = path.frame(state.ell)
    p_F = np.einsum("nji,nj->ni", R_F, state.p - path.position(state.ell))
    R_W_F = np.einsum("nji,njk->nik", R_F, state.R_W)
    return p_F, R_W_F


def psi_and_v(state: State, path: Path, d: float, c1: float) -> tuple[CArray, CArray]:
    """(Psi, V) from the inertial state, with b1D of (2.7) and Psi = (1 - w1.b1D)/2 written as
    |w1 - b1D|^2/4 (equal for unit vectors; no cancellation near the origin)."""
    p_F, R_W_F = relative(state, path)
    y, z = p_F[:, 1], p_F[:, 2]
    r3 = np.sqrt(d * d + y * y + z * z)
    b1D = np.stack([d / r3, -y / r3, -z / r3], axis=-1)
    diff = R_W_F[:, :, 0] - b1D
    psi = 0.25 * np.sum(diff * diff, axis=-1)
    return psi, psi + np.sum(p_F * p_F, axis=-1) / (c1 * c1)


def commands(
    p_F: Array, R_W_F: Array, v: Array, path: Path, k_ell: float, k_R: float, d: float
) -> tuple[Array, ...]:
    """(ell_dot, q_c, r_c, e_R1, e_R2, Psi) of the flown law, vectorized over N states."""
    return path_following_law.py_func(
        np.ascontiguousarray(p_F.T), np.moveaxis(R_W_F, 0, -1), v, path.k1, path.k2, k_ell, k_R, d
    )


def vector_field(
    state: State, path: Path, v: Array, roll: Array, rates: tuple[Array, Array], k_ell: float
) -> State:
    """f(x): p' = v w1, R_W' = R_W hat([p_roll, q, r]), ell' = (v w1 + k_ell p_F) . t (3.1),
    with p_F resolved in inertial axes as p - p_path(ell)."""
    w1 = state.R_W[:, :, 0]
    t = path.frame(state.ell)[:, :, 0]
    ell_dot = np.sum((v[:, None] * w1 + k_ell * (state.p - path.position(state.ell))) * t, axis=-1)
    omega = np.stack([roll, rates[0], rates[1]], axis=-1)
    return State(v[:, None] * w1, state.R_W @ _hat(omega), ell_dot)


def start_state(p_F: Array, R_W_F: Array, path: Path, ell0: Array) -> State:
    """The inertial state on ``path`` at ell0 with the relative state (p_F, R_W^F)."""
    R_F = path.frame(ell0.astype(float)).real
    p = path.position(ell0.astype(float)).real + np.einsum("nij,nj->ni", R_F, p_F)
    return State(p, R_F @ R_W_F, ell0.astype(float))


@dataclass
class Derivatives:
    """Psi, V, their time derivatives and the law's outputs (3.1)-(3.2) at N states."""

    psi: Array
    V: Array
    psi_dot: Array
    V_dot: Array
    law: tuple[Array, ...]


def derivatives(
    p_F: Array,
    R_W_F: Array,
    v: Array,
    path: Path,
    gains: dict[str, float],
    rng: np.random.Generator,
) -> Derivatives:
    """Psi, V and their time derivatives along the kinematics, by the complex step."""
    ell0 = rng.uniform(-500.0, 500.0, size=len(v))
    x0 = start_state(p_F, R_W_F, path, ell0)
    pF0, RWF0 = (a.real for a in relative(x0, path))
    law = commands(pF0, RWF0, v, path, gains["k_ell"], gains["k_R"], gains["d"])
    roll = rng.uniform(-0.5, 0.5, size=len(v))  # the roll rate must not matter
    f = vector_field(x0, path, v, roll, (law[1], law[2]), gains["k_ell"])
    xc = State(x0.p + 1j * H_CS * f.p, x0.R_W + 1j * H_CS * f.R_W, x0.ell + 1j * H_CS * f.ell)
    psi0, V0 = psi_and_v(x0, path, gains["d"], gains["c1"])
    psic, Vc = psi_and_v(xc, path, gains["d"], gains["c1"])
    return Derivatives(psi0.real, V0.real, psic.imag / H_CS, Vc.imag / H_CS, law)


def rk4_central_vdot(
    p_F: Array, R_W_F: Array, v: Array, path: Path, gains: dict[str, float], h: float
) -> Array:
    """Vdot by RK4 integration of the closed loop (ell' of (3.1) re-evaluated at every stage,
    (q_c, r_c) and p_roll = 0 held) over +-h, +-2h and the 4th-order central difference."""
    x0 = start_state(p_F, R_W_F, path, np.zeros(len(v)))
    pF0, RWF0 = (a.real for a in relative(x0, path))
    law = commands(pF0, RWF0, v, path, gains["k_ell"], gains["k_R"], gains["d"])
    rates, roll = (law[1], law[2]), np.zeros(len(v))

    def step(x: State, dt: float) -> State:
        def add(a: State, b: State, s: float) -> State:
            return State(a.p + s * b.p, a.R_W + s * b.R_W, a.ell + s * b.ell)

        k1 = vector_field(x, path, v, roll, rates, gains["k_ell"])
        k2 = vector_field(add(x, k1, dt / 2), path, v, roll, rates, gains["k_ell"])
        k3 = vector_field(add(x, k2, dt / 2), path, v, roll, rates, gains["k_ell"])
        k4 = vector_field(add(x, k3, dt), path, v, roll, rates, gains["k_ell"])
        inc = State(
            (k1.p + 2 * k2.p + 2 * k3.p + k4.p) / 6,
            (k1.R_W + 2 * k2.R_W + 2 * k3.R_W + k4.R_W) / 6,
            (k1.ell + 2 * k2.ell + 2 * k3.ell + k4.ell) / 6,
        )
        return add(x, inc, dt)

    def V_at(dt: float) -> Array:
        return psi_and_v(step(x0, dt), path, gains["d"], gains["c1"])[1].real

    return (V_at(-2 * h) - 8 * V_at(-h) + 8 * V_at(h) - V_at(2 * h)) / (12 * h)


# ---------------------------------------------------------------- states in Omega_pf


def _unit(a: Array) -> Array:
    return a / np.linalg.norm(a, axis=-1, keepdims=True)


def _attitude(rng: np.random.Generator, b1D: Array, psi: Array) -> Array:
    """R_W^F whose w1 makes Psi = psi with b1D (cos theta = 1 - 2 psi), random roll about w1."""
    n = len(psi)
    u = _unit(np.cross(b1D, rng.normal(size=(n, 3))))  # random direction normal to b1D
    cos_t = 1.0 - 2.0 * psi
    sin_t = np.sqrt(np.clip(1.0 - cos_t * cos_t, 0.0, None))
    w1 = cos_t[:, None] * b1D + sin_t[:, None] * u
    w1 = _unit(w1)
    w2 = _unit(np.cross(w1, rng.normal(size=(n, 3))))
    return np.stack([w1, w2, np.cross(w1, w2)], axis=-1)


def _b1D(p_F: Array, d: float) -> Array:
    y, z = p_F[:, 1], p_F[:, 2]
    return _unit(np.stack([np.full_like(y, d), -y, -z], axis=-1))


def sample_domain(
    rng: np.random.Generator, n: int, gains: dict[str, float]
) -> tuple[Array, Array, Array]:
    """(p_F, R_W^F, v) in Omega_pf (3.7) x [v_min, v_max], v oversampled at the ends.

    A quarter each on prescribed levels of V: uniform in [0, c^2], at the boundary
    V = c^2 (1 - 1e-9 u) and near the origin V ~ 1e-6 c^2, with the split Psi : |p_F|^2/c1^2
    random (20 % pure cases) and 20 % pure cross-track (x_F = 0); the last quarter a rejection
    sample of p_F uniform in the ball |p_F| <= c c1 and w1 uniform in the cap Psi <= c^2.
    """
    c, c1, d = gains["c"], gains["c1"], gains["d"]
    m = n // 4
    level = np.concatenate(
        [
            c * c * rng.uniform(0.0, 1.0, m),
            c * c * (1.0 - 1e-9 * rng.uniform(0.0, 1.0, m)),
            1e-6 * c * c * rng.uniform(0.5, 1.5, m),
        ]
    )
    alpha = rng.uniform(0.0, 1.0, 3 * m)  # share of V in the position term
    pick = rng.uniform(size=3 * m)
    alpha[pick < 0.1], alpha[pick > 0.9] = 0.0, 1.0
    direction = _unit(rng.normal(size=(3 * m, 3)))
    direction[rng.uniform(size=3 * m) < 0.2, 0] = 0.0  # pure cross-track errors, x_F = 0
    direction = _unit(direction)
    p_F1 = c1 * np.sqrt(alpha * level)[:, None] * direction
    R1 = _attitude(rng, _b1D(p_F1, d), (1.0 - alpha) * level)

    k = n - 3 * m
    p_F2 = np.zeros((0, 3))
    R2 = np.zeros((0, 3, 3))
    while len(p_F2) < k:
        p = c * c1 * _unit(rng.normal(size=(k, 3))) * rng.uniform(size=(k, 1)) ** (1 / 3)
        cos_t = rng.uniform(1.0 - 2.0 * c * c, 1.0, k)  # uniform on the cap
        R = _attitude(rng, _b1D(p, d), (1.0 - cos_t) / 2)
        keep = (1.0 - cos_t) / 2 + np.sum(p * p, axis=1) / c1**2 <= c * c
        p_F2, R2 = np.concatenate([p_F2, p[keep]]), np.concatenate([R2, R[keep]])
    p_F = np.concatenate([p_F1, p_F2[:k]])
    R_W_F = np.concatenate([R1, R2[:k]])
    v = rng.uniform(gains["v_min"], gains["v_max"], n)
    end = rng.uniform(size=n)
    v[end < 0.2], v[end > 0.8] = gains["v_min"], gains["v_max"]
    return p_F, R_W_F, v


def _rotation(delta: Array) -> Array:
    """exp(hat(delta)) by Rodrigues' formula, (N, 3) -> (N, 3, 3)."""
    th = np.linalg.norm(delta, axis=-1)[:, None, None]
    K = _hat(delta)
    with np.errstate(invalid="ignore", divide="ignore"):
        a = np.where(th > 1e-8, np.sin(th) / th, 1.0 - th**2 / 6)
        b = np.where(th > 1e-8, (1.0 - np.cos(th)) / th**2, 0.5 - th**2 / 24)
    return np.eye(3) + a * K + b * (K @ K)


def ratios(
    p_F: Array,
    R_W_F: Array,
    v: Array,
    path: Path,
    gains: dict[str, float],
    rng: np.random.Generator,
) -> tuple[Array, Array]:
    """(-Vdot/(2V), V) of each state."""
    der = derivatives(p_F, R_W_F, v, path, gains, rng)
    return -der.V_dot / (2.0 * der.V), der.V


def refine(
    p_F: Array,
    R_W_F: Array,
    v: Array,
    path: Path,
    gains: dict[str, float],
    rng: np.random.Generator,
    iters: int = 250,
) -> tuple[Array, Array, Array, Array]:
    """Random-search descent of -Vdot/(2V) from the given states, staying in Omega_pf x [v]."""
    c2 = gains["c"] ** 2
    lo, hi = gains["v_min"], gains["v_max"]
    r, _ = ratios(p_F, R_W_F, v, path, gains, rng)
    n = len(v)
    for it in range(iters):
        s = 0.1 * 0.985**it
        scale = np.linalg.norm(p_F, axis=1, keepdims=True) + 1e-3 * gains["c1"]
        p2 = p_F + s * scale * rng.normal(size=(n, 3))
        R2 = _rotation(s * 0.3 * rng.normal(size=(n, 3))) @ R_W_F
        v2 = np.clip(v + s * (hi - lo) * rng.normal(size=n), lo, hi)
        r2, V2 = ratios(p2, R2, v2, path, gains, rng)
        ok = (V2 <= c2) & (V2 > 0) & (r2 < r)
        p_F, R_W_F, v, r = (
            np.where(ok[:, None], p2, p_F),
            np.where(ok[:, None, None], R2, R_W_F),
            np.where(ok, v2, v),
            np.where(ok, r2, r),
        )
    return p_F, R_W_F, v, r


def _sharp_rate(gains: dict[str, float]) -> SharpRate:
    """The certificate under test, imported here so that its absence fails (never skips)."""
    try:
        from analysis.certify.sharp_path_following import verified_path_following_rate
    except ImportError as exc:  # fail loudly, never skip: the certificate is what is under test
        pytest.fail(f"analysis.certify.sharp_path_following is not importable: {exc!r}")
    g = gains
    return verified_path_following_rate(
        k_ell=g["k_ell"],
        k_R=g["k_R"],
        d=g["d"],
        c=g["c"],
        c1=g["c1"],
        v_min=g["v_min"],
        v_max=g["v_max"],
    )


def min_ratio(
    gains: dict[str, float], rng: np.random.Generator, n: int = 20000
) -> tuple[Array, Array, Array, Array, list[str]]:
    """-Vdot/(2V) of ``n`` sampled states on a line and on a k2 != 0 circle, plus a descent from
    the 64 smallest: (p_F, R_W^F, v, ratio, path name) of all of them."""
    paths = _paths(rng)
    p_F, R_W_F, v = sample_domain(rng, n, gains)
    out_p, out_R, out_v, out_r, names = [], [], [], [], []
    for name, path in [("line", paths[0]), ("circle k2 != 0", paths[2])]:
        r, V = ratios(p_F, R_W_F, v, path, gains, rng)
        assert np.all(V <= gains["c"] ** 2) and np.all(V > 0)
        best = np.argsort(r)[:64]
        pr, Rr, vr, rr = refine(p_F[best], R_W_F[best], v[best], path, gains, rng)
        out_p += [p_F, pr]
        out_R += [R_W_F, Rr]
        out_v += [v, vr]
        out_r += [r, rr]
        names += [name] * (n + len(best))
    return (
        np.concatenate(out_p),
        np.concatenate(out_R),
        np.concatenate(out_v),
        np.concatenate(out_r),
        names,
    )


# ---------------------------------------------------------------- tests


def test_complex_step_vdot_matches_integrated_kinematics() -> None:
    """The complex-step Vdot equals a derivative from RK4 time integration of the kinematics
    (4th-order central difference, h = 1e-3 s: truncation ~h^4, rounding ~eps V/h ~ 1e-13)."""
    rng = np.random.default_rng(20240611)
    for gains in GAIN_SETS[:2]:
        p_F, R_W_F, v = sample_domain(rng, 400, gains)
        for path in _paths(rng):
            cs = derivatives(p_F, R_W_F, v, path, gains, rng)
            fd = rk4_central_vdot(p_F, R_W_F, v, path, gains, h=1e-3)
            keep = cs.V > 1e-3 * gains["c"] ** 2  # rounding/h dominates the FD at tiny V
            err = np.abs(fd - cs.V_dot) / (np.abs(cs.V_dot) + 1e-3 * cs.V)
            assert keep.sum() > 250
            assert np.max(err[keep]) < 1e-7, np.max(err[keep])


def test_vdot_matches_ideal_tracking_identity() -> None:
    """dPsi/dt = -2 k_R |e_R|^2 with |e_R|^2 = Psi (1 - Psi) under q = q_c, r = r_c (3.2), on a
    line and on circles; the law's ell_dot is (3.1) and its b1D is (2.7)."""
    rng = np.random.default_rng(7)
    for gains in [*GAIN_SETS, UNSTABLE]:
        p_F, R_W_F, v = sample_domain(rng, 4000, gains)
        R_D_F = approach_frame(p_F, gains["d"])
        np.testing.assert_allclose(R_D_F[:, :, 0], _b1D(p_F, gains["d"]), rtol=0, atol=1e-15)
        for path in _paths(rng):
            der = derivatives(p_F, R_W_F, v, path, gains, rng)
            ell_dot, q_c, r_c, e1, e2, psi_law = der.law
            e_sq = e1 * e1 + e2 * e2
            np.testing.assert_allclose(psi_law, der.psi, rtol=1e-9, atol=1e-15)
            np.testing.assert_allclose(e_sq, der.psi * (1 - der.psi), rtol=1e-9, atol=1e-15)
            expected = -2.0 * gains["k_R"] * der.psi * (1.0 - der.psi)
            # rounding: Psi' is (w1 - b1D).(w1' - b1D')/2 with |w1'| <~ 1 rad/s, hence atol
            np.testing.assert_allclose(der.psi_dot, expected, rtol=1e-9, atol=1e-13)
            x_F = p_F[:, 0]
            np.testing.assert_allclose(
                ell_dot, v * R_W_F[:, 0, 0] + gains["k_ell"] * x_F, rtol=1e-12, atol=1e-12
            )
        # the compiled kernel flown is the vectorized py_func evaluated here
        for i in range(5):
            flown = path_following_law(
                p_F[i],
                np.ascontiguousarray(R_W_F[i]),
                v[i],
                0.004,
                -0.002,
                gains["k_ell"],
                gains["k_R"],
                gains["d"],
            )
            ref = path_following_law.py_func(
                p_F[i], R_W_F[i], v[i], 0.004, -0.002, gains["k_ell"], gains["k_R"], gains["d"]
            )
            np.testing.assert_allclose(flown, ref, rtol=1e-13, atol=1e-15)


def test_vdot_independent_of_path_curvature() -> None:
    """The same (p_F, R_W^F, v) on a line and on circles with k1, k2 != 0 gives the same Vdot:
    the feedforward of (3.2) and the -omega_F/I x p_F term of (2.6) cancel the path's rotation.
    The frames used are parallel transport: dR_F/dl = R_F hat([0, -k2, k1]), dp/dl = t."""
    rng = np.random.default_rng(11)
    gains = THESIS
    p_F, R_W_F, v = sample_domain(rng, 4000, gains)
    paths = _paths(rng)
    assert any(p.k2 != 0 for p in paths) and any(p.k1 != 0 for p in paths)
    ell = rng.uniform(-300.0, 300.0, 50)
    for path in paths:
        dR = path.frame(ell + 1j * H_CS).imag / H_CS
        dp = path.position(ell + 1j * H_CS).imag / H_CS
        R_F = path.frame(ell).real
        A = _hat(np.array([0.0, -path.k2, path.k1]))
        np.testing.assert_allclose(dR, R_F @ A, atol=1e-14)
        np.testing.assert_allclose(dp, R_F[:, :, 0], atol=1e-14)
        np.testing.assert_allclose(
            np.swapaxes(R_F, 1, 2) @ R_F, np.broadcast_to(np.eye(3), R_F.shape), atol=1e-14
        )
        assert np.all(np.linalg.det(R_F) > 0)
    ref = derivatives(p_F, R_W_F, v, paths[0], gains, rng)
    for path in paths[1:]:
        der = derivatives(p_F, R_W_F, v, path, gains, rng)
        np.testing.assert_allclose(der.V, ref.V, rtol=1e-12, atol=1e-18)
        np.testing.assert_allclose(der.V_dot, ref.V_dot, rtol=1e-9, atol=1e-14)
    # control: a law fed the wrong curvature on a circle gives a different Vdot
    circle = paths[2]
    wrong = Path(0.0, 0.0, circle.position, circle.frame)
    bad = derivatives(p_F, R_W_F, v, wrong, gains, rng)
    assert np.max(np.abs(bad.V_dot - ref.V_dot)) > 1e-4


@pytest.mark.parametrize("gains", GAIN_SETS, ids=["thesis", "fast", "slow"])
def test_sampled_states_respect_verified_rate(gains: dict[str, float]) -> None:
    """Every sampled state of Omega_pf x [v_min, v_max] has -Vdot/(2V) >= res.lower - TOL_RATIO
    (the verified rate of V = Psi + |p_F|^2/c1^2 behind Lemma 1, (3.6), under ideal rate
    tracking), and res.lower is within 25 % of the smallest rate found."""
    res = _sharp_rate(gains)
    rng = np.random.default_rng(3)
    p_F, R_W_F, v, r, names = min_ratio(gains, rng)
    i = int(np.argmin(r))
    print(
        f"\n{gains}: min sampled -Vdot/(2V) = {r[i]:.6g} 1/s ({names[i]}, v = {v[i]:.3f}, "
        f"p_F = {p_F[i]}), res.lower = {res.lower:.6g}, res.sampled = {res.sampled:.6g}"
    )
    bad = np.flatnonzero(r < res.lower - TOL_RATIO)
    counterexamples = [
        f"p_F={p_F[j].tolist()}, R_W^F={R_W_F[j].tolist()}, v={v[j]!r}, {names[j]}: "
        f"-Vdot/(2V)={r[j]!r} < res.lower={res.lower!r}"
        for j in bad[np.argsort(r[bad])][:5]
    ]
    assert not counterexamples, f"{gains}: {len(bad)} states below the bound:\n" + "\n".join(
        counterexamples
    )
    assert res.status is Status.PASS, (res.status, res.note)
    assert res.lower <= res.sampled
    assert r[i] >= res.lower - TOL_RATIO
    assert r[i] - res.lower <= 0.25 * res.lower, (r[i], res.lower)


def test_unstable_gains_are_not_certified() -> None:
    """With v > k_R c1^2/d, states near the origin have Vdot > 0: no positive rate may pass."""
    res = _sharp_rate(UNSTABLE)
    rng = np.random.default_rng(5)
    p_F, R_W_F, v, r, names = min_ratio(UNSTABLE, rng, n=5000)
    assert r.min() < 0
    assert res.lower <= r.min() + TOL_RATIO
    assert res.status is not Status.PASS

"""Certificates for the communication schedule actually flown (Section 4.1, Appendix B.3).

Lemma 3 guarantees the rate (4.9) for *every* schedule with PE level mu over windows T. For one
given periodic schedule -- Laplacians ``L`` (m, n, n) held for dwell times ``dt`` (m,) and then
repeated -- the coordination error dynamics (4.7) are a periodic linear system, and their exact
decay rate follows from the monodromy matrix Phi (the state-transition matrix over one period):

    zeta(t + P) = Phi(t) zeta(t),  rate = -ln rho(Phi) / P,  P = sum(dt).

A Lyapunov certificate Phi^T X Phi <= rho^2 X, X >= I proves ||zeta(kP)||_X <= rho^k ||zeta(0)||_X.
Two independent routes produce X: the discrete Lyapunov equation (any fleet size) and an SDP solved
with cvxpy/SCS (small fleets, as a cross-check). Each candidate X is re-verified in numpy with a
strict eigenvalue margin before it may count; whatever cannot be verified is UNKNOWN, never PASS.

The speed-tracking error enters as in (4.12): zeta_dot = A_zeta(t) zeta + B_zeta e'_v, with
B_zeta = [Q; 0] and e'_{v,i} = e_{v,i} (w_1,i . t_i) / v_{d,i}, so ||e'_v|| <= ||e_v|| / v_dmin.
"""

from __future__ import annotations

import dataclasses
import math
import re
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg as sla
from numpy.typing import ArrayLike, NDArray

from analysis.certify.conditions import Condition, Status
from analysis.certify.coordination import coordination_error_matrix

Array = NDArray[np.float64]

_EPS = float(np.finfo(float).eps)
#: a spectral radius this close to 1 (or above) is reported as not exponentially stable
STABILITY_TOLERANCE = 1e-9


# ----------------------------------------------------------------------------------------------
# (4.7)/(4.8): the coordination error matrix and the monodromy matrix
# ----------------------------------------------------------------------------------------------


def _check_laplacians(L: ArrayLike, name: str = "L") -> Array:
    L = np.asarray(L, dtype=float)
    if L.ndim < 2 or L.shape[-1] != L.shape[-2]:
        raise ValueError(f"{name} must be a stack of square Laplacians (..., n, n), got {L.shape}")
    scale = max(1.0, float(np.max(np.abs(L), initial=0.0)))
    if not np.allclose(L, np.swapaxes(L, -1, -2), atol=1e-12 * scale):
        raise ValueError(f"{name} must hold symmetric Laplacians of undirected graphs")
    if not np.allclose(L.sum(axis=-1), 0.0, atol=1e-9 * scale):
        raise ValueError(f"{name} must hold Laplacians: every row must sum to zero")
    return L


def _check_schedule(L: ArrayLike, dt: ArrayLike) -> tuple[Array, Array]:
    L = _check_laplacians(L)
    if L.ndim != 3:
        raise ValueError(f"L must be a schedule of Laplacians with shape (m, n, n), got {L.shape}")
    dt = np.asarray(dt, dtype=float)
    if dt.shape != (L.shape[0],):
        raise ValueError(f"dt must hold one dwell time per Laplacian, shape ({L.shape[0]},)")
    if not np.all(np.isfinite(dt)) or np.any(dt <= 0):
        raise ValueError("dt must hold positive, finite dwell times (s)")
    return L, dt


def monodromy(
    L: ArrayLike,
    dt: ArrayLike,
    n_leaders: int,
    k_P: float,
    k_I: float,
    Q: ArrayLike | None = None,
) -> Array:
    """State-transition matrix of (4.7) over one period: Phi = e^{A_m dt_m} ... e^{A_1 dt_1}.

    ``L`` (m, n, n) is held in the order given, L[0] first, so zeta(P) = Phi zeta(0).
    """
    L, dt = _check_schedule(L, dt)
    E = sla.expm(coordination_error_matrix(L, k_P, k_I, n_leaders, Q) * dt[:, None, None])
    Phi = E[0]
    for Ek in E[1:]:
        Phi = Ek @ Phi
    return Phi


def spectral_radius(Phi: ArrayLike) -> float:
    """Largest eigenvalue modulus of a square matrix."""
    return float(np.max(np.abs(np.linalg.eigvals(np.asarray(Phi, dtype=float)))))


def flown_schedule_rate(
    L: ArrayLike,
    dt: ArrayLike,
    n_leaders: int,
    k_P: float,
    k_I: float,
    Q: ArrayLike | None = None,
) -> float:
    """Exact exponential decay rate -ln rho(Phi) / P (1/s) of (4.7) under the periodic schedule.

    It is the supremum of the rates lambda for which ||zeta(t)|| <= kappa e^{-lambda t} ||zeta(0)||
    holds with some kappa; compare with the worst-case guarantee lambda_cd of (4.9).
    """
    L, dt = _check_schedule(L, dt)
    rho = spectral_radius(monodromy(L, dt, n_leaders, k_P, k_I, Q))
    return -math.log(rho) / float(dt.sum()) if rho > 0 else math.inf


# ----------------------------------------------------------------------------------------------
# Lyapunov certificates Phi^T X Phi <= rho^2 X, X >= I
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class LyapunovCertificate:
    """A verified (or not) certificate Phi^T X Phi <= rho^2 X, X >= I for a monodromy Phi.

    ``min_eig_X`` and ``min_eig_lmi`` are the numpy eigenvalue checks of X and of
    rho^2 X - Phi^T X Phi; the latter must exceed ``required_margin`` (a strict margin well above
    rounding error) for the certificate to count. ``certified_rate`` = -ln(rho) / period is what
    the verified X proves; ``exact_rate`` comes from the eigenvalues of Phi.
    """

    status: Status
    method: str
    rho: float
    period: float
    spectral_radius: float
    min_eig_X: float
    min_eig_lmi: float
    required_margin: float
    solves: int = 1
    note: str = ""
    X: Array | None = field(default=None, repr=False, compare=False)

    @property
    def certified_rate(self) -> float:
        if self.status is not Status.PASS:
            return math.nan
        return -math.log(self.rho) / self.period

    @property
    def exact_rate(self) -> float:
        r = self.spectral_radius
        return -math.log(r) / self.period if r > 0 else math.inf

    def condition(self, lambda_cd: float | None = None) -> Condition:
        """The certificate as a theorem-condition record: certified rate > 0 (or vs lambda_cd)."""
        note = self.note
        if lambda_cd is not None and math.isfinite(lambda_cd) and lambda_cd > 0:
            ratio = self.exact_rate / lambda_cd
            note = (note + "; " if note else "") + (f"exact rate / lambda_cd (4.9) = {ratio:.3g}")
        return Condition(
            id="flown_schedule_rate",
            description=f"decay rate of (4.7) under the flown schedule ({self.method} certificate)",
            equation="(4.7)-(4.8)",
            value=float(self.certified_rate) if self.status is Status.PASS else math.nan,
            relation=">",
            threshold=0.0,
            status=self.status,
            note=note,
        )


def _check_monodromy(Phi: ArrayLike, period: float) -> Array:
    Phi = np.asarray(Phi, dtype=float)
    if Phi.ndim != 2 or Phi.shape[0] != Phi.shape[1] or Phi.shape[0] == 0:
        raise ValueError(f"Phi must be a square monodromy matrix, got shape {Phi.shape}")
    if not np.all(np.isfinite(Phi)):
        raise ValueError("Phi must be finite")
    if not (math.isfinite(period) and period > 0):
        raise ValueError(f"period must be a positive time (s), got {period!r}")
    return Phi


def verify_lyapunov(Phi: Array, X: Array, rho: float) -> tuple[float, float, float]:
    """Numpy check of a candidate X: (lambda_min(X), lambda_min(rho^2 X - Phi^T X Phi), margin).

    ``margin`` is the strict threshold the second number must exceed: 1e3 N eps times the size of
    the terms, so that a pass cannot be an artefact of rounding in forming the matrix.
    """
    X = 0.5 * (X + X.T)
    PXP = Phi.T @ X @ Phi
    M = rho**2 * X - PXP
    M = 0.5 * (M + M.T)
    N = X.shape[0]
    size = rho**2 * np.linalg.norm(X, 2) + np.linalg.norm(PXP, 2)
    margin = 1e3 * N * _EPS * size
    return float(np.linalg.eigvalsh(X)[0]), float(np.linalg.eigvalsh(M)[0]), float(margin)


def _judge(
    Phi: Array,
    X: Array,
    rho: float,
    period: float,
    method: str,
    rho_phi: float,
    min_margin: float = 0.0,
    solves: int = 1,
    note: str = "",
    x_tol: float = 1e-9,
    need_contraction: bool = True,
) -> LyapunovCertificate:
    """Re-verify X at rho; PASS only if both eigenvalue checks hold (and rho < 1 if asked)."""
    eig_X, eig_M, margin = verify_lyapunov(Phi, X, rho)
    margin = max(margin, min_margin)
    ok = eig_X >= 1.0 - x_tol and eig_M > margin and (rho < 1.0 or not need_contraction)
    if ok:
        status = Status.PASS
    else:
        status = Status.UNKNOWN
        why = []
        if eig_X < 1.0 - x_tol:
            why.append(f"lambda_min(X) = {eig_X:.3g} < 1")
        if eig_M <= margin:
            why.append(f"lambda_min(rho^2 X - Phi^T X Phi) = {eig_M:.3g} <= margin {margin:.3g}")
        if rho >= 1.0 and need_contraction:
            why.append(f"rho = {rho:.6g} >= 1 proves no decay")
        note = (note + "; " if note else "") + "re-check failed: " + ", ".join(why)
    return LyapunovCertificate(
        status, method, float(rho), float(period), rho_phi, eig_X, eig_M, margin, solves, note, X
    )


def lyapunov_certificate(Phi: ArrayLike, rho: float, period: float = 1.0) -> LyapunovCertificate:
    """Certificate for one rho from the discrete Lyapunov equation (Phi/rho)^T X (Phi/rho) - X = -I.

    The solution is scaled so that lambda_min(X) = 1, then re-verified in numpy
    (:func:`verify_lyapunov`). PASS needs rho < 1 and both checks; otherwise UNKNOWN (a rho at or
    below the spectral radius has no solution X >= 0, which the re-check exposes).
    """
    Phi = _check_monodromy(Phi, period)
    if not (math.isfinite(rho) and rho > 0):
        raise ValueError(f"rho must be a positive contraction factor, got {rho!r}")
    rho_phi = spectral_radius(Phi)
    N = Phi.shape[0]
    conditioning = ""
    try:
        with np.errstate(all="ignore"), warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", sla.LinAlgWarning)
            X = sla.solve_discrete_lyapunov((Phi / rho).T, np.eye(N))
        conditioning = _conditioning_note(caught)
        X = 0.5 * (X + X.T)
        lam = float(np.linalg.eigvalsh(X)[0])
        if not (np.all(np.isfinite(X)) and lam > 0):
            raise np.linalg.LinAlgError(f"Lyapunov solution not positive definite ({lam:.3g})")
        X = X / lam
    except (np.linalg.LinAlgError, ValueError) as exc:
        nan = math.nan
        why = f"discrete Lyapunov solve failed: {exc}"
        why += f"; {conditioning}" if conditioning else ""
        return LyapunovCertificate(
            Status.UNKNOWN, "lyapunov", float(rho), float(period), rho_phi, nan, nan, nan, 1, why,
        )  # fmt: skip
    return _judge(Phi, X, rho, period, "lyapunov", rho_phi, note=conditioning)


def _conditioning_note(caught: list[warnings.WarningMessage]) -> str:
    """Turn scipy's LinAlgWarnings of one Lyapunov solve into a certificate note; re-emit any
    other warning. An ill-conditioned solve is harmless here: every X is re-verified."""
    rconds: list[float] = []
    for w in caught:
        if not issubclass(w.category, sla.LinAlgWarning):
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno, source=w.source)
            continue
        m = re.search(r"rcond\s*=\s*(\d[\d.]*(?:[eE][-+]?\d+)?)", str(w.message))
        rconds.append(float(m.group(1)) if m else math.nan)
    if not rconds:
        return ""
    worst = min(rconds)
    shown = f"rcond = {worst:.3g}" if math.isfinite(worst) else "rcond not reported"
    return f"Lyapunov solve ill-conditioned, {shown}"


def _not_stable(Phi: Array, period: float, method: str, rho_phi: float, solves: int = 0):
    note = (
        f"spectral radius of the monodromy matrix = {rho_phi:.12g} >= 1 - {STABILITY_TOLERANCE:g}:"
        " the flown schedule does not make (4.7) exponentially stable"
    )
    nan = math.nan
    return LyapunovCertificate(
        Status.FAIL, method, nan, float(period), rho_phi, nan, nan, nan, solves, note
    )


def exact_certificate(
    Phi: ArrayLike,
    period: float,
    gaps: tuple[float, ...] = (1e-10, 1e-8, 1e-6, 1e-4, 1e-3, 1e-2, 0.1, 0.5),
) -> LyapunovCertificate:
    """Smallest verifiable rho = rho(Phi) + gap (1 - rho(Phi)) over ``gaps`` (Lyapunov route).

    FAIL when rho(Phi) >= 1 - STABILITY_TOLERANCE (no decay can be certified because the
    eigenvalues show none), UNKNOWN when no gap gives a certificate that passes the re-check.
    Works for any fleet size: one O(N^3) solve per gap tried.
    """
    Phi = _check_monodromy(Phi, period)
    rho_phi = spectral_radius(Phi)
    if rho_phi >= 1.0 - STABILITY_TOLERANCE:
        return _not_stable(Phi, period, "lyapunov", rho_phi)
    last: LyapunovCertificate | None = None
    ill: list[tuple[float, float]] = []  # (gap, rcond) of the gaps not verified
    for k, gap in enumerate(sorted(gaps)):
        rho = rho_phi + gap * (1.0 - rho_phi)
        cert = lyapunov_certificate(Phi, rho, period)
        if cert.status is Status.PASS:
            return _with_solves(_note_ill_conditioned(cert, ill), k + 1)
        m = re.search(r"Lyapunov solve ill-conditioned, rcond = ([^;)]+)", cert.note)
        if m:
            ill.append((gap, float(m.group(1))))
        last = cert
    assert last is not None
    return _with_solves(last, len(gaps))


def _note_ill_conditioned(cert: LyapunovCertificate, ill: list[tuple[float, float]]):
    """Record in the note which smaller gaps were not verified after an ill-conditioned solve."""
    if not ill:
        return cert
    listed = ", ".join(f"{g:g}" for g, _ in ill)
    worst = min(r for _, r in ill)
    extra = (
        f"smaller gap(s) {listed} not verified: ill-conditioned Lyapunov solve "
        f"(smallest rcond = {worst:.3g})"
    )
    return dataclasses.replace(cert, note=(cert.note + "; " if cert.note else "") + extra)


def _with_solves(cert: LyapunovCertificate, solves: int) -> LyapunovCertificate:
    return LyapunovCertificate(
        cert.status, cert.method, cert.rho, cert.period, cert.spectral_radius, cert.min_eig_X,
        cert.min_eig_lmi, cert.required_margin, solves, cert.note, cert.X,
    )  # fmt: skip


class SDPCertifier:
    """The SDP  X >= I,  rho^2 X - Phi^T X Phi >= I  in cvxpy, compiled once, rho a Parameter.

    Feasible exactly when rho > rho(Phi) (then X = (Lyapunov solution)/rho^2 is feasible), so
    bisection on rho recovers the spectral radius without computing eigenvalues. Every solve is
    re-verified in numpy: lambda_min(X) >= 1 - x_tol and lambda_min(rho^2 X - Phi^T X Phi) >= 1/2.
    """

    def __init__(
        self,
        Phi: ArrayLike,
        solver: str = "SCS",
        solver_options: Mapping[str, Any] | None = None,
    ) -> None:
        import cvxpy as cp

        self.Phi = _check_monodromy(Phi, 1.0)
        N = self.Phi.shape[0]
        self._cp = cp
        self.rho2 = cp.Parameter(nonneg=True, value=1.0)
        self.X = cp.Variable((N, N), symmetric=True)
        M = self.rho2 * self.X - self.Phi.T @ self.X @ self.Phi
        eye = np.eye(N)
        self.problem = cp.Problem(
            cp.Minimize(cp.trace(self.X) / N), [self.X >> eye, 0.5 * (M + M.T) >> eye]
        )
        self.solver = solver
        opts: dict[str, Any] = {"eps_abs": 1e-6, "eps_rel": 1e-6} if solver == "SCS" else {}
        opts.update(solver_options or {})
        self.solver_options = opts

    def solve(self, rho: float) -> tuple[str, Array | None]:
        """(status, X) at this rho; status "optimal", "infeasible" or a failure description."""
        cp = self._cp
        self.rho2.value = float(rho) ** 2
        try:
            with warnings.catch_warnings():  # an inaccurate status is handled, not warned about
                warnings.filterwarnings("ignore", message=".*[Ss]olution may be inaccurate")
                self.problem.solve(solver=self.solver, **self.solver_options)
        except (cp.error.SolverError, cp.error.DCPError, ValueError) as exc:
            return f"solver error: {exc}", None
        status = str(self.problem.status)
        if status == cp.OPTIMAL and self.X.value is not None:
            return status, np.array(self.X.value, dtype=float)
        return status, None


def judge_sdp_infeasible(
    period: float, rho_phi: float, solver_status: str, solves: int = 1
) -> LyapunovCertificate:
    """Verdict when the SDP solver reports infeasibility at rho = 1.

    A solver's claim is not independent evidence: FAIL only if numpy confirms
    rho(Phi) >= 1 - STABILITY_TOLERANCE (then no X can prove decay), otherwise UNKNOWN with the
    solver status in the note.
    """
    nan = math.nan
    if rho_phi >= 1.0 - STABILITY_TOLERANCE:
        note = (
            f"SDP {solver_status} at rho = 1, confirmed: spectral radius of Phi = {rho_phi:.12g}"
            f" >= 1 - {STABILITY_TOLERANCE:g}, (4.7) is not exponentially stable"
        )
        return LyapunovCertificate(
            Status.FAIL, "sdp", nan, float(period), rho_phi, nan, nan, nan, solves, note
        )
    note = (
        f"SDP solver status {solver_status!r} at rho = 1, but the spectral radius of Phi ="
        f" {rho_phi:.12g} < 1: the solver's claim is not confirmed"
    )
    return LyapunovCertificate(
        Status.UNKNOWN, "sdp", nan, float(period), rho_phi, nan, nan, nan, solves, note
    )


def sdp_certificate(
    Phi: ArrayLike,
    period: float,
    rho_tol: float = 1e-4,
    solver: str = "SCS",
    solver_options: Mapping[str, Any] | None = None,
    max_solves: int = 40,
    bisection_max_iters: int | None = 5000,
) -> LyapunovCertificate:
    """Smallest rho (to ``rho_tol``) with a verified SDP certificate, by bisection on [0, 1].

    The first solve is at rho = 1: "infeasible" there is FAIL only when numpy confirms
    rho(Phi) >= 1 - STABILITY_TOLERANCE (:func:`judge_sdp_infeasible`), else UNKNOWN; a solver
    error, a non-optimal status (e.g. "optimal_inaccurate") or a failed numpy re-check -> UNKNOWN.
    Solver warnings about inaccurate solutions are silenced (every X is re-verified) and the
    statuses of solves that could not be used are listed in the note.
    Only solves whose X passes the re-check move the upper end of the bracket, so the reported
    rho is always backed by a verified X; a bisection solve that is inaccurate or stops at
    ``bisection_max_iters`` (SCS iterations; near rho(Phi) they become slow) just moves the lower
    end. The eigenvalues of Phi are reported beside the result, never used to produce it.
    """
    Phi = _check_monodromy(Phi, period)
    if not (math.isfinite(rho_tol) and rho_tol > 0):
        raise ValueError(f"rho_tol must be positive, got {rho_tol!r}")
    rho_phi = spectral_radius(Phi)
    sdp = SDPCertifier(Phi, solver, solver_options)
    solves = 1
    status, X = sdp.solve(1.0)
    nan = math.nan
    if status == "infeasible":
        return judge_sdp_infeasible(period, rho_phi, status, solves)
    if X is None:
        note = f"SDP at rho = 1: {status}"
        return LyapunovCertificate(
            Status.UNKNOWN, "sdp", 1.0, float(period), rho_phi, nan, nan, nan, solves, note
        )
    # at rho = 1 the margin (>= I/2) still proves contraction; turn X into the rho it certifies
    best = _judge(
        Phi, X, 1.0, period, "sdp", rho_phi, min_margin=0.5, x_tol=1e-6, need_contraction=False
    )
    best = _tightest(Phi, best, period, rho_phi)
    if best.status is not Status.PASS or best.rho >= 1.0:
        note = best.note or "no rho < 1 verified"
        return LyapunovCertificate(
            Status.UNKNOWN, "sdp", best.rho, float(period), rho_phi, best.min_eig_X,
            best.min_eig_lmi, best.required_margin, solves, note,
        )  # fmt: skip
    if bisection_max_iters is not None and solver == "SCS":
        sdp.solver_options.setdefault("max_iters", bisection_max_iters)
    lo, hi = 0.0, best.rho
    unused: dict[str, int] = {}
    while hi - lo > rho_tol and solves < max_solves:
        mid = 0.5 * (lo + hi)
        solves += 1
        status, X = sdp.solve(mid)
        if X is None and status != "infeasible":
            unused[status] = unused.get(status, 0) + 1
        cand = None
        if X is not None:
            cand = _judge(Phi, X, mid, period, "sdp", rho_phi, min_margin=0.5, x_tol=1e-6)
        if cand is not None and cand.status is Status.PASS:
            best = _tightest(Phi, cand, period, rho_phi)
            hi = best.rho
        else:
            lo = mid
    best = _with_solves(best, solves)
    if unused:
        listed = ", ".join(f"{k} x{v}" for k, v in sorted(unused.items()))
        note = (best.note + "; " if best.note else "") + f"bisection solves not used: {listed}"
        best = dataclasses.replace(best, note=note)
    return best


def _tightest(
    Phi: Array, cert: LyapunovCertificate, period: float, rho_phi: float
) -> LyapunovCertificate:
    """Re-judge a verified X at the smallest rho it certifies, sqrt(lambda_max(X^-1 Phi^T X Phi)),
    nudged up by 1e-9 so the strict margin is met."""
    if cert.status is not Status.PASS or cert.X is None:
        return cert
    X = cert.X
    Lc = np.linalg.cholesky(0.5 * (X + X.T))
    Y = sla.solve_triangular(Lc, Phi.T @ X @ Phi, lower=True)
    Y = sla.solve_triangular(Lc, Y.T, lower=True)
    rho = math.sqrt(max(float(np.linalg.eigvalsh(0.5 * (Y + Y.T))[-1]), 0.0))
    for bump in (1e-9, 1e-6, 1e-3):
        if rho + bump >= cert.rho:
            break
        tight = _judge(Phi, X, rho + bump, period, cert.method, rho_phi)
        if tight.status is Status.PASS:
            return _with_solves(tight, cert.solves)
    return cert


def flown_schedule_certificate(
    L: ArrayLike,
    dt: ArrayLike,
    n_leaders: int,
    k_P: float,
    k_I: float,
    Q: ArrayLike | None = None,
    method: str = "lyapunov",
    **options: Any,
) -> LyapunovCertificate:
    """Certificate of exponential stability of (4.7) under the periodic schedule (L, dt).

    ``method`` is "lyapunov" (discrete Lyapunov equation, any fleet size) or "sdp" (cvxpy/SCS
    bisection, a cross-check for small fleets, say n <= 10); ``options`` go to
    :func:`exact_certificate` or :func:`sdp_certificate`.
    """
    L, dt = _check_schedule(L, dt)
    Phi = monodromy(L, dt, n_leaders, k_P, k_I, Q)
    period = float(dt.sum())
    if method == "lyapunov":
        return exact_certificate(Phi, period, **options)
    if method == "sdp":
        return sdp_certificate(Phi, period, **options)
    raise ValueError(f"method must be 'lyapunov' or 'sdp', got {method!r}")


# ----------------------------------------------------------------------------------------------
# Gain from the speed-tracking error to zeta, (4.12)
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SpeedErrorGain:
    """Upper bound ``gain`` on sup_t ||zeta(t)|| / sup_t ||e'_v(t)|| for (4.12) with zeta(0) = 0.

    It holds for every start phase of the periodic schedule and every piecewise-continuous
    e'_v, with Euclidean norms at each time (the norms of (4.13)). Since |e'_{v,i}| <=
    |e_{v,i}| / v_dmin, ``gain_ev(v_d_min)`` bounds sup||zeta|| / sup||e_v||: the role of
    kappa_zeta1 in (4.13), for this schedule. ``grid_points`` phases per period were evaluated
    and the transition matrices summed over ``periods_summed`` periods before the tail closure.
    """

    gain: float
    grid_points: int
    periods_summed: int

    def gain_ev(self, v_d_min: float) -> float:
        if not (math.isfinite(v_d_min) and v_d_min > 0):
            raise ValueError(f"v_d_min must be a positive speed (m/s), got {v_d_min!r}")
        return self.gain / v_d_min


def _log_norm(A: Array) -> Array:
    """Logarithmic 2-norm lambda_max((A + A^T)/2), so ||e^{A t}|| <= e^{mu t} (t >= 0)."""
    w = np.linalg.eigvalsh(0.5 * (A + np.swapaxes(A, -1, -2)))
    return w[..., -1].astype(np.float64, copy=False)


def _norm2(M: Array) -> Array:
    """Spectral norms of a stack of (N, k) matrices with k <= N, via eigvalsh of M^T M."""
    if M.shape[-1] == 1:
        return np.linalg.norm(M[..., 0], axis=-1)
    MtM = np.swapaxes(M, -1, -2) @ M
    if M.shape[-1] == 2:  # closed form: the larger eigenvalue of [[a, b], [b, c]]
        a, b, c = MtM[..., 0, 0], MtM[..., 0, 1], MtM[..., 1, 1]
        return np.sqrt(0.5 * (a + c) + np.hypot(0.5 * (a - c), b))
    return np.sqrt(np.maximum(np.linalg.eigvalsh(MtM)[..., -1], 0.0))


def _gain_per_phase(step_E, step_h, step_rem, n, N, G, tail, max_periods):
    """g(theta_j) summing ||Phi_theta^k Phi(theta_j, s) B|| for every phase and period (G^2 K),
    batched over the phases theta_j."""
    idx = np.arange(G)
    order = (idx[:, None] - 1 - idx[None, :]) % G  # sub-steps going back from each theta_j
    Xs = np.empty((G, G + 1, N, N))  # Xs[j, r] = Phi(theta_j, later end of sub-step order[j, r])
    Xs[:, 0] = np.eye(N)
    for r in range(G):
        Xs[:, r + 1] = Xs[:, r] @ step_E[order[:, r]]
    Phi = Xs[:, G]
    hs = step_h[order]
    remainder = np.sum(step_rem[order] * np.linalg.norm(Xs[:, :G], 2, axis=(2, 3)), axis=1)
    Y = Xs[:, :G, :, : n - 1]  # Phi_theta^k Phi(theta_j, s) B, up to the factor Q
    main, loose, Pk = np.zeros(G), np.zeros(G), np.broadcast_to(np.eye(N), (G, N, N))
    live = np.arange(G)  # phases whose sum has not reached the tail yet
    k = 0
    while live.size:
        q = np.linalg.norm(Pk, 2, axis=(1, 2))
        done = q <= tail
        main[live[done]] /= 1.0 - q[done]
        loose[live[done]] /= 1.0 - q[done]
        keep = ~done
        live, Pk, Y, q = live[keep], Pk[keep], Y[keep], q[keep]
        if not live.size:
            break
        main[live] += np.sum(hs[live] * _norm2(Y), axis=1)
        loose[live] += q
        k += 1
        if k > max_periods:
            return None, k
        Phi_live = Phi[live]
        Pk = Phi_live @ Pk
        Y = Phi_live[:, None] @ Y
    return main + loose * remainder, k


def _gain_last_period(step_E, step_h, step_rem, n, N, G, tail, max_periods):
    """g(theta_j) with the last period summed from every phase (G^2 products) and earlier periods
    bounded by ||Phi(theta_j, 0)|| sum_k int ||Phi_0^(k-1) Phi(P, s) B|| ds (G K products)."""
    # prefix Pre[j] = Phi(t_j, 0) and suffix Suf[i] = Phi(P, t_i), t_i the sub-step ends
    Pre = np.empty((G + 1, N, N))
    Suf = np.empty((G + 1, N, N))
    Pre[0] = Suf[G] = np.eye(N)
    for i in range(G):
        Pre[i + 1] = step_E[i] @ Pre[i]
        Suf[G - 1 - i] = Suf[G - i] @ step_E[G - 1 - i]
    Phi0 = Pre[G]

    # last period, all phases at once: Xs[j] = Phi(theta_j, later end of the r-th step back)
    idx = np.arange(G)
    Xs = np.broadcast_to(np.eye(N), (G, N, N)).copy()
    cur = np.zeros(G)
    for r in range(G):
        i = (idx - 1 - r) % G
        cur += step_h[i] * _norm2(Xs[:, :, : n - 1]) + step_rem[i] * np.linalg.norm(Xs, axis=(1, 2))
        Xs = Xs @ step_E[i]

    # earlier periods: sum_k ||Phi_0^k W|| for W = Phi(P, t_{i+1}) B, closed geometrically
    W = Suf[1:]  # Phi(P, later end of sub-step i), i = 0..G-1
    Pk = np.eye(N)
    sa = np.zeros(G)  # sum_k ||Phi_0^k W_i B||
    sa_full = np.zeros(G)  # sum_k ||Phi_0^k W_i||_F
    first, first_full = _norm2(W[:, :, : n - 1]), np.linalg.norm(W, axis=(1, 2))
    K = 0
    Y = W
    while True:
        q = float(np.linalg.norm(Pk, 2))
        if q <= tail:
            sa /= 1.0 - q
            sa_full /= 1.0 - q
            break
        sa += _norm2(Y[:, :, : n - 1])
        sa_full += np.linalg.norm(Y, axis=(1, 2))
        K += 1
        if K > max_periods:
            return np.full(G, math.inf), K
        Pk = Phi0 @ Pk
        Y = Phi0 @ Y
    # s in [0, theta_j): Phi(P, s) = W_i, sum over k >= 0; s in [theta_j - P, 0): Phi(P, s) =
    # Phi_0 W_i, the same sum from k = 1
    wa = step_h * sa + step_rem * sa_full
    wb = step_h * (sa - first) + step_rem * (sa_full - first_full)
    ca = np.concatenate([[0.0], np.cumsum(wa)])[:G]  # sum over i < j
    cb = np.cumsum(wb[::-1])[::-1]  # sum over i >= j
    sim = np.linalg.norm(Pre[:G], 2, axis=(1, 2))  # ||Phi(theta_j, 0)||
    return cur + sim * (ca + cb), K


_GAIN_GAPS = (1e-4, 1e-2, 0.1, 0.3)


def _weighted_norm(Phi: Array, gaps: tuple[float, ...], proxy_cols: int):
    """Factor R (X = R^T R) of a Lyapunov matrix of Phi, with c = ||R^-1|| and an upper bound rho
    of ||R Phi R^-1|| < 1, so ||Phi^j M|| <= c rho^j ||R M|| for every j >= 0 and matrix M.

    One discrete Lyapunov solve per gap; kept is the gap with the smallest c rho / (1 - rho)
    (||R B|| + ||R Phi B||), B the first ``proxy_cols`` columns. None when no gap gives rho < 1.
    """
    N = Phi.shape[0]
    rho_phi = spectral_radius(Phi)
    if not rho_phi < 1.0:
        return None
    best, best_score = None, math.inf
    for gap in gaps:
        target = rho_phi + gap * (1.0 - rho_phi)
        try:
            with np.errstate(all="ignore"), warnings.catch_warnings():
                warnings.simplefilter("ignore", sla.LinAlgWarning)
                X = sla.solve_discrete_lyapunov((Phi / target).T, np.eye(N))
            X = 0.5 * (X + X.T)
            Lc = np.linalg.cholesky(X)
        except (np.linalg.LinAlgError, ValueError):
            continue
        if not np.all(np.isfinite(Lc)):
            continue
        R = Lc.T
        M = sla.solve_triangular(Lc, (R @ Phi).T, lower=True).T  # R Phi R^-1
        norm_R, norm_Rinv = (
            float(np.linalg.norm(R, 2)),
            1.0 / float(np.linalg.svd(R, compute_uv=False)[-1]),
        )
        # rounding in forming R Phi R^-1: a margin of 1e3 N eps cond(R) ||Phi||
        rho = float(np.linalg.norm(M, 2)) + 1e3 * N * _EPS * norm_R * norm_Rinv * float(
            np.linalg.norm(Phi, 2)
        )
        if not rho < 1.0:
            continue
        proxy = float(
            np.linalg.norm(R[:, :proxy_cols], 2) + np.linalg.norm((R @ Phi)[:, :proxy_cols], 2)
        )
        score = norm_Rinv * rho / (1.0 - rho) * proxy
        if score < best_score:
            best, best_score = (R, norm_Rinv, rho), score
    return best


def _gain_anchored(step_E, step_h, step_rem, steps, n, N, gaps):
    """g(theta_j) from anchors at the switching instants t_k (about 2 m G + 3 G products).

    At each t_k the last period is summed sub-step by sub-step going back from t_k (one backward
    pass per anchor, batched); earlier periods are closed with the weighted norm of
    :func:`_weighted_norm` for the monodromy matrix Phi_k from phase t_k:
    sum_{j >= 1} ||Phi_k^j Phi(t_k, s) B|| <= c rho / (1 - rho) ||R Phi(t_k, s) B||. Inside dwell
    k, Phi(t_k + tau, s) = e^{A_k tau} Phi(t_k, s), so g(t_k + tau) <= int_0^tau ||e^{A_k sigma}
    B|| dsigma + ||e^{A_k tau}|| g(t_k), both from powers of the dwell's sub-step exponential.
    Returns None when some Phi_k has no weighted norm with rho < 1.
    """
    G, m = step_E.shape[0], steps.size
    off = np.concatenate([[0], np.cumsum(steps)[:-1]])  # first sub-step of each dwell
    # -- inside each dwell: powers E_k^q of its sub-step exponential, batched over dwells
    Pw = np.broadcast_to(np.eye(N), (m, N, N)).copy()
    inner = np.zeros(m)  # int_0^{q h} ||e^{A_k sigma} B|| dsigma, sub-step bound
    inner_at, grow_at = np.empty(G), np.empty(G)
    for q in range(int(steps.max())):
        live = np.flatnonzero(q < steps)
        j = off[live] + q
        P = Pw[live]
        inner_at[j] = inner[live]
        grow_at[j] = np.linalg.norm(P, 2, axis=(1, 2))
        inner[live] += step_h[j] * _norm2(P[:, :, : n - 1]) + step_rem[j] * np.linalg.norm(
            P, axis=(1, 2)
        )
        Pw[live] = P @ step_E[j]
    # -- monodromy from each t_k: Phi_k = Phi(t_k, 0) Phi(P, t_k), from the dwell products Pw
    Pre = np.empty((m + 1, N, N))
    Suf = np.empty((m + 1, N, N))
    Pre[0] = Suf[m] = np.eye(N)
    for k in range(m):
        Pre[k + 1] = Pw[k] @ Pre[k]
        Suf[m - 1 - k] = Suf[m - k] @ Pw[m - 1 - k]
    Rs, scale = np.empty((m, N, N)), np.empty(m)
    for k in range(m):
        w = _weighted_norm(Pre[k] @ Suf[k], gaps, n - 1)
        if w is None:
            return None
        R, c, rho = w
        Rs[k], scale[k] = R, c * rho / (1.0 - rho)
    # -- anchors: backward passes from every t_k with [Phi(t_k, s_+); R_k Phi(t_k, s_+)]
    Xs = np.concatenate([np.broadcast_to(np.eye(N), (m, N, N)), Rs], axis=1)
    last = np.zeros(m)
    for r in range(G):
        i = (off - 1 - r) % G
        Y, RY = Xs[:, :N], Xs[:, N:]
        last += step_h[i] * (_norm2(Y[:, :, : n - 1]) + scale * _norm2(RY[:, :, : n - 1]))
        last += step_rem[i] * (
            np.linalg.norm(Y, axis=(1, 2)) + scale * np.linalg.norm(RY, axis=(1, 2))
        )
        Xs = Xs @ step_E[i]
    dwell = np.repeat(np.arange(m), steps)
    return inner_at + grow_at * last[dwell]


def speed_error_gain(
    L: ArrayLike,
    dt: ArrayLike,
    n_leaders: int,
    k_P: float,
    k_I: float,
    Q: ArrayLike | None = None,
    max_step: float = 0.02,
    tail: float = 1e-2,
    max_periods: int = 100_000,
    exact_budget: float = 2e8,
    last_period_budget: float = 1e9,
) -> SpeedErrorGain:
    """Bound on the L-infinity gain e'_v -> zeta of (4.12) under the periodic schedule (L, dt).

    With zeta(0) = 0, zeta(t) = int_0^t Phi(t, s) B_zeta e'_v(s) ds, so
    ||zeta(t)|| <= g(theta) sup||e'_v|| with g(theta) = int_{-inf}^{theta} ||Phi(theta, s) B_zeta||
    ds at the phase theta of t. g is bounded at the points theta_j of a grid of step <=
    ``max_step`` that contains the switching instants t_k (phase 0 = start of L[0]); every
    approximation is an upper bound, and the smallest of the bounds computed is kept:

    - within one sub-step (s_+ its later end, h its length, mu the logarithmic norm of A,
      mu^+ = max(mu, 0)): ||Phi(theta, s) B|| <= ||Phi(theta, s_+) B|| + ||Phi(theta, s_+)||_F h
      e^{mu^+ h} ||A B||;
    - anchored route (always; about 2 m G + 3 G products of N x N matrices, m dwells, plus m
      Lyapunov solves per gap tried): at each t_k the last period is summed going back from t_k;
      earlier periods use a weighted norm ||v||_X = ||R v||, X = R^T R from the discrete Lyapunov
      equation of the monodromy matrix Phi_k from phase t_k, with rho >= ||R Phi_k R^-1|| (computed,
      plus a rounding margin) and c = ||R^-1||, so sum_{j>=1} ||Phi_k^j M|| <= c rho / (1 - rho)
      ||R M||. Inside dwell k, g(t_k + tau) <= int_0^tau ||e^{A_k sigma} B|| dsigma +
      ||e^{A_k tau}|| g(t_k), from the powers of the dwell's sub-step exponential;
    - last-period route (when G^2 N^3 <= ``last_period_budget``): the last period, s in
      (theta_j - P, theta_j], summed from every phase (G^2 products); earlier periods use
      Phi_theta^k Phi(theta, s) = Phi(theta, 0) Phi_0^(k-1) Phi(P, s), so their part is
      <= ||Phi(theta, 0)|| sum_k int ||Phi_0^(k-1) Phi(P, s) B|| ds, summed to the first K with
      q = ||Phi_0^K|| <= ``tail`` and closed by the factor 1 / (1 - q);
    - per-phase route (when also G^2 K N^3 <= ``exact_budget``): earlier periods summed per
      phase without the factor ||Phi(theta, 0)||, to ||Phi_theta^K|| <= ``tail``;
    - phases inside a sub-step are covered by e^{mu^+ h} (g(theta_j) + h ||B||), ||B|| = 1.

    ``periods_summed`` is K (0 when only the anchored route ran); the gain is inf if no route
    gives a finite bound (K > ``max_periods``, or no weighted norm with rho < 1).
    """
    L, dt = _check_schedule(L, dt)
    if not (math.isfinite(max_step) and max_step > 0):
        raise ValueError(f"max_step must be a positive time (s), got {max_step!r}")
    if not (0 < tail < 1):
        raise ValueError(f"tail must lie in (0, 1), got {tail!r}")
    n = L.shape[-1]
    A = coordination_error_matrix(L, k_P, k_I, n_leaders, Q)
    m, N = A.shape[0], A.shape[-1]
    steps = np.maximum(1, np.ceil(dt / max_step).astype(int))
    h = dt / steps
    E = sla.expm(A * h[:, None, None])
    mu_plus = np.maximum(_log_norm(A), 0.0)
    # ||A B|| = ||A[:, :, :n-1] Q|| = ||A[:, :, :n-1]|| because Q has orthonormal rows
    norm_AB = np.linalg.norm(A[:, :, : n - 1], 2, axis=(1, 2))
    dwell = np.repeat(np.arange(m), steps)  # sub-steps of one period, in time order
    G = dwell.size
    step_E = E[dwell]
    step_h = h[dwell]
    step_rem = step_h**2 * np.exp(mu_plus[dwell] * step_h) * norm_AB[dwell]

    g = _gain_anchored(step_E, step_h, step_rem, steps, n, N, _GAIN_GAPS)
    if g is None:
        g = np.full(G, math.inf)
    K = 0
    if G * G * N**3 <= last_period_budget:  # affordable: the last period from every phase
        g_last, K = _gain_last_period(step_E, step_h, step_rem, n, N, G, tail, max_periods)
        g = np.minimum(g, g_last)
        if G * G * K * N**3 <= exact_budget:  # the per-phase sum, tighter still
            g_exact, _ = _gain_per_phase(step_E, step_h, step_rem, n, N, G, tail, max_periods)
            if g_exact is not None:
                g = np.minimum(g, g_exact)
    if not np.all(np.isfinite(g)):
        return SpeedErrorGain(math.inf, G, K)
    cover = np.exp(mu_plus[dwell] * step_h) * (g + step_h)
    return SpeedErrorGain(float(np.max(cover)), G, K)

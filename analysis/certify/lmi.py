"""Lemma 1 as a linear matrix inequality (Appendix C.1), solved with cvxpy and re-verified.

In the proof of Lemma 1, with x = [||e_R||, ||p_F||],
V_pf_dot <= -2 x^T M x and V_pf <= x^T D x inside Omega_pf, where

    M = [[k_R, -b], [-b, k~_ell / c1^2]],  b = v_max / (c1^2 (1 - 2c^2)),
    D = diag(1 / (1 - c^2), 1 / c1^2),

so M >= lambda D gives V_pf_dot <= -2 lambda V_pf. The largest such lambda is lambda_pf_bar of
(3.6); here it is computed as an SDP (maximize lambda s.t. M - lambda D >= 0), an independent
route to the closed form.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from analysis.certify.conditions import Status
from analysis.certify.path_following import lemma1_matrices

Array = NDArray[np.float64]

#: the numpy re-check needs lambda_min > RECHECK_MARGIN * eps * scale (scale = largest |entry|)
RECHECK_MARGIN = 1e3
_EPS = float(np.finfo(float).eps)


@dataclass(frozen=True)
class Lemma1LMI:
    """Result of the Lemma 1 LMI: the verified rate, or nan with status UNKNOWN.

    ``min_eig`` is lambda_min(S (M - rate D) S) computed in numpy for the congruence
    S = diag(1, c1) used in the solve; it must exceed ``RECHECK_MARGIN * eps * scale`` (scale the
    largest |entry| of S M S) for the LMI to count as verified at ``rate``. ``status`` is PASS
    only for a verified, positive rate; FAIL when numpy confirms lambda_min(S M S) <= 0, i.e. no
    lambda > 0 satisfies M >= lambda D (the rate of (3.6) is not positive: (3.4) fails); UNKNOWN
    otherwise (solver error, non-optimal status, failed re-check, or a non-positive solver rate
    that numpy does not confirm).
    """

    rate: float
    status: Status
    solver_status: str
    min_eig: float


def lemma1_lmi(
    k_ell: float,
    k_R: float,
    d: float,
    c: float,
    c1: float,
    v_min: float,
    v_max: float,
    solver: str = "CLARABEL",
    **solver_options: Any,
) -> Lemma1LMI:
    """Largest lambda with M >= lambda D (proof of Lemma 1), by SDP, re-verified in numpy.

    The LMI is solved after the congruence S = diag(1, c1) (same solution set, better scaled).
    The solver's optimum is backed off by 1e-10 .. 1e-5 (relative, plus 2 RECHECK_MARGIN eps
    scale absolute) and accepted at the first back-off where numpy finds
    lambda_min(S (M - rate D) S) > RECHECK_MARGIN eps scale; otherwise (solver error,
    non-optimal status, failed check) the result is UNKNOWN with rate nan. A verified rate <= 0
    is FAIL when numpy also finds lambda_min(S M S) <= 0 (see :class:`Lemma1LMI`).
    ``solver_options`` are passed to ``Problem.solve``.
    """
    import cvxpy as cp

    M, D = lemma1_matrices(k_ell, k_R, d, c, c1, v_min, v_max)
    S = np.diag([1.0, float(c1)])
    Ms, Ds = S @ M @ S, S @ D @ S
    lam = cp.Variable()
    problem = cp.Problem(cp.Maximize(lam), [Ms - lam * Ds >> 0])
    try:
        problem.solve(solver=solver, **solver_options)
    except (cp.error.SolverError, ValueError) as exc:
        return Lemma1LMI(math.nan, Status.UNKNOWN, f"solver error: {exc}", math.nan)
    status = str(problem.status)
    if status != cp.OPTIMAL or lam.value is None:
        return Lemma1LMI(math.nan, Status.UNKNOWN, status, math.nan)
    scale = float(np.max(np.abs(Ms)))
    margin = RECHECK_MARGIN * _EPS * scale
    min_eig = math.nan
    lam0 = float(lam.value)
    for back_off in (1e-10, 1e-9, 1e-8, 1e-7, 1e-6, 1e-5):
        rate = lam0 - back_off * abs(lam0) - 2.0 * margin
        min_eig = float(np.linalg.eigvalsh(Ms - rate * Ds)[0])
        if min_eig > margin:
            break
    else:
        return Lemma1LMI(math.nan, Status.UNKNOWN, status + ", numpy re-check failed", min_eig)
    if rate > 0:
        return Lemma1LMI(rate, Status.PASS, status, min_eig)
    if float(np.linalg.eigvalsh(Ms)[0]) <= 0.0:  # M >= lambda D fails for every lambda > 0
        return Lemma1LMI(rate, Status.FAIL, status + ", rate <= 0: (3.4) fails", min_eig)
    return Lemma1LMI(
        rate, Status.UNKNOWN, status + ", solver rate <= 0 but lambda_min(S M S) > 0", min_eig
    )


def lemma1_lmi_rate(
    k_ell: float, k_R: float, d: float, c: float, c1: float, v_min: float, v_max: float
) -> float:
    """lambda_pf_bar (3.6) from the Lemma 1 LMI (nan if the solve cannot be verified)."""
    return lemma1_lmi(k_ell, k_R, d, c, c1, v_min, v_max).rate

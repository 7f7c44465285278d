"""Lemma 1 as an LMI (Appendix C.1) against the closed form (3.6)."""

import math

import numpy as np
import pytest

from analysis.certify.conditions import Status
from analysis.certify.lmi import RECHECK_MARGIN, lemma1_lmi, lemma1_lmi_rate
from analysis.certify.path_following import lemma1_matrices, path_following_rate


def _hand_eq_3_6(k_ell, k_R, d, c, c1, v_min, v_max):
    """(3.6) with (3.5), typed from the thesis independently of the package."""
    kt = min(k_ell, v_min / math.sqrt(d**2 + c**2 * c1**2))
    a = k_R * (1 - c**2)
    return (kt + a) / 2 - 0.5 * math.sqrt(
        (kt - a) ** 2 + 4 * (1 - c**2) * v_max**2 / (c1**2 * (1 - 2 * c**2) ** 2)
    )


def _random_design(rng, satisfy_3_4=True):
    c = rng.uniform(0.05, 0.69)
    c1 = rng.uniform(20.0, 300.0)
    d = rng.uniform(20.0, 400.0)
    v_min = rng.uniform(10.0, 25.0)
    v_max = v_min + rng.uniform(1.0, 20.0)
    k_ell = rng.uniform(0.01, 1.0)
    kt = min(k_ell, v_min / math.sqrt(d**2 + c**2 * c1**2))
    k_R_min = v_max**2 / (c1**2 * (1 - 2 * c**2) ** 2) / kt  # (3.4) with equality
    k_R = k_R_min * (rng.uniform(1.05, 20.0) if satisfy_3_4 else rng.uniform(0.05, 0.95))
    return k_ell, k_R, d, c, c1, v_min, v_max


def test_lemma1_lmi_matches_eq_3_6():
    rng = np.random.default_rng(7)
    for _ in range(25):
        args = _random_design(rng)
        res = lemma1_lmi(*args)
        assert res.status is Status.PASS
        closed = path_following_rate(*args)
        assert closed == pytest.approx(_hand_eq_3_6(*args), rel=1e-12)
        assert res.rate > 0  # (3.4) holds, so the rate is positive
        assert res.rate == pytest.approx(closed, rel=2e-6, abs=1e-12)
        assert res.rate <= closed + 1e-12  # the verified value never overstates (3.6)


def test_lemma1_lmi_is_nonpositive_when_eq_3_4_fails():
    rng = np.random.default_rng(8)
    for _ in range(10):
        args = _random_design(rng, satisfy_3_4=False)
        rate = lemma1_lmi_rate(*args)
        assert rate <= 1e-12
        assert rate == pytest.approx(_hand_eq_3_6(*args), rel=2e-6, abs=1e-12)


def test_lemma1_lmi_fails_when_eq_3_4_fails():
    rng = np.random.default_rng(18)
    for _ in range(10):
        args = _random_design(rng, satisfy_3_4=False)
        res = lemma1_lmi(*args)
        assert res.status is Status.FAIL  # PASS means a positive verified rate, never this
        assert res.rate <= 0
        M, _ = lemma1_matrices(*args)
        assert np.linalg.eigvalsh(M)[0] < 0  # independent: no lambda > 0 has M >= lambda D


def test_lemma1_lmi_pass_has_strict_numpy_margin():
    rng = np.random.default_rng(19)
    eps = np.finfo(float).eps
    for _ in range(10):
        args = _random_design(rng)
        res = lemma1_lmi(*args)
        assert res.status is Status.PASS and res.rate > 0
        M, D = lemma1_matrices(*args)
        S = np.diag([1.0, args[4]])
        Ms, Ds = S @ M @ S, S @ D @ S
        margin = RECHECK_MARGIN * eps * np.max(np.abs(Ms))
        assert res.min_eig > margin
        assert np.linalg.eigvalsh(Ms - res.rate * Ds)[0] == pytest.approx(res.min_eig, abs=1e-15)


def test_lemma1_lmi_at_chapter_3_gains():
    # Ch. 3 gains k_ell = 0.2, k_R = 0.5, d = 125 m; c = 0.5, c1 = 100 m, speeds 18-32 m/s
    args = (0.2, 0.5, 125.0, 0.5, 100.0, 18.0, 32.0)
    assert lemma1_lmi_rate(*args) == pytest.approx(_hand_eq_3_6(*args), rel=2e-6)


def test_lemma1_matrix_certifies_the_rate_and_no_more():
    args = (0.2, 5.0, 60.0, 0.3, 50.0, 18.0, 25.0)
    M, D = lemma1_matrices(*args)
    lam = _hand_eq_3_6(*args)
    assert np.linalg.eigvalsh(M - lam * D)[0] == pytest.approx(0.0, abs=1e-12)
    assert np.linalg.eigvalsh(M - lam * (1 + 1e-6) * D)[0] < 0


@pytest.mark.filterwarnings("ignore:Solution may be inaccurate")
def test_lemma1_lmi_forced_solver_failure_is_unknown():
    res = lemma1_lmi(0.2, 0.5, 125.0, 0.5, 100.0, 18.0, 32.0, solver="SCS", max_iters=1)
    assert res.status is Status.UNKNOWN
    assert math.isnan(res.rate)


@pytest.mark.parametrize(
    "bad, match",
    [
        ({"c": 0.75}, "1/sqrt"),
        ({"c1": -1.0}, "c1"),
        ({"v_min": 40.0}, "v_min"),
        ({"k_R": 0.0}, "k_R"),
    ],
)
def test_lemma1_lmi_rejects_bad_input(bad, match):
    args = dict(k_ell=0.2, k_R=0.5, d=125.0, c=0.5, c1=100.0, v_min=18.0, v_max=32.0)
    args.update(bad)
    with pytest.raises(ValueError, match=match):
        lemma1_lmi(**args)

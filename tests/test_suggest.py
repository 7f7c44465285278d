"""Gain suggestions: Remark 10 / (4.17) and the bounded search for path-following gains."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg

from analysis.certify.suggest import suggest_coordination_gains, suggest_path_following_gains
from analysis.cli import main

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "simultaneous_arrival.toml"
SPEEDS = [(18.0, 32.0), (20.0, 30.0)]
BOX = dict(k_ell_range=(0.01, 2.0), k_R_range=(0.05, 5.0), d_range=(10.0, 1000.0))


def _admissible_rate(k_ell, k_R, d, c, c1):
    """Fleet rate from the Lyapunov matrices of Appendix C.1 (generalized eigenvalues), not (3.6).

    Admissible when d exceeds the (4.16) bound and the matrix M of the proof is positive
    definite for every vehicle, which is (3.4).
    """
    if not d > 2.0 * np.sqrt(1 - c**2) * c * c1 / (1 - 2 * c**2):
        return -np.inf
    rates = []
    for v_min, v_max in SPEEDS:
        kt = min(k_ell, v_min / np.sqrt(d**2 + c**2 * c1**2))
        b = v_max / (c1**2 * (1 - 2 * c**2))
        M = np.array([[k_R, -b], [-b, kt / c1**2]])
        W = np.diag([1 / (1 - c**2), 1 / c1**2])
        lam = scipy.linalg.eigh(M, W, eigvals_only=True)[0]
        if not lam > 0:
            return -np.inf
        rates.append(lam)
    return min(rates)


def test_coordination_suggestion_is_remark_10_with_4_17():
    k_P, k_I = suggest_coordination_gains(3, 1, 0.3, 5.0)
    assert k_P == pytest.approx(1.0 / 15.0)
    # (4.17): k_I/k_P = lam_p rho (n/n_l) / (1 + rho n/n_l), lam_p = k_P n mu / (1 + k_P n T)^2
    lam_p = k_P * 3 * 0.3 / (1 + k_P * 3 * 5.0) ** 2
    exact = k_P * lam_p * 6.0 / 7.0
    # rounded up to 4 significant digits: never below (4.17), so rho_k' >= 2 (admissible)
    assert exact <= k_I <= exact * (1 + 1e-3)
    assert f"{k_I:.4g}" == f"{k_I:.10g}".rstrip("0")
    r = k_I / (k_P * lam_p)
    assert 2.0 <= (r / (1 - r)) / 3 <= 2.002
    # every vehicle a leader: no integral states, no k_I to suggest
    assert suggest_coordination_gains(3, 3, 0.3, 5.0) == (pytest.approx(1.0 / 15.0), None)


def test_path_following_search_beats_random_admissible_gains():
    c, c1 = 0.3, 150.0
    best = suggest_path_following_gains(c, c1, SPEEDS, **BOX)
    assert best is not None
    assert best.lambda_pf == pytest.approx(
        _admissible_rate(best.k_ell, best.k_R, best.d, c, c1), rel=1e-9
    )
    rng = np.random.default_rng(7)
    lo = np.log([BOX["k_ell_range"][0], BOX["k_R_range"][0], BOX["d_range"][0]])
    hi = np.log([BOX["k_ell_range"][1], BOX["k_R_range"][1], BOX["d_range"][1]])
    samples = np.exp(rng.uniform(lo, hi, size=(2000, 3)))
    sampled = max(_admissible_rate(*x, c, c1) for x in samples)
    assert best.lambda_pf >= sampled * (1 - 1e-3)


def test_no_admissible_gains_in_the_box_gives_none():
    # c1 tiny: (3.4) needs k_R k~_ell > v_max^2/(c1^2 (1-2c^2)^2), far beyond the box
    assert suggest_path_following_gains(0.3, 0.5, SPEEDS, points=5, refinements=0) is None


def test_cli_suggest_shows_the_margins_the_suggestion_would_give(capsys):
    main(["certify", str(EXAMPLE), "--suggest", "--json"])
    out = json.loads(capsys.readouterr().out)
    sug = out["suggestion"]
    assert sug["gains"]["k_P"] == pytest.approx(1.0 / 15.0)
    status = {c["id"]: c["status"] for c in sug["certificate"]["conditions"]}
    assert status["k_I_admissible"] == "PASS"
    assert all(v == "PASS" for k, v in status.items() if k.startswith("design_constraint"))
    assert sug["certificate"]["quantities"]["lambda_pf"] >= out["quantities"]["lambda_pf"]


def test_suggest_says_why_no_coordination_gains_when_mu_is_zero(tmp_path, capsys):
    import tomllib

    import tomli_w

    data = tomllib.loads(EXAMPLE.read_text())
    data["network"]["topologies"] = [[["uav1", "uav2"]]]  # uav3 never linked: mu = 0
    data["network"]["schedule"] = {"kind": "periodic", "sequence": [1], "dwell": 0.5}
    f = tmp_path / "disconnected.toml"
    f.write_text(tomli_w.dumps(data))
    main(["certify", str(f), "--suggest", "--json"])
    notes = json.loads(capsys.readouterr().out)["suggestion"]["notes"]
    assert any("no coordination gains" in line for line in notes)

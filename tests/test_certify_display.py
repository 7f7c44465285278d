"""The text table of `fleetcert certify`: admissible bounds that admit nothing read as such."""

from __future__ import annotations

import math

import pytest

from analysis.certify.certificate import Certificate
from analysis.certify.quantities import QUANTITIES
from analysis.cli import main
from analysis.report.certificate_text import certificate_json, render_table
from analysis.resources import examples_dir


def _table(**quantities: float) -> str:
    return render_table(Certificate.of("m", quantities, []))


@pytest.mark.parametrize("value", [-2.1e-11, 0.0, -3.0])
def test_admissible_gamma_v_at_or_below_zero_reads_none(value):
    text = _table(gamma_v_max=value)
    assert "admissible gamma_v" in text
    assert "none: no gamma_v > 0 satisfies (4.23)" in text
    assert "e-11" not in text and "m/s" not in text


def test_admissible_gamma_omega_at_or_below_zero_reads_none():
    assert "none: no gamma_omega > 0 satisfies (3.8)" in _table(gamma_omega_max=-1e-9)


def test_positive_and_undecided_admissible_bounds_print_their_number():
    text = _table(gamma_v_max=0.25, gamma_omega_max=math.nan)
    assert "none:" not in text
    gamma_v = next(line for line in text.splitlines() if "admissible gamma_v" in line)
    assert gamma_v.split()[-3:] == ["0.25", "m/s", "(4.23)"]
    gamma_omega = next(line for line in text.splitlines() if "admissible gamma_omega" in line)
    assert gamma_omega.split()[-3] == "-"  # NaN: not computed


def test_admissible_bounds_are_the_two_of_lemma_2_and_theorem_2_on_each_route():
    bounds = {k: s.admissible_for for k, s in QUANTITIES.items() if s.admissible_for}
    assert bounds == {
        "gamma_omega_max": "gamma_omega",
        "gamma_v_max": "gamma_v",
        "gamma_omega_admissible_sharp": "gamma_omega",
        "gamma_v_admissible_sharp": "gamma_v",
    }


def test_unregistered_quantity_is_refused():
    with pytest.raises(ValueError, match="not_a_quantity"):
        Certificate.of("m", {"mu": 0.3, "not_a_quantity": 1.0}, [])


def test_table_and_json_read_the_same_typed_quantities():
    cert = Certificate.of("m", {"T": 5.0, "mu": 0.3, "lambda_pf": math.inf}, [])
    mu = cert.quantities["mu"]
    assert (mu.value, mu.unit, mu.equation, mu.label) == (0.3, "", "(2.14)", "PE level mu")
    assert cert.values == {"lambda_pf": math.inf, "mu": 0.3, "T": 5.0}
    assert list(cert.quantities) == ["lambda_pf", "mu", "T"]  # the order of QUANTITIES
    assert certificate_json(cert)["quantities"] == {"lambda_pf": "inf", "mu": 0.3, "T": 5.0}
    lines = _table(T=5.0, mu=0.3).splitlines()
    assert [line.split()[-2:] for line in lines if "PE " in line] == [
        ["0.3", "(2.14)"],
        ["s", "(2.14)"],
    ]


def test_suggested_gains_of_the_thesis_example_admit_no_gamma_v(capsys):
    # with the prescribed k_I the (4.23) bound of Theorem 2 is not positive for this fleet
    main(["certify", "--suggest", str(examples_dir() / "simultaneous_arrival.toml")])
    out = capsys.readouterr().out
    assert "none: no gamma_v > 0 satisfies (4.23)" in out
    lines = [line for line in out.splitlines() if "admissible gamma_v" in line]
    assert lines and all("none:" in line for line in lines)

"""The text table of `fleetcert certify`: admissible bounds that admit nothing read as such."""

from __future__ import annotations

import math

import pytest

from analysis.certify.certificate import Certificate
from analysis.cli import main
from analysis.commands.certify import ADMISSIBLE_BOUNDS, QUANTITY_LABELS, render_table
from analysis.resources import examples_dir


def _table(**quantities: float) -> str:
    return render_table(Certificate(mission="m", quantities=quantities, conditions=[]))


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


def test_every_admissible_bound_has_a_label():
    assert set(ADMISSIBLE_BOUNDS) <= set(QUANTITY_LABELS)


def test_suggested_gains_of_the_thesis_example_admit_no_gamma_v(capsys):
    # with the prescribed k_I the (4.23) bound of Theorem 2 is not positive for this fleet
    main(["certify", "--suggest", str(examples_dir() / "simultaneous_arrival.toml")])
    out = capsys.readouterr().out
    assert "none: no gamma_v > 0 satisfies (4.23)" in out
    lines = [line for line in out.splitlines() if "admissible gamma_v" in line]
    assert lines and all("none:" in line for line in lines)

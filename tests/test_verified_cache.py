"""The on-disk cache of verified results: a hit returns the stored value only for the same
computation; damaged entries are computed again; an unwritable cache is skipped."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from analysis.certify import verified_cache as vc

CALLS: list[tuple] = []


def _square(x: float, a: np.ndarray) -> list[float]:
    CALLS.append((x, a.tobytes()))
    return [x * x, float(a.sum()), math.inf]


@pytest.fixture(autouse=True)
def _cache_home(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.delenv(vc.ENV_SWITCH, raising=False)
    CALLS.clear()


def test_hit_only_for_the_same_arguments():
    a = np.arange(3.0)
    assert vc.cached("sq", _square, 2.0, a) == [4.0, 3.0, math.inf]
    assert vc.cached("sq", _square, 2.0, a) == [4.0, 3.0, math.inf]
    assert len(CALLS) == 1
    vc.cached("sq", _square, 2.0, a.astype(np.float32))  # same values, other dtype
    vc.cached("sq", _square, 2.0 + 1e-16 * 4, a)  # the next float
    vc.cached("other kind", _square, 2.0, a)
    assert len(CALLS) == 4


def test_damaged_entries_are_computed_again():
    a = np.ones(2)
    vc.cached("sq", _square, 3.0, a)
    (entry,) = list(vc.cache_dir().glob("*.json"))
    for text in ("", "{", "[]", json.dumps({"kind": "sq", "key": entry.stem, "value": "x"}),
                 json.dumps({"kind": "sq", "key": "another", "value": [1.0]})):  # fmt: skip
        entry.write_text(text)
        assert vc.cached("sq", _square, 3.0, a) == [9.0, 2.0, math.inf]
    assert len(CALLS) == 6


def test_unwritable_cache_and_switch_off(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocker))
    assert vc.cached("sq", _square, 1.5, np.zeros(1)) == [2.25, 0.0, math.inf]
    monkeypatch.setenv(vc.ENV_SWITCH, "0")
    vc.cached("sq", _square, 1.5, np.zeros(1))
    assert len(CALLS) == 2


def test_not_kept_values_are_not_stored():
    vc.cached("sq", _square, 5.0, np.zeros(1), keep=lambda v: False)
    vc.cached("sq", _square, 5.0, np.zeros(1), keep=lambda v: False)
    assert len(CALLS) == 2 and not list(vc.cache_dir().glob("*.json"))


def test_unkeyable_argument_is_refused():
    with pytest.raises(TypeError, match="dict"):
        vc.cached("sq", _square, {"x": 1}, np.zeros(1))

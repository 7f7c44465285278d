"""examples/vendor_autopilot.toml: the Sec. 4.4.1 mission flown by three Aerosonde FMUs in
5 m/s wind with gusts, with the adapters of Secs. 3.2/4.3 and without them
(examples/vendor_autopilot_raw.toml). Flown to t = 50 s here (the README has the full run)."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from analysis.engines.simulate import simulate
from analysis.fmu.build import ensure_fmu
from analysis.missions import load_mission

ROOT = Path(__file__).resolve().parents[1]


def _fly(name: str, tmp_path: Path, t_final: float = 50.0, estimator: bool = False):
    fmu = ensure_fmu("Aerosonde", "2.0")
    text = (ROOT / "examples" / name).read_text()
    if estimator:
        text = text.replace('wind_estimate = "fmu"', 'wind_estimate = "estimator"')
    text = text.replace('"../fmus/Aerosonde_fmi2.fmu"', f'"{fmu}"')
    text = text.replace("t_final = 95.0", f"t_final = {t_final}")
    path = tmp_path / name
    path.write_text(text)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        run = simulate(load_mission(path))
    return run, [str(w.message) for w in caught]


@pytest.fixture(scope="module")
def flights(tmp_path_factory: pytest.TempPathFactory):
    tmp = tmp_path_factory.mktemp("vendor")
    return {
        "adapted": _fly("vendor_autopilot.toml", tmp),
        "raw": _fly("vendor_autopilot_raw.toml", tmp),
    }


def test_adapters_keep_the_vendor_fleet_on_its_paths(flights) -> None:
    (adapted, log), (raw, _) = flights["adapted"], flights["raw"]
    a, r = adapted.summary(), raw.summary()
    assert a["completed"] and r["completed"]
    assert a["max_p_F_after_transient"] < 10.0 < r["max_p_F_after_transient"]
    assert a["gamma_r"]["after_transient"] < r["gamma_r"]["after_transient"]
    # the vehicles start outside Omega_pf: the secondary loop engages and hands back, logged
    on = [m for m in log if "secondary loop ON" in m]
    off = [m for m in log if "secondary loop OFF" in m]
    assert on and len(off) == len(on)


def test_vendor_fleet_stays_coordinated(flights) -> None:
    a = flights["adapted"][0].summary()
    assert a["final_coordination_error"] < 1.0
    assert np.isfinite(a["min_separation"]) and a["min_separation"] > 100.0


def test_the_wind_estimator_flies_the_mission_too(tmp_path: Path) -> None:
    run, _ = _fly("vendor_autopilot.toml", tmp_path, t_final=36.0, estimator=True)
    s = run.summary()
    assert s["completed"] and s["max_p_F_after_transient"] < 10.0

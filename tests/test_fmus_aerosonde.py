"""The vendor-style Aerosonde FMU (models/Aerosonde): validation, trim, hands-off flight,
coordinated turn, gusts, units in modelDescription.xml, `fmus check` with the shipped mapping."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from analysis.fmu.build import ensure_fmu
from analysis.fmu.check import check_fmu, load_mapping

ROOT = Path(__file__).resolve().parents[1]
KNOT = 1852.0 / 3600.0


class Flight:
    """The FMI 2.0 Aerosonde in this process, stepped at dt."""

    def __init__(self, start: dict[str, float] | None = None) -> None:
        path = ensure_fmu("Aerosonde", "2.0")
        self.md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.folder = extract(str(path))
        self.fmu = FMU2Slave(
            guid=self.md.guid,
            unzipDirectory=self.folder,
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName="a",
        )
        self.fmu.instantiate()
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        for k, x in (start or {}).items():
            self.fmu.setReal([self.vr[k]], [x])
        self.fmu.exitInitializationMode()
        self.t = 0.0

    def get(self, *names: str) -> list[float]:
        return self.fmu.getReal([self.vr[n] for n in names])

    def set(self, **values: float) -> None:
        for k, x in values.items():
            self.fmu.setReal([self.vr[k]], [x])

    def step(self, dt: float = 0.02) -> None:
        self.fmu.doStep(self.t, dt)
        self.t += dt

    def close(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_validates_and_declares_vendor_units(version: str) -> None:
    path = ensure_fmu("Aerosonde", version)
    assert validate_fmu(str(path)) == []
    md = read_model_description(str(path))
    units = {v.name: v.unit for v in md.modelVariables}
    assert units["cmd_pitch_rate_dps"] == "deg/s" and units["cmd_ias_kt"] == "kn"
    assert units["pos_d_ft"] == "ft" and units["alpha_deg"] == "deg"
    factors = {u.name: u.baseUnit.factor for u in md.unitDefinitions}
    assert factors["kn"] == pytest.approx(KNOT) and factors["ft"] == pytest.approx(0.3048)
    assert md.modelExchange is not None and md.coSimulation is not None


def test_trimmed_hands_off_holds_altitude_and_speed() -> None:
    f = Flight()
    alt0, ias0 = f.get("alt_ft", "ias_kt")
    assert ias0 * KNOT == pytest.approx(20.0, abs=1e-3)
    for _ in range(3000):  # 60 s
        f.step()
    alt, ias, phi, gs = f.get("alt_ft", "ias_kt", "phi_deg", "gs_kt")
    f.close()
    assert abs(alt - alt0) * 0.3048 < 0.5
    assert abs(ias - ias0) * KNOT < 0.05 and gs == pytest.approx(ias, abs=1e-6)
    assert abs(phi) < 0.1


def test_yaw_rate_command_flies_a_coordinated_turn() -> None:
    """Body rates (q_b, r_b) = omega (sin phi, cos phi) (level-turn body rates at small theta)
    settle into a turn at omega with small sideslip and altitude held."""
    omega = 6.0  # deg/s
    f = Flight()
    alt0 = f.get("alt_ft")[0]
    psi_hist, beta_max = [], 0.0
    for k in range(3000):
        phi, theta = (math.radians(x) for x in f.get("phi_deg", "theta_deg"))
        f.set(cmd_pitch_rate_dps=omega * math.sin(phi) * math.cos(theta),
              cmd_yaw_rate_dps=omega * math.cos(phi) * math.cos(theta))  # fmt: skip
        f.step()
        psi, beta = f.get("psi_deg", "beta_deg")
        psi_hist.append(psi)
        if k > 500:
            beta_max = max(beta_max, abs(beta))
    alt, phi, ias = f.get("alt_ft", "phi_deg", "ias_kt")
    f.close()
    rate = np.diff(np.unwrap(np.radians(psi_hist[1500:]))).mean() / 0.02
    assert math.degrees(rate) == pytest.approx(omega, rel=0.03)
    expected_bank = math.degrees(math.atan(ias * KNOT * math.radians(omega) / 9.81))
    assert phi == pytest.approx(expected_bank, abs=1.5)
    assert beta_max < 2.0
    assert abs(alt - alt0) * 0.3048 < 10.0


def test_gusts_are_seeded_and_steady_wind_is_crabbed() -> None:
    start = {"wind_e_kt": 5.0 / KNOT, "gust_intensity": 1.0, "gust_seed": 7.0}
    runs = []
    for seed in (7.0, 7.0, 8.0):
        f = Flight({**start, "gust_seed": seed})
        track = []
        for _ in range(500):
            f.step()
            track.append(f.get("vel_n_mps", "vel_e_mps", "ias_kt"))
        runs.append(np.array(track))
        f.close()
    assert np.array_equal(runs[0], runs[1]) and not np.array_equal(runs[0], runs[2])
    # the initial track is north (init_track_deg = 0) in a 5 m/s crosswind from the west
    f = Flight({"wind_e_kt": 5.0 / KNOT})
    vn, ve, psi = f.get("vel_n_mps", "vel_e_mps", "psi_deg")
    f.close()
    assert ve == pytest.approx(0.0, abs=1e-9) and psi == pytest.approx(
        -math.degrees(math.asin(0.25))
    )


def test_fmus_check_with_the_shipped_mapping_runs_60_s() -> None:
    mapping = load_mapping(ROOT / "examples" / "vendor_mapping.toml")
    for version in ("2.0", "3.0"):
        report = check_fmu(ensure_fmu("Aerosonde", version), run_seconds=60, mapping=mapping)
        assert report.fit, report.format()

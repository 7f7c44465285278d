"""Flights against the sharp certificate (try to break it): every bundled mission the sharp
route certifies is flown in dispersed configurations, and every flight that starts in the
certified domain with measured tracking bounds within the admissible ones must stay inside the
certified envelopes. A violation is a bug in the certificate. The certified missions also pass
again with the bounds measured in their own nominal flight (``certify --measured``)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from analysis.certify.certificate import certify_mission
from analysis.certify.measured import certify_measured
from analysis.certify.sharp_path_following import pf_envelope
from analysis.engines.results import read_results
from analysis.engines.simulate import simulate
from analysis.missions import load_mission

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
CERTIFIED = ["certified_single_uav", "certified_arrival"]
CONFIGS = 32
#: rounding of the recorded histories (float64 kernels; the envelope is evaluated in numpy)
ROUNDING = 1e-9


@pytest.mark.parametrize("name", CERTIFIED)
def test_dispersed_flights_stay_inside_the_sharp_envelopes(name: str, tmp_path: Path) -> None:
    mission = load_mission(EXAMPLES / f"{name}.toml")
    cert = certify_mission(mission, route="sharp")
    assert cert.verdict.value == "PASS"
    q = cert.values
    lam, c, c1, c2 = q["lambda_pf_sharp"], q["c_sharp"], q["c1_sharp"], q["c2_sharp"]
    gamma_omega_adm = q["gamma_omega_admissible_sharp"]
    gamma_v_adm = q.get("gamma_v_admissible_sharp", math.inf)
    simulate(mission, engine="batch", configs=CONFIGS, seed=3, output=tmp_path / "d.npz")
    r = read_results(tmp_path / "d.npz")
    t, names = r.time, list(r.vehicle)
    paths = {v.name: p for v, p in zip(mission.vehicles, mission.paths, strict=True)}
    followers = [v.name for v in mission.vehicles if not v.leader]
    n = len(names)
    applicable = 0
    for k, pc in enumerate(r.summary["per_config"]):
        g_omega = math.hypot(pc["gamma_q"]["all_t"], pc["gamma_r"]["all_t"])
        g_v = pc["gamma_v"]["all_t"] or 0.0
        V = {
            m: r.vehicle[m]["Psi"][k] + np.sum(r.vehicle[m]["p_F"][k] ** 2, axis=-1) / c1**2
            for m in names
        }
        if not (all(V[m][0] <= c * c for m in names) and g_omega < gamma_omega_adm
                and g_v < gamma_v_adm):  # fmt: skip
            continue  # the theorem does not apply to this flight
        applicable += 1
        for m in names:
            rec = r.vehicle[m]
            # Omega_pf is invariant, and V_pf^(1/2) stays below the comparison envelope
            assert V[m].max() <= c * c * (1 + ROUNDING), (name, k, m)
            env = pf_envelope(V[m][0], t, lam, g_omega)
            assert np.all(np.sqrt(V[m]) <= env * (1 + ROUNDING) + ROUNDING), (name, k, m)
            # (3.3) and (4.1) inside the domain
            lim = next(v.limits for v in mission.vehicles if v.name == m)
            assert lim.v_min <= rec["v"][k].min() and rec["v"][k].max() <= lim.v_max
            w1 = rec["R_W_I"][k][:, :, 0]
            tangent = paths[m].tangent(np.clip(rec["ell"][k], 0.0, paths[m].length))
            assert np.min(np.sum(w1 * tangent, axis=-1)) >= c2 - ROUNDING, (name, k, m)
        if n > 1:
            # (4.28) with zeta(0) = 0, and |u_coord - 1| by the flown schedule's gain
            xi = np.stack([r.vehicle[m]["xi"][k] for m in names], axis=-1)
            chi = np.stack([r.vehicle[m]["chi_I"][k] - 1.0 for m in followers], axis=-1)
            zeta = np.sqrt(np.sum((xi - xi.mean(axis=-1, keepdims=True)) ** 2, axis=-1)
                           + np.sum(chi**2, axis=-1))  # fmt: skip
            assert zeta.max() <= q["kappa_zeta1_sharp"] * math.sqrt(n) * g_v + ROUNDING
            u = np.stack([r.vehicle[m]["u_coord"][k] for m in names], axis=-1)
            assert np.abs(u - 1.0).max() <= q["kappa_u_sharp"] * math.sqrt(n) * g_v + ROUNDING
    # the test must not pass by finding nothing to check
    assert applicable >= 0.75 * CONFIGS, applicable


@pytest.mark.parametrize("name", CERTIFIED)
@pytest.mark.parametrize("reading", ["after_transient", "all_t"])
def test_certified_missions_pass_with_their_own_flight(
    name: str, reading: str, tmp_path: Path
) -> None:
    mission = load_mission(EXAMPLES / f"{name}.toml")
    out = tmp_path / "nominal.h5"
    simulate(mission, engine="fmu", output=out)
    _, cert, measured = certify_measured(mission, out, reading)
    assert cert.verdict.value == "PASS", [c.id for c in cert.conditions if c.status.value != "PASS"
                                          and c.route != "thesis"]  # fmt: skip
    # the declared bounds of the file cover what the flight measured over all t
    ap = mission.autopilot
    for g, declared in (("gamma_q", ap.gamma_q), ("gamma_r", ap.gamma_r), ("gamma_v", ap.gamma_v)):
        assert (measured.gamma[g]["all_t"] or 0.0) <= declared, g
    assert read_results(out).attrs.get("completed")

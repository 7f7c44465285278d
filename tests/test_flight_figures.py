"""Flight figures of ``fleetcert simulate --plot``, drawn from synthetic results files."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from matplotlib.figure import Figure
from matplotlib.image import imread

from analysis.engines.flight import FLEET_SIGNALS, VEHICLE_SIGNALS
from analysis.engines.results import ResultsWriter, read_results
from analysis.report import flight_figures
from analysis.report.flight_figures import FIGURES, write_flight_figures

PLANT_ONLY = ("v", "q", "r", "q_c", "r_c", "v_c", "q_cmd", "r_cmd", "v_cmd", "p_F", "e_R", "Psi")
ALL = list(FIGURES)
SINGLE = ["trajectories", "path_following", "rate_commands", "speeds"]


def _rot_z(psi: float) -> np.ndarray:
    c, s = np.cos(psi), np.sin(psi)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _vehicle(i: int, t: float, leader: bool, virtual: bool) -> dict[str, np.ndarray]:
    """Vehicle i at time t: flies north along its lane, offsets decaying, speeds settling."""
    decay = np.exp(-t / 5.0)
    target = np.array([20.0 * t, 150.0 * i, -300.0 - 10.0 * i])
    p_F = np.array([-30.0, 20.0 - 10.0 * i, 5.0]) * decay
    psi = 0.4 * (-1) ** i * decay
    R = _rot_z(psi)
    q = 0.05 * np.exp(-t) * np.sin(t)
    r = -0.4 * (-1) ** i * decay / 5.0
    xi = t + 0.6 * (i - 1) * np.exp(-t / 8.0)
    rec = {
        "position": target + p_F,
        "R_W_I": R,
        "v": 20.0 + 3.0 * decay,
        "q": q,
        "r": r,
        "q_c": 1.2 * q,
        "r_c": 1.1 * r,
        "v_c": 20.0 + 4.0 * decay,
        "q_cmd": np.clip(1.2 * q, -0.3, 0.3),
        "r_cmd": np.clip(1.1 * r, -0.3, 0.3),
        "v_cmd": min(20.0 + 4.0 * decay, 32.0),
        "ell": 20.0 * t,
        "ell_dot": 20.0 - 8.0 * decay,
        "target": target,
        "p_F": p_F,
        "e_R": np.array([0.0, np.sin(psi / 2.0)]),
        "Psi": 0.5 * (1.0 - np.cos(psi)),
        "xi": xi,
        "xi_dot": 1.0 - 0.6 * (i - 1) / 8.0 * np.exp(-t / 8.0),
        "chi_I": 1.0 if leader else 1.0 + 0.03 * (i + 1) * np.sin(t / 4.0),
        "u_coord": 1.0,
        "v_d": 20.0,
        "q_sat": 0,
        "r_sat": 0,
        "v_sat": 0,
    }
    if virtual:
        rec = {k: (np.full(np.shape(x), np.nan) if k in PLANT_ONLY else x) for k, x in rec.items()}
        rec["R_W_I"] = np.full((3, 3), np.nan)
    return rec


def synthetic(
    path: Path,
    vehicles: tuple[str, ...] = ("uav1", "uav2", "sensor"),
    virtual: tuple[str, ...] = ("sensor",),
    configs: int | None = None,
    ticks: int = 301,
    completed: bool = True,
) -> Path:
    """A plausible results file: vehicle 0 leads, ``virtual`` vehicles have no airframe."""
    dt = 0.1
    summary = {
        "arrival_times": {v: 25.0 + 0.1 * i for i, v in enumerate(vehicles) if v not in virtual},
        "arrival_spread": 0.1,
        "final_coordination_error": 0.01,
        "max_p_F_after_transient": 5.0,
        "gamma_q": {"all_t": 0.01, "after_transient": 0.001},
        "gamma_r": {"all_t": 0.02, "after_transient": 0.002},
        "speed_range": [19.5, 23.0],
    }
    if configs is not None:
        summary = {"configs": configs, "per_config": [summary] * configs}
    attrs = {"mission": "synthetic_mission", "transient": 10.0, "rate_limit": 0.3, "dt": dt}
    batch = () if configs is None else (configs,)
    with ResultsWriter(path, vehicles=vehicles, vehicle_signals=VEHICLE_SIGNALS,
                       fleet_signals=FLEET_SIGNALS, attrs=attrs, configs=configs,
                       chunk=64) as writer:  # fmt: skip
        for k in range(ticks):
            t = k * dt
            recs = [_vehicle(i, t, i == 0, v in virtual) for i, v in enumerate(vehicles)]
            vehicle = {
                s.name: np.broadcast_to(
                    np.stack([np.asarray(r[s.name], dtype=s.dtype) for r in recs]),
                    (*batch, len(vehicles), *s.shape),
                )
                for s in VEHICLE_SIGNALS
            }
            fleet = {
                "graph": np.broadcast_to(np.int32((k // 5) % 3), batch),
                "mu_hat": np.broadcast_to(np.nan if t < 2.0 else 0.3, batch),
            }
            writer.append(t, vehicle, fleet)
        writer.close(completed=completed, reason="" if completed else "FMU uav2 crashed",
                      summary=summary)  # fmt: skip
    return path


def check_png(path: Path) -> None:
    """A decodable PNG of a readable size that is not blank."""
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", path
    assert 15_000 < len(data) < 3_000_000, (path, len(data))
    image = imread(path)
    height, width = image.shape[:2]
    assert 500 <= width <= 2500 and 400 <= height <= 2000, (path, image.shape)
    assert float(image[..., :3].std()) > 0.05, f"{path} looks blank"


def test_fleet_with_a_virtual_vehicle_writes_every_figure(tmp_path: Path) -> None:
    results = synthetic(tmp_path / "fleet.h5")
    files = write_flight_figures(results, tmp_path / "plots")
    assert [f.name for f in files] == [f"{name}.png" for name in ALL]
    assert sorted((tmp_path / "plots").iterdir()) == sorted(files)
    for f in files:
        check_png(f)


def test_single_vehicle_skips_coordination_and_network(tmp_path: Path) -> None:
    results = synthetic(tmp_path / "single.csv", vehicles=("uav1",), virtual=())
    files = write_flight_figures(results, tmp_path / "new" / "folder")
    assert [f.name for f in files] == [f"{name}.png" for name in SINGLE]
    for f in files:
        check_png(f)
    r = read_results(results)
    assert flight_figures.coordination_figure(r) is None
    assert flight_figures.network_figure(r) is None


def test_figures_are_figures_with_the_mission_in_the_title(tmp_path: Path) -> None:
    r = read_results(synthetic(tmp_path / "fleet.npz"))
    for name, draw in FIGURES.items():
        fig = draw(r)
        assert isinstance(fig, Figure), name
        assert fig.get_suptitle().startswith("synthetic_mission: "), name
        assert "configuration" not in fig.get_suptitle()


def test_configurations_draw_configuration_0(tmp_path: Path) -> None:
    r = read_results(synthetic(tmp_path / "batch.h5", configs=3, ticks=120))
    assert r.vehicle["uav1"]["position"].shape == (3, 120, 3)
    for name, draw in FIGURES.items():
        fig = draw(r)
        assert fig is not None, name
        assert "configuration 0 of 3" in fig.get_suptitle(), name
    labels = [t.get_text() for t in FIGURES["coordination"](r).legends[-1].get_texts()]
    assert "uav1 (arrival 25.00 s)" in labels  # the arrivals of per_config[0]


def test_stopped_flight_says_so(tmp_path: Path) -> None:
    r = read_results(synthetic(tmp_path / "stopped.h5", ticks=50, completed=False))
    title = flight_figures.path_following_figure(r).get_suptitle()
    assert "stopped at t = 4.9 s: FMU uav2 crashed" in title


def test_larger_fleet_shares_axes(tmp_path: Path) -> None:
    """Five airframes: one row of rate axes for all, 10 pairs drawn grey with their extreme."""
    names = tuple(f"uav{i}" for i in range(5))
    r = read_results(synthetic(tmp_path / "five.h5", vehicles=names, virtual=(), ticks=80))
    rates = flight_figures.rate_commands_figure(r)
    assert len(rates.axes) == 2
    coordination = flight_figures.coordination_figure(r)
    labels = [t.get_text() for t in coordination.axes[0].get_legend().get_texts()]
    assert labels == ["max |xi_i - xi_j| over 10 pairs", "each pair"]


def test_too_short_a_file_writes_nothing(tmp_path: Path) -> None:
    results = synthetic(tmp_path / "one.h5", ticks=1)
    assert write_flight_figures(results, tmp_path / "plots") == []


def test_no_pyplot_and_no_backend_switch(tmp_path: Path) -> None:
    results = synthetic(tmp_path / "fleet.h5", ticks=40)
    code = textwrap.dedent(f"""
        import sys
        import matplotlib
        matplotlib.use("svg")
        from analysis.report.flight_figures import write_flight_figures
        files = write_flight_figures({str(results)!r}, {str(tmp_path / "plots")!r})
        assert len(files) == 6, files
        assert "matplotlib.pyplot" not in sys.modules
        assert matplotlib.get_backend() == "svg", matplotlib.get_backend()
    """)
    subprocess.run([sys.executable, "-c", code], check=True, timeout=240)


@pytest.mark.parametrize("missing", ["graph", "mu_hat"])
def test_network_without_records(tmp_path: Path, missing: str) -> None:
    r = read_results(synthetic(tmp_path / "fleet.h5", ticks=40))
    del r.fleet[missing]
    fig = flight_figures.network_figure(r)
    assert (fig is None) == (missing == "graph")

"""Monte Carlo campaigns: chunks through the batch engine, local processes or Dask (a real
LocalCluster and a real `dask scheduler` + `dask worker` on localhost), resumable store."""

from __future__ import annotations

import concurrent.futures as cf
import json
import os
import pickle
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from analysis.campaigns import ChunkTask, StoreError, run_campaign, run_chunk
from analysis.engines.dispersions import draw
from analysis.engines.fleet import fleet_from_mission
from analysis.errors import MissionError
from analysis.missions import load_mission

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
LAWS = ("basic", "hybrid", "edge")


def _inline():
    """Chunks in this process (the campaign logic without the cost of starting workers)."""
    return cf.ThreadPoolExecutor(max_workers=1)


@pytest.fixture(scope="module")
def mission(tmp_path_factory) -> Path:
    """The Chapter 6 campaign mission, cut to 4 s of flight so that campaigns take seconds."""
    tmp = tmp_path_factory.mktemp("campaign")
    text = (EXAMPLES / "chapter6_campaign.toml").read_text()
    text = text.replace("t_final = 175.0", "t_final = 4.0")
    path = tmp / "ch6.toml"
    path.write_text(text)
    return path


def test_tasks_and_results_are_plain_picklable_data(mission):
    task = ChunkTask(str(mission), 4, 1, 0, 2, LAWS, 0)
    assert pickle.loads(pickle.dumps(task)) == task
    out = run_chunk(task)
    keys = ("convergence", "entered", "flight_convergence", "final_error", "arrival_spread")
    assert set(out) == {f"{law}/{k}" for law in LAWS for k in keys}
    assert all(v.shape == (2,) for v in out.values())
    assert pickle.loads(pickle.dumps(out)).keys() == out.keys()


def test_a_chunk_reads_an_edited_mission_again(mission, tmp_path):
    """A process keeps each law's fleet for a mission file's contents (its sha256), so that
    its chunks share one; a file edited between two chunks is read again."""
    path = tmp_path / "edited.toml"
    path.write_text(mission.read_text())
    task = ChunkTask(str(path), 2, 1, 0, 1, ("basic",), 0)
    before = run_chunk(task)["basic/final_error"]
    assert run_chunk(task)["basic/final_error"] == before
    path.write_text(mission.read_text().replace("k_P = 0.1", "k_P = 0.5"))
    assert run_chunk(task)["basic/final_error"] != before


def test_chunking_does_not_change_the_campaign(mission):
    """The draw is made for all configurations, then cut: chunk size changes nothing (the
    kinematic runs depend on the draw as the flights do, at a fraction of their cost)."""
    a = run_campaign(mission, 4, 3, LAWS, chunk=4, executor=_inline(), flights=False)
    b = run_campaign(mission, 4, 3, LAWS, chunk=1, executor=_inline(), flights=False)
    for k in a.arrays:
        np.testing.assert_array_equal(a.arrays[k], b.arrays[k])


def test_an_interrupted_campaign_resumes_and_ends_with_the_same_table(mission, tmp_path):
    ref = run_campaign(mission, 4, 5, LAWS, chunk=2, executor=_inline())
    store = tmp_path / "store"
    first = run_campaign(mission, 4, 5, LAWS, chunk=2, store=store, executor=_inline())
    (store / "chunk-00001.npz").unlink()  # as if the campaign had been stopped after one chunk
    manifest = json.loads((store / "manifest.json").read_text())
    del manifest["chunks"]["00001"]  # the record follows its chunk
    (store / "manifest.json").write_text(json.dumps(manifest))
    done = []
    again = run_campaign(
        mission, 4, 5, LAWS, chunk=2, store=store, progress=done.append, executor=_inline()
    )
    assert done[0] == 2  # the stored chunk was not flown again
    for k in ref.arrays:
        np.testing.assert_array_equal(again.arrays[k], ref.arrays[k])
        np.testing.assert_array_equal(first.arrays[k], ref.arrays[k])
    assert again.table == ref.table


def test_a_store_of_another_campaign_is_refused(mission, tmp_path):
    store = tmp_path / "store"
    run_campaign(mission, 2, 1, ("basic",), chunk=2, store=store, executor=_inline())
    with pytest.raises(StoreError, match="seed"):
        run_campaign(mission, 2, 2, ("basic",), chunk=2, store=store, executor=_inline())
    with pytest.raises(StoreError, match="laws"):
        run_campaign(mission, 2, 1, ("basic", "edge"), chunk=2, store=store, executor=_inline())
    other = tmp_path / "other.toml"
    other.write_text(mission.read_text() + "\n# another mission\n")
    with pytest.raises(StoreError, match="mission_sha256"):
        run_campaign(other, 2, 1, ("basic",), chunk=2, store=store, executor=_inline())


def test_bad_laws_and_missions_are_clear_errors(mission):
    with pytest.raises(MissionError, match="--laws"):
        run_campaign(mission, 2, 1, ("fastest",))
    with pytest.raises(MissionError, match="dispersions"):
        run_campaign(EXAMPLES / "single_uav.toml", 2, 1, ("basic",))


def test_the_same_table_on_a_dask_local_cluster(mission):
    distributed = pytest.importorskip("dask.distributed")
    ref = run_campaign(mission, 4, 7, LAWS, chunk=2, executor=_inline(), flights=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:  # fmt: skip
        with distributed.Client(cluster) as client:
            got = run_campaign(mission, 4, 7, LAWS, chunk=2, executor=client.get_executor(),
                               flights=False)  # fmt: skip
    assert got.table == ref.table
    for k in ref.arrays:
        np.testing.assert_array_equal(got.arrays[k], ref.arrays[k])


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_montecarlo_cli_through_a_real_dask_scheduler_and_worker(mission, tmp_path):
    if shutil.which("dask", path=str(Path(sys.executable).parent)) is None:
        pytest.skip("the dask command is not installed")
    dask = str(Path(sys.executable).parent / "dask")
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    env = dict(os.environ, DASK_DISTRIBUTED__WORKER__DAEMON="False")
    sched = subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port),
                              "--no-dashboard"], env=env, stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL)  # fmt: skip
    worker = None
    try:
        time.sleep(2.0)
        worker = subprocess.Popen([dask, "worker", addr, "--nworkers", "1", "--nthreads", "1",
                                   "--no-dashboard"], env=env, cwd=tmp_path,
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
        out = subprocess.run(
            [sys.executable, "-m", "analysis", "montecarlo", str(mission), "--configs", "2",
             "--seed", "3", "--laws", "basic,hybrid", "--chunk", "1", "--scheduler", addr,
             "--json"], capture_output=True, text=True, timeout=240,
        )  # fmt: skip
        assert out.returncode == 0, out.stderr
        import json

        table = json.loads(out.stdout)["table"]
        ref = run_campaign(mission, 2, 3, ("basic", "hybrid"), chunk=1, executor=_inline()).table
        assert table == json.loads(json.dumps(ref))
    finally:
        for p in (worker, sched):
            if p is not None:
                p.terminate()
                p.wait(timeout=30)


def test_table_6_1_the_estimators_speed_up_the_coordination_dynamics():
    """Sec. 6.2 on the bundled campaign (its 175 s mission), kinematic level only: every run
    enters the 0.1 band of ||zeta||; normalized by the basic law's, the times are positive,
    below 1 on average, and the hybrid law is the faster one (thesis: means 0.427 and 0.505)."""
    res = run_campaign(EXAMPLES / "chapter6_campaign.toml", 12, 1, LAWS, chunk=12,
                       executor=_inline(), flights=False)  # fmt: skip
    assert set(res.arrays) == {f"{law}/{k}" for law in LAWS for k in ("convergence", "entered")}
    for law in LAWS:
        assert res.arrays[f"{law}/entered"].all()
        assert res.table[law]["not_entered"] == 0
    base = res.arrays["basic/convergence"]
    ok = base > 0
    assert ok.sum() >= 10  # a configuration may start inside the band (basic time 0)
    for law in ("hybrid", "edge"):
        x = res.arrays[f"{law}/convergence"][ok] / base[ok]
        assert np.all(np.isfinite(x)) and np.all(x > 0)
        assert res.table[law]["normalized_mean"] == pytest.approx(x.mean())
        assert res.table[law]["normalized_mean"] < 0.9
        assert np.isfinite(res.table[law]["mean"])
        assert res.table[law]["thesis"]["mean"] == {"hybrid": 0.4270, "edge": 0.5051}[law]
    assert res.table["hybrid"]["normalized_mean"] < res.table["edge"]["normalized_mean"]
    assert abs(res.table["hybrid"]["normalized_mean"] - 0.427) < 0.15


def test_kinematic_initial_states_are_the_projections_on_the_paths():
    """xi_i(0) = eta_i(ell_i(0) / ell_f): the along-track offset over the starting desired
    speed (paths start straight); ||zeta(0)|| = |Q xi(0)| for any admissible Q (4.6)."""
    from analysis.campaigns.kinematic import initial_coordination_states
    from analysis.engines.dispersions import draw
    from analysis.engines.fleet import fleet_from_mission
    from analysis.guidance.coordination import coordination_error_norm
    from analysis.missions import load_mission
    from analysis.network import coordination_projection

    fleet = fleet_from_mission(load_mission(EXAMPLES / "chapter6_campaign.toml"))
    cfg = draw(fleet, 5, 2)
    xi0 = initial_coordination_states(fleet, cfg)
    tab = fleet.setup.tables
    for i in range(fleet.n):
        along = (cfg.position[:, i] - tab.pos[i, 0]) @ tab.frame[i, 0, :, 0]
        np.testing.assert_allclose(xi0[:, i], along / tab.vd[i, 0], rtol=1e-3, atol=1e-3)
    Q = coordination_projection(fleet.n)
    chi = np.ones(fleet.n)
    for b in range(cfg.count):
        z = coordination_error_norm(xi0[b], chi, fleet.setup.leader)
        assert z == pytest.approx(np.linalg.norm(Q @ xi0[b]))
    road = fleet_from_mission(load_mission(EXAMPLES / "road_search.toml"))
    xi0 = initial_coordination_states(road, draw(road, 3, 2))
    assert np.all(xi0[:, road.setup.virtual] == 0.0)  # the virtual leader has no airframe
    assert np.all(xi0[:, ~road.setup.virtual] != 0.0)


def test_montecarlo_json_has_every_configuration_and_plot_writes_the_histograms(tmp_path, capsys):
    import json

    from analysis.cli import main

    args = [str(EXAMPLES / "chapter6_campaign.toml"), "--configs", "12", "--seed", "2",
            "--laws", "basic,hybrid", "--chunk", "12", "--quiet"]  # fmt: skip
    assert main(["montecarlo", *args, "--json", "--plot", str(tmp_path / "fig")]) == 0
    out = json.loads(capsys.readouterr().out)
    configs = out["configurations"]
    assert [c["index"] for c in configs] == list(range(12))
    hybrid = out["table"]["hybrid"]
    assert {"location", "scale", "shape", "mean", "variance", "ci95", "thesis"} <= hybrid.keys()
    x = [c["normalized"]["hybrid"] for c in configs if c["normalized"]["hybrid"] is not None]
    assert hybrid["normalized_mean"] == pytest.approx(np.mean(x))
    for c in configs:
        t = c["times_s"]
        if c["normalized"]["hybrid"] is not None:
            assert c["normalized"]["hybrid"] == pytest.approx(t["hybrid"] / t["basic"])
    png = tmp_path / "fig" / "normalized_times_hybrid.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["montecarlo", *args]) == 0
    text = capsys.readouterr().out
    assert "Table 6.1" in text and "thesis" in text and "0.3925" in text


@pytest.mark.parametrize("part", [(0, 12), (3, 8), (11, 12)])
def test_a_drawn_part_is_that_part_of_the_whole_draw(mission, part):
    """draw(..., part=(a, b)) builds only the chunk's switching schedules, and is the chunk
    of the whole draw: the same initial conditions and the same Laplacian at every tick."""
    fleet = fleet_from_mission(load_mission(mission), law="hybrid")
    a, b = part
    whole, got = draw(fleet, 12, 5).subset(a, b), draw(fleet, 12, 5, part=part)
    assert got.count == b - a
    for name in ("position", "heading", "flight_path_angle", "speed"):
        np.testing.assert_array_equal(getattr(got, name), getattr(whole, name))
    np.testing.assert_array_equal(got.laplacians[got.graph_index],
                                  whole.laplacians[whole.graph_index])  # fmt: skip
    with pytest.raises(ValueError, match="part"):
        draw(fleet, 12, 5, part=(4, 13))

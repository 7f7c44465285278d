"""A campaign store under faults: chunks swapped, truncated, damaged, foreign, extra, missing,
unrecorded or holding NaN are named and computed again (the table stays the campaign's); a
manifest that is not a campaign's, a store that is a file, a read-only or full file system are
clear errors; Ctrl-C during `fleetcert montecarlo` exits 130 and leaves a resumable store."""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import hashlib
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
import warnings
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from analysis.campaigns import CampaignStore, StoreError, StoreWarning, run_campaign
from analysis.cli import main
from analysis.errors import FleetcertError

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
LAWS = ("basic", "hybrid")


def _inline() -> cf.Executor:
    return cf.ThreadPoolExecutor(max_workers=1)


@pytest.fixture(scope="module")
def mission(tmp_path_factory) -> Path:
    """The Chapter 6 campaign mission, cut to 40 s of flight (its chunks differ, in seconds)."""
    text = (EXAMPLES / "chapter6_campaign.toml").read_text()
    path = tmp_path_factory.mktemp("store") / "ch6.toml"
    path.write_text(text.replace("t_final = 175.0", "t_final = 40.0"))
    return path


def _campaign(mission: Path, store: Path | None = None, seed: int = 5, progress=None):
    return run_campaign(mission, 4, seed, LAWS, chunk=2, store=store, executor=_inline(),
                        progress=progress, flights=False)  # fmt: skip


@pytest.fixture(scope="module")
def reference(mission):
    return _campaign(mission)


@pytest.fixture
def store(mission, tmp_path) -> Path:
    """A finished store of the reference campaign: two chunks of two configurations."""
    path = tmp_path / "store"
    _campaign(mission, path)
    return path


def _resume(mission: Path, store: Path, reference, recomputed: int, *patterns: str) -> None:
    """Resume ``store``: StoreWarnings matching each of ``patterns``, ``recomputed`` chunks
    run again, the reference arrays; then the store verifies without a word."""
    done: list[int] = []
    with pytest.warns(StoreWarning) as caught:
        got = _campaign(mission, store, progress=done.append)
    said = [str(w.message) for w in caught]
    for pattern in patterns:
        assert any(re.search(pattern, m) for m in said), (pattern, said)
    assert done[0] == 2 * (2 - recomputed)
    for k in reference.arrays:
        np.testing.assert_array_equal(got.arrays[k], reference.arrays[k])
    assert got.table == reference.table
    for extra in store.glob("chunk-*"):
        if extra.name not in ("chunk-00000.npz", "chunk-00001.npz"):
            extra.unlink()
    with warnings.catch_warnings():
        warnings.simplefilter("error", StoreWarning)
        done.clear()
        _campaign(mission, store, progress=done.append)
    assert done[0] == 4


def test_the_manifest_records_each_chunk_sha256_and_shapes(store):
    chunks = json.loads((store / "manifest.json").read_text())["chunks"]
    assert sorted(chunks) == ["00000", "00001"]
    for key, record in chunks.items():
        data = (store / f"chunk-{key}.npz").read_bytes()
        assert record["sha256"] == hashlib.sha256(data).hexdigest()
        assert record["bytes"] == len(data)
        assert record["shapes"] == {f"{law}/{q}": [2] for law in LAWS
                                    for q in ("convergence", "entered")}  # fmt: skip
    assert not list(store.glob(".*"))  # no temporary file left


def test_swapped_chunks_are_named_and_computed_again(mission, store, reference):
    a, b = store / "chunk-00000.npz", store / "chunk-00001.npz"
    a.rename(store / "tmp")
    b.rename(a)
    (store / "tmp").rename(b)
    _resume(mission, store, reference, 2, r"chunk-0000[01]\.npz: its size or sha256 is not")


@pytest.mark.parametrize("damage", ["truncated", "garbage", "empty"])
def test_a_damaged_chunk_is_named_and_computed_again(mission, store, reference, damage):
    path = store / "chunk-00001.npz"
    data = path.read_bytes()
    path.write_bytes({"truncated": data[: len(data) // 2], "garbage": b"\x00garbage" * 50,
                      "empty": b""}[damage])  # fmt: skip
    _resume(mission, store, reference, 1, r"chunk-00001\.npz: its size or sha256 .* again")


def test_a_chunk_of_another_store_is_named_and_computed_again(mission, store, reference, tmp_path):
    other = tmp_path / "other"
    _campaign(mission, other, seed=6)
    shutil.copy(other / "chunk-00000.npz", store / "chunk-00000.npz")
    _resume(mission, store, reference, 1, r"chunk-00000\.npz: its size .*another store's")


def test_a_chunk_holding_nan_is_named_and_computed_again(mission, store, reference):
    """Even with a manifest that records it: the campaign's times are finite."""
    path = store / "chunk-00000.npz"
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["hybrid/convergence"][1] = np.nan
    CampaignStore(store, json.loads((store / "manifest.json").read_text())).save(0, arrays)
    _resume(
        mission, store, reference, 1, r"chunk-00000\.npz: hybrid/convergence holds 1 non-finite"
    )


def test_extra_files_are_named_and_ignored(mission, store, reference):
    shutil.copy(store / "chunk-00000.npz", store / "chunk-00002.npz")
    (store / "chunk-x.npz").write_bytes(b"not a chunk")
    _resume(mission, store, reference, 0, r"chunk-00002\.npz: not a chunk of this campaign",
            r"chunk-x\.npz: not a chunk of this campaign \(2 chunks\): ignored")  # fmt: skip


def test_missing_and_unrecorded_chunks_are_named_and_computed_again(mission, store, reference):
    (store / "chunk-00001.npz").unlink()
    manifest = json.loads((store / "manifest.json").read_text())
    del manifest["chunks"]["00000"]
    (store / "manifest.json").write_text(json.dumps(manifest))
    _resume(mission, store, reference, 2, r"chunk-00001\.npz: recorded in the manifest but missing",
            r"chunk-00000\.npz: not recorded in the manifest")  # fmt: skip


def test_fifos_in_a_store_are_refused_without_blocking(mission, store, reference):
    """A FIFO would block the reader forever: a chunk FIFO is computed again, a manifest FIFO
    is an error."""
    (store / "chunk-00001.npz").unlink()
    os.mkfifo(store / "chunk-00001.npz")
    _resume(mission, store, reference, 1, r"chunk-00001\.npz: not a regular file: computed again")
    (store / "manifest.json").unlink()
    os.mkfifo(store / "manifest.json")
    with pytest.raises(StoreError, match=r"manifest\.json: not a regular file \(a folder, FIFO"):
        _campaign(mission, store)


@pytest.mark.parametrize(
    ("text", "match"),
    [("[1, 2]", "not a campaign manifest \\(a JSON list"), ("{garbage", "unreadable manifest"),
     ('{"chunks": [1]}', "chunks: expected an object of chunk records")],
)  # fmt: skip
def test_a_manifest_that_is_not_a_campaigns_is_an_error(mission, store, text, match):
    manifest = json.loads((store / "manifest.json").read_text())
    if text.startswith('{"chunks"'):
        text = json.dumps(manifest | json.loads(text))
    (store / "manifest.json").write_text(text)
    with pytest.raises(StoreError, match=match):
        _campaign(mission, store)


def test_nothing_is_loaded_with_pickle(mission, store):
    """A chunk holding an object array (pickled data) is refused, never unpickled."""
    path = store / "chunk-00000.npz"
    np.savez(path, **{"basic/convergence": np.array([{"a": 1}, None], dtype=object)})
    manifest = json.loads((store / "manifest.json").read_text())
    data = path.read_bytes()
    manifest["chunks"]["00000"] |= {"sha256": hashlib.sha256(data).hexdigest(), "bytes": len(data)}
    (store / "manifest.json").write_text(json.dumps(manifest))
    with pytest.warns(StoreWarning, match=r"chunk-00000\.npz: unreadable \(.*allow_pickle"):
        _campaign(mission, store)


def _cli(capsys, *args: str) -> tuple[int, str]:
    code = main(["montecarlo", *args])
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return code, err


def test_the_cli_names_a_recomputed_chunk_and_prints_the_same_table(mission, tmp_path, capsys):
    args = ["montecarlo", str(mission), "--configs", "4", "--chunk", "2", "--seed", "5",
            "--laws", "basic,hybrid", "--store", str(tmp_path / "store"), "--quiet"]  # fmt: skip
    assert main(args) == 0
    first = capsys.readouterr()
    assert first.err == ""
    chunk = tmp_path / "store" / "chunk-00001.npz"
    chunk.write_bytes(chunk.read_bytes()[:100])
    assert main(args) == 0
    again = capsys.readouterr()
    assert again.err == (f"fleetcert: warning: {chunk}: its size or sha256 is not the one "
                         "recorded (truncated, damaged, another chunk's or another store's): "
                         "computed again\n")  # fmt: skip
    assert again.out == first.out


def test_a_store_or_plot_folder_that_is_a_file_is_an_error_before_any_work(
    mission, tmp_path, capsys
):
    afile = tmp_path / "afile"
    afile.write_text("mine")
    for flag in ("--store", "--plot"):
        code, err = _cli(capsys, str(mission), "--configs", "2", flag, str(afile), "--quiet")
        assert code == 2
        assert f"fleetcert: error: {flag} {afile}: {afile} is not a folder" in err
    assert afile.read_text() == "mine"


@contextlib.contextmanager
def _tmpfs(path: Path, options: str) -> Iterator[Path]:
    """A tmpfs mounted on ``path`` (skip the test where it cannot be mounted)."""
    path.mkdir()
    if os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root")
    made = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(path)],
                          capture_output=True, text=True)  # fmt: skip
    if made.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs: {made.stderr.strip()}")
    try:
        yield path
    finally:
        subprocess.run(["umount", "-l", str(path)], check=False)


def test_a_read_only_store_folder_is_an_error_before_any_work(mission, tmp_path, capsys):
    with _tmpfs(tmp_path / "ro", "ro,size=1m") as ro:
        code, err = _cli(capsys, str(mission), "--configs", "2", "--store", str(ro), "--quiet")
        assert code == 2
        said = f"--store {ro}: the folder {ro} is not writable (Read-only file system)"
        assert f"fleetcert: error: {said}" in err
        with pytest.raises(FleetcertError, match=f"{ro}/sub: the folder {ro} is not writable"):
            _campaign(mission, ro / "sub")


def test_a_full_disk_keeps_the_stored_chunks_and_says_how_to_resume(mission, store, tmp_path):
    with np.load(store / "chunk-00000.npz", allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    manifest = json.loads((store / "manifest.json").read_text())
    with _tmpfs(tmp_path / "full", "size=64k") as full:
        st = CampaignStore(full, manifest)
        st.save(0, arrays)
        before = (full / "manifest.json").read_bytes()
        with contextlib.suppress(OSError), open(full / "filler", "wb") as fh:
            while True:
                fh.write(b"\0" * 4096)
                fh.flush()
        with pytest.raises(StoreError, match=r"cannot write chunk-00001\.npz \(No space left"):
            st.save(1, arrays)
        assert (full / "manifest.json").read_bytes() == before
        assert sorted(p.name for p in full.iterdir()) == ["chunk-00000.npz", "filler",
                                                          "manifest.json"]  # fmt: skip


def _montecarlo(mission: Path, *extra: str) -> subprocess.Popen:
    args = [sys.executable, "-m", "analysis", "montecarlo", str(mission), "--configs", "12",
            "--chunk", "1", "--seed", "4", "--laws", "basic,hybrid", "--json", *extra]  # fmt: skip
    return subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_ctrl_c_exits_130_and_the_campaign_resumes_to_the_same_table(tmp_path):
    text = (EXAMPLES / "chapter6_campaign.toml").read_text()
    mission = tmp_path / "ch6.toml"
    mission.write_text(text.replace("t_final = 175.0", "t_final = 40.0"))
    store = tmp_path / "store"
    run = _montecarlo(mission, "--store", str(store))
    try:
        deadline = time.monotonic() + 240
        while not list(store.glob("chunk-*.npz")) and run.poll() is None:
            assert time.monotonic() < deadline, "no chunk stored in 240 s"
            time.sleep(0.05)
        assert run.poll() is None, "the campaign ended before it could be interrupted"
        run.send_signal(signal.SIGINT)
        _, err = run.communicate(timeout=60)
    finally:
        run.kill()
    assert run.returncode == 130
    assert "Traceback" not in err
    assert err.strip().splitlines()[-1].startswith("fleetcert: interrupted (Ctrl-C); ")
    assert f"configurations are kept in {store}: run the same command to resume" in err
    kept = sorted(p.name for p in store.iterdir())
    assert "manifest.json" in kept and 1 <= len(kept) - 1 < 12
    assert all(name.startswith("chunk-") for name in kept if name != "manifest.json")
    resumed = _montecarlo(mission, "--store", str(store))
    out, err = resumed.communicate(timeout=600)
    assert resumed.returncode == 0, err
    assert "warning" not in err  # every kept chunk verified
    whole = _montecarlo(mission)
    ref, err = whole.communicate(timeout=600)
    assert whole.returncode == 0, err
    assert json.loads(out)["table"] == json.loads(ref)["table"]
    assert json.loads(out)["configurations"] == json.loads(ref)["configurations"]

"""Fuzzing results files as evidence: every tampered, damaged or foreign file given to
``certify --measured`` is refused with an error naming it; none is accepted, none ends in a
traceback.

Real flights of a short three-vehicle mission (HDF5, CSV, npz, and a dispersed npz) are
mutated 1,000 times: edited header attributes and summary values, removed signals, NaN and
infinite values, perturbed samples, shuffled, reversed, duplicated and dropped rows, swapped
vehicles, truncated and garbled bytes, and another flight relabelled with this mission's
sha256. Only mutations that change what the file holds count (a garbled byte in unused
space of an HDF5 file changes nothing, and is drawn again); provenance that is no evidence of
the flight (the platform, the version, the mission's path at the time of the run) is not
mutated.
"""

from __future__ import annotations

import json
import shutil
from collections import Counter
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pytest

from analysis.certify.measured import read_measured
from analysis.cli import main
from analysis.engines.results import read_results
from analysis.engines.simulate import simulate
from analysis.errors import FleetcertError
from analysis.missions import load_mission

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
MUTATIONS = 1000
# Attributes whose edit forges or damages the evidence (the others are provenance only).
EVIDENCE_ATTRS = ("mission", "mission_sha256", "engine", "dt", "t_final", "transient", "rate_limit",
                  "system", "completed", "configs", "format", "format_version")  # fmt: skip


@pytest.fixture(scope="module")
def flights(tmp_path_factory) -> dict[str, Any]:
    tmp = tmp_path_factory.mktemp("fuzz")
    text = (EXAMPLES / "simultaneous_arrival.toml").read_text()
    short = text.replace("t_final = 95.0", "t_final = 3.0")
    (tmp / "sa.toml").write_text(short)
    (tmp / "other.toml").write_text(short.replace('heading = "20 deg"', 'heading = "23 deg"', 1))
    mission, other = load_mission(tmp / "sa.toml"), load_mission(tmp / "other.toml")
    files = {}
    for suffix in ("h5", "csv", "npz"):
        simulate(mission, output=tmp / f"sa.{suffix}")
        files[suffix] = tmp / f"sa.{suffix}"
    simulate(mission, output=tmp / "sa_configs.npz", configs=3, seed=5)
    files["configs.npz"] = tmp / "sa_configs.npz"
    simulate(other, output=tmp / "other.npz")
    for path in files.values():  # every original is evidence (and warms the replays)
        read_measured(path, mission)
    originals = {name: read_results(path) for name, path in files.items()}
    return {"tmp": tmp, "mission": mission, "files": files, "other": _raw(tmp / "other.npz"),
            "originals": originals}  # fmt: skip


def _raw(path: Path) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Header and arrays of an npz file exactly as stored."""
    with np.load(path, allow_pickle=False) as z:
        return json.loads(str(z["meta"])), {k: z[k] for k in z.files if k != "meta"}


def _save_npz(path: Path, header: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
    with open(path, "wb") as f:
        np.savez(f, allow_pickle=False, meta=np.array(json.dumps(header)), **arrays)


def _changed(rng: np.random.Generator, x: Any) -> Any:
    """A value different from ``x`` (of its type, or another)."""
    if isinstance(x, bool):
        return not x
    if isinstance(x, int | float) and rng.random() < 0.8:
        new = type(x)(x * (1 + float(rng.choice([1e-3, 0.5, -2.0]))) + int(rng.integers(2)))
        return new if new != x else x + 1
    others: list[Any] = ["", "x", None, [], -1, 1e300, "edited"]
    return next(o for o in others[int(rng.integers(len(others))) :] + others if o != x)


def _unchanged(path: Path, original: Any) -> bool:
    """True when ``path`` reads back exactly as the flight it was made from."""
    try:
        r = read_results(path)
    except FleetcertError:
        return False
    same = r.attrs == original.attrs and r.summary == original.summary
    same = same and r.vehicles == original.vehicles and np.array_equal(r.time, original.time)
    for v in original.vehicles:
        for k, a in original.vehicle[v].items():
            same = same and np.array_equal(r.vehicle[v].get(k), a, equal_nan=a.dtype.kind == "f")
    for k, a in original.fleet.items():
        same = same and np.array_equal(r.fleet.get(k), a, equal_nan=True)
    return bool(same)


def _leaves(node: Any, prefix: tuple = ()) -> list[tuple]:
    if isinstance(node, dict):
        return [p for k, v in node.items() if k not in ("timing", "tool")
                for p in _leaves(v, (*prefix, k))]  # fmt: skip
    if isinstance(node, list):
        return [p for i, v in enumerate(node) for p in _leaves(v, (*prefix, i))]
    return [prefix]


def _mutate_arrays(
    rng: np.random.Generator, header: dict[str, Any], arrays: dict[str, np.ndarray], other: Any
) -> str:
    """Change ``header``/``arrays`` of one flight in place; the name of the mutation."""
    keys = sorted(k for k in arrays if k != "time")
    batch = 1 if header["configs"] else 0
    kind = rng.choice(["attr", "summary", "remove", "nan", "perturb", "rows", "vehicles",
                       "relabel"])  # fmt: skip
    if kind == "attr":
        key = str(rng.choice(EVIDENCE_ATTRS))
        header[key] = _changed(rng, header.get(key))
    elif kind == "summary":
        path = _leaves(header["summary"])[rng.integers(len(_leaves(header["summary"])))]
        node = header["summary"]
        for k in path[:-1]:
            node = node[k]
        node[path[-1]] = _changed(rng, node[path[-1]])
    elif kind == "remove":
        del arrays[str(rng.choice(keys + ["time"]))]
    elif kind in ("nan", "perturb"):
        key = str(rng.choice([k for k in keys if arrays[k].dtype.kind == "f"] + ["time"]))
        a = arrays[key].astype(float)
        live = np.flatnonzero(np.isfinite(a.reshape(-1)))
        if not live.size:  # a NaN-only signal (a virtual vehicle's rates): make one finite
            a.reshape(-1)[rng.integers(a.size)] = 1.0
        else:
            j = live[rng.integers(live.size)]
            step = rng.choice([-1, 1]) * 1e-4 * (1 + np.nanmax(np.abs(a)))
            bad = rng.choice([np.nan, np.inf, -np.inf])
            a.reshape(-1)[j] = bad if kind == "nan" else a.reshape(-1)[j] + step
        arrays[key] = a.astype(arrays[key].dtype)
    elif kind == "rows":
        n = len(arrays["time"])
        how = rng.choice(["shuffle", "reverse", "drop_last", "drop_first", "duplicate", "swap"])
        order = {
            "shuffle": rng.permutation(n),
            "reverse": np.arange(n)[::-1],
            "drop_last": np.arange(n - rng.integers(1, 50)),
            "drop_first": np.arange(rng.integers(1, 50), n),
            "duplicate": np.sort(np.append(np.arange(n), rng.integers(n))),
            "swap": np.array([*range(n)]),
        }[str(how)]
        if how == "swap":
            i, j = rng.choice(n, 2, replace=False)
            order[[i, j]] = order[[j, i]]
        only_time = rng.random() < 0.3
        for k in ["time"] + ([] if only_time else keys):
            arrays[k] = np.take(arrays[k], order, axis=0 if k == "time" else batch)
        kind = f"rows:{how}" + (" (time only)" if only_time else "")
    elif kind == "vehicles":
        a, b = rng.choice(header["vehicles"], 2, replace=False)
        for k in [k for k in keys if k.startswith(f"vehicles/{a}/")]:
            k2 = k.replace(f"vehicles/{a}/", f"vehicles/{b}/")
            arrays[k], arrays[k2] = arrays[k2], arrays[k]
    else:  # another flight relabelled as this one: its histories with this header
        o_header, o_arrays = other
        arrays.clear()
        arrays.update(o_arrays)
        if rng.random() < 0.5:
            header["summary"] = o_header["summary"]
    return str(kind)


def _mutated(rng: np.random.Generator, flights: dict[str, Any], i: int) -> tuple[Path, str, str]:
    """Write the i-th mutated file; its path, the name of the mutation and of its source."""
    name = str(rng.choice(sorted(flights["files"])))
    source: Path = flights["files"][name]
    out = flights["tmp"] / f"m{i}{''.join(source.suffixes)}"
    if rng.random() < 0.15:  # bytes: truncated or garbled
        data = bytearray(source.read_bytes())
        if rng.random() < 0.5:
            cut = int(rng.integers(1, len(data)))
            out.write_bytes(bytes(data[:cut]))
            return out, f"{name} bytes:truncate", name
        at = int(rng.integers(len(data)))
        data[at : at + 64] = rng.bytes(len(data[at : at + 64]))
        out.write_bytes(bytes(data))
        return out, f"{name} bytes:garble", name
    other = flights["other"]
    if source.suffix == ".npz":
        header, arrays = _raw(source)
        kind = _mutate_arrays(rng, header, arrays, other)
        _save_npz(out, header, arrays)
    elif source.suffix == ".csv":
        kind = _mutate_csv(rng, source, out)
    else:
        kind = _mutate_h5(rng, source, out, other)
    return out, f"{name} {kind}", name


def _mutate_csv(rng: np.random.Generator, source: Path, out: Path) -> str:
    """Edit the text of a CSV results file: a header line, a value, rows or a column."""
    lines = source.read_text().splitlines()
    heads = [i for i, line in enumerate(lines) if line.startswith("# ")]
    body = heads[-1] + 2
    kind = rng.choice(["header", "value", "rows", "column"])
    if kind == "header":
        i = heads[rng.integers(len(heads))]
        key, _, value = lines[i][2:].partition(": ")
        if key in ("platform", "fleetcert_version", "fleetcert_commit", "mission_file", "reason"):
            key, value = "mission_sha256", json.dumps("0" * 64)
            i = next(j for j in heads if lines[j].startswith("# mission_sha256"))
        old = json.loads(value)
        if key == "summary":
            path = _leaves(old)[rng.integers(len(_leaves(old)))]
            node = old
            for k in path[:-1]:
                node = node[k]
            node[path[-1]] = _changed(rng, node[path[-1]])
            new = old
        else:
            new = _changed(rng, old)
        lines[i] = f"# {key}: {json.dumps(new)}"
        kind = f"header {key}"
    elif kind == "value":
        r = int(rng.integers(body, len(lines)))
        cells = lines[r].split(",")
        c = int(rng.integers(len(cells)))
        cells[c] = str(rng.choice(["nan", "inf", "x", "", f"{float(cells[c]) + 0.5!r}"]))
        lines[r] = ",".join(cells)
    elif kind == "rows":
        rows = lines[body:]
        how = rng.choice(["reverse", "shuffle", "drop", "duplicate"])
        if how == "reverse":
            rows = rows[::-1]
        elif how == "shuffle":
            rows = [rows[j] for j in rng.permutation(len(rows))]
        elif how == "drop":
            rows = rows[: -int(rng.integers(1, 100))]
        else:
            j = int(rng.integers(len(rows)))
            rows.insert(j, rows[j])
        lines[body:] = rows
        kind = f"rows:{how}"
    else:
        c = int(rng.integers(1, len(lines[body - 1].split(","))))
        lines[body - 1 :] = [",".join(x for k, x in enumerate(line.split(",")) if k != c)
                             for line in lines[body - 1 :]]  # fmt: skip
    out.write_text("\n".join(lines) + "\n")
    return f"csv:{kind}"


def _mutate_h5(rng: np.random.Generator, source: Path, out: Path, other: Any) -> str:
    """Edit an HDF5 results file in place with h5py: an attribute, a dataset or the rows."""
    shutil.copy(source, out)
    kind = rng.choice(["attr", "summary", "remove", "value", "shrink", "relabel"])
    with h5py.File(out, "r+") as f:
        datasets: list[str] = []
        f.visititems(lambda k, d: datasets.append(k) if isinstance(d, h5py.Dataset) else None)
        if kind == "attr":
            key = str(rng.choice(EVIDENCE_ATTRS))
            old = f.attrs.get(key)
            new = _changed(rng, old.item() if isinstance(old, np.generic) else old)
            if new is None or isinstance(new, list):
                del f.attrs[key]
            else:
                f.attrs[key] = new
        elif kind == "summary":
            s = json.loads(f.attrs["summary"])
            path = _leaves(s)[rng.integers(len(_leaves(s)))]
            node = s
            for k in path[:-1]:
                node = node[k]
            node[path[-1]] = _changed(rng, node[path[-1]])
            f.attrs["summary"] = json.dumps(s)
        elif kind == "remove":
            del f[str(rng.choice(datasets))]
        elif kind == "value":
            d = f[str(rng.choice([k for k in datasets if f[k].dtype.kind == "f"]))]
            a = d[...]
            flat = a.reshape(-1)
            live = np.flatnonzero(np.isfinite(flat))
            j = live[rng.integers(live.size)] if live.size else 0
            flat[j] = rng.choice([np.nan, np.inf, flat[j] + 1e-4 * (1 + np.nanmax(np.abs(a)))
                                  if live.size else 1.0])  # fmt: skip
            d[...] = a
        elif kind == "shrink":
            cut = int(rng.integers(1, 50))
            for k in datasets:
                axis = 0 if k == "time" or not f.attrs["configs"] else 1
                f[k].resize(f[k].shape[axis] - cut, axis=axis)
        else:
            _, o_arrays = other
            for k, a in o_arrays.items():
                if k in f and f[k].shape == a.shape:
                    f[k][...] = a
    return f"h5:{kind}"


def test_no_tampered_or_damaged_results_file_is_accepted_as_evidence(flights):
    rng = np.random.default_rng(2026)
    mission = flights["mission"]
    outcomes: Counter[str] = Counter()
    wrong, tracebacks = [], []
    i = 0
    while sum(outcomes.values()) + len(wrong) + len(tracebacks) - outcomes["no-op"] < MUTATIONS:
        i += 1
        path, kind, name = _mutated(rng, flights, i)
        if _unchanged(path, flights["originals"][name]):
            outcomes["no-op"] += 1
            path.unlink()
            continue
        try:
            read_measured(path, mission)
        except FleetcertError as exc:
            assert str(path) in str(exc), (kind, str(exc))
            outcomes["refused"] += 1
        except Exception as exc:  # noqa: BLE001 - counted and reported below
            tracebacks.append(f"{kind}: {type(exc).__name__}: {exc}")
        else:
            wrong.append(kind)
        path.unlink()
    print(f"\nresults fuzzer: {MUTATIONS} tried, {outcomes['refused']} refused with a clear "
          f"error, {len(tracebacks)} tracebacks, {len(wrong)} wrongly accepted "
          f"({outcomes['no-op']} drawn again: they changed nothing)")  # fmt: skip
    assert not tracebacks, tracebacks[:5]
    assert not wrong, wrong[:10]


def test_the_command_refuses_a_forged_summary_in_every_format(flights, capsys):
    """The forged PASS: the summary's tracking bounds set to 0, in each format."""
    tmp, mission_file = flights["tmp"], flights["mission"].file
    for suffix, source in flights["files"].items():
        if suffix == "configs.npz":
            continue
        r = read_results(source)
        forged = tmp / f"forged.{suffix}"
        shutil.copy(source, forged)
        zero = {"all_t": 0.0, "after_transient": 0.0}
        s = dict(r.summary, gamma_q=zero, gamma_r=zero, gamma_v=zero)
        if suffix == "h5":
            with h5py.File(forged, "r+") as f:
                f.attrs["summary"] = json.dumps(s)
        elif suffix == "npz":
            header, arrays = _raw(source)
            _save_npz(forged, header | {"summary": s}, arrays)
        else:
            text = forged.read_text().splitlines()
            text = [f"# summary: {json.dumps(s)}" if t.startswith("# summary:") else t
                    for t in text]  # fmt: skip
            forged.write_text("\n".join(text) + "\n")
        for extra in ([], ["--no-replay"]):
            assert main(["certify", str(mission_file), "--measured", str(forged), *extra]) == 2
            err = capsys.readouterr().err
            assert "summary says gamma_q" in err and str(forged) in err, err

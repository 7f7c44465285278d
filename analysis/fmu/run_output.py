"""The outputs of a standalone FMU run (``fleetcert fmus check FILE.fmu --run S -o FILE``): the
time and every output the run reads (the convention's, in SI, or with ``--no-convention`` every
real output of the FMU as it declares it) at each communication point, as CSV or HDF5.

Values are written exactly: floats with 17 significant digits (repr), 64-bit integers as
integers (``RunResult.exact``). Outputs the run does not read (String, Binary) are listed
(CSV: a ``# not read:`` header line; HDF5: the attribute ``not_read``).

The file is written beside its target and moved onto it when complete, so an old file is
replaced only by a whole new one; a run that failed at t keeps its samples up to t and says so
(CSV: a ``# completed: false`` header line with the reason; HDF5: the attributes
``completed`` and ``reason``).
"""

from __future__ import annotations

import csv
import json
import os
import tempfile
from pathlib import Path

from analysis.errors import FleetcertError
from analysis.fmu.runner import RunResult

SUFFIXES = (".csv", ".h5", ".hdf5")


def check_run_output(path: Path) -> None:
    """A FleetcertError unless ``path`` names a file of one of ``SUFFIXES``."""
    if path.suffix.lower() not in SUFFIXES:
        raise FleetcertError(f"-o {path}: expected a {', '.join(SUFFIXES)} file")


def write_run_outputs(path: Path, run: RunResult) -> None:
    """Write ``run`` to ``path`` (CSV or HDF5 by its suffix) through a file beside it."""
    check_run_output(path)
    fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=path.suffix)
    os.close(fd)
    tmp = Path(name)
    try:
        if path.suffix.lower() == ".csv":
            _write_csv(tmp, run)
        else:
            _write_hdf5(tmp, run)
        os.replace(tmp, path)
    except OSError as exc:
        raise FleetcertError(f"-o {path}: cannot write ({exc.strerror or exc})") from None
    finally:
        tmp.unlink(missing_ok=True)


def _write_csv(path: Path, run: RunResult) -> None:
    with open(path, "w", newline="") as f:
        f.write(f"# fmu: {json.dumps(run.fmu)}\n# completed: {json.dumps(run.completed)}\n")
        if not run.completed:
            f.write(f"# reason: {json.dumps(run.failure)}\n")
        if run.skipped:
            f.write(f"# not read: {json.dumps(list(run.skipped))}\n")
        csv.writer(f, lineterminator="\n").writerow(["time", *run.names])  # M[1,2] is quoted
        columns = [[repr(float(t)) for t in run.times]]
        for i, name in enumerate(run.names):
            exact = run.exact.get(name)
            column = run.values[:, i] if exact is None else exact
            columns.append([repr(float(x)) if exact is None else str(int(x)) for x in column])
        f.writelines(",".join(row) + "\n" for row in zip(*columns, strict=True))


def _write_hdf5(path: Path, run: RunResult) -> None:
    import h5py

    with h5py.File(path, "w", track_order=True) as f:
        f.attrs.update(fmu=run.fmu, completed=run.completed, reason=run.failure or "")
        if run.skipped:
            f.attrs["not_read"] = list(run.skipped)
        f.create_dataset("time", data=run.times)
        for i, name in enumerate(run.names):
            data = run.exact.get(name, run.values[:, i])
            f.create_dataset(name.replace("/", "_"), data=data)

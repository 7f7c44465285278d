"""`fleetcert plan GOAL.toml -o planned.toml [--plot DIR]`: cooperative trajectory generation
(Sec. 2.2.1) from boundary conditions to a complete mission file."""

from __future__ import annotations

import argparse
import math
import os
import tempfile
from pathlib import Path as FilePath

from analysis.errors import FleetcertError
from analysis.outputs import check_output_file, check_output_folder, input_files


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "plan",
        help="generate feasible, deconflicted paths and speed profiles (Sec. 2.2.1)",
        description=(
            "Solve the trajectory-generation problem (2.4) (deconfliction in space) or (2.5) "
            "(in time) for a goal file and write a complete mission file."
        ),
    )
    p.add_argument("goal", help="goal file: a mission file with [planning] and boundary tables")
    p.add_argument("-o", "--output", required=True, help="planned mission file to write")
    p.add_argument(
        "--plot", metavar="DIR", help="write the figures of the planned mission into DIR"
    )
    p.set_defaults(run=run)


def check_output_targets(out: FilePath, plot: FilePath | None) -> None:
    """Reject an unwritable ``-o`` file or ``--plot`` directory before any planning is done."""
    if out.is_dir():
        raise FleetcertError(f"-o {out}: is a directory, expected the mission file to write")
    check_output_folder("-o", out, out.parent)
    if plot is not None:
        if plot.exists() and not plot.is_dir():
            raise FleetcertError(f"--plot {plot}: is an existing file, expected a directory")
        check_output_folder("--plot", plot)


def _failed_paths_checks(report) -> list[str]:
    """Names of the checks of `fleetcert paths` (analysis.mission_feasibility) that failed."""
    failed = [f"{v.name}: {c.name} {c.equation}" for v in report.vehicles for c in v.checks
              if not c.ok]  # fmt: skip
    failed += [f"approach: {c.name} {c.equation}" for c in report.approach if not c.ok]
    cc = report.clearance_check
    if cc is not None and not cc.ok:
        failed.append(f"{cc.name} {cc.equation}")
    return failed


def write_checked_mission(out: FilePath, data: bytes):
    """Write ``data`` to a temporary file next to ``out``, load it with ``load_mission``, run the
    checks of `fleetcert paths` on it, and only then move it onto ``out``; return the mission.
    On any failure the temporary file is removed, ``out`` is left as it was, and a
    FleetcertError says which step failed."""
    from analysis.mission_feasibility import mission_feasibility
    from analysis.missions import load_mission

    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(dir=out.parent, prefix=f".{out.name}.", suffix=".tmp")
        with os.fdopen(fd, "wb") as f:
            f.write(data)
    except OSError as e:
        raise FleetcertError(f"-o {out}: cannot write ({e.strerror or e})") from None
    tmp = FilePath(name)
    try:
        try:
            mission = load_mission(tmp)
        except FleetcertError as e:
            raise FleetcertError(
                f"-o {out}: the planned mission does not load ({e}); nothing was written"
            ) from None
        failed = _failed_paths_checks(mission_feasibility(mission))
        if failed:
            raise FleetcertError(
                f"-o {out}: the planned mission fails the checks of `fleetcert paths`: "
                f"{'; '.join(failed)}; nothing was written"
            )
        umask = os.umask(0)
        os.umask(umask)
        try:
            os.chmod(tmp, 0o666 & ~umask)  # mkstemp creates 0600; give the usual file mode
            os.replace(tmp, out)
        except OSError as e:
            raise FleetcertError(f"-o {out}: cannot write ({e.strerror or e})") from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return mission


def run(args: argparse.Namespace) -> int:
    from analysis.feasibility import check_unit
    from analysis.planning import load_goal, plan, planned_mission
    from analysis.planning.goals import mission_toml

    out = FilePath(args.output)
    plot = FilePath(args.plot) if args.plot else None
    goal, raw = load_goal(args.goal)
    check_output_targets(out, plot)
    check_output_file("-o", out, [FilePath(args.goal), *input_files(goal)],
                      folder_must_exist=False)  # fmt: skip
    result = plan(goal)
    doc = planned_mission(raw, result.control_points, result.profiles, args.goal)
    mission = write_checked_mission(out, mission_toml(doc).encode())
    print(
        f"plan for {goal.name}: {goal.n} vehicles, {result.seconds:.1f} s, "
        f"{result.iterations} iterations, {result.family} family ({result.message})"
    )
    for name, path, prof in zip(result.names, result.paths, result.profiles, strict=True):
        (vlo, _), (vhi, _) = prof.speed_extremes()
        print(
            f"  {name}: ell_f = {path.length:.1f} m, v_d in [{vlo:.2f}, {vhi:.2f}] m/s, "
            f"t_d* = {prof.t_final:g} s"
        )
    who = result.check_vehicles or ((),) * len(result.checks)
    for c, names in zip(result.checks, who, strict=True):
        unit = check_unit(c)
        scale = 180.0 / math.pi if unit in ("deg", "deg/s") else 1.0
        print(
            f"  {'PASS' if c.ok else 'FAIL'} {', '.join(names) or 'fleet'}: {c.name} "
            f"{c.equation}: {c.worst * scale:.6g} {unit} "
            f"({'<=' if c.kind == 'upper' else '>='} {c.bound * scale:.6g} {unit})"
        )
    print(f"wrote {out} (loads and passes the checks of `fleetcert paths`)")
    if plot is not None:
        from analysis.report.mission_figures import write_mission_figures

        try:
            pngs = write_mission_figures(mission, plot)
        except OSError as e:
            raise FleetcertError(f"--plot {plot}: cannot write ({e.strerror or e})") from None
        for png in pngs:
            print(f"wrote {png}")
    return 0

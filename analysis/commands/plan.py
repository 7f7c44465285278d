"""`fleetcert plan GOAL.toml -o planned.toml [--plot DIR]`: cooperative trajectory generation
(Sec. 2.2.1) from boundary conditions to a complete mission file."""

from __future__ import annotations

import argparse
from pathlib import Path as FilePath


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


def run(args: argparse.Namespace) -> int:
    import tomli_w

    from analysis.missions import load_mission
    from analysis.planning import load_goal, plan, planned_mission

    goal, raw = load_goal(args.goal)
    result = plan(goal)
    doc = planned_mission(raw, list(result.control_points), list(result.profiles), args.goal)
    out = FilePath(args.output)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_bytes(tomli_w.dumps(doc).encode())
    mission = load_mission(out)  # the written file must load unchanged
    print(
        f"plan for {goal.name}: {goal.n} vehicles, {result.seconds:.1f} s, "
        f"{result.iterations} iterations ({result.message})"
    )
    for name, path, prof in zip(result.names, result.paths, result.profiles, strict=True):
        (vlo, _), (vhi, _) = prof.speed_extremes()
        print(
            f"  {name}: ell_f = {path.length:.1f} m, v_d in [{vlo:.2f}, {vhi:.2f}] m/s, "
            f"t_d* = {prof.t_final:g} s"
        )
    for c in result.checks:
        print(
            f"  {'PASS' if c.ok else 'FAIL'} {c.name} {c.equation}: {c.worst:.6g} "
            f"({'<=' if c.kind == 'upper' else '>='} {c.bound:.6g})"
        )
    print(f"wrote {out}")
    if args.plot:
        from analysis.figures import write_mission_figures

        for png in write_mission_figures(mission, args.plot):
            print(f"wrote {png}")
    return 0

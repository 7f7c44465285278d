"""`fleetcert plan GOAL.toml -o planned.toml [--plot DIR]`: cooperative trajectory generation
(Sec. 2.2.1) from boundary conditions to a complete mission file."""

from __future__ import annotations

import argparse
from itertools import combinations
from pathlib import Path as FilePath

import numpy as np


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
    p.add_argument("--plot", metavar="DIR", help="write a figure of the plan into DIR")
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
    load_mission(out)  # the written file must load unchanged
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
        png = plot_plan(result, FilePath(args.plot))
        print(f"wrote {png}")
    return 0


def plot_plan(result, directory: FilePath) -> FilePath:
    """Figure like Figs. 4.3/4.4 (4.9/4.10): 3D paths, v_d(t_d), coordination maps and the
    desired inter-vehicle separations against E."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from analysis import timing

    goal = result.goal
    directory.mkdir(parents=True, exist_ok=True)
    fig = plt.figure(figsize=(15, 9))
    ax3 = fig.add_subplot(2, 3, (1, 4), projection="3d")
    for name, path in zip(result.names, result.paths, strict=True):
        p = path.position(path.sample(400))
        (line,) = ax3.plot(p[:, 1], p[:, 0], -p[:, 2], label=name)
        ax3.scatter([p[0, 1]], [p[0, 0]], [-p[0, 2]], color=line.get_color(), marker="o")
    if goal.approach is not None:
        q = goal.approach.path.position(goal.approach.path.sample(100))
        ax3.plot(q[:, 1], q[:, 0], -q[:, 2], "k--", label="approach")
        ax3.scatter([q[0, 1]], [q[0, 0]], [-q[0, 2]], color="k", marker="^")
    ax3.set_xlabel("East (m)")
    ax3.set_ylabel("North (m)")
    ax3.set_zlabel("altitude (m)")
    ax3.set_title("paths")
    ax3.legend()
    ax_v = fig.add_subplot(2, 3, 2)
    ax_eta = fig.add_subplot(2, 3, 3)
    for name, path, prof in zip(result.names, result.paths, result.profiles, strict=True):
        t = np.linspace(0.0, prof.t_final, 400)
        ax_v.plot(t, prof.speed(t), label=name)
        ax_eta.plot(timing.normalized_abscissa(prof, path.length, t), t, label=name)
    ax_v.set_xlabel("t_d (s)")
    ax_v.set_ylabel("v_d (m/s)")
    ax_v.set_title("desired speed profiles")
    ax_eta.set_xlabel("normalized abscissa ell'_d")
    ax_eta.set_ylabel("eta (s)")
    ax_eta.set_title("coordination maps")
    ax_s = fig.add_subplot(2, 3, (5, 6))
    profiles = list(result.profiles)
    paths = list(result.paths)
    if goal.approach is not None:
        ap = goal.approach
        glide = timing.SpeedProfile.constant(ap.speed, ap.path.length / ap.speed)
        paths = [timing.ChainedPath((p, ap.path)) for p in paths]
        profiles = [pr.then(glide) for pr in profiles]
    t_end = min(pr.t_final for pr in profiles)
    t = np.linspace(0.0, t_end, 800)
    for j, k in combinations(range(goal.n), 2):
        d = np.linalg.norm(
            timing.desired_position(paths[j], profiles[j], t)
            - timing.desired_position(paths[k], profiles[k], t),
            axis=1,
        )
        ax_s.plot(t, d, label=f"{result.names[j]}-{result.names[k]}")
    ax_s.axhline(goal.clearance, color="r", ls="--", label=f"E = {goal.clearance:g} m")
    if result.separation is not None:
        kind = "path" if goal.deconfliction == "space" else "time"
        ax_s.set_title(
            f"desired inter-vehicle separation; min {kind} separation "
            f"{result.separation.distance:.1f} m"
        )
    ax_s.set_xlabel("t_d (s)")
    ax_s.set_ylabel("distance (m)")
    ax_s.legend()
    fig.tight_layout()
    out = directory / f"{goal.name}_plan.png"
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return out

"""`fleetcert simulate MISSION.toml`: fly the fleet (Chapters 3, 4, 7) with the batch engine or
the FMU co-simulation master, record the time histories, print the summary."""

from __future__ import annotations

import argparse
import json
import math
import sys
import warnings
from pathlib import Path
from typing import Any

from analysis.commands import add_max_memory, arguments, first_paragraph
from analysis.engines.simulate import ENGINES, SimulationRun, simulate
from analysis.errors import FleetcertError
from analysis.missions import load_mission
from analysis.outputs import (
    check_output_file,
    check_output_folder,
    input_files,
)

EPILOG = (
    "Exit status: 0 when the flight completed, 1 when it stopped early (an FMU failed; the "
    "results file keeps everything up to then and says why), 2 when the mission or the "
    "arguments are wrong or the results cannot be written (a full disk), 130 on Ctrl-C (the "
    "results file keeps everything up to then and says so). The results file is written beside "
    "its target and moved onto it at the end: an old file there is replaced only by a whole "
    "new one."
)


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "simulate",
        help="fly the fleet: compiled batch engine or FMU co-simulation; time histories to a file",
        description=first_paragraph(__doc__),
        epilog=EPILOG,
    )
    p.add_argument("mission", help="mission file (TOML)")
    p.add_argument("--engine", choices=ENGINES, help="default: [simulation].engine")
    p.add_argument("-o", "--output", metavar="FILE", help="results file (.h5, .csv or .npz)")
    p.add_argument(
        "--configs",
        type=arguments.count,
        metavar="N",
        help="fly N configurations drawn from [dispersions] (batch engine)",
    )
    p.add_argument("--seed", type=arguments.seed, default=0, help="seed of the draws (default 0)")
    iso = p.add_mutually_exclusive_group()
    iso.add_argument(
        "--isolate",
        dest="isolate",
        action="store_true",
        default=None,
        help="run every FMU in the isolated runner",
    )
    iso.add_argument(
        "--no-isolate",
        dest="isolate",
        action="store_false",
        help="run every FMU in this process (only for FMUs you trust)",
    )
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--plot", metavar="DIR", help="write figures (PNG) of the flight to DIR")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    add_max_memory(p)
    p.set_defaults(run=run)


def _check_output(path: str | None) -> None:
    if path is not None and Path(path).suffix.lower() not in (".h5", ".hdf5", ".csv", ".npz"):
        raise FleetcertError(f"-o {path}: expected a .h5, .csv or .npz file")


def _progress(t_final: float, quiet: bool):
    if quiet or not sys.stderr.isatty():
        return None, None
    from tqdm import tqdm

    bar = tqdm(
        total=round(t_final, 2),
        unit="s",
        desc="flying",
        file=sys.stderr,
        bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} s [{elapsed}<{remaining}]",
    )
    last = [0.0]

    def update(t: float) -> None:
        if t - last[0] >= 0.5 or t >= t_final:
            bar.update(round(t - last[0], 2))
            last[0] = t

    return bar, update


def _value(x: float | None, spec: str) -> str:
    """``x`` formatted by ``spec``; "-" when the flight stopped before the value existed."""
    return "-" if x is None or not math.isfinite(x) else format(x, spec)


def _stop_time(t: float | None) -> str:
    """Where the flight stopped, for the stop message."""
    return "before its first step" if t is None or not math.isfinite(t) else f"at t = {t:.6g} s"


def _text(run: SimulationRun, s: dict[str, Any]) -> str:
    lines = [
        f"mission {s['mission']}  engine {s['engine']}  "
        f"{'completed' if s['completed'] else 'STOPPED: ' + s['reason']}"
    ]
    if "per_config" in s:
        lines.append(f"  {s['configs']} configurations (seed {s['seed']})")
        for key, st in s["statistics"].items():
            if st["count"]:
                lines.append(
                    f"  {key:28s} mean {st['mean']:.4g}  std {st['std']:.3g}  "
                    f"min {st['min']:.4g}  max {st['max']:.4g}"
                )
    else:
        for name, t in s["arrival_times"].items():
            err = s["arrival_errors"][name]
            when = "-" if t is None else f"{t:.2f} s (desired {t - err:.2f} s)"
            lines.append(f"  arrival {name:12s} {when}")
        if s["arrival_spread"] is not None:
            lines.append(f"  arrival spread       {s['arrival_spread']:.3f} s (of t_i - t_di*)")
        lines.append(
            f"  final coordination error max|xi_i - xi_j| "
            f"{_value(s['final_coordination_error'], '.3g')} s"
        )
        if s["max_p_F_after_transient"] is not None:
            lines.append(
                f"  max |p_F| after {s['transient']:g} s   {s['max_p_F_after_transient']:.3g} m"
            )
        for g, unit in (("gamma_q", "rad/s"), ("gamma_r", "rad/s"), ("gamma_v", "m/s")):
            b = s[g]
            after = "-" if b["after_transient"] is None else f"{b['after_transient']:.4g}"
            lines.append(
                f"  measured {g}  all t {_value(b['all_t'], '.4g')}  after transient {after} {unit}"
            )
        if s["min_separation"] is not None:
            lines.append(f"  min separation       {s['min_separation']:.1f} m")
        lo, hi = s["speed_range"]
        speeds = "-" if lo is None or hi is None else f"{lo:.2f} - {hi:.2f} m/s"
        lines.append(f"  speed range          {speeds}")
    tm = s["timing"]
    lines.append(
        f"  wall {tm['wall_s']:.2f} s (FMU/plant {tm['fmu_s']:.2f}, guidance "
        f"{tm['guidance_s']:.2f}, other {tm['other_s']:.2f}); real-time factor "
        f"{tm['real_time_factor']:.1f}; compiling the kernels before it {tm['compile_s']:.2f} s"
    )
    if run.output is not None:
        lines.append(f"  results: {run.output}")
    return "\n".join(lines)


def _compile_notice() -> None:
    """Said while a cold kernel cache compiles (numba keeps the result: once per install)."""
    print(
        "fleetcert: compiling the flight kernels once (numba caches them), about 10-15 s ...",
        file=sys.stderr,
        flush=True,
    )


def run(args: argparse.Namespace) -> int:
    _check_output(args.output)
    if args.plot is not None and args.output is None:
        raise FleetcertError("--plot needs -o FILE: the figures are drawn from the results file")
    if args.plot is not None:
        check_output_folder("--plot", Path(args.plot))
    mission = load_mission(args.mission)
    if args.output is not None:
        out = Path(args.output)
        check_output_file("-o", out, input_files(mission))
    if args.plot is not None:
        try:
            Path(args.plot).mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise FleetcertError(f"--plot {args.plot}: cannot create it ({exc.strerror})") from None
    sim = mission.simulation
    assert sim is not None
    bar, update = _progress(sim.t_final, args.quiet or args.json)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            result = simulate(
                mission,
                engine=args.engine,
                output=args.output,
                configs=args.configs,
                seed=args.seed,
                isolate=args.isolate,
                progress=update,
                compiling=_compile_notice,
                max_memory=args.max_memory,
            )
        finally:
            if bar is not None:
                bar.close()
    for w in caught:
        print(f"fleetcert: warning: {w.message}", file=sys.stderr)
    s = result.summary()
    if args.plot is not None and args.output is not None:
        from analysis.report.flight_figures import write_flight_figures

        try:
            pngs = write_flight_figures(args.output, args.plot)
        except OSError as exc:
            raise FleetcertError(
                f"--plot {args.plot}: cannot write ({exc.strerror or exc})"
            ) from None
        for path in pngs:
            print(f"wrote {path}", file=sys.stderr)
    print(json.dumps(s, indent=2) if args.json else _text(result, s))
    if not s["completed"]:
        print(
            f"fleetcert: the flight stopped {_stop_time(s['t_stop'])}: {s['reason']}",
            file=sys.stderr,
        )
    return 0 if s["completed"] else 1

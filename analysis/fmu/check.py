"""``fleetcert fmus check``: is an FMU fit to use? Archive, XML, interface, and optionally a run.

Order of the checks: the archive (before anything is extracted), the safe parse of
modelDescription.xml, fmpy's validation, the FMI version and kind (Co-Simulation, or Model
Exchange only, integrated by the runner), the array dimensions and start values of every
variable (:func:`analysis.fmu.variables.declaration_problems`), the native
library for this platform, the interface convention (docs/fmu-interface.md) or a mapping, with
units, and with ``run_seconds`` an isolated run with the convention's inputs at neutral values
(zero rate commands, the initial speed held).
"""

from __future__ import annotations

import argparse
import math
import os
import tomllib
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from analysis.commands import arguments
from analysis.errors import FleetcertError, FMUError
from analysis.fmu.archive import (
    DEFAULT_LIMITS,
    ArchiveLimits,
    inspect_archive,
    read_description_bytes,
)
from analysis.fmu.description import (
    ATTITUDE_QUATERNION,
    MappingTable,
    check_kind,
    convention_interface,
    read_description,
)
from analysis.fmu.host import FMI_TYPES
from analysis.fmu.runner import (
    DEFAULT_MEMORY_LIMIT,
    DEFAULT_TIMEOUT,
    RunInterrupted,
    RunResult,
    run_isolated,
)
from analysis.fmu.variables import declaration_problems, is_fmi3
from analysis.interrupts import Interrupted, deferred

MAX_RUN_SECONDS = 1e6
"""Longest isolated run ``check_fmu`` accepts (about 11.6 days of simulated time)."""


@dataclass
class CheckReport:
    """Problems found in one FMU; ``fit`` when there are none."""

    path: Path
    problems: list[str] = field(default_factory=list)
    fmi_version: str | None = None
    model_name: str | None = None
    run: RunResult | None = None
    run_skipped: float | None = None  # the seconds of a run asked for but not made

    @property
    def fit(self) -> bool:
        return not self.problems

    def format(self) -> str:
        head = f"{self.path}: " + ("fit to use" if self.fit else f"{len(self.problems)} problem(s)")
        details = []
        if self.model_name:
            details.append(f"  model {self.model_name!r}, FMI {self.fmi_version}")
        if self.run is not None and self.run.completed:
            details.append(f"  ran to t = {self.run.times[-1]:g} s in isolation")
        if self.run is not None and self.run.skipped:
            details.append(f"  not exchanged (inputs keep their start values, outputs are not "
                           f"read): {', '.join(self.run.skipped)}")  # fmt: skip
        if self.run_skipped is not None:
            details.append(f"  the run of {self.run_skipped:g} s was skipped: the FMU cannot be "
                           "run until the problems below are solved")  # fmt: skip
        return "\n".join([head, *details, *(f"  - {p}" for p in self.problems)])


def check_fmu(
    path: str | os.PathLike,
    run_seconds: float | None = None,
    mapping: MappingTable | None = None,
    timeout: float = DEFAULT_TIMEOUT,
    *,
    dt: float | None = None,
    limits: ArchiveLimits = DEFAULT_LIMITS,
    memory_limit: int | None = DEFAULT_MEMORY_LIMIT,
    convention: bool = True,
    start_values: Mapping[str, float] | None = None,
    fmi_type: str = "auto",
) -> CheckReport:
    """Check the FMU at ``path``; see the module docstring for what is checked.

    ``convention=False`` skips the interface convention (for component FMUs such as a bare
    plant or autopilot); the run then holds every real input at its start value.

    ``dt`` is the communication step of the run (default: the FMU's DefaultExperiment stepSize,
    else 0.01 s); the run starts at the DefaultExperiment's startTime (else 0) and lasts
    ``run_seconds``, with the parameters ``start_values`` set before initialization, through
    the interface ``fmi_type`` (auto, CoSimulation or ModelExchange).
    Never raises for a problem of the FMU: every problem lands in the report.
    Raises FleetcertError when ``run_seconds`` is not a finite number in
    (0, ``MAX_RUN_SECONDS``] or ``dt`` is not finite and > 0.
    """
    if run_seconds is not None:
        _require_run_seconds(run_seconds)
    if dt is not None and not (math.isfinite(dt) and dt > 0):
        raise FleetcertError(f"dt = {dt!r}: expected a finite communication step > 0 s")
    path = Path(path)
    report = CheckReport(path, run_skipped=run_seconds)
    report.problems = inspect_archive(path, limits)
    if report.problems:
        return report
    try:
        data = read_description_bytes(path, limits)
        md, problems = read_description(data, "modelDescription.xml")
    except FMUError as exc:
        report.problems.append(str(exc))
        return report
    report.problems += problems
    if md is None:
        return report
    report.fmi_version, report.model_name = str(md.fmiVersion), md.modelName
    kind = check_kind(md)
    report.problems += kind.problems
    if kind.model_identifier:
        from fmpy import platform, platform_tuple, sharedLibraryExtension

        with zipfile.ZipFile(path) as zf:
            names = set(zf.namelist())
        folder = platform_tuple if is_fmi3(md) else platform
        binary = f"binaries/{folder}/{kind.model_identifier}{sharedLibraryExtension}"
        if binary not in names:
            report.problems.append(f"no native library {binary} for this platform in the archive")
    report.problems += declaration_problems(md)
    if convention or mapping is not None:
        report.problems += convention_interface(md, mapping)[1]
    if run_seconds is None or report.problems:
        return report
    experiment = md.defaultExperiment
    if dt is None:
        step = experiment.stepSize if experiment else None
        dt = float(step) if step else 0.01
    start = float(experiment.startTime) if experiment and experiment.startTime else 0.0
    n = max(1, round(run_seconds / dt))
    interface = "convention" if convention or mapping is not None else "raw"
    report.run_skipped = None
    report.run = run_isolated(
        path,
        start + n * dt,
        dt,
        start_time=start,
        parameters=start_values,
        mapping=mapping,
        interface=interface,
        timeout=timeout,
        memory_limit=memory_limit,
        limits=limits,
        fmi_type=fmi_type,
    )
    if not report.run.completed:
        report.problems.append(f"isolated run: {report.run.failure}")
    report.problems += attitude_problems(report.run)
    return report


def attitude_problems(run: RunResult) -> list[str]:
    """The attitude quaternion qw, qx, qy, qz read at the first sample must be a unit one (a
    mapping that reads it from the wrong variables shows here first)."""
    out = run.outputs
    if not all(n in out for n in ATTITUDE_QUATERNION) or not len(run.times):
        return []
    norm = math.sqrt(sum(float(out[n][0]) ** 2 for n in ATTITUDE_QUATERNION))
    if abs(norm - 1.0) <= 1e-6:
        return []
    return [f"output attitude: qw, qx, qy, qz at t = {run.times[0]:g} s have norm {norm:.6g}, "
            "not a unit quaternion; check which variables give them"]  # fmt: skip


def _require_run_seconds(run_seconds: float) -> None:
    """Reject a run length that is not a finite number of seconds in (0, MAX_RUN_SECONDS]."""
    if not (math.isfinite(run_seconds) and 0 < run_seconds <= MAX_RUN_SECONDS):
        raise FleetcertError(
            f"run_seconds (--run) = {run_seconds!r}: expected a finite number of seconds in "
            f"(0, {MAX_RUN_SECONDS:g}]"
        )


def load_mapping(path: str | os.PathLike) -> dict[str, tuple[str, str | None]]:
    """A mapping table from TOML: ``q_cmd = {variable = "pitch_rate_cmd", unit = "deg/s"}``.

    Entries may sit at the top level or under ``[mapping]``; a plain string names the variable.
    """
    path = Path(path)
    try:
        table = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise FMUError(f"{path}: cannot read the mapping ({exc})") from None
    table = table.get("mapping", table)
    out: dict[str, tuple[str, str | None]] = {}
    for key, value in table.items():
        if isinstance(value, str):
            out[key] = (value, None)
        elif isinstance(value, dict) and isinstance(value.get("variable"), str):
            unit = value.get("unit")
            if unit is not None and not isinstance(unit, str):
                raise FMUError(f"{path}: [mapping].{key}.unit = {unit!r}, expected a string")
            out[key] = (value["variable"], unit)
        else:
            raise FMUError(
                f"{path}: [mapping].{key} = {value!r}, expected a variable name or "
                '{variable = "...", unit = "..."}'
            )
    return out


def add_check_parser(subparsers) -> argparse.ArgumentParser:
    """Add ``check`` to the sub-commands of ``fleetcert fmus``."""
    p = subparsers.add_parser("check", help="check that an FMU is safe and fit to use")
    p.add_argument("fmu", metavar="FILE.fmu", type=Path)
    p.add_argument(
        "--run",
        dest="run_seconds",
        metavar="SECONDS",
        type=float,
        default=None,
        help=(
            "also step it this long in an isolated worker, inputs held neutral "
            f"(finite, > 0 and at most {MAX_RUN_SECONDS:g} s)"
        ),
    )
    p.add_argument(
        "--mapping",
        metavar="FILE.toml",
        type=Path,
        default=None,
        help="table {convention name -> variable, unit} for a vendor FMU",
    )
    p.add_argument(
        "--timeout",
        metavar="SECONDS",
        type=arguments.seconds,
        default=DEFAULT_TIMEOUT,
        help=f"wall-clock limit of each FMI call (default {DEFAULT_TIMEOUT:g} s)",
    )
    p.add_argument(
        "--no-convention",
        dest="convention",
        action="store_false",
        help="do not require the interface convention (component FMUs)",
    )
    p.add_argument(
        "--step",
        metavar="SECONDS",
        type=arguments.seconds,
        default=None,
        help="communication step of the run (default: the FMU's DefaultExperiment stepSize, "
        "else 0.01 s)",
    )
    p.add_argument(
        "-o",
        "--output",
        metavar="FILE",
        type=Path,
        default=None,
        help="with --run: write the time and every output read at each communication point "
        "(.csv, .h5)",
    )
    p.add_argument(
        "--start-values",
        metavar="NAME=VALUE",
        nargs="+",
        default=[],
        help="with --run: parameters to set before initialization (numbers; true/false for "
        "Booleans)",
    )
    p.add_argument(
        "--fmi-type",
        choices=FMI_TYPES,
        default="auto",
        help="with --run: the FMU's interface to run (default auto: Co-Simulation where the "
        "FMU offers it, else Model Exchange)",
    )
    p.set_defaults(run=run_check)
    return p


_BOOLEAN_WORDS = {"true": 1, "false": 0}


def _start_values(items: list[str]) -> dict[str, float | int]:
    """``NAME=VALUE`` pairs as a mapping (whole numbers kept exact, true/false as 1/0), or a
    FleetcertError naming the bad one."""
    out: dict[str, float | int] = {}
    for item in items:
        name, sep, text = item.partition("=")
        value: float | int
        word = text.strip().lower()
        try:
            value = _BOOLEAN_WORDS[word] if word in _BOOLEAN_WORDS else int(text)
        except ValueError:
            try:
                value = float(text)
            except ValueError:
                value = math.nan
        if not sep or not name or not math.isfinite(value):
            raise FleetcertError(f"--start-values {item!r}: expected NAME=VALUE, a finite number")
        out[name] = value
    return out


def run_check(args: argparse.Namespace) -> int:
    """Print the report; exit status 0 when fit, 1 otherwise."""
    from analysis.fmu.run_output import check_run_output, write_run_outputs
    from analysis.outputs import check_output_file

    mapping = load_mapping(args.mapping) if args.mapping is not None else None
    start_values = _start_values(args.start_values)
    if (args.output is not None or start_values) and args.run_seconds is None:
        raise FleetcertError("-o and --start-values need --run SECONDS")
    if args.output is not None:
        check_run_output(args.output)
        check_output_file("-o", args.output, [args.fmu])
    try:
        report = check_fmu(
            args.fmu,
            run_seconds=args.run_seconds,
            mapping=mapping,
            timeout=args.timeout,
            convention=args.convention,
            dt=args.step,
            start_values=start_values,
            fmi_type=args.fmi_type,
        )
    except RunInterrupted as exc:
        if args.output is None:
            raise Interrupted("") from None
        with deferred():
            write_run_outputs(args.output, exc.result)
        times = exc.result.times
        up_to = f" up to t = {times[-1]:g} s" if len(times) else ""
        raise Interrupted(f"; partial results{up_to} in {args.output}") from None
    print(report.format())
    if args.output is not None and report.run is not None:
        write_run_outputs(args.output, report.run)
        print(f"  wrote {len(report.run.times)} samples of {len(report.run.names)} outputs to "
              f"{args.output}")  # fmt: skip
    return 0 if report.fit else 1

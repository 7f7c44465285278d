"""What FMUs are in `fmus/`: FMI version, interfaces, variables and SHA-256 of each.

Every file is treated as untrusted: the archive is inspected (`archive.inspect_archive`: entry
names, links, sizes, compression ratios) before anything is read from it, and modelDescription.xml
is read with its size limit and parsed safely (`description.read_description`: no entities, no
external DTD) before fmpy validates it. fmpy's own reader never sees the raw archive.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from analysis.errors import FMUError
from analysis.fmu.archive import inspect_archive, read_description_bytes
from analysis.fmu.build import default_fmu_dir, sha256_file
from analysis.fmu.description import read_description


@dataclass(frozen=True)
class FMUInfo:
    """Summary of one FMU file (read from its modelDescription.xml).

    `problems` lists what fmpy's validation found in a description that could still be read;
    the FMU is `fit` when there are none.
    """

    path: Path
    model_name: str
    fmi_version: str
    interfaces: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    parameters: tuple[str, ...]
    n_variables: int
    n_states: int
    sha256: str
    problems: tuple[str, ...] = ()

    @property
    def fit(self) -> bool:
        return not self.problems


@dataclass(frozen=True)
class UnreadableFMU:
    """A `*.fmu` file that is unsafe or cannot be read; `error` says why."""

    path: Path
    error: str

    @property
    def fit(self) -> bool:
        return False


def describe(path: Path | str) -> FMUInfo:
    """Read the description of the FMU at `path` through the safety checks.

    FMUError (naming the file and every problem) when the archive is unsafe or the description
    is unsafe or unreadable; fmpy validation problems of a readable description land in
    `FMUInfo.problems`.
    """
    path = Path(path)
    problems = inspect_archive(path)
    if problems:
        raise FMUError(f"{path}: unsafe FMU archive:\n  - " + "\n  - ".join(problems))
    data = read_description_bytes(path)
    md, validation = read_description(data, f"{path.name}: modelDescription.xml")
    if md is None:
        raise FMUError(f"{path}: not a readable FMU:\n  - " + "\n  - ".join(validation))
    interfaces = tuple(
        label
        for label, part in (
            ("ModelExchange", md.modelExchange),
            ("CoSimulation", md.coSimulation),
            ("ScheduledExecution", getattr(md, "scheduledExecution", None)),
        )
        if part is not None
    )

    def names(causality: str) -> tuple[str, ...]:
        return tuple(v.name for v in md.modelVariables if v.causality == causality)

    return FMUInfo(
        path=path,
        model_name=md.modelName,
        fmi_version=md.fmiVersion,
        interfaces=interfaces,
        inputs=names("input"),
        outputs=names("output"),
        parameters=names("parameter"),
        n_variables=len(md.modelVariables),
        n_states=len(md.derivatives),
        sha256=sha256_file(path),
        problems=tuple(validation),
    )


def list_fmus(fmu_dir: Path | str | None = None) -> list[FMUInfo | UnreadableFMU]:
    """Every `*.fmu` in `fmu_dir` (default: `default_fmu_dir()`), sorted by file name.

    A file that fails the checks becomes an `UnreadableFMU` entry; the others are still listed.
    """
    fmu_dir = Path(fmu_dir) if fmu_dir is not None else default_fmu_dir()
    if not fmu_dir.is_dir():
        raise FMUError(f"{fmu_dir}: no such directory")
    entries: list[FMUInfo | UnreadableFMU] = []
    for path in sorted(fmu_dir.glob("*.fmu")):
        try:
            entries.append(describe(path))
        except FMUError as exc:
            entries.append(UnreadableFMU(path, str(exc)))
    return entries

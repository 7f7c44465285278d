"""What FMUs are in `fmus/`: FMI version, interfaces, variables and SHA-256 of each."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from analysis.errors import FMUError
from analysis.fmu.build import FMU_DIR, sha256_file


@dataclass(frozen=True)
class FMUInfo:
    """Summary of one FMU file (read from its modelDescription.xml)."""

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


def describe(path: Path | str) -> FMUInfo:
    """Read the description of the FMU at `path`; FMUError if it is not a readable FMU."""
    from fmpy import read_model_description

    path = Path(path)
    try:
        md = read_model_description(str(path), validate=False)
    except Exception as exc:  # fmpy raises plain Exceptions and zipfile/lxml errors
        raise FMUError(f"{path}: not a readable FMU ({exc})") from exc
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
    )


def list_fmus(fmu_dir: Path | str = FMU_DIR) -> list[FMUInfo]:
    """Descriptions of every `*.fmu` in `fmu_dir`, sorted by file name."""
    fmu_dir = Path(fmu_dir)
    if not fmu_dir.is_dir():
        raise FMUError(f"{fmu_dir}: no such directory")
    return [describe(p) for p in sorted(fmu_dir.glob("*.fmu"))]


def format_info(info: FMUInfo, verbose: bool = False) -> str:
    """Human-readable block for `fleetcert fmus list`."""
    lines = [
        f"{info.path.name}  ({info.model_name}, FMI {info.fmi_version}, "
        f"{' + '.join(info.interfaces)})",
        f"  variables: {info.n_variables} ({len(info.inputs)} inputs, {len(info.outputs)} "
        f"outputs, {len(info.parameters)} parameters, {info.n_states} states)",
        f"  inputs:  {', '.join(info.inputs)}",
        f"  outputs: {', '.join(info.outputs)}",
    ]
    if verbose:
        lines.append(f"  parameters: {', '.join(info.parameters)}")
    lines.append(f"  sha256: {info.sha256}")
    return "\n".join(lines)

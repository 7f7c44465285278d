"""The FMU inventory of ``fleetcert fmus list`` as text."""

from __future__ import annotations

from analysis.fmu.inventory import FMUInfo, UnreadableFMU


def fmu_text(info: FMUInfo | UnreadableFMU, verbose: bool = False) -> str:
    """Human-readable block for `fleetcert fmus list`."""
    if isinstance(info, UnreadableFMU):
        return f"{info.path.name}  UNFIT\n  " + info.error.replace("\n", "\n  ")
    lines = [
        f"{info.path.name}  ({info.model_name}, FMI {info.fmi_version}, "
        f"{' + '.join(info.interfaces)})" + ("" if info.fit else "  UNFIT"),
        f"  variables: {info.n_variables} ({len(info.inputs)} inputs, {len(info.outputs)} "
        f"outputs, {len(info.parameters)} parameters, {info.n_states} states)",
        f"  inputs:  {', '.join(info.inputs)}",
        f"  outputs: {', '.join(info.outputs)}",
    ]
    if verbose:
        lines.append(f"  parameters: {', '.join(info.parameters)}")
    lines.append(f"  sha256: {info.sha256}")
    lines += [f"  - {p}" for p in info.problems]
    return "\n".join(lines)

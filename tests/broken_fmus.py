"""Builders of well-behaved, broken and malicious FMUs for the tests of analysis.fmu.

The native models are compiled from tests/broken_models/uav_kinematic.c with gcc; archives are
written with zipfile, modelDescription.xml is generated here.
"""

from __future__ import annotations

import shutil
import stat
import subprocess
import zipfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

from fmpy import platform, sharedLibraryExtension

SOURCE = Path(__file__).parent / "broken_models" / "uav_kinematic.c"

BEHAVIOURS = {
    "good": 0,
    "segfault": 1,
    "hang": 2,
    "nan": 3,
    "discard": 4,
    "error": 5,
    "abort": 6,
    "oom": 7,
    "fatal": 8,
}
TRIGGER_TIME = 0.5

# (name, value reference, causality, unit, start) in the order of the C enum
VARIABLES = [
    ("q_cmd", 0, "input", "rad/s", 0.0),
    ("r_cmd", 1, "input", "rad/s", 0.0),
    ("v_cmd", 2, "input", "m/s", 20.0),
    ("x", 3, "output", "m", 0.0),
    ("y", 4, "output", "m", 0.0),
    ("z", 5, "output", "m", 0.0),
    ("vx", 6, "output", "m/s", 20.0),
    ("vy", 7, "output", "m/s", 0.0),
    ("vz", 8, "output", "m/s", 0.0),
    ("qw", 9, "output", "1", 1.0),
    ("qx", 10, "output", "1", 0.0),
    ("qy", 11, "output", "1", 0.0),
    ("qz", 12, "output", "1", 0.0),
    ("q", 13, "output", "rad/s", 0.0),
    ("r", 14, "output", "rad/s", 0.0),
    ("v", 15, "output", "m/s", 20.0),
    ("tau", 16, "parameter", "s", 0.5),
]
# declared only on request (model_description(trigger_time=True)): when the misbehaviour starts
TRIGGER_VARIABLE = ("trigger_time", 17, "parameter", "s", TRIGGER_TIME)

UNIT_DEFINITIONS = {
    "m": 'm="1"',
    "m/s": 'm="1" s="-1"',
    "rad/s": 's="-1" rad="1"',
    "1": "",
    "s": 's="1"',
    "deg/s": 's="-1" rad="1" factor="0.017453292519943295"',
    "ft": 'm="1" factor="0.3048"',
    "kn": 'm="1" s="-1" factor="0.5144444444444445"',
    "km/h": 'm="1" s="-1" factor="0.2777777777777778"',
}


def model_description(
    model_identifier: str,
    *,
    names: dict[str, str] | None = None,
    units: dict[str, str | None] | None = None,
    interfaces: tuple[str, ...] = ("CoSimulation",),
    drop: tuple[str, ...] = (),
    doctype: str = "",
    unit_definitions: bool = True,
    description: str = "",
    trigger_time: bool = False,
    ranges: dict[str, tuple[float | None, float | None]] | None = None,
    types: dict[str, str] | None = None,
    start_time: float = 0.0,
) -> str:
    """modelDescription.xml of the kinematic UAV offering ``interfaces`` (CoSimulation,
    ModelExchange); ``names``/``units`` rename or re-unit; ``ranges`` declare (min, max) and
    ``types`` another type (Integer, Boolean: no unit, start 1 / true) of a variable;
    ``trigger_time`` declares the parameter of that name (when the misbehaviour starts)."""
    names = names or {}
    units = units or {}
    ranges = ranges or {}
    types = types or {}
    rows = []
    used_units = set()
    outputs = []
    variables = VARIABLES + ([TRIGGER_VARIABLE] if trigger_time else [])
    for name, vr, causality, unit, start in variables:
        if name in drop:
            continue
        unit = units.get(name, unit)
        if unit is not None:
            used_units.add(unit)
        unit_attr = f" unit={quoteattr(unit)}" if unit is not None else ""
        extra = {
            "input": 'causality="input" variability="continuous"',
            "output": 'causality="output" variability="continuous" initial="exact"',
            "parameter": 'causality="parameter" variability="fixed" initial="exact"',
        }[causality]
        lo, hi = ranges.get(name, (None, None))
        bounds = "".join(f' {k}="{x}"' for k, x in (("min", lo), ("max", hi)) if x is not None)
        element = {
            "Integer": '<Integer start="1"/>',
            "Boolean": '<Boolean start="true"/>',
        }.get(types.get(name, "Real"), f'<Real start="{start}"{unit_attr}{bounds}/>')
        rows.append(
            f'    <ScalarVariable name={quoteattr(names.get(name, name))} valueReference="{vr}" '
            f"{extra}>{element}</ScalarVariable>"
        )
        if causality == "output":
            outputs.append(len(rows))
    udefs = ""
    if unit_definitions:
        udefs = (
            "  <UnitDefinitions>\n"
            + "\n".join(
                f"    <Unit name={quoteattr(u)}><BaseUnit {UNIT_DEFINITIONS.get(u, '')}/></Unit>"
                for u in sorted(used_units)
            )
            + "\n  </UnitDefinitions>\n"
        )
    attributes = {"CoSimulation": ' canHandleVariableCommunicationStepSize="true"'}
    kind = "".join(
        f'  <{k} modelIdentifier="{model_identifier}"{attributes.get(k, "")}/>\n'
        for k in interfaces
    )
    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        + doctype
        + '<fmiModelDescription fmiVersion="2.0" modelName="uav_kinematic" '
        + (f'description="{description}" ' if description else "")
        + 'guid="{8c4e810f-3df3-4a00-8276-176fa3c9f000}" variableNamingConvention="flat" '
        'numberOfEventIndicators="0">\n'
        + kind
        + udefs
        + f'  <DefaultExperiment startTime="{start_time:g}" stopTime="{start_time + 2:g}" '
        'stepSize="0.01"/>\n'
        + "  <ModelVariables>\n"
        + "\n".join(rows)
        + "\n  </ModelVariables>\n"
        + "  <ModelStructure>\n    <Outputs>\n"
        + "\n".join(f'      <Unknown index="{i}"/>' for i in outputs)
        + "\n    </Outputs>\n  </ModelStructure>\n</fmiModelDescription>\n"
    )


def compile_model(behaviour: str, workdir: Path) -> Path:
    """Compile the kinematic UAV with one misbehaviour into ``workdir``; return the library."""
    if shutil.which("gcc") is None:
        raise RuntimeError("gcc is needed to build the test FMUs")
    out = workdir / f"uav_{behaviour}{sharedLibraryExtension}"
    subprocess.run(
        [
            "gcc",
            "-shared",
            "-fPIC",
            "-O1",
            f"-DBEHAVIOUR={BEHAVIOURS[behaviour]}",
            f"-DTRIGGER_TIME={TRIGGER_TIME}",
            "-o",
            str(out),
            str(SOURCE),
            "-lm",
        ],
        check=True,
        capture_output=True,
    )
    return out


def write_fmu(
    dest: Path, library: Path | None, model_identifier: str, xml: str, extra: dict | None = None
) -> Path:
    """Zip ``xml`` and ``library`` (as binaries/<platform>/<id>.so) into ``dest``."""
    with zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("modelDescription.xml", xml)
        if library is not None:
            zf.write(library, f"binaries/{platform}/{model_identifier}{sharedLibraryExtension}")
        for name, data in (extra or {}).items():
            zf.writestr(name, data)
    return dest


def build_fmu(behaviour: str, workdir: Path, **xml_options) -> Path:
    """A complete FMU of the kinematic UAV with the given misbehaviour."""
    library = compile_model(behaviour, workdir)
    ident = f"uav_{behaviour}"
    return write_fmu(
        workdir / f"{ident}.fmu", library, ident, model_description(ident, **xml_options)
    )


def add_link(zf: zipfile.ZipFile, name: str, target: str) -> None:
    """A symbolic-link entry as Info-ZIP writes it (Unix host, S_IFLNK mode bits)."""
    info = zipfile.ZipInfo(name)
    info.create_system = 3
    info.external_attr = (stat.S_IFLNK | 0o777) << 16
    zf.writestr(info, target)


BILLION_LAUGHS = (
    '<!DOCTYPE fmiModelDescription [\n  <!ENTITY lol "lol">\n'
    + "".join(
        f'  <!ENTITY lol{i} "{("&lol" + (str(i - 1) if i > 1 else "") + ";") * 10}">\n'
        for i in range(1, 10)
    )
    + "]>\n"
)


def xxe_doctype(secret: Path) -> str:
    return f'<!DOCTYPE fmiModelDescription [\n  <!ENTITY xxe SYSTEM "file://{secret}">\n]>\n'


class FMUFactory:
    """Compiles each misbehaviour once per session and writes FMU variants on demand."""

    def __init__(self, workdir: Path) -> None:
        self.workdir = workdir
        self._libraries: dict[str, Path] = {}
        self._count = 0

    def library(self, behaviour: str) -> Path:
        if behaviour not in self._libraries:
            self._libraries[behaviour] = compile_model(behaviour, self.workdir)
        return self._libraries[behaviour]

    def __call__(self, behaviour: str = "good", **xml_options) -> Path:
        self._count += 1
        ident = f"uav_{behaviour}"
        xml = model_description(ident, **xml_options)
        dest = self.workdir / f"{ident}_{self._count}.fmu"
        return write_fmu(dest, self.library(behaviour), ident, xml)

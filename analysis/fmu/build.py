"""Build the plant models in `models/` into FMI 2.0 / 3.0 FMUs (Model Exchange + Co-Simulation).

Each model directory holds `model.toml` (the variables, in value-reference order) and `model.c`
(states, derivatives, outputs, parameter checks). The build writes, into an FMU tree:

- `modelDescription.xml` for the FMI version (units, causality, variability, initial values,
  descriptions, model structure) and, for FMI 3.0, `sources/buildDescription.xml`;
- `sources/`: the model source, the shared kernels (`models/common`), the FMI interface layer of
  the version and the generated `model_vars.h` (value references, start values, state list);
- `binaries/<platform>/`: the shared library compiled by fmpy's CMake project
  (`fmpy.build.create_cmake_settings` + cmake/gcc);
- `documentation/source-hash.txt`: the SHA-256 of every input, so an FMU is rebuilt only when
  its sources (or this generator) changed.

Where the models and the FMUs are (`find_models_dir`, `default_fmu_dir`), so that an installed
package (not only a source checkout) works:

- models: `$FLEETCERT_MODELS`, else `models/` in the current directory or its nearest parent
  that has one, else the `models/` that ships with the package (`analysis/_data/models` of an
  installed wheel, or `models/` of the source checkout the package is imported from, see
  `analysis.resources`). A directory counts as models/ when it holds `common/fmu_model.h`.
- FMUs: `$FLEETCERT_FMUS`, else `fmus/` beside that `models/` (the project) when it can be
  written and is not the installed package's copy, else the user cache
  `${XDG_CACHE_HOME:-~/.cache}/fleetcert/fmus`.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import math
import os
import shutil
import subprocess
import tomllib
import uuid
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

from analysis import resources
from analysis.errors import FMUError

MODELS_ENV = "FLEETCERT_MODELS"
FMUS_ENV = "FLEETCERT_FMUS"
MODELS_MARKER = Path("common") / "fmu_model.h"
MODEL_NAMES = ("UAVKinematics", "Autopilot", "UAV", "Aerosonde")
FMI_VERSIONS = ("2.0", "3.0")
COMMON_HEADERS = ("fmu_model.h", "uav_core.h")
COMMON_SOURCES = ("uav_core.c",)
LAYER_SOURCE = {"2.0": "fmi2_layer.c", "3.0": "fmi3_layer.c"}
HASH_MEMBER = "documentation/source-hash.txt"
GENERATION_TOOL = "fleetcert"

# SI base-unit exponents of every unit a model may declare (FMI BaseUnit attributes); a non-SI
# unit (the vendor-style Aerosonde) also carries its BaseUnit factor (SI value = factor * value).
UNITS: dict[str, dict[str, float]] = {
    "s": {"s": 1},
    "m": {"m": 1},
    "m/s": {"m": 1, "s": -1},
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "1/s": {"s": -1},
    "m/s2": {"m": 1, "s": -2},
    "rad/s2": {"rad": 1, "s": -2},
    "deg": {"rad": 1, "factor": math.pi / 180.0},
    "deg/s": {"rad": 1, "s": -1, "factor": math.pi / 180.0},
    "kn": {"m": 1, "s": -1, "factor": 1852.0 / 3600.0},
    "ft": {"m": 1, "factor": 0.3048},
}
DISPLAY_UNITS = {"rad": ("deg", 180.0 / math.pi), "rad/s": ("deg/s", 180.0 / math.pi)}


def _is_models_dir(path: Path) -> bool:
    return (path / MODELS_MARKER).is_file()


def find_models_dir(
    cwd: Path | str | None = None, environ: Mapping[str, str] | None = None
) -> Path:
    """The models/ directory to build from (rule in the module docstring).

    `cwd` and `environ` default to the process's; FMUError when no models/ is found or
    $FLEETCERT_MODELS names a directory without `common/fmu_model.h`.
    """
    env = os.environ if environ is None else environ
    if env.get(MODELS_ENV):
        given = Path(env[MODELS_ENV]).expanduser()
        if not _is_models_dir(given):
            raise FMUError(
                f"{MODELS_ENV} = {given}: not a models directory (expected {given / MODELS_MARKER})"
            )
        return given.resolve()
    here = Path.cwd() if cwd is None else Path(cwd)
    here = here.resolve()
    for folder in (here, *here.parents):
        if _is_models_dir(folder / "models"):
            return folder / "models"
    shipped = resources.shipped_models_dir()
    if shipped is not None and _is_models_dir(shipped):
        return shipped
    raise FMUError(
        f"no models/ directory (with {MODELS_MARKER}) in {here} or its parents, nor in the "
        f"installed package ({resources.DATA_DIR / 'models'}) or a source checkout of fleetcert; "
        f"reinstall fleetcert, set {MODELS_ENV} or pass --models"
    )


def _writable(folder: Path) -> bool:
    """Can `folder` be created or written to?"""
    for candidate in (folder, *folder.parents):
        if candidate.exists():
            return candidate.is_dir() and os.access(candidate, os.W_OK | os.X_OK)
    return False


def user_cache_fmu_dir(environ: Mapping[str, str] | None = None) -> Path:
    """`${XDG_CACHE_HOME:-~/.cache}/fleetcert/fmus`."""
    return resources.user_cache_dir(environ) / "fmus"


def default_fmu_dir(
    models_dir: Path | str | None = None, environ: Mapping[str, str] | None = None
) -> Path:
    """Where built FMUs go: $FLEETCERT_FMUS, else `fmus/` beside `models_dir` if writable,
    else the user cache. `models_dir` defaults to `find_models_dir()`. The copy of models/
    inside an installed package gets the user cache: nothing is written into site-packages."""
    env = os.environ if environ is None else environ
    if env.get(FMUS_ENV):
        return Path(env[FMUS_ENV]).expanduser()
    models = Path(models_dir) if models_dir is not None else find_models_dir(environ=env)
    if models.resolve().is_relative_to(resources.DATA_DIR):
        return user_cache_fmu_dir(env)
    project = models.parent / "fmus"
    return project if _writable(project) else user_cache_fmu_dir(env)


def __getattr__(name: str) -> Path:
    # MODELS_DIR and FMU_DIR are resolved on every access, from the current directory/environment
    if name == "MODELS_DIR":
        return find_models_dir()
    if name == "FMU_DIR":
        return default_fmu_dir()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


CAUSALITIES = {"independent": "i", "input": "u", "parameter": "p", "output": "y", "local": "l"}
VARIABILITIES = {"continuous": "c", "fixed": "f", "tunable": "t", "discrete": "d"}


@dataclass(frozen=True)
class Variable:
    """One Float64 variable of a model; its value reference is its position in the model."""

    name: str
    causality: str
    variability: str
    description: str
    initial: str | None = None
    start: float | None = None
    unit: str | None = None
    derivative: str | None = None
    min: float | None = None
    max: float | None = None

    @property
    def c_name(self) -> str:
        """Identifier used in C (`der(x)` becomes `der_x`)."""
        if self.name.startswith("der(") and self.name.endswith(")"):
            return "der_" + self.name[4:-1]
        return self.name


@dataclass(frozen=True)
class ModelSpec:
    """A model as declared in `models/<name>/model.toml`."""

    name: str
    description: str
    sources: tuple[str, ...]
    variables: tuple[Variable, ...]
    default_stop_time: float
    default_step: float

    def vr(self, name: str) -> int:
        """Value reference of variable `name`."""
        for i, v in enumerate(self.variables):
            if v.name == name:
                return i
        raise FMUError(f"model {self.name}: no variable named {name!r}")

    @property
    def states(self) -> list[tuple[int, int]]:
        """(state vr, derivative vr) pairs, in the order of the derivatives."""
        return [(self.vr(v.derivative), i) for i, v in enumerate(self.variables) if v.derivative]


@dataclass(frozen=True)
class BuildResult:
    """Outcome of `build_fmu`: where the FMU is, whether it was rebuilt, its SHA-256."""

    path: Path
    rebuilt: bool
    sha256: str


def normalize_version(fmi_version: str | int | float) -> str:
    """'2', 2, '2.0' -> '2.0'; '3', 3, '3.0' -> '3.0'."""
    text = str(fmi_version).strip()
    for version in FMI_VERSIONS:
        if text in (version, version[0], f"fmi{version[0]}"):
            return version
    raise FMUError(f"fmi_version = {fmi_version!r}, but 2.0 or 3.0 was expected")


def _check_name(name: str) -> None:
    if name not in MODEL_NAMES:
        raise FMUError(f"model {name!r} is unknown; expected one of {', '.join(MODEL_NAMES)}")


def load_model(name: str, models_dir: Path | None = None) -> ModelSpec:
    """Read and check `models/<name>/model.toml` (models_dir default: `find_models_dir()`)."""
    models_dir = find_models_dir() if models_dir is None else Path(models_dir)
    path = models_dir / name / "model.toml"
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError as exc:
        raise FMUError(f"{path}: model file not found") from exc
    except tomllib.TOMLDecodeError as exc:
        raise FMUError(f"{path}: {exc}") from exc
    variables = [
        Variable(
            name="time",
            causality="independent",
            variability="continuous",
            unit="s",
            description="simulation time",
        )
    ]
    for i, entry in enumerate(data.get("variables", [])):
        where = f"{path}: variables[{i}]"
        try:
            var = Variable(**entry)
        except TypeError as exc:
            raise FMUError(f"{where}: {exc}") from exc
        if var.causality not in CAUSALITIES or var.variability not in VARIABILITIES:
            raise FMUError(f"{where}: causality/variability {var.causality}/{var.variability}")
        if var.unit is not None and var.unit not in UNITS:
            raise FMUError(f"{where}: unit {var.unit!r} unknown; expected one of {list(UNITS)}")
        if var.causality in ("input", "parameter") and var.start is None:
            raise FMUError(f"{where}: {var.causality} {var.name} needs a start value")
        if var.initial == "calculated" and var.start is not None:
            raise FMUError(f"{where}: {var.name} is calculated and must not have a start value")
        lo = -math.inf if var.min is None else var.min
        hi = math.inf if var.max is None else var.max
        if not lo <= hi or (var.start is not None and not lo <= var.start <= hi):
            raise FMUError(
                f"{where}: {var.name} has min = {var.min}, max = {var.max} and start = "
                f"{var.start}; expected min <= start <= max"
            )
        variables.append(var)
    names = [v.name for v in variables]
    if len(set(names)) != len(names):
        raise FMUError(f"{path}: variable names are not unique")
    spec = ModelSpec(
        name=data["name"],
        description=data["description"],
        sources=tuple(data["sources"]),
        variables=tuple(variables),
        default_stop_time=float(data["default_stop_time"]),
        default_step=float(data["default_step"]),
    )
    if spec.name != name:
        raise FMUError(f"{path}: name = {spec.name!r}, but the directory is {name!r}")
    spec.states  # noqa: B018  (raises if a derivative names an unknown state)
    return spec


def _input_files(name: str, fmi_version: str, models_dir: Path) -> dict[str, Path]:
    """Files copied into sources/ (by their name there), in a stable order."""
    spec = load_model(name, models_dir)
    files = {}
    for f in spec.sources:
        own = models_dir / name / f
        files[f] = own if own.is_file() else models_dir / "common" / f
        if not files[f].is_file():
            raise FMUError(f"model {name}: source {f} is in neither {own.parent} nor common/")
    for f in (*COMMON_HEADERS, *COMMON_SOURCES, LAYER_SOURCE[fmi_version]):
        files[f] = models_dir / "common" / f
    return files


def source_hash(name: str, fmi_version: str | int, models_dir: Path | None = None) -> str:
    """SHA-256 over the model's inputs, the FMI version and this generator."""
    fmi_version = normalize_version(fmi_version)
    models_dir = find_models_dir() if models_dir is None else Path(models_dir)
    h = hashlib.sha256()
    h.update(f"{name}\0{fmi_version}\0".encode())
    inputs = {"model.toml": models_dir / name / "model.toml"}
    inputs.update(_input_files(name, fmi_version, models_dir))
    inputs["build.py"] = Path(__file__)
    for key, path in sorted(inputs.items()):
        h.update(key.encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()


def instantiation_token(digest: str) -> str:
    """FMI GUID / instantiation token derived from the source hash."""
    return "{" + str(uuid.UUID(digest[:32])) + "}"


def model_vars_header(spec: ModelSpec, token: str) -> str:
    """C header with the value references, state list and variable tables of a model."""
    n = len(spec.variables)
    states = spec.states
    lines = [
        f"/* Generated by {GENERATION_TOOL} from models/{spec.name}/model.toml; do not edit. */",
        "#ifndef MODEL_VARS_H",
        "#define MODEL_VARS_H",
        "",
        f'#define MODEL_NAME "{spec.name}"',
        f'#define INSTANTIATION_TOKEN "{token}"',
        f"#define N_VARS {n}",
        f"#define N_STATES {len(states)}",
        "",
        "enum {",
        *(f"    VR_{v.c_name} = {i}," for i, v in enumerate(spec.variables)),
        "};",
        "",
        "#ifdef FMU_LAYER_TABLES",
        "static const unsigned int STATE_VRS[N_STATES] = {"
        + ", ".join(str(s) for s, _ in states)
        + "};",
        "static const unsigned int DERIV_VRS[N_STATES] = {"
        + ", ".join(str(d) for _, d in states)
        + "};",
        "static const double START_VALUES[N_VARS] = {"
        + ", ".join(repr(float(v.start or 0.0)) for v in spec.variables)
        + "};",
        'static const char VAR_CAUSALITY[N_VARS + 1] = "'
        + "".join(CAUSALITIES[v.causality] for v in spec.variables)
        + '";',
        "static const char *const VAR_NAMES[N_VARS] = {"
        + ", ".join(f'"{v.name}"' for v in spec.variables)
        + "};",
        "#endif",
        "",
        "#endif",
        "",
    ]
    return "\n".join(lines)


def _fmt(x: float) -> str:
    return repr(float(x))


def _unit_definitions(spec: ModelSpec) -> list[str]:
    used = sorted({v.unit for v in spec.variables if v.unit})
    out = ["  <UnitDefinitions>"]
    for unit in used:
        base = " ".join(
            f'{k}="{_fmt(e)}"' if k == "factor" else f'{k}="{e}"' for k, e in UNITS[unit].items()
        )
        out.append(f"    <Unit name={quoteattr(unit)}>")
        out.append(f"      <BaseUnit {base}/>")
        if unit in DISPLAY_UNITS:
            dname, factor = DISPLAY_UNITS[unit]
            out.append(f'      <DisplayUnit name="{dname}" factor="{_fmt(factor)}"/>')
        out.append("    </Unit>")
    out.append("  </UnitDefinitions>")
    return out


def _initial_unknowns(spec: ModelSpec) -> list[int]:
    state_vrs = {s for s, _ in spec.states} | {d for _, d in spec.states}
    return [
        i
        for i, v in enumerate(spec.variables)
        if v.initial == "calculated" and (v.causality == "output" or i in state_vrs)
    ]


def _common_header(spec: ModelSpec) -> list[str]:
    return [
        "  <LogCategories>",
        '    <Category name="logEvents" description="mode changes and informational messages"/>',
        '    <Category name="logStatusError" description="errors: bad parameters, non-finite'
        ' inputs, misuse of the API"/>',
        "  </LogCategories>",
        f'  <DefaultExperiment startTime="0.0" stopTime="{_fmt(spec.default_stop_time)}"'
        f' stepSize="{_fmt(spec.default_step)}"/>',
    ]


def _var_attributes(spec: ModelSpec, i: int, v: Variable) -> str:
    attrs = [
        f"name={quoteattr(v.name)}",
        f'valueReference="{i}"',
        f'causality="{v.causality}"',
        f'variability="{v.variability}"',
    ]
    if v.initial is not None:
        attrs.append(f'initial="{v.initial}"')
    elif v.causality == "parameter":
        attrs.append('initial="exact"')
    attrs.append(f"description={quoteattr(v.description)}")
    return " ".join(attrs)


def _range_attributes(v: Variable) -> list[str]:
    """The declared min and max of ``v`` as XML attributes (FMI 2 Real, FMI 3 Float64)."""
    return [f'{k}="{_fmt(x)}"' for k, x in (("min", v.min), ("max", v.max)) if x is not None]


def _c_files(spec: ModelSpec, fmi_version: str) -> list[str]:
    """The C files compiled into the binary (headers are found in sources/)."""
    files = [*spec.sources, *COMMON_SOURCES, LAYER_SOURCE[fmi_version]]
    return [f for f in files if f.endswith(".c")]


def model_description_xml(spec: ModelSpec, fmi_version: str, token: str) -> str:
    """modelDescription.xml of `spec` for FMI 2.0 or 3.0 (ME + CS, one binary)."""
    fmi_version = normalize_version(fmi_version)
    c_files = _c_files(spec, fmi_version)
    head = [
        '<?xml version="1.0" encoding="UTF-8"?>',
    ]
    if fmi_version == "2.0":
        head.append(
            f'<fmiModelDescription fmiVersion="2.0" modelName="{spec.name}" guid="{token}"'
            f" description={quoteattr(spec.description)} generationTool="
            f'"{GENERATION_TOOL}" variableNamingConvention="flat" numberOfEventIndicators="0">'
        )
        files = "".join(f'<File name="{f}"/>' for f in c_files)
        for kind, extra in (
            ("ModelExchange", ""),
            ("CoSimulation", ' canHandleVariableCommunicationStepSize="true"'),
        ):
            head += [
                f'  <{kind} modelIdentifier="{spec.name}"{extra} canGetAndSetFMUstate="true"'
                ' canSerializeFMUstate="true">',
                f"    <SourceFiles>{files}</SourceFiles>",
                f"  </{kind}>",
            ]
        head += _unit_definitions(spec) + _common_header(spec)
        body = ["  <ModelVariables>"]
        for i, v in enumerate(spec.variables):
            real = []
            if v.start is not None:
                real.append(f'start="{_fmt(v.start)}"')
            if v.unit:
                real.append(f'unit="{v.unit}"')
            real += _range_attributes(v)
            if v.derivative:
                real.append(f'derivative="{spec.vr(v.derivative) + 1}"')
            body.append(f"    <ScalarVariable {_var_attributes(spec, i, v)}>")
            body.append(f"      <Real {' '.join(real)}/>")
            body.append("    </ScalarVariable>")
        body.append("  </ModelVariables>")
        outputs = [i for i, v in enumerate(spec.variables) if v.causality == "output"]
        body.append("  <ModelStructure>")
        for tag, indices in (
            ("Outputs", outputs),
            ("Derivatives", [d for _, d in spec.states]),
            ("InitialUnknowns", _initial_unknowns(spec)),
        ):
            if indices:
                body.append(f"    <{tag}>")
                body += [f'      <Unknown index="{i + 1}"/>' for i in indices]
                body.append(f"    </{tag}>")
        body.append("  </ModelStructure>")
    else:
        head.append(
            f'<fmiModelDescription fmiVersion="3.0" modelName="{spec.name}"'
            f' instantiationToken="{token}" description={quoteattr(spec.description)}'
            f' generationTool="{GENERATION_TOOL}" variableNamingConvention="flat">'
        )
        common = ' canGetAndSetFMUState="true" canSerializeFMUState="true"'
        head += [
            f'  <ModelExchange modelIdentifier="{spec.name}"{common}/>',
            f'  <CoSimulation modelIdentifier="{spec.name}"{common}'
            ' canHandleVariableCommunicationStepSize="true"/>',
        ]
        head += _unit_definitions(spec) + _common_header(spec)
        body = ["  <ModelVariables>"]
        for i, v in enumerate(spec.variables):
            attrs = _var_attributes(spec, i, v)
            if v.start is not None:
                attrs += f' start="{_fmt(v.start)}"'
            if v.unit:
                attrs += f' unit="{v.unit}"'
            attrs += "".join(f" {a}" for a in _range_attributes(v))
            if v.derivative:
                attrs += f' derivative="{spec.vr(v.derivative)}"'
            body.append(f"    <Float64 {attrs}/>")
        body.append("  </ModelVariables>")
        body.append("  <ModelStructure>")
        body += [
            f'    <Output valueReference="{i}"/>'
            for i, v in enumerate(spec.variables)
            if v.causality == "output"
        ]
        body += [f'    <ContinuousStateDerivative valueReference="{d}"/>' for _, d in spec.states]
        body += [f'    <InitialUnknown valueReference="{i}"/>' for i in _initial_unknowns(spec)]
        body.append("  </ModelStructure>")
    return "\n".join([*head, *body, "</fmiModelDescription>", ""])


def build_description_xml(spec: ModelSpec) -> str:
    """sources/buildDescription.xml (FMI 3.0) listing the C files of the binary."""
    c_files = _c_files(spec, "3.0")
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        '<fmiBuildDescription fmiVersion="3.0">',
        f'  <BuildConfiguration modelIdentifier="{spec.name}">',
        '    <SourceFileSet language="C99">',
        *(f'      <SourceFile name="{f}"/>' for f in c_files),
        "    </SourceFileSet>",
        "  </BuildConfiguration>",
        "</fmiBuildDescription>",
        "",
    ]
    return "\n".join(lines)


def fmu_path(name: str, fmi_version: str | int, fmu_dir: Path | None = None) -> Path:
    """Where the FMU of model `name` for `fmi_version` lives: fmus/<name>_fmi<2|3>.fmu
    (fmu_dir default: `default_fmu_dir()`)."""
    _check_name(name)
    fmu_dir = default_fmu_dir() if fmu_dir is None else fmu_dir
    return Path(fmu_dir) / f"{name}_fmi{normalize_version(fmi_version)[0]}.fmu"


def stored_hash(path: Path) -> str | None:
    """Source hash recorded inside an FMU, or None if absent, unreadable or the archive is
    unsafe (`archive.inspect_archive`), so that such a file is rebuilt, never used."""
    from analysis.fmu.archive import inspect_archive

    if inspect_archive(path):
        return None
    try:
        with zipfile.ZipFile(path) as zf, zf.open(HASH_MEMBER) as f:
            return f.read(256).decode("ascii", errors="replace").strip()
    except (OSError, KeyError, zipfile.BadZipFile):
        return None


def sha256_file(path: Path) -> str:
    """SHA-256 of a file's bytes (read in 1 MiB chunks)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while chunk := f.read(1 << 20):
            h.update(chunk)
    return h.hexdigest()


def _run(cmd: list[str], what: str) -> str:
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    log = proc.stdout + proc.stderr
    if proc.returncode != 0:
        raise FMUError(f"{what}: `{' '.join(cmd)}` failed (exit {proc.returncode}):\n{log}")
    return log


def build_fmu(
    name: str,
    fmi_version: str | int,
    *,
    fmu_dir: Path | None = None,
    models_dir: Path | None = None,
    force: bool = False,
) -> BuildResult:
    """Build fmus/<name>_fmi<v>.fmu unless an FMU built from the same sources is there.

    Defaults: `models_dir = find_models_dir()`, `fmu_dir = default_fmu_dir(models_dir)`.
    """
    _check_name(name)
    fmi_version = normalize_version(fmi_version)
    models_dir = find_models_dir() if models_dir is None else Path(models_dir)
    fmu_dir = default_fmu_dir(models_dir) if fmu_dir is None else Path(fmu_dir)
    target = fmu_path(name, fmi_version, fmu_dir)
    digest = source_hash(name, fmi_version, models_dir)
    if not force and target.is_file() and stored_hash(target) == digest:
        return BuildResult(target, False, sha256_file(target))
    with _build_lock(Path(fmu_dir) / ".build" / f"{target.stem}.lock"):
        # another process may have built it while this one waited for the lock
        if not force and target.is_file() and stored_hash(target) == digest:
            return BuildResult(target, False, sha256_file(target))
        _build(name, fmi_version, target, digest, models_dir)
    return BuildResult(target, True, sha256_file(target))


@contextlib.contextmanager
def _build_lock(path: Path):
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def _build(name: str, fmi_version: str, target: Path, digest: str, models_dir: Path) -> None:
    """Write the FMU tree under fmus/.build/<stem>/, compile it with cmake, zip it to target."""
    import fmpy
    from fmpy.build import create_cmake_settings
    from fmpy.util import create_zip_archive

    spec = load_model(name, models_dir)
    token = instantiation_token(digest)
    work = target.parent / ".build" / target.stem
    shutil.rmtree(work, ignore_errors=True)
    tree, cmake_dir = work / "fmu", work / "cmake"
    (tree / "sources").mkdir(parents=True)
    (tree / "documentation").mkdir()
    cmake_dir.mkdir()
    for dest, src in _input_files(name, fmi_version, models_dir).items():
        shutil.copyfile(src, tree / "sources" / dest)
    (tree / "sources" / "model_vars.h").write_text(model_vars_header(spec, token))
    (tree / "modelDescription.xml").write_text(model_description_xml(spec, fmi_version, token))
    if fmi_version == "3.0":
        (tree / "sources" / "buildDescription.xml").write_text(build_description_xml(spec))
    (tree / HASH_MEMBER).write_text(digest + "\n")

    what = f"building {target.name}"
    try:
        create_cmake_settings(tree, cmake_dir, configuration="Release", all_warnings=True)
    except Exception as exc:  # fmpy raises plain Exceptions for invalid descriptions
        raise FMUError(f"{what}: fmpy rejected the generated FMU tree: {exc}") from exc

    _run(["cmake", "-S", str(Path(fmpy.__file__).parent / "c-code"), "-B", str(cmake_dir)], what)
    log = _run(["cmake", "--build", str(cmake_dir), "--target", "install"], what)
    if "warning:" in log:
        raise FMUError(f"{what}: the C sources compile with warnings:\n{log}")
    shutil.rmtree(tree / "binaries" / "__pycache__", ignore_errors=True)
    target.parent.mkdir(parents=True, exist_ok=True)
    partial = target.with_suffix(".fmu.part")
    create_zip_archive(partial, tree)
    partial.replace(target)


def build_all(
    names: tuple[str, ...] = MODEL_NAMES,
    fmi_versions: tuple[str, ...] = FMI_VERSIONS,
    *,
    fmu_dir: Path | None = None,
    models_dir: Path | None = None,
    force: bool = False,
) -> list[BuildResult]:
    """Build every (model, FMI version) pair; up-to-date FMUs are left as they are."""
    return [
        build_fmu(name, version, fmu_dir=fmu_dir, models_dir=models_dir, force=force)
        for name in names
        for version in fmi_versions
    ]


def ensure_fmu(
    name: str,
    fmi_version: str | int,
    *,
    fmu_dir: Path | None = None,
    models_dir: Path | None = None,
) -> Path:
    """Path of the FMU of model `name`, built first if missing or out of date (directories as
    in `build_fmu`)."""
    return build_fmu(name, fmi_version, fmu_dir=fmu_dir, models_dir=models_dir).path

"""The PDF design-margin report: gather the data, draw the figures as SVG, typeset with Typst.

``write_report`` checks the output and results paths before any work, certifies the mission
(with the bounds measured in a results file, as ``certify --measured``), draws the figures as
reproducible SVG (:func:`analysis.report.svg.figure_svg`), writes one JSON data file beside a
copy of ``report.typ`` and compiles it with the ``typst`` package (bundled fonts only, the
document date fixed), so that equal inputs and an equal date give byte-identical PDFs. The PDF
is written to a temporary file in the destination folder and moved into place.
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import functools
import json
import multiprocessing as mp
import os
import re
import shutil
import signal
import sys
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

from analysis.certify.certificate import Certificate, certify_mission
from analysis.certify.measured import MeasuredBounds, certify_measured
from analysis.engines.results import SimulationResults, read_results
from analysis.errors import FleetcertError
from analysis.interrupts import deferred
from analysis.missions import Mission, load_mission
from analysis.outputs import check_output_file
from analysis.report.certificate_view import certificate_view
from analysis.report.formatting import format_number

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from analysis.report.flight_evidence import DispersedFlights, Envelopes, NominalFlight

TEMPLATE = "report.typ"


class ReportError(FleetcertError, ValueError):
    """The report cannot be written (an output or results path is unfit, Typst failed)."""


@dataclass(frozen=True)
class ReportRequest:
    """What to report on: the mission, an optional results file, the date and the output."""

    mission: Path
    output: Path
    date: dt.date
    results: Path | None = None
    command: str = ""
    flight: bool = True  # fly the nominal mission (and its dispersions) when no results given
    configs: int = 256
    seed: int = 0
    replay: bool = True  # fly the mission again to check the histories of ``results``


@dataclass
class Section:
    """One figure section of the report (title, a paragraph, tables, figures)."""

    title: str
    text: str = ""
    figures: list[dict[str, str]] = field(default_factory=list)
    tables: list[dict[str, Any]] = field(default_factory=list)


def repository_root(start: Path) -> Path | None:
    """The nearest folder at or above ``start`` holding pyproject.toml or .git, or None."""
    for d in (start, *start.parents):
        if (d / "pyproject.toml").is_file() or (d / ".git").exists():
            return d
    return None


def safe_name(name: str) -> str:
    """A mission name usable as a file name."""
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("._") or "mission"


def default_output(mission_file: Path, mission_name: str, cwd: Path | None = None) -> Path:
    """``reports/<name>.pdf`` in the mission's repository root, else in the current folder."""
    root = repository_root(mission_file.resolve().parent) or (cwd or Path.cwd())
    return root / "reports" / f"{safe_name(mission_name)}.pdf"


def check_output(path: Path, create_parent: bool = False) -> Path:
    """The output path, or a ReportError saying why it cannot be written (before any work)."""
    if path.suffix.lower() != ".pdf":
        raise ReportError(f"-o {path}: the report is a PDF; give a file name ending in .pdf")
    if path.is_dir():
        raise ReportError(f"-o {path}: is a folder; give a file name ending in .pdf")
    parent = path.parent
    if create_parent and not parent.exists():
        try:
            parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ReportError(f"cannot create the report folder {parent}: {exc}") from exc
    try:
        check_output_file("-o", path, ())
    except FleetcertError as exc:
        raise ReportError(str(exc)) from None
    return path


def check_results(path: Path) -> SimulationResults:
    """Read a results file, or a ReportError naming it (before any other work)."""
    if not path.is_file():
        raise ReportError(
            f"--results {path}: no such file; `fleetcert simulate MISSION -o {path}` flies the"
            " mission and writes it (or leave --results out)"
        )
    try:
        return read_results(path)
    except FleetcertError as exc:
        raise ReportError(f"--results {path}: {exc}") from exc


@dataclass
class Evidence:
    """The certificate and what it was computed from."""

    mission: Mission  # with measured bounds when there are results
    certificate: Certificate
    measured: MeasuredBounds | None
    results: SimulationResults | None
    paper: Certificate | None = None  # the certificate on paper, when ``certificate`` is flown
    nominal: NominalFlight | None = None  # the flight the report flew itself
    dispersed: DispersedFlights | None = None
    envelopes: Envelopes | None = None
    closest: tuple[int, SimulationResults] | None = None  # dispersed flight nearest a bound


NO_REPLAY = "--no-replay: its histories were checked, not flown again"
SELF_FLOWN = "flown by this report"


def certify(
    original: Mission, results_path: Path | None, label: str | None = None, skip_replay: str = ""
) -> Evidence:
    """The certificate exactly as ``fleetcert certify [--measured RESULTS] --json`` gives it;
    ``label`` names the results in its notes (a flight the report flew itself), and
    ``skip_replay`` says why the flight is not replayed (as in ``read_measured``)."""
    if results_path is None:
        return Evidence(original, certify_mission(original), None, None)
    mission, cert, measured = certify_measured(
        original, results_path, label=label, skip_replay=skip_replay
    )
    return Evidence(mission, cert, measured, read_results(results_path))


def evidence(req: ReportRequest, mission: Mission, folder: Path) -> Evidence:
    """The certificate on paper and, unless ``req.flight`` is False or results are given, the
    nominal flight (into ``folder``) with the certificate of its measured bounds, and the
    dispersed flights of [dispersions]."""
    from analysis.report.flight_evidence import (
        closest,
        envelopes,
        fly_configuration,
        fly_dispersions,
        fly_nominal,
        histories_sha256,
    )

    nominal = None
    results = req.results
    if results is None and req.flight:
        nominal = fly_nominal(mission, folder)
        results = nominal.path
    # the flight's temporary folder is no part of the document: it is named by its file
    if nominal is not None:
        ev = certify(mission, results, nominal.path.name, SELF_FLOWN)
    else:
        ev = certify(mission, results, None, "" if req.replay else NO_REPLAY)
    if results is not None:
        ev.paper = certify_mission(mission)
    if nominal is not None and ev.results is not None:
        ev.nominal = dataclasses.replace(nominal, histories_sha256=histories_sha256(ev.results))
    ev.envelopes = envelopes(mission, ev.paper or ev.certificate)
    if req.flight and mission.dispersions is not None and mission.simulation is not None:
        ev.dispersed = fly_dispersions(mission, req.configs, req.seed)
        k = closest(ev.dispersed, ev.envelopes)
        flown = fly_configuration(mission, req.configs, req.seed, k, folder)
        ev.closest = (k, read_results(flown))
    return ev


def flown_rows(ev: Evidence) -> list[tuple[str, str]]:
    """Traceability rows of the flights: the replay of a given results file, and the flights
    the report flew itself (their histories' sha256)."""
    rows = []
    if ev.measured is not None and ev.nominal is None:
        rows.append(("replay of the results", ev.measured.replay.describe()))
    if ev.nominal is not None:
        rows.append((f"nominal flight ({ev.nominal.engine} engine, {ev.nominal.models}; "
                     "histories)", ev.nominal.histories_sha256))  # fmt: skip
    if ev.dispersed is not None:
        d = ev.dispersed
        rows.append((f"{d.count} dispersed configurations (batch engine, seed {d.seed})",
                     "drawn from [dispersions] of the mission"))  # fmt: skip
    return rows


def evidence_line(req: ReportRequest, ev: Evidence) -> str:
    """What the report's evidence is, for the front page."""
    if req.results is not None:
        line = "certificate and flight " + req.results.name
        return line if ev.measured is None else f"{line}, which {ev.measured.replay.describe()}"
    if ev.nominal is None:
        return "certificate only (fleetcert report --no-flight)"
    n = ev.nominal
    line = (f"certificate on paper; the nominal flight ({n.engine} engine, {n.models}; "
            f"histories sha256 {n.histories_sha256[:16]})")  # fmt: skip
    if ev.dispersed is not None:
        d = ev.dispersed
        line += f"; {d.count} dispersed configurations (batch engine, --seed {d.seed})"
    return line


def quantity_groups(cert: Certificate) -> list[dict[str, Any]]:
    """The certified quantities by section, labelled as in the text table of ``fleetcert
    certify``; an admissible bound that admits nothing reads "none" as there."""
    groups: dict[str, list[dict[str, str]]] = {}
    for q in cert.quantities.values():
        value = f"none (no {q.admissible_for} > 0)" if q.admits_nothing else format_number(q.value)
        groups.setdefault(q.section, []).append(
            {"label": q.label, "value": value, "unit": q.unit, "equation": q.equation}
        )
    return [{"section": s, "rows": rows} for s, rows in groups.items()]


def fleet_line(mission: Mission) -> str:
    """``3 vehicles: uav1 (leader), uav2, uav3``."""
    parts = []
    for v in mission.vehicles:
        tags = [t for t, on in (("leader", v.leader), ("virtual", v.virtual)) if on]
        if v.model != "builtin":
            tags.append(f"FMU {Path(v.model).name}")  # the name: no machine-dependent path
        parts.append(v.name + (f" ({', '.join(tags)})" if tags else ""))
    return f"{mission.n} vehicle{'s' if mission.n != 1 else ''}: " + ", ".join(parts)


#: stores a matplotlib Figure under a name and returns the file the template includes
AddFigure = Callable[["Figure", str], str]


@dataclass(frozen=True)
class SectionBuilder:
    """Draws figure sections. ``mission_only`` builders read the mission alone, ``draw(mission,
    add)``, and are drawn each in a process of its own while the mission is certified; the
    others read the evidence, ``draw(evidence, add)``."""

    draw: Callable[[Any, AddFigure], Sequence[Section]]
    mission_only: bool = False


#: the sections of one builder and its figures (file -> SVG text)
Drawn = tuple[list[Section], dict[str, str]]


def draw_sections(builder: SectionBuilder, subject: Any, index: int) -> Drawn:
    """Run one builder on its mission or evidence, then write its figures as SVG; figure files
    are named after ``index``."""
    figures: dict[str, Figure] = {}

    def add(fig: Figure, name: str) -> str:
        file = f"fig/{index:02d}-{len(figures):02d}-{safe_name(name)}.svg"
        figures[file] = fig
        return file

    sections = list(builder.draw(subject, add))
    return sections, figure_svgs(figures)


def figure_svgs(figures: dict[str, Figure]) -> dict[str, str]:
    """Each figure as SVG text (:func:`analysis.report.svg.figure_svg`), the second half written
    aside (:class:`Aside`) while this process writes the first."""
    from analysis.report.svg import figure_svg

    files = list(figures)
    if len(files) < 2:
        return {f: figure_svg(figures[f]) for f in files}
    half = len(files) // 2
    aside = Aside(lambda: {f: figure_svg(figures[f]) for f in files[half:]})
    try:
        svgs = {f: figure_svg(figures[f]) for f in files[:half]}
        svgs |= aside.result()
    finally:
        aside.close()
    return {f: svgs[f] for f in files}


class Aside:
    """``fn()`` run in a forked process (on Linux with more than one core, from a process that is
    not itself aside; fork is unsafe with macOS system libraries), else at ``result()``;
    ``result()`` returns its value or raises its exception."""

    def __init__(self, fn: Callable[[], Any]) -> None:
        self._fn = fn
        self._process: Any = None
        self._received = False
        forks = sys.platform.startswith("linux") and (os.cpu_count() or 1) > 1
        if forks and not mp.current_process().daemon:
            ctx = mp.get_context("fork")
            self._recv, send = ctx.Pipe(duplex=False)
            self._process = ctx.Process(target=self._child, args=(send,), daemon=True)
            with deferred():  # the child starts with a handler that only records a Ctrl-C
                self._process.start()
            send.close()

    def _child(self, send: Any) -> None:
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's, which stops it
        try:
            out = (True, self._fn())
        except BaseException as exc:  # handed to the parent, which raises it
            out = (False, exc)
        send.send(out)

    def result(self) -> Any:
        if self._process is None:
            return self._fn()
        try:
            ok, value = self._recv.recv()
            self._received = True
        except EOFError:
            raise ReportError("drawing the figures failed: the drawing process ended") from None
        finally:
            self.close()
        if not ok:
            raise value
        return value

    def close(self) -> None:
        """Wait for a process that has sent its result; stop one that has not (an error in the
        caller); release the pipe."""
        if self._process is not None:
            if not self._received and self._process.is_alive():
                self._process.kill()
            self._process.join()
            self._recv.close()


def dispersion_summary(ev: Evidence) -> dict[str, Any] | None:
    """How many dispersed configurations stayed inside every certified envelope (front page)."""
    if ev.dispersed is None or ev.envelopes is None:
        return None
    from analysis.report.flight_evidence import outside

    left = [(k, outside(run, ev.envelopes)) for k, run in enumerate(ev.dispersed.per_config)]
    left = [(k, why) for k, why in left if why]
    return {
        "count": ev.dispersed.count,
        "seed": ev.dispersed.seed,
        "inside": ev.dispersed.count - len(left),
        "route": ev.envelopes.route,
        "left": [{"index": k, "why": "; ".join(why)} for k, why in left[:8]],
        "more": max(0, len(left) - 8),
    }


def build_data(req: ReportRequest, ev: Evidence, sections: Sequence[Section],
               trace: dict[str, Any]) -> dict[str, Any]:  # fmt: skip
    """The one data object the template reads."""
    m = ev.mission
    return {
        "meta": {
            "mission": m.info.name,
            "description": m.info.description or "",
            "mission_file": req.mission.name,
            "fleet": fleet_line(m),
            "date": {
                "year": req.date.year,
                "month": req.date.month,
                "day": req.date.day,
                "iso": req.date.isoformat(),
            },  # fmt: skip
            "tool_version": trace["tool_version"],
            "report_id": trace["report_id"],
            "evidence": evidence_line(req, ev),
            "certify_flags": (
                f" --measured {req.results.name}"
                if req.results
                else (" --measured nominal.npz" if ev.nominal is not None else "")
            ),
        },
        "certificate": certificate_view(ev.certificate),
        "paper": certificate_view(ev.paper) if ev.paper is not None else None,
        "dispersed": dispersion_summary(ev),
        "quantities": quantity_groups(ev.certificate),
        "sections": [
            {"title": s.title, "text": s.text, "figures": s.figures, "tables": s.tables}
            for s in sections
        ],
        "traceability": trace,
    }


def compile_pdf(data: dict[str, Any], svgs: dict[str, str], date: dt.date) -> bytes:
    """Typeset ``report.typ`` with ``data`` and the SVG figures (bundled fonts, fixed date)."""
    import typst

    with tempfile.TemporaryDirectory(prefix="fleetcert-report-") as tmp:
        root = Path(tmp)
        with resources.as_file(resources.files("analysis.report") / TEMPLATE) as tpl:
            shutil.copyfile(tpl, root / TEMPLATE)
        (root / "fig").mkdir()
        for name, svg in svgs.items():
            (root / name).write_text(svg, encoding="utf-8")
        (root / "data.json").write_text(
            json.dumps(data, indent=1, ensure_ascii=False, allow_nan=False), encoding="utf-8"
        )
        stamp = int(dt.datetime(date.year, date.month, date.day, tzinfo=dt.UTC).timestamp())
        try:
            return typst.compile(
                str(root / TEMPLATE),
                root=str(root),
                sys_inputs={"data": "data.json"},
                ignore_system_fonts=True,
                timestamp=stamp,
            )
        except Exception as exc:  # typst raises its own error types with the diagnostics
            raise ReportError(f"typesetting the report failed: {exc}") from exc


def write_atomically(path: Path, content: bytes) -> None:
    """Write to a temporary file in the destination folder, then move it into place."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}-", suffix=".pdf.part", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(content)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def build_report(req: ReportRequest, builders: Sequence[SectionBuilder] = ()) -> bytes:
    """The PDF bytes of the report of ``req`` (certificate, figure sections, traceability).

    Each mission-only section is drawn in a process of its own while the mission is certified
    and the sections that read the certificate are drawn."""
    from analysis.report.traceability import traceability

    if req.results is not None:
        check_results(req.results)
    mission = load_mission(req.mission)
    asides = {
        i: Aside(functools.partial(draw_sections, b, mission, i))
        for i, b in enumerate(builders)
        if b.mission_only
    }
    try:
        with tempfile.TemporaryDirectory(prefix="fleetcert-flight-") as tmp:
            ev = evidence(req, mission, Path(tmp))
            drawn = {i: draw_sections(b, ev, i) for i, b in enumerate(builders)
                     if not b.mission_only}  # fmt: skip
        drawn |= {i: aside.result() for i, aside in asides.items()}
    finally:
        for aside in asides.values():
            aside.close()
    sections: list[Section] = []
    svgs: dict[str, str] = {}
    for i in range(len(builders)):
        sections += drawn[i][0]
        svgs |= drawn[i][1]
    trace = traceability(req, mission, flown_rows(ev))
    return compile_pdf(build_data(req, ev, sections, trace), svgs, req.date)


def write_report(req: ReportRequest, builders: Sequence[SectionBuilder] | None = None) -> Path:
    """Build the report and write it to ``req.output`` atomically; returns the path."""
    if builders is None:
        from analysis.report.sections import SECTIONS

        builders = SECTIONS
    pdf = build_report(req, builders)
    write_atomically(req.output, pdf)
    return req.output

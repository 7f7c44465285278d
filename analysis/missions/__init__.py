"""Mission files (TOML): schema, defaults, loading and validation.

A mission file describes one time-critical cooperative mission (Chapter 2): the vehicles with
their paths, desired speed profiles and bounds (2.3)/(2.12), the communication network (2.14),
the gains of the path-following (3.1)-(3.2) and coordination (4.2)-(4.4) laws, the design
constants of Theorems 1-2, the quantizer of Chapter 5, the autopilot bounds (2.15)/(2.17) and
simulation settings.

The schema is data: ``SCHEMA`` maps each table to its keys (type, dimension, default, range,
documentation); ``DEFAULTS`` maps ``"table.key"`` to the default used when a key is absent. The
loader and ``docs/mission-format.md`` (``python -m analysis.missions --markdown``) are both
generated from them. Every table has one dataclass and one reader routine; unknown keys are
errors. All problems found are collected and raised as one ``MissionError`` whose message has one
line per problem, each naming the file, the key path (indices count from 1, as the thesis counts
vehicles) and what was expected.

Modules: ``schema`` (``Key``, ``SCHEMA``, ``DEFAULTS`` and the generated documentation),
``model`` (the frozen dataclasses, ``Mission``), ``reading`` (``read_toml``, ``parse_mission``,
``load_mission``) and ``building`` (``build_path``, ``build_profile``, ``build_mission``); all
public names are importable from ``analysis.missions``.
"""

from analysis.missions.building import COVER_RTOL as COVER_RTOL
from analysis.missions.building import build_mission, build_path, build_profile
from analysis.missions.model import (
    Approach,
    Autopilot,
    BoundarySpec,
    Coordination,
    Design,
    Dispersions,
    Dropout,
    Gains,
    InitialState,
    Limits,
    Mission,
    MissionInfo,
    Network,
    PathSpec,
    Planning,
    Quantizer,
    Schedule,
    Segment,
    Simulation,
    SpeedSpec,
    Vehicle,
)
from analysis.missions.model import Vec3 as Vec3
from analysis.missions.reading import INVALID as INVALID
from analysis.missions.reading import load_mission, parse_mission, read_toml
from analysis.missions.schema import DEFAULTS, SCHEMA, Key, schema_markdown
from analysis.missions.schema import DOCS_MARKER as DOCS_MARKER
from analysis.missions.schema import MAX_ITEMS as MAX_ITEMS
from analysis.missions.schema import MAX_MAGNITUDE as MAX_MAGNITUDE
from analysis.missions.schema import REQUIRED as REQUIRED
from analysis.missions.schema import TOP_LEVEL as TOP_LEVEL
from analysis.missions.schema import update_docs as update_docs

__all__ = [
    "DEFAULTS",
    "SCHEMA",
    "Approach",
    "Autopilot",
    "BoundarySpec",
    "Coordination",
    "Design",
    "Dispersions",
    "Dropout",
    "Gains",
    "InitialState",
    "Key",
    "Limits",
    "Mission",
    "MissionInfo",
    "Network",
    "PathSpec",
    "Planning",
    "Quantizer",
    "Schedule",
    "Segment",
    "Simulation",
    "SpeedSpec",
    "Vehicle",
    "build_mission",
    "build_path",
    "build_profile",
    "load_mission",
    "parse_mission",
    "read_toml",
    "schema_markdown",
]

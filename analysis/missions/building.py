"""Building the ``analysis.paths.Path`` and ``analysis.timing.SpeedProfile`` objects of a
validated mission."""

from __future__ import annotations

from dataclasses import asdict
from typing import Any

from analysis.errors import MissionError
from analysis.missions.model import (
    ArrivalSpeed,
    BezierChainPath,
    BezierPath,
    ConstantSpeed,
    CsvPath,
    Mission,
    PathSpec,
    PiecewiseLinearSpeed,
    Segment,
    SpeedSpec,
    Vehicle,
    WaypointsPath,
)
from analysis.missions.schema import MAX_PATH_LENGTH


def _segment_dict(segment: Segment) -> dict[str, float | str]:
    """The segment in the form taken by ``analysis.paths.path_from_segments``."""
    return {k: v for k, v in asdict(segment).items() if v is not None}


def build_path(spec: PathSpec, name: str) -> Any:
    """The ``analysis.paths.Path`` described by ``spec``."""
    from analysis import paths

    if isinstance(spec, WaypointsPath):
        return paths.path_from_waypoints(spec.points, name=name)
    if isinstance(spec, BezierPath):
        return paths.path_from_bezier(spec.control_points, name=name)
    if isinstance(spec, BezierChainPath):
        return paths.path_from_bezier([list(c) for c in spec.pieces], name=name)
    if isinstance(spec, CsvPath):
        return paths.path_from_csv(spec.file, name=name)
    return paths.path_from_segments(
        spec.start, spec.heading, spec.gamma, [_segment_dict(s) for s in spec.segments], name=name
    )


COVER_RTOL = 1e-6
"""Relative tolerance on int v_d = ell_f ((2.4)/(2.5)) and on the arrival time of a profile."""


def build_profile(spec: SpeedSpec, ell_f: float, arrival_time: float) -> Any:
    """The ``analysis.timing.SpeedProfile`` described by ``spec`` for a path of length ell_f
    flown in ``arrival_time`` = t_di*; raises ValueError when the profile does not cover ell_f
    by t_di* (the relation ell_f = int_0^{t_d*} v_d of Sec. 2.2.1)."""
    from analysis import timing

    if isinstance(spec, ConstantSpeed):
        t_f = ell_f / spec.speed
        if abs(t_f - arrival_time) > 1e-3 * arrival_time:
            raise ValueError(
                f"a constant {spec.speed:g} m/s flies the {ell_f:.1f} m path in {t_f:.3f} s, but "
                f"the arrival time is {arrival_time:g} s (set mission.t_d_final = {t_f:.3f} or "
                f"speed = {ell_f / arrival_time:.4f})"
            )
        return timing.SpeedProfile.constant(spec.speed, t_final=t_f)
    if isinstance(spec, ArrivalSpeed):
        return timing.profile_for_arrival(
            ell_f,
            arrival_time,
            spec.final_speed,
            transition=spec.transition,
            v_initial=spec.initial_speed,
            initial_transition=spec.initial_transition if spec.initial_speed else 0.0,
            continuity=spec.continuity,
        )
    if isinstance(spec, PiecewiseLinearSpeed):
        profile = timing.SpeedProfile.piecewise_linear(spec.times, spec.speeds)
    else:
        profile = timing.SpeedProfile.smoothstep(spec.times, spec.speeds, spec.continuity)
    if abs(profile.t_final - arrival_time) > COVER_RTOL * arrival_time:
        raise ValueError(
            f"the last breakpoint is t_d = {profile.t_final:g} s, expected the "
            f"arrival time {arrival_time:g} s"
        )
    if abs(profile.distance - ell_f) > COVER_RTOL * ell_f:
        raise ValueError(
            f"the profile covers int v_d = {profile.distance:.3f} m, but the path is "
            f"ell_f = {ell_f:.3f} m long (Sec. 2.2.1 requires them equal)"
        )
    return profile


def build_mission(mission: Mission) -> Mission:
    """A copy of ``mission`` with ``paths`` and ``profiles`` built; failures are MissionErrors."""
    from analysis.errors import PathError

    problems: list[str] = []
    built_paths: list[Any] = []
    profiles: list[Any] = []
    for v in mission.vehicles:
        w = f"{mission.file}: vehicles[{v.index + 1}]"
        if v.path is None or v.speed is None:
            raise MissionError(
                f"{w}.{'path' if v.path is None else 'speed'}: missing: this is a planning "
                "goal file ([vehicles.boundary] instead of paths); run `fleetcert plan "
                f"{mission.file} -o planned.toml` first and use the planned mission"
            )
        try:
            path = build_path(v.path, v.name)
        except (PathError, ValueError) as exc:
            problems.append(f"{w}.path: {exc}")
            built_paths.append(None)
            profiles.append(None)
            continue
        built_paths.append(path)
        if path.length > MAX_PATH_LENGTH:
            problems.append(_too_long(f"{w}.path", path.length))
            profiles.append(None)
            continue
        try:
            profiles.append(build_profile(v.speed, path.length, v.arrival_time))
        except ValueError as exc:
            problems.append(f"{w}.speed: {exc}{_arrival_speed_hint(v, path.length)}")
            profiles.append(None)
    approach_path = None
    if mission.approach is not None:
        try:
            approach_path = build_path(mission.approach.path, "approach")
        except (PathError, ValueError) as exc:
            problems.append(f"{mission.file}: approach.path: {exc}")
        else:
            if approach_path.length > MAX_PATH_LENGTH:
                problems.append(_too_long(f"{mission.file}: approach.path", approach_path.length))
    if problems:
        raise MissionError.from_problems(problems)
    return _replace(
        mission, paths=tuple(built_paths), profiles=tuple(profiles), approach_path=approach_path
    )


def _too_long(where: str, length: float) -> str:
    return f"{where}: {length:.6g} m long, longer than the {MAX_PATH_LENGTH:g} m accepted"


def _arrival_speed_hint(vehicle: Vehicle, ell_f: float) -> str:
    """Why no profile can exist when ell_f / t_d* lies outside [vd_min, vd_max] (Sec. 2.2.1),
    else ""."""
    lim, t = vehicle.limits, vehicle.arrival_time
    v = ell_f / t
    if lim.vd_min <= v <= lim.vd_max:
        return ""
    return (
        f"; arriving at t_d* = {t:g} s needs the mean desired speed ell_f/t_d* = {v:.4g} m/s over "
        f"the {ell_f:.1f} m path, outside [vd_min, vd_max] = [{lim.vd_min:g}, {lim.vd_max:g}] "
        f"m/s (arrival window [{ell_f / lim.vd_max:.4g}, {ell_f / lim.vd_min:.4g}] s)"
    )


def _replace(mission: Mission, **changes: Any) -> Mission:
    from dataclasses import replace

    return replace(mission, **changes)

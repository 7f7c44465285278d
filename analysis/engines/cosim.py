"""The FMU co-simulation master's plants: one FMU instance per flying vehicle, stepped at the
communication step dt with the commands held over it (FMI 2.0 / 3.0 Co-Simulation via fmpy;
an FMU that offers Model Exchange only is integrated between the ticks by fmpy's CVode solver,
in the isolated runner: :mod:`analysis.fmu.model_exchange`).

A vehicle with [vehicles.adapter] flies through the command adapters of
:mod:`analysis.engines.adapters` (body rates, airspeed through a wind estimate, {W} built from
the ground velocity; Secs. 3.2 and 4.3) over the FMU's raw interface, always isolated.

FMUs that fleetcert built from models/ (the built-in ``UAV``, its source hash checked by
``ensure_fmu``) run in this process; any other FMU runs in the isolated runner, one worker per
FMU file hosting all the vehicles that fly it, one message per worker per tick. ``isolate``
overrides the choice either way.
"""

from __future__ import annotations

import ctypes
import difflib
import math
import shutil
import time
import warnings
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from analysis.engines.adapters import SecondaryLoop, VendorAdapter
from analysis.engines.batch import plant_parameters
from analysis.engines.fleet import Fleet
from analysis.engines.native import (
    POLLIN,
    address,
    fmi2_do_step,
    fmi2_real_array,
    monotonic,
    poll,
    transfer,
)
from analysis.errors import FMUError, MissionError
from analysis.fmu.build import ensure_fmu
from analysis.fmu.description import (
    ATTITUDE_MATRIX,
    ATTITUDE_QUATERNION,
    convention_interface,
    find_variable,
    parameter_problem,
    unit_conversion,
)
from analysis.fmu.host import FMUInstances
from analysis.fmu.protocol import ISOLATED_INPUT, ISOLATED_OUTPUT, ISOLATED_REPLY, ISOLATED_SEND
from analysis.fmu.variables import check_value, fmi_type, is_fmi3
from analysis.kernels import kernel

Array = NDArray[np.float64]


_FMI2_STATUS = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")


def _checked(status: int, function: str) -> None:
    """Raise on an FMI 2.0 status worse than Warning (FMI 2.0.4 Sec. 2.1.3)."""
    if status > 1:
        name = _FMI2_STATUS[status] if status < len(_FMI2_STATUS) else str(status)
        raise FMUError(f"{function} returned fmi2{name}")


class InProcessInstances:
    """``count`` instances of a trusted FMU in this process, with the interface of
    :class:`analysis.fmu.host.FMUInstances` ((count, n) SI arrays in and out)."""

    def __init__(self, path: str | Path, count: int, mapping: Mapping | None = None) -> None:
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave
        from fmpy.fmi3 import FMU3Slave

        self.path = Path(path)
        self.name = self.path.name
        md = read_model_description(str(self.path))
        if md.coSimulation is None:
            raise FMUError(
                f"FMU {self.name} offers Model Exchange only; it is integrated in the isolated "
                "runner (run without --no-isolate)"
            )
        self.model_description = md
        iface, problems = convention_interface(md, mapping)
        if iface is None:
            raise FMUError(f"FMU {self.name}: " + "; ".join(problems))
        self.interface = iface
        self.input_names = iface.input_names
        self.output_names = iface.output_names
        self._by_name = {v.name: v for v in md.modelVariables}
        plain = ("Real", "Float64")
        by_name = self._by_name
        typed = [s.name for s in (*iface.inputs, *iface.outputs)
                 if s.element is not None or by_name[s.variable].type not in plain]  # fmt: skip
        if typed:
            raise FMUError(
                f"FMU {self.name}: {', '.join(typed)} are wired to array elements or Float32 "
                "variables, which only the isolated runner exchanges (run without --no-isolate)"
            )
        self._folder = extract(str(self.path))
        cls = FMU3Slave if is_fmi3(md) else FMU2Slave
        self._fmi3 = cls is FMU3Slave
        self._units = [
            cls(
                guid=md.guid,
                unzipDirectory=self._folder,
                modelIdentifier=md.coSimulation.modelIdentifier,
                instanceName=f"{self.path.stem}_{k}",
            )
            for k in range(count)
        ]
        self.count = count
        self._in_vr = [s.value_reference for s in iface.inputs]
        self._out_vr = [s.value_reference for s in iface.outputs]
        self._in_f = np.array([s.factor for s in iface.inputs])
        self._in_o = np.array([s.offset for s in iface.inputs])
        self._out_f = np.array([s.factor for s in iface.outputs])
        self._out_o = np.array([s.offset for s in iface.outputs])
        self._live: list[Any] = []
        # FMI 2.0 calls made directly on preallocated ctypes buffers (one tick: 3 calls each)
        self._c_in_vr = (ctypes.c_uint * len(self._in_vr))(*self._in_vr)
        self._c_out_vr = (ctypes.c_uint * len(self._out_vr))(*self._out_vr)
        self._in_buf = np.zeros(len(self._in_vr))
        self._out_buf = np.zeros(len(self._out_vr))
        self._c_in = self._in_buf.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        self._c_out = self._out_buf.ctypes.data_as(ctypes.POINTER(ctypes.c_double))

    def compiled(self) -> tuple | None:
        """The instances as :func:`step_fmi2` calls them (FMI 2.0 only; after
        :meth:`instantiate`): the addresses of fmi2SetReal, fmi2DoStep, fmi2GetReal and of the
        instances, value references, buffers and unit conversions."""
        if self._fmi3 or len(self._live) != self.count:
            return None
        lib = self._units[0].dll
        fns = [address(getattr(lib, f)) for f in ("fmi2SetReal", "fmi2DoStep", "fmi2GetReal")]
        comps = [int(fmu.component or 0) for fmu in self._units]
        return (np.array(fns, dtype=np.intp), np.array(comps, dtype=np.intp),
                np.array(self._in_vr, dtype=np.uint32), np.array(self._out_vr, dtype=np.uint32),
                np.zeros(len(self._in_vr)), np.zeros((self.count, len(self._out_vr))),
                self._in_f, self._in_o, self._out_f, self._out_o)  # fmt: skip

    def compiled_error(self, err: int, k: int, what: int, t: float) -> FMUError:
        """The error :func:`step_fmi2` reported as (code, instance, status or output)."""
        if err == _NOT_FINITE:
            return FMUError(f"FMU {self.name} instance {k}: output {self.output_names[what]!r} "
                            f"at t = {t + 0:.9g} s is not finite")  # fmt: skip
        function = ("fmi2SetReal", "fmi2DoStep", "fmi2GetReal")[err - 1]
        name = _FMI2_STATUS[what] if 0 <= what < len(_FMI2_STATUS) else str(what)
        return FMUError(f"FMU {self.name} instance {k}: at t = {t:.9g} s: {function} returned "
                        f"fmi2{name}")  # fmt: skip

    def _get(self, fmu: Any) -> Any:
        if self._fmi3:
            return fmu.getFloat64(self._out_vr)
        _checked(fmu.dll.fmi2GetReal(fmu.component, self._c_out_vr, len(self._out_vr),
                                     self._c_out), "fmi2GetReal")  # fmt: skip
        return self._out_buf

    def instantiate(
        self, start_time: float = 0.0, parameters: Sequence[Mapping[str, float]] | None = None
    ) -> Array:
        out = np.empty((self.count, len(self._out_vr)))
        for k, fmu in enumerate(self._units):
            fmu.instantiate()
            self._live.append(fmu)
            if self._fmi3:
                fmu.enterInitializationMode(startTime=start_time)
            else:
                fmu.setupExperiment(startTime=start_time)
            for name, value in (parameters[k] if parameters else {}).items():
                variable = self._by_name[name]
                kind = fmi_type(variable, self._fmi3)  # a numeric type (setup_problems)
                setter = getattr(fmu, f"set{kind.function}" if kind else "setReal")
                number = check_value(value, kind, name) if kind else float(value)
                setter([int(variable.valueReference)], [bool(number) if kind and kind.boolean
                                                       else number])  # fmt: skip
            if not self._fmi3:
                fmu.enterInitializationMode()
            fmu.exitInitializationMode()
            out[k] = self._get(fmu)
        return self._outputs(out, start_time)

    def _outputs(self, y: Array, t: float) -> Array:
        y = self._out_f * y + self._out_o
        if not np.isfinite(y).all():
            k, j = np.argwhere(~np.isfinite(y))[0]
            raise FMUError(
                f"FMU {self.name} instance {k}: output {self.output_names[j]!r} = {y[k, j]!r} "
                f"at t = {t:.9g} s is not finite"
            )
        return y

    def step_array(self, t: float, dt: float, inputs: Array) -> Array:
        u = (inputs - self._in_o) / self._in_f
        out = np.empty((self.count, len(self._out_vr)))
        for k, fmu in enumerate(self._units):
            try:
                if self._fmi3:
                    fmu.setFloat64(self._in_vr, list(u[k]))
                    fmu.doStep(currentCommunicationPoint=t, communicationStepSize=dt)
                else:
                    self._in_buf[:] = u[k]
                    # the library's own functions (argument types set by fmpy), without fmpy's
                    # per-call Python wrapper: its cost is most of a tick
                    lib, c = fmu.dll, fmu.component
                    _checked(lib.fmi2SetReal(c, self._c_in_vr, len(self._in_vr), self._c_in),
                             "fmi2SetReal")  # fmt: skip
                    _checked(lib.fmi2DoStep(c, t, dt, 1), "fmi2DoStep")
            except Exception as exc:  # fmpy raises FMICallException on Error/Fatal/Discard
                raise FMUError(f"FMU {self.name} instance {k}: at t = {t:.9g} s: {exc}") from None
            out[k] = self._get(fmu)
        return self._outputs(out, t + dt)

    def close(self) -> None:
        for fmu in self._live:
            try:
                fmu.terminate()
                fmu.freeInstance()
            except Exception:  # noqa: BLE001 - a failed FMU may refuse to terminate
                pass
        self._live = []
        shutil.rmtree(self._folder, ignore_errors=True)


_ADAPTER_SIGNALS = frozenset(
    ("wind_n", "wind_e", "wind_d", "alpha", "beta", "wind_out_n", "wind_out_e", "wind_out_d")
)
"""Mapping names only the adapters of [vehicles.adapter] use (analysis/engines/adapters.py)."""
_INITIAL_UNITS = {"x0": "m", "y0": "m", "z0": "m", "psi0": "rad", "gamma0": "rad", "v0": "m/s"}
"""Initial-state parameters of the project's FMU convention (models/README.md), SI units."""


def convention_mapping(
    mapping: Iterable[tuple[str, str, str | None]],
) -> dict[str, tuple[str, str | None]]:
    """The interface-convention entries {name: (variable, unit)} of a [vehicles.mapping]: without
    the initial-state parameters and the signals only the adapters use."""
    return {
        name: (var, unit)
        for name, var, unit in mapping
        if name not in _INITIAL_UNITS and name not in _ADAPTER_SIGNALS
    }


def _initial_parameters(
    md: Any,
    ini: Mapping[str, float],
    extra: Mapping[str, float],
    mapping: Mapping[str, tuple[str, str | None]],
) -> tuple[dict[str, float], list[str]]:
    """Initial-state parameters for the FMU (by its own names and units), and those missing.

    The convention's x0, y0, z0, psi0, gamma0, v0 or the variables the vehicle's
    [vehicles.mapping] names for them; SI values are converted to the declared unit.
    """
    by_name = {v.name: v for v in md.modelVariables}
    si = {"x0": ini["x"], "y0": ini["y"], "z0": ini["z"], "psi0": ini["heading"],
          "gamma0": ini["gamma"], "v0": ini["speed"]}  # fmt: skip
    params: dict[str, float] = {}
    missing = []
    for key, value in si.items():
        variable, unit = mapping.get(key, (key, None))
        v = by_name.get(variable)
        if v is None or v.causality != "parameter":
            missing.append(key)
            continue
        declared = v.unit or (v.declaredType.unit if v.declaredType is not None else None)
        f, o = unit_conversion(declared or unit, _INITIAL_UNITS[key], md.unitDefinitions,
                               f"parameter {key!r} (FMU variable {variable!r})")  # fmt: skip
        params[variable] = (value - o) / f
    params.update({k: x for k, x in extra.items() if k in by_name})
    return params, missing


_INITIAL_FIELDS = {"x0": "position", "y0": "position", "z0": "position", "psi0": "heading",
                   "gamma0": "flight_path_angle", "v0": "speed"}  # fmt: skip
"""The [vehicles.initial] key each initial-state parameter comes from."""


def _unknown_variable(fmu: str, variable: str, names: Sequence[str]) -> str:
    close = difflib.get_close_matches(variable, names, n=3)
    hint = f" (close names: {', '.join(map(repr, close))})" if close else ""
    return f"FMU {fmu} has no variable {variable!r}{hint}"


def setup_problems(
    where: str,
    fmu: str,
    md: Any,
    mapping: Iterable[tuple[str, str, str | None]],
    parameters: Iterable[tuple[str, float]],
) -> list[str]:
    """What in a vehicle's [vehicles.mapping] and [vehicles.parameters] does not fit the FMU
    ``fmu`` (model description ``md``), one line each prefixed by ``where``: an entry naming no
    variable of the FMU (with the close names), a value of the wrong type or outside the
    declared range."""
    by_name = {v.name: v for v in md.modelVariables}
    names = list(by_name)
    problems = [
        f"{where}.mapping.{key}: {_unknown_variable(fmu, variable, names)}"
        for key, variable, _ in mapping
        # a variable, or an element of an array (convention_interface checks the rest)
        if variable not in by_name and find_variable(md, variable, by_name)[0] is None
    ]
    for name, value in parameters:
        v = by_name.get(name)
        if v is None:
            problems.append(f"{where}.parameters.{name}: {_unknown_variable(fmu, name, names)}")
        elif (problem := parameter_problem(v, value, is_fmi3(md))) is not None:
            problems.append(f"{where}.parameters.{name}: FMU {fmu} variable {name!r} {problem}")
    return problems


def initial_problems(
    where: str,
    fmu: str,
    md: Any,
    params: Mapping[str, float],
    mapping: Mapping[str, tuple[str, str | None]],
) -> list[str]:
    """The initial-state parameters in ``params`` (FMU names and units) that their variables'
    declared ranges refuse, named by the [vehicles.initial] key they come from."""
    by_name = {v.name: v for v in md.modelVariables}
    problems = []
    for key, field in _INITIAL_FIELDS.items():
        variable = mapping.get(key, (key, None))[0]
        if variable not in params:
            continue
        problem = parameter_problem(by_name[variable], params[variable], is_fmi3(md))
        if problem is not None:
            problems.append(
                f"{where}.initial.{field}: FMU {fmu} variable {variable!r} ({key}) {problem}"
            )
    return problems


class FMUPlant:
    """The flying vehicles as FMU instances, grouped by FMU file (one group, one worker)."""

    def __init__(self, fleet: Fleet, isolate: bool | None = None) -> None:
        self.plant_seconds = 0.0
        self.fleet = fleet
        flying = list(fleet.flying)
        self._names = [fleet.names[i] for i in flying]
        builtin = None
        groups: dict[tuple[Any, ...], list[int]] = {}
        for col, i in enumerate(flying):
            model = fleet.models[i]
            if model == "builtin":
                builtin = builtin or str(ensure_fmu("UAV", "2.0"))
                model = builtin
            vehicle = fleet.mission.vehicles[i]
            key = (model, vehicle.mapping or (), vehicle.adapter, vehicle.parameters or ())
            groups.setdefault(key, []).append(col)
        self._groups: list[tuple[Any, list[int]]] = []
        self._initial_map: dict[int, dict[str, tuple[str, str | None]]] = {}
        self._extra: dict[int, dict[str, float]] = {}
        self._adapters: dict[int, VendorAdapter] = {}
        self._params = plant_parameters(fleet).as_fmu_parameters()
        self._builtin = builtin
        problems: list[str] = []
        try:
            for (path, mapping, adapter, extra), cols in groups.items():
                trusted = path == builtin
                isolated = (not trusted) if isolate is None else isolate
                table = {name: (var, unit) for name, var, unit in mapping}
                signals = convention_mapping(mapping)
                runner: Any
                if adapter is not None:
                    runner = FMUInstances(path, len(cols), interface="raw")
                elif isolated:
                    runner = FMUInstances(path, len(cols), mapping=signals or None)
                else:
                    runner = InProcessInstances(path, len(cols), mapping=signals or None)
                self._groups.append((runner, cols))
                md = runner.model_description
                found = [
                    p
                    for c in cols
                    for p in setup_problems(self._where(flying[c]), runner.name, md, mapping, extra)
                ]
                problems += found
                if adapter is not None and not found:
                    first = fleet.mission.vehicles[flying[cols[0]]]
                    self._adapters[id(runner)] = VendorAdapter(
                        adapter,
                        table,
                        runner.model_description,
                        runner.input_names,
                        runner.output_names,
                        [self._names[c] for c in cols],
                        (first.limits.v_min, first.limits.v_max),
                        _secondary_loop(fleet, [flying[c] for c in cols]),
                    )
                self._initial_map[id(runner)] = {
                    k: v for k, v in table.items() if k in _INITIAL_UNITS
                }
                self._extra[id(runner)] = dict(extra)
            if not problems:
                problems = self._initial_problems(flying)
            if problems:
                raise MissionError.from_problems(problems)
        except BaseException:
            self.close()
            raise
        self.isolated = [isinstance(r, FMUInstances) for r, _ in self._groups]
        self._mission_limits = {
            i: (float(fleet.setup.v_min[i]), float(fleet.setup.v_max[i])) for i in flying
        }
        m = len(flying)
        self._out = {
            "position": np.empty((1, m, 3)),
            "R_W_I": np.empty((1, m, 3, 3)),
            "v": np.empty((1, m)),
            "q": np.empty((1, m)),
            "r": np.empty((1, m)),
        }
        self._columns: dict[Any, NDArray[np.intp]] = {}

    def start(self, initial: dict[str, Array]) -> dict[str, Array]:
        if initial["position"].shape[0] != 1:
            raise FMUError("the FMU engine flies one configuration; use --engine batch")
        y_all: list[tuple[Array, list[int], Any]] = []
        for runner, cols in self._groups:
            plist = []
            for col in cols:
                params, missing = self._start_parameters(runner, initial, col)
                if missing:
                    warnings.warn(
                        f"vehicle {self._names[col]}: FMU {runner.name} has no initial-state "
                        f"parameters {', '.join(missing)}; it starts where the FMU starts",
                        stacklevel=2,
                    )
                plist.append(params)
            adapter = self._adapters.get(id(runner))
            if adapter is not None:
                runner._inputs = adapter.initial_inputs(runner._inputs)
            y = self._call(runner, cols, 0.0, lambda r, pl=plist: r.instantiate(0.0, pl))
            y_all.append((y, cols, runner))
        return self._measurement(y_all, None)

    def _start_parameters(
        self, runner: Any, initial: Mapping[str, Array], col: int
    ) -> tuple[dict[str, float], list[str]]:
        """The parameters column ``col`` of ``runner`` starts from (``_initial_parameters``)
        for the initial state of configuration 0 of ``initial``."""
        p = initial["position"][0, col]
        ini = {
            "x": p[0],
            "y": p[1],
            "z": p[2],
            "heading": initial["heading"][0, col],
            "gamma": initial["flight_path_angle"][0, col],
            "speed": initial["speed"][0, col],
        }
        extra = self._params if str(runner.path) == self._builtin else {}
        extra = {**extra, **self._extra[id(runner)]}
        return _initial_parameters(
            runner.model_description, ini, extra, self._initial_map[id(runner)]
        )

    def _initial_problems(self, flying: list[int]) -> list[str]:
        """``initial_problems`` of every vehicle at the mission's initial state (the one
        configuration the FMU engine flies), before any instance is initialized."""
        ini = self.fleet.initial
        nominal = {
            k: getattr(ini, k)[None][:, flying]
            for k in ("position", "heading", "flight_path_angle", "speed")
        }
        problems = []
        for runner, cols in self._groups:
            for col in cols:
                params, _ = self._start_parameters(runner, nominal, col)
                problems += initial_problems(
                    self._where(flying[col]), runner.name, runner.model_description,
                    params, self._initial_map[id(runner)],
                )  # fmt: skip
        return problems

    def _where(self, i: int) -> str:
        """The mission file and table of vehicle ``i``, as errors name them."""
        return f"{self.fleet.mission.file}: vehicles[{i + 1}]"

    def _call(self, runner: Any, cols: list[int], t: float, fn: Any) -> Array:
        a = time.perf_counter()
        try:
            return fn(runner)
        except FMUError as exc:
            k = getattr(exc, "instance", None)
            who = (
                self._names[cols[k]]
                if isinstance(k, int) and k < len(cols)
                else ", ".join(self._names[c] for c in cols)
            )
            raise FMUError(f"vehicle {who}: {exc}") from exc
        finally:
            self.plant_seconds += time.perf_counter() - a

    def compiled(self, dt: float) -> tuple[int, tuple | None]:
        """The plant kind of the compiled loop and the arguments of its step when every vehicle
        flies one FMU without adapters: 2 and those of :func:`step_fmi2` for a trusted
        in-process FMI 2.0 FMU, 3 and those of :func:`step_isolated` for one worker; else
        kind 0 (stepped from Python)."""
        if len(self._groups) != 1 or self._adapters:
            return 0, None
        runner, cols = self._groups[0]
        tail = (self._output_columns(runner), np.asarray(cols, dtype=np.intp))
        if isinstance(runner, FMUInstances):
            if not runner.direct:  # typed or array signals: the Python tick converts them
                return 0, None
            return 3, (*runner.compiled(), *tail)
        native = runner.compiled()
        if native is None:
            return 0, None
        return 2, (*native, *tail)

    def _output_columns(self, runner: Any) -> NDArray[np.intp]:
        """The columns of x, y, z, v, q, r and the attitude in ``runner``'s outputs."""
        if runner not in self._columns:
            self._columns[runner] = _convention_columns(runner.output_names)
        return self._columns[runner]

    def compiled_finish(self, err: int, k: int, what: int, t: float) -> dict[str, Array]:
        """Finish the tick from t that the compiled step handed back with ``err``: the
        measurement, or the error (with the vehicle's name) the tick ends in."""
        runner, cols = self._groups[0]
        if isinstance(runner, FMUInstances):
            dt = self.fleet.dt  # the step the compiled loop flies
            y = self._call(runner, cols, t, lambda r: r.finish_compiled(err, k, what, t, dt))
            return self._measurement([(y, cols, runner)], dt)
        exc = runner.compiled_error(err, k, what, t)
        raise FMUError(f"vehicle {self._names[cols[k]]}: {exc}")

    def step(self, t: float, dt: float, commands: Array) -> dict[str, Array]:
        """One tick of every FMU; the isolated workers all get their request before any reply
        is read, so that they step at the same time."""
        for runner, cols in self._groups:
            if isinstance(runner, FMUInstances):
                u = commands[0, cols]
                adapter = self._adapters.get(id(runner))
                if adapter is not None:
                    u = adapter.inputs(t, u, runner._inputs)
                self._call(runner, cols, t, lambda r, u=u: r.step_begin(t, dt, u))
        y_all = []
        for runner, cols in self._groups:
            if isinstance(runner, FMUInstances):
                y = self._call(runner, cols, t, lambda r: r.step_end())
            else:
                u = commands[0, cols]
                y = self._call(runner, cols, t, lambda r, u=u: r.step_array(t, dt, u))
            y_all.append((y, cols, runner))
        return self._measurement(y_all, dt)

    def _ground_limits(self, adapter: VendorAdapter, cols: list[int]) -> None:
        """Ground-speed limits of (4.2) for the next tick: the mission's, narrowed to those the
        airspeed limits give in the estimated wind (anti-windup from the saturated airspeed)."""
        if adapter.ground_limits is None:
            return
        setup, lo, hi = self.fleet.setup, *adapter.ground_limits
        for k, col in enumerate(cols):
            i = self.fleet.flying[col]
            v_min, v_max = self._mission_limits[i]
            a = max(v_min, lo[k]) if np.isfinite(lo[k]) else v_min
            b = min(v_max, hi[k]) if np.isfinite(hi[k]) else v_max
            setup.v_min[i], setup.v_max[i] = (a, b) if a <= b else (v_min, v_max)

    @property
    def adapter_events(self) -> list[Any]:
        """Every logged adapter event (AdapterSwitch), in time order."""
        events = [e for a in self._adapters.values() for e in a.events]
        return sorted(events, key=lambda e: e.t)

    def _measurement(
        self, y_all: list[tuple[Array, list[int], Any]], dt: float | None
    ) -> dict[str, Array]:
        out = self._out
        for y, cols, runner in y_all:
            cols_a = np.asarray(cols)
            adapter = self._adapters.get(id(runner))
            if adapter is not None:
                m = adapter.measure(y, dt)
                self._ground_limits(adapter, cols)
                out["position"][0, cols_a] = m["position"]
                out["R_W_I"][0, cols_a] = m["R_W_I"]
                for key in ("v", "q", "r"):
                    out[key][0, cols_a] = m[key]
                continue
            _convention_outputs(
                y,
                self._output_columns(runner),
                cols_a,
                out["position"][0],
                out["R_W_I"][0],
                out["v"][0],
                out["q"][0],
                out["r"][0],
            )
        return out

    def close(self) -> None:
        for runner, _ in self._groups:
            runner.close()
        self._groups = []
        for i, (v_min, v_max) in getattr(self, "_mission_limits", {}).items():
            self.fleet.setup.v_min[i], self.fleet.setup.v_max[i] = v_min, v_max


def _secondary_loop(fleet: Fleet, vehicles: list[int]) -> SecondaryLoop:
    """The secondary guidance loop of Sec. 3.2 for ``vehicles``: their path samples, the
    radius c c1 of Omega_pf (3.7) along p_F and the rate limit of the mission."""
    tables, design = fleet.setup.tables, fleet.mission.design
    if design is None:
        raise MissionError(
            f"{fleet.mission.file}: a vehicle with [vehicles.adapter] needs [design] (c, c1: the "
            "radius of Omega_pf (3.7) that its secondary loop keeps)"
        )
    paths = []
    for i in vehicles:
        pts = tables.pos[i, : int(tables.count[i])]
        run = np.arange(1, 201)[:, None] * 10.0  # 2 km straight beyond each end
        before = pts[0] - run[::-1] * tables.frame[i, 0, :, 0]
        after = pts[-1] + run * tables.frame[i, int(tables.count[i]) - 1, :, 0]
        paths.append(np.concatenate([before, pts, after]))
    return SecondaryLoop(paths, design.c * design.c1, fleet.setup.rate_limit)


def _convention_columns(names: Sequence[str]) -> NDArray[np.intp]:
    """Columns of x, y, z, v, q, r and the attitude (quaternion or matrix) in the outputs."""
    ix = {n: j for j, n in enumerate(names)}
    att = ATTITUDE_QUATERNION if "qw" in ix else ATTITUDE_MATRIX
    return np.array([ix[n] for n in ("x", "y", "z", "v", "q", "r", *att)], dtype=np.intp)


def fmu_plant(fleet: Fleet, isolate: bool | None = None) -> FMUPlant:
    """The co-simulation plant of a fleet (see the module docstring for in-process vs isolated)."""
    return FMUPlant(fleet, isolate)


@kernel
def _convention_outputs(y, columns, rows, position, R, v, q, r):  # pragma: no cover - compiled
    """Scatter FMU outputs (k, n_out) of the convention into the fleet's arrays at ``rows``:
    columns x, y, z, v, q, r, then qw..qz (R_W^I of the normalized quaternion) or R11..R33."""
    for k in range(y.shape[0]):
        i = rows[k]
        for a in range(3):
            position[i, a] = y[k, columns[a]]
        v[i], q[i], r[i] = y[k, columns[3]], y[k, columns[4]], y[k, columns[5]]
        if columns.shape[0] == 10:
            w, x, yy, z = y[k, columns[6]], y[k, columns[7]], y[k, columns[8]], y[k, columns[9]]
            s = 1.0 / math.sqrt(w * w + x * x + yy * yy + z * z)
            w, x, yy, z = w * s, x * s, yy * s, z * s
            R[i, 0, 0] = 1 - 2 * (yy * yy + z * z)
            R[i, 0, 1] = 2 * (x * yy - w * z)
            R[i, 0, 2] = 2 * (x * z + w * yy)
            R[i, 1, 0] = 2 * (x * yy + w * z)
            R[i, 1, 1] = 1 - 2 * (x * x + z * z)
            R[i, 1, 2] = 2 * (yy * z - w * x)
            R[i, 2, 0] = 2 * (x * z - w * yy)
            R[i, 2, 1] = 2 * (yy * z + w * x)
            R[i, 2, 2] = 1 - 2 * (x * x + yy * yy)
        else:
            for a in range(3):
                for c in range(3):
                    R[i, a, c] = y[k, columns[6 + 3 * a + c]]


_NOT_FINITE = 4
NO_FMI2 = (np.zeros(3, np.intp), np.zeros(0, np.intp), np.zeros(0, np.uint32),
           np.zeros(0, np.uint32), np.zeros(0), np.zeros((0, 0)), np.zeros(0), np.zeros(0),
           np.zeros(0), np.zeros(0), np.zeros(0, np.intp), np.zeros(0, np.intp))  # fmt: skip
"""The arguments of :func:`step_fmi2` when the compiled loop steps another plant."""


@kernel
def step_fmi2(fmi, t, dt, cmds, meas, fly):  # pragma: no cover - compiled
    """One communication step of in-process FMI 2.0 instances (:meth:`FMUPlant.compiled`):
    per instance fmi2SetReal of the commands held over [t, t + dt) (converted to the FMU's
    units), fmi2DoStep, fmi2GetReal, then the outputs in SI into the measurement arrays
    (position, R_W^I, v, q, r) (1, n, ...). Returns (code, instance, status or output): code
    1/2/3 for the function that returned worse than fmi2Warning, 4 for a non-finite output."""
    fns, comps, in_vr, out_vr, u, y, in_f, in_o, out_f, out_o, columns, cols = fmi
    for k in range(comps.shape[0]):
        i = fly[cols[k]]
        for c in range(in_vr.shape[0]):
            u[c] = (cmds[0, i, c] - in_o[c]) / in_f[c]
        st = fmi2_real_array(fns[0], comps[k], in_vr.ctypes.data, in_vr.shape[0], u.ctypes.data)
        if st > 1:
            return 1, k, st
        st = fmi2_do_step(fns[1], comps[k], t, dt)
        if st > 1:
            return 2, k, st
        yk = y[k]
        st = fmi2_real_array(fns[2], comps[k], out_vr.ctypes.data, out_vr.shape[0], yk.ctypes.data)
        if st > 1:
            return 3, k, st
        for j in range(out_vr.shape[0]):
            yk[j] = out_f[j] * yk[j] + out_o[j]
            if not math.isfinite(yk[j]):
                return _NOT_FINITE, k, j
    _convention_outputs(y, columns, fly[cols], meas[0][0], meas[1][0], meas[2][0], meas[3][0],
                        meas[4][0])  # fmt: skip
    return 0, 0, 0


NO_ISOLATED = (np.zeros(6, np.intp), np.zeros(2), np.zeros((0, 0)), np.zeros((0, 0)),
               np.zeros((0, 0)), np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0),
               np.zeros(0, np.uint8), np.zeros(0, np.uint8), np.zeros(0, np.uint8),
               np.zeros(2, np.int32), np.zeros(2), np.zeros(0, np.intp),
               np.zeros(0, np.intp))  # fmt: skip
"""The arguments of :func:`step_isolated` when the compiled loop steps another plant."""


@kernel
def step_isolated(isolated, clock, t, dt, cmds, meas, fly):  # pragma: no cover - compiled
    """One communication step of the isolated instances of one worker (:meth:`FMUPlant.compiled`,
    :meth:`analysis.fmu.host.FMUInstances.compiled`): the commands held over [t, t + dt)
    (converted to the FMU's units) and t, dt into the shared page, the step request written,
    the reply awaited, then the outputs in SI into the measurement arrays (position, R_W^I, v,
    q, r) (1, n, ...). Returns (code, instance, index): 0, or the ``ISOLATED_*`` code of
    what is left to :meth:`FMUInstances.finish_compiled`."""
    (io, page_time, u, y, out, in_f, in_o, out_f, out_o, request, reply, expected, pollfd,
     stamp, columns, cols) = isolated  # fmt: skip
    for k in range(u.shape[0]):
        i = fly[cols[k]]
        for c in range(u.shape[1]):
            x = cmds[0, i, c]
            if not math.isfinite(x):
                stamp[1] = x
                return ISOLATED_INPUT, k, c
            u[k, c] = (x - in_o[c]) / in_f[c]
    page_time[0] = t
    page_time[1] = dt
    stamp[0] = monotonic(clock)
    if transfer(io[3], io[0], request.ctypes.data, request.shape[0]) != request.shape[0]:
        return ISOLATED_SEND, 0, 0
    pollfd[0] = io[1]
    pollfd[1] = POLLIN
    got = 0
    if poll(io[4], pollfd.ctypes.data, 1, io[2]) == 1:
        got = max(0, transfer(io[5], io[1], reply.ctypes.data, reply.shape[0]))
    if got != reply.shape[0] or not np.array_equal(reply, expected):
        return ISOLATED_REPLY, 0, got
    for k in range(y.shape[0]):
        for j in range(y.shape[1]):
            out[k, j] = out_f[j] * y[k, j] + out_o[j]  # each page value read once
            if not math.isfinite(out[k, j]):
                return ISOLATED_OUTPUT, k, j
    _convention_outputs(out, columns, fly[cols], meas[0][0], meas[1][0], meas[2][0], meas[3][0],
                        meas[4][0])  # fmt: skip
    return 0, 0, 0

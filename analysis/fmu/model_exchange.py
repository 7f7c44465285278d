"""Communication steps of a Model Exchange FMU: the co-simulation master holds the inputs over
[t, t + dt) and fmpy's CVode solver integrates the FMU's derivatives between events.

The event handling follows the Model Exchange state machine (FMI 2.0.4 Sec. 3.2.2, FMI 3.0
Sec. 3.2): after initialization, and after every state, time or step event, event mode and the
discrete-state iteration until it settles, then continuous-time mode and a solver restart. An
FMU that asks to terminate ends the run, as a discarded Co-Simulation step does.

Inputs change only at communication points (zero-order hold). Discrete inputs may be set only
in initialization and event mode (FMI 2.0.4 Sec. 3.2.3, FMI 3.0 Sec. 3.2.3): when one changed,
the step begins with an event (event mode, all inputs set, the discrete-state iteration). A
changed continuous input is set in continuous-time mode. The solver restarts after an event and
after an input jump (its multistep history does not hold across a jump of the right-hand side);
while the inputs hold, CVode integrates on across communication points.

Runs inside the isolated runner's worker (:mod:`analysis.fmu.worker`), one stepper per instance.
The functions CVode calls back (set time, states, derivatives, event indicators) are the
library's own; a status worse than Warning in any of them fails the step once CVode returns.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

Call = Callable[..., Any]

RELATIVE_TOLERANCE = 1e-8
"""CVode's relative tolerance: tight, so that an FMU's Model Exchange and Co-Simulation
interfaces give the same flight to well below the tracking errors the certificate bounds."""


class TerminateRequest(Exception):
    """The FMU asked to terminate (terminateSimulation) at ``t``."""

    def __init__(self, function: str, t: float) -> None:
        super().__init__(f"the FMU asked to terminate (terminateSimulation) at t = {t:.9g} s")
        self.function = function
        self.t = t


class _HeldInputs:
    """The solver's input object: the inputs are set once per communication step and held."""

    def apply(self, time: float, discrete: bool = False, after_event: bool = False) -> None:
        return None

    def nextEvent(self, time: float) -> float:
        return math.inf


class ModelExchangeStepper:
    """One Model Exchange instance, initialized up to the end of initialization mode.

    ``call(function, fmpy_method, *args)`` runs an fmpy method and ``call_raw(function, fn,
    *args)`` a library function, both raising the caller's failure on a status worse than
    Warning; ``fail(function, status)`` raises it for a status seen in a solver callback;
    ``set_inputs(discrete)`` sets the inputs from the page (True: the discrete ones, False:
    the continuous ones, None: all).
    """

    def __init__(
        self,
        fmu: Any,
        component: Any,
        *,
        fmi3: bool,
        states: int,
        event_indicators: int,
        completed_integrator_step: bool,
        call: Call,
        call_raw: Call,
        fail: Call,
        set_inputs: Callable[[bool | None], None],
    ) -> None:
        self.fmu, self.component, self.fmi3 = fmu, component, fmi3
        self.nx, self.nz = states, event_indicators
        self.completed = completed_integrator_step
        self.call, self.call_raw, self.fail = call, call_raw, fail
        self.set_inputs = set_inputs
        self.next_event = math.inf
        self.error: tuple[str, int] | None = None
        self.solver: Any = None
        prefix = "fmi3" if fmi3 else "fmi2"
        lib = fmu.dll
        derivatives = "GetContinuousStateDerivatives" if fmi3 else "GetDerivatives"
        self._callbacks = {
            name: self._checked(name, getattr(lib, prefix + name))
            for name in (
                "SetTime",
                "GetContinuousStates",
                "SetContinuousStates",
                derivatives,
                "GetEventIndicators",
                "GetNominalsOfContinuousStates",
            )
        }
        self._derivatives = derivatives
        self._set_time = getattr(lib, prefix + "SetTime")

    def _checked(self, name: str, fn: Call) -> Call:
        """``fn`` for the solver: the component first, the first bad status remembered."""
        component = self.component

        def callback(*args: Any) -> None:
            status = fn(component, *args)
            if status > 1 and self.error is None:
                self.error = (name, int(status))

        return callback

    def _raise_callback_error(self) -> None:
        if self.error is not None:
            name, status = self.error
            self.error = None
            self.fail(name, status)

    def _event_iteration(self, t: float) -> None:
        """The discrete-state iteration of event mode, then continuous-time mode."""
        if self.fmi3:
            function, update = "UpdateDiscreteStates", self.fmu.updateDiscreteStates
        else:
            function, update = "NewDiscreteStates", self.fmu.newDiscreteStates
        while True:
            needed, terminate, _, _, defined, next_time = self.call(function, update)
            if terminate:
                raise TerminateRequest(function, t)
            if not needed:
                break
        self.next_event = float(next_time) if defined else math.inf
        self.call("EnterContinuousTimeMode", self.fmu.enterContinuousTimeMode)

    def start(self, t0: float) -> None:
        """After exitInitializationMode: the initial event iteration, then the solver at t0."""
        from fmpy.sundials import CVodeSolver

        self._event_iteration(t0)
        cb = self._callbacks
        self.solver = CVodeSolver(
            nx=self.nx,
            nz=self.nz,
            get_x=cb["GetContinuousStates"],
            set_x=cb["SetContinuousStates"],
            get_dx=cb[self._derivatives],
            get_z=cb["GetEventIndicators"],
            get_nominals=cb["GetNominalsOfContinuousStates"],
            set_time=cb["SetTime"],
            input=_HeldInputs(),
            startTime=t0,
            relativeTolerance=RELATIVE_TOLERANCE,
        )
        self._raise_callback_error()

    def step(self, t: float, dt: float, discrete: bool, continuous: bool) -> None:
        """Integrate from t to t + dt with the inputs in the page, handling every event on the
        way; ``discrete`` / ``continuous``: whether such inputs changed at t."""
        end = t + dt
        time = t
        if discrete:
            self.call_raw("SetTime", self._set_time, self.component, t)
            self.call("EnterEventMode", self.fmu.enterEventMode)
            self.set_inputs(None)
            self._event_iteration(t)
        elif continuous:
            self.set_inputs(False)
        if discrete or continuous:
            self.solver.reset(t)
            self._raise_callback_error()
        while end - time > 1e-12 * max(1.0, abs(end)):
            target = min(end, self.next_event)
            state_event, _, time = self.call(
                "(integrating with CVode)", self.solver.step, time, target
            )
            self._raise_callback_error()
            self.call_raw("SetTime", self._set_time, self.component, time)
            step_event = False
            if self.completed:
                step_event, terminate = self.call(
                    "CompletedIntegratorStep", self.fmu.completedIntegratorStep
                )
                if terminate:
                    raise TerminateRequest("CompletedIntegratorStep", time)
            time_event = math.isclose(time, self.next_event, rel_tol=1e-12, abs_tol=1e-12)
            if state_event or step_event or time_event:
                self.call("EnterEventMode", self.fmu.enterEventMode)
                self._event_iteration(time)
                self.solver.reset(time)
                self._raise_callback_error()

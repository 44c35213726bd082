"""Model Exchange instances, FMI 2.0 and 3.0, integrated by the master between communication points.

To the master such an instance looks like a Co-Simulation one that can save and restore its state:
``do_step(t, h)`` integrates the FMU's continuous states from ``t`` to ``t + h`` with the instance's ODE solver
(``integrators``), its inputs held, and

* **state events**: the solver locates the first sign change of any of the FMU's event indicators; the step
  stops there (``do_step`` returns that instant, the master ends every instance's step there) with the event
  *pending*: the instance's values are the event's left limit;
* **time events**: the FMU's nextEventTime is ``next_event_time``; the master ends the step there, and the
  event is pending at its end;
* **step events**: ``completedIntegratorStep`` asking for event mode (where the FMU needs that call);
* **input events**: an indicator that changes sign because an input was set at a communication point (a
  controller that detects contact from its input) — found when the outputs are read (``read_values``) and
  handled at once, so the outputs read there are already the event's right limit.

``handle_event()`` runs the event iteration (enter event mode, update discrete states until nothing changes),
takes the FMU's new nextEventTime, and returns to continuous-time mode; the next ``do_step`` restarts the
solver.  ``terminateSimulation`` from the event iteration, or from completedIntegratorStep, ends the run.

An event indicator changes sign where it leaves the domain ``z > 0`` for ``z <= 0`` or back (FMI 3.0, 3.1.1).
The saved state is the FMU's (fmiXGetFMUState) plus the instance's own: time, the indicators' domains, the
pending event and nextEventTime, so a restored instance repeats a step bit for bit.
"""

from __future__ import annotations

import ctypes
import math

from fmpy.fmi1 import FMICallException

from harness.cosim.instances.base import InstanceError, SimulationEnded
from harness.cosim.instances.fmi2_access import Fmi2Access
from harness.cosim.instances.fmi3_access import Fmi3Access
from harness.cosim.instances.integrators import (
    DEFAULT_RELATIVE_TOLERANCE,
    IntegratorOptions,
    SolverFailure,
    make_integrator,
)
from harness.cosim.system import MODEL_EXCHANGE

MAX_EVENT_ITERATIONS = 100  # update-discrete-states calls at one instant before the FMU is said to chatter


class ModelExchangeInstance:
    """The integration and event handling shared by FMI 2.0 and 3.0 (a mixin before an ``FmiXAccess``);
    subclasses provide the FMI calls (``_set_time`` ... ``_completed_integrator_step``)."""

    interface = MODEL_EXCHANGE
    may_stop_early = True
    announces_time_events = True

    def __init__(self, spec, fmu, log, profile=False, reuse=True, method="cvode", relative_tolerance=None,
                 scipy_method="DOP853"):
        super().__init__(spec, fmu, log, profile, reuse)
        self.options = IntegratorOptions(method, relative_tolerance, scipy_method)
        chosen = self.tolerance_for_the_fmu(relative_tolerance)
        self.relative_tolerance = chosen if chosen is not None else DEFAULT_RELATIVE_TOLERANCE
        self.nx = self.description.numberOfContinuousStates
        self.nz = self.description.numberOfEventIndicators
        self.needs_completed_step = bool(self.description.modelExchange.needsCompletedIntegratorStep)
        self.time = 0.0
        self._z = (ctypes.c_double * max(self.nz, 1))()
        self._z_now = (ctypes.c_double * max(self.nz, 1))()
        self._domains: tuple = ()  # (z > 0) of every indicator at the last consistent instant
        self._lowered: tuple = ()  # of those, the ones the integrator sees lowered (get_indicators)
        self._pending: list[tuple[str, tuple[int, ...]]] = []  # ("state", roots) | ("time", ()) | ("step", ())
        self._integrator = None
        self.indicator_names = self._indicator_names()
        self.do_step = self._do_step

    def _make_readers(self) -> None:
        """``read_values`` first handles an event that setting an input caused (``read_left`` does not)."""
        super()._make_readers()
        raw = self.read_values

        def read_values():
            if self.nz and not self._pending:
                self._settle_input_events()
            return raw()

        self.read_values = read_values

    # --- what the master calls --------------------------------------------------------------------------

    @property
    def pending_event(self) -> bool:
        return bool(self._pending)

    @pending_event.setter
    def pending_event(self, value: bool) -> None:
        if not value:
            self._pending = []

    @property
    def rhs_calls(self) -> int:
        return self._integrator.rhs_calls if self._integrator is not None else 0

    def enter_initialization(self, start_time: float, stop_time: float, tolerance: float | None) -> None:
        self.time = start_time
        super().enter_initialization(start_time, stop_time, self.relative_tolerance)

    def exit_initialization(self) -> None:
        super().exit_initialization()
        self._event_iteration(after_initialization=True)

    def _do_step(self, t: float, h: float) -> float | None:
        self.do_step_calls += 1
        requested = t + h
        # A time event inside the step ends it (where the master does not cut its steps there itself: fixed step)
        end = self.next_event_time if self.next_event_time < requested - _slack(requested) else requested
        roots: list[int] = []
        if self.nx or self.nz:
            if self._integrator is None:
                self._integrator = make_integrator(self, self.options, self.relative_tolerance)
            if self.nx or self._indicators_change_sign(t, end):
                try:
                    reached, roots = self._integrator.advance(t, end)
                except SolverFailure as error:
                    raise InstanceError(str(error)) from None
            else:
                reached = end
                self._set_time(end)
        else:
            reached = end
            self._set_time(end)
        self.time = reached
        if roots:
            self._pending.append(("state", tuple(roots)))
        elif self.next_event_time - end <= _slack(end):
            self._pending.append(("time", ()))
        if self.needs_completed_step:
            enter_event, terminate = self._completed_integrator_step()
            if terminate:
                raise SimulationEnded(reached, f"terminateSimulation from {self._completed_name}")
            if enter_event:
                self._pending.append(("step", ()))
        if not self._pending and self.nz:
            self._get_indicators(self._z)
            self._domains = tuple(value > 0 for value in self._z[:self.nz])
            self._lowered = tuple(not positive for positive in self._domains)
        return reached if requested - reached > _slack(requested) else None

    def handle_event(self) -> None:
        self._event_iteration()

    def pending_descriptions(self) -> list[tuple[str, int, str]]:
        found = []
        for kind, roots in self._pending:
            if kind == "state":
                self._get_indicators(self._z_now)
                for i in roots:
                    now = self._z_now[i]
                    before = self._domains[i] if i < len(self._domains) else None
                    direction = -1 if before else +1 if before is not None else (-1 if now <= 0 else 1)
                    found.append((self.indicator_names[i], direction, "state"))
            elif kind == "time":
                found.append((f"{self.name}.nextEventTime", 0, "time"))
            else:
                found.append((f"{self.name}.completedIntegratorStep", 0, "state"))
        return found

    # --- state ------------------------------------------------------------------------------------------

    def _wrap_state_calls(self) -> None:
        save_fmu, restore_fmu, free_fmu = self.save_state, self.restore_state, self.free_state

        def save():
            return (save_fmu(), self.time, self._domains, list(self._pending), self.next_event_time, self._lowered)

        def restore(state):
            restore_fmu(state[0])
            self.time, self._domains, pending, self.next_event_time = state[1], state[2], state[3], state[4]
            self._pending, self._lowered = list(pending), state[5]

        def free(state):
            free_fmu(state[0])

        self.save_state, self.restore_state, self.free_state = save, restore, free

    # --- events -----------------------------------------------------------------------------------------

    def _indicators_change_sign(self, t0: float, t1: float) -> bool:
        """Without continuous states the indicators change only with time: whether they do over the step
        (compared at its ends; an even number of crossings inside is not seen)."""
        self._set_time(t1)
        self._get_indicators(self._z_now)
        return tuple(value > 0 for value in self._z_now[:self.nz]) != self._domains

    def _settle_input_events(self) -> None:
        """An indicator that left its domain since the last consistent instant without the integrator seeing it
        (an input set at a communication point): the event handled now, at ``time``."""
        self._get_indicators(self._z_now)
        if tuple(value > 0 for value in self._z_now[:self.nz]) != self._domains:
            self._event_iteration()

    def _event_iteration(self, after_initialization: bool = False) -> None:
        if not after_initialization:
            self._enter_event_mode()
        for _ in range(MAX_EVENT_ITERATIONS):
            needs_update, terminate, next_defined, next_time = self._update_discrete_states()
            if terminate:
                self._pending = []
                raise SimulationEnded(self.time, f"terminateSimulation from {self._update_name}")
            if not needs_update:
                break
        else:
            raise InstanceError(f"{self.name}: the event iteration at t = {self.time!r} s did not converge in "
                                f"{MAX_EVENT_ITERATIONS} updates of the discrete states")
        self._enter_continuous_time_mode()
        self.next_event_time = next_time if next_defined and math.isfinite(next_time) else math.inf
        self._pending = []
        if self.nz:
            self._get_indicators(self._z)
            self._domains = tuple(value > 0 for value in self._z[:self.nz])
            # An indicator the event left at exactly 0 (a ball put back on the floor) moving on is no event.
            self._lowered = tuple(value < 0 for value in self._z[:self.nz])

    def _indicator_names(self) -> list[str]:
        """A name for each event indicator: the variable it is (FMI 3.0), else ``event_indicator[i]`` (FMI 2.0
        indicators have no names)."""
        names = [f"{self.name}.event_indicator[{i}]" for i in range(self.nz)]
        by_reference = {v.valueReference: v for v in self.description.modelVariables}
        position = 0
        for unknown in getattr(self.description, "eventIndicators", []) or []:
            variable = getattr(unknown, "variable", None) or by_reference.get(getattr(unknown, "index", None))
            if variable is not None and position < self.nz:
                names[position] = f"{self.name}.{variable.name}"
            position += 1
        return names

    # --- the ContinuousModel the integrator drives ------------------------------------------------------

    def set_time(self, t: float) -> None:
        self._set_time(t)

    def set_states(self, x) -> None:
        self._call("SetContinuousStates", x, self.nx)

    def get_states(self, x) -> None:
        self._call("GetContinuousStates", x, self.nx)

    def get_derivatives(self, dx) -> None:
        self._call(self._derivatives_name, dx, self.nx)

    def get_indicators(self, z) -> None:
        """The indicators as the integrator sees them: one in the domain z <= 0 lowered by the smallest
        double, so that its root is where z turns > 0.  Unlowered, an indicator exactly 0 at a step's start
        that then rises (t - 0.5 at a communication point 0.5) would give no event: CVODE and solve_ivp take
        no root at their initial point.  Not lowered: one that an event iteration has just left at exactly 0
        (CVODE's view, which FMPy's and other masters share: the event has handled that crossing)."""
        self._get_indicators(z)
        for i, lowered in enumerate(self._lowered[:self.nz]):
            if lowered:
                z[i] -= _SMALLEST

    def get_nominals(self, nominal) -> None:
        self._call(self._nominals_name, nominal, self.nx)

    def _get_indicators(self, z) -> None:
        if self.nz:
            self._call("GetEventIndicators", z, self.nz)

    def _call(self, function: str, *args) -> None:
        name = self._prefix + function
        status = self.slave._functions[name](self.slave.component, *args)
        if status > 1:
            raise FMICallException(function=name, status=status)


_SMALLEST = 5e-324  # the smallest positive double: z - _SMALLEST >= 0 exactly where z > 0


def _slack(t: float) -> float:
    return 8 * 2.220446049250313e-16 * max(1.0, abs(t))


class _ModelExchangeCalls(ModelExchangeInstance):
    """The FMI calls both versions name alike (through FMPy's methods, or the library's ``_prefix`` functions);
    the two classes below name the rest."""

    _prefix = ""
    _derivatives_name = _nominals_name = _update_name = _completed_name = ""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._wrap_state_calls()

    def _set_time(self, t: float) -> None:
        self._call("SetTime", t)

    def _enter_event_mode(self) -> None:
        self.slave.enterEventMode()

    def _enter_continuous_time_mode(self) -> None:
        self.slave.enterContinuousTimeMode()

    def _update_discrete_states(self):
        update = self.slave.newDiscreteStates if self._prefix == "fmi2" else self.slave.updateDiscreteStates
        needs_update, terminate, _, _, next_defined, next_time = update()
        return needs_update, terminate, next_defined, next_time


class Fmi2ModelExchange(_ModelExchangeCalls, Fmi2Access):
    """FMI 2.0 Model Exchange: fmi2SetTime, fmi2GetDerivatives, fmi2NewDiscreteStates, ..."""

    _prefix = "fmi2"
    _derivatives_name = "GetDerivatives"
    _nominals_name = "GetNominalsOfContinuousStates"
    _update_name = "fmi2NewDiscreteStates"
    _completed_name = "fmi2CompletedIntegratorStep"

    def _completed_integrator_step(self):
        return self.slave.completedIntegratorStep()


class Fmi3ModelExchange(_ModelExchangeCalls, Fmi3Access):
    """FMI 3.0 Model Exchange: fmi3SetTime, fmi3GetContinuousStateDerivatives, fmi3UpdateDiscreteStates, ..."""

    _prefix = "fmi3"
    _derivatives_name = "GetContinuousStateDerivatives"
    _nominals_name = "GetNominalsOfContinuousStates"
    _update_name = "fmi3UpdateDiscreteStates"
    _completed_name = "fmi3CompletedIntegratorStep"

    def _completed_integrator_step(self):
        return self.slave.completedIntegratorStep(noSetFMUStatePriorToCurrentPoint=False)

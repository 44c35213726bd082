"""The co-simulation master: couples FMI 2.0 and 3.0 FMUs, Co-Simulation and Model Exchange alike, and locates
state and time events between them.

The system is a set of FMU instances, connections (output -> input), event indicators and time-event
sources (see ``harness.cosim.system``).  Each instance is one of the kinds of ``harness.cosim.instances``
behind one interface: an FMI 2.0 or 3.0 Co-Simulation FMU stepped by its own doStep, or a Model Exchange FMU
integrated by the master's ODE solver, with root finding on the FMU's event indicators.  The master steps on
the grid ``t_n = t0 + n h``, counted, never accumulated.

Coupling.  At every communication point the outputs are exchanged in the order of direct feedthrough: an
instance whose outputs depend directly on an input (as declared in its ModelStructure) reads that input
first, so the controller answers a contact at the very instant it is seen.  Then every instance steps
over the same interval with its inputs held (zero-order hold, Jacobi stepping).  Inputs therefore change
only at communication points: an output that changes inside a step reaches its consumers at the end of the
step.  That delay is what event location removes: the step is cut at the event, so the change happens at a
communication point that lies on the event.

Events.  Before a step it is shortened to the earliest announced time event (an output holding the absolute
time of its FMU's next scheduled event; a Model Exchange FMU's nextEventTime).  An instance that stops at an
event of its own inside the step (a Model Exchange FMU's state event, found by its integrator; an FMI 3.0 FMU
that returns early) ends the step of every instance there: those that may stop early step first.  After a
step and the exchange (so that outputs are consistent with the inputs) every indicator of the system is
compared with its value at the step's start; if one has crossed, every instance is rolled back
(fmiGetFMUState before the step, fmiSetFMUState to retry) and the earliest crossing is located on the step
size to ``tolerance`` (``events.locate``).  The master then steps onto the event, exchanges the outputs and
goes on; at a Model Exchange instance's own event it records the left limit, has the instance handle the
event (event iteration) and exchanges again.  An instance that cannot get and set its state leaves events to
be detected at communication points only (a warning names it).  ``fixed_step=True`` does no cutting and
no location, like the masters this one is compared with.
"""

from __future__ import annotations

import math
import sys
import time
import warnings

import numpy as np
import pythonfmu  # noqa: F401 - see below
import pythonfmu3  # noqa: F401 - the same for the FMI 3.0 FMUs of pythonfmu3
from fmpy.fmi1 import FMICallException

from harness.cosim import events, fmu_cache
from harness.cosim.connections import check_instances as check_connections
from harness.cosim.exit_guard import release, release_exit_guard  # noqa: F401 - re-exported
from harness.cosim.fmi_log import FmiLog
from harness.cosim.instances import FmuInstance, InstanceError, open_instance
from harness.cosim.instances.base import SimulationEnded
from harness.cosim.instances.integrators import IntegratorOptions
from harness.cosim.result import (  # noqa: F401 - re-exported
    LocatedEvent,
    MasterError,
    SimulationResult,
    StartValueError,
    Statistics,
)
from harness.cosim.system import (  # noqa: F401 - re-exported: a System is built from these
    CO_SIMULATION,
    MODEL_EXCHANGE,
    Connection,
    EventIndicator,
    Instance,
    ParameterBinding,
    System,
    split,
)
from harness.cosim.variables import (  # noqa: F401 - re-exported
    INDICATOR_FAMILIES,
    INDICATOR_TYPES,
    allowed_values,
    article,
    connectable,
    family,
    settable,
    typed_start_value,
)
from harness.cosim.variables import size as variable_size
from harness.cosim.watchdog import HANG_GRACE_SECONDS, Watchdog, _Interrupted  # noqa: F401 - re-exported

# Every PythonFMU FMU ships a copy of pythonfmu in its resources/ (pythonfmu3: pythonfmu3) and imports it by that
# name when it is instantiated. Importing the installed package first makes every FMU in this process use it,
# and keeps build_fmu.py from picking up a copy without binaries (it would then build FMUs that cannot run).

MAX_EVENTS_AT_ONE_INSTANT = 20
MAX_STEPS = 10_000_000  # communication steps a run may take, by default (Master(max_steps=...), --max-steps)


class _Terminated(Exception):
    """An FMU asked to end the simulation at ``time`` (its last successful time; ``step_start`` where it cannot
    say), in the step from ``step_start``: fmi2Discard from doStep with fmi2Terminated true, FMI 3.0's
    terminateSimulation."""

    def __init__(self, instance: str, time: float, step_start: float, how: str):
        super().__init__(instance, time)
        self.instance, self.time, self.step_start, self.how = instance, time, step_start, how


# What the master is doing when it calls FMUs for all instances at once (for the watchdog's messages).
_EXCHANGE = (None, "the exchange of outputs to inputs (fmiGet/fmiSet)")
_SAVE = (None, "fmiGetFMUState")
_RESTORE = (None, "fmiSetFMUState")
_FREE = (None, "fmiFreeFMUState")
_split = split


def time_epsilon(t: float) -> float:
    """What two instants may differ by and still be one (8 ulps of 1 or of ``t``)."""
    return 8 * 2.220446049250313e-16 * (t if t > 1.0 else -t if t < -1.0 else 1.0)


class Master(Watchdog):
    """The co-simulation master; see the module docstring.

    ``max_steps`` bounds the number of communication steps a run may take on its grid, checked before it
    starts (``ValueError`` with the number).  ``timeout`` (seconds of wall-clock time, None: no limit) stops
    a run that takes longer: at the next point between FMU calls, with a ``MasterError`` whose ``result``
    holds the rows recorded so far (``complete=False``) and whose message names the FMU call that was
    running.  ``request_stop(reason)`` (thread- and signal-safe) stops a run the same way.  An FMU call
    that does not return within ``HANG_GRACE_SECONDS`` after such a stop is interrupted where Python can do
    it: an exception is raised in the simulating thread, which stops a PythonFMU slave's Python code (the
    FMU then reports an error, and the run ends with the stop's message).  A call blocked in native code
    cannot be interrupted from Python: after a second grace period ``on_hang(error)`` is called from the
    watchdog thread with the ``MasterError`` (partial result included), and the simulating thread stays
    blocked; the CLI's ``on_hang`` writes the partial result and ends the process.
    """

    def __init__(self, system: System, step: float = 1e-2, tolerance: float = 1e-10, fixed_step: bool = False,
                 profile: bool = False, timeout: float | None = None, max_steps: int = MAX_STEPS,
                 on_hang=None, integrator: IntegratorOptions | None = None, allow_nan: bool = False,
                 reuse_instances: bool = True, progress=None):
        if not (math.isfinite(step) and step > 0):
            raise ValueError(f"step = {step!r}; allowed: a finite communication step > 0 s")
        if not (math.isfinite(tolerance) and tolerance > 0):
            raise ValueError(f"tolerance = {tolerance!r}; allowed: a finite event-time tolerance > 0 s")
        if not fixed_step and not tolerance < step:
            raise ValueError(f"tolerance = {tolerance!r} s is not smaller than the step = {step!r} s: events "
                             "could not be located within a step; allowed: a tolerance < step")
        if timeout is not None and not (math.isfinite(timeout) and timeout > 0):
            raise ValueError(f"timeout = {timeout!r}; allowed: a finite number of seconds > 0, or None")
        if isinstance(max_steps, bool) or not isinstance(max_steps, int) or max_steps < 1:
            raise ValueError(f"max_steps = {max_steps!r}; allowed: an integer >= 1")
        self.system = system
        self.step = step
        self.tolerance = tolerance
        self.fixed_step = fixed_step
        self.profile = profile  # measure the time spent inside FMU calls (Statistics.fmu_seconds)
        self.timeout = timeout
        self.max_steps = max_steps
        self.on_hang = on_hang
        self.integrator = integrator if integrator is not None else IntegratorOptions()
        self.allow_nan = allow_nan  # False: an output that is NaN stops the run, naming it
        self.reuse_instances = reuse_instances  # False: fresh instances, freed after the run (fmu_cache)
        self.progress = progress  # progress(t): called after every communication step (e.g. a progress bar)
        self.slaves: dict[str, FmuInstance] = {}
        self.rows: list[tuple] = []
        self._init_watch()

    def steps_needed(self, start_time: float, stop_time: float) -> float:
        """The number of communication steps on the grid from ``start_time`` to ``stop_time`` (a float: it
        may be too large for any run, up to infinity)."""
        ratio = (stop_time - start_time) / self.step
        return float(max(1, math.ceil(ratio - 1e-9))) if math.isfinite(ratio) else math.inf

    def check_run(self, start_time: float, stop_time: float) -> None:
        """``ValueError`` for a run that could not proceed: non-finite times, a stop before the start, a
        step below the resolution of the times, or more than ``max_steps`` communication steps."""
        if not (math.isfinite(start_time) and math.isfinite(stop_time) and stop_time > start_time):
            raise ValueError(f"stop time {stop_time!r} must be finite and after the start time {start_time!r}")
        steps = self.steps_needed(start_time, stop_time)
        if steps > self.max_steps:
            raise ValueError(f"a run from {start_time!r} to {stop_time!r} s with step {self.step!r} s takes "
                             f"{steps:.6g} communication steps, above the limit of {self.max_steps} (raise it with "
                             "max_steps, on the command line --max-steps)")
        if stop_time + self.step == stop_time or start_time + self.step == start_time:
            raise ValueError(f"step = {self.step!r} s is below the resolution of the times {start_time!r} to "
                             f"{stop_time!r} s (adding it changes nothing)")

    @staticmethod
    def remove_extracted() -> None:
        """Remove the folders this process extracted FMUs to (``fmu_cache``; the libraries stay loaded, which
        on Linux is fine): for a process about to end without its atexit handlers (``os._exit``)."""
        fmu_cache.remove_folders()

    # --- set-up ---------------------------------------------------------------------------------------

    def _load(self) -> None:
        self.log = FmiLog()
        names = [spec.name for spec in self.system.instances]
        if len(set(names)) != len(names):
            raise MasterError(f"instance names must be unique: {names}")
        options = self.integrator.as_kwargs()
        for spec in self.system.instances:
            try:
                slave = open_instance(spec, self.log, self.profile, options, self.reuse_instances)
            except InstanceError as error:
                raise MasterError(str(error)) from error
            self.slaves[spec.name] = slave
            release_exit_guard(slave.slave)  # registered at exit once per library
        try:
            self._plan()
        except InstanceError as error:
            raise MasterError(str(error)) from error

    def _plan(self) -> None:
        """Resolve every name of the system once: what is connected, watched and recorded, in which order."""
        self.connections = [(self._ref(c.source, "output"), self._ref(c.target, "input"))
                            for c in self.system.connections]
        check_connections(self.system.connections, self.slaves)  # one source per input, types, units
        self.indicators = [(self._ref(i.variable, "output"), i) for i in self.system.indicators]
        self.time_sources = [self._ref(name, "output") for name in self.system.time_events]
        self.exchange_order = self._feedthrough_order()
        for (_, _), (target, variable) in self.connections:
            declared = target.variable(variable)
            if not connectable(declared):
                raise MasterError(
                    f"a connection into {target.name}.{variable}: it is {article(declared.variability)} "
                    f"{declared.variability} {declared.causality}, which FMI lets a master set only before the run "
                    f"(give it as a start value); connections go into inputs and tunable parameters")
        for what, refs, allowed in (("an event indicator", [ref for ref, _ in self.indicators], INDICATOR_FAMILIES),
                                    ("a time-event source", self.time_sources, ("real",)),
                                    ("an event hint", [self._ref(name, "output") for name in self.system.event_hints],
                                     ("real",))):
            for slave, variable in refs:
                declared = slave.variable(variable)
                if family(declared.type) not in allowed or declared.dimensions:
                    kinds = "Real (Float64, Float32)" if allowed == ("real",) else "a scalar of a Real, Integer, " \
                        "Enumeration or Boolean type"
                    raise MasterError(f"{slave.name}.{variable} is {article(declared.type)} {declared.type}"
                                      f"{' array' if declared.dimensions else ''} and cannot be {what}; allowed: "
                                      f"{kinds}")
        # Every value the loop needs is read once per exchange (``FmuInstance.read_values``) and taken from there.
        self._indicator_reads = [
            (indicator.variable, slave.values, slave.observe(variable), indicator.level, indicator.direction,
             family(slave.variable(variable).type) == "real")
            for (slave, variable), indicator in self.indicators
        ]
        self._time_reads = [(f"{slave.name}.{variable}", slave.values, slave.observe(variable))
                            for slave, variable in self.time_sources]
        self._hint_reads = [(slave.values, slave.observe(variable)) for slave, variable in
                            (self._ref(name, "output") for name in self.system.event_hints)]
        self._exchange_plan = self._plan_exchange()
        self._slave_list = list(self.slaves.values())
        # Instances that may stop at an event of their own step first, so that the others step straight to it.
        self._step_order = sorted(self._slave_list, key=lambda s: not s.may_stop_early)
        self._stopping_early = [s for s in self._slave_list if s.may_stop_early]
        self._announcing = [s for s in self._slave_list if s.announces_time_events]  # Model Exchange
        self._other_reads = [(slave, slave.read_others) for slave in self._slave_list if slave.read_others]
        self._row_parts = [(slave.name, slave.values, len(slave.outputs), slave.array_outputs, slave.row_values)
                           for slave in self._slave_list]
        columns = [f"{slave.name}.{column}" for slave in self._slave_list for column, _ in slave.columns()]
        kinds = [variable.type for slave in self._slave_list for _, variable in slave.columns()]
        self._real_columns = [] if self.allow_nan else [
            (position + 1, name) for position, (name, kind) in enumerate(zip(columns, kinds)) if family(kind) == "real"]
        self.roll_back = not self.fixed_step and bool(self.indicators)
        if self.roll_back:
            blind = [s.name for s in self.slaves.values() if not s.can_roll_back]
            if blind:
                warnings.warn(
                    f"FMU instance(s) {blind} cannot get and set their state (canGetAndSetFMUState=false): "
                    "state events are detected at communication points only, up to one step late",
                    stacklevel=5,  # the caller of simulate()
                )
                self.roll_back = False
        # Two instances that may stop early: the first may have to go back to where the second stopped.
        self._saves_states = self.roll_back or (
            len(self._stopping_early) > 1 and all(s.can_roll_back for s in self._stopping_early))

    def _ref(self, qualified: str, causality: str) -> tuple[FmuInstance, str]:
        instance, variable = _split(qualified)
        if instance not in self.slaves:
            raise MasterError(f"{qualified!r} names instance {instance!r}; instances: {list(self.slaves)}")
        slave = self.slaves[instance]
        found = slave.variable(variable)
        if causality == "input" and found.causality not in ("input", "parameter"):
            raise MasterError(f"{qualified!r} is an {found.causality}, not an input")
        if causality == "output" and found.causality not in ("output", "calculatedParameter", "local"):
            raise MasterError(f"{qualified!r} is a {found.causality}; an output is needed here")
        return slave, variable

    def _instance_order(self) -> list[str]:
        """The instances, each after those whose outputs feed its feedthrough inputs (an ``MasterError``
        names an algebraic loop)."""
        depends_on = {name: set() for name in self.slaves}
        for (source, _), (target, variable) in self.connections:
            if variable in target.feedthrough_inputs:  # an instance feeding itself through one is a loop too
                depends_on[target.name].add(source.name)
        order, visiting = [], set()

        def visit(name, path):
            if name in order:
                return
            if name in visiting:
                raise MasterError(f"algebraic loop through direct feedthrough: {' -> '.join([*path, name])}")
            visiting.add(name)
            for other in sorted(depends_on[name]):
                visit(other, [*path, name])
            visiting.discard(name)
            order.append(name)

        for name in self.slaves:
            visit(name, [])
        return order

    def _feedthrough_order(self) -> list[tuple]:
        """Connections sorted so that an instance's feedthrough inputs are set before its outputs are read."""
        rank = {name: i for i, name in enumerate(self._instance_order())}
        return sorted(self.connections, key=lambda c: rank[c[0][0].name])

    def _plan_exchange(self) -> list[tuple]:
        """The exchange as ``(instance, [(position in its values, write, "target.input"), ...])``, in the order
        of ``_instance_order``: an instance's values are read once its feedthrough inputs are set, and passed
        on from there."""
        plan = []
        for name in self._instance_order():
            source = self.slaves[name]
            transfers = [(source.observe(output, with_outputs=True), target.writer(variable),
                          f"{target.name}.{variable}")
                         for (slave, output), (target, variable) in self.exchange_order if slave is source]
            plan.append((source, transfers))
        return plan

    def _initialize(self, t0: float, stop: float) -> None:
        for spec in self.system.instances:
            slave = self.slaves[spec.name]
            values = self._start_values[spec.name]
            for phase in ("instantiated", "initialization"):
                if phase == "initialization":
                    self._call(slave, "enter initialization mode",
                               lambda s: s.enter_initialization(t0, stop, self.integrator.relative_tolerance))
                for name, value in values.items():
                    if slave.start_value_phase(name) == phase:
                        self._call(slave, f"setting start value {name} = {value!r}",
                                   lambda s, name=name, value=value: s.set(name, value))
        bound_targets = {_split(b.target)[0] for b in self.system.bindings}
        sources_first = sorted(self.slaves, key=lambda name: name in bound_targets)
        for name in sources_first:
            if name in bound_targets:
                for binding in self.system.bindings:
                    if _split(binding.target)[0] == name:
                        source, variable = self._ref(binding.source, "output")
                        target, target_variable = self._ref(binding.target, "input")
                        value = self._call(source, f"reading {binding.source} for the binding to {binding.target}",
                                           lambda s, variable=variable: s.get(variable))
                        self._call(target, f"setting {binding.target} from {binding.source}",
                                   lambda s, name=target_variable, value=value: s.set(name, value))
            self._call(self.slaves[name], "exit initialization mode", lambda s: s.exit_initialization())

    # --- the loop -------------------------------------------------------------------------------------

    def simulate(self, start_time: float = 0.0, stop_time: float = 1.0) -> SimulationResult:
        self.check_run(start_time, stop_time)
        self.slaves = {}
        self.stats = Statistics({})
        self.rows: list[tuple] = []
        self.parameters = {}
        self._ended_by = None
        self._last_crossing = None  # the time of the last state event seen (recorded or not)
        self._arrived_at_zero = None  # (indicator, direction) of the crossing the last step located onto 0
        self._activity = None
        self._loop_done = False  # every step taken: the result is complete whatever happens when closing
        self._reached = start_time  # the end of the step being taken (for messages)
        self._begin_watch()
        try:
            try:
                return self._simulate(start_time, stop_time)
            finally:
                self._end_watch()
        except _Interrupted:  # delivered outside an FMU call, or one interrupted while the instances were closed
            message = self._stop_message or "interrupted"
            raise MasterError(message, self._result(complete=self._loop_done, error=message),
                              self._stop_reason) from None

    def _simulate(self, start_time: float, stop_time: float) -> SimulationResult:
        try:
            self._enter((None, "loading and instantiating the FMUs"))
            self._load()
            self._activity = None
            self._check_start_values()
            self.stats = Statistics({name: 0 for name in self.slaves})
            self._initialize(start_time, stop_time)
            self.parameters = self._parameter_values()
            for slave in self.slaves.values():
                slave.fmu_seconds, slave.fmu_calls = 0.0, 0  # count the stepping loop only
            started = time.perf_counter()
            try:
                self._run(start_time, stop_time)
            except _Terminated as ended:  # a complete result that ends where the FMU ended it
                self._end_where_terminated(ended)
            self.stats.loop_seconds = time.perf_counter() - started
            self._loop_done = True
        except StartValueError:
            raise
        except MasterError as error:
            message = self._stop_message if self._stop_reason is not None else str(error)
            raise MasterError(message, self._result(complete=False, error=message), self._stop_reason) from None
        finally:
            self._activity = None
            for slave in self.slaves.values():
                self.stats.do_step_calls[slave.name] = slave.do_step_calls
                if slave.interface == MODEL_EXCHANGE:
                    self.stats.derivative_calls[slave.name] = slave.rhs_calls
                if self.profile:
                    self.stats.fmu_seconds[slave.name] = slave.fmu_seconds
                    self.stats.fmu_calls[slave.name] = slave.fmu_calls
            self._close_all()
        return self._result(complete=True)

    def _close_all(self) -> None:
        """fmiTerminate every instance, watched like any FMU call: one that hangs is interrupted by a timeout or a
        stop (then dropped: no FMI call after it), the others are still closed, and the interruption is raised
        once all are (the result of a run that took every step stays complete)."""
        interrupted = None
        for slave in self.slaves.values():
            self._enter((slave.name, "fmiTerminate"))
            try:
                slave.close()
            except _Interrupted as error:
                interrupted = error
                slave.drop()
            finally:
                self._activity = None
        if interrupted is not None:
            raise interrupted
        if self._stop_reason is not None and self._loop_done and sys.exc_info()[0] is None:
            # a call that PythonFMU ended with an error of its own when it was interrupted: still said
            message = self._stop_message or f"stopped by {self._stop_reason}"
            raise MasterError(message, self._result(complete=True, error=message), self._stop_reason)

    def _end_where_terminated(self, ended: _Terminated) -> None:
        """The last row where the FMU ended the simulation (its last successful time, with the values read
        there, as FMPy's simulate_fmu records it), and who ended it."""
        self._ended_by = f"instance {ended.instance!r} ended the simulation at t = {ended.time!r} s ({ended.how})"
        if ended.time > ended.step_start + time_epsilon(ended.time):
            self._read_values()
            self._record(ended.time)

    def _check_start_values(self) -> None:
        """Every start value converted to its variable's type, or a ``StartValueError`` naming it: an
        integer type takes a whole number in its range, a Boolean 0, 1, true or false, a Real a finite number,
        an array one such value per element."""
        self._start_values = {}
        for spec in self.system.instances:
            slave = self.slaves[spec.name]
            typed = self._start_values[spec.name] = {}
            for name, value in spec.start_values.items():
                try:
                    variable = slave.variable(name)
                except InstanceError as error:
                    raise StartValueError(str(error)) from None
                if not settable(variable):
                    names = sorted(v.name for v in slave.variables.values() if settable(v))
                    raise StartValueError(
                        f"start value {spec.name}.{name}: {spec.name}.{name} is {article(variable.causality)} "
                        f"{variable.causality} ({variable.variability}) and cannot be set; settable variables of "
                        f"{spec.name!r}: {', '.join(names)}")
                typed[name] = self._typed(spec.name, slave, variable, value)

    def _typed(self, instance: str, slave: FmuInstance, variable, value):
        kind, count = variable.type, variable_size(variable)
        if variable.dimensions:
            elements = list(value) if isinstance(value, (list, tuple)) else None
            if elements is None or len(elements) != count:
                raise StartValueError(f"start value {instance}.{variable.name} = {value!r}: {instance}.{variable.name} "
                                      f"is an array of {count} {kind}; allowed: a list of {count} values")
            return [self._typed(instance, slave, _Scalar(variable), element) for element in elements]
        converted = typed_start_value(kind, value, slave.fmi_version)
        if converted is None:
            raise StartValueError(f"start value {instance}.{variable.name} = {value!r}: {instance}.{variable.name} is "
                                  f"{article(kind)} {kind}; allowed: {allowed_values(kind, slave.fmi_version)}")
        return converted

    def _check_stop(self, t: float) -> None:
        if self._stop_reason is not None:
            message = self._stop_message or f"stopped by {self._stop_reason}"
            self._stop_message = f"{message}; stopped at t = {t!r} s"
            raise MasterError(self._stop_message)

    def _run(self, start: float, stop: float) -> None:
        h = self.step
        t = start
        n = 0  # index of the last grid point reached
        repeats = 0  # crossings located within the tolerance of the previous event
        self._exchange()
        indicator_values = self._indicator_values()
        self._record(t)
        step_limit = 2 * self.max_steps + 1000  # grid steps plus the steps cut at events
        end = stop - 1e-12 * max(1.0, abs(stop))
        while t < end:
            if self._stop_reason is not None:
                self._check_stop(t)
            if self.stats.steps > step_limit:
                raise MasterError(f"the run has taken {self.stats.steps} communication steps by t = {t!r} s, "
                                  f"more than twice max_steps = {self.max_steps}: events cut the steps too often")
            grid_next = min(start + (n + 1) * h, stop)
            target, firing = grid_next, []
            if not self.fixed_step:
                target, firing = self._next_time_events(t, grid_next)
            saved = self._save_states() if self._saves_states else None
            requested = target - t
            size = self._step_all(t, requested, saved)
            # An instance that stopped at an event of its own (every instance is then there) stops there again
            # only when the very same step is repeated: ``replay`` is what to repeat to get back to that event.
            replay = None
            if size < requested:
                target, firing, replay = t + size, [], requested
            pending = self._pending_events()
            if pending:  # a Model Exchange instance at an event it has not handled: first its left limit
                self._read_values()
            else:
                self._exchange()
            new_values = self._indicator_values()
            crossing = self._first_crossing(indicator_values, new_values)
            if crossing is not None and self.roll_back and not pending and replay is None \
                    and self._passes_through_zero(t, requested, saved, indicator_values, crossing):
                new_values = self._indicator_values()
                crossing = self._first_crossing(indicator_values, new_values)
            if crossing is not None and self.roll_back:
                if pending:
                    target, crossing = self._verify_at_pending(t, target - t, saved, indicator_values, crossing,
                                                               replay or requested)
                else:
                    target, crossing = self._locate(t, target - t, saved, indicator_values, crossing, replay=replay)
                firing = []
                pending = self._pending_events()
                new_values = self._indicator_values()
            if saved is not None:
                self._free_states(saved)
            if crossing is not None:  # (in fixed-step mode: detected, not located)
                repeats = self._add_state_event(target, crossing, repeats)
            if firing:
                self.stats.events.extend(LocatedEvent(target, name, 0, "time") for name in firing)
                self._record(target, held={_split(name)[0] for name in firing})
            if pending:
                new_values, repeats = self._handle_pending(target, pending, new_values, crossing, repeats)
            t = target
            self.stats.steps += 1
            if t >= grid_next - time_epsilon(grid_next):
                n += 1
                t = grid_next
            indicator_values = new_values
            self._arrived_at_zero = None
            if crossing is not None:
                self._settle_on_new_side(indicator_values, crossing, located=True)
            self._record(t)
            if self.progress is not None:
                self.progress(t)

    def _add_state_event(self, when: float, crossing: tuple[str, int], repeats: int, kind: str = "state") -> int:
        """Record a state event at ``when`` unless it is the one just recorded (two indicators of one event may
        cross a few ulps apart: that is still one event); returns how many crossings in a row each lay within the
        tolerance of the one before (an indicator that crosses again however short the step: each crossing is
        located up to a tolerance after the previous one, so that they drift apart, and one in a few is recorded)."""
        name, direction = crossing
        previous = [e for e in self.stats.events if e.kind == "state"][-1:]
        last, self._last_crossing = self._last_crossing, when
        repeats = repeats + 1 if last is not None and when - last <= self.tolerance and not self.fixed_step else 0
        if repeats > MAX_EVENTS_AT_ONE_INSTANT:
            raise MasterError(f"indicator {name} crosses again and again at t = {when!r} "
                              "(chattering): the co-simulation cannot go on")
        if not previous or when - previous[0].time > self.tolerance or self.fixed_step:
            self.stats.events.append(LocatedEvent(when, name, direction, kind))
        return repeats

    def _pending_events(self) -> list[FmuInstance]:
        return [slave for slave in self._stopping_early if slave.pending_event]

    def _handle_pending(self, when: float, pending: list, left_values: list, crossing, repeats: int):
        """The event a Model Exchange instance stopped at: its left limit (the current values) recorded, the
        event handled (event iteration), the outputs exchanged; a crossing of the master's own indicators from
        the left to the right limit is part of that event.  Returns the indicators' right-limit values."""
        self._record(when)
        for slave in pending:
            for name, direction, kind in slave.pending_descriptions():
                if kind == "time":
                    self.stats.events.append(LocatedEvent(when, name, 0, "time"))
                else:
                    repeats = self._add_state_event(when, (name, direction), repeats)
            try:
                self._call(slave, "the event iteration (fmiUpdateDiscreteStates)", lambda s: s.handle_event())
            except SimulationEnded as ended:
                raise _Terminated(slave.name, when, when, ended.how) from None
        self._exchange()
        right_values = self._indicator_values()
        jump = self._first_crossing(left_values, right_values)
        if jump is not None:
            repeats = self._add_state_event(when, jump, repeats)
            self._settle_on_new_side(right_values, jump)
        return right_values, repeats

    def _settle_on_new_side(self, values: list[float], crossing: tuple[str, int], located: bool = False) -> None:
        """Right after a located crossing a Real indicator can still sit, by round-off, on its old side; it is
        taken to be on its new side, so that the same crossing is not found again at once.  (Exactly zero is
        a side of its own: a gap clamped at zero in contact; one that got there is remembered, for
        ``_passes_through_zero``.)"""
        name, direction = crossing
        index = next(i for i, read in enumerate(self._indicator_reads) if read[0] == name)
        if self._indicator_reads[index][5] and direction * values[index] < 0:
            values[index] = direction * 5e-324
        elif self._indicator_reads[index][5] and values[index] == 0.0 and located:
            self._arrived_at_zero = (index, direction)

    def _passes_through_zero(self, t, size, saved, values_at_start, crossing) -> bool:
        """A Real indicator located onto exactly 0 at the event the last step ended at (a straight line's root,
        hit exactly) and now leaving 0 in the same direction is passing through: one crossing, not a second
        one.  One trial just after ``t`` tells that it left 0 at once (an indicator that rested at 0 first, or
        turns back, as a gap lifting off, has an event of its own); then the step is taken again whole and
        the indicator counts as on its new side.  Returns whether it was passing through."""
        if self._arrived_at_zero is None or saved is None:
            return False
        index, direction = self._arrived_at_zero
        if crossing != (self._indicator_reads[index][0], direction) or values_at_start[index] != 0.0:
            return False
        self.stats.rollbacks += 1
        self._restore_states(saved)
        self._step_all(t, 0.5 * self.tolerance)
        self._exchange()
        self.stats.location_trials += 1
        left = events.crossed(0.0, self._indicator_values()[index], direction)
        self._restore_states(saved)
        if left:
            values_at_start[index] = direction * 5e-324
        self._step_all(t, size)
        self._exchange()
        return bool(left)

    def _next_time_events(self, t: float, grid_next: float) -> tuple[float, list[str]]:
        """The end of the next step (the grid point, or an earlier announced time event) and the time-event
        sources that fire there.  Model Exchange instances announce theirs themselves (nextEventTime); they
        cut the step but are handled as the instance's own events (``_handle_pending``)."""
        after = t + time_epsilon(t)
        earliest = math.inf
        for _, values, position in self._time_reads:
            when = values[position]
            if after < when < earliest:
                earliest = when
        for slave in self._announcing:
            when = slave.next_event_time
            if after < when < earliest:
                earliest = when
        target = earliest if earliest < grid_next - time_epsilon(grid_next) else grid_next
        slack = time_epsilon(target)
        if earliest - target > slack:
            return target, []
        return target, [name for name, values, position in self._time_reads
                        if values[position] > after and abs(values[position] - target) <= slack]

    def _verify_at_pending(self, t, size, saved, values_at_start, crossing, replay):
        """A master indicator crossed in a step that ended at a Model Exchange instance's own event: one trial
        just before the event (by 0.45 of the tolerance) tells whether the crossing is that event's (then the
        step is taken again up to the event, which comes back pending) or an earlier one (located as usual)."""
        trial = size - 0.45 * self.tolerance
        if trial > 0.0:
            self.stats.rollbacks += 1
            self._restore_states(saved)
            self._step_all(t, trial)
            self._exchange()
            self.stats.location_trials += 1
            if self._first_crossing(values_at_start, self._indicator_values()) is not None:
                return self._locate(t, trial, saved, values_at_start, crossing, counted=True)
            self._restore_states(saved)
            self._step_all(t, replay)
            self._read_values()
        return t + size, crossing

    def _locate(self, t, size, saved, values_at_start, crossing, counted=False, replay=None):
        """Roll back and shrink the step onto the earliest crossing; leaves every instance at the event.  A step
        that ended at an instance's own event (``size``) is taken again as ``replay`` where the crossing is there."""
        if not counted:
            self.stats.rollbacks += 1
        first_name, _ = crossing
        index = next(i for i, read in enumerate(self._indicator_reads) if read[0] == first_name)
        _, values, position, level, _, is_real = self._indicator_reads[index]

        def tracked_value():
            return values[position] - level if is_real else None

        def event_at(trial):
            self._restore_states(saved)
            self._step_all(t, trial)
            self._exchange()
            self.stats.location_trials += 1
            found = self._first_crossing(values_at_start, self._indicator_values())
            return found is not None, tracked_value()

        start_value = values_at_start[index] if is_real else None
        hints = [when - t for values, position in self._hint_reads if 0.0 < (when := values[position]) - t <= size]
        if replay is not None:  # the instant an instance stopped at its own event: tried first, and verified
            hints.append(size)
        try:
            lo, hi, _ = events.locate(event_at, 0.0, start_value, size, tracked_value(), self.tolerance,
                                      guess=min(hints, default=None))
        except MasterError:
            raise
        except RuntimeError as error:  # the bracket could not be closed
            raise MasterError(f"locating the crossing of {first_name} in the step from t = {t!r} s: {error}") from None
        # The left limit (the state at lo), recorded with the event's time; then the very step that was seen
        # to cross (repeating it from the saved states gives the same result bit for bit).
        self._restore_states(saved)
        if lo > 0.0:
            self._step_all(t, lo)
            self._exchange()
            self._record(t + hi)
            self._restore_states(saved)
        else:  # the restored state: what was recorded at t, read again (the values hold the last trial's)
            self._read_values()
            self._record(t + hi)
        self._step_all(t, replay if replay is not None and hi == size else hi)
        self._exchange()
        found = self._first_crossing(values_at_start, self._indicator_values())
        return t + hi, (found if found is not None else crossing)

    # --- helpers --------------------------------------------------------------------------------------

    def _enter(self, activity: tuple) -> None:
        self._activity = activity
        self._seq += 1

    def _call(self, slave: FmuInstance, what: str, action):
        self._enter((slave.name, what))
        try:
            return action(slave)
        except FMICallException as error:
            raise self._failure(slave, what, error) from None
        except InstanceError as error:
            raise MasterError(f"instance {slave.name!r} ({slave.path.name}) failed in {what}: {error}") from None
        finally:
            self._activity = None

    def _failure(self, slave: FmuInstance, what: str, error: FMICallException) -> MasterError:
        """The error to stop with: the failed call and everything the FMU logged worse than OK."""
        slave.failed_fatally = getattr(error, "status", None) == 4
        told = [" ".join(str(m).split()) for m in self.log.problems(slave.name)]  # one line
        detail = ("; FMU log: " + " | ".join(told)) if told else " (the FMU logged no message)"
        return MasterError(f"instance {slave.name!r} ({slave.path.name}) failed in {what}: {str(error).rstrip('.')}"
                           f"{detail}")

    def _step_all(self, t: float, h: float, saved: list | None = None) -> float:
        """Step every instance from ``t`` by ``h``, those that may stop at an event of their own first; returns
        the step size reached: ``h``, or the shorter one at which one of them stopped (every instance is then
        there: one stepped before it that went further is set back and stepped again, from ``saved``)."""
        size = h
        done = []
        self._reached = t + h
        for slave in self._step_order:
            self._activity = (slave.name, "doStep", t, size)
            self._seq += 1
            logged = len(self.log.messages)
            try:
                reached = slave.do_step(t, size)
            except FMICallException as error:
                status = getattr(error, "status", None)
                # an FMU that ends the simulation ends it; one that logged an error with it has failed
                # (PythonFMU reports fmi2Terminated after any doStep that returned False)
                failed = any(m.instance == slave.name and m.status >= 3 for m in self.log.messages[logged:])
                if status == 2 and not failed and slave.asks_to_terminate():
                    self._end_others(t, slave, done, slave.last_successful_time())
                if status == 5:
                    raise MasterError(f"instance {slave.name!r} ({slave.path.name}) returned fmi2Pending from "
                                      f"doStep(t={t!r}, h={size!r}): asynchronous steps (canRunAsynchronuously) "
                                      "are not supported by this master") from None
                raise self._failure(slave, f"doStep(t={t!r}, h={size!r})", error) from None
            except InstanceError as error:  # a Model Exchange instance's solver that could not advance
                raise MasterError(f"instance {slave.name!r} ({slave.path.name}) failed in doStep(t={t!r}, "
                                  f"h={size!r}): {error}") from None
            except SimulationEnded as ended:
                self._end_others(t, slave, done, ended.time, ended.how)
            if reached is not None and reached - t < size:
                size = reached - t
                self._reached = reached
                if done:
                    self._step_again(done, t, size, saved, slave)
            done.append(slave)
        self._activity = None
        return size

    def _step_again(self, done: list, t: float, size: float, saved: list | None, stopper: FmuInstance) -> None:
        """Instances already stepped past where ``stopper`` stopped: set back and stepped to it."""
        if saved is None:
            raise MasterError(f"instance {stopper.name!r} stopped at an event of its own at t = {t + size!r} s, but "
                              f"{', '.join(s.name for s in done)} stepped past it already and cannot go back "
                              "(canGetAndSetFMUState=false)")
        states = dict(zip((s.name for s in self._slave_list), saved))
        for slave in done:
            self._call(slave, "fmiSetFMUState", lambda s: s.restore_state(states[s.name]))
            self._activity = (slave.name, "doStep", t, size)
            reached = slave.do_step(t, size)
            if reached is not None and reached - t < size:
                raise MasterError(f"instances {slave.name!r} and {stopper.name!r} stop at events of their own that "
                                  f"disagree: {reached!r} and {t + size!r} s")

    def _end_others(self, t: float, ender: FmuInstance, done: list, reached: float | None,
                    how: str = "fmi2Discard with fmi2Terminated"):
        """``ender`` ended the simulation at ``reached`` (None: it cannot say; then at ``t``): the instances not
        yet stepped follow it there, and the run ends (``_Terminated``)."""
        when = reached if reached is not None and math.isfinite(reached) and reached >= t else t
        if when > t:
            for slave in self._step_order:
                if slave is not ender and slave not in done:
                    self._activity = (slave.name, "doStep", t, when - t)
                    try:
                        slave.do_step(t, when - t)
                    except (FMICallException, SimulationEnded):
                        pass  # it ends too; its values there are read as they are
        self._activity = None
        raise _Terminated(ender.name, when, t, how) from None

    def _exchange(self) -> None:
        self._enter(_EXCHANGE)
        source = target = None
        try:
            for source, transfers in self._exchange_plan:
                values = source.read_values()
                for position, write, target in transfers:  # noqa: B007 - the failure names the target
                    write(values[position])
                target = None
            source = None
            for source, read_others in self._other_reads:  # noqa: B007 - the failure names the source
                read_others()
        except FMICallException as error:
            failed = self.slaves[_split(target)[0]] if target is not None else source
            what = f"setting {target}" if target is not None else "reading its outputs"
            raise self._failure(failed, f"the exchange ({what})", error) from None
        except SimulationEnded as ended:  # a Model Exchange instance, at an event its inputs caused: a last row
            raise _Terminated(source.name, source.time, -math.inf, ended.how) from None  # there (a right limit)
        except InstanceError as error:
            raise MasterError(f"instance {source.name!r} ({source.path.name}) failed in the exchange: {error}") \
                from None
        self._activity = None

    def _read_values(self) -> None:
        """Every instance's values read again (after a restore, or at an event's left limit), without setting
        any input and without handling any event."""
        self._enter(_EXCHANGE)
        source = None
        try:
            for source, _ in self._exchange_plan:
                source.read_left()
            for source, read_others in self._other_reads:  # noqa: B007 - the failure names the source
                read_others()
        except FMICallException as error:
            raise self._failure(source, "reading its outputs", error) from None
        self._activity = None

    def _indicator_values(self) -> list[float]:
        """Every indicator's value minus its level, after the exchange (outputs consistent with inputs)."""
        return [values[position] - level for _, values, position, level, _, _ in self._indicator_reads]

    def _first_crossing(self, before: list, after: list):
        for (name, _, _, _, direction, is_real), old, new in zip(self._indicator_reads, before, after):
            if old != new:
                if new != new and not self.allow_nan:  # NaN: no sign, no crossing to locate
                    raise MasterError(f"event indicator {name} is NaN at t = {self._reached!r} s (allowed: a number, "
                                      "or allow_nan=True, on the command line --allow-nan)")
                crossed = events.crossed(old, new, direction, is_real)
                if crossed:
                    return name, crossed
        return None

    def _save_states(self) -> list:
        self._enter(_SAVE)
        saved = []
        try:
            for slave in self._slave_list:
                saved.append(slave.save_state())
        except FMICallException as error:
            raise self._failure(slave, "fmiGetFMUState", error) from None
        self._activity = None
        return saved

    def _restore_states(self, saved: list) -> None:
        self._on_each_state(saved, "restore_state", _RESTORE, "fmiSetFMUState")

    def _free_states(self, saved: list) -> None:
        self._on_each_state(saved, "free_state", _FREE, "fmiFreeFMUState")

    def _on_each_state(self, saved: list, call: str, activity: tuple, function: str) -> None:
        """``slave.<call>(state)`` for every instance and its saved state."""
        self._enter(activity)
        try:
            for slave, state in zip(self._slave_list, saved):
                getattr(slave, call)(state)
        except FMICallException as error:
            raise self._failure(slave, function, error) from None
        self._activity = None

    def _record(self, t: float, held: set[str] = frozenset()) -> None:
        """Append a row; the outputs of the instances in ``held`` are those of the previous row (at their time
        event an FMU's outputs jump, and the left limit is what it held over the step)."""
        row = [t]
        previous = self.rows[-1] if held and self.rows else None
        for name, values, count, arrays, row_values in self._row_parts:
            if previous is not None and name in held:
                start = len(row)
                row.extend(previous[start:start + len(row_values())])
            elif arrays:
                row.extend(row_values())
            else:
                row.extend(values[:count])
        self.rows.append(tuple(row))
        for position, name in self._real_columns:
            if row[position] != row[position]:
                raise MasterError(f"{name} is NaN at t = {t!r} s (the row is kept; allowed: a number, or "
                                  "allow_nan=True, on the command line --allow-nan)")

    def _result(self, complete: bool, error: str | None = None) -> SimulationResult:
        dtypes = [("time", np.float64)]
        for slave in self.slaves.values():
            for column, v in slave.columns():
                dtypes.append((f"{slave.name}.{column}",
                               np.uint64 if v.type == "UInt64" else _DTYPES.get(family(v.type), np.int64)))
        values = np.array(self.rows, dtype=dtypes)
        return SimulationResult(values, self.stats, list(self.log.messages), complete, error, self.parameters,
                                getattr(self, "_ended_by", None))

    def _parameter_values(self) -> dict[str, float]:
        """Every scalar parameter and calculated parameter after initialization (watched: an FMU may hang here)."""
        values = {}
        for slave in self.slaves.values():
            names = [v.name for v in slave.variables.values()
                     if v.causality in ("parameter", "calculatedParameter")
                     and family(v.type) in ("real", "integer", "boolean") and not v.dimensions]
            read = self._call(slave, "reading its parameters after initialization",
                              lambda s, names=names: {name: s.get(name) for name in names})
            values.update({f"{slave.name}.{name}": value for name, value in read.items()})
        return values


_DTYPES = {"real": np.float64, "boolean": np.bool_, "string": object, "binary": object, "integer": np.int64}


class _Scalar:
    """One element of an array variable, for converting its start values."""

    def __init__(self, variable):
        self.name, self.type, self.dimensions = variable.name, variable.type, []

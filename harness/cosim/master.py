"""An FMI 2.0 co-simulation master on FMPy that locates state and time events between FMUs.

The system is a set of FMU instances, connections (output -> input), event indicators and time-event
sources (see ``System``).  The master steps on the grid ``t_n = t0 + n h``, counted, never accumulated.

Coupling.  At every communication point the outputs are exchanged in the order of direct feedthrough: an
instance whose outputs depend directly on an input (as declared in its ModelStructure) reads that input
first, so the controller answers a contact at the very instant it is seen.  Then every instance steps
over the same interval with its inputs held (zero-order hold, Jacobi stepping).  Inputs therefore change
only at communication points: an output that changes inside a step reaches its consumers at the end of the
step.  That delay is what event location removes: the step is cut at the event, so the change happens at a
communication point that lies on the event.

Events.  Before a step it is shortened to the earliest announced time event (an output holding the absolute
time of its FMU's next scheduled event).  After a step and the exchange (so that outputs are consistent
with the inputs) every indicator is compared with its value at the step's start; if one has crossed,
every instance is rolled back (fmi2GetFMUstate before the step, fmi2SetFMUstate to retry) and the earliest
crossing is located on the step size to ``tolerance`` (``events.locate``).  The master then steps onto the
event, exchanges the outputs and goes on.  An instance that cannot get and set its state leaves events to
be detected at communication points only (a warning names it).  ``fixed_step=True`` does no cutting and
no location, like the masters this one is compared with.
"""

from __future__ import annotations

import atexit
import ctypes
import math
import threading
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pythonfmu  # noqa: F401 - see below
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2Boolean,
    fmi2Discard,
    fmi2Error,
    fmi2False,
    fmi2FMUstate,
    fmi2Integer,
    fmi2Pending,
    fmi2Real,
    fmi2String,
    fmi2Terminated,
    fmi2ValueReference,
    fmi2Warning,
)

from harness.cosim import events, fmu_cache
from harness.cosim.connections import check_instances as check_connections
from harness.cosim.fmi_log import FmiLog

# Every PythonFMU FMU ships a copy of pythonfmu in its resources/ and imports it by that name when it is
# instantiated. Importing the installed package first makes every FMU in this process use it, and keeps
# build_fmu.py from picking up a copy without binaries (it would then build FMUs that cannot run).

MAX_EVENTS_AT_ONE_INSTANT = 20
MAX_STEPS = 10_000_000  # communication steps a run may take, by default (Master(max_steps=...), --max-steps)
HANG_GRACE_SECONDS = 2.0  # how long a stop request waits for an FMU call to return before escalating


class _Terminated(Exception):
    """An FMU asked to end the simulation (fmi2Discard from doStep, fmi2Terminated true) at ``time``."""

    def __init__(self, instance: str, time: float):
        super().__init__(instance, time)
        self.instance, self.time = instance, time


class MasterError(RuntimeError):
    """A co-simulation that cannot go on; ``result`` holds what was recorded until then (may be None);
    ``stopped_by`` is the reason given to ``Master.request_stop`` (e.g. "SIGINT") or "timeout", if that is
    why the run stopped."""

    def __init__(self, message: str, result: SimulationResult | None = None, stopped_by: str | None = None):
        super().__init__(message)
        self.result = result
        self.stopped_by = stopped_by


class StartValueError(MasterError, ValueError):
    """A start value that does not fit its variable (a non-integer for an Integer, ...); nothing has run."""


class _Interrupted(BaseException):
    """Raised asynchronously in the simulating thread by the watchdog, inside an FMU call that does not
    return (PythonFMU runs the slave's Python code in that thread, where it can be raised)."""


@dataclass(frozen=True)
class Instance:
    name: str
    fmu: Path | str
    start_values: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class Connection:
    source: str  # "instance.output"
    target: str  # "instance.input"


@dataclass(frozen=True)
class ParameterBinding:
    """A (calculated) parameter of one instance that sets a parameter of another at initialization."""

    source: str
    target: str


@dataclass(frozen=True)
class EventIndicator:
    """A state event where ``variable - level`` changes sign (Integer/Boolean: where it changes)."""

    variable: str  # "instance.output"
    direction: int = 0  # +1 rising, -1 falling, 0 both
    level: float = 0.0


@dataclass(frozen=True)
class System:
    instances: list[Instance]
    connections: list[Connection] = field(default_factory=list)
    indicators: list[EventIndicator] = field(default_factory=list)
    time_events: list[str] = field(default_factory=list)  # outputs holding an absolute next-event time
    bindings: list[ParameterBinding] = field(default_factory=list)
    # outputs holding the absolute time of the first event the FMU located inside its last step (anything
    # outside the step: none); tried first, and verified, when a crossing is located
    event_hints: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class LocatedEvent:
    time: float
    indicator: str  # the indicator's variable, or the time-event source
    direction: int  # +1 rising, -1 falling, 0 for a time event
    kind: str  # "state" or "time"


@dataclass
class Statistics:
    do_step_calls: dict[str, int]
    rollbacks: int = 0
    location_trials: int = 0
    steps: int = 0
    events: list[LocatedEvent] = field(default_factory=list)
    fmu_seconds: dict[str, float] = field(default_factory=dict)  # inside FMU calls, when profiling
    fmu_calls: dict[str, int] = field(default_factory=dict)  # FMI calls timed, when profiling
    loop_seconds: float = 0.0  # the stepping loop, from the first exchange to the last row

    def as_dict(self) -> dict:
        return {
            "do_step_calls": dict(self.do_step_calls),
            "rollbacks": self.rollbacks,
            "location_trials": self.location_trials,
            "communication_steps": self.steps,
            "fmu_seconds": dict(self.fmu_seconds),
            "fmu_calls": dict(self.fmu_calls),
            "loop_seconds": self.loop_seconds,
            "events": [{"time": e.time, "indicator": e.indicator, "direction": e.direction, "kind": e.kind}
                       for e in self.events],
        }


@dataclass
class SimulationResult:
    """``values``: structured array with ``time`` first, then ``instance.variable`` for every output."""

    values: np.ndarray
    statistics: Statistics
    messages: list
    complete: bool = True
    error: str | None = None
    parameters: dict[str, float] = field(default_factory=dict)  # "instance.name": value after initialization
    ended_by: str | None = None  # set where an FMU ended the run before the stop time (the result is complete)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.values[name]


def release(slave: FMU2Slave) -> None:
    """fmi2Terminate and fmi2FreeInstance, then ``release_exit_guard``; the library stays loaded."""
    try:
        slave.terminate()
    finally:
        slave.fmi2FreeInstance(slave.component)
        release_exit_guard(slave)


def release_exit_guard(slave: FMU2Slave) -> None:
    """Have Python's exit empty the static ``PyState`` pointer of a PythonFMU 0.7.0 binary (other FMUs:
    nothing to do), once per library.

    Such a library is never unloaded, and at process exit that pointer is freed by one destructor and then
    written by another (README, Known limits); calling the exported ``finalizePythonInterpreter`` first, while
    Python finalizes, leaves both with nothing to do.  Not at once: called after every freed instance while
    the process goes on, it made the garbage collector crash later (a test session segfaulted in 3 of 3 runs).
    """
    release_guard = getattr(slave.dll, "finalizePythonInterpreter", None)
    if release_guard is not None and id(slave.dll) not in _GUARDED_LIBRARIES:
        _GUARDED_LIBRARIES[id(slave.dll)] = slave.dll  # kept: the library stays loaded anyway
        release_guard.restype = None
        atexit.register(release_guard)


_GUARDED_LIBRARIES: dict[int, object] = {}


def _split(qualified: str) -> tuple[str, str]:
    instance, dot, variable = qualified.partition(".")
    if not dot:
        raise ValueError(f"{qualified!r} must be written instance.variable")
    return instance, variable


INT32 = (-2**31, 2**31 - 1)

# What the master is doing when it calls FMUs for all instances at once (for the watchdog's messages).
_EXCHANGE = (None, "the exchange of outputs to inputs (fmi2Get/fmi2Set)")
_SAVE = (None, "fmi2GetFMUstate")
_RESTORE = (None, "fmi2SetFMUstate")
_FREE = (None, "fmi2FreeFMUstate")


def time_epsilon(t: float) -> float:
    """What two instants may differ by and still be one (8 ulps of 1 or of ``t``)."""
    return 8 * 2.220446049250313e-16 * (t if t > 1.0 else -t if t < -1.0 else 1.0)


def _describe(activity: tuple) -> str:
    """An activity (instance or None, call[, t, h]) as words."""
    name, call, *step = activity
    if step:
        call = f"{call}(t={step[0]!r}, h={step[1]!r})"
    return f"the master was in {call}" if name is None else f"instance {name!r} was in {call}"


def settable(variable) -> bool:
    """Whether FMI 2.0 lets a master set ``variable`` before or during initialization: a parameter or input,
    or any variable with initial exact or approx, but never a constant or a calculated parameter."""
    if variable.variability == "constant" or variable.causality == "calculatedParameter":
        return False
    return variable.causality in ("parameter", "input") or variable.initial in ("exact", "approx")


def connectable(variable) -> bool:
    """Whether a connection may set ``variable`` between steps: an input, or a tunable parameter (FMI 2.0
    lets a master set nothing else after initialization)."""
    return variable.causality == "input" or (variable.causality == "parameter" and variable.variability == "tunable")


INDICATOR_TYPES = ("Real", "Integer", "Enumeration", "Boolean")  # what an event indicator may be


def article(word: str) -> str:
    return "an" if word[:1] in "aeiou" else "a"


def _typed_start_value(kind: str, value):
    """``value`` as a start value of an FMI variable of type ``kind``, or None if it does not fit."""
    if kind in ("Integer", "Enumeration"):
        if isinstance(value, bool):
            return None
        try:
            number = float(value) if not isinstance(value, int) else value
        except (TypeError, ValueError):
            return None
        if isinstance(number, float) and not (math.isfinite(number) and number.is_integer()):
            return None
        number = int(number)
        return number if INT32[0] <= number <= INT32[1] else None
    if kind == "Boolean":
        if isinstance(value, str):
            return {"true": True, "false": False, "1": True, "0": False}.get(value.strip().lower())
        if isinstance(value, (bool, int, float)) and value in (0, 1):
            return bool(value)
        return None
    if kind == "String":
        return value if isinstance(value, str) else None
    if kind == "Real":
        if isinstance(value, bool):
            return None
        try:
            number = float(value)
        except (TypeError, ValueError):
            return None
        return number if math.isfinite(number) else None
    return value


class _Slave:
    """One FMU instance: FMU2Slave plus its variables, log and call counter."""

    FMI_CALLS = ("doStep", "getReal", "setReal", "getInteger", "setInteger", "getBoolean", "setBoolean",
                 "getFMUstate", "setFMUstate", "freeFMUstate")

    def __init__(self, spec: Instance, log: FmiLog, profile: bool = False):
        try:
            fmu = fmu_cache.load(spec.fmu)
        except fmu_cache.FmuLoadError as error:
            raise MasterError(f"instance {spec.name!r}: {error}") from error
        self.name = spec.name
        self.path = Path(spec.fmu)
        self.description = fmu.description
        self.variables = fmu.variables
        self.can_roll_back = fmu.can_roll_back
        self.feedthrough_inputs = fmu.feedthrough_inputs
        self.outputs = fmu.outputs
        self.do_step_calls = 0
        self.failed_fatally = False  # after fmi2Fatal no other call is allowed, not even fmi2FreeInstance
        self.log = log
        try:
            self._instance = fmu_cache.acquire(fmu, spec.name, log)
        except Exception as error:  # noqa: BLE001 - a missing binary, a refused instantiation, ...
            told = " | ".join(str(m) for m in log.problems(spec.name))
            raise MasterError(f"instance {spec.name!r}: cannot load {str(self.path)!r}: {error}"
                              + (f"; FMU log: {told}" if told else "")) from error
        self.slave = self._instance.slave
        release_exit_guard(self.slave)  # registered at exit once per library
        self.fmu_seconds = 0.0  # time spent inside FMU calls (through FMPy), when profiling
        self.fmu_calls = 0
        self.profile = profile
        if profile:
            for name in self.FMI_CALLS:
                setattr(self.slave, name, self._timed(getattr(self.slave, name)))
        unsupported = sorted({v.type for v in self.outputs} - set(self._GET))
        if unsupported:
            self.close()
            raise MasterError(f"{self.name}: outputs of type {', '.join(unsupported)} are not supported")
        # What the master reads once per exchange: the outputs (recorded; ``read_values``, in the order of
        # feedthrough), then any other variable it watches (an indicator that is a local: ``read_others``, after
        # every input is set, as FMI declares no dependencies for them).  Both fill ``values`` in place.
        self.observed = list(self.outputs)
        self._with_outputs: set[int] = set(range(len(self.outputs)))  # other positions read with the outputs
        self.values: list = []
        self._make_readers()
        self.do_step = self._make_do_step()
        self.save_state, self.restore_state, self.free_state = self._make_state_calls()

    def asks_to_terminate(self) -> bool:
        """After fmi2Discard: whether the FMU wants the simulation to end (fmi2GetBooleanStatus(fmi2Terminated);
        an FMU that cannot say does not)."""
        try:
            return bool(self.slave.getBooleanStatus(fmi2Terminated))
        except Exception:  # noqa: BLE001 - the status function is optional in effect (PythonFMU: fmi2Error)
            return False

    def close(self) -> None:
        """fmi2Terminate, and give the instance back to the process's pool (fmu_cache) for reuse."""
        for name in self.FMI_CALLS:  # the profiling wrappers belong to this run only
            self.slave.__dict__.pop(name, None)
        if self.failed_fatally or self._instance.relay.fatal:  # no FMI call is allowed after fmi2Fatal
            fmu_cache.discard(self._instance)
            return
        try:
            self.slave.terminate()
        except Exception:  # noqa: BLE001 - an instance that failed may refuse to terminate; fmi2Reset decides
            pass
        fmu_cache.give_back(self._instance)

    def _timed(self, call):
        def timed(*args, **kwargs):
            self.fmu_calls += 1
            started = time.perf_counter()
            try:
                return call(*args, **kwargs)
            finally:
                self.fmu_seconds += time.perf_counter() - started

        return timed

    def variable(self, name: str):
        if name not in self.variables:
            import difflib

            close = difflib.get_close_matches(name, list(self.variables), n=4, cutoff=0.5)
            hint = f"; close names: {', '.join(close)}" if close else ""
            raise MasterError(f"instance {self.name!r} ({self.path.name}) has no variable {name!r}{hint}")
        return self.variables[name]

    def get(self, name: str):
        return self.reader(name)()

    def set(self, name: str, value) -> None:
        self.writer(name)(value)

    # The stepping loop reads and writes one variable or one batch at a time, thousands of times per run:
    # each call below fills ctypes arrays made once and calls the library's function directly, with FMPy's
    # status check (FMICallException above fmi2Warning).  With profiling on they go through FMPy's methods,
    # which the profiler times.

    _GET = {"Real": ("fmi2GetReal", fmi2Real), "Integer": ("fmi2GetInteger", fmi2Integer),
            "Enumeration": ("fmi2GetInteger", fmi2Integer), "Boolean": ("fmi2GetBoolean", fmi2Boolean),
            "String": ("fmi2GetString", fmi2String)}
    _SET = {"Real": ("fmi2SetReal", fmi2Real, float), "Integer": ("fmi2SetInteger", fmi2Integer, int),
            "Enumeration": ("fmi2SetInteger", fmi2Integer, int),
            "Boolean": ("fmi2SetBoolean", fmi2Boolean, lambda value: 1 if value else 0),
            "String": ("fmi2SetString", fmi2String, lambda value: str(value).encode("utf-8"))}

    def _direct(self, function: str):
        call, component = self.slave._functions[function], self.slave.component

        def checked(*args):
            status = call(component, *args)
            if status > fmi2Warning:
                raise FMICallException(function=function, status=status)

        return checked

    def _typed_get(self, kind: str):
        """FMPy's method that reads a list of value references of one type (the profiled path)."""
        if kind not in self._GET:
            raise MasterError(f"{self.name}: variables of type {kind} are not supported")
        return {"Real": self.slave.getReal, "Boolean": self.slave.getBoolean,
                "String": self.slave.getString}.get(kind, self.slave.getInteger)

    def reader(self, name: str):
        """A call without arguments that reads one variable (resolved once, for the stepping loop)."""
        v = self.variable(name)
        if v.type not in self._GET:
            raise MasterError(f"{self.name}.{name}: type {v.type} is not supported")
        if self.profile:
            get, refs = self._typed_get(v.type), [v.valueReference]
            if v.type == "Boolean":
                return lambda: bool(get(refs)[0])
            if v.type == "String":  # FMPy's getString gives bytes
                return lambda: (get(refs)[0] or b"").decode("utf-8")
            return lambda: get(refs)[0]
        function, ctype = self._GET[v.type]
        call, ref, value = self._direct(function), (fmi2ValueReference * 1)(v.valueReference), (ctype * 1)()

        def read():
            call(ref, 1, value)
            return value[0]

        if v.type == "Boolean":
            return lambda: bool(read())
        if v.type == "String":  # the FMU owns the text only until its next call: copied at once
            return lambda: (read() or b"").decode("utf-8")
        return read

    def writer(self, name: str):
        v = self.variable(name)
        if v.type not in self._SET:
            raise MasterError(f"{self.name}.{name}: type {v.type} is not supported")
        function, ctype, cast = self._SET[v.type]
        if self.profile:
            put = getattr(self.slave, "s" + function[5:])  # setReal, setInteger, setBoolean, setString
            refs = [v.valueReference]
            if v.type == "String":  # FMPy encodes it
                return lambda value: put(refs, [str(value)])
            return lambda value: put(refs, [cast(value)])
        call, component = self.slave._functions[function], self.slave.component
        ref, slot = (fmi2ValueReference * 1)(v.valueReference), (ctype * 1)()

        def write(value):
            slot[0] = cast(value)
            status = call(component, ref, 1, slot)
            if status > fmi2Warning:
                raise FMICallException(function=function, status=status)

        return write

    def _batch_reader(self, kind: str, refs: list[int]):
        if self.profile:
            get = self._typed_get(kind)
            if kind == "String":  # FMPy's getString gives bytes
                return lambda: [(text or b"").decode("utf-8") for text in get(refs)]
            return lambda: get(refs)
        function, ctype = self._GET[kind]
        call, n = self._direct(function), len(refs)
        references, values = (fmi2ValueReference * n)(*refs), (ctype * n)()

        def read():
            call(references, n, values)
            return values[:]

        if kind == "String":
            return lambda: [(text or b"").decode("utf-8") for text in read()]
        return read

    def observe(self, name: str, with_outputs: bool = False) -> int:
        """The position of variable ``name`` in ``values``, added to what is read if it is not an output: with
        the outputs (``read_values``; a connection's source) or after the exchange (``read_others``)."""
        position = next((i for i, v in enumerate(self.observed) if v.name == name), None)
        if position is None:
            self.observed.append(self.variable(name))
            position = len(self.observed) - 1
        if with_outputs:
            self._with_outputs.add(position)
        self._make_readers()
        return position

    def _make_readers(self) -> None:
        self.values[:] = [None] * len(self.observed)
        others = [i for i in range(len(self.observed)) if i not in self._with_outputs]
        self.read_values = self._values_reader(sorted(self._with_outputs))
        self.read_others = self._values_reader(others) if others else None

    def _values_reader(self, positions):
        """A call that reads the observed variables at ``positions``, one FMI call per type, into ``values`` (in
        place: the master binds the list once) and returns it."""
        positions_of: dict[str, list[int]] = {}
        for position in positions:
            positions_of.setdefault(self.observed[position].type, []).append(position)
        values = self.values
        if self.profile:
            batches = [(self._batch_reader(kind, [self.observed[i].valueReference for i in positions]), positions)
                       for kind, positions in positions_of.items()]

            def read_profiled():
                for read, positions in batches:
                    for position, value in zip(positions, read()):
                        values[position] = value
                return values

            return read_profiled
        # The stepping loop's hottest path: one frame per instance, the library's functions called directly.
        component, direct = self.slave.component, []
        for kind, positions in positions_of.items():
            function, ctype = self._GET[kind]
            n = len(positions)
            contiguous = positions == list(range(positions[0], positions[0] + n)) and kind != "String"
            direct.append((self.slave._functions[function], (fmi2ValueReference * n)(
                *[self.observed[i].valueReference for i in positions]), n, (ctype * n)(), function,
                slice(positions[0], positions[0] + n) if contiguous else positions, kind == "String"))

        def read_values():
            for call, references, n, array, function, where, is_text in direct:
                status = call(component, references, n, array)
                if status > fmi2Warning:
                    raise FMICallException(function=function, status=status)
                if where.__class__ is slice:
                    values[where] = array
                else:  # the FMU owns a text only until its next call: copied at once
                    for position, value in zip(where, array):
                        values[position] = (value or b"").decode("utf-8") if is_text else value
            return values

        return read_values

    def _make_state_calls(self):
        """fmi2GetFMUstate (returns the state), fmi2SetFMUstate and fmi2FreeFMUstate as direct calls."""
        if self.profile or not self.can_roll_back:
            return self.slave.getFMUstate, self.slave.setFMUstate, self.slave.freeFMUstate
        functions, component, byref = self.slave._functions, self.slave.component, ctypes.byref
        get, free = functions["fmi2GetFMUstate"], functions["fmi2FreeFMUstate"]

        def save():
            state = fmi2FMUstate()
            status = get(component, byref(state))
            if status > fmi2Warning:
                raise FMICallException(function="fmi2GetFMUstate", status=status)
            return state

        def release(state):
            status = free(component, byref(state))
            if status > fmi2Warning:
                raise FMICallException(function="fmi2FreeFMUstate", status=status)

        return save, self._direct("fmi2SetFMUstate"), release

    def _make_do_step(self):
        """doStep(t, h), counted."""
        if self.profile:
            def do_step_profiled(t, h):
                self.do_step_calls += 1
                self.slave.doStep(currentCommunicationPoint=t, communicationStepSize=h,
                                  noSetFMUStatePriorToCurrentPoint=False)

            return do_step_profiled
        call, component = self.slave._functions["fmi2DoStep"], self.slave.component

        def do_step(t, h):
            self.do_step_calls += 1
            status = call(component, t, h, fmi2False)
            if status > fmi2Warning:
                raise FMICallException(function="fmi2DoStep", status=status)

        return do_step


class Master:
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
                 on_hang=None, progress=None):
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
        self.progress = progress  # progress(t): called after every communication step (e.g. a progress bar)
        self.slaves: dict[str, _Slave] = {}
        self.rows: list[tuple] = []
        self._activity = None  # (instance, FMU call) while inside one, else None; read by the watchdog
        self._stop_reason: str | None = None
        self._stop_message: str | None = None
        self._watch_lock = threading.RLock()
        self._seq = 0  # counts FMU calls entered, so that the watchdog can tell one call from the next
        self._running = False
        self._pending_stop: str | None = None
        self._timers: list[threading.Timer] = []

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

    # --- stopping ---------------------------------------------------------------------------------------

    def request_stop(self, reason: str = "stop requested") -> None:
        """Stop the running simulation at the next point between FMU calls (safe to call from a signal
        handler or another thread).  Requested while no run is going on, it stops the next run at once."""
        with self._watch_lock:
            if not self._running:
                self._pending_stop = reason
                return
            if self._stop_reason is not None:
                return
            self._stop_reason = reason
            self._stop_message = self._describe_stop(reason)
            self._start_timer(HANG_GRACE_SECONDS, self._escalate, self._activity, self._seq, 1)

    def _describe_stop(self, reason: str) -> str:
        what = f"timeout of {self.timeout!r} s exceeded" if reason == "timeout" else f"stopped by {reason}"
        activity = self._activity
        return what if activity is None else f"{what} while {_describe(activity)}"

    def _start_timer(self, seconds: float, action, *args) -> None:
        timer = threading.Timer(seconds, action, args)
        timer.daemon = True
        self._timers.append(timer)
        timer.start()

    def _expire(self) -> None:
        self.request_stop("timeout")

    def _escalate(self, activity, seq: int, attempt: int) -> None:
        """The stop was requested ``HANG_GRACE_SECONDS`` ago; if the same FMU call is still running, interrupt
        it (first attempt) or give up on it (second)."""
        with self._watch_lock:
            if not self._running or activity is None or self._activity is not activity or self._seq != seq:
                return
            if attempt == 1:
                self._stop_message += f" (the call did not return within {HANG_GRACE_SECONDS:g} s of the stop)"
                ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(self._thread), ctypes.py_object(_Interrupted))
                self._interrupted = True
                self._start_timer(HANG_GRACE_SECONDS, self._escalate, activity, seq, 2)
                return
            message = (f"{self._stop_message}; it could not be interrupted and had still not returned "
                       f"{2 * HANG_GRACE_SECONDS:g} s after the stop")
            error = MasterError(message, self._result(complete=False, error=message), self._stop_reason)
        if self.on_hang is not None:
            self.on_hang(error)

    def _begin_watch(self) -> None:
        with self._watch_lock:
            self._running = True
            self._stop_reason = self._stop_message = None
            self._interrupted = False
            self._thread = threading.get_ident()
            pending, self._pending_stop = self._pending_stop, None
            if pending is not None:
                self._stop_reason, self._stop_message = pending, self._describe_stop(pending)
        if self.timeout is not None:
            self._start_timer(self.timeout, self._expire)

    def _end_watch(self) -> None:
        with self._watch_lock:
            self._running = False
            for timer in self._timers:
                timer.cancel()
            self._timers = []
            if self._interrupted:  # an interruption raised but not yet delivered must not escape
                ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(self._thread), None)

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
        for spec in self.system.instances:
            self.slaves[spec.name] = _Slave(spec, self.log, self.profile)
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
        for what, refs, allowed in (("an event indicator", [ref for ref, _ in self.indicators], INDICATOR_TYPES),
                                    ("a time-event source", self.time_sources, ("Real",)),
                                    ("an event hint", [self._ref(name, "output") for name in self.system.event_hints],
                                     ("Real",))):
            for slave, variable in refs:
                kind = slave.variable(variable).type
                if kind not in allowed:
                    raise MasterError(f"{slave.name}.{variable} is a {kind} and cannot be {what}; allowed: "
                                      f"{', '.join(allowed)}")
        # Every value the loop needs is read once per exchange (``_Slave.read_values``) and taken from there.
        self._indicator_reads = [
            (indicator.variable, slave.values, slave.observe(variable), indicator.level, indicator.direction,
             slave.variable(variable).type == "Real")
            for (slave, variable), indicator in self.indicators
        ]
        self._time_reads = [(f"{slave.name}.{variable}", slave.values, slave.observe(variable))
                            for slave, variable in self.time_sources]
        self._hint_reads = [(slave.values, slave.observe(variable)) for slave, variable in
                            (self._ref(name, "output") for name in self.system.event_hints)]
        self._exchange_plan = self._plan_exchange()
        self._slave_list = list(self.slaves.values())
        self._other_reads = [(slave, slave.read_others) for slave in self._slave_list if slave.read_others]
        self._row_parts = [(slave.name, slave.values, len(slave.outputs)) for slave in self._slave_list]
        self.roll_back = not self.fixed_step and bool(self.indicators)
        if self.roll_back:
            blind = [s.name for s in self.slaves.values() if not s.can_roll_back]
            if blind:
                warnings.warn(
                    f"FMU instance(s) {blind} cannot get and set their state (canGetAndSetFMUstate=false): "
                    "state events are detected at communication points only, up to one step late",
                    stacklevel=3,
                )
                self.roll_back = False

    def _ref(self, qualified: str, causality: str) -> tuple[_Slave, str]:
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
        for slave in self.slaves.values():
            self._call(slave, "setup experiment", lambda s: s.slave.setupExperiment(startTime=t0, stopTime=stop))
            self._call(slave, "enter initialization mode", lambda s: s.slave.enterInitializationMode())
        for spec in self.system.instances:
            slave = self.slaves[spec.name]
            for name, value in self._start_values[spec.name].items():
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
                        target.set(target_variable, source.get(variable))
            self._call(self.slaves[name], "exit initialization mode", lambda s: s.slave.exitInitializationMode())

    # --- the loop -------------------------------------------------------------------------------------

    def simulate(self, start_time: float = 0.0, stop_time: float = 1.0) -> SimulationResult:
        self.check_run(start_time, stop_time)
        self.slaves = {}
        self.stats = Statistics({})
        self.rows: list[tuple] = []
        self.parameters = {}
        self._ended_by = None
        self._activity = None
        self._begin_watch()
        try:
            try:
                return self._simulate(start_time, stop_time)
            finally:
                self._end_watch()
        except _Interrupted:  # delivered outside an FMU call
            message = self._stop_message or "interrupted"
            raise MasterError(message, self._result(complete=False, error=message), self._stop_reason) from None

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
                self._ended_by = (f"instance {ended.instance!r} ended the simulation at t = {ended.time!r} s "
                                  "(fmi2Discard with fmi2Terminated)")
            self.stats.loop_seconds = time.perf_counter() - started
        except StartValueError:
            raise
        except MasterError as error:
            message = self._stop_message if self._stop_reason is not None else str(error)
            raise MasterError(message, self._result(complete=False, error=message), self._stop_reason) from None
        finally:
            self._activity = None
            for slave in self.slaves.values():
                self.stats.do_step_calls[slave.name] = slave.do_step_calls
                if self.profile:
                    self.stats.fmu_seconds[slave.name] = slave.fmu_seconds
                    self.stats.fmu_calls[slave.name] = slave.fmu_calls
                slave.close()
        return self._result(complete=True)

    def _check_start_values(self) -> None:
        """Every start value converted to its variable's type, or a ``StartValueError`` naming it: an
        Integer or Enumeration takes a whole number in the 32-bit range, a Boolean 0, 1, true or false, a
        Real a finite number."""
        self._start_values = {}
        for spec in self.system.instances:
            slave = self.slaves[spec.name]
            typed = self._start_values[spec.name] = {}
            for name, value in spec.start_values.items():
                variable = slave.variable(name)
                if not settable(variable):
                    names = sorted(v.name for v in slave.variables.values() if settable(v))
                    raise StartValueError(
                        f"start value {spec.name}.{name}: {spec.name}.{name} is {article(variable.causality)} "
                        f"{variable.causality} ({variable.variability}) and cannot be set; settable variables of "
                        f"{spec.name!r}: {', '.join(names)}")
                kind = variable.type
                converted = _typed_start_value(kind, value)
                if converted is None:
                    allowed = {"Integer": "a whole number from -2147483648 to 2147483647",
                               "Enumeration": "a whole number from -2147483648 to 2147483647",
                               "Boolean": "0, 1, true or false", "Real": "a finite number",
                               "String": "a text"}.get(kind, "?")
                    raise StartValueError(f"start value {spec.name}.{name} = {value!r}: {spec.name}.{name} is "
                                          f"{'an' if kind[0] in 'AEIOU' else 'a'} {kind}; allowed: {allowed}")
                typed[name] = converted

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
            saved = self._save_states() if self.roll_back else None
            self._step_all(t, target - t)
            self._exchange()
            new_values = self._indicator_values()
            crossing = self._first_crossing(indicator_values, new_values)
            if crossing is not None and self.roll_back:
                target, crossing = self._locate(t, target - t, saved, indicator_values, crossing)
                firing = []
                new_values = self._indicator_values()
            if saved is not None:
                self._free_states(saved)
            if crossing is not None:  # (in fixed-step mode: detected, not located)
                name, direction = crossing
                previous = [e for e in self.stats.events if e.kind == "state"][-1:]
                # two indicators of one event may cross a few ulps apart: that is still one event
                if not previous or target - previous[0].time > self.tolerance or self.fixed_step:
                    self.stats.events.append(LocatedEvent(target, name, direction, "state"))
                    repeats = 0
                else:
                    repeats += 1
                    if repeats > MAX_EVENTS_AT_ONE_INSTANT:
                        raise MasterError(f"indicator {name} crosses again and again at t = {target!r} "
                                          "(chattering): the co-simulation cannot go on")
            if firing:
                self.stats.events.extend(LocatedEvent(target, name, 0, "time") for name in firing)
                self._record(target, held={_split(name)[0] for name in firing})
            t = target
            self.stats.steps += 1
            if t >= grid_next - time_epsilon(grid_next):
                n += 1
                t = grid_next
            indicator_values = new_values
            if crossing is not None:
                self._settle_on_new_side(indicator_values, crossing)
            self._record(t)
            if self.progress is not None:
                self.progress(t)

    def _settle_on_new_side(self, values: list[float], crossing: tuple[str, int]) -> None:
        """Right after a located crossing a Real indicator can still sit, by round-off, on its old side; it is
        taken to be on its new side, so that the same crossing is not found again at once.  (Exactly zero is
        a side of its own: a gap clamped at zero in contact.)"""
        name, direction = crossing
        index = next(i for i, read in enumerate(self._indicator_reads) if read[0] == name)
        if self._indicator_reads[index][5] and direction * values[index] < 0:
            values[index] = direction * 5e-324

    def _next_time_events(self, t: float, grid_next: float) -> tuple[float, list[str]]:
        """The end of the next step (the grid point, or an earlier announced time event) and the time-event
        sources that fire there."""
        after = t + time_epsilon(t)
        earliest = math.inf
        for _, values, position in self._time_reads:
            when = values[position]
            if after < when < earliest:
                earliest = when
        target = earliest if earliest < grid_next - time_epsilon(grid_next) else grid_next
        slack = time_epsilon(target)
        if earliest - target > slack:
            return target, []
        return target, [name for name, values, position in self._time_reads
                        if values[position] > after and abs(values[position] - target) <= slack]

    def _locate(self, t, size, saved, values_at_start, crossing):
        """Roll back and shrink the step onto the earliest crossing; leaves every instance at the event."""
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
        self._step_all(t, hi)
        self._exchange()
        found = self._first_crossing(values_at_start, self._indicator_values())
        return t + hi, (found if found is not None else crossing)

    # --- helpers --------------------------------------------------------------------------------------

    def _enter(self, activity: tuple) -> None:
        self._activity = activity
        self._seq += 1

    def _call(self, slave: _Slave, what: str, action):
        self._enter((slave.name, what))
        try:
            return action(slave)
        except FMICallException as error:
            raise self._failure(slave, what, error) from None
        finally:
            self._activity = None

    def _failure(self, slave: _Slave, what: str, error: FMICallException) -> MasterError:
        """The error to stop with: the failed call and everything the FMU logged worse than OK."""
        slave.failed_fatally = getattr(error, "status", None) == 4
        told = [" ".join(str(m).split()) for m in self.log.problems(slave.name)]  # one line
        detail = ("; FMU log: " + " | ".join(told)) if told else " (the FMU logged no message)"
        return MasterError(f"instance {slave.name!r} ({slave.path.name}) failed in {what}: {str(error).rstrip('.')}"
                           f"{detail}")

    def _step_all(self, t: float, h: float) -> None:
        for slave in self.slaves.values():
            self._activity = (slave.name, "doStep", t, h)
            self._seq += 1
            logged = len(self.log.messages)
            try:
                slave.do_step(t, h)
            except FMICallException as error:
                status = getattr(error, "status", None)
                # an FMU that ends the simulation ends it; one that logged an error with it has failed
                # (PythonFMU reports fmi2Terminated after any doStep that returned False)
                failed = any(m.instance == slave.name and m.status >= fmi2Error for m in self.log.messages[logged:])
                if status == fmi2Discard and not failed and slave.asks_to_terminate():
                    raise _Terminated(slave.name, t) from None
                if status == fmi2Pending:
                    raise MasterError(f"instance {slave.name!r} ({slave.path.name}) returned fmi2Pending from "
                                      f"doStep(t={t!r}, h={h!r}): asynchronous steps (canRunAsynchronuously) "
                                      "are not supported by this master") from None
                raise self._failure(slave, f"doStep(t={t!r}, h={h!r})", error) from None
        self._activity = None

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
        self._activity = None

    def _read_values(self) -> None:
        """Every instance's values read again (after a restore), without setting any input."""
        self._enter(_EXCHANGE)
        for source, _ in self._exchange_plan:
            source.read_values()
        for _, read_others in self._other_reads:
            read_others()
        self._activity = None

    def _indicator_values(self) -> list[float]:
        """Every indicator's value minus its level, after the exchange (outputs consistent with inputs)."""
        return [values[position] - level for _, values, position, level, _, _ in self._indicator_reads]

    def _first_crossing(self, before: list, after: list):
        for (name, _, _, _, direction, is_real), old, new in zip(self._indicator_reads, before, after):
            if old != new:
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
            raise self._failure(slave, "fmi2GetFMUstate", error) from None
        self._activity = None
        return saved

    def _restore_states(self, saved: list) -> None:
        self._on_each_state(saved, "restore_state", _RESTORE, "fmi2SetFMUstate")

    def _free_states(self, saved: list) -> None:
        self._on_each_state(saved, "free_state", _FREE, "fmi2FreeFMUstate")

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
        for name, values, count in self._row_parts:
            if previous is not None and name in held:
                start = len(row)
                row.extend(previous[start:start + count])
            else:
                row.extend(values[:count])
        self.rows.append(tuple(row))

    def _result(self, complete: bool, error: str | None = None) -> SimulationResult:
        dtypes = [("time", np.float64)]
        for slave in self.slaves.values():
            for v in slave.outputs:
                kind = {"Real": np.float64, "Boolean": np.bool_, "String": object}.get(v.type, np.int64)
                dtypes.append((f"{slave.name}.{v.name}", kind))
        values = np.array(self.rows, dtype=dtypes)
        return SimulationResult(values, self.stats, list(self.log.messages), complete, error, self.parameters,
                                getattr(self, "_ended_by", None))

    def _parameter_values(self) -> dict[str, float]:
        values = {}
        for slave in self.slaves.values():
            for v in slave.variables.values():
                if v.causality in ("parameter", "calculatedParameter") and v.type in ("Real", "Integer", "Boolean"):
                    values[f"{slave.name}.{v.name}"] = slave.get(v.name)
        return values

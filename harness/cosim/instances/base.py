"""What the master sees of one FMU instance, whatever its FMI version and interface (``FmuInstance``).

The master's loop uses only this interface:

* ``values`` — the observed variables' values (outputs first, in the order of ``outputs``, then whatever else
  the master watches), refreshed in place by ``read_values()`` (the outputs and the connections' sources, one
  FMI call per type) and ``read_others()`` (locals it watches, read after every input is set; None if there
  are none).  ``observe(name)`` adds a variable and gives its position.
* ``writer(name)`` — a call that sets one variable; ``reader(name)``, ``get``, ``set`` for single values.
* ``do_step(t, h)`` — advance from ``t`` by ``h``.  Returns None where the instance reached ``t + h``, or the
  instant ``t_e < t + h`` where it stopped at an event of its own (a Model Exchange instance at a state
  event its integrator located; an FMI 3.0 Co-Simulation FMU that returned early).
* ``pending_event`` — true after a ``do_step`` that stopped at an event the instance has not handled yet
  (its values are the event's left limit); ``handle_event()`` handles it (right limit).
* ``next_event_time`` — the absolute time of the instance's next time event where it announces one by
  itself (Model Exchange: nextEventTime), else ``math.inf``.
* ``save_state()``, ``restore_state(state)``, ``free_state(state)`` — rollback, where ``can_roll_back``.
* ``enter_initialization(t0, stop, tolerance)``, ``exit_initialization()``, ``close()``.

Subclasses: ``fmi2_cs.Fmi2CoSimulation``, ``fmi3_cs.Fmi3CoSimulation``, ``model_exchange.Fmi2ModelExchange`` and
``model_exchange.Fmi3ModelExchange``; ``open_instance`` (``harness.cosim.instances``) picks one.
"""

from __future__ import annotations

import difflib
import math
import time
from pathlib import Path

from harness.cosim import fmu_cache, variables
from harness.cosim.system import Instance


class InstanceError(RuntimeError):
    """An instance that cannot be loaded or used as asked; the message names it.  (The master turns it into a
    ``MasterError``.)"""


def _declared_tolerance(description, name: str) -> float | None:
    """The relative tolerance the FMU's DefaultExperiment declares (None: none); a value that is not a finite
    number > 0 is refused, naming it."""
    text = getattr(description.defaultExperiment, "tolerance", None)
    if text is None:
        return None
    try:
        value = float(text)
    except (TypeError, ValueError):
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise InstanceError(f"instance {name!r}: DefaultExperiment tolerance={text!r}; allowed: a finite relative "
                            "tolerance > 0")
    return value


def slice_if_contiguous(positions: list[int]) -> slice | list[int]:
    """``positions`` as a slice where they are consecutive (one slice assignment fills them), else as they are."""
    end = positions[0] + len(positions)
    return slice(positions[0], end) if positions == list(range(positions[0], end)) else positions


class SimulationEnded(Exception):
    """The FMU ended the simulation itself (FMI 3.0 doStep's terminateSimulation, a Model Exchange FMU's from
    its event iteration) at ``time`` (its last successful time; None where it cannot say)."""

    def __init__(self, time: float | None, how: str):
        super().__init__(time, how)
        self.time, self.how = time, how


class FmuInstance:
    """One FMU instance; see the module docstring.  ``interface`` is "CoSimulation" or "ModelExchange",
    ``fmi_version`` "2.0" or "3.0"."""

    interface = ""
    fmi_version = ""
    may_stop_early = False  # do_step may end before t + h, at an event of the instance's own
    announces_time_events = False  # next_event_time is the instance's own announcement (Model Exchange)
    FMI_CALLS: tuple[str, ...] = ()  # FMPy methods timed when profiling
    TYPES: tuple[str, ...] = ()  # variable types this kind can read and write

    def __init__(self, spec: Instance, fmu: fmu_cache.LoadedFmu, log, profile: bool = False, reuse: bool = True):
        self.name = spec.name
        self.path = Path(spec.fmu)
        self.fmu = fmu
        self.description = fmu.description
        self.variables = fmu.variables
        self.can_roll_back = fmu.can_roll_back(self.interface)
        self.feedthrough_inputs = fmu.feedthrough_inputs
        self.outputs = [v for v in fmu.outputs if v.type != "Clock"]  # clocks: not supported, not recorded
        self.do_step_calls = 0
        self.failed_fatally = False  # after fmiXFatal no other call is allowed, not even fmiXFreeInstance
        self.log = log
        self.profile = profile
        self.reuse = reuse  # take an idle instance of the process's pool, and give this one back to it
        self.fmu_seconds = 0.0  # time spent inside FMU calls (through FMPy), when profiling
        self.fmu_calls = 0
        self.pending_event = False
        self.next_event_time = math.inf
        self.ended_at: float | None = None  # where the FMU ended the simulation itself (lastSuccessfulTime)
        self.declared_tolerance = _declared_tolerance(self.description, spec.name)
        unsupported = sorted({v.type for v in self.outputs} - set(self.TYPES))
        if unsupported:
            raise InstanceError(f"{self.name}: outputs of type {', '.join(unsupported)} are not supported "
                                f"(FMI {self.fmi_version}: {', '.join(self.TYPES)})")
        try:
            self._instance = fmu_cache.acquire(fmu, spec.name, log, self.interface, reuse)
        except Exception as error:  # noqa: BLE001 - a missing binary, a refused instantiation, ...
            told = " | ".join(str(m) for m in log.problems(spec.name))
            raise InstanceError(f"instance {spec.name!r}: cannot load {str(self.path)!r}: {error}"
                                + (f"; FMU log: {told}" if told else "")) from error
        self.slave = self._instance.slave
        if profile:
            for name in self.FMI_CALLS:
                if hasattr(self.slave, name):
                    setattr(self.slave, name, self._timed(getattr(self.slave, name)))
        # What the master reads once per exchange: the outputs (recorded; ``read_values``, in the order of
        # feedthrough), then any other variable it watches (an indicator that is a local: ``read_others``, after
        # every input is set, as FMI declares no dependencies for them).  Both fill ``values`` in place.
        self.observed = list(self.outputs)
        self._with_outputs: set[int] = set(range(len(self.outputs)))  # other positions read with the outputs
        self.values: list = []
        # Rows need more than a slice of ``values`` where an output is an array (one column per element) or a
        # Binary (recorded as its hexadecimal digits).
        self.array_outputs = any(variables.is_array(v) or v.type == "Binary" for v in self.outputs)
        self._make_readers()

    # --- what every kind provides ---------------------------------------------------------------------

    def enter_initialization(self, start_time: float, stop_time: float, tolerance: float | None) -> None:
        raise NotImplementedError

    def tolerance_for_the_fmu(self, tolerance: float | None) -> float | None:
        """The relative tolerance the FMU's own solver is given at initialization: the run's, else the one its
        DefaultExperiment declares, else none (as FMPy's simulate_fmu does)."""
        return tolerance if tolerance is not None else self.declared_tolerance

    def exit_initialization(self) -> None:
        raise NotImplementedError

    def start_value_phase(self, name: str) -> str:
        """When the master sets a start value of ``name``: "instantiated" (before entering initialization mode)
        for a variable with initial exact or approx, which FMI 2.0 and 3.0 allow there (approx ones only
        there), else "initialization" (an input)."""
        variable = self.variable(name)
        if variable.causality != "input" and variable.initial in ("exact", "approx"):
            return "instantiated"
        return "initialization"

    def do_step(self, t: float, h: float) -> float | None:
        raise NotImplementedError

    def handle_event(self) -> None:
        """Handle the event ``do_step`` stopped at (``pending_event``)."""
        self.pending_event = False

    def pending_descriptions(self) -> list[tuple[str, int, str]]:
        """The pending event as (indicator or source name, direction, "state" or "time") entries, for the
        master's statistics."""
        return []

    def asks_to_terminate(self) -> bool:
        """After fmiDiscard from doStep: whether the FMU wants the simulation to end."""
        return False

    def last_successful_time(self) -> float | None:
        """Where an FMU that ended the simulation got to (None: it cannot say)."""
        return None

    def terminate(self) -> None:
        self.slave.terminate()

    def reader(self, name: str):
        raise NotImplementedError

    def writer(self, name: str):
        raise NotImplementedError

    def _values_reader(self, positions):
        raise NotImplementedError

    def row_values(self) -> list:
        """The outputs as the columns of one result row: an array output gives one column per element, a
        Binary its hexadecimal digits (a str)."""
        count = len(self.outputs)
        if not self.array_outputs:
            return self.values[:count]
        row = []
        for variable, value in zip(self.outputs, self.values[:count]):
            binary = variable.type == "Binary"
            if variables.is_array(variable):
                row.extend(element.hex() if binary else element for element in value)
            else:
                row.append(value.hex() if binary else value)
        return row

    def columns(self) -> list[tuple[str, object]]:
        """(column name, variable) of every output column: ``name`` for a scalar, ``name[i]`` (from 1) for each
        element of an array."""
        found = []
        for variable in self.outputs:
            if variables.is_array(variable):
                found.extend((f"{variable.name}[{i}]", variable) for i in range(1, variables.size(variable) + 1))
            else:
                found.append((variable.name, variable))
        return found

    # --- shared ---------------------------------------------------------------------------------------

    def close(self) -> None:
        """fmiXTerminate, and give the instance back to the process's pool (fmu_cache) for reuse."""
        for name in self.FMI_CALLS:  # the profiling wrappers belong to this run only
            self.slave.__dict__.pop(name, None)
        if self.failed_fatally or self._instance.relay.fatal:  # no FMI call is allowed after fmiXFatal
            fmu_cache.discard(self._instance)
            return
        try:
            self.terminate()
        except Exception:  # noqa: BLE001 - an instance that failed may refuse to terminate; fmiXReset decides
            pass
        fmu_cache.give_back(self._instance, self.reuse)

    def drop(self) -> None:
        """Give up on the instance without another FMI call (it hangs, or failed fatally)."""
        self.failed_fatally = True
        fmu_cache.discard(self._instance)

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
            close = difflib.get_close_matches(name, list(self.variables), n=4, cutoff=0.5)
            hint = f"; close names: {', '.join(close)}" if close else ""
            raise InstanceError(f"instance {self.name!r} ({self.path.name}) has no variable {name!r}{hint}")
        return self.variables[name]

    def get(self, name: str):
        return self.reader(name)()

    def set(self, name: str, value) -> None:
        self.writer(name)(value)

    def _positions_by_type(self, positions) -> dict[str, list[int]]:
        """The observed ``positions`` grouped by their variables' type, in order: one FMI get call per type."""
        grouped: dict[str, list[int]] = {}
        for position in positions:
            grouped.setdefault(self.observed[position].type, []).append(position)
        return grouped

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
        self.read_left = self.read_values  # the values as they are, no event handled (Model Exchange: differs)
        self.read_others = self._values_reader(others) if others else None

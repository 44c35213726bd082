"""What a co-simulation run gives: a ``SimulationResult`` (the rows, with ``Statistics`` and the
``LocatedEvent``s), or a ``MasterError`` that carries the rows recorded until it stopped."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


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
    derivative_calls: dict[str, int] = field(default_factory=dict)  # Model Exchange instances: RHS evaluations
    loop_seconds: float = 0.0  # the stepping loop, from the first exchange to the last row

    def as_dict(self) -> dict:
        return {
            "do_step_calls": dict(self.do_step_calls),
            "rollbacks": self.rollbacks,
            "location_trials": self.location_trials,
            "communication_steps": self.steps,
            "fmu_seconds": dict(self.fmu_seconds),
            "fmu_calls": dict(self.fmu_calls),
            "derivative_calls": dict(self.derivative_calls),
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

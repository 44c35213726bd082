"""What a co-simulation is made of: FMU instances, connections, event indicators, time-event sources, parameter
bindings and event hints (``System``).  Plain data; the master (``harness.cosim.master``) runs it."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

CO_SIMULATION = "CoSimulation"
MODEL_EXCHANGE = "ModelExchange"
INTERFACES = (CO_SIMULATION, MODEL_EXCHANGE)


@dataclass(frozen=True)
class Instance:
    """One FMU instance.  ``interface``: which of the FMU's interfaces to run it through, ``"CoSimulation"`` or
    ``"ModelExchange"`` (integrated by the master); None: Co-Simulation where the FMU has it, else Model
    Exchange."""

    name: str
    fmu: Path | str
    start_values: dict[str, float] = field(default_factory=dict)
    interface: str | None = None

    def __post_init__(self):
        if self.interface is not None and self.interface not in INTERFACES:
            raise ValueError(f"instance {self.name!r}: interface = {self.interface!r}; allowed: "
                             f"{', '.join(INTERFACES)} or None (the FMU's Co-Simulation interface where it has one)")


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


def chosen_interface(asked: str | None, description) -> str | None:
    """The interface an instance runs through: the one it asks for, else Co-Simulation where its FMU's model
    description (FMPy's) has it, else Model Exchange (None: it has neither)."""
    if asked is not None:
        return asked
    if description.coSimulation is not None:
        return CO_SIMULATION
    return MODEL_EXCHANGE if description.modelExchange is not None else None


def split(qualified: str) -> tuple[str, str]:
    """``"instance.variable"`` as ``("instance", "variable")``."""
    instance, dot, variable = qualified.partition(".")
    if not dot:
        raise ValueError(f"{qualified!r} must be written instance.variable")
    return instance, variable

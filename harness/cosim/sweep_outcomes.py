"""The outcome columns a user names for a sweep of any system (``--outcome KIND:NAME``): what one co-simulation
gives as one row of the table, read from its ``SimulationResult``.

Kinds: ``final``, ``min``, ``max`` of an output (over the recorded rows: every communication point and both
sides of every event), ``events`` (the state events located on an indicator, or every event without a name),
``first_event`` (the time of the first state event on an indicator; empty if none).  A column is named
``KIND(NAME)`` (``events`` alone for every event).  ``Outcomes`` is the sweep engine's ``measure``: picklable,
with the ``columns`` and types the table needs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

KINDS = {
    "final": "the output's value in the last row",
    "min": "the smallest value over the recorded rows",
    "max": "the largest value over the recorded rows",
    "events": "the state events located on an indicator (no name: every state and time event)",
    "first_event": "the time of the first state event on an indicator (empty: none)",
}
OUTCOME_SYNTAX = "KIND:INSTANCE.VAR (KIND: " + ", ".join(KINDS) + "), or events"
_TYPES = {"Real": float, "Integer": int, "Enumeration": int, "Boolean": bool, "String": str}


class OutcomeSpecError(ValueError):
    """A bad ``--outcome``; the message names the text and what is allowed."""


@dataclass(frozen=True)
class Outcome:
    kind: str
    name: str | None  # instance.variable (None: every event)
    kind_of_value: type = float

    @property
    def column(self) -> str:
        return self.kind if self.name is None else f"{self.kind}({self.name})"


def parse_outcome(text: str) -> tuple[str, str | None]:
    """``"max:ball.h"`` -> ``("max", "ball.h")``; ``"events"`` -> ``("events", None)``."""
    kind, colon, name = text.strip().partition(":")
    if kind not in KINDS:
        import difflib

        close = difflib.get_close_matches(kind, list(KINDS), n=2, cutoff=0.6)
        hint = f" (close: {', '.join(close)})" if close else ""
        raise OutcomeSpecError(f"--outcome {text!r}: no kind {kind!r}{hint}; allowed: {OUTCOME_SYNTAX}")
    if not colon and kind != "events":
        raise OutcomeSpecError(f"--outcome {text!r}: {kind} of what? allowed: {OUTCOME_SYNTAX}, e.g. {kind}:ball.h")
    if colon and not name.strip():
        raise OutcomeSpecError(f"--outcome {text!r}: no name after the colon; allowed: {OUTCOME_SYNTAX}")
    return kind, name.strip() if colon else None


def outcome(kind: str, name: str | None, variable_type: str | None) -> Outcome:
    """The ``Outcome`` of ``kind`` on a variable of FMI type ``variable_type`` (a ``OutcomeSpecError`` where it
    does not apply)."""
    if kind in ("events", "first_event"):
        return Outcome(kind, name, int if kind == "events" else float)
    if kind in ("min", "max") and variable_type == "String":
        raise OutcomeSpecError(f"--outcome {kind}:{name}: {name} is a String; allowed for it: final")
    return Outcome(kind, name, _TYPES.get(variable_type, float))


@dataclass(frozen=True)
class Outcomes:
    """The measure of a sweep: one value per ``Outcome`` for each co-simulation."""

    outcomes: tuple[Outcome, ...]

    def __post_init__(self):
        # the sweep's fingerprint names its measure by module and qualified name: this one by its columns too
        object.__setattr__(self, "__qualname__", f"Outcomes({', '.join(o.column for o in self.outcomes)})")

    @property
    def columns(self) -> dict[str, type]:
        return {o.column: o.kind_of_value for o in self.outcomes}

    def __call__(self, result) -> dict:
        values, events = result.values, result.statistics.events
        row = {}
        for o in self.outcomes:
            if o.kind == "events":
                row[o.column] = sum(1 for e in events if o.name is None or (e.indicator == o.name and
                                                                              e.kind == "state"))
            elif o.kind == "first_event":
                times = [e.time for e in events if e.indicator == o.name and e.kind == "state"]
                row[o.column] = times[0] if times else math.nan
            else:
                column = values[o.name]
                if o.kind == "final":
                    value = column[-1]
                else:
                    value = (np.min if o.kind == "min" else np.max)(column)
                row[o.column] = value.item() if hasattr(value, "item") else value
        return row

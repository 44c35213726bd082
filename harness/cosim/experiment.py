"""Where a run's start time, stop time and step come from: the command line, else the system's own
DefaultExperiment (each FMU's, or the SSP's), else the command's defaults; and how to tell the user which.

Several FMUs that declare a setting: the run starts at the earliest start, stops at the latest stop and steps
with the smallest step any of them declares (so that none is cut short or stepped coarser than it asks).
An FMU's DefaultExperiment ``tolerance`` is its own solver's relative tolerance, not the master's event-time
tolerance (seconds), and is not taken for it; the instance passes it to its FMU at initialization
(``instances.base.FmuInstance.tolerance_for_the_fmu``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

SETTINGS = ("start_time", "stop_time", "step")
WORDS = {"start_time": "start", "stop_time": "stop", "step": "h ="}
_ATTRIBUTES = {"start_time": "startTime", "stop_time": "stopTime", "step": "stepSize"}
_PICK = {"start_time": min, "stop_time": max, "step": min}


class ExperimentError(ValueError):
    """A DefaultExperiment whose values cannot be used; the message names the FMU and the value."""


@dataclass(frozen=True)
class Choice:
    value: float
    origin: str  # "--stop-time", "BouncingBall's DefaultExperiment", "the default", ...


def fmu_settings(default_experiment, instance: str) -> dict[str, float]:
    """``{setting: value}`` of what an FMU's DefaultExperiment (FMPy's ``DefaultExperiment``, or None) declares."""
    found = {}
    for setting, attribute in _ATTRIBUTES.items():
        text = getattr(default_experiment, attribute, None) if default_experiment is not None else None
        if text is None:
            continue
        try:
            value = float(text)
        except (TypeError, ValueError):
            raise ExperimentError(f"instance {instance!r}: DefaultExperiment {attribute}={text!r} is not a number") \
                from None
        if not math.isfinite(value) or (setting == "step" and not value > 0):
            raise ExperimentError(f"instance {instance!r}: DefaultExperiment {attribute}={text!r}; allowed: a finite "
                                  + ("step > 0" if setting == "step" else "time"))
        found[setting] = value
    return found


def _joined(names: list[str]) -> str:
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]


def choose(given: Mapping[str, float | None], declared: Mapping[str, Mapping[str, float]],
           defaults: Mapping[str, float], options: Mapping[str, str], default_origin: str = "the default"
           ) -> dict[str, Choice]:
    """Each setting of ``SETTINGS``: the value ``given`` (not None; origin its option in ``options``), else
    what the sources in ``declared`` (``{owner: {setting: value}}``, e.g. ``{"BouncingBall": {...}}``)
    declare, else ``defaults``."""
    chosen = {}
    for setting in SETTINGS:
        if given.get(setting) is not None:
            chosen[setting] = Choice(float(given[setting]), options[setting])
            continue
        offers = {owner: values[setting] for owner, values in declared.items() if setting in values}
        if not offers:
            chosen[setting] = Choice(float(defaults[setting]), default_origin)
            continue
        value = _PICK[setting](offers.values())
        owners = [owner for owner, offered in offers.items() if offered == value]
        origin = f"{_joined([f'{owner}' for owner in owners])}'s DefaultExperiment" if len(owners) == 1 else \
            f"the DefaultExperiment of {_joined(owners)}"
        others = {owner: offered for owner, offered in offers.items() if offered != value}
        if others:
            which = {"start_time": "the earliest", "stop_time": "the latest", "step": "the smallest"}[setting]
            origin += f" ({which}; {', '.join(f'{owner} {offered!r} s' for owner, offered in others.items())})"
        chosen[setting] = Choice(value, origin)
    return chosen


def describe(chosen: Mapping[str, Choice]) -> str:
    """One line: each setting with its value, grouped by where it came from, e.g. "start 0.0 s, stop 3.0 s and
    h = 0.01 s from BouncingBall's DefaultExperiment"."""
    groups: dict[str, list[str]] = {}
    for setting in SETTINGS:
        choice = chosen[setting]
        groups.setdefault(choice.origin, []).append(f"{WORDS[setting]} {choice.value!r} s")
    parts = []
    for origin, items in groups.items():
        joiner = ":" if origin.startswith(("the default", "this command")) else " from"
        parts.append(f"{_joined(items)}{joiner} {origin}")
    return "; ".join(parts)

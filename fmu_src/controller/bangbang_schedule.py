"""The controller's switching law: which force level applies at a given time, as a pure function."""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass

_TIME_SLACK_ULPS = 8  # a master that steps onto t_contact + t_i may land a few ulps short of it


@dataclass(frozen=True)
class Schedule:
    """Force levels applied after contact: ``levels[i]`` from ``switch_times[i-1]`` (0 for i = 0) on,
    times measured from contact.  ``before_contact`` is applied until contact is detected."""

    levels: tuple[float, ...]
    switch_times: tuple[float, ...]
    before_contact: float = 0.0


@dataclass(frozen=True)
class ControlOutput:
    Q: float
    phase: int  # 0 before contact, then i while levels[i - 1] applies
    next_event_time: float  # absolute time of the next switch, inf when none is pending


def time_slack(t: float) -> float:
    return _TIME_SLACK_ULPS * sys.float_info.epsilon * max(1.0, abs(t))


def control_output(schedule: Schedule, t_contact: float | None, time: float) -> ControlOutput:
    """The output at ``time`` given the contact detection time (``None``: not detected yet)."""
    if t_contact is None:
        return ControlOutput(schedule.before_contact, 0, math.inf)
    phase = 1
    for switch in schedule.switch_times:
        if time >= t_contact + switch - time_slack(time):
            phase += 1
    pending = schedule.switch_times[phase - 1:]
    next_event = t_contact + pending[0] if pending else math.inf
    return ControlOutput(schedule.levels[phase - 1], phase, next_event)


def switches_passed(schedule: Schedule, t_contact: float | None, start: float, end: float) -> list[float]:
    """Absolute switch times strictly inside ``(start, end)``: a step over them applies them late."""
    if t_contact is None:
        return []
    return [t_contact + s for s in schedule.switch_times
            if start + time_slack(start) < t_contact + s < end - time_slack(end)]

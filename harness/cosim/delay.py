"""A master whose chosen connections deliver their value late: a detection latency of the controller.

The controller FMU has no latency parameter, and a fixed-step host's step is not a clean latency (it also
makes every later switch late).  A transport delay on the connection into ``controller.Fc`` is: the
controller reads ``Fc(t - latency)``, so it sees the contact ``latency`` after it happened and starts its
schedule from there (it takes that instant for the contact; the schedule runs open loop after it).

Inputs are held between communication points (zero-order hold), so the delayed input is the source's
recorded value at the last communication point at or before ``t - latency``; before the start it is the
initial value.  With event location every change of the source at a recorded instant ``s`` becomes a time
event at ``s + latency`` (the input changes exactly then, the step is cut there).  The instants of these
delayed events are not themselves samples of the source (that would cascade into steps of ``latency``), so
the delayed signal is the source sampled on the grid, at state events and at the other time events.  In
fixed-step mode the delayed value changes at communication points only.  A latency of 0 is the plain connection.
"""

from __future__ import annotations

import bisect

from harness.cosim.master import Master, time_epsilon


class _DelayLine:
    def __init__(self, name: str, delay: float, read):
        self.name, self.delay, self.read = name, delay, read
        self.times: list[float] = []
        self.values: list = []
        self.change_times: list[float] = []  # recorded instants where the source's value changed

    def record(self, t: float) -> None:
        value = self.read()
        if self.values and value != self.values[-1]:
            self.change_times.append(t)
        self.times.append(t)
        self.values.append(value)

    def value_at(self, t: float, slack: float):
        if not self.times:
            return self.read()
        index = bisect.bisect_right(self.times, t + slack) - 1
        return self.values[max(index, 0)]


class DelayedInputMaster(Master):
    """``Master`` with ``delays``: ``{"instance.input": seconds}`` for inputs fed by a connection."""

    def __init__(self, system, *args, delays: dict[str, float] | None = None, **kwargs):
        super().__init__(system, *args, **kwargs)
        self.delays = {name: float(d) for name, d in (delays or {}).items() if d}
        for name, delay in self.delays.items():
            if not delay > 0:
                raise ValueError(f"delay of {name!r} = {delay!r}; allowed: a time >= 0 s")
        targets = {c.target for c in system.connections}
        unknown = sorted(set(self.delays) - targets)
        if unknown:
            raise ValueError(f"cannot delay {', '.join(unknown)}: not the target of a connection; "
                             f"connection targets: {', '.join(sorted(targets))}")

    def simulate(self, start_time: float = 0.0, stop_time: float = 1.0):
        self._now = start_time
        self._delay_event = None
        return super().simulate(start_time, stop_time)

    def _load(self) -> None:
        super()._load()
        self._lines = []
        plan = []
        for source, transfers in self._exchange_plan:
            values = source.values
            delayed = []
            for position, write, target in transfers:
                delay = self.delays.get(target, 0.0)
                if delay:
                    line = _DelayLine(target, delay, lambda values=values, position=position: values[position])
                    self._lines.append(line)
                    write = self._delayed_writer(line, write)
                delayed.append((position, write, target))
            plan.append((source, delayed))
        self._exchange_plan = plan

    def _delayed_writer(self, line: _DelayLine, write):
        def write_delayed(_value):
            write(line.value_at(self._now - line.delay, time_epsilon(self._now)))

        return write_delayed

    def _step_all(self, t: float, h: float, saved: list | None = None) -> float:
        size = super()._step_all(t, h, saved)
        self._now = t + size
        return size

    def _record(self, t: float, held: set[str] = frozenset()) -> None:
        super()._record(t, held)
        if t == self._delay_event:
            return  # not a sample: sampling at the delayed instants too would cascade into steps of `delay`
        for line in self._lines:
            line.record(t)

    def _next_time_events(self, t: float, grid_next: float):
        target, firing = super()._next_time_events(t, grid_next)
        self._delay_event = None
        after = t + time_epsilon(t)
        for line in self._lines:
            index = bisect.bisect_right(line.change_times, after - line.delay)
            while index < len(line.change_times) and line.change_times[index] + line.delay <= after:
                index += 1
            if index == len(line.change_times):
                continue
            when = line.change_times[index] + line.delay
            if when < target - time_epsilon(target):
                target, firing = when, [line.name]
            elif abs(when - target) <= time_epsilon(target):
                firing = [*firing, line.name]
        if any(line.name in firing for line in self._lines):
            self._delay_event = target
        return target, firing

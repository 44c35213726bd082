"""Test FMU: an Integer staircase with time events at offset + k * period, announced as next_event_time."""

import math

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real


class Staircase(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.offset = 0.013
        self.period = 0.1
        self.time = 0.0
        self.register_variable(Real("offset", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self.register_variable(Real("period", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self.register_variable(Integer("level", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete,
                                       initial=Fmi2Initial.exact, getter=self._level))
        self.register_variable(Real("next_event_time", causality=Fmi2Causality.output, initial=Fmi2Initial.exact,
                                    getter=self._next_event_time))

    def _level(self):
        # a switch counts from the communication point that lands on it (8 ulp of slack for t0 + h sums)
        return max(0, math.floor((self.time - self.offset) / self.period + 1e-12) + 1)

    def _next_event_time(self):
        return self.offset + self._level() * self.period

    def do_step(self, current_time, step_size):
        self.time = current_time + step_size
        return True

    def _get_fmu_state(self):
        return {"time": self.time}

    def _set_fmu_state(self, state):
        self.time = state["time"]

"""Test FMU: y = sin(omega t) + bias, an indicator with analytically known zero crossings, and
``crossings``, the number of zeros of y so far: a monotone counter, like the plant's ``impacts``."""

import math

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real


class CrossingSine(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.omega = 7.0
        self.bias = 0.3
        self.time = 0.0
        for name in ("omega", "bias"):
            self.register_variable(Real(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self.register_variable(Real("y", causality=Fmi2Causality.output, initial=Fmi2Initial.exact,
                                    getter=lambda: math.sin(self.omega * self.time) + self.bias))
        self.register_variable(Integer("crossings", causality=Fmi2Causality.output, initial=Fmi2Initial.exact,
                                       variability=Fmi2Variability.discrete, getter=self._crossings))

    def _crossings(self):
        angle = self.omega * self.time
        count = 0
        for phase in (math.asin(-self.bias), math.pi - math.asin(-self.bias)):
            phase = phase % (2 * math.pi) or 2 * math.pi  # zeros at phase + 2 pi k > 0
            if angle >= phase:
                count += math.floor((angle - phase) / (2 * math.pi)) + 1
        return count

    def do_step(self, current_time, step_size):
        self.time = current_time + step_size
        return True

    def _get_fmu_state(self):
        return {"time": self.time}

    def _set_fmu_state(self, state):
        self.time = state["time"]

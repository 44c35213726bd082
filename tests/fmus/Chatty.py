"""Test FMU that logs from its doStep (with status OK): y = t, and one message when t first reaches half_time."""

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Status


class Chatty(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.half_time = 0.5
        self.time = 0.0
        self.register_variable(Real("half_time", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.fixed))
        self.register_variable(Real("y", causality=Fmi2Causality.output, initial=Fmi2Initial.exact,
                                    getter=lambda: self.time))

    def do_step(self, current_time, step_size):
        end = current_time + step_size
        if current_time < self.half_time <= end:
            self.log(f"half time at t = {end!r}", Fmi2Status.ok)
        self.time = end
        return True

    def _get_fmu_state(self):
        return {"time": self.time}

    def _set_fmu_state(self, state):
        self.time = state["time"]

"""Test FMU with direct feedthrough: t_seen is the first communication time at which the input u was > 0."""

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real


class InputLatch(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u = 0.0
        self.time = 0.0
        self.latched = -1.0
        self.register_variable(Real("u", causality=Fmi2Causality.input, variability=Fmi2Variability.continuous))
        self.register_variable(Real("t_seen", causality=Fmi2Causality.output, initial=Fmi2Initial.exact,
                                    getter=self._t_seen))

    def _t_seen(self):
        if self.latched < 0 and self.u > 0:
            return self.time
        return self.latched

    def do_step(self, current_time, step_size):
        self.latched = self._t_seen()
        self.time = current_time + step_size
        return True

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self.time = start_time

    def _get_fmu_state(self):
        return {"time": self.time, "latched": self.latched, "u": self.u}

    def _set_fmu_state(self, state):
        self.time, self.latched, self.u = state["time"], state["latched"], state["u"]

    def to_xml(self, model_options=None):
        root = super().to_xml(model_options or {})
        for unknown in root.find("ModelStructure").find("Outputs"):
            unknown.set("dependencies", "1")  # t_seen depends directly on u (index 1)
        return root

"""Test FMU with the plant's interface that fails its step at fail_time (a fault injected mid-run)."""

from pythonfmu import Boolean, Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status


class FailingPlant(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.fail_time = 0.5
        self.delta = 0.1
        self.x1_start = 0.0
        self.v_start = 0.0
        self.Q = 0.0
        self.time = 0.0
        for name in ("fail_time", "delta", "x1_start", "v_start"):
            self.register_variable(Real(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self.register_variable(Real("Q", causality=Fmi2Causality.input, variability=Fmi2Variability.continuous))
        outputs = {"x1": lambda: self.x1_start + self.v_start * self.time, "x2": lambda: 0.0,
                   "v": lambda: self.v_start, "Fc": lambda: 0.0, "gap": lambda: 1.0, "event_time": lambda: -1.0}
        for name, getter in outputs.items():
            self.register_variable(Real(name, causality=Fmi2Causality.output, initial=Fmi2Initial.exact, getter=getter))
        self.register_variable(Boolean("in_contact", causality=Fmi2Causality.output, initial=Fmi2Initial.exact,
                                       variability=Fmi2Variability.discrete, getter=lambda: False))
        self.register_variable(Integer("impacts", causality=Fmi2Causality.output, initial=Fmi2Initial.exact,
                                       variability=Fmi2Variability.discrete, getter=lambda: 0))

    def do_step(self, current_time, step_size):
        if current_time + step_size > self.fail_time:
            self.log(f"FailingPlant: injected failure in the step from t = {current_time}", Fmi2Status.error)
            return False
        self.time = current_time + step_size
        return True

    def to_xml(self, model_options=None):
        root = super().to_xml(model_options or {})
        for unknown in root.find("ModelStructure").find("Outputs"):
            unknown.set("dependencies", "")  # no direct feedthrough from Q
        return root

    def _get_fmu_state(self):
        return {"time": self.time, "Q": self.Q}

    def _set_fmu_state(self, state):
        self.time, self.Q = state["time"], state["Q"]

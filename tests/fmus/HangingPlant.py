"""Test FMU with the plant's interface whose doStep is slow, or never returns from t = hang_time on.

hang_mode 0: no hang; 1: from hang_time on doStep loops in Python forever (short sleeps: an exception
raised asynchronously in the thread ends it); 2: from hang_time on doStep sleeps for an hour in one call
(Python cannot interrupt it); 3: fmi2Terminate loops in Python forever; 4: fmi2Terminate sleeps for an hour;
5: reading the calculated parameter ``settled`` after initialization loops in Python forever.  step_sleep:
seconds every doStep sleeps.  If the environment variable
HANGING_PLANT_MARKER names a file, the first doStep creates it (so that a test knows the run has begun).
"""

import os
import time

from pythonfmu import Boolean, Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real


class HangingPlant(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.hang_time = 0.5
        self.hang_mode = 0
        self.step_sleep = 0.0
        self.delta = 0.1
        self.x1_start = 0.0
        self.v_start = 0.0
        self.Q = 0.0
        self.time = 0.0
        for name in ("hang_time", "step_sleep", "delta", "x1_start", "v_start"):
            self.register_variable(Real(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self.register_variable(Integer("hang_mode", causality=Fmi2Causality.parameter,
                                       variability=Fmi2Variability.fixed))
        self.register_variable(Real("Q", causality=Fmi2Causality.input, variability=Fmi2Variability.continuous))
        self.initialized = False
        self.register_variable(Real("settled", causality=Fmi2Causality.calculatedParameter,
                                    variability=Fmi2Variability.fixed, initial=Fmi2Initial.calculated,
                                    getter=self._settled))
        outputs = {"x1": lambda: self.x1_start + self.v_start * self.time, "x2": lambda: 0.0,
                   "v": lambda: self.v_start, "Fc": lambda: 0.0, "gap": lambda: 1.0}
        for name, getter in outputs.items():
            self.register_variable(Real(name, causality=Fmi2Causality.output, initial=Fmi2Initial.exact, getter=getter))
        self.register_variable(Boolean("in_contact", causality=Fmi2Causality.output, initial=Fmi2Initial.exact,
                                       variability=Fmi2Variability.discrete, getter=lambda: False))
        self.register_variable(Integer("impacts", causality=Fmi2Causality.output, initial=Fmi2Initial.exact,
                                       variability=Fmi2Variability.discrete, getter=lambda: 0))

    def _settled(self):
        while self.hang_mode == 5 and self.initialized:
            time.sleep(0.01)
        return 1.0

    def exit_initialization_mode(self):
        self.initialized = True

    def terminate(self):
        if self.hang_mode == 3:
            while True:
                time.sleep(0.01)
        if self.hang_mode == 4:
            time.sleep(3600.0)

    def do_step(self, current_time, step_size):
        marker = os.environ.get("HANGING_PLANT_MARKER")
        if marker and not os.path.exists(marker):
            with open(marker, "w") as handle:
                handle.write(f"{current_time}\n")
        if self.step_sleep > 0:
            time.sleep(self.step_sleep)
        if current_time + step_size > self.hang_time + 1e-12:
            if self.hang_mode == 1:
                while True:
                    time.sleep(0.01)
            elif self.hang_mode == 2:
                time.sleep(3600.0)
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

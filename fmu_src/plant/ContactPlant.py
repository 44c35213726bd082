"""ContactPlant: the approach-and-touch plant as an FMI 2.0 co-simulation slave (see README.md beside it).

The slave only adapts ``contact_plant_physics`` (exact piecewise integration) to PythonFMU.
"""

import math

from contact_plant_physics import (
    PlantParameters,
    PlantState,
    advance,
    contact_force,
    gap,
    initial_state,
    parameter_errors,
    step_errors,
)
from contact_plant_pythonfmu import release_interpreter_guard_at_exit
from pythonfmu import Boolean, DefaultExperiment, Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status

PARAMETERS = {  # name: (default, unit, description)
    "m": (1.0, "kg", "mass of the block"),
    "k": (100.0, "N/m", "stiffness of the force sensor's spring"),
    "c": (2.0, "N.s/m", "damping coefficient of the force sensor's damper"),
    "delta": (0.1, "m", "offset of the wall: contact where x1 + x2 = delta"),
    "x1_start": (0.0, "m", "initial position of the block"),
    "x2_start": (0.0, "m", "initial position of the bumper relative to the block"),
    "v_start": (0.0, "m/s", "initial velocity of the block"),
    "force_tolerance": (1e-6, "N", "contact opens only where Fc would fall below -force_tolerance (grazing)"),
}
OUTPUTS = {  # name: (unit or None, description)
    "x1": ("m", "position of the block"),
    "x2": ("m", "position of the bumper relative to the block (negative: spring compressed)"),
    "v": ("m/s", "velocity of the block, dx1/dt"),
    "gap": ("m", "distance from bumper to wall, delta - x1 - x2 (0 in contact)"),
    "Fc": ("N", "contact force on the wall, -k x2 - c dx2/dt in contact, 0 apart"),
    "in_contact": (None, "true while the bumper is on the wall"),
    "impacts": (None, "number of contact onsets so far"),
    "Fc_min": ("N", "smallest contact force since the last contact onset, exact between communication points "
                    "(inf before the first contact)"),
    "event_time": ("s", "absolute time of the first mode change located inside the last step (-inf: none); "
                        "a master can try it first when it locates the event"),
}


class ContactPlant(Fmi2Slave):
    author = "approach-and-touch-fmu contributors"
    description = "Block with a visco-elastic force sensor approaching a wall (Section 2 of the paper), exact"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=2.0, step_size=0.01)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        release_interpreter_guard_at_exit(self.resources, "ContactPlant")
        for name, (default, _unit, _text) in PARAMETERS.items():
            setattr(self, name, default)
            self.register_variable(
                Real(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed)
            )
        self.Q = 0.0
        self.register_variable(Real("Q", causality=Fmi2Causality.input, variability=Fmi2Variability.continuous))
        self._state = None  # set by exit_initialization_mode
        self._params = None  # the parameters, fixed from exit_initialization_mode on
        self._time = 0.0
        self._event_time = -math.inf
        for name in ("x1", "x2", "v", "gap", "Fc", "Fc_min", "event_time"):
            self.register_variable(Real(name, causality=Fmi2Causality.output, initial=Fmi2Initial.calculated,
                                        getter=lambda name=name: self._output(name)))
        self.register_variable(Boolean("in_contact", causality=Fmi2Causality.output,
                                       variability=Fmi2Variability.discrete, initial=Fmi2Initial.calculated,
                                       getter=lambda: self._output("in_contact")))
        self.register_variable(Integer("impacts", causality=Fmi2Causality.output,
                                       variability=Fmi2Variability.discrete, initial=Fmi2Initial.calculated,
                                       getter=lambda: self._output("impacts")))

    def _parameters(self) -> PlantParameters:
        return PlantParameters(self.m, self.k, self.c, self.delta, self.force_tolerance)

    def _output(self, name):
        state, params = self._state, self._params
        if state is None:  # initialization mode: what the current start values give
            params = self._parameters()
            try:
                state = initial_state(self.x1_start, self.x2_start, self.v_start, self.Q, params)
            except (ValueError, ZeroDivisionError):
                return math.nan if name not in ("in_contact", "impacts") else 0
        if name == "gap":
            return gap(state, params)
        if name == "Fc":
            return contact_force(state, params)
        if name == "Fc_min":
            return state.min_contact_force
        if name == "event_time":
            return self._event_time
        return getattr(state, name)

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._time = start_time

    def exit_initialization_mode(self):
        params = self._params = self._parameters()
        errors = parameter_errors(params)
        if not errors and not math.isfinite(self.Q):
            errors.append(f"input Q = {self.Q!r} is not finite; allowed: any finite force in N")
        if not errors:
            try:
                self._state = initial_state(self.x1_start, self.x2_start, self.v_start, self.Q, params)
            except ValueError as error:
                errors.append(str(error))
        if errors:
            message = f"{self.instance_name}: cannot initialize ContactPlant: " + "; ".join(errors)
            self.log(message, Fmi2Status.error)
            raise ValueError(message)  # PythonFMU returns fmi2Fatal for an exception raised here

    def do_step(self, current_time, step_size):
        if not math.isfinite(self.Q):
            self.log(f"{self.instance_name}: input Q = {self.Q!r} at t = {current_time} is not finite; "
                     "allowed: any finite force in N", Fmi2Status.error)
            return False  # PythonFMU reports fmi2Discard
        if not (step_size >= 0.0 and math.isfinite(step_size)):
            self.log(f"{self.instance_name}: communication step {step_size!r} at t = {current_time}; "
                     "allowed: a finite step >= 0", Fmi2Status.error)
            return False
        params = self._params
        errors = step_errors(params, step_size)
        if errors:
            self.log(f"{self.instance_name}: step from t = {current_time}: {'; '.join(errors)}", Fmi2Status.error)
            return False
        try:
            self._state, changes = advance(self._state, self.Q, step_size, params)
        except RuntimeError as error:
            self.log(f"{self.instance_name}: step from t = {current_time}: {error}", Fmi2Status.error)
            return False
        except (ArithmeticError, ValueError) as error:  # overflow in the closed forms: name the parameters
            self.log(f"{self.instance_name}: step from t = {current_time} failed numerically ({error}) with "
                     f"m = {params.m!r}, k = {params.k!r}, c = {params.c!r}, delta = {params.delta!r}, "
                     f"Q = {self.Q!r}", Fmi2Status.error)
            return False
        # The mode changes are not logged: PythonFMU 0.7.0 keeps every logged message alive for good (README,
        # Known limits); event_time and impacts tell a host what happened.
        self._event_time = current_time + changes[0].time if changes else -math.inf
        self._time = current_time + step_size
        return True

    # The whole internal state, as plain values (so the default JSON serialization works too).
    def _get_fmu_state(self):
        s = self._state
        return {"time": self._time, "Q": self.Q, "event_time": self._event_time,
                "state": None if s is None else [s.x1, s.x2, s.v, s.in_contact, s.impacts, s.min_contact_force,
                                                 s.gap]}

    def _set_fmu_state(self, saved):
        self._time = saved["time"]
        self.Q = saved["Q"]
        self._event_time = saved["event_time"]
        values = saved["state"]
        self._state = None if values is None else PlantState(*values)

    def to_xml(self, model_options=None):
        from model_description import complete, documented  # build time only: build_fmu.py puts fmu_src/ on sys.path

        units, descriptions = documented(PARAMETERS, OUTPUTS, {"Q": ("N", "control force on the block")})
        starts = ["m", "k", "c", "delta", "x1_start", "x2_start", "v_start", "force_tolerance", "Q"]
        return complete(super().to_xml(model_options or {}), units, descriptions,
                        initial_dependencies={name: starts for name in OUTPUTS})

"""ContactPlant, FMI 3.0 edition: Model Exchange and Co-Simulation in one FMU (see README.md beside it).

The same model identifier and variable names (and value references 0-17) as the FMI 2.0 edition.
Co-Simulation integrates with the exact piecewise physics of ``contact_plant_physics``, as the FMI 2.0
edition does; Model Exchange hands the host the right-hand side, the event indicators and the event rules
of ``contact_plant_me``, so that the host's integrator locates contact and lift-off itself.

pythonfmu3 0.3.4 tells the slave neither which interface was instantiated nor the start time: both
interfaces keep one state here (Co-Simulation calls only ``do_step``, Model Exchange only the ME calls),
and the time is the host's ``fmi3SetTime`` (ME) or ``fmi3DoStep`` (CS), 0 before that.
"""

import math
from typing import NamedTuple

from contact_plant_me import (
    STATE_NOMINALS,
    STATES,
    continuous_state,
    derivatives,
    event_indicators,
    event_update,
    smallest_force,
)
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
from contact_plant_pythonfmu3 import release_interpreter_guard_at_exit
from pythonfmu3 import (
    Boolean,
    CoSimulation,
    DefaultExperiment,
    Float64,
    Fmi3Causality,
    Fmi3Initial,
    Fmi3SlaveBase,
    Fmi3Status,
    Fmi3Variability,
    Int32,
    ModelExchange,
)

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
    "x1": ("m", "position of the block (a continuous state)"),
    "x2": ("m", "position of the bumper relative to the block (negative: spring compressed; a continuous state)"),
    "v": ("m/s", "velocity of the block, dx1/dt (a continuous state)"),
    "gap": ("m", "distance from bumper to wall, delta - x1 - x2 (0 in contact)"),
    "Fc": ("N", "contact force on the wall, -k x2 - c dx2/dt in contact, 0 apart"),
    "Fc_min": ("N", "smallest contact force since the last contact onset, exact between communication points "
                    "and events (inf before the first contact)"),
    "event_time": ("s", "Co-Simulation: absolute time of the first mode change located inside the last step "
                        "(-inf: none); Model Exchange: time of the last mode change (-inf: none)"),
    "in_contact": (None, "true while the bumper is on the wall"),
    "impacts": (None, "number of contact onsets so far"),
}
DERIVATIVES = {  # name: (state, unit, description)
    "der(x1)": ("x1", "m/s", "dx1/dt"),
    "der(x2)": ("x2", "m/s", "dx2/dt"),
    "der(v)": ("v", "m/s2", "dv/dt"),
}
INDICATOR_VARIABLES = {  # name: (unit, description), in the order of contact_plant_me.INDICATORS
    "onset_indicator": ("m", "event indicator of contact onset: the gap in free flight, 1 in contact"),
    "lift_off_indicator": ("N", "event indicator of lift-off: Fc in contact, 1 in free flight"),
    "force_extremum_indicator": ("N/s", "event indicator of the extrema of Fc: dFc/dt in contact, 1 in free "
                                        "flight (keeps Fc_min exact)"),
}
# What each unknown depends on in continuous time (Model Exchange) or at a communication point: no output
# depends on the input Q directly, so a master sees no algebraic loop through the controller.
DEPENDENCIES = {
    "x1": ["x1"], "x2": ["x2"], "v": ["v"], "gap": ["x1", "x2"], "Fc": ["x2", "v"], "Fc_min": ["x2", "v"],
    "event_time": [], "in_contact": [], "impacts": [],
    "der(x1)": ["v"], "der(x2)": ["x2", "v"], "der(v)": ["x2", "v", "Q"],
    "onset_indicator": ["x1", "x2"], "lift_off_indicator": ["x2", "v"], "force_extremum_indicator": ["x2", "v", "Q"],
}


class DiscreteStatesUpdate(NamedTuple):
    """What fmi3UpdateDiscreteStates returns, under the attribute names pythonfmu3's binary reads (its own
    ``Fmi3UpdateDiscreteStatesResult`` spells two of them differently, so the binary never sets
    discreteStatesNeedUpdate and nominalsOfContinuousStatesChanged from it)."""

    discreteStatesNeedUpdate: bool = False
    terminateSimulation: bool = False
    nominalContinuousStatesChanged: bool = False
    valuesOfContinuousStatesChanged: bool = False
    nextEventTimeDefined: bool = False
    nextEventTime: float = 0.0


class ContactPlant(Fmi3SlaveBase, ModelExchange, CoSimulation):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.author = "approach-and-touch-fmu contributors"
        self.description = ("Block with a visco-elastic force sensor approaching a wall (Section 2 of the paper), "
                            "exact in Co-Simulation, contact and lift-off as event indicators in Model Exchange")
        self.default_experiment = DefaultExperiment(start_time=0.0, stop_time=2.0, step_size=0.01)
        release_interpreter_guard_at_exit(self.resources, "ContactPlant")
        self.time = 0.0  # pythonfmu3 never passes the start time (no setup_experiment in FMI 3.0)
        for name, (default, _unit, _text) in PARAMETERS.items():
            setattr(self, name, default)
            self.register_variable(Float64(name, causality=Fmi3Causality.parameter,
                                           variability=Fmi3Variability.fixed, initial=Fmi3Initial.exact))
        self.Q = 0.0
        self.register_variable(Float64("Q", causality=Fmi3Causality.input, variability=Fmi3Variability.continuous))
        self._state = None  # set by exit_initialization_mode
        self._params = None  # the parameters, fixed from exit_initialization_mode on
        self._event_time = -math.inf
        self._model_exchange = False  # set by the first Model Exchange call (see _output)
        for name in ("x1", "x2", "v", "gap", "Fc", "Fc_min", "event_time"):
            variability = Fmi3Variability.discrete if name == "event_time" else Fmi3Variability.continuous
            self.register_variable(Float64(name, causality=Fmi3Causality.output, initial=Fmi3Initial.calculated,
                                           variability=variability, getter=lambda name=name: self._output(name)))
        self.register_variable(Boolean("in_contact", causality=Fmi3Causality.output,
                                       variability=Fmi3Variability.discrete, initial=Fmi3Initial.calculated,
                                       getter=lambda: self._output("in_contact")))
        self.register_variable(Int32("impacts", causality=Fmi3Causality.output,
                                     variability=Fmi3Variability.discrete, initial=Fmi3Initial.calculated,
                                     getter=lambda: self._output("impacts")))
        self.register_variable(Float64("time", causality=Fmi3Causality.independent,
                                       variability=Fmi3Variability.continuous))
        references = {variable.name: reference for reference, variable in self.vars.items()}
        for index, (name, (state, _unit, _text)) in enumerate(DERIVATIVES.items()):
            self.register_variable(Float64(name, causality=Fmi3Causality.local, variability=Fmi3Variability.continuous,
                                           initial=Fmi3Initial.calculated, derivative=references[state],
                                           getter=lambda index=index: self._derivatives()[index]))
        for index, name in enumerate(INDICATOR_VARIABLES):
            self.register_variable(Float64(name, causality=Fmi3Causality.local, variability=Fmi3Variability.continuous,
                                           initial=Fmi3Initial.calculated,
                                           getter=lambda index=index: self.get_event_indicators()[index]),
                                   has_event_indicator=True)

    def _parameters(self) -> PlantParameters:
        return PlantParameters(self.m, self.k, self.c, self.delta, self.force_tolerance)

    def _current(self) -> tuple[PlantState, PlantParameters] | None:
        """The state and parameters: in initialization mode, what the current start values give."""
        if self._state is not None:
            return self._state, self._params
        params = self._parameters()
        try:
            return initial_state(self.x1_start, self.x2_start, self.v_start, self.Q, params), params
        except (ValueError, ZeroDivisionError):
            return None

    def _output(self, name):
        current = self._current()
        if current is None:
            return math.nan if name not in ("in_contact", "impacts") else 0
        state, params = current
        if name == "gap":
            return gap(state, params)
        if name == "Fc":
            return contact_force(state, params)
        if name == "Fc_min":  # in CS the physics' exact minimum over the steps, as in the FMI 2.0 edition
            return smallest_force(state, params) if self._model_exchange else state.min_contact_force
        if name == "event_time":
            return self._event_time
        return getattr(state, name)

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
            self.log(message, Fmi3Status.error)
            raise ValueError(message)  # pythonfmu3 returns fmi3Fatal for an exception raised here

    # --- Co-Simulation: the exact physics ---------------------------------------------------------------

    def do_step(self, current_time, step_size):
        if not math.isfinite(self.Q):
            self.log(f"{self.instance_name}: input Q = {self.Q!r} at t = {current_time} is not finite; "
                     "allowed: any finite force in N", Fmi3Status.error)
            return False  # pythonfmu3 reports fmi3Discard
        if not (step_size >= 0.0 and math.isfinite(step_size)):
            self.log(f"{self.instance_name}: communication step {step_size!r} at t = {current_time}; "
                     "allowed: a finite step >= 0", Fmi3Status.error)
            return False
        params = self._params
        errors = step_errors(params, step_size)
        if errors:
            self.log(f"{self.instance_name}: step from t = {current_time}: {'; '.join(errors)}", Fmi3Status.error)
            return False
        try:
            self._state, changes = advance(self._state, self.Q, step_size, params)
        except RuntimeError as error:
            self.log(f"{self.instance_name}: step from t = {current_time}: {error}", Fmi3Status.error)
            return False
        except (ArithmeticError, ValueError) as error:  # overflow in the closed forms: name the parameters
            self.log(f"{self.instance_name}: step from t = {current_time} failed numerically ({error}) with "
                     f"m = {params.m!r}, k = {params.k!r}, c = {params.c!r}, delta = {params.delta!r}, "
                     f"Q = {self.Q!r}", Fmi3Status.error)
            return False
        # No log message per mode change: pythonfmu3 0.3.4 keeps every logged message alive, as PythonFMU
        # does (README, Known limits); event_time and impacts tell a host what happened.
        self._event_time = current_time + changes[0].time if changes else -math.inf
        self.time = current_time + step_size
        return True

    # --- Model Exchange: the host integrates, the FMU switches at events --------------------------------

    def get_number_of_continuous_states(self):
        return len(STATES)

    def get_continuous_states(self):
        state = self._current()[0]
        return [state.x1, state.x2, state.v]  # a list: the binary reads list items only

    def get_nominals_of_continuous_states(self, size):
        return list(STATE_NOMINALS)

    def set_continuous_states(self, values):
        self._model_exchange = True
        self._state = continuous_state(*values, self._state)

    def _derivatives(self):
        state, params = self._current()
        return derivatives(state, self.Q, params)

    def get_continuous_state_derivatives(self):
        if not math.isfinite(self.Q):
            message = (f"{self.instance_name}: input Q = {self.Q!r} at t = {self.time} is not finite; "
                       "allowed: any finite force in N")
            self.log(message, Fmi3Status.error)
            raise ValueError(message)  # pythonfmu3 returns fmi3Fatal for an exception
        return list(self._derivatives())

    def get_event_indicators(self):
        state, params = self._current()
        return list(event_indicators(state, self.Q, params))

    def update_discrete_states(self):
        self._model_exchange = True
        outcome = event_update(self._state, self.Q, self._params)
        self._state = outcome.state
        if outcome.change is not None:
            self._event_time = self.time
        return DiscreteStatesUpdate(valuesOfContinuousStatesChanged=outcome.change is not None)

    # --- FMU state: the whole internal state, as plain values (the default serialization is JSON) --------

    def _get_fmu_state(self):
        s = self._state
        return {"time": self.time, "Q": self.Q, "event_time": self._event_time, "me": self._model_exchange,
                "state": None if s is None else [s.x1, s.x2, s.v, s.in_contact, s.impacts, s.min_contact_force,
                                                 s.gap]}

    def _set_fmu_state(self, saved):
        self.time = saved["time"]
        self.Q = saved["Q"]
        self._event_time = saved["event_time"]
        self._model_exchange = saved["me"]
        values = saved["state"]
        self._state = None if values is None else PlantState(*values)

    def to_xml(self, model_options=None):
        # build time only: build_fmu.py puts fmu_src/ on sys.path
        from model_description import complete_fmi3, documented

        units, descriptions = documented(
            PARAMETERS, OUTPUTS, {name: entry[1:] for name, entry in DERIVATIVES.items()}, INDICATOR_VARIABLES,
            {"Q": ("N", "control force on the block"), "time": ("s", "time")})
        starts = ["m", "k", "c", "delta", "x1_start", "x2_start", "v_start", "force_tolerance", "Q"]
        unknowns = [*OUTPUTS, *DERIVATIVES]
        return complete_fmi3(super().to_xml(model_options or {}), units, descriptions, DEPENDENCIES,
                             {name: starts for name in unknowns}, dict(zip(STATES, STATE_NOMINALS)))

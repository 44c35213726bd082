"""BangBangController, FMI 3.0 edition: Co-Simulation and Model Exchange in one FMU (see README.md beside it).

The same model identifier, variable names and behaviour as the FMI 2.0 edition (value references 0-19 are
the same; ``time`` and the event indicator come after them).

* Co-Simulation, as the FMI 2.0 edition: contact is detected at the communication point where the input
  Fc first exceeds ``contact_threshold`` (the outputs answer at that very point), then the switches come
  at t_contact + t_i, announced in ``next_event_time``.
* Model Exchange: no continuous states.  The outputs are discrete states, changed only in
  ``update_discrete_states``: there the contact is latched (at the host's time) once Fc exceeds the
  threshold, and the next switch is returned as ``nextEventTime``, so the host stops exactly there and the
  next event applies it.  Contact is noticed at any event (an input that jumps, as a contact onset of the
  plant does with c > 0, is an event in any host), and the event indicator ``contact_indicator`` makes one
  where Fc rises through the threshold continuously (the plant with c = 0, or a ramp).

pythonfmu3 0.3.4 tells the slave neither which interface was instantiated nor the start time: the Model
Exchange behaviour starts with the first ``update_discrete_states`` (the initial event), and the time is the
host's ``fmi3SetTime`` (ME) or ``fmi3DoStep`` (CS), 0 before that.
"""

import math
from typing import NamedTuple

from bangbang_contact import contact_indicator, detected_contact
from bangbang_design import design
from bangbang_pythonfmu3 import release_interpreter_guard_at_exit
from bangbang_robust import Uncertainty, robust_design
from bangbang_schedule import ControlOutput, Schedule, control_output, switches_passed
from pythonfmu3 import (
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
    "m": (1.0, "kg", "the controller's model of the block's mass"),
    "k": (100.0, "N/m", "the controller's model of the sensor stiffness"),
    "c": (2.0, "N.s/m", "the controller's model of the sensor damping"),
    "Fd": (5.0, "N", "desired contact force"),
    "Qm": (10.0, "N", "saturation of the control force"),
    "contact_threshold": (0.0, "N", "contact is detected when the measured Fc exceeds this"),
    "uncertainty_m": (0.0, None, "relative half-width of the true mass around m the design must cover"),
    "uncertainty_k": (0.0, None, "relative half-width of the true stiffness around k the design must cover"),
    "uncertainty_c": (0.0, None, "relative half-width of the true damping around c the design must cover"),
    "max_delay": (0.0, "s", "largest delay of a force change at the plant the design must cover"),
}
CALCULATED = {
    "v_approach": ("m/s", "largest approach velocity of the strategy (the speed to approach at)"),
    "t1": ("s", "first switch after contact (0 if the strategy has none)"),
    "t2": ("s", "second switch after contact (0 if none)"),
    "t3": ("s", "third switch after contact (0 if none)"),
}
OUTPUTS = {
    "Q": ("N", "control force on the block"),
    "next_event_time": ("s", "absolute time of the next scheduled switch (inf: none pending)"),
    "t_contact": ("s", "absolute time at which contact was detected (-1 before)"),
    "phase": (None, "0 before contact, then i while the i-th force level applies"),
}
INDICATOR = {"contact_indicator": ("N", "event indicator of contact detection: Fc - contact_threshold above the "
                                        "threshold, 1 N less at or below it, 1 once contact is detected")}
STRATEGIES = (0, 1, 2, 3, 4)


class DiscreteStatesUpdate(NamedTuple):
    """What fmi3UpdateDiscreteStates returns, under the attribute names pythonfmu3's binary reads (its own
    ``Fmi3UpdateDiscreteStatesResult`` spells two of them differently)."""

    discreteStatesNeedUpdate: bool = False
    terminateSimulation: bool = False
    nominalContinuousStatesChanged: bool = False
    valuesOfContinuousStatesChanged: bool = False
    nextEventTimeDefined: bool = False
    nextEventTime: float = 0.0


class BangBangController(Fmi3SlaveBase, ModelExchange, CoSimulation):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.author = "approach-and-touch-fmu contributors"
        self.description = "Time-optimal bang-bang computed-torque contact controller (strategies 1-4 of the paper)"
        self.default_experiment = DefaultExperiment(start_time=0.0, stop_time=1.5, step_size=0.01)
        release_interpreter_guard_at_exit(self.resources, "BangBangController")
        self.time = 0.0  # pythonfmu3 never passes the start time (no setup_experiment in FMI 3.0)
        self.strategy = 4
        self.register_variable(Int32("strategy", causality=Fmi3Causality.parameter,
                                     variability=Fmi3Variability.fixed, initial=Fmi3Initial.exact))
        for name, (default, _unit, _text) in PARAMETERS.items():
            setattr(self, name, default)
            self.register_variable(Float64(name, causality=Fmi3Causality.parameter,
                                           variability=Fmi3Variability.fixed, initial=Fmi3Initial.exact))
        self.Fc = 0.0
        self.register_variable(Float64("Fc", causality=Fmi3Causality.input, variability=Fmi3Variability.continuous))
        self._design = None
        for name in CALCULATED:
            self.register_variable(Float64(name, causality=Fmi3Causality.calculatedParameter,
                                           variability=Fmi3Variability.fixed, initial=Fmi3Initial.calculated,
                                           getter=lambda name=name: self._calculated(name)))
        self._schedule = None
        self._latched_contact = None
        self._event_output = None  # Model Exchange: the ControlOutput of the last event (None: not in ME)
        self._last_output = (None, None)  # ((t_contact, time), ControlOutput): the outputs are read one by one
        for name in ("Q", "next_event_time", "t_contact"):
            self.register_variable(Float64(name, causality=Fmi3Causality.output, variability=Fmi3Variability.discrete,
                                           initial=Fmi3Initial.calculated, getter=lambda name=name: self._output(name)))
        self.register_variable(Int32("phase", causality=Fmi3Causality.output, variability=Fmi3Variability.discrete,
                                     initial=Fmi3Initial.calculated, getter=lambda: self._output("phase")))
        self.register_variable(Float64("time", causality=Fmi3Causality.independent,
                                       variability=Fmi3Variability.continuous))
        self.register_variable(Float64("contact_indicator", causality=Fmi3Causality.local,
                                       variability=Fmi3Variability.continuous, initial=Fmi3Initial.calculated,
                                       getter=lambda: self.get_event_indicators()[0]),
                               has_event_indicator=True)

    # --- outputs ----------------------------------------------------------------------------------------

    def _calculated(self, name):
        if self.strategy == 0 or self._design is None:
            return 0.0
        if name == "v_approach":
            return self._design.v_approach
        switch = getattr(self._design, name)
        return 0.0 if switch is None else switch

    def _contact_time(self):
        """Co-Simulation: contact at this communication point counts at once (direct feedthrough)."""
        return detected_contact(self._latched_contact, self.Fc, self.contact_threshold, self.time)

    def _output(self, name):
        if self._schedule is None:  # before initialization is complete
            return {"Q": 0.0, "phase": 0, "next_event_time": math.inf, "t_contact": -1.0}[name]
        t_contact = self._latched_contact if self._event_output is not None else self._contact_time()
        if name == "t_contact":
            return -1.0 if t_contact is None else t_contact
        if self._event_output is not None:
            return getattr(self._event_output, name)
        key, output = self._last_output
        if key != (t_contact, self.time):
            key = (t_contact, self.time)
            output = self._control(t_contact, self.time)
            self._last_output = key, output
        return getattr(output, name)

    def _control(self, t_contact, time) -> ControlOutput:
        if self.strategy == 0:  # Fd from the start, phase 1 throughout
            return ControlOutput(self.Fd, 1, math.inf)
        return control_output(self._schedule, t_contact, time)

    # --- FMI ----------------------------------------------------------------------------------------------

    def exit_initialization_mode(self):
        problem = self._initialization_problem()
        if problem:
            message = f"cannot initialize BangBangController: {problem}"  # the host's logger names the instance
            self.log(message, Fmi3Status.error)
            raise ValueError(message)  # pythonfmu3 returns fmi3Fatal for an exception raised here

    def _initialization_problem(self):
        if self.strategy not in STRATEGIES:
            return f"strategy = {self.strategy!r}; allowed: 0 (constant Fd) or 1, 2, 3, 4 (force steps)"
        if not math.isfinite(self.contact_threshold) or self.contact_threshold < 0:
            return f"contact_threshold = {self.contact_threshold!r}; allowed: a finite force >= 0 N"
        try:
            if self.strategy == 0:
                design(1, self.m, self.k, self.c, self.Fd, self.Qm)  # validates the parameters only
                self._schedule = Schedule((self.Fd,), (), before_contact=self.Fd)
                return None
            bounds = Uncertainty(self.uncertainty_m, self.uncertainty_k, self.uncertainty_c, self.max_delay)
            self._design = robust_design(self.strategy, self.m, self.k, self.c, self.Fd, self.Qm, bounds)
        except ValueError as error:
            return str(error)
        if not self._design.feasible:
            robust = "" if self._design.uncertainty.is_zero else " and these bounds"
            return f"strategy {self.strategy} does not exist for these parameters{robust}: {self._design.reason}"
        self._schedule = Schedule(self._design.levels, self._design.switch_times)
        return None

    def do_step(self, current_time, step_size):
        self.time = current_time  # the host's time: the start time is never passed to the FMU
        self._latched_contact = self._contact_time()
        end = current_time + step_size
        for late in switches_passed(self._schedule, self._latched_contact, current_time, end):
            self.log(f"{self.instance_name}: the step [{current_time!r}, {end!r}] passes over the switch at "
                     f"t = {late!r}; it is applied {end - late:.3g} s late, at the end of the step "
                     "(step onto next_event_time to avoid this)", Fmi3Status.warning)
        self.time = end
        return True

    # --- Model Exchange: no continuous states; contact and switches are events ----------------------------

    def get_continuous_state_derivatives(self):
        return []

    def get_event_indicators(self):
        latched = self._latched_contact if self._event_output is not None else None
        return [contact_indicator(latched, self.Fc, self.contact_threshold)]

    def update_discrete_states(self):
        self._latched_contact = detected_contact(self._latched_contact, self.Fc, self.contact_threshold, self.time)
        output = self._event_output = self._control(self._latched_contact, self.time)
        pending = math.isfinite(output.next_event_time)
        return DiscreteStatesUpdate(nextEventTimeDefined=pending,
                                    nextEventTime=output.next_event_time if pending else 0.0)

    def _get_fmu_state(self):
        output = self._event_output
        return {"time": self.time, "Fc": self.Fc, "latched_contact": self._latched_contact,
                "event_output": None if output is None else [output.Q, output.phase, output.next_event_time]}

    def _set_fmu_state(self, saved):
        self.time, self.Fc, self._latched_contact = saved["time"], saved["Fc"], saved["latched_contact"]
        output = saved["event_output"]
        self._event_output = None if output is None else ControlOutput(*output)

    def to_xml(self, model_options=None):
        # build time only: build_fmu.py puts fmu_src/ on sys.path
        from model_description import complete_fmi3, documented

        units, descriptions = documented(PARAMETERS, CALCULATED, OUTPUTS, INDICATOR, {
            "Fc": ("N", "measured contact force"),
            "strategy": (None, "0: constant Fd from the start; 1-4: the paper's schedules with that many steps"),
            "time": ("s", "time"),
        })
        design_inputs = ["strategy", *PARAMETERS]
        initial = {name: design_inputs for name in CALCULATED}
        initial.update({name: [*design_inputs, "Fc"] for name in OUTPUTS})
        return complete_fmi3(super().to_xml(model_options or {}), units, descriptions,
                             {name: ["Fc"] for name in [*OUTPUTS, *INDICATOR]}, initial)

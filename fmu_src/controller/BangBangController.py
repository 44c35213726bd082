"""BangBangController: the paper's time-optimal bang-bang computed-torque schedule as an FMI 2.0 CS slave.

At exitInitializationMode it designs its own schedule from its model of the plant: the paper's
(``bangbang_design``), or, with bounds on the model error and on late switching, the fastest schedule that
keeps one impact for every plant and delay within them (``bangbang_robust``; all bounds 0: the paper's).
Before contact Q = 0 (strategy 0: Q = Fd from the start).  Contact is detected at the communication point
where the input Fc first exceeds ``contact_threshold``: Q answers at that very point (direct feedthrough)
and then follows the schedule, with switches at t_contact + t_i announced in ``next_event_time``.
"""

import math

from bangbang_design import design
from bangbang_pythonfmu import release_interpreter_guard_at_exit
from bangbang_robust import Uncertainty, robust_design
from bangbang_schedule import Schedule, control_output, switches_passed
from pythonfmu import DefaultExperiment, Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status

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
    "phase": (None, "0 before contact, then i while the i-th force level applies"),
    "next_event_time": ("s", "absolute time of the next scheduled switch (inf: none pending)"),
    "t_contact": ("s", "absolute time at which contact was detected (-1 before)"),
}
STRATEGIES = (0, 1, 2, 3, 4)


class BangBangController(Fmi2Slave):
    author = "approach-and-touch-fmu contributors"
    description = "Time-optimal bang-bang computed-torque contact controller (strategies 1-4 of the paper)"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=1.5, step_size=0.01)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        release_interpreter_guard_at_exit(self.resources, "BangBangController")
        self.strategy = 4
        self.register_variable(Integer("strategy", causality=Fmi2Causality.parameter,
                                       variability=Fmi2Variability.fixed))
        for name, (default, _unit, _text) in PARAMETERS.items():
            setattr(self, name, default)
            self.register_variable(Real(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self.Fc = 0.0
        self.register_variable(Real("Fc", causality=Fmi2Causality.input, variability=Fmi2Variability.continuous))
        self._design = None
        for name in CALCULATED:
            self.register_variable(Real(name, causality=Fmi2Causality.calculatedParameter,
                                        variability=Fmi2Variability.fixed, initial=Fmi2Initial.calculated,
                                        getter=lambda name=name: self._calculated(name)))
        self._schedule = None
        self._latched_contact = None
        self._last_output = (None, None)  # ((t_contact, time), ControlOutput): the outputs are read one by one
        self._time = 0.0
        for name in ("Q", "next_event_time", "t_contact"):
            self.register_variable(Real(name, causality=Fmi2Causality.output, initial=Fmi2Initial.calculated,
                                        getter=lambda name=name: self._output(name)))
        self.register_variable(Integer("phase", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete,
                                       initial=Fmi2Initial.calculated, getter=lambda: self._output("phase")))

    # --- outputs ----------------------------------------------------------------------------------------

    def _calculated(self, name):
        if self.strategy == 0 or self._design is None:
            return 0.0
        if name == "v_approach":
            return self._design.v_approach
        switch = getattr(self._design, name)
        return 0.0 if switch is None else switch

    def _contact_time(self):
        if self._latched_contact is not None:
            return self._latched_contact
        return self._time if self.Fc > self.contact_threshold else None

    def _output(self, name):
        if self._schedule is None:  # before initialization is complete
            return {"Q": 0.0, "phase": 0, "next_event_time": math.inf, "t_contact": -1.0}[name]
        if self.strategy == 0:
            return {"Q": self.Fd, "phase": 1, "next_event_time": math.inf,
                    "t_contact": self._contact_time() if self._contact_time() is not None else -1.0}[name]
        t_contact = self._contact_time()
        if name == "t_contact":
            return -1.0 if t_contact is None else t_contact
        key, output = self._last_output
        if key != (t_contact, self._time):
            key = (t_contact, self._time)
            output = control_output(self._schedule, t_contact, self._time)
            self._last_output = key, output
        return getattr(output, name)

    # --- FMI ----------------------------------------------------------------------------------------------

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._time = start_time

    def exit_initialization_mode(self):
        problem = self._initialization_problem()
        if problem:
            message = f"cannot initialize BangBangController: {problem}"  # the host's logger names the instance
            self.log(message, Fmi2Status.error)
            raise ValueError(message)  # PythonFMU returns fmi2Fatal for an exception raised here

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
        self._latched_contact = self._contact_time()
        end = current_time + step_size
        for late in switches_passed(self._schedule, self._latched_contact, current_time, end):
            self.log(f"{self.instance_name}: the step [{current_time!r}, {end!r}] passes over the switch at "
                     f"t = {late!r}; it is applied {end - late:.3g} s late, at the end of the step "
                     "(step onto next_event_time to avoid this)", Fmi2Status.warning)
        self._time = end
        return True

    def _get_fmu_state(self):
        return {"time": self._time, "Fc": self.Fc, "latched_contact": self._latched_contact}

    def _set_fmu_state(self, saved):
        self._time, self.Fc, self._latched_contact = saved["time"], saved["Fc"], saved["latched_contact"]

    def to_xml(self, model_options=None):
        from model_description import complete, documented  # build time only: build_fmu.py puts fmu_src/ on sys.path

        units, descriptions = documented(PARAMETERS, CALCULATED, OUTPUTS, {
            "Fc": ("N", "measured contact force"),
            "strategy": (None, "0: constant Fd from the start; 1-4: the paper's schedules with that many steps"),
        })
        design_inputs = ["strategy", *PARAMETERS]
        initial = {name: design_inputs for name in CALCULATED}
        initial.update({name: [*design_inputs, "Fc"] for name in OUTPUTS})
        return complete(super().to_xml(model_options or {}), units, descriptions,
                        output_dependencies={name: ["Fc"] for name in OUTPUTS}, initial_dependencies=initial)

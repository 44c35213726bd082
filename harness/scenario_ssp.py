"""The approach-and-touch system as an SSP file (``dist/ApproachAndTouch.ssp``), on ``harness.cosim.ssp``.

``approach_and_touch_ssp`` writes the system of ``harness.scenario`` for one strategy, with the paper's values
and ``plant.v_start`` written as the number the controller will calculate (an SSP cannot express the master's
parameter binding ``controller.v_approach -> plant.v_start``).  ``approach_and_touch_ssp_system`` reads such a
file back for the master, with another strategy if asked.
"""

from __future__ import annotations

from pathlib import Path

from harness.cosim.master import ParameterBinding, System
from harness.cosim.ssp import Experiment, SspError, load_ssp, with_start_values, write_ssp
from harness.scenario import DIST

SSP_FILE = DIST / "ApproachAndTouch.ssp"

#: The paper's values (Figs. 3-6), written explicitly for both FMUs (they are also the FMUs' defaults).
PAPER_START_VALUES = {
    "plant.m": 1.0, "plant.k": 100.0, "plant.c": 2.0, "plant.delta": 0.1, "plant.x1_start": 0.0,
    "plant.x2_start": 0.0,
    "controller.m": 1.0, "controller.k": 100.0, "controller.c": 2.0, "controller.Fd": 5.0, "controller.Qm": 10.0,
}


def approach_and_touch_start_values(strategy: int = 4, start_values: dict | None = None) -> dict[str, float]:
    """The paper's values for ``strategy`` with ``plant.v_start`` set to the controller's design v_approach
    (what the master's parameter binding would copy at initialization), unless ``start_values`` sets it."""
    from harness.design import DEFAULTS, design

    values = {**PAPER_START_VALUES, "controller.strategy": int(strategy), **(start_values or {})}
    if "plant.v_start" not in values:
        if values["controller.strategy"] == 0:
            v_start = 0.0  # strategy 0 has no design; the controller reports v_approach = 0
        else:
            model = {name: float(values.get(f"controller.{name}", default)) for name, default in DEFAULTS.items()}
            v_start = design(values["controller.strategy"], **model).v_approach
        values["plant.v_start"] = v_start
    return values


def approach_and_touch_ssp(path: Path | str = SSP_FILE, strategy: int = 4, start_values: dict | None = None,
                           plant_fmu: Path | str | None = None, controller_fmu: Path | str | None = None,
                           experiment: Experiment | None = None, fixed_step: float | None = None) -> Path:
    """Write the approach-and-touch system (harness.scenario) for ``strategy`` as an .ssp.

    ``plant.v_start`` is the controller's design approach velocity, written as a number (see the module
    docstring); the parameter set is named ``strategy<N>``.  With ``fixed_step`` (h), a second set
    ``strategy<N>_fixed_step`` follows it: the same values with the controller designing for force changes up
    to ``harness.design.jacobi_max_delay(h)`` late (what a fixed-step host of step <= h adds) and
    ``plant.v_start`` its approach velocity.  The FMUs default to those of dist/.
    """
    from harness.design import DEFAULTS, Uncertainty, jacobi_max_delay, robust_design
    from harness.scenario import CONTROLLER_FMU, PLANT_FMU, approach_and_touch_system

    values = approach_and_touch_start_values(strategy, start_values)
    system = approach_and_touch_system(strategy, values, plant_fmu or PLANT_FMU, controller_fmu or CONTROLLER_FMU)
    description = (f"Approach-and-touch (ContactPlant + BangBangController), strategy {strategy}, "
                   f"approach at v_start = {values['plant.v_start']!r} m/s")
    more = {}
    if fixed_step is not None:
        model = {name: float(values.get(f"controller.{name}", default)) for name, default in DEFAULTS.items()}
        max_delay = jacobi_max_delay(fixed_step)
        robust = robust_design(strategy, **model, uncertainty=Uncertainty(max_delay=max_delay))
        if not robust.feasible:
            raise SspError(f"no {strategy}-step design for a fixed step of {fixed_step!r} s: {robust.reason}")
        late = {**values, "controller.max_delay": max_delay, "plant.v_start": robust.v_approach}
        more[f"strategy{strategy}_fixed_step"] = {
            instance.name: {key.partition(".")[2]: value for key, value in late.items()
                            if key.partition(".")[0] == instance.name} for instance in system.instances}
        description += (f"; parameter set strategy{strategy}_fixed_step: for fixed-step hosts with a step up to "
                        f"{fixed_step!r} s, v_start = {robust.v_approach!r} m/s")
    return write_ssp(path, system, experiment or Experiment(), name="ApproachAndTouch",
                     parameter_set=f"strategy{strategy}", description=description, more_parameter_sets=more)


def with_strategy(system: System, start_values: dict, strategy: int | None) -> System:
    """``system`` (the approach-and-touch one, as loaded from an .ssp) with ``start_values`` applied on top.

    ``strategy`` sets ``controller.strategy`` and, unless ``start_values`` sets ``plant.v_start``, replaces the
    file's ``plant.v_start`` by the master's binding ``controller.v_approach -> plant.v_start``, as
    ``harness.scenario`` does.
    """
    values = dict(start_values)
    bindings = []
    if strategy is not None:
        values["controller.strategy"] = strategy
        if "plant.v_start" not in values:
            bindings.append(ParameterBinding("controller.v_approach", "plant.v_start"))
    return with_start_values(system, values, bindings)


def approach_and_touch_ssp_system(path: Path | str, start_values: dict[str, float] | None = None,
                                  strategy: int | None = None, extract_to: Path | str | None = None) -> System:
    """The ``System`` of an approach-and-touch .ssp, with ``start_values`` and ``strategy`` (``with_strategy``)."""
    return with_strategy(load_ssp(path, extract_to).system, start_values or {}, strategy)

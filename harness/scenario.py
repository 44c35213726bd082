"""The approach-and-touch system: ContactPlant + BangBangController, wired as in the paper."""

from __future__ import annotations

import functools
from pathlib import Path

from harness.cosim.archive import read_model_description
from harness.cosim.system import MODEL_EXCHANGE, Connection, EventIndicator, Instance, ParameterBinding, System

DIST = Path(__file__).resolve().parent.parent / "dist"
PLANT_FMU = DIST / "ContactPlant.fmu"
CONTROLLER_FMU = DIST / "BangBangController.fmu"
# The FMI 3.0 editions: the plant has Model Exchange and Co-Simulation, the controller too.
PLANT_FMU3 = DIST / "fmi3" / "ContactPlant.fmu"
CONTROLLER_FMU3 = DIST / "fmi3" / "BangBangController.fmu"



def edition_fmus(plant_fmu, controller_fmu, fmi3: bool, plant_me: bool, controller_me: bool):
    """The plant and controller FMUs of the built-in system: those given, else (None) the FMI 3.0 editions
    where --fmi3, --plant-me or --controller-me asks for them (Model Exchange is in those only), else the FMI
    2.0 FMUs."""
    plant = plant_fmu if plant_fmu is not None else PLANT_FMU3 if fmi3 or plant_me else PLANT_FMU
    controller = (controller_fmu if controller_fmu is not None else
                  CONTROLLER_FMU3 if fmi3 or controller_me else CONTROLLER_FMU)
    return plant, controller


# The paper's Figs. 3-6: delta = 0.1 m, the block starts at x1 = 0 with the strategy's approach velocity.
DEFAULT_START_VALUES = {"plant.x1_start": 0.0, "plant.delta": 0.1}


def _declares(fmu: Path | str, variable: str) -> bool:
    """Whether the FMU file declares ``variable`` (a plant of the user's may have no ``event_time``)."""
    path = Path(fmu)
    try:
        status = path.stat()
    except OSError:
        return False  # the master names the missing file
    return variable in _variable_names(str(path.resolve()), status.st_mtime_ns, status.st_size)


@functools.lru_cache(maxsize=64)
def _variable_names(path: str, mtime_ns: int, size: int) -> frozenset[str]:
    try:
        return frozenset(v.name for v in read_model_description(path).modelVariables)
    except Exception:  # noqa: BLE001 - not a readable FMU: the master says so when it loads it
        return frozenset()


def approach_and_touch_system(
    strategy: int = 4,
    start_values: dict[str, float] | None = None,
    plant_fmu: Path | str = PLANT_FMU,
    controller_fmu: Path | str = CONTROLLER_FMU,
    plant_interface: str | None = None,
    controller_interface: str | None = None,
) -> System:
    """Plant and controller with plant.Fc -> controller.Fc and controller.Q -> plant.Q.

    ``start_values`` uses ``instance.variable`` names.  Unless it sets ``plant.v_start``, the plant starts
    with the controller's calculated ``v_approach`` (read after the controller's initialization).
    Contact onsets and lift-offs are state events (``plant.gap`` falling and rising, and ``plant.impacts``,
    a counter, so that several onsets in one step are all found), and the rise of ``plant.Fc`` through
    ``controller.contact_threshold`` (default 0), where the controller sees the contact; the plant's
    ``event_time`` (the onset or lift-off it located inside its step) is the first guess of their location.
    The controller's switches are time events.  ``plant_interface``, ``controller_interface``: "ModelExchange"
    to have the master integrate that FMU (the FMI 3.0 editions have it; its own events are then located by the
    integrator), None for Co-Simulation.
    """
    values = {**DEFAULT_START_VALUES, "controller.strategy": strategy, **(start_values or {})}
    per_instance: dict[str, dict[str, float]] = {"plant": {}, "controller": {}}
    for qualified, value in values.items():
        instance, _, variable = qualified.partition(".")
        if instance not in per_instance or not variable:
            raise ValueError(f"start value {qualified!r}: names must be plant.<variable> or controller.<variable>")
        per_instance[instance][variable] = value
    bindings = [] if "v_start" in per_instance["plant"] else [
        ParameterBinding("controller.v_approach", "plant.v_start")]
    # The controller detects contact where Fc first exceeds its threshold: that crossing is an event of its
    # own.  It coincides with the onset when the impact force c v is above the threshold; it comes after the
    # onset when Fc rises from the threshold continuously (an elastic bumper, c = 0, or a positive threshold).
    threshold = per_instance["controller"].get("contact_threshold", 0.0)
    indicators = [EventIndicator("plant.gap"), EventIndicator("plant.impacts"),
                  EventIndicator("plant.Fc", direction=+1, level=threshold)]
    return System(
        instances=[Instance("plant", plant_fmu, per_instance["plant"], plant_interface),
                   Instance("controller", controller_fmu, per_instance["controller"], controller_interface)],
        connections=[Connection("plant.Fc", "controller.Fc"), Connection("controller.Q", "plant.Q")],
        indicators=indicators,
        # A Model Exchange instance announces its time events itself (nextEventTime), and its state events are
        # located by the master's integrator: the output that announces them would be a second source.
        time_events=[] if controller_interface == MODEL_EXCHANGE else ["controller.next_event_time"],
        event_hints=["plant.event_time"] if plant_interface != MODEL_EXCHANGE and _declares(plant_fmu, "event_time")
        else [],
        bindings=bindings,
    )

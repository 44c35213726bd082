"""The approach-and-touch system as a source of sweep scenarios (``harness.cosim.sweep``).

A source gives the system of each scenario: its start values, and the ``strategy`` axis, which here sets
``controller.strategy`` with ``plant.v_start`` following the design (the master's binding
``controller.v_approach -> plant.v_start``) unless the scenario sets it.  The latency axis delays the
connection into ``controller.Fc``: the controller's detection.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from harness.cosim.master import System
from harness.cosim.sweep import SystemSource

DETECTION_INPUT = "controller.Fc"


@dataclass(frozen=True)
class ApproachAndTouchSource:
    """``harness.scenario.approach_and_touch_system`` with fixed ``start_values`` under every scenario."""

    strategy: int = 4
    start_values: dict = field(default_factory=dict)
    plant_fmu: str | None = None
    controller_fmu: str | None = None
    plant_interface: str | None = None  # "ModelExchange": integrated by the master (the FMI 3.0 plant)
    controller_interface: str | None = None
    default_latency_input = DETECTION_INPUT

    def system(self, start_values: dict, strategy: int | None) -> System:
        from harness.scenario import CONTROLLER_FMU, PLANT_FMU, approach_and_touch_system

        return approach_and_touch_system(self.strategy if strategy is None else strategy,
                                         {**self.start_values, **start_values},
                                         self.plant_fmu or PLANT_FMU, self.controller_fmu or CONTROLLER_FMU,
                                         self.plant_interface, self.controller_interface)

    def describe(self) -> dict:
        """What identifies the source besides its system's content (``sweep.system_identity``): no paths."""
        return {"kind": "approach-and-touch", "strategy": self.strategy, "start_values": self.start_values,
                "interfaces": [self.plant_interface, self.controller_interface]}


@dataclass(frozen=True)
class ApproachAndTouchSystemSource(SystemSource):
    """A loaded approach-and-touch system (e.g. ``dist/ApproachAndTouch.ssp``) whose ``strategy`` (the
    source's, or the scenario's) sets ``controller.strategy`` (``harness.scenario_ssp.with_strategy``)."""

    strategy: int | None = None
    default_latency_input: str | None = DETECTION_INPUT

    def system(self, start_values: dict, strategy: int | None) -> System:
        from harness.scenario_ssp import with_strategy

        return with_strategy(self.base, {**self.start_values, **start_values},
                             self.strategy if strategy is None else strategy)

    def describe(self) -> dict:
        return {**super().describe(), "strategy": self.strategy}

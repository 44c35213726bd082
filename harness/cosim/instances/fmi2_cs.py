"""An FMI 2.0 Co-Simulation instance: ``fmi2DoStep`` over each communication step (``Fmi2CoSimulation``)."""

from __future__ import annotations

import ctypes

from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import fmi2False, fmi2LastSuccessfulTime, fmi2Real, fmi2Terminated, fmi2Warning

from harness.cosim.instances.fmi2_access import Fmi2Access
from harness.cosim.system import CO_SIMULATION


class Fmi2CoSimulation(Fmi2Access):
    interface = CO_SIMULATION

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.do_step = self._make_do_step()

    def asks_to_terminate(self) -> bool:
        """After fmi2Discard: whether the FMU wants the simulation to end (fmi2GetBooleanStatus(fmi2Terminated);
        an FMU that cannot say does not)."""
        try:
            return bool(self.slave.getBooleanStatus(fmi2Terminated))
        except Exception:  # noqa: BLE001 - the status function is optional in effect (PythonFMU: fmi2Error)
            return False

    def last_successful_time(self) -> float | None:
        """fmi2GetRealStatus(fmi2LastSuccessfulTime): where an FMU that ended the simulation got to (None: it
        cannot say)."""
        value = fmi2Real()
        try:
            status = self.slave._functions["fmi2GetRealStatus"](self.slave.component, fmi2LastSuccessfulTime,
                                                                ctypes.byref(value))
        except Exception:  # noqa: BLE001 - optional in effect
            return None
        return value.value if status <= fmi2Warning else None

    def _make_do_step(self):
        """doStep(t, h), counted."""
        if self.profile:
            def do_step_profiled(t, h):
                self.do_step_calls += 1
                self.slave.doStep(currentCommunicationPoint=t, communicationStepSize=h,
                                  noSetFMUStatePriorToCurrentPoint=False)

            return do_step_profiled
        call, component = self.slave._functions["fmi2DoStep"], self.slave.component

        def do_step(t, h):
            self.do_step_calls += 1
            status = call(component, t, h, fmi2False)
            if status > fmi2Warning:
                raise FMICallException(function="fmi2DoStep", status=status)

        return do_step

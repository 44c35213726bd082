"""An FMI 3.0 Co-Simulation instance: ``fmi3DoStep`` over each communication step (``Fmi3CoSimulation``).

Instantiated without event mode (``eventModeUsed=false``: the FMU handles its events inside doStep) and, where
the FMU declares ``mightReturnEarlyFromDoStep``, with early return allowed: an FMU that returns early at an event
of its own makes ``do_step`` return that instant (``lastSuccessfulTime``), where the master ends the step of
every instance.  ``terminateSimulation`` ends the run cleanly at ``lastSuccessfulTime``.
"""

from __future__ import annotations

import ctypes

from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import fmi3Boolean, fmi3Float64, fmi3Warning

from harness.cosim.instances.base import SimulationEnded
from harness.cosim.instances.fmi3_access import Fmi3Access
from harness.cosim.system import CO_SIMULATION


class Fmi3CoSimulation(Fmi3Access):
    interface = CO_SIMULATION

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.may_stop_early = bool(self.description.coSimulation.mightReturnEarlyFromDoStep)
        self._last_time = None
        self.do_step = self._make_do_step()

    def asks_to_terminate(self) -> bool:
        return self._terminate.value

    def last_successful_time(self) -> float | None:
        return self._last_time

    def _make_do_step(self):
        call, component = self._function("fmi3DoStep"), self.slave.component
        event, terminate, early, last = fmi3Boolean(), fmi3Boolean(), fmi3Boolean(), fmi3Float64()
        self._terminate = terminate
        references = [ctypes.byref(flag) for flag in (event, terminate, early, last)]
        no_set_prior = fmi3Boolean(False)

        def do_step(t, h):
            self.do_step_calls += 1
            terminate.value = early.value = False
            status = call(component, t, h, no_set_prior, *references)
            if status > fmi3Warning:
                self._last_time = last.value
                raise FMICallException(function="fmi3DoStep", status=status)
            if terminate.value:
                self._last_time = last.value
                raise SimulationEnded(last.value, "terminateSimulation from fmi3DoStep")
            if early.value:
                return last.value
            return None

        return do_step

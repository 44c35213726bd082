"""A minimal FMPy driver for tests: one FMU, fixed inputs, stepping where the test says."""

from __future__ import annotations

from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2Fatal

from harness.cosim.exit_guard import release
from harness.cosim.fmi_log import FmiLog
from harness.cosim.fmu_cache import compensate_pythonfmu_dict_release


class SlaveRunner:
    def __init__(self, fmu: Path, start_values: dict | None = None, instance_name: str = "instance",
                 start_time: float = 0.0):
        self.description = read_model_description(str(fmu))
        self.variables = {v.name: v for v in self.description.modelVariables}
        self.unzipped = extract(str(fmu))
        self.log = FmiLog()
        self.failed_fatally = False  # then no FMI call is allowed on the instance, not even fmi2FreeInstance
        self.slave = FMU2Slave(guid=self.description.guid, unzipDirectory=self.unzipped,
                               modelIdentifier=self.description.coSimulation.modelIdentifier,
                               instanceName=instance_name)
        try:
            self.slave.instantiate(loggingOn=True, callbacks=self.log.callbacks)
        finally:  # also after a failed fmi2Instantiate (harness.cosim.fmu_cache)
            compensate_pythonfmu_dict_release(Path(self.unzipped) / "resources")
        self.slave.setupExperiment(startTime=start_time)
        self.slave.enterInitializationMode()
        for name, value in (start_values or {}).items():
            self.set(name, value)
        self.time = start_time

    def finish_initialization(self):
        self._call(self.slave.exitInitializationMode)
        return self

    def _call(self, function, *args, **kwargs):
        try:
            return function(*args, **kwargs)
        except FMICallException as error:
            self.failed_fatally |= error.status == fmi2Fatal
            raise

    def set(self, name, value):
        v = self.variables[name]
        if v.type == "Real":
            self._call(self.slave.setReal, [v.valueReference], [float(value)])
        elif v.type == "Integer":
            self._call(self.slave.setInteger, [v.valueReference], [int(value)])
        elif v.type == "Boolean":
            self._call(self.slave.setBoolean, [v.valueReference], [bool(value)])

    def get(self, name):
        v = self.variables[name]
        if v.type == "Real":
            return self._call(self.slave.getReal, [v.valueReference])[0]
        if v.type == "Integer":
            return self._call(self.slave.getInteger, [v.valueReference])[0]
        return bool(self._call(self.slave.getBoolean, [v.valueReference])[0])

    def step_to(self, t_next: float):
        self._call(self.slave.doStep, currentCommunicationPoint=self.time, communicationStepSize=t_next - self.time,
                   noSetFMUStatePriorToCurrentPoint=False)
        self.time = t_next

    def fatal(self) -> bool:
        """Whether the instance has answered fmi2Fatal (told by a call of this runner, or by the FMU's log).

        FMI 2.0 allows no call after it, and PythonFMU 0.7.0 has by then released the slave's objects (its
        ``handle_py_exception`` ``Py_DECREF``s the class, the instance and its log list and keeps the
        pointers): fmi2Terminate calls into the freed instance and fmi2FreeInstance releases all three a second
        time, and the garbage collector crashes on them later (README, Known limits)."""
        return self.failed_fatally or any(m.status == fmi2Fatal for m in self.log.messages)

    def close(self):
        """fmi2Terminate and fmi2FreeInstance, unless the instance failed fatally: then it is left alone (and
        stays allocated, as the master leaves such an instance)."""
        if self.fatal():
            return
        release(self.slave)

"""A minimal FMPy driver for tests: one FMU, fixed inputs, stepping where the test says."""

from __future__ import annotations

from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from harness.cosim.fmi_log import FmiLog
from harness.cosim.fmu_cache import compensate_pythonfmu_dict_release
from harness.cosim.master import release


class SlaveRunner:
    def __init__(self, fmu: Path, start_values: dict | None = None, instance_name: str = "instance",
                 start_time: float = 0.0):
        self.description = read_model_description(str(fmu))
        self.variables = {v.name: v for v in self.description.modelVariables}
        self.unzipped = extract(str(fmu))
        self.log = FmiLog()
        self.slave = FMU2Slave(guid=self.description.guid, unzipDirectory=self.unzipped,
                               modelIdentifier=self.description.coSimulation.modelIdentifier,
                               instanceName=instance_name)
        self.slave.instantiate(loggingOn=True, callbacks=self.log.callbacks)
        compensate_pythonfmu_dict_release(Path(self.unzipped) / "resources")
        self.slave.setupExperiment(startTime=start_time)
        self.slave.enterInitializationMode()
        for name, value in (start_values or {}).items():
            self.set(name, value)
        self.time = start_time

    def finish_initialization(self):
        self.slave.exitInitializationMode()
        return self

    def set(self, name, value):
        v = self.variables[name]
        if v.type == "Real":
            self.slave.setReal([v.valueReference], [float(value)])
        elif v.type == "Integer":
            self.slave.setInteger([v.valueReference], [int(value)])
        elif v.type == "Boolean":
            self.slave.setBoolean([v.valueReference], [bool(value)])

    def get(self, name):
        v = self.variables[name]
        if v.type == "Real":
            return self.slave.getReal([v.valueReference])[0]
        if v.type == "Integer":
            return self.slave.getInteger([v.valueReference])[0]
        return bool(self.slave.getBoolean([v.valueReference])[0])

    def step_to(self, t_next: float):
        self.slave.doStep(currentCommunicationPoint=self.time, communicationStepSize=t_next - self.time,
                          noSetFMUStatePriorToCurrentPoint=False)
        self.time = t_next

    def close(self):
        release(self.slave)

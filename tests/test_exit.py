"""Processes that load the FMUs exit cleanly: a few runs of each ``python -m harness exitcheck`` check
(the README quotes the full counts), on FMUs and an SSP built from the current sources."""

from __future__ import annotations

import pytest

import build_fmu
from harness import exitcheck

RUNS = 5


@pytest.fixture(scope="module")
def fmu_folder(built_fmus):
    folder = next(iter(built_fmus.values())).parent
    build_fmu.build_ssp(folder, built_fmus)
    return folder


@pytest.mark.parametrize("check", list(exitcheck.DEFAULT_RUNS))
def test_every_run_exits_with_status_0_after_its_work(fmu_folder, check):
    (count,) = exitcheck.run_checks(fmu_folder, RUNS, (check,))
    if count.skipped:
        pytest.skip(count.skipped)
    assert (count.runs, count.work_done, count.clean) == (RUNS, RUNS, RUNS), exitcheck.table([count]) + "\n" + \
        count.first_failure


FREE_AND_COLLECT = """
import gc, sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
fmu = sys.argv[1]
md = read_model_description(fmu)
name = md.coSimulation.modelIdentifier
slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu), modelIdentifier=name, instanceName="x")
for _ in range(5):
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    slave.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.1)
    slave.freeFMUstate(slave.getFMUstate())
    slave.terminate()
    slave.fmi2FreeInstance(slave.component)
gc.collect()  # pythonfmu's variable getters close over the instance: each instance is a reference cycle
print(sum(type(obj).__name__ == name for obj in gc.get_objects()))
"""


@pytest.mark.parametrize("model", ["ContactPlant", "BangBangController"])
def test_freed_instances_leave_no_slave_object_behind(built_fmus, model):
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-c", FREE_AND_COLLECT, str(built_fmus[model])],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split()[-1] == "0", f"{model} instances still alive after fmi2FreeInstance"

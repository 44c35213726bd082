"""Processes that load the FMUs exit cleanly: a few runs of each ``python -m harness exitcheck`` check
(the README quotes the full counts), on FMUs and an SSP built from the current sources."""

from __future__ import annotations

import os
import sys

import pytest

import build_fmu
from harness import exitcheck

RUNS = 5


@pytest.fixture(scope="module")
def fmu_folder(built_fmus, built_fmi3_fmus):
    folder = next(iter(built_fmus.values())).parent  # the FMI 3.0 editions are in its fmi3/
    build_fmu.build_ssp(folder, built_fmus)
    return folder


@pytest.mark.parametrize("check", list(exitcheck.DEFAULT_RUNS))
def test_every_run_exits_with_status_0_after_its_work(fmu_folder, check):
    if check == "ecos-native":
        from test_interop import require_ecos

        require_ecos()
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


GUARD_WIRING = """
import ctypes, json, os, sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
fmu = sys.argv[1]
md = read_model_description(fmu)
name = md.coSimulation.modelIdentifier
slaves = [FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu), modelIdentifier=name, instanceName=str(i))
          for i in range(2)]
for slave in slaves:
    slave.instantiate()
guard = next(module for module_name, module in sys.modules.items() if module_name.endswith("_pythonfmu"))
paths = sorted(guard._registered)
found = [hasattr(ctypes.CDLL(path, mode=os.RTLD_NOLOAD), "finalizePythonInterpreter") for path in paths]
print(json.dumps({"paths": paths, "found": found,
                  "loaded": sorted(os.path.realpath(slave.dll._name) for slave in slaves)}))
for slave in slaves:
    slave.terminate()
    slave.freeInstance()
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the guard is for PythonFMU's Linux binary")
@pytest.mark.parametrize("model", ["ContactPlant", "BangBangController"])
def test_in_a_python_host_each_fmu_binary_registers_its_exit_guard(built_fmus, model):
    """The FMU's own guard (README, Known limits): registered once per loaded binary, for exactly the
    libraries the host loaded (two instances, two extracted copies), each exporting
    ``finalizePythonInterpreter``."""
    import json
    import subprocess

    done = subprocess.run([sys.executable, "-c", GUARD_WIRING, str(built_fmus[model])],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    wiring = json.loads(done.stdout.strip().splitlines()[-1])
    assert [os.path.realpath(path) for path in wiring["paths"]] == wiring["loaded"], wiring
    assert len(wiring["loaded"]) == 2 and all(wiring["found"]), wiring


CRASH_AT_EXIT = """
import atexit, os, resource, signal


def test_crashes_in_finalization():  # as a PythonFMU defect would, after the last report
    resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
    atexit.register(os.kill, os.getpid(), signal.SIGSEGV)


def test_other():
    pass
"""


@pytest.mark.parametrize("crash", [True, False])
def test_a_worker_that_crashes_after_its_last_report_fails_the_run(tmp_path, crash):
    """tests/worker_exit.py: pytest-xdist reads a worker's results before it exits and ignores how it exits; a
    worker killed by SIGSEGV in Python's finalization made a run of passed tests exit 0.  Now the run fails
    with a line naming the worker and the signal (and a run whose workers exit 0 still passes)."""
    import subprocess
    from pathlib import Path

    test_file = tmp_path / "test_crafted.py"
    test_file.write_text(CRASH_AT_EXIT if crash else CRASH_AT_EXIT.replace("atexit.register", "print"))
    tests = Path(__file__).resolve().parent
    environment = {**os.environ, "PYTHONPATH": str(tests)}
    done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-n", "2", "-p", "worker_exit", "-p",
                           "no:cacheprovider", test_file.name], cwd=tmp_path, capture_output=True, text=True,
                          timeout=120, env=environment)
    assert "2 passed" in done.stdout, done.stdout + done.stderr
    if crash:
        assert done.returncode == 1, done.stdout + done.stderr
        assert "ended with SIGSEGV after its last report" in done.stdout
    else:
        assert done.returncode == 0, done.stdout + done.stderr
        assert "ended with" not in done.stdout

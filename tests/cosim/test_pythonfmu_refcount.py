"""PythonFMU 0.7.0's fmi2Instantiate takes one reference too many from its slave module's ``__dict__``: the
master gives it back (``fmu_cache.compensate_pythonfmu_dict_release``), or the dict is freed while in use and the
garbage collector crashes later (segfaults seen in test sessions, wherever the collection happened to run)."""

from __future__ import annotations

import gc
import sys

from harness.cosim.master import Instance, Master, System


def _deficit(module_dict) -> int:
    """How far the dict's reference count is below the references the collector can see (0 when right;
    sys.getrefcount counts its own argument)."""
    gc.collect()
    return len(gc.get_referrers(module_dict)) - (sys.getrefcount(module_dict) - 1)


def test_instantiating_a_pythonfmu_fmu_leaves_its_module_dict_counted_right(built_fmus):
    def run(name):
        Master(System([Instance(name, built_fmus["BangBangController"])]), step=0.1).simulate(0.0, 0.2)

    run("warm-up")  # loads this content and imports its module
    module_dict = vars(sys.modules["BangBangController"])
    before = _deficit(module_dict)  # other hosts in this process (FMPy, libcosim) may have taken some already
    for i in range(4):  # distinct instance names: each is a new fmi2Instantiate, not a reset of a pooled one
        run(f"controller{i}")
    assert vars(sys.modules["BangBangController"]) is module_dict
    assert _deficit(module_dict) <= before


# After fmi2Fatal PythonFMU 0.7.0 has released the slave's class, instance and log list (handle_py_exception's
# cleanPyObject) and keeps the pointers; fmi2Terminate uses them and fmi2FreeInstance releases them again.
# Run in a process of its own: the double release crashes that process's next garbage collection.
FATAL_THEN_CLOSE = """
import gc, json, sys
from pathlib import Path
from fmu_runner import SlaveRunner


def slack(obj):
    '''References to obj beyond those the collector can see (its count minus one for the argument here).'''
    gc.collect()
    seen = sum(sum(1 for x in gc.get_referents(r) if x is obj) for r in gc.get_referrers(obj))
    return sys.getrefcount(obj) - 1 - seen


runner = SlaveRunner(Path(sys.argv[1]), {"strategy": 4})  # a first instance imports the module
runner.finish_initialization()
runner.close()
cls = sys.modules["BangBangController"].BangBangController
before = slack(cls)
for _ in range(3):
    runner = SlaveRunner(Path(sys.argv[1]), {"strategy": 4, "uncertainty_k": 1.5})
    try:
        runner.finish_initialization()
    except Exception:
        pass
    else:
        raise SystemExit("exitInitializationMode should have failed with fmi2Fatal")
    runner.close()
    for obj in gc.get_objects():  # visit every object the collector tracks
        gc.get_referents(obj)
print(json.dumps({"fatal": runner.fatal(), "before": before, "after": slack(cls)}))
"""


def test_closing_a_runner_after_fmi2fatal_leaves_the_instance_alone(built_fmus):
    """Three times: fmi2ExitInitializationMode fails fatally (a bad bound), then SlaveRunner.close(); the process
    must survive full collections and the slave class's count must stay where it was (without the fix: SIGSEGV
    in the collector, or one reference fewer per failed instance)."""
    import json
    import os
    import subprocess
    from pathlib import Path

    tests = Path(__file__).resolve().parents[1]  # tests/, where fmu_runner is
    environment = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tests.parent), str(tests)])}
    done = subprocess.run([sys.executable, "-c", FATAL_THEN_CLOSE, str(built_fmus["BangBangController"])],
                          capture_output=True, text=True, timeout=120, env=environment)
    assert done.returncode == 0, f"exit status {done.returncode}\n{done.stdout}\n{done.stderr[-3000:]}"
    counts = json.loads(done.stdout.strip().splitlines()[-1])
    assert counts == {"fatal": True, "before": counts["before"], "after": counts["before"]}


def test_an_idle_instance_whose_reset_fails_fatally_is_discarded_not_freed(c_fmus, monkeypatch):
    """The pool (harness.cosim.fmu_cache) makes no FMI call on an instance whose fmi2Reset answered fmi2Fatal, not even
    fmi2FreeInstance, and instantiates a new one; another failed reset still frees the old instance."""
    from fmpy.fmi1 import FMICallException

    from harness.cosim import fmu_cache

    system = System([Instance("counter", c_fmus["Counter"])])
    fmu_cache.clear()  # (earlier tests may have left several; the pool's reset check adds one)
    Master(system, step=0.5).simulate(0.0, 1.0)  # leaves an idle instance named "counter"
    for status, freed in ((4, 0), (3, 1)):
        (idle,) = fmu_cache.load(c_fmus["Counter"]).idle[("CoSimulation", "counter")]
        calls = []

        def failing_reset(status=status):
            raise FMICallException("fmi2Reset", status)

        monkeypatch.setattr(idle.slave, "reset", failing_reset)
        monkeypatch.setattr(idle.slave, "fmi2FreeInstance", calls.append)
        before = fmu_cache.counters()
        result = Master(system, step=0.5).simulate(0.0, 1.0)
        after = fmu_cache.counters()
        assert len(result.values["counter.count"]) == 3  # run on a new instance
        assert (len(calls), after.frees - before.frees) == (freed, freed)
        assert after.discarded - before.discarded == 1 - freed
        assert after.instantiations - before.instantiations == 1


REFUSING_SLAVE = '''
import os

from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class RefusingSlave(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        if os.environ.get("REFUSING_SLAVE_REFUSES"):
            raise RuntimeError("refused")
        self.value = 0.0
        self.register_variable(Real("value", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        return True
'''


def test_a_refused_instantiation_leaves_the_module_dict_counted_right(tmp_path, monkeypatch):
    """PythonFMU has taken the dict's reference by the time the slave's __init__ raises; the master gives it back
    even though fmi2Instantiate failed."""
    import pytest
    from pythonfmu import FmuBuilder

    from harness.cosim.master import MasterError

    script = tmp_path / "RefusingSlave.py"
    script.write_text(REFUSING_SLAVE)
    fmu = FmuBuilder.build_FMU(script, dest=tmp_path / "out")
    system = System([Instance("refusing", fmu)])
    Master(system, step=0.5).simulate(0.0, 1.0)  # imports the module
    module_dict = vars(sys.modules["RefusingSlave"])
    before = _deficit(module_dict)
    monkeypatch.setenv("REFUSING_SLAVE_REFUSES", "1")
    for i in range(3):
        with pytest.raises(MasterError, match="refused"):
            Master(System([Instance(f"refusing{i}", fmu)]), step=0.5).simulate(0.0, 1.0)
    assert vars(sys.modules["RefusingSlave"]) is module_dict
    assert _deficit(module_dict) <= before


def test_an_instance_that_logged_fmi2fatal_is_discarded_when_given_back(c_fmus):
    """Whatever its user saw, an instance that logged fmi2Fatal goes back to no pool and gets no FMI call."""
    from harness.cosim import fmu_cache
    from harness.cosim.fmi_log import FmiLog

    fmu = fmu_cache.load(c_fmus["Counter"])
    log = FmiLog()
    instance = fmu_cache.acquire(fmu, "logged-fatal", log)
    instance.relay.callbacks.logger(None, b"logged-fatal", 4, b"", b"injected")  # as the FMU would
    before = fmu_cache.counters()
    fmu_cache.give_back(instance)
    after = fmu_cache.counters()
    assert [m.status for m in log.messages] == [4]
    assert fmu.idle.get(("CoSimulation", "logged-fatal"), []) == []
    assert (after.discarded - before.discarded, after.frees - before.frees) == (1, 0)

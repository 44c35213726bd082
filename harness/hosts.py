"""External fixed-step co-simulation hosts driving the dist/ FMUs in this process, for ``harness.bench``.

* OSP libcosim (``libcosimpy``): the two FMUs added to an execution and connected by hand.
* FMPy's SSP runner (``fmpy.ssp.simulation.simulate_ssp``) on ``dist/ApproachAndTouch.ssp`` with the file's
  parameter values passed as its ``parameter_set`` (it does not apply the SSD's bindings itself).

FMPy's runner frees its instances through ``harness.cosim.master.release`` (which also empties PythonFMU's exit
guard, see README, Known limits).  ``tests/test_interop.py`` checks these hosts' outcomes; this module only
runs them for timing.
"""

from __future__ import annotations

import shutil
import sys
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from harness.scenario import CONTROLLER_FMU, PLANT_FMU


@dataclass
class Trace:
    """What a host produced: sample times, x2 and impacts at each sample, and the doStep count."""

    time: np.ndarray
    x2: np.ndarray
    impacts: np.ndarray
    do_step_calls: int
    fmu_seconds: float | None = None  # inside FMU calls (our master only)
    fmu_calls: int = 0
    steps: int = 0
    loop_seconds: float = 0.0


def libcosim_by_hand(step: float, stop_time: float, strategy: int = 4):
    """x2, impacts and the doStep count of a libcosim run at the fixed step ``step``."""
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    from harness.design import design

    log_output_level(CosimLogLevel.ERROR)
    steps = round(stop_time / step)
    execution = CosimExecution.from_step_size(step_size=round(step * 1e9))  # nanoseconds
    plant = execution.add_local_slave(CosimLocalSlave(fmu_path=str(PLANT_FMU), instance_name="plant"))
    controller = execution.add_local_slave(CosimLocalSlave(fmu_path=str(CONTROLLER_FMU), instance_name="controller"))
    ref = {(slave, v.name.decode()): v.reference for slave in (plant, controller)
           for v in execution.slave_variables(slave)}
    execution.integer_initial_value(controller, ref[controller, "strategy"], strategy)
    v_approach = design(strategy, 1.0, 100.0, 2.0, 5.0, 10.0).v_approach  # what the controller calculates
    execution.real_initial_value(plant, ref[plant, "v_start"], v_approach)
    execution.connect_real_variables(plant, ref[plant, "Fc"], controller, ref[controller, "Fc"])
    execution.connect_real_variables(controller, ref[controller, "Q"], plant, ref[plant, "Q"])
    series = CosimObserver.create_time_series(buffer_size=steps + 1)
    execution.add_observer(series)
    series.start_time_series(plant, ref[plant, "x2"], CosimVariableType.REAL)
    series.start_time_series(plant, ref[plant, "impacts"], CosimVariableType.INTEGER)
    execution.simulate_until(target_time=round(stop_time * 1e9))
    # from step 1: libcosimpy drops a sample per step number 0 it finds
    times, _, x2 = series.time_series_real_samples(plant, ref[plant, "x2"], from_step=1, sample_count=steps)
    _, _, impacts = series.time_series_integer_samples(plant, ref[plant, "impacts"], from_step=1,
                                                       sample_count=steps)
    return np.asarray(times) * 1e-9, np.asarray(x2), np.asarray(impacts), 2 * steps


def fmpy_ssp(step: float, stop_time: float):
    import fmpy.ssp.simulation
    from fmpy.ssp.simulation import simulate_ssp

    from harness.cosim.ssp import fmpy_parameter_set
    from harness.scenario_ssp import SSP_FILE

    fmpy.ssp.simulation.free_fmu = _free_fmu_keeping_its_library
    raw = simulate_ssp(str(SSP_FILE), stop_time=stop_time, step_size=step,
                       parameter_set=fmpy_parameter_set(SSP_FILE))
    # a row holds the time at the start of a step and the values at its end
    return raw["time"] + step, raw["plant.x2"], raw["plant.impacts"], 2 * len(raw)


def _free_fmu_keeping_its_library(component) -> None:
    from harness.cosim.exit_guard import release

    release(component.fmu)
    shutil.rmtree(component.unzipdir, ignore_errors=True)


def _give_back_pythonfmu_references() -> None:
    """Each host above instantiates both PythonFMU FMUs once per run, in this process: give back the reference
    PythonFMU 0.7.0 takes from each slave module's ``__dict__`` (``harness.cosim.fmu_cache``;
    unbalanced, the garbage collector of a process running these hosts crashed later)."""
    from harness.cosim.fmu_cache import give_back_module_dict_reference

    for fmu in (PLANT_FMU, CONTROLLER_FMU):
        give_back_module_dict_reference(fmu.stem)  # the slave module is named as the FMU (build_fmu.py)


def benchmark_hosts(stop_time: float) -> dict[str, Callable]:
    def traced(run):
        def host(step):
            try:
                time, x2, impacts, calls = run(step, stop_time)
            finally:
                _give_back_pythonfmu_references()
            return Trace(np.asarray(time), np.asarray(x2), np.asarray(impacts), calls)

        return host

    hosts = {"FMPy SSP runner": traced(fmpy_ssp)}
    if sys.version_info >= (3, 11):
        try:
            import libcosimpy  # noqa: F401
        except ImportError:
            pass
        else:
            hosts["libcosim"] = traced(libcosim_by_hand)
    return hosts

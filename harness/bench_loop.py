"""``python -m harness bench --loop``: what this master costs beyond the FMU calls, measured side by side.

Three figures, each from runs alternated in one process (or, for the command line, one after the other in
child processes), medians of ``repeats``:

* the master's stepping loop (``Statistics.loop_seconds``: first exchange to last row, rollback and event
  location included) against a bare FMU2Slave loop over the very same communication steps (FMUs loaded once
  and reset, then per step: exchange Fc and Q, doStep both; no state saving, no recording), at h = 1e-3 and
  1e-2 on the 4-step scenario;
* location trials per state event on the 4-step scenario and on the paper's Fig. 2 case with an elastic
  bumper (c = 0: many impacts), with the event instants;
* the CPU time of a ``python -m harness simulate --no-plot`` process against the same command run the way
  the code path before the lazy imports and the standard-library FMUs ran it: every command's modules
  imported first, and ``scipy.optimize`` and numpy, which the FMUs imported then.
"""

from __future__ import annotations

import math
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

from harness.cosim.archive import extract_archive, read_model_description
from harness.cosim.cli_util import plural
from harness.cosim.master import Master
from harness.scenario import CONTROLLER_FMU, CONTROLLER_FMU3, PLANT_FMU, PLANT_FMU3, approach_and_touch_system

OLD_CODE_PATH_IMPORTS = ("harness.bench", "harness.design", "harness.figures", "harness.reference",
                         "harness.simulate_cli", "scipy.optimize", "numpy")


class _BareSlave:
    """One FMU, loaded once, driven with FMPy's FMU2Slave or FMU3Slave and nothing else."""

    def __init__(self, path: Path, name: str, fmi3: bool = False):
        description = read_model_description(path)
        self.folder = str(extract_archive(path, None, kind="FMU"))
        self.refs = {v.name: v.valueReference for v in description.modelVariables}
        self.slave = (FMU3Slave if fmi3 else FMU2Slave)(
            guid=description.guid, unzipDirectory=self.folder,
            modelIdentifier=description.coSimulation.modelIdentifier, instanceName=name)
        self.slave.instantiate()
        self._free = self.slave.fmi3FreeInstance if fmi3 else self.slave.fmi2FreeInstance
        self.final_force = math.nan  # the plant's Fc after the last bare loop

    def close(self) -> None:
        self.slave.terminate()
        self._free(self.slave.component)
        shutil.rmtree(self.folder, ignore_errors=True)


def _initialize_fmi2(plant: _BareSlave, controller: _BareSlave):
    """The 4-step scenario's initialization; the slaves' getReal and setReal."""
    p, c = plant.refs, controller.refs
    for bare in (plant, controller):
        bare.slave.reset()
        bare.slave.setupExperiment(startTime=0.0, stopTime=1.0)
        bare.slave.enterInitializationMode()
    controller.slave.setInteger([c["strategy"]], [4])
    controller.slave.exitInitializationMode()
    (v_approach,) = controller.slave.getReal([c["v_approach"]])
    plant.slave.setReal([p["x1_start"], p["delta"], p["v_start"]], [0.0, 0.1, v_approach])
    plant.slave.exitInitializationMode()
    return "getReal", "setReal"


def _initialize_fmi3(plant: _BareSlave, controller: _BareSlave):
    p, c = plant.refs, controller.refs
    for bare in (plant, controller):
        bare.slave.reset()
    controller.slave.setInt32([c["strategy"]], [4])
    plant.slave.setFloat64([p["x1_start"], p["delta"]], [0.0, 0.1])
    for bare in (plant, controller):
        bare.slave.enterInitializationMode(startTime=0.0, stopTime=1.0)
    controller.slave.exitInitializationMode()
    (v_approach,) = controller.slave.getFloat64([c["v_approach"]])
    plant.slave.setFloat64([p["v_start"]], [v_approach])
    plant.slave.exitInitializationMode()
    return "getFloat64", "setFloat64"


def _bare_loop_seconds(plant: _BareSlave, controller: _BareSlave, steps: list[float], fmi3: bool) -> float:
    get, set_ = (_initialize_fmi3 if fmi3 else _initialize_fmi2)(plant, controller)
    plant_get, plant_set = getattr(plant.slave, get), getattr(plant.slave, set_)
    controller_get, controller_set = getattr(controller.slave, get), getattr(controller.slave, set_)
    fc, q, fc_in, q_in = [plant.refs["Fc"]], [controller.refs["Q"]], [controller.refs["Fc"]], [plant.refs["Q"]]
    started = time.perf_counter()
    t = 0.0
    for h in steps:
        controller_set(fc_in, plant_get(fc))
        plant_set(q_in, controller_get(q))
        plant.slave.doStep(t, h)
        controller.slave.doStep(t, h)
        t += h
    seconds = time.perf_counter() - started
    plant.final_force = plant_get(fc)[0]
    return seconds


def loop_overhead(step: float, repeats: int, fmi3: bool = False) -> dict:
    """Median master loop and bare loop seconds over the master's own communication steps (``fmi3``: the FMI
    3.0 editions, Co-Simulation, against a bare FMU3Slave loop)."""
    fmus = {"plant_fmu": PLANT_FMU3, "controller_fmu": CONTROLLER_FMU3} if fmi3 else {}
    system = approach_and_touch_system(4, **fmus)
    nominal = Master(system, step=step).simulate(0.0, 1.0)
    steps = np.diff(np.unique(nominal.values["time"])).tolist()
    plant = _BareSlave(PLANT_FMU3 if fmi3 else PLANT_FMU, "plant", fmi3)
    controller = _BareSlave(CONTROLLER_FMU3 if fmi3 else CONTROLLER_FMU, "controller", fmi3)
    master_seconds, bare_seconds = [], []
    try:
        for _ in range(repeats):
            master_seconds.append(Master(system, step=step).simulate(0.0, 1.0).statistics.loop_seconds)
            bare_seconds.append(_bare_loop_seconds(plant, controller, steps, fmi3))
    finally:
        plant.close()
        controller.close()
    master_force = float(nominal.values["plant.Fc"][-1])
    if abs(plant.final_force - master_force) > 1e-6:
        raise RuntimeError(f"the bare loop ended at Fc = {plant.final_force!r} N, the master at {master_force!r} N: "
                           "they did not run the same scenario")
    master, bare = statistics.median(master_seconds), statistics.median(bare_seconds)
    return {"step": step, "communication_steps": len(steps), "master_loop_s": master, "bare_loop_s": bare,
            "ratio": master / bare, **({"fmi_version": "3.0"} if fmi3 else {})}


def trials_per_event() -> list[dict]:
    cases = {"4-step (Fig. 6)": (4, {}, 1.0),
             "Fig. 2, c = 0": (0, {"plant.delta": 0.2, "plant.c": 0.0, "controller.c": 0.0}, 10.0)}
    rows = []
    for name, (strategy, start_values, stop) in cases.items():
        stats = Master(approach_and_touch_system(strategy, start_values), step=1e-2).simulate(0.0, stop).statistics
        state_events = [e for e in stats.events if e.kind == "state"]
        rows.append({"case": name, "state_events": len(state_events), "rollbacks": stats.rollbacks,
                     "location_trials": stats.location_trials,
                     "trials_per_event": stats.location_trials / max(1, stats.rollbacks),
                     "first_events": [e.time for e in state_events[:3]]})
    return rows


def _child_cpu_seconds(command: list[str]) -> float:
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run(command, check=True, capture_output=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def cli_cpu(repeats: int) -> dict:
    with tempfile.TemporaryDirectory() as folder:
        arguments = ["simulate", "--no-plot", "--output", str(Path(folder) / "r.csv")]
        today = [sys.executable, "-m", "harness", *arguments]
        old = [sys.executable, "-c", "import importlib, sys; "
               f"[importlib.import_module(m) for m in {OLD_CODE_PATH_IMPORTS!r}]; "
               f"from harness.__main__ import main; sys.exit(main({arguments!r}))"]
        now, before = [], []
        for _ in range(repeats):
            now.append(_child_cpu_seconds(today))
            before.append(_child_cpu_seconds(old))
    return {"cpu_s": statistics.median(now), "old_code_path_cpu_s": statistics.median(before),
            "ratio": statistics.median(now) / statistics.median(before)}


def run_loop_bench(repeats: int = 5) -> dict:
    results = {"loop": [], "events": trials_per_event(), "cli": None}
    for step in (1e-3, 1e-2):
        row = loop_overhead(step, repeats)
        results["loop"].append(row)
        print(f"  h = {step:g} s: master loop {row['master_loop_s'] * 1e3:.1f} ms, bare FMU2Slave loop "
              f"{row['bare_loop_s'] * 1e3:.1f} ms over the same {row['communication_steps']} steps: "
              f"{row['ratio']:.2f}x", flush=True)
    results["loop_fmi3"] = []
    for step in (1e-3, 1e-2):
        row = loop_overhead(step, repeats, fmi3=True)
        results["loop_fmi3"].append(row)
        print(f"  FMI 3.0 editions, h = {step:g} s: master loop {row['master_loop_s'] * 1e3:.1f} ms, bare FMU3Slave "
              f"loop {row['bare_loop_s'] * 1e3:.1f} ms over the same {row['communication_steps']} steps: "
              f"{row['ratio']:.2f}x", flush=True)
    for row in results["events"]:
        print(f"  {row['case']}: {plural(row['state_events'], 'state event')}, "
              f"{plural(row['location_trials'], 'location trial')}, "
              f"{row['trials_per_event']:.2f} per event", flush=True)
    results["cli"] = cli_cpu(repeats)
    cli = results["cli"]
    print(f"  simulate --no-plot: {cli['cpu_s']:.2f} s CPU, the old code path {cli['old_code_path_cpu_s']:.2f} s: "
          f"{100 * cli['ratio']:.0f} %", flush=True)
    return results

"""``python -m harness sweep --bench``: the sweep's throughput against a bare FMU2Slave loop, side by side.

The scenario is the 4-step design (1 s, h = 1e-2, event location), with plant.k varied over 99.95..100.05.
The floor is a bare loop over the same FMU2Slave instances, loaded once and reset (fmi2Reset) between
scenarios, as FMPy's parameter-variation example does: per scenario it initializes both FMUs and replays the
communication steps of the master's nominal run (exchange Q and Fc, two doSteps), with no rollback, no event
location and no recording.  The sweep is then timed with 1 and 2 local workers over the same scenarios;
the worker processes report their resident memory after every chunk.
"""

from __future__ import annotations

import shutil
import statistics
import time

import numpy as np

from harness.cosim.cli_util import plural
from harness.cosim.master import Master
from harness.cosim.sweep import Settings, parse_vary, scenario_values, sweep
from harness.outcomes import contact_outcomes
from harness.scenario import CONTROLLER_FMU, PLANT_FMU, approach_and_touch_system
from harness.scenario_sweep import ApproachAndTouchSource


def _load(path):
    from fmpy.fmi2 import FMU2Slave

    from harness.cosim.archive import extract_archive, read_model_description

    description = read_model_description(path)
    folder = str(extract_archive(path, None, kind="FMU"))
    slave = FMU2Slave(guid=description.guid, unzipDirectory=folder,
                      modelIdentifier=description.coSimulation.modelIdentifier, instanceName=path.stem)
    slave.instantiate()
    return slave, {v.name: v.valueReference for v in description.modelVariables}, folder


def bare_loop(k_values, step_sizes) -> tuple[float, float, list[int]]:
    """Wall and CPU seconds per scenario of the bare loop, and its impacts per scenario (a sanity check)."""
    (plant, p, plant_dir), (controller, c, controller_dir) = _load(PLANT_FMU), _load(CONTROLLER_FMU)
    impacts = []
    started, cpu = time.perf_counter(), time.process_time()
    for k in k_values:
        for slave in (plant, controller):
            slave.reset()
            slave.setupExperiment(startTime=0.0, stopTime=1.0)
            slave.enterInitializationMode()
        controller.setInteger([c["strategy"]], [4])
        controller.exitInitializationMode()
        (v_approach,) = controller.getReal([c["v_approach"]])
        plant.setReal([p["x1_start"], p["delta"], p["k"], p["v_start"]], [0.0, 0.1, float(k), v_approach])
        plant.exitInitializationMode()
        t = 0.0
        for h in step_sizes:
            controller.setReal([c["Fc"]], plant.getReal([p["Fc"]]))
            plant.setReal([p["Q"]], controller.getReal([c["Q"]]))
            plant.doStep(t, h)
            controller.doStep(t, h)
            t += h
        impacts.append(plant.getInteger([p["impacts"]])[0])
    seconds = (time.perf_counter() - started) / len(k_values)
    cpu_seconds = (time.process_time() - cpu) / len(k_values)
    for slave, folder in ((plant, plant_dir), (controller, controller_dir)):
        slave.terminate()
        slave.fmi2FreeInstance(slave.component)
        shutil.rmtree(folder, ignore_errors=True)
    return seconds, cpu_seconds, impacts


def run_bench(count: int = 200, context: str | None = None) -> int:
    nominal = Master(approach_and_touch_system(4), step=1e-2).simulate(0.0, 1.0)
    times = np.unique(nominal.values["time"])
    step_sizes = np.diff(times).tolist()
    values = scenario_values([parse_vary("plant.k", f"99.95:100.05:{count}")])
    k_values = [v["plant.k"] for v in values]
    print(f"sweep benchmark: 4-step scenario, 1 s, h = 1e-2, event location; {count} scenarios "
          f"(plant.k 99.95..100.05); the master's nominal run: {len(step_sizes)} communication steps, "
          f"{nominal.statistics.do_step_calls['plant']} doSteps per FMU")
    floor, floor_cpu, bare_impacts = bare_loop(k_values, step_sizes)
    print(f"  bare FMU2Slave loop (FMUs loaded once, fmi2Reset): {1e3 * floor:.2f} ms wall, {1e3 * floor_cpu:.2f} ms "
          f"CPU per scenario (impacts 1 in {bare_impacts.count(1)} of {count})")
    source, settings = ApproachAndTouchSource(), Settings()
    by_workers = {}
    for workers in (1, 2):
        result = sweep(source, values, contact_outcomes, settings, workers=workers, context=context)
        ok = sum(row["status"] == "ok" for row in result.rows)
        inside = statistics.median(row["wall_time"] for row in result.rows)
        per_scenario = result.seconds * workers / count
        by_workers[workers] = result.seconds
        rss = [(pid, m[0], m[-1]) for pid, m in result.worker_memory.items()]
        print(f"  sweep, {plural(workers, 'worker')}: {result.seconds:.2f} s wall ({ok} ok), "
              f"{60 * count / result.seconds:.0f} scenarios/min; per scenario and worker {1e3 * per_scenario:.2f} ms "
              f"= {per_scenario / floor:.2f}x the bare loop (pool start-up included); median inside a worker "
              f"{1e3 * inside:.2f} ms = {inside / floor:.2f}x")
        cpu = result.cpu_seconds / count
        print(f"    CPU time in the workers: {1e3 * cpu:.2f} ms per scenario = {cpu / floor_cpu:.2f}x the bare "
              "loop's CPU time")
        for pid, (n0, first), (n1, last) in rss:
            growth = (last - first) / max(1, n1 - n0) / 2**10
            print(f"    worker {pid}: resident memory {first / 2**20:.1f} MiB after {n0} scenarios, "
                  f"{last / 2**20:.1f} MiB after {n1} ({growth:.0f} KiB more per scenario)")
    print(f"  scaling 1 -> 2 workers: {by_workers[1] / by_workers[2]:.2f}x "
          f"({50 * by_workers[1] / by_workers[2]:.0f} % of linear)")
    return 0

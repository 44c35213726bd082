"""``python -m harness memcheck``: many scenarios in one process — memory, memory maps and time per scenario.

Runs ``--runs`` co-simulations of one scenario (by default the 4-step design, h = 1e-2 s, 1 s simulated,
event location) one after another in this process, each with a new ``Master``, and prints every
``--every`` runs the resident set size (VmRSS from /proc/self/status), the number of memory maps (lines of
/proc/self/maps), their growth per 1 000 runs since run 100, and the median time per scenario of the block
(each sample after a ``gc.collect()``, so that cyclic garbage not yet collected does not count).

Beside it, in the same process, the floor: a bare FMPy FMU2Slave loop over the same communication points
as the master's scenario (each FMU loaded once; per scenario fmi2Instantiate, setup, initialization with
the same start values and parameter binding, doStep over the same intervals with the outputs exchanged,
fmi2Terminate, fmi2FreeInstance; no state saving, no event location).  It runs ``--floor-runs`` scenarios
before the first and after the last memory sample (it leaks a little per fmi2Instantiate with PythonFMU,
so it is kept out of the measured stretch); its median is the figure the master is compared with.
"""

from __future__ import annotations

import argparse
import gc
import json
import math
import shutil
import statistics
import tempfile
import time
from pathlib import Path

from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave

from harness.fmi_log import FmiLog
from harness.fmu_cache import extract_fmu
from harness.master import Master, System
from harness.scenario import approach_and_touch_system

BASELINE_RUN = 100


def process_memory() -> tuple[float, int]:
    """(VmRSS in MB, number of memory maps) of this process."""
    with open("/proc/self/status") as status:
        rss_kb = next(int(line.split()[1]) for line in status if line.startswith("VmRSS:"))
    with open("/proc/self/maps") as maps:
        count = sum(1 for _ in maps)
    return rss_kb / 1024.0, count


def growth_per_thousand(first: float, last: float, runs: int) -> float:
    """Relative growth from ``first`` to ``last`` over ``runs`` runs, per 1 000 runs, in percent."""
    return 100.0 * (last - first) / first * 1000.0 / runs if runs > 0 else 0.0


class BareLoop:
    """The floor: each FMU of ``system`` loaded once, then one scenario per ``run`` with plain FMU2Slave calls."""

    def __init__(self, system: System):
        self.system = system
        self.folder = Path(tempfile.mkdtemp(prefix="harness-floor-"))
        self.log = FmiLog()
        self.slaves, self.refs, self.types = {}, {}, {}
        for spec in system.instances:
            description = read_model_description(str(spec.fmu))
            unzipped = self.folder / spec.name
            extract_fmu(Path(spec.fmu), unzipped)
            self.slaves[spec.name] = FMU2Slave(guid=description.guid, unzipDirectory=str(unzipped),
                                               modelIdentifier=description.coSimulation.modelIdentifier,
                                               instanceName=spec.name)
            for v in description.modelVariables:
                self.refs[f"{spec.name}.{v.name}"] = [v.valueReference]
                self.types[f"{spec.name}.{v.name}"] = v.type
        targets = {b.target.partition(".")[0] for b in system.bindings}
        self.init_order = sorted(self.slaves, key=lambda name: name in targets)

    def _get(self, qualified: str):
        slave = self.slaves[qualified.partition(".")[0]]
        kind = self.types[qualified]
        if kind == "Real":
            return slave.getReal(self.refs[qualified])[0]
        if kind == "Boolean":
            return slave.getBoolean(self.refs[qualified])[0]
        return slave.getInteger(self.refs[qualified])[0]

    def _set(self, qualified: str, value) -> None:
        slave = self.slaves[qualified.partition(".")[0]]
        kind = self.types[qualified]
        if kind == "Real":
            slave.setReal(self.refs[qualified], [float(value)])
        elif kind == "Boolean":
            slave.setBoolean(self.refs[qualified], [bool(value)])
        else:
            slave.setInteger(self.refs[qualified], [int(value)])

    def run(self, points: list[float]) -> dict[str, float]:
        """One scenario over the communication points ``points``; returns the final value of every output
        that a connection reads."""
        for slave in self.slaves.values():
            slave.instantiate(loggingOn=True, callbacks=self.log.callbacks)
            slave.setupExperiment(startTime=points[0], stopTime=points[-1])
            slave.enterInitializationMode()
        for spec in self.system.instances:
            for name, value in spec.start_values.items():
                self._set(f"{spec.name}.{name}", value)
        for name in self.init_order:
            for binding in self.system.bindings:
                if binding.target.partition(".")[0] == name:
                    self._set(binding.target, self._get(binding.source))
            self.slaves[name].exitInitializationMode()
        connections = [(c.source, c.target) for c in self.system.connections]
        for t, t_next in zip(points[:-1], points[1:]):
            for source, target in connections:
                self._set(target, self._get(source))
            for slave in self.slaves.values():
                slave.doStep(t, t_next - t)
        final = {source: self._get(source) for source, _ in connections}
        for slave in self.slaves.values():
            slave.terminate()
            slave.fmi2FreeInstance(slave.component)
        self.log.messages.clear()
        return final

    def close(self) -> None:
        shutil.rmtree(self.folder, ignore_errors=True)


def communication_points(values) -> list[float]:
    """The distinct times of a master's result rows: the points its last (accepted) steps ended on."""
    points: list[float] = []
    for t in values["time"]:
        if not points or t > points[-1]:
            points.append(float(t))
    return points


def time_floor(loop: BareLoop, points: list[float], runs: int) -> list[float]:
    seconds = []
    for _ in range(runs):
        started = time.perf_counter()
        loop.run(points)
        seconds.append(time.perf_counter() - started)
    return seconds


def check(runs: int, every: int, floor_runs: int, strategy: int, step: float, stop_time: float,
          out=print) -> dict:
    def scenario():
        return Master(approach_and_touch_system(strategy), step=step).simulate(0.0, stop_time)

    first = scenario()
    points = communication_points(first.values)
    loop = BareLoop(approach_and_touch_system(strategy))
    floor_before = time_floor(loop, points, floor_runs)
    floor_final = loop.run(points)
    agree = all(math.isclose(floor_final[name], float(first.values[name][-1]), rel_tol=1e-9, abs_tol=1e-12)
                for name in floor_final)
    out(f"scenario: strategy {strategy}, h = {step} s, {stop_time} s simulated, event location; "
        f"{len(points) - 1} communication steps; floor ends on the master's final values: {agree}")
    out(f"bare FMU2Slave loop: {1e3 * statistics.median(floor_before):.2f} ms per scenario "
        f"(median of {floor_runs})")
    out(f"{'runs':>8} {'RSS MB':>9} {'maps':>6} {'RSS %/1000':>11} {'maps %/1000':>12} {'ms/scenario':>12}")
    samples, block, all_seconds = [], [], []
    baseline = None
    for run in range(1, runs + 1):
        started = time.perf_counter()
        scenario()
        elapsed = time.perf_counter() - started
        block.append(elapsed)
        all_seconds.append(elapsed)
        if run == min(BASELINE_RUN, runs):
            gc.collect()
            baseline = process_memory()
        if run % every == 0 or run == runs:
            gc.collect()  # memory in use, not cyclic garbage waiting for the collector
            rss, maps = process_memory()
            since = run - min(BASELINE_RUN, runs)
            rss_growth = growth_per_thousand(baseline[0], rss, since)
            maps_growth = growth_per_thousand(baseline[1], maps, since)
            samples.append({"runs": run, "rss_mb": rss, "maps": maps, "rss_percent_per_1000": rss_growth,
                            "maps_percent_per_1000": maps_growth,
                            "ms_per_scenario": 1e3 * statistics.median(block)})
            out(f"{run:>8} {rss:>9.1f} {maps:>6} {rss_growth:>11.3f} {maps_growth:>12.3f} "
                f"{1e3 * statistics.median(block):>12.2f}")
            block = []
    floor_after = time_floor(loop, points, floor_runs)
    loop.close()
    ours = statistics.median(all_seconds)
    floor = statistics.median(floor_before + floor_after)
    summary = {
        "runs": runs,
        "communication_steps": len(points) - 1,
        "ms_per_scenario": 1e3 * ours,
        "floor_ms_per_scenario": 1e3 * floor,
        "floor_ms_before": 1e3 * statistics.median(floor_before),
        "floor_ms_after": 1e3 * statistics.median(floor_after),
        "ratio_to_floor": ours / floor,
        "scenarios_per_minute": 60.0 / ours,
        "rss_mb_at_run_100": baseline[0],
        "maps_at_run_100": baseline[1],
        "rss_percent_per_1000": samples[-1]["rss_percent_per_1000"],
        "maps_percent_per_1000": samples[-1]["maps_percent_per_1000"],
        "samples": samples,
    }
    out(f"ours: {summary['ms_per_scenario']:.2f} ms per scenario (median of {runs}), "
        f"{summary['scenarios_per_minute']:.0f} per minute in one process; "
        f"bare FMU2Slave loop: {summary['floor_ms_per_scenario']:.2f} ms "
        f"({summary['floor_ms_before']:.2f} before, {summary['floor_ms_after']:.2f} after); "
        f"ratio {summary['ratio_to_floor']:.2f}")
    out(f"growth after run {BASELINE_RUN}: RSS {summary['rss_percent_per_1000']:+.3f} % and memory maps "
        f"{summary['maps_percent_per_1000']:+.3f} % per 1000 runs")
    return summary


def register_cli(commands) -> None:
    parser = commands.add_parser("memcheck", help="many scenarios in one process: memory, maps, time per run",
                                 description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=2000, help="scenarios to run (default 2000)")
    parser.add_argument("--every", type=int, default=1000, help="print a sample every N runs (default 1000)")
    parser.add_argument("--floor-runs", type=int, default=200,
                        help="bare FMU2Slave scenarios before and after (default 200)")
    parser.add_argument("--strategy", type=int, default=4, choices=range(5))
    parser.add_argument("--step", type=float, default=1e-2, help="communication step in s (default 0.01)")
    parser.add_argument("--stop-time", type=float, default=1.0, help="simulated time in s (default 1.0)")
    parser.add_argument("--json", type=Path, help="also write the figures to this JSON file")
    parser.set_defaults(func=_main)


def _main(args, parser) -> int:
    if args.runs < 1 or args.every < 1 or args.floor_runs < 1:
        parser.error(f"--runs {args.runs}, --every {args.every}, --floor-runs {args.floor_runs}: "
                     "allowed: integers >= 1")
    if not (math.isfinite(args.step) and args.step > 0 and math.isfinite(args.stop_time) and args.stop_time > 0):
        parser.error(f"--step {args.step} and --stop-time {args.stop_time}: allowed: finite values > 0")
    summary = check(args.runs, args.every, args.floor_runs, args.strategy, args.step, args.stop_time,
                    out=lambda line: print(line, flush=True))
    if args.json is not None:
        args.json.write_text(json.dumps(summary, indent=1) + "\n")
        print(f"wrote {args.json}")
    return 0

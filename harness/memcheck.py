"""``python -m harness memcheck``: many scenarios in one process — memory, memory maps and time per scenario.

Runs ``--runs`` co-simulations of one scenario (by default the 4-step design, h = 1e-2 s, 1 s simulated,
event location) one after another in this process, each with a new ``Master``, and prints every
``--every`` runs the resident set size (VmRSS from /proc/self/status), the number of memory maps (lines of
/proc/self/maps), their growth per 1 000 runs since run 100, and the median time per scenario of the block
(each sample after a ``gc.collect()``, so that cyclic garbage not yet collected does not count).

Beside it, in the same process, the floor: a bare FMPy FMU2Slave loop over the same communication points
as the master's scenario (each FMU loaded once; per scenario fmi2Instantiate, setup, initialization with
the same start values and parameter binding, doStep over the same intervals with the outputs exchanged,
fmi2Terminate, fmi2FreeInstance; no state saving, no event location), ``--floor-runs`` scenarios after
each sample, so that both are timed under the same load.  The floor runs in a child process of its own (it
waits while ours run): with PythonFMU it leaks at each fmi2Instantiate, and in this process that made our
runs' memory grow too.
"""

from __future__ import annotations

import argparse
import gc
import json
import math
import multiprocessing
import os
import shutil
import statistics
import tempfile
import time
from pathlib import Path

from fmpy.fmi2 import FMU2Slave

from harness.cosim.archive import read_model_description
from harness.cosim.fmi_log import FmiLog
from harness.cosim.fmu_cache import extract_fmu
from harness.cosim.master import Master, System
from harness.cosim.outputs import OutputPathError, add_mkdir_option, check_output_path, write_text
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
            description = read_model_description(spec.fmu)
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


def _floor_process(connection, strategy: int, points: list[float]) -> None:
    """The floor in a process of its own: times ``n`` scenarios for each ``n`` received, until None."""
    loop = BareLoop(approach_and_touch_system(strategy))
    try:
        connection.send(loop.run(points))
        while (runs := connection.recv()) is not None:
            connection.send(time_floor(loop, points, runs))
    finally:
        loop.close()
        connection.close()
        os._exit(0)  # no interpreter finalization with PythonFMU loaded (README, Process exit)


class FloorProcess:
    """The bare loop in a child process: timed beside our runs, without adding its own leaks to ours."""

    def __init__(self, strategy: int, points: list[float]):
        context = multiprocessing.get_context("spawn")
        self.connection, child = context.Pipe()
        self.process = context.Process(target=_floor_process, args=(child, strategy, points), daemon=True)
        self.process.start()
        child.close()
        self.final = self.connection.recv()

    def time(self, runs: int) -> list[float]:
        self.connection.send(runs)
        return self.connection.recv()

    def close(self) -> None:
        self.connection.send(None)
        self.process.join(timeout=60)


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
    floor = FloorProcess(strategy, points)
    floor_final = floor.final
    agree = all(math.isclose(floor_final[name], float(first.values[name][-1]), rel_tol=1e-9, abs_tol=1e-12)
                for name in floor_final)
    out(f"scenario: strategy {strategy}, h = {step} s, {stop_time} s simulated, event location; "
        f"{len(points) - 1} communication steps; floor ends on the master's final values: {agree}")
    out(f"{'runs':>8} {'RSS MB':>9} {'maps':>6} {'RSS %/1000':>11} {'maps %/1000':>12} {'ms/scenario':>12} "
        f"{'floor ms':>9} {'ratio':>6}")
    baseline_run = min(BASELINE_RUN, runs)
    samples, block, ours_seconds, floor_seconds = [], [], [], []
    baseline = None
    grown = [0.0, 0]  # RSS (MB) and maps gained since run 100
    for run in range(1, runs + 1):
        started = time.perf_counter()
        scenario()
        elapsed = time.perf_counter() - started
        block.append(elapsed)
        ours_seconds.append(elapsed)
        if run == baseline_run:
            gc.collect()
            baseline = process_memory()
        if run % every == 0 or run == runs:
            gc.collect()  # memory in use, not cyclic garbage waiting for the collector
            rss, maps = process_memory()
            if baseline is not None:
                grown = [rss - baseline[0], maps - baseline[1]]
            floor_block = floor.time(floor_runs)
            floor_seconds += floor_block
            since = run - baseline_run
            rss_growth = growth_per_thousand(baseline[0], baseline[0] + grown[0], since) if baseline else 0.0
            maps_growth = growth_per_thousand(baseline[1], baseline[1] + grown[1], since) if baseline else 0.0
            ours_ms, floor_ms = 1e3 * statistics.median(block), 1e3 * statistics.median(floor_block)
            samples.append({"runs": run, "rss_mb": rss, "maps": maps, "rss_percent_per_1000": rss_growth,
                            "maps_percent_per_1000": maps_growth, "ms_per_scenario": ours_ms,
                            "floor_ms_per_scenario": floor_ms})
            out(f"{run:>8} {rss:>9.1f} {maps:>6} {rss_growth:>11.3f} {maps_growth:>12.3f} {ours_ms:>12.2f} "
                f"{floor_ms:>9.2f} {ours_ms / floor_ms:>6.2f}")
            block = []
    floor.close()
    ours, floor = statistics.median(ours_seconds), statistics.median(floor_seconds)
    summary = {
        "runs": runs,
        "communication_steps": len(points) - 1,
        "ms_per_scenario": 1e3 * ours,
        "floor_ms_per_scenario": 1e3 * floor,
        "floor_runs": len(floor_seconds),
        "ratio_to_floor": ours / floor,
        "scenarios_per_minute": 60.0 / ours,
        "rss_mb_at_run_100": baseline[0],
        "maps_at_run_100": baseline[1],
        "rss_mb_grown": grown[0],
        "maps_grown": grown[1],
        "rss_percent_per_1000": samples[-1]["rss_percent_per_1000"],
        "maps_percent_per_1000": samples[-1]["maps_percent_per_1000"],
        "samples": samples,
    }
    out(f"ours: {summary['ms_per_scenario']:.2f} ms per scenario (median of {runs}), "
        f"{summary['scenarios_per_minute']:.0f} per minute in one process; bare FMU2Slave loop: "
        f"{summary['floor_ms_per_scenario']:.2f} ms (median of {len(floor_seconds)}, in blocks beside ours); "
        f"ratio {summary['ratio_to_floor']:.2f}")
    out(f"growth during our runs after run {baseline_run}: RSS {grown[0]:+.1f} MB "
        f"({summary['rss_percent_per_1000']:+.3f} % "
        f"per 1000 runs), memory maps {grown[1]:+d} ({summary['maps_percent_per_1000']:+.3f} % per 1000 runs)")
    return summary


def register_cli(commands) -> None:
    parser = commands.add_parser("memcheck", help="many scenarios in one process: memory, maps, time per run",
                                 description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=2000, help="scenarios to run (default 2000)")
    parser.add_argument("--every", type=int, default=1000, help="print a sample every N runs (default 1000)")
    parser.add_argument("--floor-runs", type=int, default=20,
                        help="bare FMU2Slave scenarios after each sample (default 20)")
    parser.add_argument("--strategy", type=int, default=4, choices=range(5))
    parser.add_argument("--step", type=float, default=1e-2, help="communication step in s (default 0.01)")
    parser.add_argument("--stop-time", type=float, default=1.0, help="simulated time in s (default 1.0)")
    parser.add_argument("--json", type=Path, help="also write the figures to this JSON file")
    add_mkdir_option(parser)
    parser.set_defaults(func=_main)


def _main(args, parser) -> int:
    if args.runs < 1 or args.every < 1 or args.floor_runs < 1:
        parser.error(f"--runs {args.runs}, --every {args.every}, --floor-runs {args.floor_runs}: "
                     "allowed: integers >= 1")
    if not (math.isfinite(args.step) and args.step > 0 and math.isfinite(args.stop_time) and args.stop_time > 0):
        parser.error(f"--step {args.step} and --stop-time {args.stop_time}: allowed: finite values > 0")
    if args.json is not None:
        try:
            check_output_path(args.json, "--json", mkdir=args.mkdir)
        except OutputPathError as error:
            parser.error(str(error))
    summary = check(args.runs, args.every, args.floor_runs, args.strategy, args.step, args.stop_time,
                    out=lambda line: print(line, flush=True))
    if args.json is not None:
        write_text(args.json, json.dumps(summary, indent=1) + "\n")
        print(f"wrote {args.json}")
    return 0

"""``python -m harness bench``: accuracy against cost on the 4-step scenario (Fig. 6, 1 s simulated).

Every master co-simulates the same two FMUs from ``dist/``.  For each point it measures the error against
the closed-form reference (max |x2 - x2_ref| over the master's own samples, the reference evaluated at the
same instants, ±1e-9 s around the reference's events left out), the contact-time error, whether a second
impact occurred, the doStep calls, and the wall time (median of repeated runs, all masters in one run of
this command).  For our master it also separates the time spent inside FMU calls from its own overhead.
"""

from __future__ import annotations

import json
import math
import os
import platform
import statistics
import textwrap
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from harness import reference
from harness.cosim.master import Master
from harness.cosim.outputs import (
    FIGURE_SUFFIXES,
    OutputPathError,
    add_mkdir_option,
    check_distinct,
    check_output_path,
    save_figure,
    write_json,
)
from harness.hosts import Trace
from harness.scenario import approach_and_touch_system

SCENARIO = "fig6"
STOP_TIME = 1.0
EVENT_MARGIN = 1e-9
SLOW_POINT_SECONDS = 60.0  # a point whose single run would take longer than this is skipped


@dataclass
class Point:
    master: str
    step: float
    error_x2: float | None = None
    contact_time_error: float | None = None
    second_impact: bool | None = None
    do_step_calls: int | None = None
    wall_seconds: float | None = None
    wall_runs: list[float] = field(default_factory=list)
    overhead_per_step_us: float | None = None
    overhead_fraction: float | None = None  # own overhead / time inside FMU calls
    skipped: str | None = None


# --- hosts ------------------------------------------------------------------------------------------------


def run_our_master(step: float, fixed_step: bool) -> Trace:
    master = Master(approach_and_touch_system(4), step=step, fixed_step=fixed_step, profile=True)
    result = master.simulate(0.0, STOP_TIME)
    stats = result.statistics
    return Trace(result["time"], result["plant.x2"], result["plant.impacts"], sum(stats.do_step_calls.values()),
                 sum(stats.fmu_seconds.values()), sum(stats.fmu_calls.values()), stats.steps, stats.loop_seconds)


def available_hosts() -> dict[str, Callable[[float], Trace]]:
    """The masters to compare: ours in both modes, and the external fixed-step hosts that are installed."""
    hosts: dict[str, Callable[[float], Trace]] = {
        "ours (event location)": lambda h: run_our_master(h, False),
        "ours (fixed step)": lambda h: run_our_master(h, True),
    }
    try:
        from harness import hosts as external
    except ImportError:
        return hosts
    hosts.update(external.benchmark_hosts(STOP_TIME))
    return hosts


GRIDS = {
    "full": {"ours (event location)": [1e-1, 1e-2, 1e-3], "fixed": [1e-2, 1e-3, 1e-4, 1e-5]},
    "quick": {"ours (event location)": [1e-1, 1e-2], "fixed": [1e-2, 1e-3]},
}


# --- measurements -----------------------------------------------------------------------------------------


def reference_x2(times: np.ndarray) -> np.ndarray:
    """The reference's x2 at arbitrary instants (right limits at events)."""
    trajectory = reference.scenario_trajectory(SCENARIO)
    values = np.empty(len(times))
    for phase in trajectory.phases:
        inside = (times >= phase.t0) & (times < phase.t1)
        if np.any(inside):
            values[inside] = phase.evaluate(trajectory.plant, times[inside])["x2"]
    last = trajectory.phases[-1]
    tail = times >= last.t1
    if np.any(tail):
        values[tail] = last.evaluate(trajectory.plant, times[tail])["x2"]
    return values


def accuracy(trace: Trace) -> tuple[float, float | None, bool]:
    metadata = reference.scenario_metadata(SCENARIO)
    events = np.array([event["time"] for event in metadata["events"]])
    away = np.min(np.abs(trace.time[:, None] - events[None, :]), axis=1) > EVENT_MARGIN
    error = float(np.max(np.abs(trace.x2[away] - reference_x2(trace.time[away]))))
    first = np.flatnonzero(trace.impacts >= 1)
    contact_error = float(trace.time[first[0]] - metadata["t_contact"]) if first.size else None
    return error, contact_error, bool(trace.impacts[-1] > 1)


def wrapper_cost_seconds(samples: int = 20000) -> float:
    """The profiling wrapper's own cost per FMI call (subtracted from our master's overhead)."""

    def call():
        return None

    def timed():
        started = time.perf_counter()
        try:
            return call()
        finally:
            time.perf_counter() - started

    start = time.perf_counter()
    for _ in range(samples):
        call()
    plain = time.perf_counter() - start
    start = time.perf_counter()
    for _ in range(samples):
        timed()
    return max((time.perf_counter() - start - plain) / samples, 0.0)


def measure(name: str, host: Callable[[float], Trace], step: float, repeats: int, budget: float,
            wrapper_cost: float) -> Point:
    point = Point(name, step)
    started = time.perf_counter()
    trace = host(step)
    first_run = time.perf_counter() - started
    if first_run * repeats > budget:
        repeats = max(1, int(budget / max(first_run, 1e-9)))
    point.wall_runs.append(first_run)
    for _ in range(repeats - 1):
        started = time.perf_counter()
        host(step)
        point.wall_runs.append(time.perf_counter() - started)
    point.wall_seconds = statistics.median(point.wall_runs)
    point.error_x2, point.contact_time_error, point.second_impact = accuracy(trace)
    point.do_step_calls = trace.do_step_calls
    if trace.fmu_seconds is not None and trace.steps:
        own = max(trace.loop_seconds - trace.fmu_seconds - trace.fmu_calls * wrapper_cost, 0.0)
        point.overhead_per_step_us = own / trace.steps * 1e6
        point.overhead_fraction = own / trace.fmu_seconds
    return point


def estimated_seconds(step: float, seconds_per_step: float) -> float:
    return STOP_TIME / step * seconds_per_step


def machine_description() -> str:
    """CPU model (from /proc/cpuinfo where there is one), logical cores, Python, operating system."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as cpuinfo:
            cpu = next((line.split(":", 1)[1].strip() for line in cpuinfo if line.startswith("model name")), cpu)
    except OSError:
        pass
    system = f"{platform.system()} {platform.release()}"
    try:
        system = f"{platform.freedesktop_os_release()['PRETTY_NAME']}, {system}"
    except (OSError, KeyError, AttributeError):
        pass
    return (f"{cpu} ({platform.machine()}, {os.cpu_count()} logical cores), "
            f"{platform.python_implementation()} {platform.python_version()}, {system}")


def run(quick: bool = False, repeats: int | None = None, progress: Callable[[str], None] = print) -> dict:
    """Measure every point of the grid; ``progress`` gets a line before and after each point."""
    wrapper_cost = wrapper_cost_seconds()
    repeats = repeats or (2 if quick else 5)
    grid = GRIDS["quick" if quick else "full"]
    hosts = available_hosts()
    total = sum(len(grid.get(name, grid["fixed"])) for name in hosts)
    points = []
    for name, host in hosts.items():
        steps = grid.get(name, grid["fixed"])
        seconds_per_step = None
        for step in steps:
            counter = f"[{len(points) + 1:>2}/{total}]"
            estimate = None if seconds_per_step is None else estimated_seconds(step, seconds_per_step)
            if estimate is not None and estimate > SLOW_POINT_SECONDS:
                points.append(Point(name, step, skipped=f"estimated {estimate:.0f} s per run > "
                                                        f"{SLOW_POINT_SECONDS:.0f} s"))
                progress(f"{counter} {describe(points[-1])}")
                continue
            expected = "" if estimate is None else f", about {min(estimate * repeats, SLOW_POINT_SECONDS):.0f} s"
            progress(f"{counter} {name}, h = {step:g}: running{expected} ...")
            point = measure(name, host, step, repeats, SLOW_POINT_SECONDS, wrapper_cost)
            seconds_per_step = point.wall_seconds / (STOP_TIME / step)
            points.append(point)
            progress(f"{' ' * len(counter)} {describe(point)}")
    return {
        "scenario": f"{SCENARIO} (strategy 4, paper's parameters), {STOP_TIME} s simulated",
        "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "machine": machine_description(),
        "repeats": repeats,
        "points": [asdict(point) for point in points],
        "summary": summarize(points),
    }


def describe(point: Point) -> str:
    if point.skipped:
        return f"{point.master:<24} h={point.step:<7g} skipped: {point.skipped}"
    contact = "-" if point.contact_time_error is None else f"{point.contact_time_error:+.2e}"
    text = (f"{point.master:<24} h={point.step:<7g} error x2 {point.error_x2:.2e} m  contact {contact} s  "
            f"second impact {'yes' if point.second_impact else 'no '}  doStep {point.do_step_calls:>7}  "
            f"wall {point.wall_seconds:.4f} s")
    if point.overhead_fraction is not None:
        text += f"  own overhead {point.overhead_per_step_us:.1f} us/step ({100 * point.overhead_fraction:.0f} %)"
    return text


def summarize(points: list[Point]) -> dict:
    ours = next(p for p in points if p.master == "ours (event location)" and p.step == 1e-2 and not p.skipped)
    summary = {"ours_h_1e-2": {"error_x2": ours.error_x2, "wall_seconds": ours.wall_seconds,
                               "overhead_fraction": ours.overhead_fraction}, "fixed_step_masters": {}}
    for name in dict.fromkeys(p.master for p in points if p.master != ours.master):
        measured = [p for p in points if p.master == name and not p.skipped]
        reaching = [p for p in measured if p.error_x2 <= ours.error_x2]
        best = min(measured, key=lambda p: p.error_x2) if measured else None
        entry = {"smallest_h_reaching_our_error": min((p.step for p in reaching), default=None)}
        if reaching:
            match = max(reaching, key=lambda p: p.step)
            entry["wall_ratio_at_equal_error"] = match.wall_seconds / ours.wall_seconds
        elif best is not None:
            entry.update(best_h=best.step, best_error_x2=best.error_x2,
                         wall_ratio_at_best=best.wall_seconds / ours.wall_seconds,
                         error_ratio_at_best=best.error_x2 / ours.error_x2)
            entry.update(extrapolate_to_equal_error(measured, ours))
        summary["fixed_step_masters"][name] = entry
    return summary


def extrapolate_to_equal_error(measured: list[Point], ours: Point) -> dict:
    """EXTRAPOLATION beyond the measured range: fit error = C h^p through the two finest points, and take
    the wall time as proportional to 1/h, to estimate the step and the wall time at our error."""
    finest = sorted(measured, key=lambda p: p.step)[:2]
    if len(finest) < 2 or finest[0].error_x2 >= finest[1].error_x2:
        return {}
    order = math.log(finest[1].error_x2 / finest[0].error_x2) / math.log(finest[1].step / finest[0].step)
    step = finest[0].step * (ours.error_x2 / finest[0].error_x2) ** (1.0 / order)
    wall = finest[0].wall_seconds * finest[0].step / step
    return {"extrapolated_order": order, "extrapolated_h_for_our_error": step,
            "extrapolated_wall_ratio_at_equal_error": wall / ours.wall_seconds}


def plot(results: dict, path: Path) -> Path:
    """The work-precision diagram of ``results`` (what ``run`` returns, or a file ``--output`` wrote)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axis = plt.subplots(figsize=(9, 6.2), layout="constrained")
    points = [p for p in results["points"] if not p["skipped"]]

    def error(p):
        return max(p["error_x2"], 1e-16)

    names = list(dict.fromkeys(p["master"] for p in points))
    colors = dict(zip(names, plt.rcParams["axes.prop_cycle"].by_key()["color"]))
    for name in names:
        line = sorted((p for p in points if p["master"] == name), key=lambda p: p["wall_seconds"])
        axis.loglog([p["wall_seconds"] for p in line], [error(p) for p in line], "o-", color=colors[name],
                    label=name, zorder=3)
        bounced = [p for p in line if p["second_impact"]]
        axis.loglog([p["wall_seconds"] for p in bounced], [error(p) for p in bounced], "x", color="k", ms=9,
                    mew=1.3, zorder=4)
    # one label per step size: ours below each point; the fixed-step masters' points at one h lie together,
    # so one label below the group
    for p in points:
        if p["master"].endswith("(event location)"):
            first = p["wall_seconds"] == min(q["wall_seconds"] for q in points if q["master"] == p["master"])
            axis.annotate(f"h = {_exponent(p['step'])}", (p["wall_seconds"], error(p)), fontsize=8,
                          textcoords="offset points", xytext=(-7, 0) if first else (0, -9),
                          ha="right" if first else "center", va="center" if first else "top",
                          color=colors[p["master"]])
    fixed = [p for p in points if not p["master"].endswith("(event location)")]
    for step in sorted({p["step"] for p in fixed}, reverse=True):
        group = [p for p in fixed if p["step"] == step]
        left = min(p["wall_seconds"] for p in group)
        low = min(error(p) for p in group)
        axis.annotate(f"h = {_exponent(step)}", (left, low), fontsize=8, textcoords="offset points",
                      xytext=(-4, -9), ha="right", va="top")
    axis.loglog([], [], "x", color="k", ms=9, mew=1.3, label="second impact (the block bounces off the wall)")
    wall = [p["wall_seconds"] for p in points]
    errors = [error(p) for p in points]
    axis.set_xlim(min(wall) / 2.5, max(wall) * 2.5)
    axis.set_ylim(min(errors) / 8, max(errors) * 6)
    axis.set_xlabel("wall time [s] (median of the runs; loading and initializing the FMUs included)")
    axis.set_ylabel(r"max $|x_2 - x_{2,\mathrm{ref}}|$ [m]")
    machine = textwrap.fill(f"{results['date'][:10]}, {results['machine']}", width=100)
    axis.set_title(f"work-precision, {results.get('scenario', '')}\n{machine}", fontsize=9)
    axis.grid(True, which="both", alpha=0.3)
    axis.legend(fontsize=8, loc="center right")
    try:
        return save_figure(figure, path, dpi=110)
    finally:
        plt.close(figure)


def register_cli(subparsers) -> None:
    parser = subparsers.add_parser("bench", help="work-precision benchmark of the masters", description=__doc__)
    parser.add_argument("--quick", action="store_true", help="fewer points and runs (a smoke test, < 1 min)")
    parser.add_argument("--output", type=Path, help="write the measurements as JSON")
    parser.add_argument("--plot", type=Path, help="write the work-precision diagram (PNG)")
    parser.add_argument("--loop", action="store_true",
                        help="measure the master's own cost instead: its loop against a bare FMU2Slave loop on the "
                             "same steps, location trials per state event, a simulate process's CPU time")
    parser.add_argument("--forms", action="store_true",
                        help="the 4-step scenario in each form instead: FMI 2.0 and 3.0 Co-Simulation pairs, the FMI "
                             "3.0 Model Exchange plant (CVODE, solve_ivp) with the FMI 2.0 controller and with the "
                             "FMI 3.0 ME controller: events, accuracy, doStep and derivative calls, time")
    parser.add_argument("--from-json", type=Path, metavar="FILE",
                        help="measure nothing: print the table of, and plot, the measurements in FILE (written by "
                             "--output)")
    add_mkdir_option(parser)
    parser.set_defaults(func=run_bench_cli)


def run_bench_cli(args, parser) -> int:
    try:  # before anything is measured
        outputs = [(path, option) for path, option in ((args.output, "--output"), (args.plot, "--plot")) if path]
        for path, option in outputs:
            check_output_path(path, option, FIGURE_SUFFIXES if option == "--plot" else None, mkdir=args.mkdir)
        check_distinct(outputs, [(args.from_json, "--from-json")] if args.from_json else [])
    except OutputPathError as error:
        parser.error(str(error))
    if args.forms:
        if args.loop:
            parser.error("--forms and --loop: one benchmark at a time")
        from harness.bench_forms import run_forms_bench

        print("the 4-step scenario (Fig. 6) in each form, against the closed-form reference:", flush=True)
        results = run_forms_bench(repeats=2 if args.quick else 5)
        if args.output:
            write_json(args.output, results)
            print(f"wrote {args.output}")
        return 0
    if args.loop:
        from harness.bench_loop import run_loop_bench

        print("the master's own cost, measured side by side (medians of 5):", flush=True)
        results = run_loop_bench(repeats=2 if args.quick else 5)
        if args.output:
            write_json(args.output, results)
            print(f"wrote {args.output}")
        return 0
    if args.from_json is not None:
        if args.quick or args.output:
            parser.error("--from-json measures nothing: --quick and --output do not apply")
        try:
            results = json.loads(args.from_json.read_text())
            results["points"], results["summary"]  # noqa: B018 - the keys a results file must have
        except (OSError, ValueError, KeyError, TypeError) as error:
            parser.error(f"--from-json {str(args.from_json)!r}: not a benchmark results file ({error})")
    else:
        results = run(quick=args.quick)
    print()
    print(summary_table(results))
    if args.output:
        write_json(args.output, results)
        print(f"wrote {args.output}")
    if args.plot:
        print(f"wrote {plot(results, args.plot)}")
    return 0


def _exponent(value: float) -> str:
    """1e-05 as "1e-5"."""
    mantissa, _, power = f"{value:.0e}".partition("e")
    return f"{mantissa}e{int(power)}"


def summary_table(results: dict) -> str:
    """The measurements as a table, then what they show (from ``results["summary"]``)."""
    header = ("master", "h [s]", "max|x2-x2_ref| [m]", "contact err [s]", "2nd impact", "doStep", "wall [s]",
              "own overhead")
    rows = []
    for p in results["points"]:
        if p["skipped"]:
            rows.append((p["master"], _exponent(p["step"]), f"skipped: {p['skipped']}", "", "", "", "", ""))
            continue
        contact = "-" if p["contact_time_error"] is None else f"{p['contact_time_error']:+.1e}"
        overhead = ("" if p.get("overhead_fraction") is None
                    else f"{p['overhead_per_step_us']:.0f} us/step ({100 * p['overhead_fraction']:.0f} %)")
        rows.append((p["master"], _exponent(p["step"]), f"{p['error_x2']:.1e}", contact,
                     "yes" if p["second_impact"] else "no", f"{p['do_step_calls']:,}".replace(",", " "),
                     f"{p['wall_seconds']:.3f}", overhead))
    widths = [max(len(str(row[i])) for row in (header, *rows)) for i in range(len(header))]
    lines = [f"{results.get('scenario', '')}; {results.get('date', '')}; {results.get('machine', '')}", ""]
    for row in (header, *rows):
        lines.append("  ".join(f"{cell:<{w}}" if i == 0 else f"{cell:>{w}}"
                               for i, (cell, w) in enumerate(zip(row, widths))).rstrip())
    summary = results["summary"]
    ours = summary["ours_h_1e-2"]
    lines += ["", f"ours, event location, h = 1e-2: error {ours['error_x2']:.1e} m in {ours['wall_seconds']:.3f} s"]
    for name, entry in summary["fixed_step_masters"].items():
        if entry.get("smallest_h_reaching_our_error") is not None:
            lines.append(f"{name}: reaches that error at h = {_exponent(entry['smallest_h_reaching_our_error'])}, "
                         f"{entry['wall_ratio_at_equal_error']:.0f}x the wall time")
        elif "best_error_x2" in entry:
            text = (f"{name}: does not reach it; best {entry['best_error_x2']:.1e} m at h = "
                    f"{_exponent(entry['best_h'])} ({entry['error_ratio_at_best']:.1e}x the error, "
                    f"{entry['wall_ratio_at_best']:.0f}x the wall time)")
            if "extrapolated_h_for_our_error" in entry:
                text += (f"; extrapolated (not measured): error ~ h^{entry['extrapolated_order']:.2f}, equal "
                         f"error at h ~ {entry['extrapolated_h_for_our_error']:.1e} s")
            lines.append(text)
    return "\n".join(lines)

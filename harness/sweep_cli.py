"""``python -m harness sweep``: run many co-simulations of the approach-and-touch system and map the outcomes.

What varies: ``--vary NAME SPEC`` (a grid FROM:TO:COUNT or a list), ``--vary-rel NAME[,NAME] SPEC`` (changes
around the nominal, e.g. -5%:+5%:11), ``--sample NAME DIST`` with ``--samples N --sampler sobol``; NAME is
``instance.variable`` or a master option (strategy, step, tolerance, event_location, latency).  The axes form
a full product.  Each scenario is one row of the table (CSV, written as it goes; ``--resume`` continues).
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import tempfile
from pathlib import Path

from harness.cosim.archive import ArchiveError, Limits, run_budget
from harness.cosim.cli_util import (
    accept_negative_values,
    check_run_length,
    finite_float,
    parse_start_values,
    positive_float,
    positive_int,
)
from harness.cosim.outputs import (
    FIGURE_SUFFIXES,
    OutputPathError,
    add_mkdir_option,
    atomic_path,
    check_distinct,
    check_output_path,
)
from harness.cosim.sweep import (
    MASTER_OPTIONS,
    SAMPLERS,
    Samples,
    Settings,
    SweepRunError,
    SweepSpecError,
    check_names,
    check_scheduler_address,
    incomplete_path,
    latency_input_of,
    meta_path,
    nominal_value,
    parse_sample,
    parse_vary,
    parse_vary_rel,
    scenario_values,
    sweep,
    write_parquet,
)
from harness.cosim.sweep_workers import WorkerError, default_context
from harness.scenario import CONTROLLER_FMU, PLANT_FMU
from harness.scenario_sweep import ApproachAndTouchSource, ApproachAndTouchSystemSource

DEFAULT_OUTPUT = Path("results") / "sweep.csv"


def usable_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


class Terminated(BaseException):
    """SIGTERM, raised in the main thread (a BaseException, as KeyboardInterrupt: nothing on the way swallows it)."""


def _terminate(number, frame) -> None:
    raise Terminated


def register_cli(subparsers) -> None:
    parser = subparsers.add_parser("sweep", help="parameter sweeps and robustness maps (process pool or Dask)",
                                   description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    accept_negative_values(parser)  # specs such as -5%:+5%:11 or -1:1:3, values such as -1e-3
    vary = parser.add_argument_group("what varies")
    vary.add_argument("--vary", nargs=2, action="append", default=[], metavar=("NAME", "SPEC"),
                      help="e.g. plant.k 90:110:41 (from, to, count) or plant.k 99.9,100,100.1; "
                           "event_location on,off; strategy 1,2,3,4; latency 0:0.01:11")
    vary.add_argument("--vary-rel", nargs=2, action="append", default=[], metavar=("NAMES", "SPEC"),
                      help="e.g. plant.k,plant.c -5%%:+5%%:11: each name over nominal*(1+change), one axis each")
    vary.add_argument("--sample", nargs=2, action="append", default=[], metavar=("NAME", "DIST"),
                      help="LO:HI (uniform) or normal:MEAN:SD; the samples are drawn jointly")
    vary.add_argument("--samples", type=positive_int, default=64, help="number of samples (default 64)")
    vary.add_argument("--sampler", choices=SAMPLERS, default="sobol", help="default sobol (scrambled)")
    vary.add_argument("--seed", type=int, default=0, help="seed of the sampler (default 0)")
    system = parser.add_argument_group("the system and the master (the values that do not vary)")
    system.add_argument("--strategy", type=int, choices=range(5), default=None, metavar="N",
                        help="default 4 (with --ssp: the file's)")
    system.add_argument("--ssp", type=Path, metavar="FILE", help="take the system from an SSP file")
    system.add_argument("--start-values", nargs="+", metavar="NAME VALUE", default=[],
                        help="fixed start values, e.g. controller.k 110")
    system.add_argument("--plant-fmu", type=Path, default=PLANT_FMU)
    system.add_argument("--controller-fmu", type=Path, default=CONTROLLER_FMU)
    system.add_argument("--start-time", type=finite_float, default=0.0)
    system.add_argument("--stop-time", type=finite_float, default=1.0, help="default 1 s")
    system.add_argument("--step", type=positive_float, default=1e-2, help="default 0.01 s")
    system.add_argument("--tolerance", type=positive_float, default=1e-10, help="default 1e-10 s")
    system.add_argument("--fixed-step", action="store_true", help="no event location")
    system.add_argument("--latency", type=finite_float, default=0.0, help="detection latency [s] (default 0)")
    system.add_argument("--latency-input", default="controller.Fc",
                        help="the input whose connection the latency delays (default controller.Fc)")
    run = parser.add_argument_group("where it runs, what it writes")
    run.add_argument("--workers", type=positive_int, default=usable_cores(),
                     help=f"local worker processes, at most the number of cores (default {usable_cores()})")
    run.add_argument("--scheduler", metavar="ADDRESS", help="run on a Dask cluster, e.g. tcp://127.0.0.1:8786")
    run.add_argument("--chunk-size", type=positive_int, help="scenarios per task (default: about 8 per worker)")
    run.add_argument("--context", choices=("forkserver", "spawn"), default=default_context(),
                     help=f"how local workers start (default {default_context()})")
    run.add_argument("--output", type=Path, default=DEFAULT_OUTPUT, help=f"the table (default {DEFAULT_OUTPUT})")
    run.add_argument("--resume", action="store_true", help="keep the rows in --output, run only the missing")
    run.add_argument("--map", type=Path, help="the picture (default: the table's name with .png)")
    run.add_argument("--no-map", action="store_true")
    run.add_argument("--title", default="", help="title of the map")
    run.add_argument("--no-progress", action="store_true")
    add_mkdir_option(run)
    bench = parser.add_argument_group("benchmark")
    bench.add_argument("--bench", action="store_true",
                       help="measure throughput on the 4-step scenario against a bare FMU2Slave loop and exit")
    bench.add_argument("--bench-scenarios", type=positive_int, default=200,
                       help="scenarios per measurement (default 200)")
    parser.set_defaults(func=run_sweep_cli)


def build(args):
    """The source, settings and scenario values the arguments describe (SweepSpecError if they are bad)."""
    start_values = parse_start_values(args.start_values)
    if args.ssp is not None:
        from harness.cosim.ssp import load_ssp

        if args.plant_fmu != PLANT_FMU or args.controller_fmu != CONTROLLER_FMU:
            raise SweepSpecError("--plant-fmu and --controller-fmu do not apply with --ssp")
        args._scratch = tempfile.TemporaryDirectory(prefix="sweep-ssp-")  # the extracted FMUs, for the workers
        source = ApproachAndTouchSystemSource(load_ssp(args.ssp, args._scratch.name).system, start_values,
                                              label=str(args.ssp), strategy=args.strategy)
    else:
        source = ApproachAndTouchSource(4 if args.strategy is None else args.strategy, start_values,
                                        str(args.plant_fmu), str(args.controller_fmu))
    if not args.stop_time > args.start_time:
        raise SweepSpecError(f"--stop-time {args.stop_time!r} must be after --start-time {args.start_time!r}")
    check_run_length(args.start_time, args.stop_time)
    if not args.latency >= 0:
        raise SweepSpecError(f"--latency {args.latency!r}; allowed: a time >= 0 s")
    settings = Settings(args.start_time, args.stop_time, args.step, args.tolerance, not args.fixed_step,
                        args.latency, args.latency_input)
    axes = [parse_vary(name, text) for name, text in args.vary]
    for names, text in args.vary_rel:
        axes.extend(parse_vary_rel(names, text, lambda name: nominal_value(source, settings, name)))
    samples = None
    if args.sample:
        parsed = [parse_sample(name, text) for name, text in args.sample]
        samples = Samples(tuple(n for n, _ in parsed), tuple(d for _, d in parsed), args.samples, args.sampler,
                          args.seed)
    if not axes and samples is None:
        raise SweepSpecError("nothing varies: give --vary, --vary-rel or --sample (e.g. --vary plant.k 90:110:41); "
                             f"names: instance.variable or {', '.join(MASTER_OPTIONS)}")
    values = scenario_values(axes, samples)
    check_names(source, [n for n in values[0] if not n.endswith(" (rel)")], latency_input_of(source, settings))
    return source, settings, values


def _outputs(args) -> list[tuple[Path, str, tuple | None]]:
    """Every file the sweep may write: (path, the option it comes from, the suffixes allowed)."""
    table = args.output
    paths = [(table, "--output", None), (meta_path(table), "--output (its .sweep.json)", None),
             (incomplete_path(table), "--output (its .incomplete.csv, the table until it is done)", None),
             (meta_path(incomplete_path(table)), "--output (the .sweep.json of its .incomplete.csv)", None),
             (table.with_suffix(".parquet"), "--output (its .parquet)", None)]
    if not args.no_map:
        if args.map is not None:
            paths.append((args.map, "--map", FIGURE_SUFFIXES))
        else:
            paths.append((table.with_suffix(".png"), "--output (its map)", FIGURE_SUFFIXES))
    return paths


def _check_outputs(args) -> None:
    """Every output checked before anything runs or is written (``OutputPathError``)."""
    created = {DEFAULT_OUTPUT.parent.absolute()} if args.output == DEFAULT_OUTPUT else set()
    paths = _outputs(args)
    for path, option, suffixes in paths:
        check_output_path(path, option, suffixes, mkdir=args.mkdir or path.absolute().parent in created)
    inputs = [(args.ssp, "--ssp")] if args.ssp is not None else [(args.plant_fmu, "--plant-fmu"),
                                                                (args.controller_fmu, "--controller-fmu")]
    check_distinct([(path, option) for path, option, _ in paths], inputs)


def _check_workers(args) -> None:
    cores = usable_cores()
    if args.scheduler is None and args.workers > cores:
        raise SweepSpecError(f"--workers {args.workers}: this machine has {cores} usable core(s); allowed: 1 to "
                             f"{cores} (more processes than cores only take memory; for more, --scheduler)")


def run_sweep_cli(args, parser) -> int:
    if args.bench:
        from harness.sweep_bench import run_bench

        return run_bench(args.bench_scenarios, args.context)
    previous = signal.signal(signal.SIGTERM, _terminate) if _in_main_thread() else None
    try:
        return _run_sweep(args, parser)
    except Terminated:
        print(f"stopped by SIGTERM: {_kept(args)}", file=sys.stderr)
        return 143
    except KeyboardInterrupt:
        print(f"interrupted: {_kept(args)}", file=sys.stderr)
        return 130
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
        scratch = getattr(args, "_scratch", None)
        if scratch is not None:
            scratch.cleanup()


def _in_main_thread() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()


def _kept(args) -> str:
    partial = incomplete_path(args.output)
    if partial.exists():
        return f"the finished scenarios are in {partial}; --resume continues ({args.output} is as it was)"
    return f"nothing was run; {args.output} is as it was"


def _run_sweep(args, parser) -> int:
    try:
        _check_workers(args)
        if args.scheduler is not None:
            check_scheduler_address(args.scheduler)
        _check_outputs(args)
        limits = Limits.from_environment()
    except (SweepSpecError, OutputPathError, ArchiveError) as error:
        parser.error(str(error))
    except SweepRunError as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    with run_budget(limits):  # the SSP and the FMUs in it: one budget (each worker process has its own)
        try:
            source, settings, values = build(args)
        except (SweepSpecError, argparse.ArgumentTypeError, ValueError) as error:
            parser.error(str(error))
        from harness.outcomes import contact_outcomes

        where = f"Dask scheduler {args.scheduler}" if args.scheduler else f"{args.workers} local worker(s)"
        print(f"{len(values)} scenarios on {where}; table: {args.output}", file=sys.stderr)
        try:
            result = sweep(source, values, contact_outcomes, settings, args.output, workers=args.workers,
                           scheduler=args.scheduler, resume=args.resume, chunk_size=args.chunk_size,
                           progress=not args.no_progress, context=args.context)
        except SweepSpecError as error:
            parser.error(str(error))
        except (SweepRunError, WorkerError) as error:
            print(f"error: {error}; {_kept(args)}", file=sys.stderr)
            return 1
    print(f"wrote {args.output} ({len(result.rows)} scenarios, {result.ran} run now, {result.seconds:.1f} s)")
    parquet = args.output.with_suffix(".parquet")
    if write_parquet(result, parquet):
        print(f"wrote {parquet}")
    if not args.no_map:
        from harness.sweep_report import draw_map

        target = args.map or args.output.with_suffix(".png")
        with atomic_path(target) as temporary:  # (the temporary name keeps the suffix: the map's format)
            draw_map(result, temporary, args.title)
        print(f"wrote {target}")
    from harness.sweep_report import summary

    print(summary(result))
    return 0

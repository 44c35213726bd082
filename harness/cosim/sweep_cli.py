"""``sweep``: many co-simulations of any system, one row per scenario, with the outcome columns you name.

The system is given as for ``simulate``: --fmu [NAME=]PATH ... --connect SRC DST ..., or --ssp FILE, with
--start-values and --event, --time-event, --event-hint; start, stop and step default to its DefaultExperiment.
What varies: --vary NAME SPEC (a grid FROM:TO:COUNT or a list), --vary-rel NAME[,NAME] SPEC (changes around the
nominal, in % or fractions: -5%:+5%:11 or -0.05:0.05:11), --sample NAME DIST with --samples N --sampler sobol;
NAME is instance.variable (a parameter or input; a bare name one instance has) or a master option (step,
tolerance, event_location, latency).  What is measured: --outcome KIND:NAME, repeated (final, min, max of an
output; events or first_event of an event indicator; events alone counts every event).  The axes form a full
product.  Each scenario is one row of the table (CSV, written as it goes; --resume continues), and a map is
drawn beside it.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import tempfile
import threading
from pathlib import Path

from harness.cosim.archive import ArchiveError, Limits, run_budget
from harness.cosim.cli_util import (
    Once,
    accept_negative_values,
    check_run_length,
    finite_float,
    plural,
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
    SystemSource,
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
from harness.cosim.sweep_outcomes import KINDS, OUTCOME_SYNTAX, Outcomes, OutcomeSpecError, outcome, parse_outcome
from harness.cosim.sweep_workers import WorkerError, default_context

DEFAULT_OUTPUT = Path("results") / "sweep.csv"


def _value_parser(parser: argparse.ArgumentParser) -> None:
    accept_negative_values(parser)  # specs such as -5%:+5%:11 or -1:1:3, values such as -1e-3


def usable_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


class Terminated(BaseException):
    """SIGTERM, raised in the main thread (a BaseException, as KeyboardInterrupt: nothing on the way swallows it)."""


def _terminate(number, frame) -> None:
    raise Terminated


def add_vary_arguments(parser: argparse.ArgumentParser) -> None:
    vary = parser.add_argument_group("what varies")
    vary.add_argument("--vary", nargs=2, action="append", default=[], metavar=("NAME", "SPEC"),
                      help="e.g. plant.k 90:110:41 (from, to, count) or plant.k 99.9,100,100.1; "
                           "event_location on,off; latency 0:0.01:11")
    vary.add_argument("--vary-rel", nargs=2, action="append", default=[], metavar=("NAMES", "SPEC"),
                      help="e.g. plant.k,plant.c -5%%:+5%%:11 (or in fractions -0.05:0.05:11): each name over "
                           "nominal*(1+change), one axis each")
    vary.add_argument("--sample", nargs=2, action="append", default=[], metavar=("NAME", "DIST"),
                      help="LO:HI (uniform) or normal:MEAN:SD; the samples are drawn jointly")
    vary.add_argument("--samples", type=positive_int, action=Once, default=64, help="number of samples (default 64)")
    vary.add_argument("--sampler", choices=SAMPLERS, action=Once, default="sobol", help="default sobol (scrambled)")
    vary.add_argument("--seed", type=int, action=Once, default=0, help="seed of the sampler (default 0)")


def add_master_arguments(group, start: str = "0 s", stop: str = "1 s", step: str = "0.01 s") -> None:
    group.add_argument("--start-time", type=finite_float, action=Once, default=None, help=f"default {start}")
    group.add_argument("--stop-time", type=finite_float, action=Once, default=None, help=f"default {stop}")
    group.add_argument("--step", "--step-size", dest="step", type=positive_float, action=Once, default=None,
                       help=f"communication step (default {step})")
    group.add_argument("--tolerance", type=positive_float, action=Once, default=1e-10, help="default 1e-10 s")
    group.add_argument("--fixed-step", action="store_true", help="no event location")
    group.add_argument("--latency", type=finite_float, action=Once, default=0.0,
                       help="detection latency [s] (default 0)")


def add_run_arguments(parser: argparse.ArgumentParser, default_output: Path = DEFAULT_OUTPUT) -> None:
    run = parser.add_argument_group("where it runs, what it writes")
    run.add_argument("--workers", type=positive_int, action=Once, default=usable_cores(),
                     help=f"local worker processes, at most the number of cores (default {usable_cores()})")
    run.add_argument("--scheduler", action=Once, metavar="ADDRESS",
                     help="run on a Dask cluster, e.g. tcp://127.0.0.1:8786")
    run.add_argument("--chunk-size", type=positive_int, action=Once,
                     help="scenarios per task (default: about 8 per worker)")
    run.add_argument("--context", choices=("forkserver", "spawn"), action=Once, default=default_context(),
                     help=f"how local workers start (default {default_context()})")
    run.add_argument("--output", type=Path, action=Once, default=default_output,
                     help=f"the table (default {default_output})")
    run.add_argument("--resume", action="store_true", help="keep the rows in --output, run only the missing")
    run.add_argument("--map", type=Path, action=Once, help="the picture (default: the table's name with .png)")
    run.add_argument("--no-map", action="store_true")
    run.add_argument("--title", action=Once, default=None,
                     help="title of the map (default: what was swept, the time span, the step)")
    run.add_argument("--no-progress", action="store_true")
    add_mkdir_option(run)


def settable_name(variables: dict, option: str):
    """The qualifier of varied names: instance.variable of a parameter or input (bare names where one instance
    has it), master options as they are."""
    from harness.cosim.system_cli import SpecError, qualify

    def qualified(name: str) -> str:
        if name in MASTER_OPTIONS:
            return name
        try:
            return qualify(name, variables, option, lambda v: v.causality in ("parameter", "input"),
                           "parameter or input")
        except SpecError as error:
            raise SweepSpecError(f"cannot vary: {error}") from None

    return qualified


def scenario_list(args, source, settings: Settings, qualified=lambda name: name) -> list[dict]:
    """The scenarios the options describe (``SweepSpecError`` if they are bad)."""
    try:
        check_run_length(settings.start_time, settings.stop_time)
    except ValueError as error:
        raise SweepSpecError(str(error)) from None
    if not args.latency >= 0:
        raise SweepSpecError(f"--latency {args.latency!r}; allowed: a time >= 0 s")
    axes = [parse_vary(qualified(name), text) for name, text in args.vary]
    for names, text in args.vary_rel:
        names = ",".join(qualified(name.strip()) for name in names.split(","))
        axes.extend(parse_vary_rel(names, text, lambda name: nominal_value(source, settings, name)))
    samples = None
    if args.sample:
        parsed = [parse_sample(qualified(name), text) for name, text in args.sample]
        samples = Samples(tuple(n for n, _ in parsed), tuple(d for _, d in parsed), args.samples, args.sampler,
                          args.seed)
    if not axes and samples is None:
        raise SweepSpecError("nothing varies: give --vary, --vary-rel or --sample (e.g. --vary plant.k 90:110:41); "
                             f"names: instance.variable or {', '.join(MASTER_OPTIONS)}")
    values = scenario_values(axes, samples)
    check_names(source, [n for n in values[0] if not n.endswith(" (rel)")], latency_input_of(source, settings))
    return values


def run_sweep(args, parser, prepare, inputs) -> int:
    """Check, run and report a sweep: the workers, the scheduler's address and every output (and that none is an
    input: ``inputs``, (path, option) pairs) before anything runs or is written; then, within one archive budget,
    ``prepare()`` -> (source, settings, values, measure, draw, summary), the sweep, the table, Parquet if
    possible, the map (``draw(result, path)``, written atomically) and the summary.  SIGTERM and SIGINT leave the
    table as it was and the finished scenarios in its .incomplete.csv (``--resume`` continues)."""
    previous = signal.signal(signal.SIGTERM, _terminate) if threading.current_thread() is threading.main_thread() \
        else None
    try:
        return _run_sweep(args, parser, prepare, inputs)
    except Terminated:
        print(f"stopped by SIGTERM: {_kept(args)}", file=sys.stderr)
        return 143
    except KeyboardInterrupt:
        print(f"interrupted: {_kept(args)}", file=sys.stderr)
        return 130
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _kept(args) -> str:
    partial = incomplete_path(args.output)
    if partial.exists():
        return f"the finished scenarios are in {partial}; --resume continues ({args.output} is as it was)"
    return f"nothing was run; {args.output} is as it was"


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


def _check_outputs(args, inputs) -> None:
    created = {DEFAULT_OUTPUT.parent.absolute()} if args.output == DEFAULT_OUTPUT else set()
    paths = _outputs(args)
    for path, option, suffixes in paths:
        check_output_path(path, option, suffixes, mkdir=args.mkdir or path.absolute().parent in created)
    check_distinct([(path, option) for path, option, _ in paths], inputs)


def _check_workers(args) -> None:
    cores = usable_cores()
    if args.scheduler is None and args.workers > cores:
        raise SweepSpecError(f"--workers {args.workers}: this machine has {plural(cores, 'usable core')}; allowed: 1 "
                             f"to {cores} (more processes than cores only take memory; for more, --scheduler)")


def _run_sweep(args, parser, prepare, inputs) -> int:
    try:
        _check_workers(args)
        if args.scheduler is not None:
            check_scheduler_address(args.scheduler)
        _check_outputs(args, inputs)
        limits = Limits.from_environment()
    except (SweepSpecError, OutputPathError, ArchiveError) as error:
        parser.error(str(error))
    except SweepRunError as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    with run_budget(limits):  # an SSP and the FMUs in it: one budget (each worker process has its own)
        source, settings, values, measure, draw, summary = prepare()
        where = f"Dask scheduler {args.scheduler}" if args.scheduler else plural(args.workers, "local worker")
        print(f"{plural(len(values), 'scenario')} on {where}; table: {args.output}", file=sys.stderr)
        try:
            result = sweep(source, values, measure, settings, args.output, workers=args.workers,
                           scheduler=args.scheduler, resume=args.resume, chunk_size=args.chunk_size,
                           progress=not args.no_progress, context=args.context)
        except SweepSpecError as error:
            parser.error(str(error))
        except (SweepRunError, WorkerError) as error:
            print(f"error: {error}; {_kept(args)}", file=sys.stderr)
            return 1
    print(f"wrote {args.output} ({plural(len(result.rows), 'scenario')}, {result.ran} run now, "
          f"{result.seconds:.1f} s)")
    parquet = args.output.with_suffix(".parquet")
    if write_parquet(result, parquet):
        print(f"wrote {parquet}")
    if not args.no_map:
        target = args.map or args.output.with_suffix(".png")
        with atomic_path(target) as temporary:  # (the temporary name keeps the suffix: the map's format)
            draw(result, temporary)
        print(f"wrote {target}")
    print(summary(result))
    return 0


def default_title(what: str, count: int, settings: Settings) -> str:
    mode = "event location" if settings.event_location else "fixed step"
    return (f"{what}: {plural(count, 'scenario')}, {settings.start_time:g} to {settings.stop_time:g} s, "
            f"h = {settings.step:g} s, {mode}")


# --- the command for any system -------------------------------------------------------------------------

def register_cli(subparsers) -> None:
    from harness.cosim.system_cli import EVENT_SYNTAX

    parser = subparsers.add_parser("sweep", help="parameter sweeps over any system (process pool or Dask)",
                                   description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    _value_parser(parser)
    system = parser.add_argument_group("the system and the master (the values that do not vary)")
    system.add_argument("--fmu", action="append", default=[], metavar="[NAME=]PATH",
                        help="an FMU instance of the system (repeat for each; NAME defaults to the file's stem)")
    system.add_argument("--connect", nargs=2, action="append", default=[], metavar=("SRC", "DST"),
                        help="a connection instance.output instance.input (repeat for each)")
    system.add_argument("--convert", nargs=2, action="append", default=[], metavar=("SRC", "DST"),
                        help="a connection that converts exactly (Integer into Real, ...)")
    system.add_argument("--model-exchange", action="append", default=[], metavar="NAME",
                        help="run instance NAME through its FMU's Model Exchange interface (repeatable)")
    system.add_argument("--allow-unit-mismatch", action="store_true",
                        help="run connections between different units (nothing is converted)")
    system.add_argument("--ssp", type=Path, action=Once, metavar="FILE", help="take the system from an SSP file")
    system.add_argument("--start-values", nargs="+", action="extend", metavar="NAME VALUE", default=[],
                        help="fixed start values, e.g. ball.e 0.8")
    system.add_argument("--event", action="append", default=[], metavar=EVENT_SYNTAX,
                        help="a state event indicator (repeatable), as for simulate")
    system.add_argument("--time-event", action="append", default=[], metavar="INSTANCE.VAR")
    system.add_argument("--event-hint", action="append", default=[], metavar="INSTANCE.VAR")
    add_master_arguments(system, "the DefaultExperiment's, else 0 s", "the DefaultExperiment's, else 1 s",
                         "the DefaultExperiment's stepSize, else 0.01 s")
    system.add_argument("--latency-input", action=Once, default=None,
                        help="the input whose connection the latency delays")
    measured = parser.add_argument_group("what is measured")
    measured.add_argument("--outcome", action="append", default=[], metavar="KIND:NAME",
                          help=f"a column of the table, {OUTCOME_SYNTAX} (repeatable, or comma-separated; "
                               "default: the final value of every output and the events of every indicator); "
                               + "; ".join(f"{kind}: {meaning}" for kind, meaning in KINDS.items()))
    add_vary_arguments(parser)
    add_run_arguments(parser)
    parser.set_defaults(func=run_generic_sweep_cli)


def _outcomes(args, system, variables: dict) -> Outcomes:
    from harness.cosim.system_cli import SpecError, is_output, qualify

    indicators = [i.variable for i in system.indicators]
    specs = [parse_outcome(text) for given in args.outcome for text in given.split(",") if text.strip()]
    if not specs:  # every output's final value, and the events of every indicator
        specs = [("final", f"{instance}.{name}") for instance, declared in variables.items()
                 for name, v in declared.items() if v.causality == "output"]
        specs += [("events", name) for name in dict.fromkeys(indicators)]
    found = []
    for kind, name in specs:
        if name is None:
            found.append(outcome(kind, None, None))
            continue
        try:
            name = qualify(name, variables, f"--outcome {kind}", is_output, "output")
        except SpecError as error:
            raise OutcomeSpecError(str(error)) from None
        instance, _, variable = name.partition(".")
        declared = variables.get(instance, {}).get(variable)
        if declared is None or declared.causality != "output":
            raise OutcomeSpecError(f"--outcome {kind}:{name}: not an output of the system; outputs of {instance!r}: "
                                   + ", ".join(n for n, v in variables.get(instance, {}).items()
                                               if v.causality == "output"))
        if kind in ("events", "first_event") and name not in indicators:
            raise OutcomeSpecError(f"--outcome {kind}:{name}: {name} is not an event indicator of the system; "
                                   f"give it with --event {name}" + (f" (indicators: {', '.join(indicators)})"
                                                                      if indicators else ""))
        found.append(outcome(kind, name, declared.type))
    columns = [o.column for o in found]
    twice = sorted({c for c in columns if columns.count(c) > 1})
    if twice:
        raise OutcomeSpecError(f"--outcome {twice[0]} is given twice; give each once")
    return Outcomes(tuple(found))


def _units(variables: dict, measure: Outcomes) -> tuple[dict, frozenset]:
    """Units of every variable and outcome column, and the outcome columns that are whole numbers."""
    from harness.cosim.connections import unit_of

    units = {f"{instance}.{name}": unit_of(v) for instance, declared in variables.items()
             for name, v in declared.items()}
    for o in measure.outcomes:
        units[o.column] = "s" if o.kind == "first_event" else units.get(o.name) if o.kind != "events" else None
    integers = frozenset(o.column for o in measure.outcomes if o.kind_of_value in (int, bool))
    return units, integers


def generic_summary(result, measure: Outcomes, units: dict) -> str:
    """A few lines: the scenarios and what failed, then each outcome's range and where its extremes are."""
    import numpy as np

    from harness.cosim.sweep_map import varied_names

    names = varied_names(result)
    ok = result.column("status") == "ok"

    def where(index):
        return ", ".join(f"{name} = {_fmt(result.rows[index][name])}" for name in names)

    spans = []
    for name in names:
        column = result.column(name)
        spans.append(f"{name} in {{{', '.join(sorted({_fmt(v) for v in column}))}}}" if column.dtype == object else
                     f"{name} from {_fmt(float(np.nanmin(column)))} to {_fmt(float(np.nanmax(column)))}")
    lines = [f"{plural(len(result.rows), 'scenario')} ({', '.join(spans)}); {int(ok.sum())} ok, "
             f"{int((~ok).sum())} failed."]
    if (~ok).any():
        first = next(row for row in result.rows if row["status"] != "ok")
        lines[-1] = lines[-1][:-1] + f" (e.g. scenario {first['scenario']}: {(first['message'] or '')[:200]})."
    for o in measure.outcomes:
        column = result.column(o.column)
        if column.dtype == object or not ok.any() or not np.isfinite(column[ok]).any():
            continue
        values = np.where(ok & np.isfinite(column), column, np.nan)
        low, high = int(np.nanargmin(values)), int(np.nanargmax(values))
        unit = f" {units[o.column]}" if units.get(o.column) else ""
        if values[low] == values[high]:
            lines.append(f"{o.column}: {_fmt(result.rows[low][o.column])}{unit} in every scenario.")
        else:
            lines.append(f"{o.column}: from {_fmt(result.rows[low][o.column])}{unit} at {where(low)} to "
                         f"{_fmt(result.rows[high][o.column])}{unit} at {where(high)}.")
    return "\n".join(lines)


def _fmt(value) -> str:
    return f"{value:.6g}" if isinstance(value, float) else str(value)


def run_generic_sweep_cli(args, parser) -> int:
    from harness.cosim.simulate_cli import GENERIC, plan_system
    from harness.cosim.sweep_map import draw_outcomes
    from harness.cosim.system_cli import SpecError

    args.application = GENERIC
    folders: list[tempfile.TemporaryDirectory] = []  # an SSP's extracted FMUs, read by the workers

    def prepare():
        try:
            planned = plan_system(args, folders)
            measure = _outcomes(args, planned.system, planned.variables)
            label = args.ssp.name if args.ssp is not None else ", ".join(i.name for i in planned.system.instances)
            source = SystemSource(planned.system, label=label)
            settings = Settings(args.start_time, args.stop_time, args.step, args.tolerance, not args.fixed_step,
                                args.latency, args.latency_input)
            values = scenario_list(args, source, settings, settable_name(planned.variables, "--vary"))
        except (SpecError, SweepSpecError, OutcomeSpecError, ArchiveError, argparse.ArgumentTypeError,
                ValueError) as error:
            parser.error(str(error))
        if planned.experiment:
            print(planned.experiment, file=sys.stderr)
        for mismatch in planned.unit_mismatches:  # (the scenarios run with warnings ignored)
            print(f"warning: {mismatch}", file=sys.stderr)
        units, integers = _units(planned.variables, measure)
        title = args.title if args.title is not None else default_title(label, len(values), settings)
        return (source, settings, values, measure,
                lambda result, path: draw_outcomes(result, list(measure.columns), path, title, units, integers),
                lambda result: generic_summary(result, measure, units))

    inputs = [(args.ssp, "--ssp")] if args.ssp is not None else [
        (spec.partition("=")[2] or spec, "--fmu") for spec in args.fmu]
    try:
        return run_sweep(args, parser, prepare, inputs)
    finally:
        for folder in folders:
            folder.cleanup()

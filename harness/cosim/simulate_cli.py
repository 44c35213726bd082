"""``simulate``: co-simulate a system with the event-locating master.

The system is the one in an SSP file (--ssp), or any set of FMUs (--fmu [NAME=]PATH ... --connect SRC DST ...),
or an application's built-in one (``Application``; ``python -m harness simulate``: the approach-and-touch
system).  Events: --event, --time-event, --event-hint (on top of an SSP's own).  Start, stop and step default to
the FMUs' DefaultExperiment (an SSP's: the file's), and the summary says where each came from.  Names are
instance.variable; a bare variable name is taken where one instance has it.  FMPy's flag names --output-file,
--step-size, --output-interval, --output-variables and --fmi-logging are accepted."""

from __future__ import annotations

import argparse
import os
import signal
import sys
import tempfile
import threading
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path

from harness.cosim.archive import ArchiveError, Limits, run_budget
from harness.cosim.cli_util import (
    Once,
    VersionAction,
    accept_negative_values,
    check_run_length,
    finite_float,
    parse_start_values,
    positive_float,
    positive_int,
    timeout_seconds,
)
from harness.cosim.connections import unit_of
from harness.cosim.experiment import ExperimentError, choose, describe, fmu_settings
from harness.cosim.instances.integrators import DEFAULT_RELATIVE_TOLERANCE, METHODS, IntegratorOptions
from harness.cosim.master import MAX_STEPS, Master, MasterError, StartValueError, System, settable
from harness.cosim.outputs import (
    FIGURE_SUFFIXES,
    OutputPathError,
    add_mkdir_option,
    check_distinct,
    check_output_path,
)
from harness.cosim.progress import ProgressLine
from harness.cosim.results_io import (
    column_types,
    column_units,
    instances_document,
    interface_labels,
    units_path,
    write_csv,
    write_stats_json,
)
from harness.cosim.system_cli import (
    EVENT_SYNTAX,
    SpecError,
    check_interfaces,
    check_system,
    close_hint,
    is_output,
    model_descriptions,
    model_variables,
    outputs_of,
    parse_event_spec,
    parse_qualified,
    plain_system,
    qualified_system,
    qualify,
    unit_definitions,
    with_events,
    with_interfaces,
)
from harness.cosim.variables import family

MAX_EVENT_LINES = 20  # events listed one a line by the generic summary
# Without --max-steps, a run whose recorded result would take more memory than this is refused before it starts
# (measured: about 46 bytes per value and row while the master records, 650 per row for 14 columns).
RESULT_BYTES_LIMIT = 2 << 30
BYTES_PER_VALUE = 48


class Application:
    """What an application adds to the generic command: a built-in system (used when neither --fmu nor --ssp
    is given), options of its own, and a summary and figure of its own for runs of its system.  This base
    class adds nothing: the system must be given with --fmu or --ssp."""

    default_output = Path("results") / "simulation.csv"
    summary_applies_to_every_event = False
    # start, stop and step where neither the command line nor a DefaultExperiment gives them; the built-in
    # system always runs with these (its FMUs' DefaultExperiments are not read)
    default_experiment = {"start_time": 0.0, "stop_time": 1.0, "step": 1e-2}

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        """Options of the application (added before the generic ones)."""

    def check_options(self, args, form: str) -> None:
        """``SpecError`` for an application option that does not apply to a system given as ``form``
        ("fmu" or "ssp")."""

    def default_system(self, args, start_values: dict) -> System | None:
        """The built-in system, or None if there is none."""
        return None

    def ssp_system(self, args, loaded: System, start_values: dict) -> System:
        """The system of an SSP file (``loaded``, as read) with ``start_values`` on top."""
        from harness.cosim.ssp import with_start_values

        return with_start_values(loaded, start_values)

    def check_default_system(self, args, system: System, variables: dict, start_values: dict) -> None:
        """``SpecError`` where the FMUs of the built-in system (maybe swapped by the user) lack what it uses."""

    def own_outputs_missing(self, variables: dict, outputs: list[str]) -> list[str]:
        """What the application's summary and figure need but the system lacks (all of it: they do not apply)."""
        return ["the application's own summary"]

    def summary(self, values) -> list[str]:
        """Lines of the application's summary of a result."""
        return []

    def figure(self, args, result, system: System, path: Path, mode: str) -> Path:
        raise NotImplementedError


GENERIC = Application()


def register_cli(subparsers, application: Application = GENERIC, description: str | None = None,
                 help: str = "co-simulate FMUs, locating state and time events") -> None:
    parser = subparsers.add_parser("simulate", help=help, description=description or __doc__)
    accept_negative_values(parser)  # --start-values plant.x -1e-3
    parser.add_argument("--version", action=VersionAction)
    application.add_arguments(parser)
    parser.add_argument("--ssp", type=Path, action=Once, metavar="FILE",
                        help="take the system (FMUs, connections, parameter values, events) from an SSP file, "
                             "e.g. dist/ApproachAndTouch.ssp; --start-values apply on top of the file's values")
    parser.add_argument("--fmu", action="append", default=[], metavar="[NAME=]PATH",
                        help="an FMU instance of the system (repeat for each; NAME defaults to the file's stem); "
                             "with --connect, any system instead of the approach-and-touch one")
    parser.add_argument("--connect", nargs=2, action="append", default=[], metavar=("SRC", "DST"),
                        help="a connection instance.output instance.input (repeat for each); the types must be "
                             "the same, and the units where both declare one")
    parser.add_argument("--convert", nargs=2, action="append", default=[], metavar=("SRC", "DST"),
                        help="a connection that converts exactly: an Integer, Enumeration or Boolean output into a "
                             "Real input, a Boolean or Enumeration into an Integer (repeatable)")
    parser.add_argument("--allow-unit-mismatch", action="store_true",
                        help="run connections between different units (a warning each; nothing is converted)")
    parser.add_argument("--event", action="append", default=[], metavar=EVENT_SYNTAX,
                        help="a state event where the output crosses LEVEL (default 0; Integer/Boolean: where it "
                             "changes), in both directions unless one is given (repeatable)")
    parser.add_argument("--time-event", action="append", default=[], metavar="INSTANCE.VAR",
                        help="an output holding the absolute time of its FMU's next time event (repeatable)")
    parser.add_argument("--event-hint", action="append", default=[], metavar="INSTANCE.VAR",
                        help="an output holding the time of an event the FMU located inside its last step, "
                             "tried first when a crossing is located (repeatable)")
    parser.add_argument("--start-values", nargs="+", action="extend", metavar="NAME VALUE", default=[],
                        help="e.g. plant.k 120 controller.Qm 12 (instance.variable pairs, or a bare name one "
                             "instance has; Booleans: 0, 1, true, false); only parameters, inputs and variables "
                             "with initial exact or approx can be set; each name once")
    experiment = application.default_experiment
    parser.add_argument("--start-time", type=finite_float, action=Once, default=None,
                        help=f"default: the DefaultExperiment's, else {experiment['start_time']:g} s")
    parser.add_argument("--stop-time", type=finite_float, action=Once, default=None,
                        help=f"default: the DefaultExperiment's, else {experiment['stop_time']:g} s")
    parser.add_argument("--step", "--step-size", "--output-interval", dest="step", type=positive_float, action=Once,
                        default=None,
                        help=f"communication step h (default: the DefaultExperiment's stepSize, else "
                             f"{experiment['step']:g} s); --output-interval is the same: the master records a row "
                             "at every communication point and at both sides of every event (give one of them)")
    parser.add_argument("--tolerance", type=positive_float, action=Once, default=1e-10,
                        help="event-time tolerance, smaller than the step (default 1e-10 s)")
    parser.add_argument("--fixed-step", action="store_true", help="no event location: a plain fixed-step master")
    parser.add_argument("--no-reuse", action="store_true",
                        help="fresh FMU instances for this run, freed after it (by default an instance of an FMU "
                             "already run in this process is reset and reused, once its reset is checked to "
                             "reproduce a fresh instance)")
    parser.add_argument("--allow-nan", action="store_true",
                        help="go on when an output is NaN (default: the run stops there, naming the output and time)")
    parser.add_argument("--model-exchange", action="append", default=[], metavar="NAME",
                        help="run instance NAME through its FMU's Model Exchange interface, integrated by the master "
                             "(repeatable; default: Co-Simulation where the FMU has it, else Model Exchange)")
    parser.add_argument("--integrator", choices=METHODS, action=Once, default="cvode",
                        help="the ODE solver of Model Exchange instances: cvode (SUNDIALS CVODE, BDF) or scipy "
                             "(solve_ivp, DOP853); both locate the FMUs' event indicators (default cvode)")
    parser.add_argument("--relative-tolerance", type=positive_float, action=Once, metavar="RTOL",
                        help="relative tolerance of that solver (default: the FMU's DefaultExperiment tolerance, "
                             f"else {DEFAULT_RELATIVE_TOLERANCE:g})")
    parser.add_argument("--max-steps", type=positive_int, action=Once, default=None, metavar="N",
                        help=f"refuse a run that takes more communication steps (default {MAX_STEPS}, and a "
                             f"result of at most {RESULT_BYTES_LIMIT >> 30} GiB in memory; given, only N counts)")
    parser.add_argument("--timeout", type=timeout_seconds, action=Once, metavar="SECONDS",
                        help="stop a run that takes longer (wall-clock); what was recorded is written to "
                             "<output>.incomplete.csv")
    parser.add_argument("--output", "--output-file", dest="output", type=Path, action=Once,
                        default=application.default_output,
                        help=f"CSV (default {application.default_output})")
    parser.add_argument("--output-variables", nargs="+", action="extend", metavar="NAME", default=None,
                        help="only these outputs (instance.variable) in the CSV and the figure, after time "
                             "(default: every output in the CSV, every Real output in a generic figure)")
    parser.add_argument("--fmi-logging", action="store_true",
                        help="print every message the FMUs log (default: only those worse than OK)")
    parser.add_argument("--stats-json", type=Path, action=Once,
                        help="write the run's statistics as JSON (settings, FMUs with GUID and SHA-256, versions, "
                             "events, counts, final values; schema: docs/stats.schema.json)")
    parser.add_argument("--plot", type=Path, action=Once,
                        help="write the figure, .png, .pdf or .svg (default: the CSV's name with .png)")
    parser.add_argument("--no-plot", action="store_true", help="write no figure")
    add_mkdir_option(parser)
    parser.set_defaults(func=run_simulate_cli, application=application)


def _incomplete_path(output: Path) -> Path:
    return output.with_name(output.stem + ".incomplete.csv")


def _outputs(args) -> list[tuple[Path, str, tuple | None]]:
    """Every file the command may write: (path, the option it comes from, the suffixes allowed)."""
    incomplete = _incomplete_path(args.output)
    paths = [(args.output, "--output", None), (units_path(args.output), "--output (its units sidecar)", None),
             (incomplete, "--output (its .incomplete.csv)", None),
             (units_path(incomplete), "--output (the units sidecar of its .incomplete.csv)", None)]
    if args.stats_json:
        paths.append((args.stats_json, "--stats-json", None))
    if not args.no_plot:
        if args.plot is not None:
            paths.append((args.plot, "--plot", FIGURE_SUFFIXES))
        else:
            paths.append((args.output.with_suffix(".png"), "--output (its figure)", FIGURE_SUFFIXES))
    return paths


def _check_outputs(args) -> None:
    """Every output path checked before anything runs (``OutputPathError``, a usage error): each one writable,
    in a folder that exists (or --mkdir, or the default output's folder, which is created), no two the same."""
    created = {args.application.default_output.parent.absolute()} if args.output == args.application.default_output \
        else set()
    paths = _outputs(args)
    for path, option, suffixes in paths:
        check_output_path(path, option, suffixes, mkdir=args.mkdir or path.absolute().parent in created)
    check_distinct([(path, option) for path, option, _ in paths])


def _check_inputs_kept(args, system: System) -> None:
    """No output is an input of the run (the SSP file, an FMU): ``OutputPathError``."""
    inputs = [(args.ssp, "--ssp")] if args.ssp is not None else []
    inputs += [(instance.fmu, f"the FMU of {instance.name}") for instance in system.instances
               if args.ssp is None]  # (an SSP's FMUs are extracted copies)
    check_distinct([(path, option) for path, option, _ in _outputs(args)], inputs)


def _check_result_size(args, master: Master, system: System, variables: dict) -> None:
    """Without --max-steps: the recorded result must fit ``RESULT_BYTES_LIMIT`` (``ValueError`` naming it)."""
    if args.max_steps is not None:
        return
    columns = 1 + len(outputs_of(variables))
    rows = master.steps_needed(args.start_time, args.stop_time) + 1
    size = rows * columns * BYTES_PER_VALUE
    if size > RESULT_BYTES_LIMIT:
        raise ValueError(f"the run takes {rows - 1:.6g} communication steps: its result ({rows:.6g} rows of "
                         f"{columns} values) would take about {size / 1e9:.3g} GB of memory, above the limit of "
                         f"{RESULT_BYTES_LIMIT >> 30} GiB; allowed: a larger --step or a shorter run, or --max-steps "
                         f"N to run up to N steps whatever the size")


class _Signals:
    """SIGINT and SIGTERM during a run: the master is asked to stop at its next safe point.

    The signal is taken from a wakeup pipe by a thread of its own, so that it is seen even while the main
    thread is inside an FMU call (where Python runs no signal handler)."""

    NAMES = {signal.SIGINT: "SIGINT", signal.SIGTERM: "SIGTERM"}

    def __init__(self):
        self.received: int | None = None
        self.master: Master | None = None
        self._previous = {}
        self._reader, self._writer = os.pipe()
        os.set_blocking(self._writer, False)
        for number in self.NAMES:
            self._previous[number] = signal.signal(number, lambda *_: None)
        self._previous_wakeup = signal.set_wakeup_fd(self._writer, warn_on_full_buffer=False)
        threading.Thread(target=self._listen, daemon=True).start()

    def _listen(self) -> None:
        while True:
            try:
                data = os.read(self._reader, 16)
            except OSError:
                return
            if not data:  # restore() closed the other end
                os.close(self._reader)
                return
            for number in data:
                if number in self.NAMES and self.received is None:
                    self.received = number
                    if self.master is not None:
                        self.master.request_stop(self.NAMES[number])

    @property
    def exit_code(self) -> int:
        return 128 + int(self.received)

    def restore(self) -> None:
        signal.set_wakeup_fd(self._previous_wakeup)
        for number, handler in self._previous.items():
            signal.signal(number, handler)
        os.close(self._writer)


@dataclass
class _Plan:
    """What runs and what is written: the system, the CSV's columns after time (None: every output) and whether
    the application's summary and figure apply (``own``) or the generic ones."""

    system: System
    columns: list[str] | None
    figure_columns: list[str]
    own: bool  # the application's summary and figure apply
    note: str | None = None  # why the generic summary replaces the application's (told with it)
    experiment: str | None = None  # where start, stop and step came from (told in the summary)
    units: dict = field(default_factory=dict)  # column -> unit, for the generic figure
    integers: frozenset = frozenset()  # Integer and Enumeration outputs (whole-number ticks in the figure)
    variables: dict | None = None  # {instance: {name: ModelVariable}} of the FMUs


def _selected(values, columns: list[str] | None):
    if columns is None:
        return values
    from numpy.lib import recfunctions

    return recfunctions.repack_fields(values[["time", *columns]])


def _write_result(path: Path, values, plan: _Plan) -> None:
    """The CSV and, beside it, its units and types (``<name>.units.json``)."""
    values = _selected(values, plan.columns)
    write_csv(path, values, units=column_units(values, plan.system), types=column_types(values, plan.system),
              instances=instances_document(plan.system))


def _write_partial(args, result, plan: _Plan) -> str:
    """Write what a stopped run recorded to <output>.incomplete.csv; the line telling the user."""
    if result is None or not len(result.values):
        return "nothing was recorded"
    partial = _incomplete_path(args.output)
    try:
        _write_result(partial, result.values, plan)
    except OSError as error:
        return f"the results recorded until then could not be written to {partial}: {error}"
    return (f"the results recorded until then (t = {float(result.values['time'][-1])!r} s) are in {partial} "
            "(incomplete)")


def _write_complete(args, values, plan: _Plan) -> None:
    """The complete result as --output; what an earlier stopped run left (<output>.incomplete.csv and its units
    sidecar) is removed: this run supersedes it."""
    _write_result(args.output, values, plan)
    stale = _incomplete_path(args.output)
    stale.unlink(missing_ok=True)
    units_path(stale).unlink(missing_ok=True)


def _write_kept(args, result, plan: _Plan) -> str:
    """What a run that failed or was stopped recorded: the CSV itself where every step was taken (an FMU that
    failed or hung while it was closed), else <output>.incomplete.csv; the line telling the user."""
    if result is not None and result.complete and len(result.values):
        try:
            _write_complete(args, result.values, plan)
        except OSError as error:
            return f"the complete results could not be written to {args.output}: {error}"
        return f"every step was taken: the results are in {args.output}"
    return _write_partial(args, result, plan)


def run_simulate_cli(args, parser) -> int:
    try:
        _check_outputs(args)
        limits = Limits.from_environment()
    except (OutputPathError, ArchiveError) as error:
        parser.error(str(error))
    signals = _Signals() if threading.current_thread() is threading.main_thread() else None
    folders: list[tempfile.TemporaryDirectory] = []  # the SSP's extracted FMUs
    try:
        with run_budget(limits):  # the SSP, the FMUs in it and every FMU's members: one budget
            return _run(args, parser, signals, folders)
    finally:
        for folder in folders:
            folder.cleanup()
        if signals is not None:
            signals.restore()


@dataclass
class _Source:
    """The system the options describe: its form ("fmu", "ssp" or "default", the application's), how to build
    it with given start values, and what its DefaultExperiment declares (``{owner: {setting: value}}``)."""

    form: str
    build: object  # start values -> System
    declared: dict = field(default_factory=dict)
    where: str = ""  # whose DefaultExperiment it would be ("the FMUs'", "the SSP's")


def _source(args, folders) -> _Source:
    application = args.application
    if args.fmu:
        if args.ssp is not None:
            raise SpecError("--fmu and --ssp: give the system one way; allowed: --fmu [NAME=]PATH ... or --ssp FILE")
        application.check_options(args, "fmu")
        return _Source("fmu", lambda values: plain_system(args.fmu, args.connect, values, args.convert),
                       where="the FMUs'")
    for option in ("connect", "convert"):
        if getattr(args, option):
            raise SpecError(f"--{option} {' '.join(getattr(args, option)[0])}: connections apply with --fmu only (an "
                            "SSP" + (" and the built-in system have" if application is not GENERIC else " has")
                            + " their own)")
    if args.ssp is not None:
        from harness.cosim.ssp import load_ssp  # lxml: only where an SSP is read

        application.check_options(args, "ssp")
        scratch = tempfile.TemporaryDirectory(prefix="ssp-")  # removed when this command ends
        folders.append(scratch)
        loaded = load_ssp(args.ssp, scratch.name)
        experiment = loaded.experiment
        # the OSP annotation's step is a fixed-step algorithm's (baseStepSize): taken for --fixed-step runs
        declared = {name: getattr(experiment, name) for name in experiment.declared
                    if name != "step" or args.fixed_step}
        return _Source("ssp", lambda values: application.ssp_system(args, loaded.system, values),
                       {args.ssp.name: declared} if declared else {}, "the SSP's")
    if application.default_system(args, {}) is None:
        raise SpecError("no system: give one with --fmu [NAME=]PATH ... --connect SRC DST ..., or --ssp FILE")
    return _Source("default", lambda values: application.default_system(args, values))


def _qualified_start_values(args, variables: dict) -> tuple[dict, dict]:
    """``--start-values`` with every name ``instance.variable`` (bare names of one instance qualified), and the
    text each was given as (a String start value is the text as typed: ``a.s 5`` is "5", not the number)."""
    parsed = parse_start_values(args.start_values, booleans=True, texts=True)
    tokens = dict(zip(args.start_values[::2], args.start_values[1::2]))
    values, texts, given_as = {}, {}, {}
    for name, value in parsed.items():
        qualified = qualify(name, variables, "--start-values", settable, "settable variable")
        if qualified in values:
            raise SpecError(f"--start-values: {given_as[qualified]} and {name} are both {qualified}; give it once")
        values[qualified], texts[qualified], given_as[qualified] = value, tokens[name], name
    return values, texts


def _texts_as_given(system: System, variables: dict, texts: dict) -> System:
    """String start values exactly as typed (``--start-values a.s 5`` is the text "5", not the number)."""
    instances = []
    for instance in system.instances:
        declared = variables.get(instance.name, {})
        values = {name: texts[f"{instance.name}.{name}"] if f"{instance.name}.{name}" in texts
                  and getattr(declared.get(name), "type", None) == "String" else value
                  for name, value in instance.start_values.items()}
        instances.append(replace(instance, start_values=values))
    return replace(system, instances=instances)


def _experiment(args, source: _Source, descriptions: dict) -> str | None:
    """Start, stop and step from the command line, else the system's DefaultExperiment, else the defaults (set
    on ``args``); the line that says where each came from (None for the built-in system)."""
    declared = source.declared
    if source.form == "fmu":
        try:
            declared = {name: found for name, description in descriptions.items()
                        if (found := fmu_settings(description.defaultExperiment, name))}
        except ExperimentError as error:
            raise SpecError(str(error)) from None
    given = {"start_time": args.start_time, "stop_time": args.stop_time, "step": args.step}
    step_option = getattr(args, "_given_once", {}).get("step", "--step").split()[0]
    options = {"start_time": "--start-time", "stop_time": "--stop-time", "step": step_option}
    chosen = choose(given, declared, args.application.default_experiment, options,
                    f"this command's defaults (not in {source.where} DefaultExperiment)")
    start, stop = chosen["start_time"], chosen["stop_time"]
    if not stop.value > start.value:
        raise SpecError(f"the stop time {stop.value!r} s ({stop.origin}) must be after the start time "
                        f"{start.value!r} s ({start.origin})")
    args.start_time, args.stop_time, args.step = start.value, stop.value, chosen["step"].value
    return None if source.form == "default" else describe(chosen)


@dataclass
class SystemPlan:
    """The system the options describe, checked against its FMUs' model descriptions, with those descriptions,
    and where its start, stop and step came from (set on ``args``)."""

    system: System
    descriptions: dict
    variables: dict
    form: str  # "fmu", "ssp" or "default"
    start_values: dict  # --start-values, each name instance.variable
    experiment: str | None  # the line saying where start, stop and step came from (None: the built-in system)
    unit_mismatches: list = field(default_factory=list)  # allowed by --allow-unit-mismatch, one line each


def plan_system(args, folders) -> SystemPlan:
    """The checked system of the options (``SpecError``): also what ``sweep`` runs."""
    events = [parse_event_spec(text) for text in args.event]
    time_events = [parse_qualified(text, "--time-event") for text in args.time_event]
    hints = [parse_qualified(text, "--event-hint") for text in args.event_hint]
    source = _source(args, folders)
    skeleton = source.build({})
    descriptions = model_descriptions(skeleton)
    variables = model_variables(skeleton, descriptions)
    start_values, texts = _qualified_start_values(args, variables)
    system = _texts_as_given(source.build(start_values) if start_values else skeleton, variables, texts)
    system = with_interfaces(system, args.model_exchange)
    check_interfaces(system)
    if source.form == "default":
        args.application.check_default_system(args, system, variables, start_values)
    system = qualified_system(with_events(system, events, time_events, hints), variables)
    mismatches = check_system(system, variables, unit_definitions(descriptions), args.allow_unit_mismatch)
    experiment = _experiment(args, source, descriptions)
    return SystemPlan(system, descriptions, variables, source.form, start_values, experiment, mismatches)


def _plan(args, folders) -> _Plan:
    """The system and what is written of it, checked before anything runs (``SpecError``)."""
    planned = plan_system(args, folders)
    system, variables = planned.system, planned.variables
    outputs = outputs_of(variables)
    if args.output_variables is not None:
        chosen = [qualify(name, variables, "--output-variables", is_output, "output")
                  for name in args.output_variables]
        unknown = [name for name in chosen if name not in outputs]
        if unknown:
            instance, _, name = unknown[0].partition(".")
            hint = close_hint(name, [o.partition(".")[2] for o in outputs if o.startswith(instance + ".")])
            raise SpecError(f"--output-variables {' '.join(unknown)}: not an output of the system{hint}; outputs: "
                            f"{', '.join(outputs)}")
        columns = list(dict.fromkeys(chosen))
    else:
        columns = None
    lacking = args.application.own_outputs_missing(variables, outputs)
    note = (f"note: the FMUs lack {', '.join(lacking)}: a generic summary and figure instead of the "
            "application's") if lacking and planned.form == "default" else None
    real_outputs = [f"{instance}.{v.name}" for instance, declared in variables.items()
                    for v in declared.values() if v.causality == "output" and family(v.type) == "real"
                    and not v.dimensions]
    units = {f"{instance}.{v.name}": unit_of(v) for instance, declared in variables.items()
             for v in declared.values() if v.causality == "output"}
    integers = frozenset(f"{instance}.{v.name}" for instance, declared in variables.items()
                         for v in declared.values() if v.causality == "output" and family(v.type) == "integer")
    return _Plan(system, columns, columns if columns is not None else real_outputs, not lacking, note,
                 planned.experiment, units, integers, variables)



def _run(args, parser, signals, folders) -> int:
    try:
        plan = _plan(args, folders)
        system = plan.system
        _check_inputs_kept(args, system)
        progress = ProgressLine(args.start_time, args.stop_time) if sys.stderr.isatty() else None
        master = Master(system, step=args.step, tolerance=args.tolerance, fixed_step=args.fixed_step,
                        timeout=args.timeout, max_steps=args.max_steps or MAX_STEPS,
                        integrator=IntegratorOptions(args.integrator, args.relative_tolerance),
                        allow_nan=args.allow_nan, reuse_instances=not args.no_reuse, progress=progress)
        master.check_run(args.start_time, args.stop_time)
        check_run_length(args.start_time, args.stop_time)
        _check_result_size(args, master, system, plan.variables)
    except (argparse.ArgumentTypeError, ValueError) as error:
        parser.error(str(error))

    def hang(error: MasterError) -> None:
        """An FMU call that never returns: write what was recorded (all of it, where the run had finished and an
        FMU hangs while it is closed), clean up and end the process."""
        code = signals.exit_code if signals is not None and signals.received is not None else 1
        print(f"error: {error}", file=sys.stderr)
        try:
            print(_write_kept(args, error.result, plan), file=sys.stderr)
        finally:
            master.remove_extracted()
            for folder in folders:
                folder.cleanup()
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(code)

    master.on_hang = hang
    if signals is not None:
        signals.master = master
        if signals.received is not None:  # a signal before the run started
            print(f"stopped by {signals.NAMES[signals.received]} before the run started", file=sys.stderr)
            return signals.exit_code
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            try:
                result = master.simulate(args.start_time, args.stop_time)
            finally:
                if progress is not None:
                    progress.close()
        except StartValueError as error:
            parser.error(str(error))
        except MasterError as error:
            if args.fmi_logging and error.result is not None:  # the error names the messages worse than OK
                _print_log(args, error.result.messages)
            told = _write_kept(args, error.result, plan)
            if args.stats_json:
                write_stats_json(args.stats_json, error.result, master, args.start_time, args.stop_time,
                                 error=str(error))
            if error.stopped_by in ("SIGINT", "SIGTERM"):
                print(f"{error}; {told}", file=sys.stderr)
                return signals.exit_code
            print(f"error: {error}", file=sys.stderr)
            print(told, file=sys.stderr)
            return 1
    for warning in caught:
        print(f"warning: {warning.message}", file=sys.stderr)
    _print_log(args, result.messages)

    try:
        _write_outputs(args, result, plan, master)
    except BrokenPipeError:  # the reader of the summary went away: python -m harness ends quietly
        raise
    except OSError as error:  # e.g. a full disk: the target keeps what it held before
        print(f"error: cannot write the results: {error}", file=sys.stderr)
        return 1
    return 0


def _print_log(args, messages) -> None:
    for message in messages:
        if args.fmi_logging or message.status > 0:
            print(f"FMU log: {message}", file=sys.stderr)


def _mode(args, system: System) -> str:
    """How the run went: "fixed step", "event location", or "no events declared" where nothing was to locate."""
    if args.fixed_step:
        return "fixed step"
    return "event location" if system.indicators or system.time_events else "no events declared"


def _figure_title(args, system: System, mode: str) -> str:
    """What was run: the FMUs (or the SSP file), the time span, the step and how events were handled."""
    labels = interface_labels(system)
    what = ", ".join(
        f"{instance.name} ({labels[instance.name]})" if Path(instance.fmu).stem == instance.name or args.ssp else
        f"{instance.name} ({Path(instance.fmu).name}, {labels[instance.name]})" for instance in system.instances)
    if args.ssp is not None:
        what = f"{args.ssp.name}: {what}"
    watched = [i.variable for i in system.indicators] + list(system.time_events)
    if mode == "event location":
        shown = ", ".join(watched[:4]) + (f" and {len(watched) - 4} more" if len(watched) > 4 else "")
        mode = f"events located on {shown}"
    return f"{what}: {args.start_time!r} to {args.stop_time!r} s, h = {args.step!r} s, {mode}"


def _write_outputs(args, result, plan: _Plan, master) -> None:
    _write_complete(args, result.values, plan)
    if args.stats_json:  # before the summary: a summary that cannot be printed loses no file
        write_stats_json(args.stats_json, result, master, args.start_time, args.stop_time)
    stats = result.statistics
    mode = _mode(args, plan.system)
    print(f"wrote {args.output} ({len(result.values)} rows, {args.start_time} to {args.stop_time} s, "
          f"h = {args.step} s, {mode})")
    if plan.experiment:
        print(f"  {plan.experiment}")
    values = result.values
    if plan.note:
        print(plan.note, file=sys.stderr)
    if plan.own:
        for line in args.application.summary(values):
            print(f"  {line}")
    print(f"  doStep calls: {stats.do_step_calls}; rollbacks: {stats.rollbacks}")
    if stats.derivative_calls:
        print(f"  Model Exchange, integrated by the master ({args.integrator}): derivative evaluations "
              f"{stats.derivative_calls}")
    if not plan.own:
        kinds = [event.kind for event in stats.events]
        print(f"  events: {kinds.count('state')} state, {kinds.count('time')} time")
    every = plan.own and args.application.summary_applies_to_every_event
    shown = stats.events if every else stats.events[:MAX_EVENT_LINES]
    for event in shown:
        what = {1: "rising", -1: "falling", 0: "switch"}[event.direction]
        print(f"  {event.kind} event at t = {event.time:.12f} s: {event.indicator} ({what})")
    if len(shown) < len(stats.events):
        print(f"  ... and {len(stats.events) - len(shown)} more events"
              + (f" (all in {args.stats_json})" if args.stats_json else " (all in --stats-json)"))
    if not plan.own:
        for name in plan.columns if plan.columns is not None else values.dtype.names[1:]:
            final = values[name][-1]
            print(f"  final {name} = {final:.10g}" if values[name].dtype.kind == "f" else
                  f"  final {name} = {final}")
    if args.stats_json:
        print(f"wrote {args.stats_json}")
    if not args.no_plot:
        figure = args.plot or args.output.with_suffix(".png")
        if plan.own and plan.columns is None:
            print(f"wrote {args.application.figure(args, result, plan.system, figure, mode)}")
        elif not plan.figure_columns:
            print("no figure: the system has no Real outputs (choose outputs to draw with --output-variables)")
        else:
            from harness.cosim.plots import plot_outputs

            drawn = plot_outputs(values, plan.figure_columns, stats.events, figure,
                                 _figure_title(args, plan.system, mode), fixed_step=args.fixed_step, units=plan.units,
                                 integers=plan.integers)
            print(f"wrote {drawn}")

"""``python -m harness sweep``: run many co-simulations of the approach-and-touch system and map the outcomes.

What varies: ``--vary NAME SPEC`` (a grid FROM:TO:COUNT or a list), ``--vary-rel NAME[,NAME] SPEC`` (changes
around the nominal, in % or fractions: -5%:+5%:11 or -0.05:0.05:11), ``--sample NAME DIST`` with ``--samples N
--sampler sobol``; NAME is ``instance.variable`` (a bare name where one instance has it) or a master option
(strategy, step, tolerance, event_location, latency).  The axes form a full product.  Each scenario is one row
of the table (CSV, written as it goes; ``--resume`` continues).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from harness.cosim.archive import ArchiveError
from harness.cosim.cli_util import Once, parse_start_values, positive_int
from harness.cosim.sweep import Settings, SweepSpecError
from harness.cosim.sweep_cli import (
    DEFAULT_OUTPUT,
    _value_parser,
    add_master_arguments,
    add_run_arguments,
    add_vary_arguments,
    default_title,
    run_sweep,
    scenario_list,
    settable_name,
)
from harness.cosim.system import MODEL_EXCHANGE
from harness.scenario import CONTROLLER_FMU, PLANT_FMU, edition_fmus
from harness.scenario_sweep import ApproachAndTouchSource, ApproachAndTouchSystemSource

DEFAULTS = {"start_time": 0.0, "stop_time": 1.0, "step": 1e-2}  # the approach-and-touch sweep's


def register_cli(subparsers) -> None:
    parser = subparsers.add_parser("sweep", help="parameter sweeps and robustness maps (process pool or Dask)",
                                   description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    _value_parser(parser)
    add_vary_arguments(parser)
    system = parser.add_argument_group("the system and the master (the values that do not vary)")
    system.add_argument("--strategy", type=int, choices=range(5), action=Once, default=None, metavar="N",
                        help="default 4 (with --ssp: the file's)")
    system.add_argument("--ssp", type=Path, action=Once, metavar="FILE", help="take the system from an SSP file")
    system.add_argument("--start-values", nargs="+", action="extend", metavar="NAME VALUE", default=[],
                        help="fixed start values, e.g. controller.k 110 (a bare name one instance has: Qm 12)")
    system.add_argument("--plant-fmu", type=Path, action=Once, default=PLANT_FMU)
    system.add_argument("--controller-fmu", type=Path, action=Once, default=CONTROLLER_FMU)
    system.add_argument("--fmi3", action="store_true", help="the FMI 3.0 editions of both FMUs (dist/fmi3/)")
    system.add_argument("--plant-me", action="store_true",
                        help="the plant through Model Exchange, integrated by the master (the FMI 3.0 plant)")
    system.add_argument("--controller-me", action="store_true",
                        help="the controller through Model Exchange (the FMI 3.0 controller)")
    add_master_arguments(system)
    system.add_argument("--latency-input", action=Once, default="controller.Fc",
                        help="the input whose connection the latency delays (default controller.Fc)")
    add_run_arguments(parser, DEFAULT_OUTPUT)
    bench = parser.add_argument_group("benchmark")
    bench.add_argument("--bench", action="store_true",
                       help="measure throughput on the 4-step scenario against a bare FMU2Slave loop and exit")
    bench.add_argument("--bench-scenarios", type=positive_int, default=200,
                       help="scenarios per measurement (default 200)")
    parser.set_defaults(func=run_sweep_cli)


def _variables(source) -> dict:
    from harness.cosim.system_cli import model_variables

    return model_variables(source.system({}, None))


def chosen_fmus(args):
    """The plant and controller FMUs of the built-in system (--plant-fmu / --controller-fmu default to the FMI
    2.0 FMUs, which --fmi3, --plant-me, --controller-me replace by the FMI 3.0 editions)."""
    return edition_fmus(None if args.plant_fmu == PLANT_FMU else args.plant_fmu,
                        None if args.controller_fmu == CONTROLLER_FMU else args.controller_fmu,
                        args.fmi3, args.plant_me, args.controller_me)


def build(args):
    """The source, settings and scenario values the arguments describe (SweepSpecError if they are bad)."""
    from harness.cosim.master import settable
    from harness.cosim.system_cli import SpecError, qualify

    given = parse_start_values(args.start_values)
    if args.ssp is not None:
        from harness.cosim.ssp import load_ssp

        if args.plant_fmu != PLANT_FMU or args.controller_fmu != CONTROLLER_FMU:
            raise SweepSpecError("--plant-fmu and --controller-fmu do not apply with --ssp")
        if args.fmi3 or args.plant_me or args.controller_me:
            raise SweepSpecError("--fmi3, --plant-me and --controller-me do not apply with --ssp (an SSP component's "
                                 "implementation attribute says ModelExchange)")
        args._scratch = tempfile.TemporaryDirectory(prefix="sweep-ssp-")  # the extracted FMUs, for the workers
        loaded = load_ssp(args.ssp, args._scratch.name).system

        def make(values):
            return ApproachAndTouchSystemSource(loaded, values, label=str(args.ssp), strategy=args.strategy)
    else:
        plant, controller = chosen_fmus(args)

        def make(values):
            return ApproachAndTouchSource(4 if args.strategy is None else args.strategy, values, str(plant),
                                          str(controller), MODEL_EXCHANGE if args.plant_me else None,
                                          MODEL_EXCHANGE if args.controller_me else None)
    source = make({})
    variables = _variables(source)
    try:
        start_values = {qualify(name, variables, "--start-values", settable, "settable variable"): value
                        for name, value in given.items()}
    except SpecError as error:
        raise SweepSpecError(str(error)) from None
    if start_values:
        source = make(start_values)
    times = {name: getattr(args, name) if getattr(args, name) is not None else DEFAULTS[name] for name in DEFAULTS}
    if not times["stop_time"] > times["start_time"]:
        raise SweepSpecError(f"--stop-time {times['stop_time']!r} must be after --start-time {times['start_time']!r}")
    settings = Settings(times["start_time"], times["stop_time"], times["step"], args.tolerance, not args.fixed_step,
                        args.latency, args.latency_input)
    values = scenario_list(args, source, settings, settable_name(variables, "--vary"))
    return source, settings, values, variables


def run_sweep_cli(args, parser) -> int:
    if args.bench:
        from harness.sweep_bench import run_bench

        return run_bench(args.bench_scenarios, args.context)

    def prepare():
        try:
            source, settings, values, variables = build(args)
        except (SweepSpecError, ArchiveError, argparse.ArgumentTypeError, ValueError) as error:
            parser.error(str(error))
        from harness.cosim.connections import unit_of
        from harness.outcomes import contact_outcomes
        from harness.sweep_report import draw_map, summary

        units = {f"{instance}.{name}": unit_of(v) for instance, declared in variables.items()
                 for name, v in declared.items()}
        strategy = "" if any("strategy" in v for v in values[:1]) else \
            f", strategy {4 if args.strategy is None else args.strategy}" if args.ssp is None else ""
        title = args.title if args.title is not None else default_title(f"approach and touch{strategy}",
                                                                        len(values), settings)
        return (source, settings, values, contact_outcomes,
                lambda result, path: draw_map(result, path, title, units, settings.stop_time), summary)

    plant, controller = chosen_fmus(args)
    inputs = [(args.ssp, "--ssp")] if args.ssp is not None else [(plant, "--plant-fmu"),
                                                                (controller, "--controller-fmu")]
    try:
        return run_sweep(args, parser, prepare, inputs)
    finally:
        scratch = getattr(args, "_scratch", None)
        if scratch is not None:
            scratch.cleanup()

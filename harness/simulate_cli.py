"""``python -m harness simulate``: co-simulate the approach-and-touch system with the event-locating master."""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import warnings
from pathlib import Path

from fmpy.util import write_csv

from harness.cli_util import parse_start_values
from harness.master import Master, MasterError
from harness.scenario import CONTROLLER_FMU, PLANT_FMU, approach_and_touch_system
from harness.ssp import ssp_system

DEFAULT_OUTPUT = Path("results") / "approach_and_touch.csv"


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"{text!r}: must be a finite number > 0")
    return value


def register_cli(subparsers) -> None:
    parser = subparsers.add_parser(
        "simulate", help="co-simulate plant and controller FMUs, locating contact and switching events",
        description=__doc__)
    parser.add_argument("--strategy", type=int, choices=range(5), default=None, metavar="N",
                        help="0: constant Fd from the start (Fig. 2); 1-4: the paper's strategies (default 4; "
                             "with --ssp: the file's, and N replaces it, plant.v_start following the design)")
    parser.add_argument("--ssp", type=Path, metavar="FILE",
                        help="take the system (FMUs, connections, parameter values, events) from an SSP file, "
                             "e.g. dist/ApproachAndTouch.ssp; --start-values apply on top of the file's values")
    parser.add_argument("--start-values", nargs="+", metavar="NAME VALUE", default=[],
                        help="e.g. plant.k 120 controller.Qm 12 (instance.variable pairs)")
    parser.add_argument("--start-time", type=float, default=0.0, help="default 0 s")
    parser.add_argument("--stop-time", type=float, default=1.0, help="default 1 s")
    parser.add_argument("--step", type=_positive_float, default=1e-2, help="communication step h (default 0.01 s)")
    parser.add_argument("--tolerance", type=_positive_float, default=1e-10,
                        help="event-time tolerance (default 1e-10 s)")
    parser.add_argument("--fixed-step", action="store_true", help="no event location: a plain fixed-step master")
    parser.add_argument("--plant-fmu", type=Path, default=PLANT_FMU, help="swap in another plant FMU")
    parser.add_argument("--controller-fmu", type=Path, default=CONTROLLER_FMU, help="swap in another controller FMU")
    parser.add_argument("--output", type=Path, default=DEFAULT_OUTPUT, help=f"CSV (default {DEFAULT_OUTPUT})")
    parser.add_argument("--stats-json", type=Path, help="write run statistics and located events as JSON")
    parser.add_argument("--plot", type=Path, help="write the figure (default: the CSV's name with .png)")
    parser.add_argument("--no-plot", action="store_true", help="write no figure")
    parser.set_defaults(func=run_simulate_cli)


def run_simulate_cli(args, parser) -> int:
    if not args.stop_time > args.start_time:
        parser.error(f"--stop-time {args.stop_time!r} must be after --start-time {args.start_time!r}")
    try:
        start_values = parse_start_values(args.start_values)
        if args.ssp is not None:
            if args.plant_fmu != PLANT_FMU or args.controller_fmu != CONTROLLER_FMU:
                raise ValueError("--plant-fmu and --controller-fmu do not apply with --ssp: the FMUs come from "
                                 "the SSP file")
            # the FMUs extracted from the SSP live until this function returns (the CLI skips atexit)
            scratch = tempfile.TemporaryDirectory(prefix="ssp-")  # removed when collected
            system = ssp_system(args.ssp, start_values, args.strategy, extract_to=scratch.name)
        else:
            system = approach_and_touch_system(4 if args.strategy is None else args.strategy, start_values,
                                               args.plant_fmu, args.controller_fmu)
    except (argparse.ArgumentTypeError, ValueError) as error:
        parser.error(str(error))
    strategy = next((int(i.start_values["strategy"]) for i in system.instances
                     if i.name == "controller" and "strategy" in i.start_values), args.strategy)
    master = Master(system, step=args.step, tolerance=args.tolerance, fixed_step=args.fixed_step)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            result = master.simulate(args.start_time, args.stop_time)
        except MasterError as error:
            print(f"error: {error}", file=sys.stderr)
            if error.result is not None and len(error.result.values):
                partial = args.output.with_name(args.output.stem + ".incomplete.csv")
                partial.parent.mkdir(parents=True, exist_ok=True)
                write_csv(str(partial), error.result.values)
                print(f"the results recorded until the failure (t = {error.result.values['time'][-1]!r} s) "
                      f"are in {partial} (incomplete)", file=sys.stderr)
            return 1
    for warning in caught:
        print(f"warning: {warning.message}", file=sys.stderr)
    for message in result.messages:
        if message.status > 0:
            print(f"FMU log: {message}", file=sys.stderr)

    args.output.parent.mkdir(parents=True, exist_ok=True)
    write_csv(str(args.output), result.values)
    stats = result.statistics
    print(f"wrote {args.output} ({len(result.values)} rows, {args.start_time} to {args.stop_time} s, "
          f"h = {args.step} s, {'fixed step' if args.fixed_step else 'event location'})")
    values = result.values
    print(f"  impacts: {values['plant.impacts'][-1]}; final x2 = {values['plant.x2'][-1]:.10g} m, "
          f"Fc = {values['plant.Fc'][-1]:.10g} N, v = {values['plant.v'][-1]:.3g} m/s")
    print(f"  doStep calls: {stats.do_step_calls}; rollbacks: {stats.rollbacks}")
    for event in stats.events:
        what = {1: "rising", -1: "falling", 0: "switch"}[event.direction]
        print(f"  {event.kind} event at t = {event.time:.12f} s: {event.indicator} ({what})")
    if args.stats_json:
        args.stats_json.parent.mkdir(parents=True, exist_ok=True)
        args.stats_json.write_text(json.dumps({**stats.as_dict(), "parameters": result.parameters}, indent=2))
        print(f"wrote {args.stats_json}")
    if not args.no_plot:
        from harness.plots import plot_approach_and_touch

        figure = args.plot or args.output.with_suffix(".png")
        mode = "fixed step" if args.fixed_step else "event location"
        title = f"strategy {strategy}, h = {args.step} s, {mode}"
        print(f"wrote {plot_approach_and_touch(result, figure, title, fixed_step=args.fixed_step)}")
    return 0

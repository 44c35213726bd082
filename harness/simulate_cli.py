"""``python -m harness simulate``: co-simulate the approach-and-touch system (or any other) with the master.

The system is the approach-and-touch one (the default; --strategy, --plant-fmu, --controller-fmu), the one in an
SSP file (--ssp), or any set of FMUs (--fmu [NAME=]PATH ... --connect SRC DST ...).  Events: --event,
--time-event, --event-hint (on top of an SSP's own).  FMPy's flag names --output-file, --step-size,
--output-interval, --output-variables and --fmi-logging are accepted.  The command is the generic one of
``harness.cosim.simulate_cli`` with the approach-and-touch system built in: its summary (impacts, the final
state) and its figure (the paper's layout) where the system has what they read."""

from __future__ import annotations

from pathlib import Path

from harness.cosim import simulate_cli
from harness.cosim.system import MODEL_EXCHANGE
from harness.cosim.system_cli import SpecError, missing_variables, names_used
from harness.scenario import approach_and_touch_system, edition_fmus

# What the summary reads, and what the figure (harness.plots.plot_approach_and_touch) reads: outputs of the
# result, and parameters after initialization.  Checked before the run.
SUMMARY_OUTPUTS = ("plant.impacts", "plant.x2", "plant.Fc", "plant.v")
FIGURE_OUTPUTS = ("plant.x1", "plant.x2", "plant.v", "plant.gap", "plant.in_contact", "plant.Fc", "controller.Q")
FIGURE_PARAMETERS = ("plant.m", "plant.k", "plant.c", "plant.delta")


class ApproachAndTouch(simulate_cli.Application):
    default_output = Path("results") / "approach_and_touch.csv"
    summary_applies_to_every_event = True

    def add_arguments(self, parser) -> None:
        parser.add_argument("--strategy", type=int, choices=range(5), default=None, metavar="N",
                            help="0: constant Fd from the start (Fig. 2); 1-4: the paper's strategies (default 4; "
                                 "with --ssp: the file's, and N replaces it, plant.v_start following the design)")
        parser.add_argument("--plant-fmu", type=Path, default=None, help="swap in another plant FMU")
        parser.add_argument("--controller-fmu", type=Path, default=None, help="swap in another controller FMU")
        parser.add_argument("--fmi3", action="store_true",
                            help="the FMI 3.0 editions of both FMUs (dist/fmi3/), through Co-Simulation unless "
                                 "--plant-me or --controller-me")
        parser.add_argument("--plant-me", action="store_true",
                            help="the plant through Model Exchange, integrated by the master (the FMI 3.0 plant "
                                 "unless --plant-fmu): its contact and lift-off located by the integrator")
        parser.add_argument("--controller-me", action="store_true",
                            help="the controller through Model Exchange (the FMI 3.0 controller unless "
                                 "--controller-fmu): its switches as time events")

    def check_options(self, args, form: str) -> None:
        editions = [name for name, given in (("--fmi3", args.fmi3), ("--plant-me", args.plant_me),
                                             ("--controller-me", args.controller_me)) if given]
        if editions:
            raise SpecError(f"{' and '.join(editions)} apply to the built-in approach-and-touch system only; with "
                            f"--{form} choose the FMUs yourself (and --model-exchange NAME)")
        if args.plant_fmu is not None or args.controller_fmu is not None:
            raise SpecError("--plant-fmu and --controller-fmu do not apply with --fmu: name every FMU with --fmu"
                            if form == "fmu" else
                            "--plant-fmu and --controller-fmu do not apply with --ssp: the FMUs come from the SSP file")
        if form == "fmu" and args.strategy is not None:
            raise SpecError("--strategy applies to the approach-and-touch system only; with --fmu set "
                            "controller.strategy in --start-values")

    def default_system(self, args, start_values: dict):
        plant, controller = edition_fmus(args.plant_fmu, args.controller_fmu, args.fmi3, args.plant_me,
                                         args.controller_me)
        return approach_and_touch_system(4 if args.strategy is None else args.strategy, start_values, plant,
                                         controller, MODEL_EXCHANGE if args.plant_me else None,
                                         MODEL_EXCHANGE if args.controller_me else None)

    def ssp_system(self, args, loaded, start_values):
        from harness.scenario_ssp import with_strategy

        return with_strategy(loaded, start_values, args.strategy)

    def check_default_system(self, args, system, variables, start_values) -> None:
        missing = [name for name in missing_variables(variables, names_used(system)) if name not in start_values]
        if missing:
            raise SpecError(
                "the approach-and-touch scenario connects, watches and sets variables that the FMUs do not declare: "
                f"{', '.join(missing)} (plant: {system.instances[0].fmu}, controller: {system.instances[1].fmu}); "
                "give FMUs "
                "that have them, or describe your system with --fmu ... --connect ...")

    def own_outputs_missing(self, variables, outputs) -> list[str]:
        lacking = [name for name in dict.fromkeys([*SUMMARY_OUTPUTS, *FIGURE_OUTPUTS]) if name not in outputs]
        return lacking + missing_variables(variables, FIGURE_PARAMETERS)

    def summary(self, values) -> list[str]:
        return [f"impacts: {values['plant.impacts'][-1]}; final x2 = {values['plant.x2'][-1]:.10g} m, "
                f"Fc = {values['plant.Fc'][-1]:.10g} N, v = {values['plant.v'][-1]:.3g} m/s"]

    def figure(self, args, result, system, path, mode) -> Path:
        from harness.plots import plot_approach_and_touch

        strategy = next((int(i.start_values["strategy"]) for i in system.instances
                         if i.name == "controller" and "strategy" in i.start_values), args.strategy)
        from harness.cosim.results_io import interface_labels

        forms = ", ".join(f"{name} {label}" for name, label in interface_labels(system).items())
        title = f"strategy {strategy}, h = {args.step} s, {mode}; {forms}"
        return plot_approach_and_touch(result, path, title, fixed_step=args.fixed_step)


def register_cli(subparsers) -> None:
    simulate_cli.register_cli(subparsers, ApproachAndTouch(), __doc__,
                              "co-simulate FMUs (by default the plant and the controller), locating state and time "
                              "events")

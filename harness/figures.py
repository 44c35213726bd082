"""``python -m harness figures``: the paper's Figs. 2-6 co-simulated, with the reference traces overlaid,
and Table 1 as Markdown."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from harness import reference
from harness.cosim.master import Master
from harness.cosim.outputs import OutputPathError, add_mkdir_option, check_output_folder, write_text
from harness.design import design_table
from harness.plots import plot_approach_and_touch
from harness.scenario import approach_and_touch_system

STEP = 1e-3
FIG2_STOP = 8.0  # [s] the block settles (the stored reference trace stops at 3 s)
PAPER_PARAMETERS = r"$m$ = 1 kg, $k$ = 100 N/m, $c$ = 2 Ns/m"
CAPTIONS = {  # the paper's captions, with the values of harness.design where the paper prints numbers
    "fig2": "Fig. 2. Simulation results for constant driving force, " + PAPER_PARAMETERS
            + r", $Q(t) \equiv F_d$ = 5 N, $\delta$ = 0.2 m",
    "fig3": "Fig. 3. Control strategy with one step",
    "fig4": "Fig. 4. Control strategy with two steps",
    "fig5": "Fig. 5. Control strategy with three steps",
    "fig6": "Fig. 6. Control strategy with four steps",
}


def caption(name: str) -> str:
    """The paper's caption for Figs. 3-6: parameters, then the design's times and v_a in the paper's order
    (Fig. 6: t1, tc, t2, t3, v_a), to 4 decimals (the paper prints 3, not always rounded)."""
    if name == "fig2":
        return CAPTIONS[name]
    plan = design_table()[int(name[-1]) - 3]
    times = [(r"$t_1$", plan.t1), (r"$t_c$", plan.t_graze), (r"$t_2$", plan.t2), (r"$t_3$", plan.t3)]
    values = ", ".join(f"{label} = {value:.4f} s" for label, value in times if value is not None)
    return (f"{CAPTIONS[name]}, {PAPER_PARAMETERS}, $F_d$ = 5 N, $x_{{2,d}}$ = -0.05 m, $\\delta$ = 0.1 m,\n"
            f"{values}, $v_a$ = {plan.v_approach:.4f} m/s")


def reference_with_rate(name: str, stop_time: float | None = None) -> np.ndarray:
    """The reference trace (to ``stop_time``, default the stored one's) at 1e-4 s with dx2/dt added (-v in
    contact, -(k/c) x2 apart) for the phase portrait."""
    parameters = reference.scenario_metadata(name)["parameters"]
    trajectory = reference.scenario_trajectory(name)
    if stop_time is not None and stop_time > trajectory.phases[-1].t1:
        meta = reference.scenario_metadata(name)
        start = meta["initial"]
        schedule = meta["schedule"]
        trajectory = reference.simulate(trajectory.plant, start["x1"], start["x2"], start["v"],
                                        schedule["levels"], schedule["switch_times"], stop_time)
    end = trajectory.phases[-1].t1
    trace = trajectory.sample(np.linspace(0.0, end, round(end / 1e-4) + 1))
    gap = parameters["delta"] - trace["x1"] - trace["x2"]
    in_contact = (trace["Fc"] > 0) | (np.abs(gap) <= 1e-12)
    rate = np.where(in_contact, -trace["v"], -(parameters["k"] / parameters["c"]) * trace["x2"])
    names = list(trace.dtype.names) + ["x2_rate"]
    out = np.zeros(len(trace), dtype=[(n, np.float64) for n in names])
    for n in trace.dtype.names:
        out[n] = trace[n]
    out["x2_rate"] = rate
    return out


def table_markdown() -> str:
    rows = ["| steps | v_a [m/s] | t1 [s] | t2 [s] | t3 [s] | tc [s] |", "|---|---|---|---|---|---|"]

    def cell(value):
        return "–" if value is None else f"{value:.5f}"

    for d in design_table():
        rows.append(f"| {d.strategy} | {d.v_approach:.5f} | {cell(d.t1)} | {cell(d.t2)} | {cell(d.t3)} | "
                    f"{cell(d.t_graze)} |")
    return "\n".join(rows) + "\n"


def write_figures(outdir: Path, names: list[str] | None = None) -> list[Path]:
    outdir.mkdir(parents=True, exist_ok=True)
    written = []
    for name in names or reference.SCENARIOS:
        strategy = reference.SCENARIOS.index(name)
        start_values = {"plant.delta": 0.2} if name == "fig2" else {}
        stop = FIG2_STOP if name == "fig2" else reference.scenario_metadata(name)["stop_time"]
        result = Master(approach_and_touch_system(strategy, start_values), step=STEP).simulate(0.0, stop)
        marks, graze = {}, None
        if name == "fig6":
            graze = design_table()[3].t_graze
            marks = {r"$t_c$ (graze)": graze}
        title = (f"{caption(name)}\nco-simulated with event location at h = {STEP:g} s (solid) and the "
                 "paper's closed form (dashed)" + ("; t from contact" if name != "fig2" else ""))
        written.append(plot_approach_and_touch(result, outdir / f"{name}.png", title,
                                               reference=reference_with_rate(name, stop),
                                               time_from_contact=name != "fig2", marks=marks, graze=graze))
    table = outdir / "table1.md"
    write_text(table, table_markdown())
    written.append(table)
    return written


def register_cli(subparsers) -> None:
    parser = subparsers.add_parser("figures", help="write the paper's Figs. 2-6 (PNG) and Table 1 (Markdown)",
                                   description=__doc__)
    parser.add_argument("--outdir", type=Path, default=DEFAULT_FOLDER, help="output folder (default figures/)")
    add_mkdir_option(parser)
    parser.set_defaults(func=run_figures_cli)


DEFAULT_FOLDER = Path("figures")


def run_figures_cli(args, parser) -> int:
    try:
        check_output_folder(args.outdir, "--outdir", mkdir=args.mkdir or args.outdir == DEFAULT_FOLDER)
    except OutputPathError as error:
        parser.error(str(error))
    for path in write_figures(args.outdir):
        print(f"wrote {path}")
    return 0

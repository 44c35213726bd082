"""``python -m harness figures``: the paper's Figs. 2-6 co-simulated, with the reference traces overlaid,
and Table 1 as Markdown."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from harness import reference
from harness.design import design_table
from harness.master import Master
from harness.outputs import write_text
from harness.plots import plot_approach_and_touch
from harness.scenario import approach_and_touch_system

FIGURES = {  # reference scenario: (strategy, start values, title)
    "fig2": (0, {"plant.delta": 0.2}, "Fig. 2: constant force Q = Fd = 5 N, delta = 0.2 m (bouncing)"),
    "fig3": (1, {}, "Fig. 3: one step"),
    "fig4": (2, {}, "Fig. 4: two steps"),
    "fig5": (3, {}, "Fig. 5: three steps"),
    "fig6": (4, {}, "Fig. 6: four steps (grazing)"),
}
STEP = 1e-3


def reference_with_rate(name: str) -> np.ndarray:
    """The reference trace with dx2/dt added (-v in contact, -(k/c) x2 apart) for the phase portrait."""
    trace = reference.scenario_trace(name)
    parameters = reference.scenario_metadata(name)["parameters"]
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


def write_figures(outdir: Path) -> list[Path]:
    outdir.mkdir(parents=True, exist_ok=True)
    written = []
    for name, (strategy, start_values, title) in FIGURES.items():
        stop = reference.scenario_metadata(name)["stop_time"]
        result = Master(approach_and_touch_system(strategy, start_values), step=STEP).simulate(0.0, stop)
        written.append(plot_approach_and_touch(result, outdir / f"{name}.png",
                                               f"{title}; co-simulation (solid), reference (dashed)",
                                               reference=reference_with_rate(name)))
    table = outdir / "table1.md"
    write_text(table, table_markdown())
    written.append(table)
    return written


def register_cli(subparsers) -> None:
    parser = subparsers.add_parser("figures", help="write the paper's Figs. 2-6 (PNG) and Table 1 (Markdown)",
                                   description=__doc__)
    parser.add_argument("--outdir", type=Path, default=Path("figures"), help="output folder (default figures/)")
    parser.set_defaults(func=run_figures_cli)


def run_figures_cli(args, parser) -> int:
    for path in write_figures(args.outdir):
        print(f"wrote {path}")
    return 0

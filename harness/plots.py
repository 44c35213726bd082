"""Figures in the layout of the paper's Figs. 2-6: phase portrait on the left, time histories on the right."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from harness.outputs import save_figure  # noqa: E402


def bumper_rate(values: np.ndarray, k: float, c: float) -> np.ndarray:
    """dx2/dt: -v in contact; the massless bumper's relaxation -(k/c) x2 apart (0 with c = 0)."""
    apart = -(k / c) * values["plant.x2"] if c > 0 else np.zeros(len(values))
    return np.where(values["plant.in_contact"], -values["plant.v"], apart)


def plot_approach_and_touch(result, path: Path | str, title: str = "", reference: np.ndarray | None = None) -> Path:
    """``result``: a master SimulationResult of the approach-and-touch system; ``reference``: an optional
    trace with columns time, x2, Fc, Q (and x2_rate for the phase portrait) drawn dashed on top."""
    values = result.values
    k = result.parameters.get("plant.k", 100.0)
    c = result.parameters.get("plant.c", 2.0)
    Fd = result.parameters.get("controller.Fd", 5.0)
    time = values["time"]

    figure = plt.figure(figsize=(12, 6.5), layout="constrained")
    grid = figure.add_gridspec(3, 2, width_ratios=[1, 1.4])
    phase = figure.add_subplot(grid[:, 0])
    phase.plot(values["plant.x2"], bumper_rate(values, k, c), lw=1.2, label="co-simulation")
    phase.plot([-Fd / k], [0.0], "k*", ms=10, label=r"desired rest $x_{2,d} = -F_d/k$")
    if reference is not None and "x2_rate" in (reference.dtype.names or ()):
        phase.plot(reference["x2"], reference["x2_rate"], "--", lw=1, label="reference")
    phase.set_xlabel(r"$x_2$ [m]")
    phase.set_ylabel(r"$\dot x_2$ [m/s]")
    phase.set_title("phase portrait")
    phase.grid(alpha=0.3)
    phase.legend(loc="best", fontsize=8)

    panels = [("plant.x2", r"$x_2$ [m]", "x2"), ("plant.Fc", r"$F_c$ [N]", "Fc"), ("controller.Q", r"$Q$ [N]", "Q")]
    axes = []
    for row, (column, label, ref_column) in enumerate(panels):
        axis = figure.add_subplot(grid[row, 1], sharex=axes[0] if axes else None)
        axis.plot(time, values[column], lw=1.2, drawstyle="steps-post" if column == "controller.Q" else "default")
        if reference is not None and ref_column in (reference.dtype.names or ()):
            axis.plot(reference["time"], reference[ref_column], "--", lw=1)
        axis.set_ylabel(label)
        axis.grid(alpha=0.3)
        for event in result.statistics.events:
            axis.axvline(event.time, color="tab:red" if event.kind == "state" else "tab:green", lw=0.6, alpha=0.6)
        axes.append(axis)
    axes[0].axhline(-Fd / k, color="k", lw=0.6, ls=":")
    axes[1].axhline(Fd, color="k", lw=0.6, ls=":")
    axes[-1].set_xlabel("time [s]  (red: state events, green: time events)")
    figure.suptitle(title or "approach and touch")
    try:
        return save_figure(figure, Path(path), dpi=110)
    finally:
        plt.close(figure)

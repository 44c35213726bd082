"""A generic figure of any co-simulation result: chosen outputs against time, with the events marked."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from harness.cosim.outputs import save_figure  # noqa: E402

STATE_COLOR, TIME_COLOR = "tab:red", "tab:green"

MAX_PANELS = 8  # more chosen outputs than this share one panel


def axis_label(name: str, unit: str | None) -> str:
    """An axis label: the name and, where declared, its unit in brackets."""
    return f"{name} [{unit}]" if unit else name


def plot_outputs(values: np.ndarray, names: list[str], events, path: Path | str, title: str = "",
                 *, fixed_step: bool = False, units: dict | None = None, integers=frozenset()) -> Path:
    """``draw_outputs``, written to ``path``."""
    figure = draw_outputs(values, names, events, title, fixed_step=fixed_step, units=units, integers=integers)
    try:
        return save_figure(figure, Path(path), dpi=110)
    finally:
        plt.close(figure)


def draw_outputs(values: np.ndarray, names: list[str], events, title: str = "", *, fixed_step: bool = False,
                 units: dict | None = None, integers=frozenset()):
    """Any system: each of ``names`` (columns of ``values``) against time, one panel each (up to
    ``MAX_PANELS``; more share one), with the state and time events (``LocatedEvent``s) marked.  ``units``
    (column -> unit) labels the axes; the columns in ``integers`` (Integer, Enumeration) get whole-number
    ticks, as do Booleans.  Returns the figure."""
    from matplotlib.ticker import MaxNLocator

    units = units or {}
    time = values["time"]
    together = len(names) > MAX_PANELS
    count = 1 if together or not names else len(names)
    figure, axes = plt.subplots(count, 1, sharex=True, squeeze=False, figsize=(10, min(2.0 + 1.9 * count, 14)),
                                layout="constrained")
    axes = axes[:, 0]
    for position, name in enumerate(names):
        axis = axes[0 if together else position]
        column = values[name]
        stepped = column.dtype.kind in "biu"  # Integer, Enumeration and Boolean outputs are piecewise constant
        axis.plot(time, column.astype(float), lw=1.3, label=axis_label(name, units.get(name)),
                  drawstyle="steps-post" if stepped else "default")
        if not together:
            axis.set_ylabel(axis_label(name, units.get(name)))
    for axis, shown in ([(axes[0], names)] if together else zip(axes, [[n] for n in names])):
        if shown and all(values[n].dtype.kind in "biu" or n in integers for n in shown):
            axis.yaxis.set_major_locator(MaxNLocator(integer=True))
    state_label = "crossing seen at a communication point" if fixed_step else "state event (located)"
    marked = set()
    for axis in axes:
        axis.grid(alpha=0.3)
        for event in events:
            color = TIME_COLOR if event.kind == "time" else STATE_COLOR
            label = "time event" if event.kind == "time" else state_label
            axis.axvline(event.time, color=color, lw=0.7, alpha=0.8, label=None if label in marked else label)
            marked.add(label)
        if together or axis is axes[0]:
            axis.legend(loc="best", fontsize=8)
    axes[-1].set_xlabel(r"$t$ [s]")
    figure.suptitle(title or "co-simulation")
    return figure

"""Maps of a sweep's table (``harness.cosim.sweep.SweepResult``), for any system: each chosen outcome against what
was varied, with units from the FMUs' model descriptions; and the pieces an application's own maps are made of
(axes with units, grids, discrete colours for counts, regions whose edges lie on the grid)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

OPTION_UNITS = {"step": "s", "tolerance": "s", "latency": "s"}  # the master options that have a unit
MAX_PANELS = 4  # outcomes drawn one panel each, at most
MAX_GROUPS = 6  # a varied name with at most this many values is drawn as one line per value
# one colour per count 0, 1, 2, 3, 4 and for 5 and more (white: none, blue: one, then warmer)
COUNT_PALETTE = ["#ffffff", "#2c7fb8", "#fdae61", "#d7191c", "#7b3294", "#404040"]


def varied_names(result) -> list[str]:
    """The varied names that are not the relative companions of another."""
    return [n for n in result.varied if not n.endswith(" (rel)")]


def axis_of(result, name: str, units: dict | None = None) -> tuple[str, np.ndarray]:
    """An axis label with its unit, and its values: a relative change in % where the name was varied so."""
    rel = f"{name} (rel)"
    unit = (units or {}).get(name) or OPTION_UNITS.get(name)
    if rel in result.columns:
        changes, values = result.column(rel), result.column(name).astype(float)
        nominal = values[0] / (1.0 + changes[0]) if len(values) and changes[0] != -1.0 else math.nan
        around = f" from {nominal:.6g}{f' {unit}' if unit else ''}" if math.isfinite(nominal) else ""
        return f"{name} change{around} [%]", 100.0 * changes
    return (f"{name} [{unit}]" if unit else name), result.column(name).astype(float)


def grid(x: np.ndarray, y: np.ndarray, z: np.ndarray):
    """The distinct x and y values and z on that grid (NaN where no scenario is)."""
    xs, ys = np.unique(x), np.unique(y)
    values = np.full((len(ys), len(xs)), np.nan)
    values[np.searchsorted(ys, y), np.searchsorted(xs, x)] = z
    return xs, ys, values


def worst_of_corners(values: np.ndarray) -> np.ndarray:
    """Each cell between four neighbouring grid points: the largest of its corners (NaN if one is NaN).  Drawn
    with the grid points as the cells' edges, a region's boundary lies on grid lines, and a cell counts as good
    only where every scenario around it is."""
    return np.maximum(np.maximum(values[:-1, :-1], values[1:, :-1]), np.maximum(values[:-1, 1:], values[1:, 1:]))


def worst_of_neighbours(values: np.ndarray) -> np.ndarray:
    """``worst_of_corners`` along one axis: each interval between two grid points, the larger of its ends."""
    return np.maximum(values[:-1], values[1:])


def count_colors(counts):
    """A colormap, norm and ticks for the counts that occur (e.g. impacts), one colour each: the colour bar
    shows only those."""
    import matplotlib.colors as colors

    counts = sorted({int(c) for c in counts if np.isfinite(c)}) or [0]
    cmap = colors.ListedColormap([COUNT_PALETTE[min(c, len(COUNT_PALETTE) - 1)] for c in counts]).with_extremes(
        bad="0.75")  # grey: a failed scenario
    edges = [counts[0] - 0.5, *((a + b) / 2 for a, b in zip(counts, counts[1:])), counts[-1] + 0.5]
    return cmap, colors.BoundaryNorm(edges, cmap.N), counts


def intervals(values: np.ndarray, good: np.ndarray) -> list[tuple[float, float]]:
    """The runs of consecutive (sorted) values where ``good`` holds, as (first, last)."""
    order = np.argsort(values, kind="stable")
    runs, start, last = [], None, None
    for v, g in zip(values[order], good[order]):
        if g and start is None:
            start = v
        if g:
            last = v
        if not g and start is not None:
            runs.append((start, last))
            start = None
    if start is not None:
        runs.append((start, last))
    return runs


def is_grid(result, names: list[str]) -> bool:
    distinct = [len(set(result.column(n).tolist())) for n in names]
    return math.prod(distinct) == len(result.rows)


def _label(name: str, units: dict) -> str:
    unit = units.get(name)
    return f"{name} [{unit}]" if unit else name


def draw_outcomes(result, outcomes: list[str], path: Path | str, title: str = "", units: dict | None = None,
                  integers=frozenset()) -> Path:
    """``outcomes_figure``, written to ``path``."""
    figure = outcomes_figure(result, outcomes, title, units, integers)  # (which chooses the Agg backend first)
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(figure)
    return path


def outcomes_figure(result, outcomes: list[str], title: str = "", units: dict | None = None, integers=frozenset()):
    """A sweep of any system: one varied name, each outcome (up to ``MAX_PANELS``) against it; two on a grid,
    a heatmap of the first outcome, one cell per scenario; otherwise a scatter of the first two varied names
    coloured by it.  ``units`` labels names and outcomes; ``integers`` (counts) get whole-number ticks and
    colours of the values that occur."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    units = units or {}
    names = [n for n in varied_names(result) if len(set(result.column(n).tolist())) > 1] or varied_names(result)[:1]
    shown = outcomes[:MAX_PANELS]
    few = [n for n in names if len(set(result.column(n).tolist())) <= MAX_GROUPS] if len(names) == 2 else []
    if len(names) == 1 or few:
        group = few[0] if few else None
        x_name = next(n for n in names if n != group)
        x_label, x = axis_of(result, x_name, units)
        groups = sorted(set(result.column(group).tolist())) if group else [None]
        figure, axes = plt.subplots(len(shown), 1, figsize=(7, 1.2 + 2.0 * len(shown)), sharex=True, squeeze=False,
                                    layout="constrained")
        for axis, outcome in zip(axes[:, 0], shown):
            for value in groups:
                rows = np.ones(len(x), bool) if group is None else result.column(group) == value
                order = np.argsort(x[rows])
                label = None if group is None else f"{_label(group, units).split(' [')[0]} = {value:g}" + (
                    f" {units[group]}" if units.get(group) else "")
                axis.plot(x[rows][order], result.column(outcome)[rows][order], marker="o", ms=3, lw=0.8, label=label)
            axis.set_title(_label(outcome, units), fontsize=9, loc="left")  # (names too long for a y label)
            axis.grid(alpha=0.3)
            if outcome in integers:
                axis.yaxis.set_major_locator(MaxNLocator(integer=True))
        if group is not None:
            axes[0, 0].legend(fontsize=8)
        axes[-1, 0].set_xlabel(x_label)
        figure.suptitle(title, fontsize=10)
    else:
        figure, axis = plt.subplots(figsize=(6.4, 5))
        outcome = shown[0]
        (x_label, x), (y_label, y) = axis_of(result, names[-1], units), axis_of(result, names[-2], units)
        z = result.column(outcome)
        discrete = outcome in integers
        cmap, norm, ticks = count_colors(z) if discrete else ("viridis", None, None)
        if len(names) == 2 and is_grid(result, names):
            xs, ys, values = grid(x, y, z)
            mesh = axis.pcolormesh(xs, ys, values, cmap=cmap, norm=norm, shading="nearest")
        else:
            mesh = axis.scatter(x, y, c=z, cmap=cmap, norm=norm, s=14, edgecolors="0.3", linewidths=0.3)
        axis.plot(x, y, ".", color="k", ms=1.5)  # the scenarios
        figure.colorbar(mesh, ax=axis, ticks=ticks, label=_label(outcome, units))
        axis.set_xlabel(x_label)
        axis.set_ylabel(y_label)
        axis.set_title(title, fontsize=10)
    return figure

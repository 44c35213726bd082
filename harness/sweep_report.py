"""What a user sees of an approach-and-touch sweep: maps of impacts and minimum contact force, and a summary."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from harness.cosim.cli_util import plural
from harness.cosim.sweep import SweepResult
from harness.cosim.sweep_map import (
    axis_of,
    count_colors,
    grid,
    intervals,
    is_grid,
    worst_of_corners,
    worst_of_neighbours,
)


def _axes(result: SweepResult) -> list[str]:
    """The varied names that are not the relative companions of another."""
    return [n for n in result.varied if not n.endswith(" (rel)")]


def _fmt(value) -> str:
    return f"{value:.6g}" if isinstance(value, float) else str(value)


def _center(result: SweepResult, name: str):
    """The middle of an axis: no relative change where it was varied so, else its middle value."""
    rel = f"{name} (rel)"
    values = sorted(set(result.column(name).tolist()))
    if rel in result.columns:
        changes = result.column(rel)
        at_zero = result.column(name)[np.abs(changes) < 1e-12]
        if len(at_zero):
            return at_zero[0]
    return values[len(values) // 2]


def _one_impact_region(result: SweepResult, names: list[str], ok: np.ndarray, single: np.ndarray) -> str:
    """Per value of a discrete axis (a few values, e.g. strategy) the share with one impact; along each
    numeric axis, with the other numeric axes at their middle, the intervals of one impact."""
    groups = [n for n in names if len(set(result.column(n).tolist())) <= 6 and len(names) > 1]
    numeric = [n for n in names if n not in groups and result.column(n).dtype != object]
    group = groups[0] if groups else None
    group_values = sorted(set(result.column(group).tolist())) if group else [None]
    parts = []
    for value in group_values:
        rows = ok.copy() if group is None else ok & (result.column(group) == value)
        head = "" if group is None else f"{group} = {_fmt(value)}: "
        if group is not None:
            head += f"{100.0 * single[rows].sum() / max(1, rows.sum()):.0f} %"
        along = []
        for name in numeric:
            line = rows.copy()
            for other in numeric:
                if other != name:
                    line &= result.column(other) == _center(result, other)
            if line.sum() < 2:
                continue
            runs = intervals(result.column(name)[line], single[line])
            where = "" if len(numeric) == 1 else " (others at their middle)"
            along.append(f"{name}{where} in " + (", ".join(f"[{_fmt(float(a))}, {_fmt(float(b))}]" for a, b in runs)
                                                 if runs else "no interval"))
        parts.append(head + ("; " if head and along else "") + "; ".join(along))
    return [p for p in parts if p]


def summary(result: SweepResult) -> str:
    """A few lines: how many scenarios, where one impact holds (one line per value of a discrete axis), the worst
    case and the largest margin."""
    names = _axes(result)
    status = result.column("status")
    ok = status == "ok"
    impacts = result.column("impacts")
    min_force = result.column("min_contact_force")
    n = len(result.rows)
    spans = []
    for name in names:
        values = result.column(name)
        if values.dtype == object:
            spans.append(f"{name} in {{{', '.join(sorted({_fmt(v) for v in values}))}}}")
        else:
            spans.append(f"{name} from {_fmt(float(np.nanmin(values)))} to {_fmt(float(np.nanmax(values)))}")
    text = [f"{n} scenarios ({', '.join(spans)}); {int(ok.sum())} ok, {int((~ok).sum())} failed"]
    if (~ok).any():
        first = next(row for row in result.rows if row["status"] != "ok")
        message = first["message"] or ""
        if "FMU log:" in message:  # the FMU's own first word on it says most
            message = message.split("FMU log:", 1)[1].split(" | ")[0].strip()
        text[-1] += f" (e.g. scenario {first['scenario']}: {message[:200]})"
    text[-1] += "."
    single = ok & (impacts == 1)
    share = 100.0 * single.sum() / max(1, ok.sum())
    text.append(f"One impact in {int(single.sum())} of {int(ok.sum())} ({share:.0f} %)")
    region = _one_impact_region(result, names, ok, single)
    if len(region) == 1:
        text[-1] += f": {region[0]}."
    else:
        text[-1] += ":" if region else "."
        text.extend(f"  {part}" for part in region)
    if ok.any():
        worst_impacts = np.where(ok, impacts, -1)
        tie_break = np.where(ok, -np.nan_to_num(min_force, nan=math.inf), -math.inf)
        worst = int(np.lexsort((tie_break, worst_impacts))[-1])
        row = result.rows[worst]
        where = ", ".join(f"{name} = {_fmt(row[name])}" for name in names)
        text.append(f"Worst case: {plural(row['impacts'], 'impact')}, {plural(row['lift_offs'], 'lift-off')}, "
                    f"minimum contact force {_fmt(row['min_contact_force'])} N at {where}.")
        best = int(np.nanargmax(np.where(single, min_force, -math.inf))) if single.any() else None
        if best is not None:
            row = result.rows[best]
            where = ", ".join(f"{name} = {_fmt(row[name])}" for name in names)
            text.append(f"Largest margin with one impact: minimum contact force {_fmt(row['min_contact_force'])} N "
                        f"at {where}.")
    return "\n".join(text)


FORCE_LEGEND = "contours: minimum contact force [N]"


def _heatmap(ax, result, rows, x_name, y_name, title, colors, units):
    """Impacts on the grid, each cell between four scenarios coloured by the most impacts of its corners (so the
    one-impact region's edges lie on grid lines, and every scenario around a blue cell touched once), the
    scenarios as dots, and contours of the minimum contact force."""
    cmap, norm, _ = colors
    x_label, x = axis_of(result, x_name, units)
    y_label, y = axis_of(result, y_name, units)
    xs, ys, impacts = grid(x[rows], y[rows], result.column("impacts")[rows])
    if len(xs) > 1 and len(ys) > 1:
        mesh = ax.pcolormesh(xs, ys, worst_of_corners(impacts), cmap=cmap, norm=norm, shading="flat")
    else:  # one row or column: no cells between grid points
        mesh = ax.pcolormesh(xs, ys, impacts, cmap=cmap, norm=norm, shading="nearest")
    ax.plot(x[rows], y[rows], ".", color="k", ms=1.5, alpha=0.6)
    _, _, force = grid(x[rows], y[rows], result.column("min_contact_force")[rows])
    if np.isfinite(force).sum() >= 4 and len(xs) > 1 and len(ys) > 1:
        from matplotlib.ticker import MaxNLocator

        lo, hi = float(np.nanmin(force)), float(np.nanmax(force))
        levels = [lv for lv in MaxNLocator(5).tick_values(lo, hi) if lo < lv < hi] if hi > lo else []
        if levels:
            lines = ax.contour(xs, ys, force, levels=levels, colors="k", linewidths=0.7)
            ax.clabel(lines, fmt="%g N", fontsize=7)
    ax.set_xlabel(x_label)
    ax.set_ylabel(y_label)
    ax.set_title(title, fontsize=9)
    return mesh


def _force_legend(fig) -> None:
    """One legend for the contour lines of every panel (they all mean the same)."""
    from matplotlib.lines import Line2D

    fig.legend(handles=[Line2D([], [], color="k", lw=0.7, label=FORCE_LEGEND)], loc="upper left", fontsize=8,
               frameon=False)


def force_at_stop_label(stop_time: float | None) -> str:
    """Fc at the end of the run minus Fd: with little damping (the paper's zeta = 0.1) the force is still settling
    at t = 1 s, so it is named for the instant, not as a steady-state error."""
    at = f"t = {stop_time:g} s, the stop time" if stop_time is not None else "the stop time"
    return f"Fc - Fd at {at} [N]: where the force is still settling, a transient (not a steady-state error)"


def draw_map(result: SweepResult, path: Path | str, title: str = "", units: dict | None = None,
             stop_time: float | None = None) -> Path:
    """``map_figure``, written to ``path``."""
    fig = map_figure(result, title, units, stop_time)  # (which chooses the Agg backend first)
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def map_figure(result: SweepResult, title: str = "", units: dict | None = None, stop_time: float | None = None):
    """1-D: impacts, minimum contact force and Fc - Fd at the stop time against the varied value.  2-D: a heatmap
    of impacts with contours of the minimum contact force (or one line per value when the first axis has a few
    values and the second many).  3-D: one heatmap per value of the first axis.  Samples: a scatter of the first
    two.  Axes with the units of ``units`` (name -> unit); the colours are those of the impact counts that
    occur; impacts change only at grid points (an interval or a cell between them shows the most impacts of
    its ends or corners)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [n for n in _axes(result) if len(set(result.column(n).tolist())) > 1] or _axes(result)[:1]
    impacts = result.column("impacts")
    force = result.column("min_contact_force")
    colors = count_colors(impacts)
    few = len(names) == 2 and len(set(result.column(names[0]).tolist())) <= 6
    if len(names) == 1 or few:
        groups = sorted(set(result.column(names[0]).tolist())) if few else [None]
        x_name = names[1] if few else names[0]
        x_label, x = axis_of(result, x_name, units)
        fig, (top, middle, bottom) = plt.subplots(3, 1, figsize=(7, 7), sharex=True, layout="constrained")
        at_stop = result.column("Fc_at_stop_minus_Fd")
        for number, group in enumerate(groups):
            rows = np.ones(len(x), bool) if group is None else result.column(names[0]) == group
            order = np.argsort(x[rows])
            label = None if group is None else f"{names[0]} = {_fmt(group)}"
            offset = 0.04 * (number - (len(groups) - 1) / 2)  # lines on the same count stay apart
            xs, counts = x[rows][order], impacts[rows][order]
            line, = top.plot(xs, counts + offset, "o", ms=3, label=label)
            if len(xs) > 1:  # between two grid points: the more impacts of the two
                top.stairs(worst_of_neighbours(counts) + offset, xs, baseline=None, color=line.get_color(), lw=1.0)
            middle.plot(xs, force[rows][order], marker=".", ms=3, label=label)
            bottom.plot(xs, at_stop[rows][order], marker=".", ms=3, label=label)
        # each panel's name above it, at the left (the last is too long for a y label)
        top.set_title("impacts" + (" (lines offset)" if few else "") + "; between grid points the more of the two",
                      fontsize=9, loc="left")
        top.set_yticks(colors[2])
        middle.set_title("minimum contact force [N]", fontsize=9, loc="left")
        middle.axhline(0.0, color="0.5", lw=0.6)
        bottom.set_title(force_at_stop_label(stop_time), fontsize=9, loc="left")
        bottom.axhline(0.0, color="0.5", lw=0.6)
        bottom.set_xlabel(x_label)
        bottom.ticklabel_format(axis="x", useOffset=False)
        if few:
            top.legend(fontsize=8)
        fig.suptitle(title, fontsize=10)
    elif len(names) == 2 and is_grid(result, names):
        fig, ax = plt.subplots(figsize=(6.4, 5))
        mesh = _heatmap(ax, result, np.ones(len(impacts), bool), names[1], names[0], title, colors, units)
        fig.colorbar(mesh, ax=ax, ticks=colors[2], label="impacts")
        _force_legend(fig)
    elif len(names) == 3 and is_grid(result, names):
        groups = sorted(set(result.column(names[0]).tolist()))
        columns = min(len(groups), 4)
        fig, axes = plt.subplots(math.ceil(len(groups) / columns), columns, figsize=(3.6 * columns, 3.6),
                                 squeeze=False, sharey=True)
        for number, (ax, group) in enumerate(zip(axes.flat, groups)):
            mesh = _heatmap(ax, result, result.column(names[0]) == group, names[2], names[1],
                            f"{names[0]} = {_fmt(group)}", colors, units)
            if number % columns:
                ax.set_ylabel("")
        fig.colorbar(mesh, ax=axes, ticks=colors[2], label="impacts")
        fig.suptitle(title, fontsize=10)
        _force_legend(fig)
    else:
        fig, ax = plt.subplots(figsize=(6.4, 5))
        x_label, x = axis_of(result, names[-1], units)
        y_label, y = axis_of(result, names[-2] if len(names) > 1 else names[-1], units)
        points = ax.scatter(x, y, c=impacts, cmap=colors[0], norm=colors[1], s=14, edgecolors="0.3", linewidths=0.3)
        fig.colorbar(points, ax=ax, ticks=colors[2], label="impacts")
        ax.set_xlabel(x_label)
        ax.set_ylabel(y_label)
        ax.set_title(title, fontsize=10)
    return fig

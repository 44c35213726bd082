"""What a user sees of an approach-and-touch sweep: maps of impacts and minimum contact force, and a summary."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from harness.cosim.sweep import SweepResult


def _axes(result: SweepResult) -> list[str]:
    """The varied names that are not the relative companions of another."""
    return [n for n in result.varied if not n.endswith(" (rel)")]


def _label(result: SweepResult, name: str) -> tuple[str, np.ndarray]:
    """An axis label and its values: a relative change in % where the name was varied relatively."""
    rel = f"{name} (rel)"
    if rel in result.columns:
        return f"{name} error [%]", 100.0 * result.column(rel)
    unit = {"step": " [s]", "tolerance": " [s]", "latency": " [s]"}.get(name, "")
    return name + unit, result.column(name).astype(float)


def _fmt(value) -> str:
    return f"{value:.6g}" if isinstance(value, float) else str(value)


def _intervals(values: np.ndarray, good: np.ndarray) -> list[tuple[float, float]]:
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
            runs = _intervals(result.column(name)[line], single[line])
            where = "" if len(numeric) == 1 else " (others at their middle)"
            along.append(f"{name}{where} in " + (", ".join(f"[{_fmt(float(a))}, {_fmt(float(b))}]" for a, b in runs)
                                                 if runs else "no interval"))
        parts.append(head + ("; " if head and along else "") + "; ".join(along))
    parts = [p for p in parts if p]
    return (": " + " | ".join(parts)) if parts else ""


def summary(result: SweepResult) -> str:
    """One paragraph: how many scenarios, where one impact holds, the worst case."""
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
    text[-1] += _one_impact_region(result, names, ok, single)
    text[-1] += "."
    if ok.any():
        worst_impacts = np.where(ok, impacts, -1)
        tie_break = np.where(ok, -np.nan_to_num(min_force, nan=math.inf), -math.inf)
        worst = int(np.lexsort((tie_break, worst_impacts))[-1])
        row = result.rows[worst]
        where = ", ".join(f"{name} = {_fmt(row[name])}" for name in names)
        text.append(f"Worst case: {row['impacts']} impacts, {row['lift_offs']} lift-offs, minimum contact force "
                    f"{_fmt(row['min_contact_force'])} N at {where}.")
        best = int(np.nanargmax(np.where(single, min_force, -math.inf))) if single.any() else None
        if best is not None:
            row = result.rows[best]
            where = ", ".join(f"{name} = {_fmt(row[name])}" for name in names)
            text.append(f"Largest margin with one impact: minimum contact force {_fmt(row['min_contact_force'])} N "
                        f"at {where}.")
    return " ".join(text)


def _grid(x: np.ndarray, y: np.ndarray, z: np.ndarray):
    xs, ys = np.unique(x), np.unique(y)
    grid = np.full((len(ys), len(xs)), np.nan)
    grid[np.searchsorted(ys, y), np.searchsorted(xs, x)] = z
    return xs, ys, grid


def _impact_colors(top: int):
    """One colour per impact count 0..top (white: none, blue: one, then warmer)."""
    import matplotlib.colors as colors

    palette = ["#ffffff", "#2c7fb8", "#fdae61", "#d7191c", "#7b3294", "#404040"]
    top = min(top, len(palette) - 1)
    cmap = colors.ListedColormap(palette[:top + 1])
    cmap.set_over(palette[-1])
    return cmap, colors.BoundaryNorm(np.arange(-0.5, top + 1.5), cmap.N)


def _heatmap(ax, result, rows, x_name, y_name, title):

    x_label, x = _label(result, x_name)
    y_label, y = _label(result, y_name)
    impacts = result.column("impacts")[rows]
    force = result.column("min_contact_force")[rows]
    xs, ys, grid = _grid(x[rows], y[rows], impacts)
    top = int(max(3, np.nanmax(grid) if np.isfinite(grid).any() else 3))
    cmap, norm = _impact_colors(top)
    mesh = ax.pcolormesh(xs, ys, grid, cmap=cmap, norm=norm, shading="nearest")
    _, _, fgrid = _grid(x[rows], y[rows], force)
    if np.isfinite(fgrid).sum() >= 4 and len(xs) > 1 and len(ys) > 1:
        from matplotlib.ticker import MaxNLocator

        lo, hi = float(np.nanmin(fgrid)), float(np.nanmax(fgrid))
        levels = [lv for lv in MaxNLocator(5).tick_values(lo, hi) if lo < lv < hi] if hi > lo else []
        if levels:
            lines = ax.contour(xs, ys, fgrid, levels=levels, colors="k", linewidths=0.7)
            ax.clabel(lines, fmt="%g N", fontsize=7)
    ax.set_xlabel(x_label)
    ax.set_ylabel(y_label)
    ax.set_title(title, fontsize=9)
    return mesh, top


def draw_map(result: SweepResult, path: Path | str, title: str = "") -> Path:
    """1-D: impacts and minimum contact force against the varied value.  2-D: a heatmap of impacts with
    contours of the minimum contact force (or one line per value when the first axis has a few values and
    the second many).  3-D: one heatmap per value of the first axis.  Samples: a scatter of the first two."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [n for n in _axes(result) if len(set(result.column(n).tolist())) > 1] or _axes(result)[:1]
    impacts = result.column("impacts")
    force = result.column("min_contact_force")
    few = len(names) == 2 and len(set(result.column(names[0]).tolist())) <= 6
    if len(names) == 1 or few:
        groups = sorted(set(result.column(names[0]).tolist())) if few else [None]
        x_name = names[1] if few else names[0]
        x_label, x = _label(result, x_name)
        fig, (top, middle, bottom) = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
        final_error = result.column("Fc_error")
        for number, group in enumerate(groups):
            rows = np.ones(len(x), bool) if group is None else result.column(names[0]) == group
            order = np.argsort(x[rows])
            label = None if group is None else f"{names[0]} = {_fmt(group)}"
            offset = 0.04 * (number - (len(groups) - 1) / 2)  # lines on the same count stay apart
            top.step(x[rows][order], impacts[rows][order] + offset, where="mid", label=label)
            middle.plot(x[rows][order], force[rows][order], marker=".", ms=3, label=label)
            bottom.plot(x[rows][order], final_error[rows][order], marker=".", ms=3, label=label)
        top.set_ylabel("impacts" + (" (lines offset)" if few else ""))
        top.yaxis.get_major_locator().set_params(integer=True)
        middle.set_ylabel("min contact force [N]")
        middle.axhline(0.0, color="0.5", lw=0.6)
        bottom.set_ylabel("final Fc - Fd [N]")
        bottom.axhline(0.0, color="0.5", lw=0.6)
        bottom.set_xlabel(x_label)
        bottom.ticklabel_format(axis="x", useOffset=False)
        if few:
            top.legend(fontsize=8)
        top.set_title(title, fontsize=10)
    elif len(names) == 2 and _is_grid(result, names):
        fig, ax = plt.subplots(figsize=(6.4, 5))
        mesh, top_count = _heatmap(ax, result, np.ones(len(impacts), bool), names[1], names[0], title)
        fig.colorbar(mesh, ax=ax, ticks=range(top_count + 1), label="impacts")
    elif len(names) == 3 and _is_grid(result, names):
        groups = sorted(set(result.column(names[0]).tolist()))
        columns = min(len(groups), 4)
        fig, axes = plt.subplots(math.ceil(len(groups) / columns), columns, figsize=(3.6 * columns, 3.4),
                                 squeeze=False, sharey=True)
        for ax, group in zip(axes.flat, groups):
            mesh, top_count = _heatmap(ax, result, result.column(names[0]) == group, names[2], names[1],
                                       f"{names[0]} = {_fmt(group)}")
        fig.colorbar(mesh, ax=axes, ticks=range(top_count + 1), label="impacts")
        fig.suptitle(title, fontsize=10)
    else:
        fig, ax = plt.subplots(figsize=(6.4, 5))
        x_label, x = _label(result, names[-1])
        y_label, y = _label(result, names[-2] if len(names) > 1 else names[-1])
        top_count = int(max(3, np.nanmax(impacts) if np.isfinite(impacts).any() else 3))
        cmap, norm = _impact_colors(top_count)
        points = ax.scatter(x, y, c=impacts, cmap=cmap, norm=norm, s=14, edgecolors="0.3", linewidths=0.3)
        fig.colorbar(points, ax=ax, ticks=range(top_count + 1), label="impacts")
        ax.set_xlabel(x_label)
        ax.set_ylabel(y_label)
        ax.set_title(title, fontsize=10)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def _is_grid(result: SweepResult, names: list[str]) -> bool:
    distinct = [len(set(result.column(n).tolist())) for n in names]
    return math.prod(distinct) == len(result.rows)

"""The approach-and-touch sweep's summary and maps (``harness.sweep_report``), on hand-made tables: readable lines,
words in the singular where there is one, maps titled, with units, a legend for the contours, colours of the
impact counts that occur only, regions whose edges lie on the grid, the force at the end named for the instant."""

from __future__ import annotations

import itertools

import numpy as np

from harness.cosim.sweep import ENGINE_COLUMNS, SweepResult
from harness.outcomes import contact_outcomes
from harness.sweep_report import FORCE_LEGEND, map_figure, summary


def table(points: list[dict], varied: list[str]) -> SweepResult:
    columns = {"scenario": int, **{name: float for name in varied}, **contact_outcomes.columns, **ENGINE_COLUMNS}
    rows = []
    for index, point in enumerate(points):
        impacts = point["impacts"]
        rows.append({"scenario": index, **point, "lift_offs": impacts - 1,
                     "min_contact_force": point.get("min_contact_force", 0.0 if impacts > 1 else 0.5),
                     "peak_contact_force": 9.0, "contact_time": 0.03, "settle_time": 0.8,
                     "x2_at_stop_minus_rest": 0.0, "Fc_at_stop_minus_Fd": 0.01, "do_steps": 200, "wall_time": 0.01,
                     "status": "ok", "message": ""})
    return SweepResult(columns, rows, varied, len(rows), 1.0)


def test_the_summary_is_a_few_readable_lines_in_the_right_number():
    result = table([{"plant.k": 99.9, "impacts": 1}, {"plant.k": 100.0, "impacts": 1},
                    {"plant.k": 100.1, "impacts": 2}], ["plant.k"])
    assert summary(result).splitlines() == [
        "3 scenarios (plant.k from 99.9 to 100.1); 3 ok, 0 failed.",
        "One impact in 2 of 3 (67 %): plant.k in [99.9, 100].",
        "Worst case: 2 impacts, 1 lift-off, minimum contact force 0 N at plant.k = 100.1.",  # main: "1 lift-offs"
        "Largest margin with one impact: minimum contact force 0.5 N at plant.k = 99.9."]
    ks = [97.0, 98.0, 99.0, 100.0, 101.0, 102.0, 103.0]
    groups = table([{"strategy": s, "plant.k": k, "impacts": 1 if s < 4 or k < 100 else 2}
                    for s, k in itertools.product([3, 4], ks)], ["strategy", "plant.k"])
    lines = summary(groups).splitlines()
    assert lines[1] == "One impact in 10 of 14 (71 %):"
    assert lines[2:4] == ["  strategy = 3: 100 %; plant.k in [97, 103]", "  strategy = 4: 43 %; plant.k in [97, 99]"]
    assert all(len(line) < 120 for line in lines)


KS, CS = [94.0, 96.0, 98.0, 100.0, 102.0, 104.0, 106.0], [1.9, 2.0, 2.1]


def grid_table() -> SweepResult:
    points = []
    for k, c in itertools.product(KS, CS):
        impacts = 2 if k > 100 and c < 2.05 else 1
        points.append({"plant.k": k, "plant.c": c, "impacts": impacts,
                       "min_contact_force": 0.0 if impacts > 1 else (105 - k) / 10 + c})
    return table(points, ["plant.k", "plant.c"])


def test_a_2d_map_colours_only_the_counts_that_occur_and_draws_regions_on_the_grid():
    figure = map_figure(grid_table(), "a title", {"plant.k": "N/m", "plant.c": "N.s/m"}, 1.0)
    ax, bar = figure.axes
    assert ax.get_title() == "a title"
    assert ax.get_xlabel() == "plant.c [N.s/m]" and ax.get_ylabel() == "plant.k [N/m]"
    assert list(bar.get_yticks()) == [1, 2]  # main: 0, 1, 2, 3, of which 0 and 3 never occur
    mesh = ax.collections[0]
    corners = mesh.get_coordinates()  # the cells' corners: the grid points themselves, not midpoints
    assert sorted(set(np.round(corners[..., 0].ravel(), 12))) == CS
    assert sorted(set(np.round(corners[..., 1].ravel(), 12))) == KS
    # each cell is as bad as its worst corner
    impacts = {(row["plant.k"], row["plant.c"]): row["impacts"] for row in grid_table().rows}
    worst = [[max(impacts[k, c] for k in KS[i:i + 2] for c in CS[j:j + 2]) for j in range(len(CS) - 1)]
             for i in range(len(KS) - 1)]
    assert mesh.get_array().reshape(len(KS) - 1, len(CS) - 1).tolist() == worst
    assert worst[2] == [1, 1] and worst[3] == [2, 2]  # the cell from k = 100 to 102 has a two-impact corner
    assert [text.get_text() for legend in figure.legends for text in legend.get_texts()] == [FORCE_LEGEND]


def test_a_1d_map_names_the_force_at_the_stop_time_and_changes_impacts_at_grid_points():
    result = table([{"plant.k": k, "impacts": 1 if k < 100.05 else 2} for k in (99.9, 100.0, 100.1)], ["plant.k"])
    figure = map_figure(result, "", {"plant.k": "N/m"}, 1.0)
    top, middle, bottom = figure.axes
    assert bottom.get_title(loc="left").startswith("Fc - Fd at t = 1 s, the stop time [N]")
    assert "final" not in bottom.get_title(loc="left")
    assert bottom.get_xlabel() == "plant.k [N/m]"
    steps = top.patches[0].get_path().vertices  # the impacts between grid points: the more of the two ends
    assert sorted(set(np.round(steps[:, 0], 12))) == [99.9, 100.0, 100.1]
    assert list(top.get_yticks()) == [1, 2]

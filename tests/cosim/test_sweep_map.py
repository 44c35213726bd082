"""The maps of any sweep (``harness.cosim.sweep_map``) on hand-made tables: what each figure draws (panels, lines,
cells, points), its labels with units and relative changes in %, and the pieces the application's maps use."""

from __future__ import annotations

import itertools
import math

import matplotlib.colors
import numpy as np
import pytest

from harness.cosim.sweep import ENGINE_COLUMNS, SweepResult
from harness.cosim.sweep_map import (
    COUNT_PALETTE,
    axis_of,
    count_colors,
    grid,
    intervals,
    is_grid,
    outcomes_figure,
    worst_of_corners,
    worst_of_neighbours,
)


def table(points: list[dict], varied: list[str], outcomes: dict[str, type]) -> SweepResult:
    kinds = {name: float for name in varied}
    columns = {"scenario": int, **kinds, **outcomes, **ENGINE_COLUMNS}
    rows = [{"scenario": i, **point, "do_steps": 10, "wall_time": 0.01, "status": "ok", "message": ""}
            for i, point in enumerate(points)]
    return SweepResult(columns, rows, varied, len(rows), 1.0)


def lines_of(axis) -> list[tuple[list, list]]:
    """The data of every plotted line except the scenario dots."""
    return [(list(line.get_xdata()), list(line.get_ydata())) for line in axis.get_lines()]


def test_one_varied_name_draws_each_outcome_against_it_in_its_own_panel_at_most_four():
    ks = [102.0, 98.0, 100.0]  # not in order: the lines are drawn in the order of k
    outcomes = {f"out{n}": float for n in range(5)} | {"count": int}
    points = [{"plant.k": k, **{f"out{n}": k * n for n in range(5)}, "count": n} for n, k in enumerate(ks)]
    units = {"plant.k": "N/m", "out0": "m", "out1": "N"}
    figure = outcomes_figure(table(points, ["plant.k"], outcomes), ["out0", "out1", "count", "out2", "out3"],
                             "the title", units, frozenset({"count"}))
    assert len(figure.axes) == 4  # the fifth outcome is not drawn
    assert [axis.get_title(loc="left") for axis in figure.axes] == ["out0 [m]", "out1 [N]", "count", "out2"]
    assert figure.axes[-1].get_xlabel() == "plant.k [N/m]"
    assert figure.get_suptitle() == "the title"
    assert lines_of(figure.axes[1]) == [([98.0, 100.0, 102.0], [98.0, 100.0, 102.0])]
    assert lines_of(figure.axes[3]) == [([98.0, 100.0, 102.0], [196.0, 200.0, 204.0])]
    assert figure.axes[0].get_legend() is None  # one line per panel: nothing to tell apart
    ticks = figure.axes[2].get_yticks()  # a count: whole-number ticks only
    assert len(ticks) > 1 and all(float(t).is_integer() for t in ticks)
    plain = outcomes_figure(table(points, ["plant.k"], outcomes), ["count"])  # not told it is a count
    assert not all(float(t).is_integer() for t in plain.axes[0].get_yticks())  # 0 to 2: ticks in quarters


def test_a_relative_change_is_drawn_in_percent_from_the_nominal():
    changes = [-0.05, 0.0, 0.05]
    points = [{"plant.k": 100.0 * (1 + c), "plant.k (rel)": c, "y": c} for c in changes]
    result = table(points, ["plant.k", "plant.k (rel)"], {"y": float})
    result.columns["plant.k (rel)"] = float
    figure = outcomes_figure(result, ["y"], "", {"plant.k": "N/m"})
    assert figure.axes[-1].get_xlabel() == "plant.k change from 100 N/m [%]"
    (x, _), = lines_of(figure.axes[0])
    assert x == pytest.approx([-5.0, 0.0, 5.0])
    label, values = axis_of(result, "plant.k")  # no units: none named
    assert label == "plant.k change from 100 [%]" and list(values) == pytest.approx([-5.0, 0.0, 5.0])


def test_a_relative_change_of_minus_100_percent_names_no_nominal():
    points = [{"plant.k": 0.0, "plant.k (rel)": -1.0, "y": 1.0}, {"plant.k": 100.0, "plant.k (rel)": 0.0, "y": 2.0}]
    result = table(points, ["plant.k", "plant.k (rel)"], {"y": float})
    assert axis_of(result, "plant.k", {"plant.k": "N/m"})[0] == "plant.k change [%]"


def test_the_master_options_have_their_unit_without_being_told():
    result = table([{"step": 0.01, "y": 1.0}, {"step": 0.02, "y": 2.0}], ["step"], {"y": float})
    assert axis_of(result, "step")[0] == "step [s]"
    assert axis_of(result, "step", {"step": "ms"})[0] == "step [ms]"  # a unit named wins
    result = table([{"plant.k": 1.0, "y": 1.0}, {"plant.k": 2.0, "y": 2.0}], ["plant.k"], {"y": float})
    assert axis_of(result, "plant.k", {"plant.k": ""})[0] == "plant.k"


def test_two_names_one_with_few_values_draw_one_line_per_value_with_a_legend():
    cs, ks = [1.9, 2.0], [96.0, 98.0, 100.0, 102.0, 104.0, 106.0, 108.0]
    points = [{"plant.k": k, "plant.c": c, "y": k + 10 * c} for k, c in itertools.product(ks, cs)]
    figure = outcomes_figure(table(points, ["plant.k", "plant.c"], {"y": float}), ["y"], "t",
                             {"plant.k": "N/m", "plant.c": "N.s/m", "y": "m"})
    axis, = figure.axes
    assert axis.get_xlabel() == "plant.k [N/m]" and axis.get_title(loc="left") == "y [m]"
    assert [text.get_text() for text in axis.get_legend().get_texts()] == ["plant.c = 1.9 N.s/m",
                                                                           "plant.c = 2 N.s/m"]
    assert lines_of(axis) == [(ks, [k + 19.0 for k in ks]), (ks, [k + 20.0 for k in ks])]
    # the group is the name with few values, whichever comes first
    figure = outcomes_figure(table(points, ["plant.c", "plant.k"], {"y": float}), ["y"])
    assert [text.get_text() for text in figure.axes[0].get_legend().get_texts()] == ["plant.c = 1.9",
                                                                                     "plant.c = 2"]


@pytest.mark.parametrize("count", [6, 7])
def test_a_name_with_six_values_is_a_group_and_with_seven_an_axis_of_a_map(count):
    small, ks = [float(n) for n in range(count)], [float(k) for k in range(90, 100)]
    points = [{"plant.k": k, "plant.c": c, "y": k * c} for k, c in itertools.product(ks, small)]
    figure = outcomes_figure(table(points, ["plant.k", "plant.c"], {"y": float}), ["y"])
    if count == 6:
        assert len(figure.axes) == 1 and len(figure.axes[0].get_lines()) == 6
    else:
        assert len(figure.axes) == 2  # the map and its colour bar


def test_two_names_on_a_grid_are_a_map_with_a_cell_per_scenario():
    ks, cs = [96.0, 98.0, 100.0, 102.0, 104.0, 106.0, 108.0], [1.7, 1.8, 1.9, 2.0, 2.1, 2.2, 2.3]
    points = [{"plant.k": k, "plant.c": c, "impacts": 1 + (k > 100) + (c > 2.0)} for k, c in itertools.product(ks, cs)]
    result = table(points, ["plant.k", "plant.c"], {"impacts": int})
    figure = outcomes_figure(result, ["impacts"], "map", {"plant.k": "N/m"}, frozenset({"impacts"}))
    axis, bar = figure.axes
    assert axis.get_title() == "map"
    assert axis.get_xlabel() == "plant.c" and axis.get_ylabel() == "plant.k [N/m]"  # the last name across
    assert bar.get_ylabel() == "impacts"
    assert list(bar.get_yticks()) == [1, 2, 3]  # the counts that occur
    mesh = axis.collections[0]
    expected = [[1 + (k > 100) + (c > 2.0) for c in cs] for k in ks]
    assert mesh.get_array().reshape(len(ks), len(cs)).tolist() == expected
    colours = mesh.get_cmap()(mesh.norm([1, 2, 3]))  # one colour per count, the palette's
    assert [matplotlib.colors.to_hex(c) for c in colours] == COUNT_PALETTE[1:4]
    dots, = axis.get_lines()
    assert sorted(zip(dots.get_xdata(), dots.get_ydata())) == sorted((c, k) for k, c in itertools.product(ks, cs))


def test_a_map_of_a_real_valued_outcome_has_a_continuous_colour_bar():
    ks, cs = [float(k) for k in range(7)], [float(c) for c in range(10, 17)]
    points = [{"plant.k": k, "plant.c": c, "y": k / 7 + c / 100} for k, c in itertools.product(ks, cs)]
    figure = outcomes_figure(table(points, ["plant.k", "plant.c"], {"y": float}), ["y"])
    mesh = figure.axes[0].collections[0]
    assert mesh.get_cmap().name == "viridis"
    assert mesh.get_array().reshape(7, 7).tolist() == [[k / 7 + c / 100 for c in cs] for k in ks]


def test_samples_that_are_not_a_grid_are_a_scatter_coloured_by_the_first_outcome():
    rng = np.random.default_rng(1)
    points = [{"plant.k": float(k), "plant.c": float(c), "y": float(k * c), "z": 0.0}
              for k, c in rng.uniform(1, 2, size=(20, 2))]
    figure = outcomes_figure(table(points, ["plant.k", "plant.c"], {"y": float, "z": float}), ["y", "z"],
                             units={"y": "J"})
    axis, bar = figure.axes
    scatter = axis.collections[0]
    assert scatter.get_offsets().tolist() == [[p["plant.c"], p["plant.k"]] for p in points]
    assert scatter.get_array().tolist() == [p["y"] for p in points]
    assert bar.get_ylabel() == "y [J]"


def test_three_names_are_a_scatter_of_the_last_two():
    points = [{"a.x": float(a), "b.y": float(b), "c.z": float(c), "y": float(a + b + c)}
              for a, b, c in itertools.product(range(8), range(8), range(8))]
    figure = outcomes_figure(table(points, ["a.x", "b.y", "c.z"], {"y": float}), ["y"])
    axis = figure.axes[0]
    assert axis.get_xlabel() == "c.z" and axis.get_ylabel() == "b.y"
    assert len(axis.collections[0].get_offsets()) == 512  # a scatter: one point each, not a grid


def test_names_that_do_not_vary_are_left_out_of_the_figure():
    points = [{"plant.k": k, "plant.c": 2.0, "y": k} for k in (1.0, 2.0, 3.0)]
    figure = outcomes_figure(table(points, ["plant.c", "plant.k"], {"y": float}), ["y"])
    assert len(figure.axes) == 1 and figure.axes[0].get_xlabel() == "plant.k"
    assert figure.axes[0].get_legend() is None
    alone = outcomes_figure(table([{"plant.k": 5.0, "y": 1.0}], ["plant.k"], {"y": float}), ["y"])
    assert alone.axes[0].get_xlabel() == "plant.k"  # one scenario: drawn against the name given


def test_grid_places_each_value_in_its_cell_and_nan_where_no_scenario_is():
    xs, ys, values = grid(np.array([2.0, 1.0, 2.0]), np.array([10.0, 20.0, 20.0]), np.array([5.0, 6.0, 7.0]))
    assert xs.tolist() == [1.0, 2.0] and ys.tolist() == [10.0, 20.0]
    assert np.isnan(values[0, 0]) and values[0, 1] == 5.0 and values[1].tolist() == [6.0, 7.0]


def test_worst_of_corners_and_of_neighbours():
    values = np.array([[1.0, 2.0, 1.0], [1.0, 1.0, 3.0], [math.nan, 1.0, 1.0]])
    worst = worst_of_corners(values)
    assert worst[0].tolist() == [2.0, 3.0] and np.isnan(worst[1, 0]) and worst[1, 1] == 3.0
    assert worst_of_neighbours(np.array([1.0, 2.0, 1.0, 1.0])).tolist() == [2.0, 2.0, 1.0]


def test_count_colours_one_per_count_that_occurs_five_and_more_alike():
    cmap, norm, ticks = count_colors([7.0, 0.0, 2.0, math.nan, 2.0, 5.0])
    assert ticks == [0, 2, 5, 7]
    assert [matplotlib.colors.to_hex(cmap(norm(c))) for c in ticks] == [COUNT_PALETTE[0], COUNT_PALETTE[2],
                                                                        COUNT_PALETTE[5], COUNT_PALETTE[5]]
    assert list(norm.boundaries) == [-0.5, 1.0, 3.5, 6.0, 7.5]
    assert matplotlib.colors.to_hex(cmap(np.ma.masked_invalid([math.nan]))[0]) == "#bfbfbf"  # failed: grey
    assert count_colors([math.nan])[2] == [0]


def test_intervals_are_the_runs_of_sorted_values_where_good_holds():
    values = np.array([5.0, 1.0, 2.0, 3.0, 4.0, 6.0])
    good = np.array([True, True, True, False, True, False])
    assert intervals(values, good) == [(1.0, 2.0), (4.0, 5.0)]
    assert intervals(values, np.ones(6, bool)) == [(1.0, 6.0)]
    assert intervals(values, np.zeros(6, bool)) == []
    assert intervals(np.array([1.0, 2.0]), np.array([False, True])) == [(2.0, 2.0)]


def test_is_grid_when_every_combination_is_there_once():
    full = table([{"a.x": a, "b.y": b, "y": 0.0} for a, b in itertools.product([1.0, 2.0], [3.0, 4.0, 5.0])],
                 ["a.x", "b.y"], {"y": float})
    assert is_grid(full, ["a.x", "b.y"])
    gappy = table(full.rows[:-1], ["a.x", "b.y"], {"y": float})
    assert not is_grid(gappy, ["a.x", "b.y"])


def test_the_panels_share_the_axis_of_the_varied_name_even_where_an_outcome_failed():
    points = [{"plant.k": k, "y": k, "z": math.nan if k > 2 else k} for k in (1.0, 2.0, 3.0)]  # z failed at k = 3
    figure = outcomes_figure(table(points, ["plant.k"], {"y": float, "z": float}), ["y", "z"])
    top, bottom = figure.axes
    assert top.get_xlim() == bottom.get_xlim() and bottom.get_xlim()[1] > 3.0


def test_a_single_bad_scenario_makes_each_of_the_cells_around_it_bad_and_no_other():
    for i, j in itertools.product(range(3), range(4)):
        values = np.zeros((3, 4))
        values[i, j] = 1.0
        expected = [[1.0 if i in (r, r + 1) and j in (c, c + 1) else 0.0 for c in range(3)] for r in range(2)]
        assert worst_of_corners(values).tolist() == expected, (i, j)


def test_the_nominal_is_named_from_the_first_scenario_whatever_the_others_change():
    points = [{"plant.k": 100.0, "plant.k (rel)": 0.0, "y": 1.0}, {"plant.k": 0.0, "plant.k (rel)": -1.0, "y": 2.0}]
    result = table(points, ["plant.k", "plant.k (rel)"], {"y": float})
    assert axis_of(result, "plant.k", {"plant.k": "N/m"})[0] == "plant.k change from 100 N/m [%]"
    alone = table(points[:1], ["plant.k", "plant.k (rel)"], {"y": float})
    assert axis_of(alone, "plant.k")[0] == "plant.k change from 100 [%]"

"""harness.cosim.plots: the generic figure of any result, read back from the matplotlib figure it draws
(panels, labels, line styles, event marks, legend entries) and from the PNG it writes."""

from __future__ import annotations

from types import SimpleNamespace

import matplotlib.pyplot as plt
import numpy as np
import pytest

from harness.cosim.plots import MAX_PANELS, STATE_COLOR, TIME_COLOR, axis_label, draw_outputs, plot_outputs


def values_with(columns: dict[str, type], rows: int = 5) -> np.ndarray:
    values = np.zeros(rows, dtype=[("time", float), *columns.items()])
    values["time"] = np.linspace(0.0, 1.0, rows)
    for number, name in enumerate(columns):
        values[name] = (np.arange(rows) + number) % 2 if columns[name] is not float else np.linspace(0, number, rows)
    return values


def event(time: float, kind: str):
    return SimpleNamespace(time=time, kind=kind)


def legend_texts(axis) -> list[str]:
    legend = axis.get_legend()
    return [text.get_text() for text in legend.get_texts()] if legend is not None else []


@pytest.fixture(autouse=True)
def closed_figures():
    yield
    plt.close("all")


def test_an_axis_label_has_the_unit_in_brackets_where_one_is_declared():
    assert axis_label("plant.x1", "m") == "plant.x1 [m]"
    assert axis_label("plant.impacts", None) == axis_label("plant.impacts", "") == "plant.impacts"


def test_each_output_gets_a_panel_up_to_the_limit_and_more_share_one():
    names = [f"a.y{i}" for i in range(MAX_PANELS)]
    figure = draw_outputs(values_with(dict.fromkeys(names, float)), names, [])
    assert len(figure.axes) == MAX_PANELS == 8
    assert [axis.get_ylabel() for axis in figure.axes] == names
    assert [len(axis.get_lines()) for axis in figure.axes] == [1] * MAX_PANELS
    assert figure.axes[-1].get_xlabel() == r"$t$ [s]" and figure.axes[0].get_xlabel() == ""
    assert tuple(figure.get_size_inches()) == (10.0, 14.0)  # 2 + 1.9 * 8 = 17.2 inches, at most 14
    more = names + ["a.y8"]
    shared = draw_outputs(values_with(dict.fromkeys(more, float)), more, [])
    (axis,) = shared.axes
    assert [line.get_label() for line in axis.get_lines()] == more and axis.get_ylabel() == ""
    assert legend_texts(axis) == more
    assert tuple(shared.get_size_inches()) == (10.0, pytest.approx(3.9))


@pytest.mark.filterwarnings("ignore:No artists with labels")  # an empty legend (the command line draws no such figure)
def test_without_outputs_the_figure_has_one_empty_panel_and_the_default_title():
    figure = draw_outputs(values_with({}), [], [])
    (axis,) = figure.axes
    assert axis.get_lines() == [] and figure.get_suptitle() == "co-simulation"


def test_integers_and_booleans_are_drawn_as_steps_with_whole_number_ticks_and_reals_as_lines():
    columns = {"a.r": float, "a.i": np.int32, "a.b": bool}
    figure = draw_outputs(values_with(columns, rows=3), list(columns), [], "what ran", units={"a.r": "m"})
    real, integer, boolean = figure.axes
    assert [axis.get_lines()[0].get_drawstyle() for axis in figure.axes] == ["default", "steps-post", "steps-post"]
    assert real.get_ylabel() == "a.r [m]" and integer.get_ylabel() == "a.i"
    for axis in (integer, boolean):
        low, high = axis.get_ylim()
        ticks = [t for t in axis.get_yticks() if low <= t <= high]
        assert ticks and all(float(t).is_integer() for t in ticks), axis.get_ylabel()
    low, high = real.get_ylim()
    assert not all(float(t).is_integer() for t in real.get_yticks() if low <= t <= high)  # 0, 0.2, ... 1.0
    assert figure.get_suptitle() == "what ran"


def test_a_shared_panel_gets_whole_number_ticks_only_when_every_output_is_whole():
    names = [f"a.n{i}" for i in range(MAX_PANELS + 1)]
    whole = draw_outputs(values_with(dict.fromkeys(names, np.int64), rows=3), names, [])
    values = values_with({**dict.fromkeys(names, np.int64), "a.r": float}, rows=3)
    values["a.r"] = [0.0, 0.3, 0.6]  # (the integers are 0 and 1)
    mixed = draw_outputs(values, [*names, "a.r"], [])

    def all_whole(figure):
        (axis,) = figure.axes
        low, high = axis.get_ylim()
        return all(float(t).is_integer() for t in axis.get_yticks() if low <= t <= high)

    assert all_whole(whole) and not all_whole(mixed)


def test_events_are_marked_on_every_panel_and_named_once_in_the_legend():
    events = [event(0.25, "state"), event(0.5, "time"), event(0.75, "state")]
    figure = draw_outputs(values_with({"a.x": float, "a.v": float}), ["a.x", "a.v"], events)
    for axis in figure.axes:
        marks = axis.get_lines()[1:]
        assert [mark.get_xdata()[0] for mark in marks] == [0.25, 0.5, 0.75]
        assert [mark.get_color() for mark in marks] == [STATE_COLOR, TIME_COLOR, STATE_COLOR]
    first, second = figure.axes
    assert legend_texts(first) == ["a.x", "state event (located)", "time event"]
    assert second.get_legend() is None  # one legend, on the first panel
    fixed = draw_outputs(values_with({"a.x": float}), ["a.x"], events, fixed_step=True)
    assert legend_texts(fixed.axes[0]) == ["a.x", "crossing seen at a communication point", "time event"]


def test_plot_outputs_writes_a_png_and_closes_its_figure(tmp_path):
    before = plt.get_fignums()
    path = plot_outputs(values_with({"a.x": float}), ["a.x"], [event(0.5, "time")], tmp_path / "run.png", "a run")
    png = path.read_bytes()
    assert path == tmp_path / "run.png" and png[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = int.from_bytes(png[16:20], "big"), int.from_bytes(png[20:24], "big")  # the IHDR chunk
    assert (width, height) == (1100, 429)  # 10 by 3.9 inches (one panel) at 110 dots per inch
    assert plt.get_fignums() == before


def test_the_panels_share_the_time_axis():
    figure = draw_outputs(values_with({"a.x": float, "a.v": float, "a.n": np.int64}), ["a.x", "a.v", "a.n"], [])
    figure.axes[0].set_xlim(0.25, 0.5)  # zooming one panel zooms them all
    assert [axis.get_xlim() for axis in figure.axes] == [(0.25, 0.5)] * 3


def test_plot_outputs_writes_what_draw_outputs_draws_with_the_same_defaults(tmp_path):
    values, events = values_with({"a.x": float}), [event(0.25, "state"), event(0.5, "time")]
    written = plot_outputs(values, ["a.x"], events, tmp_path / "written.png").read_bytes()
    for fixed_step, same in ((False, True), (True, False)):
        figure = draw_outputs(values, ["a.x"], events, fixed_step=fixed_step)
        figure.savefig(tmp_path / "drawn.png", dpi=110)
        assert ((tmp_path / "drawn.png").read_bytes() == written) is same, fixed_step

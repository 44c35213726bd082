"""``python -m harness figures``: Figs. 2-6 and Table 1."""

from __future__ import annotations

from harness.design import design_table
from harness.figures import table_markdown, write_figures


def test_table1_markdown_has_the_design_values():
    table = table_markdown()
    for d in design_table():
        assert f"| {d.strategy} | {d.v_approach:.5f} |" in table
    assert "3.54050" in table and "0.41660" in table


def test_figures_are_written(tmp_path):
    written = write_figures(tmp_path)
    names = sorted(path.name for path in written)
    assert names == ["fig2.png", "fig3.png", "fig4.png", "fig5.png", "fig6.png", "table1.md"]
    for path in written:
        if path.suffix == ".png":
            assert path.read_bytes()[:4] == b"\x89PNG" and path.stat().st_size > 30_000


def test_dense_trace_passes_through_every_recorded_row_and_finds_the_contacts():
    """The figures' smooth curves are the plant between communication points with Q held: they must meet
    the co-simulation's rows (h = 1e-2, fixed step, so that the plant's contacts fall inside steps)."""
    import numpy as np

    from harness.cosim.master import Master
    from harness.plots import dense_plant_trace
    from harness.scenario import approach_and_touch_system

    result = Master(approach_and_touch_system(4), step=1e-2, fixed_step=True).simulate(0.0, 1.0)
    dense = dense_plant_trace(result, samples_per_second=1000.0)
    rows = result.values
    assert len(dense.time) > 5 * len(rows)
    at_rows = np.searchsorted(dense.time, rows["time"])
    assert np.all(dense.time[at_rows] == rows["time"])
    for dense_column, column in ((dense.x2, "plant.x2"), (dense.Fc, "plant.Fc")):
        assert np.max(np.abs(dense_column[at_rows] - rows[column])) < 1e-9, column
    # the plant's own contact onsets, inside the steps: the first at delta / v_a, the second impact
    v_a = result.parameters["plant.v_start"]
    assert len(dense.contacts) == 2 and abs(dense.contacts[0] - 0.1 / v_a) < 1e-12
    assert 0 < dense.contacts[1] % 1e-2 < 1e-2 - 1e-9


def test_fixed_step_figure_calls_crossings_seen_not_located(tmp_path, monkeypatch):
    from harness import plots
    from harness.cosim.master import Master
    from harness.scenario import approach_and_touch_system

    drawn = []
    monkeypatch.setattr(plots.plt, "close", drawn.append)
    result = Master(approach_and_touch_system(4), step=1e-2, fixed_step=True).simulate(0.0, 1.0)
    plots.plot_approach_and_touch(result, tmp_path / "fixed.png", fixed_step=True)
    plots.plot_approach_and_touch(result, tmp_path / "located.png")
    fixed, located = ([text.get_text() for legend in figure.legends for text in legend.get_texts()]
                      for figure in drawn)
    assert "crossing seen at a communication point" in fixed and not any("state event" in t for t in fixed)
    assert "state event (located)" in located
    annotations = [child.get_text() for axis in drawn[0].axes for child in axis.texts]
    assert "contact" in annotations and "impact 2" in annotations  # the fixed-step run's second impact

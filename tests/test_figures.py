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

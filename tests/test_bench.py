"""``python -m harness bench --quick`` as a smoke test: it runs and reports; no timing is asserted.  And the
bare loop ``bench --loop`` compares the master with."""

from __future__ import annotations

import json
import re

import pytest

from harness.__main__ import main
from harness.bench_loop import loop_overhead


def test_quick_benchmark_reports_every_master(tmp_path, capsys):
    out, figure = tmp_path / "bench.json", tmp_path / "bench.png"
    assert main(["bench", "--quick", "--output", str(out), "--plot", str(figure)]) == 0
    printed = capsys.readouterr().out
    assert "{" not in printed, "the JSON goes to --output only"
    starts = [line for line in printed.splitlines() if line.startswith("[") and "running" in line]
    assert starts and starts[0].startswith("[ 1/") and "ours (event location), h = 0.1: running" in starts[0]
    table = printed[printed.index("\nmaster "):]
    assert re.search(r"^ours \(fixed step\) +1e-2 +2.\de-02 .* yes ", table, re.MULTILINE), table
    assert "ours, event location, h = 1e-2: error" in table
    results = json.loads(out.read_text())
    masters = {point["master"] for point in results["points"]}
    assert {"ours (event location)", "ours (fixed step)"} <= masters
    ours = [p for p in results["points"] if p["master"] == "ours (event location)" and not p["skipped"]]
    assert all(p["error_x2"] < 1e-9 and not p["second_impact"] for p in ours)
    fixed = [p for p in results["points"] if p["master"] == "ours (fixed step)" and p["step"] == 1e-2]
    assert fixed[0]["contact_time_error"] > 0 and fixed[0]["second_impact"]
    assert results["summary"]["ours_h_1e-2"]["error_x2"] < 1e-9
    assert figure.read_bytes()[:4] == b"\x89PNG"


def test_bench_replots_a_results_file_without_measuring(tmp_path, capsys):
    import pytest

    from harness import bench

    results = {"scenario": "s", "date": "2026-12-12T00:00:00+00:00", "machine": "m",
               "points": [{"master": "ours (event location)", "step": 1e-2, "error_x2": 1e-11,
                           "contact_time_error": 5e-12, "second_impact": False, "do_step_calls": 230,
                           "wall_seconds": 0.03, "overhead_per_step_us": 20.0, "overhead_fraction": 0.2,
                           "skipped": None},
                          {"master": "libcosim", "step": 1e-2, "error_x2": 2e-2, "contact_time_error": 1.8e-3,
                           "second_impact": True, "do_step_calls": 200, "wall_seconds": 0.04, "skipped": None}],
               "summary": {"ours_h_1e-2": {"error_x2": 1e-11, "wall_seconds": 0.03},
                           "fixed_step_masters": {"libcosim": {"smallest_h_reaching_our_error": None,
                                                               "best_h": 1e-2, "best_error_x2": 2e-2,
                                                               "wall_ratio_at_best": 1.3,
                                                               "error_ratio_at_best": 2e9}}}}
    source, figure = tmp_path / "in.json", tmp_path / "bench.png"
    source.write_text(json.dumps(results))
    assert main(["bench", "--from-json", str(source), "--plot", str(figure)]) == 0
    printed = capsys.readouterr().out
    assert ": running" not in printed and "2.0e+09x the error" in printed
    assert re.search(r"^libcosim +1e-2 +2.0e-02 +\+1.8e-03 +yes +200 +0.040$", printed, re.MULTILINE), printed
    assert figure.read_bytes()[:4] == b"\x89PNG"
    source.write_text("[1, 2]")
    with pytest.raises(SystemExit) as exit_info:
        main(["bench", "--from-json", str(source)])
    assert exit_info.value.code == 2 and "not a benchmark results file" in capsys.readouterr().err
    assert bench.machine_description().count("logical cores") == 1


@pytest.mark.parametrize("fmi3", [False, True])
def test_the_bare_loop_of_bench_loop_ends_where_the_master_does(fmi3):
    """``bench --loop`` times the master against a bare FMU loop over the same steps; the bare loop's final
    contact force must be the master's (loop_overhead refuses to report a ratio of two different runs)."""
    row = loop_overhead(1e-2, repeats=1, fmi3=fmi3)
    assert row["communication_steps"] > 100 and row["master_loop_s"] > 0 and row["bare_loop_s"] > 0
    assert row.get("fmi_version") == ("3.0" if fmi3 else None)

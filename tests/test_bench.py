"""``python -m harness bench --quick`` as a smoke test: it runs and reports; no timing is asserted."""

from __future__ import annotations

import json

from harness.__main__ import main


def test_quick_benchmark_reports_every_master(tmp_path):
    out, figure = tmp_path / "bench.json", tmp_path / "bench.png"
    assert main(["bench", "--quick", "--output", str(out), "--plot", str(figure)]) == 0
    results = json.loads(out.read_text())
    masters = {point["master"] for point in results["points"]}
    assert {"ours (event location)", "ours (fixed step)"} <= masters
    ours = [p for p in results["points"] if p["master"] == "ours (event location)" and not p["skipped"]]
    assert all(p["error_x2"] < 1e-9 and not p["second_impact"] for p in ours)
    fixed = [p for p in results["points"] if p["master"] == "ours (fixed step)" and p["step"] == 1e-2]
    assert fixed[0]["contact_time_error"] > 0 and fixed[0]["second_impact"]
    assert results["summary"]["ours_h_1e-2"]["error_x2"] < 1e-9
    assert figure.read_bytes()[:4] == b"\x89PNG"

"""Sweeps whose FMU segfaults for some parameter values: only those scenarios fail (tests/sweep_crash.py)."""

from __future__ import annotations

from sweep_crash import STOP_TIME, check_only_the_crashers_failed, crash_source, crash_values, final_y

from harness.cosim.sweep import Settings, sweep


def test_only_the_crashing_scenarios_fail_on_the_local_pool(crash_fmu, tmp_path):
    result = sweep(crash_source(crash_fmu), crash_values(), final_y, Settings(stop_time=STOP_TIME),
                   tmp_path / "t.csv", workers=2)
    check_only_the_crashers_failed(result)

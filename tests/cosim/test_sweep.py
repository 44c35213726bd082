"""The sweep engine on the real FMUs: the table equals single runs, a killed worker loses nothing, resume."""

from __future__ import annotations

import csv
import math
import os
import signal

import pytest

from harness.cosim.master import Master
from harness.cosim.sweep import (
    Settings,
    make_chunks,
    parse_vary,
    run_local,
    scenario_values,
    sweep,
)
from harness.outcomes import contact_outcomes
from harness.scenario import approach_and_touch_system
from harness.scenario_sweep import ApproachAndTouchSource

OUTCOMES = [*contact_outcomes.columns, "do_steps", "status", "message"]  # wall_time is a measurement


@pytest.fixture(scope="module")
def source(built_fmus):
    return ApproachAndTouchSource(4, {}, str(built_fmus["ContactPlant"]), str(built_fmus["BangBangController"]))


def _read_csv(path):
    with open(path, newline="") as table:
        return list(csv.DictReader(table))


def _same(a, b) -> bool:
    return a == b or (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b))


def test_two_dimensional_sweep_matches_single_simulate_runs(source, built_fmus, tmp_path):
    values = scenario_values([parse_vary("plant.k", "99.9,100,100.1"), parse_vary("controller.c", "1.9,2")])
    output = tmp_path / "sweep.csv"
    result = sweep(source, values, contact_outcomes, Settings(), output, workers=2, chunk_size=2)
    rows_on_disk = _read_csv(output)
    assert [int(r["scenario"]) for r in rows_on_disk] == list(range(6))
    for index, scenario in enumerate(values):
        changed = {"plant.k": scenario["plant.k"], "controller.c": scenario["controller.c"]}
        system = approach_and_touch_system(4, changed, built_fmus["ContactPlant"], built_fmus["BangBangController"])
        single = Master(system, step=1e-2, tolerance=1e-10).simulate(0.0, 1.0)
        expected = {**contact_outcomes(single), "do_steps": sum(single.statistics.do_step_calls.values()),
                    "status": "ok", "message": ""}
        row = result.rows[index]
        assert row["plant.k"] == scenario["plant.k"] and row["controller.c"] == scenario["controller.c"]
        for name in OUTCOMES:
            assert _same(row[name], expected[name]), (index, name, row[name], expected[name])
            # and the CSV holds the same bits (repr round-trips a float)
            text = rows_on_disk[index][name]
            on_disk = type(expected[name])(text) if text != "" or name == "message" else math.nan
            assert _same(on_disk, expected[name]), (index, name, text)


def test_four_step_boundary_in_plant_k_lies_between_100_0_and_100_1(source):
    values = scenario_values([parse_vary("plant.k", "99.9,100.0,100.1")])
    result = sweep(source, values, contact_outcomes, workers=1)
    assert [row["impacts"] for row in result.rows] == [1, 1, 2]
    assert [row["lift_offs"] for row in result.rows] == [0, 0, 1]
    # at nominal the graze is held (within the plant's force tolerance), above it the contact opens
    assert abs(result.rows[1]["min_contact_force"]) < 1e-6
    assert result.rows[2]["min_contact_force"] == 0.0


def test_a_failing_scenario_is_recorded_and_the_sweep_goes_on(source):
    values = scenario_values([parse_vary("plant.m", "-1,1")])  # the plant refuses m <= 0
    result = sweep(source, values, contact_outcomes, workers=1)
    failed, ok = result.rows
    assert failed["status"] == "failed" and "m" in failed["message"] and failed["impacts"] is None
    assert "ContactPlant" in failed["message"] or "plant" in failed["message"]
    assert ok["status"] == "ok" and ok["impacts"] == 1


def test_killing_a_worker_mid_sweep_loses_no_scenario(source):
    values = scenario_values([parse_vary("plant.k", "99.96:100.04:12")])
    todo = list(enumerate(values))
    reference = sweep(source, values, contact_outcomes, workers=1).rows
    pools, killed, got = [], [], []

    def on_result(result):
        got.extend(result.rows)
        if not killed:  # after the first chunk: kill a worker that is busy with the next one
            victim = pools[-1].pids()[0]
            os.kill(victim, signal.SIGKILL)
            killed.append(victim)

    run_local(make_chunks(todo, 1, source, Settings(), contact_outcomes), 2, on_result, on_start=pools.append)
    assert killed and pools[0].started == 3  # the killed worker's process was replaced
    by_index = {}
    for row in got:
        by_index.setdefault(row["scenario"], []).append(row)
    assert sorted(by_index) == list(range(len(values)))
    assert all(len(rows) == 1 for rows in by_index.values())  # each recorded once
    for index, expected in enumerate(reference):
        row = by_index[index][0]
        assert row["status"] == "ok"
        assert all(_same(row[name], expected[name]) for name in OUTCOMES)


def test_resume_runs_only_the_missing_scenarios(source, tmp_path):
    values = scenario_values([parse_vary("plant.k", "99.9,100,100.1"), parse_vary("plant.c", "1.9,2")])
    output = tmp_path / "sweep.csv"
    first = sweep(source, values, contact_outcomes, Settings(), output, workers=1)
    lines = output.read_text().splitlines(keepends=True)
    # as if interrupted: the header, scenarios 0, 2 and 5, and half a row
    output.write_text(lines[0] + lines[1] + lines[3] + lines[6] + lines[2][:17])
    resumed = sweep(source, values, contact_outcomes, Settings(), output, workers=1, resume=True)
    assert resumed.ran == 3
    for index in range(6):
        old, new = first.rows[index], resumed.rows[index]
        assert all(_same(old[name], new[name]) for name in OUTCOMES)
        if index in (0, 2, 5):
            assert new["wall_time"] == old["wall_time"]  # kept from the table, not run again
    assert [int(r["scenario"]) for r in _read_csv(output)] == list(range(6))
    again = sweep(source, values, contact_outcomes, Settings(), output, workers=1, resume=True)
    assert again.ran == 0


def test_resume_reads_back_a_column_of_true_and_false(source, tmp_path):
    values = scenario_values([parse_vary("event_location", "on,off"), parse_vary("plant.k", "100,100.1")])
    output = tmp_path / "sweep.csv"
    first = sweep(source, values, contact_outcomes, Settings(), output, workers=1)
    lines = output.read_text().splitlines(keepends=True)
    output.write_text(lines[0] + lines[1] + lines[3])  # scenarios 0 (on) and 2 (off) kept
    resumed = sweep(source, values, contact_outcomes, Settings(), output, workers=1, resume=True)
    assert resumed.ran == 2
    assert [row["event_location"] for row in resumed.rows] == [True, True, False, False]
    assert [row["wall_time"] for row in resumed.rows][::2] == [first.rows[0]["wall_time"], first.rows[2]["wall_time"]]


def test_the_nominal_of_a_relative_change_is_that_instances_start_value(built_fmus):
    from harness.cosim.sweep import SweepSpecError, nominal_value

    source = ApproachAndTouchSource(4, {"plant.k": 120.0}, str(built_fmus["ContactPlant"]),
                                    str(built_fmus["BangBangController"]))
    assert nominal_value(source, Settings(), "plant.k") == 120.0  # the system's start value
    assert nominal_value(source, Settings(), "plant.delta") == 0.1  # the FMU's (the controller has no delta)
    assert nominal_value(source, Settings(), "controller.Fd") == 5.0
    assert nominal_value(source, Settings(step=0.02), "step") == 0.02
    with pytest.raises(SweepSpecError, match="--vary-rel ctrl.Fd: no instance 'ctrl'"):
        nominal_value(source, Settings(), "ctrl.Fd")


def test_a_scenario_that_fails_is_told_by_its_message_and_an_unexpected_error_by_its_type_too(source):
    from harness.cosim.sweep import run_scenario

    failed = run_scenario(source, Settings(), 3, {"plant.m": -1.0}, contact_outcomes)
    assert failed["scenario"] == 3 and failed["status"] == "failed" and failed["do_steps"] is None
    assert not failed["message"].startswith(("MasterError", "FMUError", "ValueError")), failed["message"]

    def broken(result):
        raise ZeroDivisionError("float division by zero")

    broken.columns = {"x": float}
    row = run_scenario(source, Settings(), 0, {"plant.k": 100.0}, broken)
    assert row["message"] == "ZeroDivisionError: float division by zero" and row["x"] is None


def test_event_location_off_and_step_are_master_options(source):
    values = scenario_values([parse_vary("event_location", "on,off"), parse_vary("step", "0.01")])
    result = sweep(source, values, contact_outcomes, workers=1)
    located, fixed = result.rows
    assert located["impacts"] == 1 and fixed["impacts"] == 2  # the fixed-step master sees the contact late
    assert fixed["do_steps"] == 200


def test_latency_delays_the_controllers_detection(source, built_fmus):
    values = scenario_values([parse_vary("latency", "0,0.002")])
    result = sweep(source, values, contact_outcomes, workers=1)
    assert result.rows[0]["impacts"] == 1 and result.rows[1]["impacts"] == 2
    assert result.rows[0]["contact_time"] == result.rows[1]["contact_time"]  # the plant touches the same


def test_naming_the_sources_own_latency_input_is_the_same_sweep(source):
    """A table written with the latency input named (as before sources had a default) resumes without it."""
    from harness.cosim.sweep import fingerprint

    values = scenario_values([parse_vary("strategy", "1,2")])
    named = fingerprint(source, Settings(latency_input="controller.Fc"), values, contact_outcomes)
    assert fingerprint(source, Settings(), values, contact_outcomes) == named
    assert fingerprint(source, Settings(latency_input="plant.Q"), values, contact_outcomes) != named

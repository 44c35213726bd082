"""What a run returns (``harness.cosim.result``), as a user builds and reads one: a result made by hand is complete,
its statistics start at zero, ``as_dict`` gives every figure and event, events are values, and an error carries the
rows and why the run stopped."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from harness.cosim.result import LocatedEvent, MasterError, SimulationResult, StartValueError, Statistics


def test_a_result_made_by_hand_is_complete_and_its_statistics_start_at_zero():
    values = np.array([(0.0, 1.5), (0.1, 2.5)], dtype=[("time", np.float64), ("a.y", np.float64)])
    result = SimulationResult(values, Statistics({"a": 0}), [])
    assert (result.complete, result.error, result.parameters, result.ended_by) == (True, None, {}, None)
    assert result["a.y"].tolist() == [1.5, 2.5] and result["time"].tolist() == [0.0, 0.1]
    assert result.statistics.as_dict() == {
        "do_step_calls": {"a": 0}, "rollbacks": 0, "location_trials": 0, "communication_steps": 0,
        "fmu_seconds": {}, "fmu_calls": {}, "derivative_calls": {}, "loop_seconds": 0.0, "events": []}


def test_as_dict_gives_every_figure_and_event_and_copies_the_counts():
    events = [LocatedEvent(0.25, "ball.h", -1, "state"), LocatedEvent(0.5, "clock.next", 0, "time")]
    stats = Statistics({"ball": 7}, rollbacks=2, location_trials=9, steps=11, events=events,
                       fmu_seconds={"ball": 0.5}, fmu_calls={"ball": 30}, derivative_calls={"ball": 40},
                       loop_seconds=1.25)
    figures = stats.as_dict()
    assert figures == {
        "do_step_calls": {"ball": 7}, "rollbacks": 2, "location_trials": 9, "communication_steps": 11,
        "fmu_seconds": {"ball": 0.5}, "fmu_calls": {"ball": 30}, "derivative_calls": {"ball": 40},
        "loop_seconds": 1.25,
        "events": [{"time": 0.25, "indicator": "ball.h", "direction": -1, "kind": "state"},
                   {"time": 0.5, "indicator": "clock.next", "direction": 0, "kind": "time"}]}
    figures["do_step_calls"]["ball"] = 0  # a copy: the statistics keep their counts
    assert stats.do_step_calls == {"ball": 7}


def test_located_events_are_values_one_can_compare_and_collect():
    event = LocatedEvent(0.25, "ball.h", -1, "state")
    assert event == LocatedEvent(0.25, "ball.h", -1, "state") and len({event, LocatedEvent(0.25, "ball.h", -1,
                                                                                            "state")}) == 1
    with pytest.raises(dataclasses.FrozenInstanceError):
        event.time = 0.3


def test_an_error_carries_the_rows_so_far_and_why_the_run_stopped():
    partial = SimulationResult(np.array([(0.0,)], dtype=[("time", np.float64)]), Statistics({}), [], complete=False)
    error = MasterError("stopped at t = 0.0 s", partial, "SIGINT")
    assert (str(error), error.result, error.stopped_by) == ("stopped at t = 0.0 s", partial, "SIGINT")
    assert (MasterError("x").result, MasterError("x").stopped_by) == (None, None)
    refused = StartValueError("start value a.k = 'x'")
    assert isinstance(refused, MasterError) and isinstance(refused, ValueError) and refused.result is None

"""harness.cosim.compare on small hand-made traces whose deviations are exact binary fractions: the edges of
the tube (a deviation equal to the tolerance, a sample exactly ``event_margin`` from an event), the margin at
either end of the result, the last row at an event, and refused inputs.  (The comparison of the references
with each other and with the FMUs is in ``tests/test_reference.py`` and ``tests/test_against_reference.py``.)
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from harness.cosim.compare import compare_traces

DTYPE = [("time", float), ("y", float)]


def trace(*rows) -> np.ndarray:
    return np.array(list(rows), dtype=DTYPE)


def deviation(result, reference, tolerance=1.0, events=(), margin=1e-9):
    return compare_traces(result, reference, {"y": "y"}, {"y": tolerance}, list(events), margin)


def test_a_deviation_equal_to_the_tolerance_passes_and_identical_traces_pass_with_tolerance_zero():
    line = trace((0.0, 0.0), (1.0, 1.0))
    assert deviation(line, line, tolerance=0.0).passed
    raised = trace((0.0, 0.25), (1.0, 1.25))
    comparison = deviation(raised, line, tolerance=0.25)
    assert comparison.passed and comparison["y"].max_deviation == 0.25
    assert not deviation(raised, line, tolerance=0.125).passed


def test_a_reference_time_within_the_margin_of_either_end_of_the_result_is_compared():
    result = trace((0.25, 0.0), (1.0, 0.0))
    reference = trace((0.0, 0.0), (0.5, 0.0), (1.25, 0.0))
    within = deviation(result, reference, tolerance=0.0, margin=0.25)  # 0.0 and 1.25: exactly the margin away
    assert within.passed and within.compared == 3 and within.skipped == 0
    beyond = deviation(result, reference, tolerance=0.0, margin=0.125)
    assert beyond["y"].max_deviation == math.inf and beyond["y"].at_time == 0.0
    assert deviation(result, trace((0.5, 0.0), (1.25, 0.0)), margin=0.125)["y"].at_time == 1.25


def test_a_last_reference_row_where_the_result_jumps_is_compared_with_both_sides():
    result = trace((0.0, 0.0), (2.0, 0.0), (2.0, 1.0))  # an event at the stop time
    comparison = deviation(result, trace((0.0, 0.0), (1.0, 0.0), (2.0, 0.0)), tolerance=0.5)
    assert not comparison.passed and comparison["y"].max_deviation == 1.0 and comparison["y"].at_time == 2.0


def test_reference_samples_within_the_margin_of_an_event_on_either_side_are_left_out():
    events = [1.0, 2.0, 3.0]
    result = trace((0.0, 0.0), (4.0, 0.0))
    # 1.25 lies 0.25 after the first event, 1.75 0.25 before the second, 2.5 is 0.5 from both its neighbours
    reference = trace((0.0, 0.0), (1.25, 5.0), (1.75, 5.0), (2.5, 0.0), (3.25, 5.0), (4.0, 0.0))
    comparison = deviation(result, reference, tolerance=0.0, events=events, margin=0.25)
    assert comparison.passed and comparison.compared == 3 and comparison.skipped == 3
    assert not deviation(result, reference, tolerance=0.0, events=events, margin=0.125).passed


@pytest.mark.parametrize("label", ["reference", "result"])
@pytest.mark.parametrize("times", [[], [0.0, 1.0, 0.5]])
def test_times_that_are_empty_or_go_back_are_refused(label, times):
    bad = trace(*[(t, 0.0) for t in times])
    good = trace((0.0, 0.0), (1.0, 0.0))
    result, reference = (good, bad) if label == "reference" else (bad, good)
    with pytest.raises(ValueError, match=f"the {label} times must be non-empty and non-decreasing"):
        deviation(result, reference)


def test_a_comparison_is_a_value_that_cannot_be_altered():
    line = trace((0.0, 0.0), (1.0, 1.0))
    comparison = deviation(line, line)
    with pytest.raises(dataclasses.FrozenInstanceError):
        comparison["y"].passed = False
    with pytest.raises(dataclasses.FrozenInstanceError):
        comparison.passed = False
    assert {comparison["y"]} == {deviation(line, line)["y"]}  # equal values, hashable

"""The real FMUs, co-simulated by the master, against the independent closed-form reference traces."""

from __future__ import annotations

import numpy as np
import pytest

from harness import reference
from harness.cosim import compare
from harness.cosim.master import Master
from harness.scenario import approach_and_touch_system

SCENARIOS = {  # reference scenario: (strategy, start values)
    "fig2": (0, {"plant.delta": 0.2}),
    "fig3": (1, {}),
    "fig4": (2, {}),
    "fig5": (3, {}),
    "fig6": (4, {}),
}
SIGNALS = {"x1": "plant.x1", "x2": "plant.x2", "v": "plant.v", "Fc": "plant.Fc", "Q": "controller.Q"}
TOLERANCES = {"x1": 1e-8, "x2": 1e-8, "v": 1e-7, "Fc": 1e-6, "Q": 1e-9}


def reference_events(name):
    return [event["time"] for event in reference.scenario_metadata(name)["events"]]


def compare_with_reference(result, name):
    return compare.compare_traces(result.values, reference.scenario_trace(name), SIGNALS, TOLERANCES,
                                  reference_events(name),
                                  event_margin=reference.scenario_metadata(name)["event_margin"])


def cosimulate(built_fmus, name, step=1e-3):
    strategy, start_values = SCENARIOS[name]
    system = approach_and_touch_system(strategy, start_values, built_fmus["ContactPlant"],
                                       built_fmus["BangBangController"])
    return Master(system, step=step).simulate(0.0, reference.scenario_metadata(name)["stop_time"])


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_cosimulation_matches_the_reference(built_fmus, name):
    result = cosimulate(built_fmus, name)
    comparison = compare_with_reference(result, name)
    print(f"\n{name}:\n{comparison}")
    assert comparison.passed, str(comparison)
    located = [event.time for event in result.statistics.events]
    assert compare.compare_event_times(located, reference_events(name), 1e-9) == []


def test_the_comparison_rejects_a_late_contact(built_fmus):
    """The same FMUs with the contact 1e-3 s late (the block starts 1e-3 s of travel further back)."""
    v_a = reference.scenario_metadata("fig6")["v_approach"]
    system = approach_and_touch_system(4, {"plant.x1_start": -1e-3 * v_a}, built_fmus["ContactPlant"],
                                       built_fmus["BangBangController"])
    late = Master(system, step=1e-3).simulate(0.0, 1.5)
    comparison = compare_with_reference(late, "fig6")
    assert not comparison.passed
    assert not comparison["x2"].passed and comparison["x2"].max_deviation > 1e-4
    assert compare.compare_event_times([e.time for e in late.statistics.events], reference_events("fig6"), 1e-9)


def test_the_comparison_rejects_a_one_percent_parameter_error(built_fmus):
    system = approach_and_touch_system(2, {"plant.k": 101.0}, built_fmus["ContactPlant"],
                                       built_fmus["BangBangController"])
    off = Master(system, step=1e-3).simulate(0.0, 1.5)
    comparison = compare_with_reference(off, "fig4")
    assert not comparison.passed and not comparison["Fc"].passed


@pytest.mark.parametrize("signal", sorted(SIGNALS))
def test_the_tube_rejects_twice_its_tolerance_and_accepts_half(signal):
    """The fig6 reference against itself with one signal shifted: a tube that is wider than it says (or a
    comparison that skips samples) would let the doubled shift pass."""
    trace = reference.scenario_trace("fig6")
    for factor, should_pass in ((2.0, False), (0.5, True)):
        shifted = trace.copy()
        shifted[signal] = shifted[signal] + factor * TOLERANCES[signal]
        result = np.zeros(len(trace), dtype=[("time", float), *[(name, float) for name in SIGNALS.values()]])
        result["time"] = trace["time"]
        for ref_name, res_name in SIGNALS.items():
            result[res_name] = shifted[ref_name]
        comparison = compare.compare_traces(result, trace, SIGNALS, TOLERANCES, reference_events("fig6"),
                                            event_margin=reference.scenario_metadata("fig6")["event_margin"])
        assert comparison[signal].passed is should_pass, (factor, str(comparison))
        assert comparison[signal].max_deviation == pytest.approx(factor * TOLERANCES[signal], rel=1e-6)
        assert all(comparison[other].passed for other in SIGNALS if other != signal)

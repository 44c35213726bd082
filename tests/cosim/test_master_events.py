"""The master's event logic on small FMUs of the tests' own, apart from the contact physics."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from pythonfmu import FmuBuilder

from harness.cosim import events
from harness.cosim.master import Connection, EventIndicator, Instance, Master, MasterError, System

TEST_FMUS = Path(__file__).resolve().parents[1] / "fmus"


@pytest.fixture(scope="session")
def test_fmus(tmp_path_factory):
    dest = tmp_path_factory.mktemp("test_fmus")
    return {script.stem: FmuBuilder.build_FMU(script, dest=dest, canGetAndSetFMUstate=True)
            for script in sorted(TEST_FMUS.glob("*.py"))}


# --- pure functions -------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("previous", "current", "direction", "is_real", "expected"),
    [(1.0, -1.0, 0, True, -1), (-1.0, 1.0, 0, True, 1), (0.5, 0.0, 0, True, -1), (0.0, 0.3, 0, True, 1),
     (0.2, 0.4, 0, True, 0), (0.0, 0.0, 0, True, 0), (1.0, -1.0, 1, True, 0), (1.0, -1.0, -1, True, -1),
     (0, 1, 0, False, 1), (3, 2, 0, False, -1), (2, 2, 0, False, 0), (False, True, -1, False, 0)],
)
def test_crossed_on_literal_samples(previous, current, direction, is_real, expected):
    assert events.crossed(previous, current, direction, is_real) == expected


def test_crossed_reads_a_real_indicator_in_both_directions_by_default():
    assert events.crossed(0.2, 0.4) == 0  # a Real signal that rises without changing sign: no event
    assert events.crossed(1.0, -1.0) == -1 and events.crossed(-1.0, 1.0) == 1


def test_locate_converges_fast_on_a_sign_change():
    root = math.acos(0.2) / 3

    def f(s):
        return math.cos(3 * s) - 0.2

    lo, hi, trials = events.locate(lambda s: (f(s) < 0, f(s)), 0.0, f(0.0), 1.0, f(1.0), 1e-10)
    assert lo <= root <= hi and hi - lo <= 1e-10
    assert trials < 15  # bisection would need 34


def test_locate_on_a_signal_clamped_at_zero_after_the_event():
    root = (-1 + math.sqrt(1 + 1.2)) / 2

    def gap(s):
        return max(0.3 - s - s * s, 0.0)

    lo, hi, trials = events.locate(lambda s: (gap(s) <= 0, gap(s)), 0.0, gap(0.0), 1.0, 0.0, 1e-10)
    assert lo <= root <= hi and hi - lo <= 1e-10
    assert trials < 20


def test_locate_without_values_bisects():
    lo, hi, trials = events.locate(lambda s: (s >= 0.123456789, None), 0.0, None, 1.0, None, 1e-10)
    assert lo <= 0.123456789 <= hi and hi - lo <= 1e-10 and trials <= 35


def locate_on(signal, tolerance):
    """``events.locate`` on ``signal`` over [0, 1]: an event is a change of its sign (-1, 0, +1)."""
    start = signal(0.0)

    def event_at(s):
        value = signal(s)
        return events.sign(value) != events.sign(start), value

    return events.locate(event_at, 0.0, start, 1.0, signal(1.0), tolerance)


@pytest.mark.parametrize(("name", "signal", "tolerance", "measured"), [
    # gaps that reach zero and stay there (the contact's): extrapolated to their zero, closed just after it
    ("quadratic gap", lambda s: max(0.3 - s - s * s, 0.0), 1e-10, 12),
    ("linear gap", lambda s: max(0.6 - s, 0.0), 1e-10, 10),
    ("cubic gap", lambda s: max(0.2 - s * s * s, 0.0), 1e-10, 12),
    ("cubic gap, coarser", lambda s: max(0.37 - s * s * s, 0.0), 1e-8, 12),
    ("gap at rest, then closing", lambda s: min(0.3, max(0.0, 0.8 - s)), 1e-10, 11),
    # sign changes: Illinois, bisection where it stalls
    ("steep power", lambda s: (s * s * s * s) * (s * s * s * s) - 0.5, 1e-10, 21),
    ("root near the regula falsi point", lambda s: (0.5 - s) * (0.2 + 5 * s), 1e-6, 11),
    # straight lines, whose root a trial hits exactly (0 there): closed half a tolerance before it (were 5, 6)
    ("straight line, root hit by a trial", lambda s: s - 0.5, 1e-10, 2),
    ("straight line, root at the end", lambda s: 1.0 - s, 1e-10, 2),
])
def test_locate_needs_no_more_trials_than_measured(name, signal, tolerance, measured):
    """Every trial is a rollback and a step of every FMU: a slip in the locator that costs even one trial more on
    these signals fails (bisection would need 20 to 34; the signals are plain arithmetic, the same everywhere)."""
    lo, hi, trials = locate_on(signal, tolerance)
    assert hi - lo <= tolerance and events.crossed(signal(lo), signal(hi)) != 0
    assert trials <= measured


def test_locate_on_a_triple_root_needs_at_most_half_again_what_bisection_needs():
    """Regula falsi stalls on a root where the signal is flat (measured: 48 trials; bisection needs 34)."""
    lo, hi, trials = locate_on(lambda s: (s - 0.35) * (s - 0.35) * (s - 0.35), 1e-10)
    assert lo <= 0.35 <= hi and hi - lo <= 1e-10
    assert trials <= 1.5 * 34


def test_locate_bisects_an_integer_indicator_in_exactly_log2_trials():
    lo, hi, trials = events.locate(lambda s: (s >= 0.123456789, None), 0.0, None, 1.0, None, 2.0 ** -10)
    assert (lo, hi, trials) == (0.123046875, 0.1240234375, 10)  # the bracket is exactly the tolerance wide


def test_locate_gives_up_after_200_trials_and_says_so():
    calls = []

    def event_at(s):
        calls.append(s)
        return s >= 0.5, None

    with pytest.raises(RuntimeError, match=r"did not converge in 200 trials: bracket \[0.49999999999999994, 0.5\]"):
        events.locate(event_at, 0.0, None, 1.0, None, 0.0)  # no bracket of two floats is 0 wide
    assert len(calls) == 200


def test_a_trial_is_kept_a_thousandth_of_the_bracket_inside_it():
    """A regula falsi point closer to an end than that would shrink the bracket by next to nothing."""
    assert events.next_trial(events.Bracket(0.0, 1.0, 1.0, -1000.0)) == 0.001
    assert events.next_trial(events.Bracket(0.0, 1.0, 1.0, -1.0)) == 0.5


# --- through FMUs ---------------------------------------------------------------------------------------


def sine_system(fmus, omega=7.0, bias=-0.3, direction=0, with_counter=False):
    indicators = [EventIndicator("sine.y", direction)]
    if with_counter:
        indicators.append(EventIndicator("sine.crossings"))
    return System(
        instances=[Instance("sine", fmus["CrossingSine"], {"omega": omega, "bias": bias}),
                   Instance("latch", fmus["InputLatch"])],
        connections=[Connection("sine.y", "latch.u")],
        indicators=indicators,
    )


def sine_zeros(omega, bias, stop):
    """Zeros of sin(omega t) + bias in (0, stop), with their direction."""
    base = math.asin(-bias)
    zeros = []
    for k in range(-1, int(omega * stop / math.pi) + 2):
        for phase, direction in ((base + 2 * math.pi * k, +1), (math.pi - base + 2 * math.pi * k, -1)):
            t = phase / omega
            if 0 < t < stop:
                zeros.append((t, direction))
    return sorted(zeros)


@pytest.mark.parametrize("step", [0.1, 0.01])
def test_state_events_are_located_to_the_tolerance(test_fmus, step):
    result = Master(sine_system(test_fmus), step=step, tolerance=1e-10).simulate(0.0, 3.0)
    expected = sine_zeros(7.0, -0.3, 3.0)
    located = [(e.time, e.direction) for e in result.statistics.events if e.kind == "state"]
    assert len(located) == len(expected)
    for (t, direction), (t_ref, d_ref) in zip(located, expected):
        assert direction == d_ref
        assert t_ref <= t <= t_ref + 1.01e-10  # the master steps onto the end of the bracket, after the zero
    # the feedthrough FMU saw the first positive input at the first rising zero
    assert result["latch.t_seen"][-1] == pytest.approx(expected[0][0], abs=1.01e-10)


def test_direction_filter_keeps_only_falling_crossings(test_fmus):
    result = Master(sine_system(test_fmus, direction=-1), step=0.01).simulate(0.0, 3.0)
    located = [e.direction for e in result.statistics.events]
    assert located and set(located) == {-1}


def test_event_rows_repeat_the_event_time(test_fmus):
    result = Master(sine_system(test_fmus), step=0.05).simulate(0.0, 1.0)
    times = result["time"]
    event_time = result.statistics.events[0].time
    assert np.count_nonzero(times == event_time) == 2
    before, after = np.flatnonzero(times == event_time)
    assert result["sine.y"][before] * result["sine.y"][after] <= 0
    assert np.all(np.diff(times) >= 0)


def test_several_events_in_one_step_are_all_located_with_a_counter(test_fmus):
    # omega = 40: zeros 0.04-0.12 s apart, so a step of 0.5 s holds several.  A sign alone cannot see an
    # even number of crossings in a step, nor say which of several is first; a monotone counter can.
    system = sine_system(test_fmus, omega=40.0, bias=-0.5, with_counter=True)
    result = Master(system, step=0.5).simulate(0.0, 1.0)
    expected = sine_zeros(40.0, -0.5, 1.0)
    located = [e.time for e in result.statistics.events]
    assert len(located) == len(expected) == 13
    assert max(abs(a - b) for a, (b, _) in zip(located, expected)) <= 1.01e-10


def test_a_sign_alone_misses_an_even_number_of_crossings_in_one_step(test_fmus):
    result = Master(sine_system(test_fmus, omega=40.0, bias=-0.5), step=0.5).simulate(0.0, 1.0)
    assert len(result.statistics.events) < 13


def test_time_events_are_stepped_onto(test_fmus):
    system = System(instances=[Instance("stairs", test_fmus["Staircase"], {"offset": 0.013, "period": 0.1})],
                    time_events=["stairs.next_event_time"])
    result = Master(system, step=0.03).simulate(0.0, 0.5)
    times = [e.time for e in result.statistics.events]
    assert times == pytest.approx([0.013 + 0.1 * k for k in range(5)], abs=1e-15)
    # at each switch: the held level, then the new one, at the same time
    for k, t in enumerate(times):
        rows = np.flatnonzero(result["time"] == t)
        assert list(result["stairs.level"][rows]) == [k, k + 1]
    # the counter grid is kept between events
    grid = [t for t in result["time"] if t not in times]
    assert all(abs(t / 0.03 - round(t / 0.03)) < 1e-9 or t == 0.5 for t in grid)


def test_fixed_step_sees_time_events_late(test_fmus):
    system = System(instances=[Instance("stairs", test_fmus["Staircase"])], time_events=["stairs.next_event_time"])
    result = Master(system, step=0.03, fixed_step=True).simulate(0.0, 0.5)
    levels, times = result["stairs.level"], result["time"]
    first_switch = times[np.argmax(levels > 0)]
    assert first_switch == pytest.approx(0.03)  # 0.017 s late
    assert result.statistics.events == []


def test_fixed_step_detects_state_events_at_communication_points(test_fmus):
    result = Master(sine_system(test_fmus), step=0.01, fixed_step=True).simulate(0.0, 3.0)
    expected = sine_zeros(7.0, -0.3, 3.0)
    detected = [e.time for e in result.statistics.events]
    assert len(detected) == len(expected)
    lateness = [t - t_ref for t, (t_ref, _) in zip(detected, expected)]
    assert min(lateness) >= 0 and max(lateness) <= 0.01 + 1e-12 and max(lateness) > 1e-4
    assert result.statistics.rollbacks == 0


def test_unknown_variable_names_close_matches(test_fmus):
    system = System(instances=[Instance("sine", test_fmus["CrossingSine"])], indicators=[EventIndicator("sine.yy")])
    with pytest.raises(MasterError, match=r"no variable 'yy'.*close names: y"):
        Master(system).simulate(0.0, 1.0)


def test_missing_fmu_file_is_named(tmp_path):
    system = System(instances=[Instance("ghost", tmp_path / "nothing.fmu")])
    with pytest.raises(MasterError, match="nothing.fmu.*does not exist"):
        Master(system).simulate(0.0, 1.0)


def test_bad_step_and_times_are_rejected():
    with pytest.raises(ValueError, match="step = -0.1"):
        Master(System(instances=[]), step=-0.1)
    with pytest.raises(ValueError, match="stop time"):
        Master(System(instances=[])).simulate(1.0, 0.5)


def test_an_fmu_that_cannot_roll_back_gets_communication_point_detection_and_a_warning(tmp_path):
    plain = FmuBuilder.build_FMU(TEST_FMUS / "CrossingSine.py", dest=tmp_path)  # canGetAndSetFMUstate=false
    system = System(instances=[Instance("sine", plain, {"omega": 7.0, "bias": -0.3})],
                    indicators=[EventIndicator("sine.y")])
    with pytest.warns(UserWarning, match=r"\['sine'\] cannot get and set their state"):
        result = Master(system, step=0.01).simulate(0.0, 1.0)
    detected = [e.time for e in result.statistics.events]
    expected = [t for t, _ in sine_zeros(7.0, -0.3, 1.0)]
    assert len(detected) == len(expected) and result.statistics.rollbacks == 0
    assert all(0 <= t - t_ref <= 0.01 + 1e-12 for t, t_ref in zip(detected, expected))
    assert all(abs(t / 0.01 - round(t / 0.01)) < 1e-9 for t in detected)  # on the grid


def test_time_events_on_grid_points_are_recorded_too(test_fmus):
    system = System(instances=[Instance("stairs", test_fmus["Staircase"], {"offset": 0.1, "period": 0.1})],
                    time_events=["stairs.next_event_time"])
    result = Master(system, step=0.05).simulate(0.0, 0.45)
    times = [e.time for e in result.statistics.events]
    assert times == pytest.approx([0.1, 0.2, 0.3, 0.4], abs=1e-15)
    for k, t in enumerate(times):
        rows = np.flatnonzero(result["time"] == t)
        assert list(result["stairs.level"][rows]) == [k, k + 1]


@pytest.mark.parametrize(
    ("name", "cap"),
    # measured: 12, 12, 9, 9 trials; without the Illinois halving 17, 15, 12, 21
    [("convex rising", 13), ("convex falling", 13), ("concave rising", 10), ("concave falling", 10)],
)
def test_locate_needs_few_trials_on_curved_signals(name, cap):
    signal = {
        "convex rising": lambda s: math.exp(3 * s) - 5.0,
        "convex falling": lambda s: math.exp(-3 * s) - 0.3,
        "concave rising": lambda s: 0.6 - (1 - s) ** 2,
        "concave falling": lambda s: 0.8 - s * s - 0.5 * s,
    }[name]
    start = signal(0.0)

    def event_at(s):
        value = signal(s)
        return (value > 0) if start < 0 else (value < 0), value

    lo, hi, trials = events.locate(event_at, 0.0, start, 1.0, signal(1.0), 1e-10)
    assert hi - lo <= 1e-10 and signal(lo) * signal(hi) <= 0
    assert trials <= cap


@pytest.mark.parametrize("guess_error", [0.0, 3e-11, -2e-3, 5e-3])
def test_locate_tries_a_guess_first_and_verifies_it(guess_error):
    """An FMU's own event time closes the bracket in two trials when it is right (to within the tolerance);
    a wrong one costs at most two trials more than none, and the result is right either way."""
    root = math.acos(0.2) / 3

    def f(s):
        return math.cos(3 * s) - 0.2

    def event_at(s):
        return f(s) < 0, f(s)

    lo, hi, trials = events.locate(event_at, 0.0, f(0.0), 1.0, f(1.0), 1e-10, guess=root + guess_error)
    _, _, unguided = events.locate(event_at, 0.0, f(0.0), 1.0, f(1.0), 1e-10)
    assert lo <= root <= hi and hi - lo <= 1e-10
    if abs(guess_error) < 0.05e-10:
        assert trials == 2
    else:
        assert trials <= unguided + 2


@pytest.mark.parametrize(("strategy", "start_values", "stop"), [
    (4, {}, 1.0),  # the paper's Fig. 6
    (0, {"plant.delta": 0.2, "plant.c": 0.0, "controller.c": 0.0}, 10.0),  # Fig. 2 with an elastic bumper
])
def test_event_hints_cut_the_trials_per_state_event_and_keep_the_instants(built_fmus, strategy, start_values, stop):
    from dataclasses import replace

    from harness.scenario import approach_and_touch_system

    system = approach_and_touch_system(strategy, start_values, built_fmus["ContactPlant"],
                                       built_fmus["BangBangController"])
    hinted = Master(system, step=1e-2).simulate(0.0, stop).statistics
    unhinted = Master(replace(system, event_hints=[]), step=1e-2).simulate(0.0, stop).statistics
    assert hinted.location_trials / hinted.rollbacks <= 4.0  # measured 2.00 for both
    assert unhinted.location_trials / unhinted.rollbacks >= 8.0  # measured 9 and 17.9
    assert [e.kind for e in hinted.events] == [e.kind for e in unhinted.events]
    assert len([e for e in hinted.events if e.kind == "state"]) >= (1 if strategy else 20)
    for a, b in zip(hinted.events, unhinted.events):
        assert a.indicator == b.indicator and abs(a.time - b.time) <= 1e-10

"""The controller's switching law (fmu_src/controller/bangbang_schedule.py) as the controller FMU applies it:
which force level, phase and next switch time it reports at a given time."""

from __future__ import annotations

import math
import sys

import pytest

from harness.fmu_sources import model_module

schedule_module = model_module("bangbang_schedule")
SCHEDULE = schedule_module.Schedule(levels=(-10.0, 10.0, -10.0, 5.0), switch_times=(0.1, 0.5, 0.6),
                                    before_contact=2.5)
T_CONTACT = 1.0


def test_before_contact_the_approach_force_applies_and_no_switch_is_pending():
    output = schedule_module.control_output(SCHEDULE, None, 3.0)
    assert (output.Q, output.phase, output.next_event_time) == (2.5, 0, math.inf)


@pytest.mark.parametrize(("time", "Q", "phase", "next_event"), [
    (1.0, -10.0, 1, 1.1), (1.05, -10.0, 1, 1.1), (1.1, 10.0, 2, 1.5), (1.55, -10.0, 3, 1.6), (1.6, 5.0, 4, math.inf),
])
def test_after_contact_each_level_applies_from_its_switch_on(time, Q, phase, next_event):
    output = schedule_module.control_output(SCHEDULE, T_CONTACT, time)
    assert (output.Q, output.phase, output.next_event_time) == (Q, phase, next_event)


def test_after_the_last_switch_the_final_level_holds_and_nothing_is_pending():
    output = schedule_module.control_output(SCHEDULE, T_CONTACT, 1.0 + 0.6)
    assert (output.Q, output.phase, output.next_event_time) == (5.0, 4, math.inf)
    later = schedule_module.control_output(SCHEDULE, T_CONTACT, 100.0)
    assert (later.Q, later.phase, later.next_event_time) == (5.0, 4, math.inf)


def test_the_next_event_is_the_next_switch_in_absolute_time():
    assert schedule_module.control_output(SCHEDULE, T_CONTACT, 1.2).next_event_time == T_CONTACT + 0.5


def test_a_switch_applies_up_to_eight_ulps_early_and_not_earlier():
    """A master that reaches t_contact + t_i by adding step sizes lands a few ulps short of it."""
    at = T_CONTACT + 0.1
    ulp = math.ulp(at)
    assert schedule_module.control_output(SCHEDULE, T_CONTACT, at - 4 * ulp).phase == 2
    assert schedule_module.control_output(SCHEDULE, T_CONTACT, at - 64 * ulp).phase == 1
    assert schedule_module.time_slack(1.0) == 8 * sys.float_info.epsilon  # 8 eps at |t| <= 1, relative beyond
    assert schedule_module.time_slack(0.25) == schedule_module.time_slack(1.0)
    assert schedule_module.time_slack(-4.0) == 4 * schedule_module.time_slack(1.0)


def test_the_switches_a_step_passes_over_are_those_strictly_inside_it():
    passed = schedule_module.switches_passed
    assert passed(SCHEDULE, None, 0.0, 10.0) == []
    assert passed(SCHEDULE, T_CONTACT, 1.0, 1.55) == [1.1, 1.5]
    assert passed(SCHEDULE, T_CONTACT, 1.1, 1.5) == []  # a step from one switch to the next passes none
    assert passed(SCHEDULE, T_CONTACT, 1.0, 2.0) == [1.1, 1.5, 1.6]

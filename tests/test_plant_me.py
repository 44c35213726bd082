"""The Model Exchange form of the plant and the controller's contact detection (FMI 3.0 editions), as plain
functions on literal values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from harness import reference
from harness.fmu_sources import model_module

me = model_module("contact_plant_me")
physics = model_module("contact_plant_physics")
contact = model_module("bangbang_contact")

PAPER = physics.PlantParameters(m=1.0, k=100.0, c=2.0, delta=0.1, force_tolerance=1e-6)
ELASTIC = physics.PlantParameters(m=1.0, k=100.0, c=0.0, delta=0.1, force_tolerance=1e-6)


def free(x1, x2, v, **fields):
    return physics.PlantState(x1, x2, v, in_contact=False, **fields)


def touching(x2, v, params=PAPER, **fields):
    return physics.PlantState(params.delta - x2, x2, v, in_contact=True, **fields)


def test_right_hand_side_in_each_mode():
    assert me.derivatives(free(0.05, -0.01, 0.5), 3.0, PAPER) == (0.5, 0.5, 3.0)  # x2' = -(k/c) x2
    assert me.derivatives(free(0.05, 0.0, 0.5), 3.0, ELASTIC) == (0.5, 0.0, 3.0)  # c = 0: x2 stays 0
    x1, x2, v = me.derivatives(touching(-0.02, 0.4), 3.0, PAPER)
    assert (x1, x2) == (0.4, -0.4) and v == pytest.approx(100 * -0.02 - 2 * 0.4 + 3.0, abs=1e-15)


def test_event_indicators_are_constant_where_they_play_no_part():
    assert me.event_indicators(free(0.05, -0.01, 0.5), 3.0, PAPER) == (pytest.approx(0.06, abs=1e-16), 1.0, 1.0)
    onset, force, rate = me.event_indicators(touching(-0.02, 0.4), 3.0, PAPER)
    assert onset == 1.0 and force == pytest.approx(2.8, abs=1e-14)  # Fc = -k x2 + c v
    assert rate == pytest.approx(100 * 0.4 + 2 * (100 * -0.02 - 2 * 0.4 + 3.0), abs=1e-12)  # k v + c v'


@pytest.mark.parametrize(("x2", "v", "Q", "expected"), [
    (0.0, -1.0, 0.0, -10.0),  # c = 0: Fc = -k sin(wt)/w from the lift-off instant, bottom -k/w
    (0.0, -1.0, 5.0, 5.0 - 5.0 * math.sqrt(5.0)),  # Q - k sqrt(u0^2 + (v/w)^2), u0 = Q/k
    (0.0, 1.0, 0.0, 0.0),  # rising (the onset of an elastic impact): the bottom is now
    (-0.05, 0.0, 5.0, 5.0),  # at rest on the wall
    (1e-7, 0.0, 0.0, -1e-5),  # at the bottom of a dip (v = 0, Fc = -k x2): the bottom is now, not the next top
])
def test_dip_minimum_of_the_elastic_contact(x2, v, Q, expected):
    assert me.dip_minimum(touching(x2, v, ELASTIC), Q, ELASTIC) == pytest.approx(expected, abs=1e-12)


def test_dip_minimum_of_the_damped_contact_against_the_reference_closed_form():
    plant = reference.Plant(1.0, 100.0, 2.0, 0.1)  # independent of fmu_src
    x2, v, Q = 0.01, -0.8, 3.0  # Fc = -1 - 1.6 < 0 and falling
    bottom = _reference_dip_bottom(plant, x2, v, Q, np.arange(40_000) * 1e-5)
    assert me.dip_minimum(touching(x2, v), Q, PAPER) == pytest.approx(bottom, abs=1e-7)


def test_lift_off_puts_the_bumper_where_fc_is_zero_and_the_gap_just_open():
    state = touching(0.0123, 0.5, impacts=2, min_contact_force=0.3)
    after = me.lift_off(state, PAPER)
    assert after.x2 == 2.0 * 0.5 / 100.0 and not after.in_contact and after.impacts == 2
    assert after.min_contact_force == 0.0
    gap = PAPER.delta - after.x1 - after.x2
    assert 0.0 < gap <= 4 * math.ulp(PAPER.delta)  # the onset indicator starts above 0, at a few ulps
    elastic = me.lift_off(touching(0.0, -1.0, ELASTIC), ELASTIC)
    assert elastic.x2 == 0.0  # c = 0: the bumper at rest at once
    assert ELASTIC.delta - elastic.x1 - elastic.x2 > 0.0  # x1 = delta alone would leave the gap at exactly 0


def test_onset_puts_the_bumper_on_the_wall_and_counts_it():
    after = me.onset(free(0.1 - 0.004 + 1e-13, 0.004, 1.0, impacts=1), PAPER)
    assert after.in_contact and after.impacts == 2 and after.x1 == 0.1 - 0.004
    assert after.min_contact_force == pytest.approx(-100 * 0.004 + 2 * 1.0, abs=1e-14)


@pytest.mark.parametrize(("state", "Q", "params", "change"), [
    (touching(0.0, -1.0, ELASTIC), 0.0, ELASTIC, "lift-off"),  # a dip to -10 N
    (touching(0.0, -5e-8, ELASTIC), 0.0, ELASTIC, None),  # a dip to -5e-7 N, within 1e-6 N: a graze, held
    (touching(0.0, 1.0, ELASTIC), 0.0, ELASTIC, None),  # Fc = 0 but rising
    (touching(-0.01, 0.5), 0.0, PAPER, None),  # Fc = 2 N > 0
    (free(0.1, 0.0, 1.0), 0.0, PAPER, "contact"),  # on the wall, moving into it: c v = 2 N
    (free(0.1, 0.0, 1e-7), 0.0, PAPER, "contact"),  # an impact force of 2e-7 N, within the tolerance, rising
    (free(0.1, 0.0, 1e-7), -1.0, PAPER, None),  # the same, falling: a touch, not an impact
    (free(0.1 - 1e-9, 0.0, 1.0), 0.0, PAPER, None),  # not on the wall yet
    (free(0.1, 0.0, 0.0), 5.0, PAPER, "contact"),  # pressed against the wall from rest (Fc' = c Q/m > 0)
    (free(0.1 - 0.01, 0.01, 1.0), 0.0, PAPER, "contact"),  # the bumper still out by 1 cm: its tip on the wall
    (free(0.1 - 0.01 - 1e-9, 0.01, 1.0), 0.0, PAPER, None),  # ... and 1 nm short of it
    (touching(1e-7, 0.0, ELASTIC), 0.0, ELASTIC, "lift-off"),  # at the bottom of a dip to -1e-5 N (Q changed in it)
    (touching(-0.005, -1.0, ELASTIC), 0.0, ELASTIC, None),  # Fc = 0.5 N, falling into a deep dip: held until Fc = 0
])
def test_event_update_switches_by_the_physics_rules(state, Q, params, change):
    outcome = me.event_update(state, Q, params)
    assert outcome.change == change
    assert outcome.state.in_contact == (state.in_contact != (change is not None))


def test_a_graze_is_an_impact_when_the_tolerance_is_smaller_than_its_depth():
    params = physics.PlantParameters(m=1.0, k=100.0, c=0.0, delta=0.1, force_tolerance=1e-7)
    assert me.event_update(touching(0.0, -5e-8, params), 0.0, params).change == "lift-off"


def test_fc_min_between_events_is_the_smaller_of_its_value_at_the_last_event_and_now():
    assert me.smallest_force(touching(-0.01, 0.5, min_contact_force=1.5), PAPER) == 1.5
    assert me.smallest_force(touching(-0.01, 0.1, min_contact_force=1.5), PAPER) == pytest.approx(1.2, abs=1e-14)
    assert me.smallest_force(free(0.0, 0.0, 1.0, min_contact_force=-0.0), PAPER) == 0.0


def test_the_controller_latches_contact_once_and_its_indicator_turns_positive_exactly_then():
    assert contact.detected_contact(None, 0.0, 0.0, 0.3) is None  # at the threshold is not above it
    assert contact.detected_contact(None, 1e-300, 0.0, 0.3) == 0.3
    assert contact.detected_contact(0.2, 0.0, 0.0, 0.3) == 0.2  # latched for good
    assert contact.contact_indicator(None, 0.0, 0.0) == -1.0  # strictly negative on the threshold
    assert contact.contact_indicator(None, 0.4, 0.5) == pytest.approx(-1.1)
    assert contact.contact_indicator(None, 0.7, 0.5) == pytest.approx(0.2)
    assert contact.contact_indicator(0.2, -3.0, 0.5) == 1.0  # latched: no more events


def _bottom_before_the_first_rise(forces) -> float:
    """The smallest of densely sampled forces before they first rise: the dip's bottom."""
    first_rise = next((i for i in range(1, len(forces)) if forces[i] > forces[i - 1]), len(forces))
    return min(forces[:first_rise])


def _reference_dip_bottom(plant, x2, v, Q, times) -> float:
    """The bottom of the dip ahead in contact, from the reference's closed form sampled at ``times``."""
    x2s, xds, _ = plant.contact(x2, -v, Q, times)
    return _bottom_before_the_first_rise(plant.contact_force(x2s, xds))


def test_dip_minimum_of_a_slow_plant_whose_period_is_longer_than_2_pi_seconds():
    """omega_d < 1 rad/s (m = 1, k = 1, c = 0.1): the dip's bottom against the reference's closed form."""
    params = physics.PlantParameters(m=1.0, k=1.0, c=0.1, delta=0.1, force_tolerance=1e-6)
    plant = reference.Plant(1.0, 1.0, 0.1, 0.1)  # independent of fmu_src
    x2, v, Q = 0.01, -0.8, 0.3
    bottom = _reference_dip_bottom(plant, x2, v, Q, np.linspace(0.0, 4.0, 400_001))
    assert me.dip_minimum(touching(x2, v, params), Q, params) == pytest.approx(bottom, abs=1e-8)


def test_dip_minimum_of_a_critically_damped_plant():
    """zeta = 1 exactly (m = 1, k = 1, c = 2: omega_d = 0): w = exp(-t) (w0 + (w0' + w0) t), Fc = Q + w."""
    params = physics.PlantParameters(m=1.0, k=1.0, c=2.0, delta=0.1, force_tolerance=1e-6)
    x2, v, Q = 0.01, 0.5, 0.3
    w0 = -x2 - Q + 2.0 * v  # -k u0 - c u0', u0 = x2 + Q/k, u0' = -v
    u0, du0 = x2 + Q, -v
    dw0 = -du0 - 2.0 * (-2.0 * du0 - u0)  # -k u0' - c u0'', u0'' = -2 sigma u0' - omega_n^2 u0

    def force(t):
        return Q + math.exp(-t) * (w0 + (dw0 + w0) * t)

    assert dw0 < 0.0  # falling
    bottom = _bottom_before_the_first_rise([force(t) for t in np.linspace(0.0, 10.0, 200_001)])
    assert me.dip_minimum(touching(x2, v, params), Q, params) == pytest.approx(bottom, abs=1e-9)

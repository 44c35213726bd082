"""The per-scenario measures of the contact application, on hand-made rows and on the paper's Fig. 6."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from harness.cosim.delay import DelayedInputMaster
from harness.cosim.master import Master, SimulationResult, Statistics
from harness.outcomes import contact_outcomes
from harness.scenario import approach_and_touch_system

REFERENCE = Path(__file__).resolve().parent / "reference"


def _result(time, Fc, in_contact, impacts, x2, Fc_min=None, k=100.0, Fd=5.0):
    n = len(time)
    dtype = [("time", float), ("plant.x2", float), ("plant.Fc", float), ("plant.Fc_min", float),
             ("plant.in_contact", bool), ("plant.impacts", int)]
    values = np.zeros(n, dtype=dtype)
    values["time"], values["plant.x2"], values["plant.Fc"] = time, x2, Fc
    values["plant.Fc_min"] = Fc if Fc_min is None else Fc_min
    values["plant.in_contact"], values["plant.impacts"] = in_contact, impacts
    return SimulationResult(values, Statistics({}), [], parameters={"controller.Fd": Fd, "plant.k": k})


def test_measures_on_hand_made_rows():
    # touch at 0.2, lift off after 0.4, touch again at 0.5, then inside the 2 % band from 0.7 on
    time = [0.0, 0.2, 0.3, 0.4, 0.45, 0.5, 0.6, 0.7, 0.8, 0.9]
    Fc = [0.0, 7.0, 12.0, 0.5, 0.0, 3.0, 5.5, 5.09, 4.95, 5.02]
    Fc_min = [math.inf, 7.0, 7.0, 0.5, 0.5, 3.0, 3.0, 3.0, 3.0, 3.0]
    contact = [False, True, True, True, False, True, True, True, True, True]
    impacts = [0, 1, 1, 1, 1, 2, 2, 2, 2, 2]
    x2 = [0.0] * 9 + [-0.0502]
    measured = contact_outcomes(_result(time, Fc, contact, impacts, x2, Fc_min))
    assert measured == {"impacts": 2, "lift_offs": 1, "min_contact_force": 0.0, "peak_contact_force": 12.0,
                        "contact_time": 0.2, "settle_time": 0.7, "x2_at_stop_minus_rest": pytest.approx(-0.0002),
                        "Fc_at_stop_minus_Fd": pytest.approx(0.02)}


def test_min_force_in_contact_comes_from_fc_min_between_samples():
    time = [0.0, 0.1, 0.2, 0.3]
    measured = contact_outcomes(_result(time, [0.0, 6.0, 4.0, 5.0], [False, True, True, True], [0, 1, 1, 1],
                                        [0.0, 0, 0, -0.05], Fc_min=[math.inf, 6.0, 0.25, 0.25]))
    assert measured["min_contact_force"] == 0.25
    assert measured["lift_offs"] == 0
    assert math.isnan(measured["settle_time"]) is False and measured["settle_time"] == 0.3


def test_never_settled_and_never_touched():
    measured = contact_outcomes(_result([0.0, 0.5, 1.0], [0.0, 0.0, 0.0], [False] * 3, [0] * 3, [0.0] * 3))
    assert measured["impacts"] == 0 and measured["lift_offs"] == 0
    assert math.isnan(measured["contact_time"]) and math.isnan(measured["min_contact_force"])
    assert math.isnan(measured["settle_time"])
    assert measured["Fc_at_stop_minus_Fd"] == -5.0


def test_fig6_measures_against_the_closed_form_reference(built_fmus):
    reference = json.loads((REFERENCE / "fig6.json").read_text())
    system = approach_and_touch_system(4, None, built_fmus["ContactPlant"], built_fmus["BangBangController"])
    measured = contact_outcomes(Master(system, step=1e-2).simulate(0.0, 1.0))
    assert measured["impacts"] == 1 and measured["lift_offs"] == 0
    assert measured["contact_time"] == pytest.approx(reference["t_contact"], abs=1e-9)
    assert abs(measured["min_contact_force"]) < 1e-6  # the 4-step design grazes Fc = 0
    assert abs(measured["Fc_at_stop_minus_Fd"]) < 1e-6 and abs(measured["x2_at_stop_minus_rest"]) < 1e-8
    # at rest from the last switch on (t_contact + t3)
    assert measured["settle_time"] == pytest.approx(reference["schedule"]["switch_times"][-1], abs=1e-9)


@pytest.mark.parametrize("latency", [1e-3, 4.5e-3])
def test_latency_is_a_delay_of_the_controllers_detection(built_fmus, latency):
    system = approach_and_touch_system(2, None, built_fmus["ContactPlant"], built_fmus["BangBangController"])
    result = DelayedInputMaster(system, step=1e-2, delays={"controller.Fc": latency}).simulate(0.0, 1.0)
    touched = result.values["time"][np.argmax(result.values["plant.in_contact"])]
    assert result.values["controller.t_contact"][-1] - touched == pytest.approx(latency, abs=1e-9)
    # the first switch comes t1 after the detected contact, as the master steps onto it
    switches = [e.time for e in result.statistics.events if e.indicator == "controller.next_event_time"]
    assert switches[0] == pytest.approx(touched + latency + result.parameters["controller.t1"], abs=1e-9)
    # without a delay it is the plain master, bit for bit
    plain = Master(system, step=1e-2).simulate(0.0, 1.0)
    zero = DelayedInputMaster(system, step=1e-2, delays={"controller.Fc": 0.0}).simulate(0.0, 1.0)
    assert plain.values.tobytes() == zero.values.tobytes()


def test_a_force_on_the_edge_of_the_band_counts_as_settled():
    """|Fc - Fd| <= 2 % of Fd, the edge included (Fd = 50 N: 51 N is exactly 2 % off)."""
    measured = contact_outcomes(_result([0.5, 1.0, 1.5], [40.0, 51.0, 49.0], [True] * 3, [1] * 3, [-0.5] * 3,
                                        Fd=50.0))
    assert measured["settle_time"] == 1.0


def test_a_run_inside_the_band_from_its_first_row_settles_there():
    measured = contact_outcomes(_result([0.5, 1.0, 1.5], [5.0, 5.05, 4.99], [True] * 3, [1] * 3, [-0.05] * 3))
    assert measured["settle_time"] == 0.5


def test_the_impacts_are_those_counted_at_the_last_row():
    measured = contact_outcomes(_result([0.0, 0.5, 1.0], [0.0, 0.0, 3.0], [False, False, True], [0, 0, 1],
                                        [0.0] * 3))
    assert measured["impacts"] == 1 and measured["contact_time"] == 1.0

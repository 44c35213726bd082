"""The paper's system in each of its forms — FMI 2.0 CS pair, FMI 3.0 CS pair, FMI 3.0 Model Exchange plant with
the FMI 2.0 CS controller, FMI 3.0 ME plant with the FMI 3.0 ME controller — against the closed-form reference
(harness/reference.py, which shares no code with fmu_src/ or the master): one impact, the contact within 1e-9 s
of delta / v_a, each switch at t_contact + t_i within 1e-9 s, Fc within 1e-6 N of Fd at 1 s.  And the Fig. 2
case with an elastic bumper (c = 0, several onsets), the ME plant's onsets within 1e-8 s of the reference's."""

from __future__ import annotations

import math

import numpy as np
import pytest

from harness import reference
from harness.cosim.instances.integrators import IntegratorOptions
from harness.cosim.master import Master
from harness.cosim.system import MODEL_EXCHANGE
from harness.scenario import CONTROLLER_FMU, CONTROLLER_FMU3, PLANT_FMU, PLANT_FMU3, approach_and_touch_system

FORMS = {  # name: (plant FMU, its interface, controller FMU, its interface)
    "FMI 2.0 CS pair": (PLANT_FMU, None, CONTROLLER_FMU, None),
    "FMI 3.0 CS pair": (PLANT_FMU3, None, CONTROLLER_FMU3, None),
    "FMI 3.0 ME plant, FMI 2.0 CS controller": (PLANT_FMU3, MODEL_EXCHANGE, CONTROLLER_FMU, None),
    "FMI 3.0 ME plant, FMI 3.0 ME controller": (PLANT_FMU3, MODEL_EXCHANGE, CONTROLLER_FMU3, MODEL_EXCHANGE),
}
FD = 5.0


def run_form(name: str, strategy: int = 4, start_values: dict | None = None, stop: float = 1.0, step: float = 1e-2,
             integrator: IntegratorOptions | None = None):
    plant, plant_interface, controller, controller_interface = FORMS[name]
    system = approach_and_touch_system(strategy, start_values, plant, controller, plant_interface,
                                       controller_interface)
    return Master(system, step=step, tolerance=1e-10, integrator=integrator).simulate(0.0, stop)


def instants_where_changes(values, column: str) -> list[float]:
    """The times of the rows after which ``column`` takes a new value (the right limits of its jumps)."""
    changed = np.flatnonzero(values[column][1:] != values[column][:-1]) + 1
    return [float(values["time"][i]) for i in changed]


@pytest.mark.parametrize("form", list(FORMS))
def test_the_4_step_strategy_in_every_form_touches_once_and_switches_on_time(form):
    meta = reference.scenario_metadata("fig6")
    result = run_form(form)
    values = result.values
    assert values["plant.impacts"][-1] == 1
    onsets = instants_where_changes(values, "plant.impacts")
    assert len(onsets) == 1 and abs(onsets[0] - meta["t_contact"]) <= 1e-9
    switches = instants_where_changes(values, "controller.Q")
    expected = meta["schedule"]["switch_times"]  # t_contact (the first braking), then t_contact + t_i
    assert len(switches) == len(expected)
    assert max(abs(a - b) for a, b in zip(switches, expected)) <= 1e-9
    assert values["time"][-1] == 1.0 and abs(values["plant.Fc"][-1] - FD) <= 1e-6


def test_the_model_exchange_plant_is_integrated_by_the_master_and_the_cs_one_is_not():
    me = run_form("FMI 3.0 ME plant, FMI 2.0 CS controller").statistics
    cs = run_form("FMI 3.0 CS pair").statistics
    assert me.derivative_calls["plant"] > 100 and "controller" not in me.derivative_calls
    assert cs.derivative_calls == {}


@pytest.mark.parametrize("integrator", [IntegratorOptions("cvode", 1e-11), IntegratorOptions("scipy")],
                         ids=["cvode at 1e-11", "solve_ivp"])
def test_fig2_onsets_of_the_model_exchange_plant_match_the_reference_trace(integrator):
    """The paper's Fig. 2 (Q = Fd from rest, delta = 0.2 m): every contact onset located by the integrator
    within 1e-8 s of the reference's (measured: CVODE 9.7e-9 s at its default 1e-10, 6.2e-10 s at 1e-11;
    solve_ivp's DOP853 3e-13 s)."""
    expected = [e["time"] for e in reference.scenario_metadata("fig2")["events"] if "contact" in e["kind"]]
    assert len(expected) >= 3
    result = run_form("FMI 3.0 ME plant, FMI 2.0 CS controller", strategy=0, start_values={"plant.delta": 0.2},
                      stop=3.0, integrator=integrator)
    onsets = instants_where_changes(result.values, "plant.impacts")
    assert len(onsets) == len(expected)
    assert max(abs(a - b) for a, b in zip(onsets, expected)) <= 1e-8


def elastic_onsets(m: float, k: float, Q: float, delta: float, stop: float) -> list[float]:
    """Contact onsets of the elastic bumper (c = 0) pushed by a constant Q from rest, in closed form: a free
    flight x1 = x1_0 + v t + Q t^2 / 2m up to the wall, then the undamped oscillator m x2'' + k x2 = -Q from
    x2 = 0, x2' = -v until Fc = -k x2 falls back to 0, where the bumper is at 0 again and the block leaves with
    the velocity it has (elastic: the next approach mirrors the last)."""
    from scipy.optimize import brentq

    omega = math.sqrt(k / m)
    t, gap, v, onsets = 0.0, delta, 0.0, []
    while True:
        flight = (-v + math.sqrt(v * v + 2 * Q / m * gap)) / (Q / m)  # gap - v t - Q t^2 / 2m = 0
        t += flight
        if t >= stop:
            return onsets
        onsets.append(t)
        v0 = v + Q / m * flight

        def force(tau, v0=v0):
            return Q * (1 - math.cos(omega * tau)) + k * v0 / omega * math.sin(omega * tau)

        half = math.pi / omega
        tau = brentq(force, 1e-9 * half, 2 * half - 1e-12, xtol=1e-15, rtol=8.9e-16)
        t += tau
        x2_dot = -(Q / k) * omega * math.sin(omega * tau) - v0 * math.cos(omega * tau)  # x1' = -x2' in contact
        v, gap = -x2_dot, 0.0


def test_elastic_onsets_of_the_model_exchange_plant_match_the_closed_form():
    """c = 0 (Fig. 2 with an elastic bumper): the bumper bounces off the wall and is pushed back, again and again;
    every onset located by the integrator within 1e-8 s of the closed form."""
    expected = elastic_onsets(1.0, 100.0, FD, 0.2, 3.0)
    assert len(expected) >= 3
    result = run_form("FMI 3.0 ME plant, FMI 2.0 CS controller", strategy=0,
                      start_values={"plant.delta": 0.2, "plant.c": 0.0, "controller.c": 0.0}, stop=3.0)
    onsets = instants_where_changes(result.values, "plant.impacts")
    assert len(onsets) == len(expected)
    assert max(abs(a - b) for a, b in zip(onsets, expected)) <= 1e-8


def test_the_sweep_runs_the_model_exchange_form(tmp_path):
    """python -m harness sweep --plant-me: each scenario with the FMI 3.0 plant integrated by the master."""
    from harness.__main__ import main

    table = tmp_path / "me.csv"
    assert main(["sweep", "--plant-me", "--vary", "plant.k", "99,100", "--output", str(table), "--no-map",
                 "--no-progress", "--workers", "1"]) == 0
    import csv

    rows = list(csv.DictReader(table.open()))
    assert [(row["status"], float(row["impacts"])) for row in rows] == [("ok", 1.0), ("ok", 1.0)]

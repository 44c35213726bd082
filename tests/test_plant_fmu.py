"""ContactPlant.fmu, built from the sources, run through FMPy."""

from __future__ import annotations

import csv
import math
import subprocess
import sys

import pytest
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu
from fmu_runner import SlaveRunner


@pytest.fixture
def plant_fmu(built_fmus):
    return built_fmus["ContactPlant"]


def test_model_description_validates_and_carries_units(plant_fmu):
    assert validate_fmu(str(plant_fmu)) == []
    runner = SlaveRunner(plant_fmu)
    try:
        units = {name: v.unit for name, v in runner.variables.items()}
        assert units["m"] == "kg" and units["c"] == "N.s/m" and units["Fc"] == "N" and units["v"] == "m/s"
        defined = {unit.name for unit in runner.description.unitDefinitions}
        assert {"kg", "N/m", "N.s/m", "m", "m/s", "N"} <= defined
        assert runner.description.coSimulation.canGetAndSetFMUstate
    finally:
        runner.close()


def test_fmpy_simulate_runs_the_fig2_case(plant_fmu, tmp_path):
    out = tmp_path / "out.csv"
    subprocess.run(
        [sys.executable, "-m", "fmpy", "simulate", str(plant_fmu), "--start-values", "Q", "5",
         "delta", "0.2", "--stop-time", "10", "--output-interval", "0.01", "--output-file", str(out)],
        check=True, capture_output=True, text=True,
    )
    with out.open() as file:
        rows = list(csv.DictReader(file))
    assert int(rows[-1]["impacts"]) == 3
    assert float(rows[-1]["x1"]) == pytest.approx(0.2 + 5 / 100, abs=1e-4)
    first_contact = next(float(r["time"]) for r in rows if r["in_contact"] == "True")
    assert 0.2828427 < first_contact <= 0.29


def test_contact_onset_between_two_communication_points_1e9_apart(plant_fmu):
    t_contact = math.sqrt(2 * 1.0 * 0.2 / 5.0)
    runner = SlaveRunner(plant_fmu, {"Q": 5.0, "delta": 0.2}).finish_initialization()
    try:
        runner.step_to(t_contact - 1e-9)
        assert runner.get("gap") > 0 and not runner.get("in_contact") and runner.get("Fc") == 0.0
        runner.step_to(t_contact + 1e-9)
        assert runner.get("in_contact") and runner.get("impacts") == 1
        assert runner.get("Fc") == pytest.approx(2.0 * math.sqrt(2 * 5.0 * 0.2), rel=1e-6)  # c * v at impact
        assert runner.get("event_time") == pytest.approx(t_contact, abs=1e-13)  # located inside that step
        runner.step_to(t_contact + 1e-3)
        assert runner.get("event_time") == -math.inf  # none in the last step
    finally:
        runner.close()


def run_fmu(fmu, start_values, step, stop):
    runner = SlaveRunner(fmu, start_values).finish_initialization()
    names = ("x1", "x2", "v", "Fc", "impacts", "in_contact")
    rows = [tuple(runner.get(n) for n in names)]
    try:
        for n in range(1, round(stop / step) + 1):
            runner.step_to(n * step)
            rows.append(tuple(runner.get(n) for n in names))
    finally:
        runner.close()
    return rows


def test_fmu_follows_eq_11_after_impact(plant_fmu):
    v_a = 0.5
    rows = run_fmu(plant_fmu, {"v_start": v_a, "x1_start": 0.1 - 0.02, "delta": 0.1}, 0.001, 0.1)
    t_contact = 0.02 / v_a
    omega_n, zeta = 10.0, 0.1
    omega_d = omega_n * math.sqrt(1 - zeta**2)
    for n, (_x1, x2, *_rest) in enumerate(rows):
        t = n * 0.001 - t_contact
        if t > 0:
            assert x2 == pytest.approx(-v_a / omega_d * math.exp(-zeta * omega_n * t) * math.sin(omega_d * t),
                                       abs=1e-13)


def test_fmu_results_do_not_depend_on_the_communication_step(plant_fmu):
    start = {"Q": 5.0, "delta": 0.2}
    fine = run_fmu(plant_fmu, start, 1e-3, 2.0)
    for step in (1e-1, 1e-2):
        coarse = run_fmu(plant_fmu, start, step, 2.0)
        stride = round(step / 1e-3)
        for row, ref in zip(coarse, fine[::stride]):
            assert row[4:] == ref[4:]
            assert max(abs(a - b) for a, b in zip(row[:4], ref[:4])) < 1e-10


def test_rollback_then_the_same_step_is_bit_identical(plant_fmu):
    runner = SlaveRunner(plant_fmu, {"Q": 5.0, "delta": 0.2}).finish_initialization()
    names = ("x1", "x2", "v", "gap", "Fc", "impacts", "in_contact")
    try:
        runner.step_to(0.25)
        saved = runner.slave.getFMUstate()
        runner.step_to(0.9)  # across an impact and a lift-off
        first = [runner.get(n) for n in names]
        runner.slave.setFMUstate(saved)
        runner.time = 0.25
        runner.set("Q", 5.0)
        runner.step_to(0.9)
        assert [runner.get(n) for n in names] == first
        # the serialized state restores the same
        serialized = runner.slave.serializeFMUstate(saved)
        runner.slave.setFMUstate(runner.slave.deSerializeFMUstate(serialized))
        runner.time = 0.25
        runner.step_to(0.9)
        assert [runner.get(n) for n in names] == first
        runner.slave.freeFMUstate(saved)
    finally:
        runner.close()


@pytest.mark.parametrize(
    ("name", "value", "allowed"),
    [("m", 0.0, "m > 0"), ("m", -2.0, "m > 0"), ("k", 0.0, "k > 0"), ("c", -1.0, "c >= 0"),
     ("delta", math.inf, "finite"), ("v_start", math.nan, "finite"), ("Q", math.nan, "finite")],
)
def test_bad_parameters_are_rejected_at_initialization_with_a_message(plant_fmu, name, value, allowed):
    runner = SlaveRunner(plant_fmu, {name: value})
    with pytest.raises(FMICallException):
        runner.finish_initialization()
    errors = [m.message for m in runner.log.problems()]
    assert any(name in text and repr(value) in text and allowed in text for text in errors), errors


def test_a_non_finite_input_fails_the_step_with_a_message(plant_fmu):
    runner = SlaveRunner(plant_fmu).finish_initialization()
    try:
        runner.step_to(0.1)
        runner.set("Q", math.inf)
        with pytest.raises(FMICallException) as failure:
            runner.step_to(0.2)
        assert failure.value.status == 2  # fmi2Discard
        assert any("Q = inf" in m.message for m in runner.log.problems())
    finally:
        runner.close()


def test_fmu_free_flight_is_a_parabola_with_a_relaxing_bumper(plant_fmu):
    runner = SlaveRunner(plant_fmu, {"delta": 10.0, "x1_start": 0.3, "x2_start": 0.02, "v_start": -0.4, "Q": 2.5})
    runner.finish_initialization()
    try:
        for t in (0.01, 0.37, 1.0):
            runner.step_to(t)
            assert runner.get("x1") == pytest.approx(0.3 - 0.4 * t + 0.5 * 2.5 * t**2, abs=1e-14)
            assert runner.get("x2") == pytest.approx(0.02 * math.exp(-100.0 / 2.0 * t), abs=1e-16)
            assert runner.get("v") == pytest.approx(-0.4 + 2.5 * t, abs=1e-14)
    finally:
        runner.close()


@pytest.mark.parametrize("c", [2.0, 20.0, 50.0])  # under-, critically and overdamped
def test_fmu_contact_from_rest_under_a_constant_push(plant_fmu, c):
    m, k, Q = 1.0, 100.0, 5.0
    runner = SlaveRunner(plant_fmu, {"c": c, "x1_start": 0.1, "Q": Q}).finish_initialization()
    sigma, omega_n = c / (2 * m), math.sqrt(k / m)
    try:
        assert runner.get("in_contact") and runner.get("impacts") == 1
        for t in (0.05, 0.3, 1.7):
            runner.step_to(t)
            if c < 20.0:
                omega_d = math.sqrt(omega_n**2 - sigma**2)
                homogeneous = math.exp(-sigma * t) * (math.cos(omega_d * t) + sigma / omega_d * math.sin(omega_d * t))
            elif c == 20.0:
                homogeneous = math.exp(-sigma * t) * (1 + sigma * t)
            else:
                mu = math.sqrt(sigma**2 - omega_n**2)
                r1, r2 = -sigma + mu, -sigma - mu
                homogeneous = (r2 * math.exp(r1 * t) - r1 * math.exp(r2 * t)) / (r2 - r1)
            assert runner.get("x2") == pytest.approx(-Q / k * (1 - homogeneous), abs=1e-15)
    finally:
        runner.close()


def test_fmu_elastic_bouncing_conserves_energy(plant_fmu):
    Q, delta, k = 3.0, 0.05, 100.0
    runner = SlaveRunner(plant_fmu, {"c": 0.0, "delta": delta, "Q": Q}).finish_initialization()
    try:
        drifts = []
        for n in range(1, 2001):
            runner.step_to(n * 0.01)
            energy = 0.5 * runner.get("v") ** 2 + 0.5 * k * runner.get("x2") ** 2 - Q * runner.get("x1")
            drifts.append(abs(energy) / (Q * delta))
        assert runner.get("impacts") > 25
        assert max(drifts) < 1e-9
    finally:
        runner.close()


def test_fmpy_simulate_takes_the_default_experiment_of_the_fmu(plant_fmu):
    """Without settings FMPy runs the FMU's DefaultExperiment: 0 to 2 s with outputs every 0.01 s."""
    from fmpy import simulate_fmu

    rows = simulate_fmu(str(plant_fmu))
    assert len(rows) == 201 and rows["time"][-1] == pytest.approx(2.0)
    assert rows["time"][1] - rows["time"][0] == pytest.approx(0.01)


def test_outputs_read_in_initialization_mode_with_start_values_that_cannot_start_are_nan(plant_fmu):
    """m = 0 with the block on the wall and pushed (Q/m divides by zero), or x1_start = nan: the outputs read
    before initialization ends are NaN (in_contact false, impacts 0) instead of an exception in the FMU;
    exitInitializationMode then refuses the start values by name."""
    for start_values, name in (({"m": 0.0, "x1_start": 0.1, "Q": 5.0}, "m"), ({"x1_start": math.nan}, "x1_start")):
        runner = SlaveRunner(plant_fmu, start_values)
        assert math.isnan(runner.get("Fc")) and math.isnan(runner.get("x1"))
        assert runner.get("in_contact") is False and runner.get("impacts") == 0
        with pytest.raises(FMICallException):
            runner.finish_initialization()
        assert any(f"{name} = " in m.message for m in runner.log.problems()), name


@pytest.mark.parametrize(("start_values", "step", "message"), [
    ({}, -1e-3, "communication step -0.001 at t = 0.0; allowed: a finite step >= 0"),
    ({"k": 1e30}, 0.01, "spans 3.18e+12 half-periods of the contact oscillation"),
    ({"k": 1e-300, "c": 1e-300, "Q": 1e300}, 0.01, "failed numerically (cannot convert float NaN to integer) with "
     "m = 1.0, k = 1e-300, c = 1e-300, delta = 0.1, Q = 1e+300"),
])
def test_a_step_the_plant_cannot_take_is_discarded_with_a_message(plant_fmu, start_values, step, message):
    runner = SlaveRunner(plant_fmu, start_values).finish_initialization()
    try:
        with pytest.raises(FMICallException) as failure:
            runner.slave.doStep(0.0, step)
        assert failure.value.status == 2  # fmi2Discard
        assert any(message in m.message for m in runner.log.problems()), runner.log.problems()
    finally:
        runner.close()

"""BangBangController.fmu, built from the sources, run alone through FMPy."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu
from fmu_runner import SlaveRunner

from harness.design import design
from harness.fmu_sources import model_module

PAPER = {"m": 1.0, "k": 100.0, "c": 2.0, "Fd": 5.0, "Qm": 10.0}
LEVELS = {1: [0.0, 5.0], 2: [-10.0, 5.0], 3: [-10.0, 10.0, 5.0], 4: [-10.0, 10.0, -10.0, 5.0]}


@pytest.fixture
def controller_fmu(built_fmus):
    return built_fmus["BangBangController"]


def test_model_description_validates_with_units_and_feedthrough(controller_fmu):
    assert validate_fmu(str(controller_fmu)) == []
    info = subprocess.run([sys.executable, "-m", "fmpy", "info", str(controller_fmu)], check=True,
                          capture_output=True, text=True).stdout
    assert any(line.split()[:1] == ["Q"] and " N " in line for line in info.splitlines())
    runner = SlaveRunner(controller_fmu)
    try:
        variables = runner.variables
        assert variables["v_approach"].causality == "calculatedParameter" and variables["v_approach"].unit == "m/s"
        assert variables["t1"].unit == "s" and variables["Q"].unit == "N" and variables["c"].unit == "N.s/m"
        q_output = next(u for u in runner.description.outputs if u.variable.name == "Q")
        assert [v.name for v in q_output.dependencies] == ["Fc"]
    finally:
        runner.close()


@pytest.mark.parametrize("strategy", [1, 2, 3, 4])
def test_calculated_parameters_are_the_design(controller_fmu, strategy):
    runner = SlaveRunner(controller_fmu, {"strategy": strategy}).finish_initialization()
    try:
        expected = design(strategy, **PAPER)
        assert runner.get("v_approach") == expected.v_approach
        for index, name in enumerate(("t1", "t2", "t3")):
            value = expected.switch_times[index] if index < len(expected.switch_times) else 0.0
            assert runner.get(name) == value
    finally:
        runner.close()


@pytest.mark.parametrize("strategy", [1, 2, 3, 4])
def test_switches_exactly_at_the_designed_instants_when_stepped_onto(controller_fmu, strategy):
    t_contact = 0.0371
    runner = SlaveRunner(controller_fmu, {"strategy": strategy}).finish_initialization()
    try:
        assert (runner.get("Q"), runner.get("phase"), runner.get("t_contact")) == (0.0, 0, -1.0)
        assert runner.get("next_event_time") == math.inf
        runner.step_to(t_contact)
        runner.set("Fc", 3.0)  # contact seen at this communication point: Q answers at once
        assert runner.get("t_contact") == t_contact
        levels, switches = [runner.get("Q")], []
        while runner.get("next_event_time") < math.inf:
            when = runner.get("next_event_time")
            runner.step_to(when)
            switches.append(when)
            levels.append(runner.get("Q"))
        expected = design(strategy, **PAPER)
        assert levels == LEVELS[strategy]
        assert switches == pytest.approx([t_contact + s for s in expected.switch_times], abs=1e-15)
        assert runner.get("phase") == len(LEVELS[strategy])
        assert not runner.log.problems()
    finally:
        runner.close()


def test_a_step_over_a_switch_applies_it_late_with_a_warning(controller_fmu):
    runner = SlaveRunner(controller_fmu, {"strategy": 2}).finish_initialization()
    try:
        runner.set("Fc", 1.0)
        runner.step_to(0.05)
        assert runner.get("Q") == -10.0
        runner.step_to(0.1)  # t1 = 0.0817 lies inside this step
        assert runner.get("Q") == 5.0
        warnings = [m.message for m in runner.log.problems()]
        assert any("passes over the switch" in text and "late" in text for text in warnings)
    finally:
        runner.close()


def test_strategy_zero_pushes_with_fd_from_the_start(controller_fmu):
    runner = SlaveRunner(controller_fmu, {"strategy": 0}).finish_initialization()
    try:
        assert (runner.get("Q"), runner.get("phase"), runner.get("v_approach")) == (5.0, 1, 0.0)
    finally:
        runner.close()


def test_fmpy_simulate_with_an_input_file(controller_fmu, tmp_path):
    # Fc steps from 0 to 2 N at t = 0.2 s; fmpy steps on a fixed 1 ms grid, so each switch comes at the
    # first grid point at or after t_contact + t_i.
    inputs = tmp_path / "fc.csv"
    inputs.write_text('"time","Fc"\n0.0,0.0\n0.2,0.0\n0.2,2.0\n1.5,2.0\n')
    out = tmp_path / "out.csv"
    subprocess.run([sys.executable, "-m", "fmpy", "simulate", str(controller_fmu), "--input-file", str(inputs),
                    "--stop-time", "1.5", "--output-interval", "0.001", "--output-file", str(out)],
                   check=True, capture_output=True, text=True)
    data = np.genfromtxt(out, delimiter=",", names=True)
    t_contact = data["t_contact"][-1]
    assert 0.2 <= t_contact <= 0.201 + 1e-12
    q, time = data["Q"], data["time"]
    changes = np.flatnonzero(np.diff(q) != 0) + 1
    assert list(q[changes]) == LEVELS[4]
    expected = [t_contact + s for s in design(4, **PAPER).switch_times]
    for when, switch in zip(time[changes[1:]], expected):
        assert switch <= when + 1e-12 < switch + 0.001 + 1e-9


@pytest.mark.parametrize(
    ("start_values", "needle"),
    [({"Qm": 5.0}, "Qm"), ({"Qm": 4.0}, "Qm"), ({"Fd": 0.0}, "Fd"), ({"Fd": -1.0}, "Fd"),
     ({"strategy": 5}, "strategy = 5"), ({"strategy": -1}, "strategy = -1"),
     ({"strategy": 3, "c": 11.0}, "strategy 3 does not exist for these parameters: "),  # lifts off
     ({"max_delay": 0.2}, "strategy 4 does not exist for these parameters and these bounds: even the slowest"),
     ({"m": 0.0}, "m"), ({"contact_threshold": -1.0}, "contact_threshold")],
)
def test_bad_parameters_fail_initialization_with_a_message(controller_fmu, start_values, needle):
    runner = SlaveRunner(controller_fmu, start_values)
    with pytest.raises(FMICallException):
        runner.finish_initialization()
    messages = [m.message for m in runner.log.problems()]
    assert any(needle in text for text in messages), messages


def test_state_save_restore_and_serialization_are_exact(controller_fmu):
    runner = SlaveRunner(controller_fmu, {"strategy": 3}).finish_initialization()
    names = ("Q", "phase", "next_event_time", "t_contact")
    try:
        runner.step_to(0.02)
        saved = runner.slave.getFMUstate()
        runner.set("Fc", 2.0)
        runner.step_to(0.3)
        first = [runner.get(n) for n in names]
        for restore in (saved, runner.slave.deSerializeFMUstate(runner.slave.serializeFMUstate(saved))):
            runner.slave.setFMUstate(restore)
            runner.time = 0.02
            assert runner.get("phase") == 0  # the input Fc was restored too
            runner.set("Fc", 2.0)
            runner.step_to(0.3)
            assert [runner.get(n) for n in names] == first
        runner.slave.freeFMUstate(saved)
    finally:
        runner.close()


@pytest.mark.parametrize("ulps_below", [1, 2, 4])
def test_a_switch_reached_a_few_ulps_early_applies(ulps_below):
    """A host that steps onto t_contact + t_i by adding step sizes lands a few ulps short of it; the switch
    must apply there (a master that lands on it exactly cannot tell)."""
    schedule_module = model_module("bangbang_schedule")
    planned = design(4, **PAPER)
    schedule = schedule_module.Schedule(tuple(planned.levels), tuple(planned.switch_times))
    t_contact = 0.028244624523
    for phase, switch in enumerate(planned.switch_times, start=2):
        at = t_contact + switch
        early = at
        for _ in range(ulps_below):
            early = np.nextafter(early, -math.inf)
        assert early < at
        output = schedule_module.control_output(schedule, t_contact, float(early))
        assert (output.phase, output.Q) == (phase, planned.levels[phase - 1])
        before = schedule_module.control_output(schedule, t_contact, at - 1e-9)
        assert before.phase == phase - 1


def test_the_outputs_before_initialization_ends_are_the_resting_ones(controller_fmu):
    """Read in initialization mode (a master reads them to exchange): no force yet, phase 0, no next event,
    no contact."""
    runner = SlaveRunner(controller_fmu)
    try:
        assert [runner.get(name) for name in ("Q", "phase", "next_event_time", "t_contact")] == [0.0, 0, math.inf, -1.0]
        runner.finish_initialization()
    finally:
        runner.close()


def test_strategy_zero_tells_the_contact_time_once_the_force_exceeds_the_threshold(controller_fmu):
    runner = SlaveRunner(controller_fmu, {"strategy": 0}).finish_initialization()
    try:
        runner.step_to(0.25)
        assert runner.get("t_contact") == -1.0
        runner.set("Fc", 2.0)
        assert runner.get("t_contact") == 0.25 and runner.get("Q") == 5.0
        runner.step_to(0.5)
        runner.set("Fc", 0.0)
        assert runner.get("t_contact") == 0.25  # latched
    finally:
        runner.close()


def test_fmpy_simulate_takes_the_default_experiment_of_the_controller(controller_fmu):
    """Without settings FMPy runs the FMU's DefaultExperiment: 0 to 1.5 s with outputs every 0.01 s."""
    from fmpy import simulate_fmu

    rows = simulate_fmu(str(controller_fmu))
    assert len(rows) == 151 and rows["time"][-1] == pytest.approx(1.5)

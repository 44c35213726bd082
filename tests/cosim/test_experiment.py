"""A run's start, stop and step default to the system's own DefaultExperiment (each FMU's, or the SSP's), and the
summary says where each setting came from (``harness.cosim.experiment``)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from harness.cosim.experiment import Choice, ExperimentError, choose, describe, fmu_settings

ROOT = Path(__file__).resolve().parents[2]
DEFAULTS = {"start_time": 0.0, "stop_time": 1.0, "step": 0.01}
OPTIONS = {"start_time": "--start-time", "stop_time": "--stop-time", "step": "--step"}
NOTHING = {"start_time": None, "stop_time": None, "step": None}


def test_the_command_line_then_the_default_experiment_then_the_defaults():
    chosen = choose({**NOTHING, "stop_time": 0.5}, {"ball": {"start_time": 0.0, "stop_time": 3.0}}, DEFAULTS, OPTIONS,
                    "the defaults")
    assert chosen == {"start_time": Choice(0.0, "ball's DefaultExperiment"), "stop_time": Choice(0.5, "--stop-time"),
                      "step": Choice(0.01, "the defaults")}
    assert describe(chosen) == "start 0.0 s from ball's DefaultExperiment; stop 0.5 s from --stop-time; h = 0.01 s: " \
                               "the defaults"


def test_several_fmus_the_earliest_start_the_latest_stop_the_smallest_step():
    declared = {"plant": {"start_time": 0.0, "stop_time": 2.0, "step": 0.01},
                "controller": {"start_time": 0.0, "stop_time": 1.5, "step": 0.001}}
    chosen = choose(NOTHING, declared, DEFAULTS, OPTIONS)
    assert chosen["start_time"] == Choice(0.0, "the DefaultExperiment of plant and controller")
    assert chosen["stop_time"] == Choice(2.0, "plant's DefaultExperiment (the latest; controller 1.5 s)")
    assert chosen["step"] == Choice(0.001, "controller's DefaultExperiment (the smallest; plant 0.01 s)")


def test_what_an_fmus_default_experiment_declares():
    class Declared:
        startTime, stopTime, tolerance, stepSize = "0", "3", "1e-6", None

    assert fmu_settings(Declared(), "ball") == {"start_time": 0.0, "stop_time": 3.0}  # (tolerance: its solver's)
    assert fmu_settings(None, "ball") == {}
    Declared.stepSize = "0"
    with pytest.raises(ExperimentError, match=r"instance 'ball': DefaultExperiment stepSize='0'; allowed: a finite "
                                              r"step > 0"):
        fmu_settings(Declared(), "ball")



@pytest.mark.parametrize(("attribute", "text", "allowed"), [
    ("stopTime", "inf", "a finite time"), ("startTime", "nan", "a finite time"),
    ("stepSize", "-0.01", "a finite step > 0"), ("stepSize", "inf", "a finite step > 0"),
])
def test_a_default_experiment_value_that_is_not_finite_or_a_step_not_above_zero_is_refused(attribute, text, allowed):
    declared = type("Declared", (), {"startTime": None, "stopTime": None, "stepSize": None, attribute: text})()
    with pytest.raises(ExperimentError, match=rf"^instance 'ball': DefaultExperiment {attribute}='{text}'; allowed: "
                                              rf"{re.escape(allowed)}$"):
        fmu_settings(declared, "ball")


def test_a_default_experiment_may_start_before_zero_and_step_by_any_positive_amount():
    declared = type("Declared", (), {"startTime": "-2.5", "stopTime": "-1", "stepSize": "1e-300"})()
    assert fmu_settings(declared, "ball") == {"start_time": -2.5, "stop_time": -1.0, "step": 1e-300}


@pytest.mark.parametrize("text", ["three", object(), [3.0]])
def test_a_default_experiment_value_that_is_not_a_number_is_refused_naming_it(text):
    declared = type("Declared", (), {"startTime": None, "stopTime": text, "stepSize": None})()
    with pytest.raises(ExperimentError, match=rf"^instance 'ball': DefaultExperiment stopTime={re.escape(repr(text))} "
                                              r"is not a number$"):
        fmu_settings(declared, "ball")


def test_three_fmus_are_named_in_one_list_and_the_earliest_start_says_so():
    declared = {"a": {"start_time": 0.5, "step": 0.1}, "b": {"start_time": 0.5, "step": 0.1},
                "c": {"start_time": 0.5, "step": 0.1}, "d": {"start_time": 1.0}}
    chosen = choose(NOTHING, declared, DEFAULTS, OPTIONS)
    assert chosen["start_time"] == Choice(0.5, "the DefaultExperiment of a, b and c (the earliest; d 1.0 s)")
    assert chosen["step"] == Choice(0.1, "the DefaultExperiment of a, b and c")
    assert chosen["stop_time"] == Choice(1.0, "the default")
    assert describe(chosen) == ("start 0.5 s from the DefaultExperiment of a, b and c (the earliest; d 1.0 s); "
                                "stop 1.0 s: the default; h = 0.1 s from the DefaultExperiment of a, b and c")


def test_what_the_command_gives_or_defaults_is_told_after_a_colon_anything_else_after_from():
    given = {"start_time": 0.0, "stop_time": 2.0, "step": 0.5}
    origins = {"start_time": "this command's defaults", "stop_time": "--stop-time", "step": "the defaults"}
    assert describe(choose(given, {}, DEFAULTS, origins)) == (
        "start 0.0 s: this command's defaults; stop 2.0 s from --stop-time; h = 0.5 s: the defaults")

def run_cli(*args, cwd):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "harness.cosim", "simulate", *args], cwd=cwd, capture_output=True,
                          text=True, env=env)


def test_a_first_run_of_a_third_party_fmu_takes_its_own_experiment(c_fmus, tmp_path):
    """BouncingBall declares 0 to 3 s at 0.01 s, as the Reference-FMU does: no flag is needed to get it (main ran
    0 to 1 s and did not say where the 1 s came from)."""
    out = tmp_path / "ball.csv"
    done = run_cli("--fmu", str(c_fmus["BouncingBall"]), "--no-plot", "--output", str(out), cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0].startswith(f"wrote {out} (301 rows, 0.0 to 3.0 s, h = 0.01 s, no events declared)")
    assert lines[1] == "  start 0.0 s, stop 3.0 s and h = 0.01 s from BouncingBall's DefaultExperiment"
    time = np.genfromtxt(out, delimiter=",", names=True)["time"]
    assert time[-1] == 3.0 and len(time) == 301
    given = run_cli("--fmu", f"ball={c_fmus['BouncingBall']}", "--stop-time", "0.5", "--step-size", "0.05",
                    "--no-plot", "--output", str(out), cwd=tmp_path)
    assert given.returncode == 0, given.stderr
    assert given.stdout.splitlines()[1] == ("  start 0.0 s from ball's DefaultExperiment; stop 0.5 s from "
                                            "--stop-time; h = 0.05 s from --step-size")


def test_fmus_without_a_default_experiment_are_told_where_the_settings_came_from(c_fmus, tmp_path):
    done = run_cli("--fmu", str(c_fmus["Ramp"]), "--no-plot", "--output", str(tmp_path / "r.csv"), cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines()[1] == ("  start 0.0 s, stop 1.0 s and h = 0.01 s: this command's defaults (not in "
                                           "the FMUs' DefaultExperiment)")


def test_a_stop_before_the_start_names_where_each_came_from(c_fmus, tmp_path):
    done = run_cli("--fmu", f"ball={c_fmus['BouncingBall']}", "--start-time", "5", "--no-plot", "--output",
                   str(tmp_path / "b.csv"), cwd=tmp_path)
    assert done.returncode == 2
    assert done.stderr.splitlines()[-1].endswith(
        "error: the stop time 3.0 s (ball's DefaultExperiment) must be after the start time 5.0 s (--start-time)")


def test_an_ssp_runs_its_own_default_experiment(c_fmus, tmp_path):
    """The SSD's DefaultExperiment gives start and stop; its OSP annotation's fixed step is taken for a
    --fixed-step run (it is a fixed-step algorithm's), the event-locating master keeps its default step."""
    from harness.cosim.master import Connection, Instance, System
    from harness.cosim.ssp import Experiment, write_ssp

    ssp = write_ssp(tmp_path / "chain.ssp", System([Instance("ramp", c_fmus["Ramp"]), Instance("gain", c_fmus["Gain"])],
                                                   [Connection("ramp.y", "gain.u")]), Experiment(0.0, 0.3, 1e-3))
    located = run_cli("--ssp", str(ssp), "--no-plot", "--output", str(tmp_path / "a.csv"), cwd=tmp_path)
    assert located.returncode == 0, located.stderr
    assert located.stdout.splitlines()[:2] == [
        f"wrote {tmp_path / 'a.csv'} (31 rows, 0.0 to 0.3 s, h = 0.01 s, no events declared)",
        "  start 0.0 s and stop 0.3 s from chain.ssp's DefaultExperiment; h = 0.01 s: this command's defaults (not in "
        "the SSP's DefaultExperiment)"]
    fixed = run_cli("--ssp", str(ssp), "--fixed-step", "--no-plot", "--output", str(tmp_path / "f.csv"), cwd=tmp_path)
    assert fixed.returncode == 0, fixed.stderr
    assert fixed.stdout.splitlines()[1] == ("  start 0.0 s, stop 0.3 s and h = 0.001 s from chain.ssp's "
                                            "DefaultExperiment")


def test_a_choice_is_a_value():
    choice = Choice(0.01, "--step")
    assert len({choice, Choice(0.01, "--step")}) == 1
    with pytest.raises(AttributeError):  # dataclasses.FrozenInstanceError
        choice.value = 0.02


TOLERANCE_PROBE = """/* Real output tolerance: what fmi2SetupExperiment gave it (-1: none was defined). */
#define N_REAL 1
#define N_INTEGER 0
#define N_BOOLEAN 0
#define N_STRING 0
#define CAN_ROLL_BACK 1
#include "fmu_frame.c"

static void model_start(Model *m) { m->v.r[0] = 0.0; }

static void model_outputs(Model *m) { m->v.r[0] = m->tolerance; }

static fmi2Status model_step(Model *m, double t, double h) { (void)m; (void)t; (void)h; return fmi2OK; }
"""


@pytest.mark.parametrize(("declared", "given", "received"), [
    ("1e-07", None, 1e-7),  # the FMU's own DefaultExperiment tolerance, as FMPy's simulate_fmu passes it
    ("1e-07", 1e-9, 1e-9),  # the run's (--relative-tolerance) first
    (None, 1e-9, 1e-9),
    (None, None, -1.0),  # none defined
])
def test_a_co_simulation_fmu_is_given_its_own_tolerance_or_the_runs(tmp_path, c_fmus, declared, given, received):
    """fmi2SetupExperiment gets the relative tolerance for the FMU's own solver (main gave none to an FMI 2.0
    FMU, not even its DefaultExperiment's or the one asked for)."""
    from c_fmus import Var, build

    from harness.cosim.instances.integrators import IntegratorOptions
    from harness.cosim.master import Instance, Master, System

    experiment = {"startTime": 0.0, "stopTime": 1.0} | ({"tolerance": declared} if declared else {})
    fmu = build("TolerancePlease", tmp_path, code=TOLERANCE_PROBE, variables=[Var("tolerance", "Real", "output", 0)],
                experiment=experiment)
    master = Master(System([Instance("probe", str(fmu))]), step=0.5, integrator=IntegratorOptions(
        relative_tolerance=given))
    result = master.simulate(0.0, 1.0)
    assert result["probe.tolerance"][-1] == received


@pytest.mark.parametrize("declared", ["-1e-6", "0", "INF", "NaN"])
def test_a_declared_tolerance_that_is_no_tolerance_is_refused(tmp_path, c_fmus, declared):
    from c_fmus import Var, build

    from harness.cosim.master import Instance, Master, MasterError, System

    fmu = build("TolerancePlease", tmp_path, code=TOLERANCE_PROBE, variables=[Var("tolerance", "Real", "output", 0)],
                experiment={"tolerance": declared})
    with pytest.raises(MasterError, match=f"instance 'probe': DefaultExperiment tolerance='{declared}'; allowed: a "
                                          "finite relative tolerance > 0"):
        Master(System([Instance("probe", str(fmu))]), step=0.5).simulate(0.0, 1.0)

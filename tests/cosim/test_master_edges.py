"""The master at the edges of what it takes and does, on the small C FMUs: refusals at their boundaries, counts,
and event paths of mixed systems (found by mutation testing: ``mutation/run.py harness/cosim/master.py``)."""

from __future__ import annotations

import inspect
import math
import re
import sys
import time

import numpy as np
import pytest
from c_fmus import MODELS, SOURCES, Var, bounce_times, build
from c_fmus3 import ball_state

from harness.cosim.master import (
    MODEL_EXCHANGE,
    Connection,
    EventIndicator,
    Instance,
    Master,
    MasterError,
    ParameterBinding,
    StartValueError,
    System,
)

G = 9.81


@pytest.fixture(scope="module")
def own_fmus(tmp_path_factory, c_fmus):
    """C FMUs of these tests' own, on tests/cfmus/fmu_frame.c:

    * ``LyingRamp`` — the ramp declaring canGetAndSetFMUstate but refusing fmi2GetFMUstate (with a log message);
    * ``ForgetfulRamp`` — the ramp whose fmi2SetFMUstate fails (with a log message);
    * ``FussyRamp`` — the ramp failing any doStep that would end between 0.33 and 0.37 s (with a log message);
    * ``Stopper`` — the ticker (Model Exchange only) ending the simulation at the first fall of its input u
      through 0 (fmi2NewDiscreteStates' terminateSimulation);
    * ``StrictGain`` — the gain refusing its input u before fmi2EnterInitializationMode, as FMI 2.0's table of
      calls allows an input to be set in initialization mode and after, never in the instantiated state;
    * ``LostCounter``, ``FarCounter`` — the counter whose fmi2GetRealStatus(fmi2LastSuccessfulTime) says -1.0 s
      or infinity;
    * ``UnsureCounter`` — the counter whose fmi2GetBooleanStatus(fmi2Terminated) fails (as PythonFMU's does);
    * ``WarningStair`` — the stair whose fmi2GetRealStatus(fmi2LastSuccessfulTime) gives the time with fmi2Warning;
    * ``StubbornRamp`` — the ramp whose fmi2Terminate fails (with a log message);
    * ``RefusingRamp`` — the ramp whose fmi2Instantiate logs an error and returns NULL;
    * ``ErringCounter`` — the counter ending the simulation at its limit (fmi2Discard, fmi2Terminated true) with
      an error in its log (fmi2Error) instead of the counter's discard message;
    * ``Soon`` — the ramp announcing a time event 1e-4 s ahead, always (y = time + 1e-4);
    * ``Flipper`` — ``y`` changes sign at every doStep of positive size, ``flips`` counts them: an indicator on
      ``y`` crosses however short the step (chattering)."""
    dest = tmp_path_factory.mktemp("own-c-fmus")
    ramp = (SOURCES / "Ramp.c").read_text().replace("#define CAN_ROLL_BACK 1",
                                                    "#undef CAN_ROLL_BACK\n#define CAN_ROLL_BACK 0")
    flipper = """/* y = +1 or -1, changing sign at every doStep of positive size; Integer flips counts them. */
#define N_REAL 1
#define N_INTEGER 1
#define N_BOOLEAN 0
#define N_STRING 0
#define CAN_ROLL_BACK 1
#include "fmu_frame.c"

static void model_start(Model *m) { m->v.r[0] = -1.0; }

static void model_outputs(Model *m) { (void)m; }

static fmi2Status model_step(Model *m, double t, double h) {
    (void)t;
    if (h > 0.0) {
        m->v.r[0] = -m->v.r[0];
        m->v.i[0] += 1;
    }
    return fmi2OK;
}
"""
    frame = (SOURCES / "fmu_frame.c").read_text()
    forgetful = (SOURCES / "Ramp.c").read_text().replace('#include "fmu_frame.c"', frame.replace(
        "    if (!CAN_ROLL_BACK || state == NULL) return fmi2Error;",
        '    log_message(m, fmi2Error, "logStatusError", "this FMU cannot set its state");\n    return fmi2Error;'))
    fussy = (SOURCES / "Ramp.c").read_text().replace(
        "static fmi2Status model_step(Model *m, double t, double h) { (void)m; (void)t; (void)h; return fmi2OK; }",
        """static fmi2Status model_step(Model *m, double t, double h) {
    if (t + h > 0.33 && t + h < 0.37) {
        log_message(m, fmi2Error, "logStatusError", "no step may end between 0.33 and 0.37 s");
        return fmi2Error;
    }
    return fmi2OK;
}""")
    stopper = (SOURCES / "Ticker.c").read_text().replace("        m->v.r[1] = time;\n",
                                                         "        m->v.r[1] = time;\n"
                                                         "        info->terminateSimulation = fmi2True;\n")
    erring = (SOURCES / "Counter.c").read_text().replace('log_message(m, fmi2Discard, "logStatusDiscard",',
                                                        'log_message(m, fmi2Error, "logStatusError",')
    refusal = ('if (!m->entered && #Kind[0] == \'R\' && vr[k] == 0) { log_message(m, fmi2Error, "logStatusError", '
               '"u is an input: set it in initialization mode or later"); return fmi2Error; } ')
    strict_frame = (
        frame.replace("    int model_exchange;\n", "    int model_exchange;\n    int entered;\n")
        .replace("fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }",
                 "fmi2Status fmi2EnterInitializationMode(fmi2Component c) { ((Model *)c)->entered = 1; "
                 "return fmi2OK; }")
        .replace("    memset(&m->v, 0, sizeof m->v);\n", "    memset(&m->v, 0, sizeof m->v);\n    m->entered = 0;\n")
        .replace("            m->v.field[vr[k]] = value[k];", f"            {refusal}m->v.field[vr[k]] = value[k];"))
    assert strict_frame.count("entered") == 4
    strict = (SOURCES / "Gain.c").read_text().replace('#include "fmu_frame.c"', strict_frame)
    reporting = {name: (SOURCES / "Counter.c").read_text().replace(
        '#include "fmu_frame.c"', "#include <math.h>\n" + frame.replace("    *value = ((Model *)c)->v.time;",
                                                                          f"    *value = {last}; (void)c;"))
        for name, last in (("LostCounter", "-1.0"), ("FarCounter", "HUGE_VAL"))}
    unsure = (SOURCES / "Counter.c").read_text().replace('#include "fmu_frame.c"', frame.replace(
        "    *value = ((Model *)c)->v.terminated;\n    return fmi2OK;",
        "    (void)c; (void)value;\n    return fmi2Error;"))
    warning_stair = (SOURCES / "Stair.c").read_text().replace('#include "fmu_frame.c"', frame.replace(
        "    *value = ((Model *)c)->v.time;\n    return fmi2OK;",
        "    *value = ((Model *)c)->v.time;\n    return fmi2Warning;"))
    stubborn = (SOURCES / "Ramp.c").read_text().replace('#include "fmu_frame.c"', frame.replace(
        "fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }",
        'fmi2Status fmi2Terminate(fmi2Component c) {\n    log_message((Model *)c, fmi2Error, "logStatusError", '
        '"this FMU cannot terminate");\n    return fmi2Error;\n}'))
    assert "cannot terminate" in stubborn
    refusing = (SOURCES / "Ramp.c").read_text().replace('#include "fmu_frame.c"', frame.replace(
        "    m = calloc(1, sizeof(Model));\n",
        "    callbacks->logger(callbacks->componentEnvironment, name, fmi2Error, \"logStatusError\",\n"
        '                      "no licence here");\n'
        "    return NULL;\n    m = calloc(1, sizeof(Model));\n"))
    assert "no licence here" in refusing
    soon = (SOURCES / "Ramp.c").read_text().replace("m->v.r[0] = m->v.time;", "m->v.r[0] = m->v.time + 1e-4;")
    return {"LyingRamp": build("LyingRamp", dest, code=ramp, variables=MODELS["Ramp"]),
            "Soon": build("Soon", dest, code=soon, variables=MODELS["Ramp"]),
            "StrictGain": build("StrictGain", dest, code=strict, variables=MODELS["Gain"]),
            **{name: build(name, dest, code=code, like="Counter") for name, code in reporting.items()},
            "UnsureCounter": build("UnsureCounter", dest, code=unsure, like="Counter"),
            "WarningStair": build("WarningStair", dest, code=warning_stair, like="Stair"),
            "StubbornRamp": build("StubbornRamp", dest, code=stubborn, variables=MODELS["Ramp"]),
            "RefusingRamp": build("RefusingRamp", dest, code=refusing, variables=MODELS["Ramp"]),
            "ErringCounter": build("ErringCounter", dest, code=erring, like="Counter"),
            "ForgetfulRamp": build("ForgetfulRamp", dest, code=forgetful, variables=MODELS["Ramp"]),
            "FussyRamp": build("FussyRamp", dest, code=fussy, variables=MODELS["Ramp"]),
            "Stopper": build("Stopper", dest, code=stopper, like="Ticker"),
            "Flipper": build("Flipper", dest, code=flipper,
                             variables=[Var("y", "Real", "output", 0), Var("flips", "Integer", "output", 0)])}


def ramp_system(c_fmus, **options) -> System:
    return System([Instance("ramp", c_fmus["Ramp"])], **options)


# --- what the master refuses, at the boundary ---------------------------------------------------------------


@pytest.mark.parametrize("step", [0.0, -0.1, math.inf, math.nan])
def test_a_step_that_is_not_a_finite_positive_number_is_refused_naming_it(step):
    with pytest.raises(ValueError, match=rf"^step = {re.escape(repr(step))}; allowed: a finite communication step"):
        Master(System([]), step=step)


def test_a_tolerance_not_below_the_step_is_refused_unless_the_steps_are_fixed(c_fmus):
    with pytest.raises(ValueError, match=r"^tolerance = 0\.1 s is not smaller than the step = 0\.1 s"):
        Master(ramp_system(c_fmus), step=0.1, tolerance=0.1)
    result = Master(ramp_system(c_fmus), step=0.1, tolerance=0.1, fixed_step=True).simulate(0.0, 0.3)
    assert list(result.values["ramp.y"]) == pytest.approx([0.0, 0.1, 0.2, 0.3], abs=1e-15)


@pytest.mark.parametrize("timeout", [0.0, -1.0, math.inf, math.nan])
def test_a_timeout_that_is_not_a_finite_positive_number_is_refused(c_fmus, timeout):
    with pytest.raises(ValueError, match=rf"^timeout = {re.escape(repr(timeout))}; allowed: a finite number"):
        Master(ramp_system(c_fmus), step=0.1, timeout=timeout)


def test_a_run_within_its_timeout_ends_normally(c_fmus):
    result = Master(ramp_system(c_fmus), step=0.1, timeout=60.0).simulate(0.0, 0.5)
    assert result.complete and len(result.values) == 6


def test_a_run_of_exactly_max_steps_runs_and_one_step_more_is_refused(c_fmus):
    result = Master(ramp_system(c_fmus), step=0.1, max_steps=10).simulate(0.0, 1.0)
    assert result.complete and result.statistics.steps == 10 and len(result.values) == 11
    with pytest.raises(ValueError, match="takes 11 communication steps, above the limit of 10"):
        Master(ramp_system(c_fmus), step=0.1, max_steps=10).simulate(0.0, 1.1)
    assert Master(ramp_system(c_fmus), step=0.1, max_steps=1).simulate(0.0, 0.1).statistics.steps == 1


@pytest.mark.parametrize("max_steps", [0, -1, 2.0, True])
def test_max_steps_must_be_a_whole_number_of_at_least_one(max_steps):
    with pytest.raises(ValueError, match=rf"^max_steps = {max_steps!r}; allowed: an integer >= 1$"):
        Master(System([]), step=0.1, max_steps=max_steps)


def test_steps_cut_by_events_stop_the_run_at_twice_max_steps_and_1000(own_fmus):
    """A time-event source that is always 1e-4 s ahead cuts every step: a run of 2 grid steps may take
    2 * 2 + 1000 communication steps; the 1005th is refused, with the rows so far."""
    system = System([Instance("soon", own_fmus["Soon"])], time_events=["soon.y"])
    with pytest.raises(MasterError, match=r"^the run has taken 1005 communication steps by t = 0\.1005\d* s, more "
                                          r"than twice max_steps = 2: events cut the steps too often") as caught:
        Master(system, step=0.1, max_steps=2).simulate(0.0, 0.2)
    assert caught.value.result.statistics.steps == 1005


def test_a_step_below_the_resolution_of_the_times_is_refused_and_one_above_it_is_not():
    """1e-16 s added to 1.0 or 2.0 changes nothing (their spacing is 2.2e-16 and 4.4e-16): refused.  From -1.0
    the grid goes up towards 0, where the spacing is 1.1e-16: -1.0 + 1e-16 is another time, so is 0.5 + 1e-16."""
    master = Master(System([]), step=1e-16, tolerance=1e-17, max_steps=10**17)
    with pytest.raises(ValueError, match=r"step = 1e-16 s is below the resolution of the times 1\.0 to 2\.0 s"):
        master.check_run(1.0, 2.0)
    with pytest.raises(ValueError, match=r"step = 1e-16 s is below the resolution of the times 0\.5 to 1\.0 s"):
        master.check_run(0.5, 1.0)  # the stop alone: 1.0 + 1e-16 is 1.0 (1.0 - 1e-16 is not), 0.5 + 1e-16 is not 0.5
    master.check_run(-1.0, 0.5)


@pytest.mark.parametrize("steps", [5, 10])
def test_profiling_counts_the_fmu_calls_of_the_stepping_loop_only(c_fmus, steps):
    """The gain (its input unconnected): the first exchange reads y, then each step is a doStep and a read of y;
    setting its start value k, initialization and reading k after it are not counted."""
    system = System([Instance("gain", c_fmus["Gain"], {"k": 3.0})])
    began = time.perf_counter()
    result = Master(system, step=0.1, profile=True).simulate(0.0, steps * 0.1)
    elapsed = time.perf_counter() - began
    assert result.statistics.fmu_calls == {"gain": 1 + 2 * steps} and result.parameters == {"gain.k": 3.0}
    assert result.statistics.do_step_calls == {"gain": steps}
    assert 0.0 < result.statistics.fmu_seconds["gain"] < elapsed  # inside the run's own time


def test_what_cannot_be_a_time_event_source_or_an_indicator_is_refused_with_what_can(c_fmus):
    types = Instance("types", c_fmus["AllTypes"])
    with pytest.raises(MasterError, match=r"types\.s_out is a String and cannot be a time-event source; allowed: "
                                          r"Real \(Float64, Float32\)$"):
        Master(System([types], time_events=["types.s_out"]), step=0.1).simulate(0.0, 0.1)
    with pytest.raises(MasterError, match=r"types\.s_out is a String and cannot be an event indicator; allowed: "
                                          r"a scalar of a Real, Integer, Enumeration or Boolean type$"):
        Master(System([types], indicators=[EventIndicator("types.s_out")]), step=0.1).simulate(0.0, 0.1)


def test_a_start_value_of_a_variable_the_fmu_lacks_is_refused_with_close_names(c_fmus):
    with pytest.raises(StartValueError, match=r"instance 'gain' \(Gain\.fmu\) has no variable 'kk'; close names: k"):
        Master(System([Instance("gain", c_fmus["Gain"], {"kk": 3.0})]), step=0.1).simulate(0.0, 0.1)


@pytest.mark.parametrize("value", [[1.0, 2.0], [1.0, 2.0, 3.0, 4.0], 1.0])
def test_an_array_start_value_needs_one_value_per_element(c_fmus3, value):
    with pytest.raises(StartValueError, match=rf"^start value a\.array_in = {re.escape(repr(value))}: a\.array_in is "
                                              r"an array of 3 Float64; allowed: a list of 3 values$"):
        Master(System([Instance("a", c_fmus3["AllTypes3"], {"array_in": value})]), step=0.1).simulate(0.0, 0.1)


def test_the_warning_about_an_fmu_without_state_access_points_at_the_callers_line(c_fmus):
    """Where Python shows the warning: the line that called simulate(), not a line of the master."""
    system = System([Instance("ball", c_fmus["BouncingBallNoRollback"])], indicators=[EventIndicator("ball.bounces")])
    with pytest.warns(UserWarning, match="cannot get and set their state") as caught:
        Master(system, step=0.1).simulate(0.0, 0.2)
    assert [warning.filename for warning in caught] == [__file__]


# --- counts ------------------------------------------------------------------------------------------------


def test_the_statistics_count_every_dostep_and_the_derivative_evaluations(c_fmus):
    """A ramp beside a Model Exchange ball: the ball's bounce ends every instance's step, so each is stepped
    once per communication step, 10 on the grid and one more at the bounce."""
    system = System([Instance("ramp", c_fmus["Ramp"]),
                     Instance("ball", c_fmus["BouncingBall"], interface=MODEL_EXCHANGE)])
    statistics = Master(system, step=0.1).simulate(0.0, 1.0).statistics
    assert statistics.steps == 11
    assert statistics.do_step_calls == {"ramp": 11, "ball": 11}
    assert statistics.derivative_calls["ball"] > 0 and "ramp" not in statistics.derivative_calls


# --- time events -------------------------------------------------------------------------------------------


def test_of_two_indicators_crossing_in_one_step_the_earlier_is_located_first_and_named(c_fmus):
    """Both ramps cross their levels in the step from 0.2 to 0.3 s: a.y (listed first) at 0.25, b.y at 0.22.
    The earlier is located first, under its own name, and then the other."""
    system = System([Instance("a", c_fmus["Ramp"]), Instance("b", c_fmus["Ramp"])],
                    indicators=[EventIndicator("a.y", level=0.25), EventIndicator("b.y", level=0.22)])
    events = Master(system, step=0.1, tolerance=1e-10).simulate(0.0, 0.5).statistics.events
    assert [(e.indicator, e.direction) for e in events] == [("b.y", 1), ("a.y", 1)]
    assert [e.time for e in events] == pytest.approx([0.22, 0.25], abs=1e-10)


def test_each_time_event_source_fires_once_at_its_own_instant_without_a_direction(c_fmus):
    """Two gains holding the instants 0.25 and 0.45 s (k u) as time-event sources: each fires once, at its own
    instant, as a time event (direction 0)."""
    system = System([Instance("early", c_fmus["Gain"], {"u": 0.125}), Instance("late", c_fmus["Gain"], {"u": 0.225})],
                    time_events=["early.y", "late.y"])
    events = Master(system, step=0.1).simulate(0.0, 1.0).statistics.events
    assert [(e.indicator, e.direction, e.kind) for e in events] == [("early.y", 0, "time"), ("late.y", 0, "time")]
    assert [e.time for e in events] == pytest.approx([0.25, 0.45], abs=1e-15)


def test_the_time_events_of_a_model_exchange_fmu_have_no_direction(c_fmus):
    events = Master(System([Instance("ticker", c_fmus["Ticker"])]), step=0.1).simulate(0.0, 0.6).statistics.events
    assert [(e.indicator, e.direction, e.kind) for e in events] == [("ticker.nextEventTime", 0, "time")] * 2
    assert [e.time for e in events] == pytest.approx([0.25, 0.5], abs=1e-15)


# --- instances that stop at events of their own ------------------------------------------------------------


def test_two_balls_returning_early_at_different_bounces_in_one_step_are_both_exact(c_fmus3):
    """Two FMI 3.0 balls dropped from 1.0 and 0.8 m return early at their bounces (0.4515 and 0.4039 s), both in
    the first step of 0.5 s: the first stepped must be set back to the second's earlier bounce, and each bounce
    is a communication point with both balls at their closed-form states there."""
    system = System([Instance("high", c_fmus3["BouncingBall3"]), Instance("low", c_fmus3["BouncingBall3"], {"h": 0.8})])
    result = Master(system, step=0.5).simulate(0.0, 1.0)
    times = result.values["time"]
    for bounce in (math.sqrt(1.6 / G), math.sqrt(2.0 / G)):
        row = np.flatnonzero(np.abs(times - bounce) <= 1e-12)[-1]
        assert result.values["high.h"][row] == pytest.approx(ball_state(times[row])[0], abs=1e-12)
        assert result.values["low.h"][row] == pytest.approx(ball_state(times[row], h0=0.8)[0], abs=1e-12)


def test_an_instance_that_stopped_early_after_one_without_state_access_stepped_past_is_named(c_fmus3):
    """The ball without state access (NoState3, bouncing at 0.4515 s) is stepped first, and returns early there;
    the ball from 0.8 m then returns early at its own bounce, 0.4039 s, which the first has passed already."""
    system = System([Instance("blind", c_fmus3["NoState3"]), Instance("low", c_fmus3["BouncingBall3"], {"h": 0.8})])
    with pytest.raises(MasterError, match=r"instance 'low' stopped at an event of its own at t = 0\.4038\d+ s, but "
                                          r"blind stepped past it already and cannot go back"):
        Master(system, step=0.5).simulate(0.0, 1.0)


def test_an_indicator_on_a_local_of_a_model_exchange_instance_is_read_at_its_event(c_fmus):
    """der_h (a local, = v) of the ME ball falls through -4.2 m/s at 4.2 / g s, inside the step that ends at the
    bounce (where v = -4.43 m/s): located there, before the bounce (whose jump of der_h back through -4.2 is part
    of the bounce, one event)."""
    system = System([Instance("ball", c_fmus["BouncingBall"], interface=MODEL_EXCHANGE)],
                    indicators=[EventIndicator("ball.der_h", level=-4.2)])
    events = Master(system, step=0.1, tolerance=1e-10).simulate(0.0, 1.0).statistics.events
    assert [(e.indicator, e.direction) for e in events] == [("ball.der_h", -1), ("ball.event_indicator[0]", -1)]
    assert [e.time for e in events] == pytest.approx([4.2 / G, bounce_times(1.0)[0]], abs=1e-9)


# --- failures ----------------------------------------------------------------------------------------------


def test_an_fmu_refusing_to_save_its_state_stops_the_run_with_its_message(own_fmus):
    system = System([Instance("ramp", own_fmus["LyingRamp"])], indicators=[EventIndicator("ramp.y", level=0.25)])
    with pytest.raises(MasterError, match=r"instance 'ramp' \(LyingRamp\.fmu\) failed in fmiGetFMUState: .*FMU log: "
                                          r".*this FMU cannot get its state") as caught:
        Master(system, step=0.1).simulate(0.0, 1.0)
    assert caught.value.result is not None and not caught.value.result.complete


def test_an_indicator_crossing_again_and_again_at_one_instant_stops_the_run(own_fmus):
    """The flipper's y crosses 0 in every step however short: each crossing is located within the tolerance
    after the one before (0.4 of it here, so that they drift apart), and the 22nd in a row ends the run at once
    (before: it went on, a few 1e-11 s per step, until the step limit), with the rows up to the 21st flip."""
    system = System([Instance("flipper", own_fmus["Flipper"])], indicators=[EventIndicator("flipper.y")])
    with pytest.raises(MasterError, match=r"^indicator flipper\.y crosses again and again at t = .*\(chattering\)") \
            as caught:
        Master(system, step=0.1, tolerance=1e-10, max_steps=1000).simulate(0.0, 1.0)
    values = caught.value.result.values
    assert values["flipper.flips"][-1] == 21 and len(values) == 44 and values["time"][-1] < 22e-10


def test_an_fmu_refusing_to_restore_its_state_stops_the_run_with_its_message(own_fmus):
    system = System([Instance("ramp", own_fmus["ForgetfulRamp"])], indicators=[EventIndicator("ramp.y", level=0.25)])
    with pytest.raises(MasterError, match=r"^instance 'ramp' \(ForgetfulRamp\.fmu\) failed in fmiSetFMUState: .*"
                                          r"FMU log: .*this FMU cannot set its state"):
        Master(system, step=0.1).simulate(0.0, 1.0)


def test_an_fmu_failing_while_its_crossing_is_located_stops_the_run_with_its_own_message(own_fmus):
    """y crosses 0.35 in the step from 0.3 to 0.4 s; the first trial of the location, a step to 0.35 s, fails."""
    system = System([Instance("ramp", own_fmus["FussyRamp"])], indicators=[EventIndicator("ramp.y", level=0.35)])
    with pytest.raises(MasterError, match=r"^instance 'ramp' \(FussyRamp\.fmu\) failed in doStep\(t=0\.3\d*, h=0\.0"
                                          r".*no step may end between 0\.33 and 0\.37 s") as caught:
        Master(system, step=0.1).simulate(0.0, 1.0)
    assert caught.value.result.values["time"][-1] == pytest.approx(0.3)


def test_the_instances_stepped_after_one_that_ends_the_simulation_follow_it_to_where_it_ended(c_fmus):
    """The stair ends the simulation in its step from 0.9 to 1.0 s, having reached 1.0 s (fmi2Discard,
    fmi2Terminated, fmi2LastSuccessfulTime 1.0): the ramp, stepped after it, is stepped to 1.0 s too."""
    system = System([Instance("stair", c_fmus["Stair"]), Instance("ramp", c_fmus["Ramp"])])
    result = Master(system, step=0.1).simulate(0.0, 3.0)
    assert result.complete and result.ended_by.startswith("instance 'stair' ended the simulation at t = 1.0")
    last = result.values[-1]
    assert (last["time"], last["ramp.y"], last["stair.counter"]) == (pytest.approx(1.0), pytest.approx(1.0), 10)


def test_two_fmus_ending_the_simulation_in_the_same_step_end_it_cleanly(c_fmus3):
    """Two FMI 3.0 counters with the limit 5 both return terminateSimulation from their fifth doStep: the first
    ends the run at 0.5 s; the second, stepped there after it, ends too, which changes nothing."""
    system = System([Instance("a", c_fmus3["Counter3"]), Instance("b", c_fmus3["Counter3"])])
    result = Master(system, step=0.1).simulate(0.0, 3.0)
    assert result.complete and result.ended_by.startswith("instance 'a' ended the simulation at t = 0.5")
    last = result.values[-1]
    assert (last["time"], last["a.count"], last["b.count"]) == (pytest.approx(0.5), 5, 5)


def test_a_model_exchange_fmu_ending_the_simulation_at_an_event_of_its_input_ends_it_there(c_fmus3, own_fmus):
    """The stopper's input is the height of an FMI 3.0 ball that returns early at its bounce: when the height
    0 is set there, the event it causes ends the simulation, at the bounce, and the result is complete."""
    system = System([Instance("ball", c_fmus3["BouncingBall3"]), Instance("stopper", own_fmus["Stopper"])],
                    connections=[Connection("ball.h", "stopper.u")])
    result = Master(system, step=0.1).simulate(0.0, 1.0)
    bounce = bounce_times(1.0)[0]
    assert result.complete and "instance 'stopper' ended the simulation at t = 0.4515" in result.ended_by
    assert "terminateSimulation from fmi2NewDiscreteStates" in result.ended_by
    assert result.values["time"][-1] == pytest.approx(bounce, abs=1e-12)
    assert result.values["stopper.touched"][-1] and result.values["stopper.t_touch"][-1] == pytest.approx(bounce)


def test_a_model_exchange_fmu_ending_the_simulation_after_another_ones_event_has_that_events_right_limit_last(
        c_fmus, own_fmus):
    """The stopper fed by the height of a Model Exchange ball: at the bounce the master records the left limit
    (the ball falling, the stopper untouched), has the ball handle its event and exchanges; the height 0 then
    ends the simulation, and the last row is that right limit (the ball rising, the stopper touched)."""
    system = System([Instance("ball", c_fmus["BouncingBall"], interface=MODEL_EXCHANGE),
                     Instance("stopper", own_fmus["Stopper"])], connections=[Connection("ball.h", "stopper.u")])
    result = Master(system, step=0.1).simulate(0.0, 1.0)
    assert result.complete and "instance 'stopper' ended the simulation at t = 0.4515" in result.ended_by
    left, right = result.values[-2], result.values[-1]
    assert left["time"] == right["time"] == pytest.approx(bounce_times(1.0)[0], abs=1e-9)
    assert (left["ball.v"] < 0, bool(left["stopper.touched"])) == (True, False)
    assert (right["ball.v"] > 0, bool(right["stopper.touched"])) == (True, True)


@pytest.mark.parametrize(("start", "stop"), [(0.0, math.inf), (math.nan, 1.0), (0.0, math.nan), (1.0, 0.5),
                                             (1.0, 1.0), (-math.inf, 1.0)])
def test_a_run_whose_times_are_not_finite_or_not_in_order_is_refused(c_fmus, start, stop):
    with pytest.raises(ValueError, match=rf"^stop time {re.escape(repr(stop))} must be finite and after the start "
                                         rf"time {re.escape(repr(start))}$"):
        Master(ramp_system(c_fmus), step=0.1).simulate(start, stop)


def test_a_run_goes_from_0_to_1_s_unless_told(c_fmus):
    result = Master(ramp_system(c_fmus), step=0.25).simulate()
    assert list(result.values["time"]) == [0.0, 0.25, 0.5, 0.75, 1.0]


def test_a_binding_sets_a_parameter_from_another_instances_output_before_the_run(c_fmus):
    """b (listed first) takes its k from a's y = 3 * 0.5 at initialization: a is initialized first."""
    system = System([Instance("b", c_fmus["Gain"], {"u": 2.0}), Instance("a", c_fmus["Gain"], {"u": 0.5, "k": 3.0})],
                    bindings=[ParameterBinding("a.y", "b.k")])
    result = Master(system, step=0.1).simulate(0.0, 0.2)
    assert result.parameters == {"a.k": 3.0, "b.k": 1.5}
    assert list(result.values["b.y"]) == [3.0, 3.0, 3.0]


def test_a_master_indicator_on_a_model_exchange_fmus_own_event_costs_one_trial_per_event(c_fmus):
    """An indicator on the ME ball's own h: each bounce ends the step, the crossing seen there is verified with
    one trial just before it and is the bounce itself (located by the integrator), not located again."""
    system = System([Instance("ball", c_fmus["BouncingBall"], interface=MODEL_EXCHANGE)],
                    indicators=[EventIndicator("ball.h", -1)])
    result = Master(system, step=0.1).simulate(0.0, 2.0)
    statistics, bounces = result.statistics, bounce_times(2.0)
    assert [(e.indicator, e.direction) for e in statistics.events] == [("ball.h", -1)] * len(bounces)
    assert [e.time for e in statistics.events] == pytest.approx(bounces, abs=1e-8)
    assert statistics.location_trials == statistics.rollbacks == len(bounces) == 4


def test_an_fmu_that_ends_the_simulation_with_an_error_in_its_log_has_failed(own_fmus, c_fmus):
    """fmi2Discard with fmi2Terminated true is a clean end (the counter), unless the FMU logged an error with it:
    then the run fails, naming the step and the logged error (PythonFMU reports fmi2Terminated after any doStep
    that returned False)."""
    clean = Master(System([Instance("counter", c_fmus["Counter"], {"limit": 2})]), step=0.1).simulate(0.0, 1.0)
    assert clean.complete and clean.ended_by.startswith("instance 'counter' ended the simulation at t = 0.2 s")
    with pytest.raises(MasterError, match=r"^instance 'counter' \(ErringCounter\.fmu\) failed in doStep\(t=0\.2\d*, "
                                          r"h=0\.1\d*\).*FMU log: .*count reached its limit 2") as caught:
        Master(System([Instance("counter", own_fmus["ErringCounter"], {"limit": 2})]), step=0.1).simulate(0.0, 1.0)
    assert not caught.value.result.complete and list(caught.value.result.values["counter.count"]) == [0, 1, 2]


def test_an_fmi2_start_value_of_an_input_is_set_in_initialization_mode(own_fmus):
    """FMI 2.0 lets a master set an input in initialization mode, not before it (the strict gain refuses that):
    the start value u = 1.5 is taken, y = k u = 3.0 from the first row."""
    result = Master(System([Instance("gain", own_fmus["StrictGain"], {"u": 1.5})]), step=0.1).simulate(0.0, 0.2)
    assert list(result.values["gain.y"]) == [3.0, 3.0, 3.0]
    assert not [m for m in result.messages if m.status >= 3]


@pytest.mark.parametrize("name", ["LostCounter", "FarCounter"])
def test_an_fmu_ending_the_simulation_at_a_time_outside_the_step_ends_it_at_the_steps_start(own_fmus, name):
    """The counter ends the simulation in its step from 0.5 s; a last successful time before that step (-1.0 s) or
    not finite cannot be where it ended: the run ends at 0.5 s, the row there being the last."""
    result = Master(System([Instance("counter", own_fmus[name], {"limit": 5})]), step=0.1).simulate(0.0, 3.0)
    assert result.complete and result.ended_by == ("instance 'counter' ended the simulation at t = 0.5 s (fmi2Discard "
                                                   "with fmi2Terminated)")
    assert result.values["time"][-1] == pytest.approx(0.5)
    assert list(result.values["counter.count"]) == [0, 1, 2, 3, 4, 5]


def test_a_bounce_counted_by_an_integer_indicator_is_located_by_bisection_alone(c_fmus):
    """The ball's Integer output ``bounces`` changes at each impact: each is located by halving the step it lies in
    until the bracket is the tolerance wide, ceil(log2(h / tolerance)) trials after one roll-back, and nothing else
    costs a trial (the bounces before 1.5 s, in closed form: 0.45 s and 1.08 s)."""
    h, tolerance = 0.01, 1e-10
    system = System([Instance("ball", c_fmus["BouncingBall"])], indicators=[EventIndicator("ball.bounces")])
    stats = Master(system, step=h, tolerance=tolerance).simulate(0.0, 1.5).statistics
    expected = bounce_times(1.5)
    assert len(expected) == 2 and [e.time for e in stats.events] == pytest.approx(expected, abs=1e-9)
    assert stats.rollbacks == 2 and stats.location_trials == 2 * math.ceil(math.log2(h / tolerance)) == 2 * 27


def test_a_discard_from_an_fmu_that_cannot_say_whether_it_terminated_is_a_failure(own_fmus):
    """fmi2Discard from doStep, and fmi2GetBooleanStatus(fmi2Terminated) fails: the FMU did not ask to end the run,
    so the step failed, named with what the counter logged."""
    with pytest.raises(MasterError, match=r"^instance 'counter' \(UnsureCounter\.fmu\) failed in doStep\(t=0\.2\d*, "
                                          r"h=0\.1\d*\): .*FMU log: .*count reached its limit 2") as caught:
        Master(System([Instance("counter", own_fmus["UnsureCounter"], {"limit": 2})]), step=0.1).simulate(0.0, 1.0)
    assert list(caught.value.result.values["counter.count"]) == [0, 1, 2]


def test_a_last_successful_time_given_with_a_warning_is_where_the_simulation_ended(own_fmus, c_fmus):
    """The stair ends the simulation having reached the end of its step from 0.9 s; its fmi2GetRealStatus says
    1.0 s with fmi2Warning, which is a value like fmi2OK's: the run ends at 1.0 s, the ramp stepped there too."""
    system = System([Instance("stair", own_fmus["WarningStair"]), Instance("ramp", c_fmus["Ramp"])])
    result = Master(system, step=0.1).simulate(0.0, 3.0)
    assert result.complete and result.ended_by.startswith("instance 'stair' ended the simulation at t = 1.0")
    last = result.values[-1]
    assert (last["time"], last["ramp.y"], last["stair.counter"]) == (pytest.approx(1.0), pytest.approx(1.0), 10)


def test_an_fmi3_step_that_warns_is_taken_and_counted(tmp_path, monkeypatch):
    """FMI 3.0 Co-Simulation: the counter (limit 5) whose doStep to count 2 returns fmi3Warning, with a message: the
    warning is logged, the step taken like any other, and the run ends where the counter ends it, 5 doSteps in."""
    import dataclasses

    import c_fmus3

    source = (c_fmus3.SOURCES / "Counter3.c").read_text().replace(
        "v->limit, end);\n    }\n    return fmi3OK;",
        'v->limit, end);\n    }\n    if (v->count == 2) {\n        log_message(m, fmi3Warning, "logStatusWarning", '
        '"count is 2");\n        return fmi3Warning;\n    }\n    return fmi3OK;')
    assert "count is 2" in source
    (tmp_path / "WarningCounter3.c").write_text(source)
    monkeypatch.setitem(c_fmus3.MODELS, "WarningCounter3",
                        dataclasses.replace(c_fmus3.MODELS["Counter3"], source=str(tmp_path / "WarningCounter3")))
    fmu = c_fmus3.build("WarningCounter3", tmp_path)
    result = Master(System([Instance("counter", fmu, {"limit": 5})]), step=0.1).simulate(0.0, 3.0)
    assert result.complete and result.ended_by.startswith("instance 'counter' ended the simulation at t = 0.5")
    assert list(result.values["counter.count"]) == [0, 1, 2, 3, 4, 5]
    assert result.statistics.do_step_calls == {"counter": 5}
    assert [m.message for m in result.messages if m.status == 1] == ["count is 2"]


def test_a_misspelt_name_gets_at_most_four_close_names(c_fmus):
    """Five inputs of AllTypes are as close to 'x_in' (r_in, i_in, e_in, b_in, s_in): four are named."""
    with pytest.raises(StartValueError, match=r"instance 'types' \(AllTypes\.fmu\) has no variable 'x_in'; close "
                                              r"names: ") as caught:
        Master(System([Instance("types", c_fmus["AllTypes"], {"x_in": 1.0})]), step=0.1).simulate(0.0, 0.1)
    named = str(caught.value).split("close names: ")[1].split(", ")
    assert len(named) == 4 and set(named) < {"r_in", "i_in", "e_in", "b_in", "s_in"}


def test_an_fmu_whose_terminate_fails_still_gives_the_complete_result(own_fmus):
    """fmi2Terminate after the last step fails: every row is there and the result is complete (the instance's reset
    decides whether it can be used again); the failure is in the FMU log of the result."""
    result = Master(System([Instance("ramp", own_fmus["StubbornRamp"])]), step=0.1).simulate(0.0, 0.3)
    assert result.complete and list(result.values["ramp.y"]) == pytest.approx([0.0, 0.1, 0.2, 0.3], abs=1e-15)
    assert [m.message for m in result.messages if m.status == 3] == ["this FMU cannot terminate"]


def test_an_fmu_that_refuses_to_be_instantiated_is_named_with_what_it_logged(own_fmus):
    path = own_fmus["RefusingRamp"]
    with pytest.raises(MasterError, match=rf"^instance 'ramp': cannot load {re.escape(repr(str(path)))}: .*; FMU log: "
                                          r".*no licence here"):
        Master(System([Instance("ramp", path)]), step=0.1).simulate(0.0, 0.3)


def test_an_fmu_that_may_return_early_gives_one_row_per_grid_point_until_it_does(c_fmus3):
    """The FMI 3.0 ball (mightReturnEarlyFromDoStep) falls from 1 m: its first bounce is at 0.45 s, so a run to
    0.3 s has no event, and the rows are the four grid points, each once, with the free fall's height."""
    result = Master(System([Instance("ball", c_fmus3["BouncingBall3"])]), step=0.1).simulate(0.0, 0.3)
    assert list(result.values["time"]) == pytest.approx([0.0, 0.1, 0.2, 0.3], abs=1e-15)
    assert list(result.values["ball.h"]) == pytest.approx([1.0 - 0.5 * G * t * t for t in (0.0, 0.1, 0.2, 0.3)],
                                                          abs=1e-6)
    assert result.statistics.events == []


def test_profiled_runs_of_one_reused_instance_do_not_pile_up_timing_wrappers(c_fmus):
    """A profiled run wraps the FMU calls it times and takes the wrappers off when it closes the instance: 300 profiled
    runs of one reused instance each count the same calls.  (Wrappers left on the instance would nest one call
    deeper per run: with the recursion limit 200 frames above this test, a run before the 200th would fail.)"""
    system = System([Instance("ramp", c_fmus["Ramp"])])
    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(len(inspect.stack(0)) + 200)
    try:
        counts = [Master(system, step=0.5, profile=True).simulate(0.0, 0.5).statistics.fmu_calls for _ in range(300)]
    finally:
        sys.setrecursionlimit(limit)
    assert counts == [{"ramp": 3}] * 300


def test_a_time_event_a_few_ulps_before_a_grid_point_is_taken_at_the_grid_point(c_fmus):
    """The gain announces a time event (y = k u) ten ulps before the third grid point 3 * 0.1 (within the 8 ulps of 1
    that two instants may differ by): the step is not cut, the event is at the grid point, recorded there twice (the
    value held over the step, then the one after)."""
    grid = 3 * 0.1
    when = grid
    for _ in range(10):
        when = math.nextafter(when, 0.0)
    system = System([Instance("clock", c_fmus["Gain"], {"u": 1.0, "k": when})], time_events=["clock.y"])
    result = Master(system, step=0.1).simulate(0.0, 0.5)
    assert [(e.time, e.indicator, e.kind) for e in result.statistics.events] == [(grid, "clock.y", "time")]
    assert list(result.values["time"]) == [0.0, 0.1, 0.2, grid, grid, 4 * 0.1, 5 * 0.1]
    assert result.statistics.steps == 5


def test_two_fmus_that_stop_at_events_of_their_own_and_disagree_are_refused_naming_both_instants(
        c_fmus3, tmp_path, monkeypatch):
    """'a' (FMI 3.0) returns early halfway through any step shorter than 0.06 s and takes longer ones whole; the ball
    'b' returns early at its first bounce, 0.4515 s, in the step from 0.4 s.  'a' took that step whole, is set back
    and stepped to the bounce, 0.0515 s, and now stops halfway, at 0.4258 s: the two disagree, and the run says so."""
    import dataclasses

    import c_fmus3 as builder3

    counter = (builder3.SOURCES / "Counter3.c").read_text()
    source = counter[:counter.index("static fmi3Status model_step")] + """
static fmi3Status model_step(Instance *m, double end, Step *s) {
    Variables *v = &m->s.v;
    if (MIGHT_RETURN_EARLY && m->early_return_allowed && end - v->time < 0.06) {
        v->time += 0.5 * (end - v->time);
        s->early_return = 1;
        return fmi3OK;
    }
    v->time = end;
    return fmi3OK;
}
"""
    (tmp_path / "Skittish3.c").write_text(source)
    monkeypatch.setitem(builder3.MODELS, "Skittish3", dataclasses.replace(
        builder3.MODELS["Counter3"], source=str(tmp_path / "Skittish3"), might_return_early=True))
    skittish = builder3.build("Skittish3", tmp_path)
    bounce = bounce_times(1.0)[0]
    system = System([Instance("a", skittish), Instance("b", c_fmus3["BouncingBall3"])])
    with pytest.raises(MasterError, match=r"^instances 'a' and 'b' stop at events of their own that disagree: "
                                          r"(\S+) and (\S+) s$") as caught:
        Master(system, step=0.1).simulate(0.0, 1.0)
    stopped_a, stopped_b = (float(x) for x in re.match(r".*disagree: (\S+) and (\S+) s$", str(caught.value)).groups())
    assert stopped_b == pytest.approx(bounce, abs=1e-12) and stopped_a == pytest.approx(0.4 + (bounce - 0.4) / 2,
                                                                                         abs=1e-12)


# --- indicators that reach exactly zero ---------------------------------------------------------------------

DWELL = """/* y (Real 0, output) = t - a before a, 0 from a to b, t - b after b: Real a (1), b (2), parameters. */
#define N_REAL 3
#define N_INTEGER 0
#define N_BOOLEAN 0
#define N_STRING 0
#include "fmu_frame.c"

static void model_start(Model *m) { m->v.r[1] = 0.25; m->v.r[2] = 0.27; }
static void model_outputs(Model *m) {
    double t = m->v.time;
    m->v.r[0] = t < m->v.r[1] ? t - m->v.r[1] : t < m->v.r[2] ? 0.0 : t - m->v.r[2];
}
static fmi2Status model_step(Model *m, double t, double h) { (void)m; (void)t; (void)h; return fmi2OK; }
"""


@pytest.mark.parametrize("level", [0.25, 0.5, 0.22])
def test_a_straight_line_through_a_level_is_one_event_in_three_trials(c_fmus, level):
    """The ramp's y - level is a straight line: a trial hits its root exactly (0 there, or the grid does at
    0.5). Leaving 0 on the same side right after is the same crossing: one event, its two rows and the grid's,
    in three trials (once 34 and two more rows at 9e-11 s after the event)."""
    system = System([Instance("ramp", c_fmus["Ramp"])], indicators=[EventIndicator("ramp.y", level=level)])
    result = Master(system, step=0.1, tolerance=1e-10).simulate(0.0, 0.8)
    (event,) = result.statistics.events
    assert event.time == pytest.approx(level, abs=1e-10) and event.direction == 1
    times = result.values["time"]
    assert len(times) == 9 + 2 - (level == 0.5)  # the grid (0.5 on it) and the event's two rows
    assert np.all((times == event.time) | (np.abs(times / 0.1 - np.round(times / 0.1)) < 1e-9))
    assert result.statistics.location_trials <= 3


def test_an_indicator_that_rests_at_zero_and_then_leaves_it_has_an_event_at_each_end(tmp_path):
    """y reaches 0 at 0.25 s, rests there until 0.27 s and rises on: two rising events, the second where y
    leaves 0 (one trial just after the first event tells that y did not leave 0 at once)."""
    fmu = build("Dwell", tmp_path, code=DWELL, variables=[
        Var("y", "Real", "output", 0), Var("a", "Real", "parameter", 1, 0.25), Var("b", "Real", "parameter", 2, 0.27)])
    system = System([Instance("dwell", fmu)], indicators=[EventIndicator("dwell.y")])
    events = Master(system, step=0.1, tolerance=1e-10).simulate(0.0, 0.5).statistics.events
    assert [(e.direction, e.kind) for e in events] == [(1, "state"), (1, "state")]
    assert [e.time for e in events] == pytest.approx([0.25, 0.27], abs=1e-10)


# --- stopping a run from outside ----------------------------------------------------------------------------


def test_a_stop_requested_during_a_run_stops_it_between_fmu_calls_with_the_rows_so_far(c_fmus):
    """request_stop from the progress hook (as a signal handler or another thread would call it) at t = 0.3:
    the run stops at the next point between FMU calls, says why and where, and keeps its rows; the same master
    then runs again to the end."""
    system = System([Instance("ramp", c_fmus["Ramp"])])
    master = Master(system, step=0.1)
    master.progress = lambda t: master.request_stop("the test") if t >= 0.3 - 1e-12 else None
    with pytest.raises(MasterError, match=r"^stopped by the test; stopped at t = 0\.30000000000000004 s$") as caught:
        master.simulate(0.0, 1.0)
    assert list(caught.value.result.values["time"]) == pytest.approx([0.0, 0.1, 0.2, 0.3])
    master.progress = None
    assert master.simulate(0.0, 1.0).values["time"][-1] == 1.0


def test_a_stop_requested_between_runs_stops_the_next_run_at_once(c_fmus):
    master = Master(System([Instance("ramp", c_fmus["Ramp"])]), step=0.1)
    master.request_stop("an early request")
    with pytest.raises(MasterError, match=r"^stopped by an early request; stopped at t = 0\.0 s$") as caught:
        master.simulate(0.0, 1.0)
    assert list(caught.value.result.values["time"]) == [0.0]
    assert master.simulate(0.0, 0.5).values["time"][-1] == 0.5  # one request stops one run


def test_the_timeout_of_a_finished_run_does_not_stop_the_next_one(c_fmus):
    """A run that ends well within its timeout of 0.3 s; 0.4 s later the same master runs again: its timer
    was cancelled with the run, so the second run is not stopped on arrival."""
    master = Master(System([Instance("ramp", c_fmus["Ramp"])]), step=0.1, timeout=0.3)
    assert master.simulate(0.0, 1.0).values["time"][-1] == 1.0
    time.sleep(0.4)
    assert master.simulate(0.0, 1.0).values["time"][-1] == 1.0

"""Model Exchange instances at the edges of what they do (harness/cosim/instances/model_exchange.py and
integrators.py), on FMI 2.0 C FMUs of these tests' own built on tests/cfmus/fmu_frame.c: event iterations
that need many updates, step events and termination from fmi2CompletedIntegratorStep, state events of an FMU
without continuous states, the tolerance an FMU declares (found by ``mutation/run.py`` on those modules)."""

from __future__ import annotations

import pytest
from c_fmus import EXPERIMENTS, SOURCES, Var, bounce_times, build

from harness.cosim.instances.integrators import IntegratorOptions
from harness.cosim.master import MODEL_EXCHANGE, Instance, Master, MasterError, System

TICKER_HEAD = """#include <math.h>
#define CAN_ROLL_BACK 1
#define CO_SIMULATION 0
#define MODEL_EXCHANGE 1
#define N_STATES 0
#define N_EVENT_INDICATORS 1
static const int STATE_VRS[1] = {0}, DERIVATIVE_VRS[1] = {0};
"""
NO_STEP = """
static fmi2Status model_step(Model *m, double t, double h) {
    (void)t; (void)h;
    log_message(m, fmi2Error, "logStatusError", "no Co-Simulation interface");
    return fmi2Error;
}
"""

RESTLESS = TICKER_HEAD + """/* Time events every 0.25 s, each needing `needed` updates of the discrete states
 * (Integer parameter 1; the initial event one): Real t_last (0, local); Integer updates (0, output: those of
 * the last event). */
#define N_REAL 1
#define N_INTEGER 2
#define N_BOOLEAN 0
#define N_STRING 0
#include "fmu_frame.c"

static void model_start(Model *m) { m->v.i[1] = 100; }
static void model_outputs(Model *m) { (void)m; }
static void model_event_indicators(Model *m, double z[]) { (void)m; z[0] = 1.0; }

static void model_event(Model *m, fmi2EventInfo *info) {
    int needed = m->v.time > 0.0 ? m->v.i[1] : 1;
    if (m->v.time != m->v.r[0]) {
        m->v.r[0] = m->v.time;
        m->v.i[0] = 0;
    }
    m->v.i[0] += 1;
    info->newDiscreteStatesNeeded = m->v.i[0] < needed;
    info->nextEventTimeDefined = fmi2True;
    info->nextEventTime = 0.25 * (floor(m->v.time / 0.25 + 1e-9) + 1.0);
}
""" + NO_STEP
RESTLESS_VARIABLES = [Var("t_last", "Real", "local", 0), Var("updates", "Integer", "output", 0),
                      Var("needed", "Integer", "parameter", 1, 100)]

ALARM = TICKER_HEAD + """/* No continuous states; the event indicator t - t_alarm (Real parameter 0) rises
 * through 0 at t_alarm: the event latches rung (Boolean 0, output) and t_rung (Real 1, output). */
#define N_REAL 2
#define N_INTEGER 0
#define N_BOOLEAN 1
#define N_STRING 0
#include "fmu_frame.c"

static void model_start(Model *m) { m->v.r[0] = 0.35; }
static void model_outputs(Model *m) { (void)m; }
static void model_event_indicators(Model *m, double z[]) { z[0] = m->v.time - m->v.r[0]; }

static void model_event(Model *m, fmi2EventInfo *info) {
    (void)info;
    if (m->v.time >= m->v.r[0] && !m->v.b[0]) {
        m->v.b[0] = fmi2True;
        m->v.r[1] = m->v.time;
    }
}
""" + NO_STEP
ALARM_VARIABLES = [Var("t_alarm", "Real", "parameter", 0, 0.35), Var("t_rung", "Real", "output", 1),
                   Var("rung", "Boolean", "output", 0)]

# fmi2CompletedIntegratorStep asks for event mode at the first step that ends at or after t_event and ends the
# simulation at the first that ends at or after t_end.
COMPLETED_STEP = """    *enter_event_mode = fmi2False;
    *terminate = fmi2False;
"""
STEPPER_STEP = """    Model *m = (Model *)c;
    *enter_event_mode = m->v.time >= m->v.r[0] && m->v.i[0] == 0;
    *terminate = m->v.time >= m->v.r[1];
"""
STEPPER_MODEL = """/* Step events: Real t_event (0, parameter), t_end (1, parameter); Integer step_events
 * (0, output) counts the events handled at or after t_event. */
static void model_start(Model *m) {
    m->v.r[0] = 0.25;
    m->v.r[1] = 0.65;
}
static void model_outputs(Model *m) { (void)m; }
static void model_event_indicators(Model *m, double z[]) { (void)m; z[0] = 1.0; }

static void model_event(Model *m, fmi2EventInfo *info) {
    (void)info;
    if (m->v.time >= m->v.r[0]) m->v.i[0] += 1;
}
""" + NO_STEP
STEPPER_VARIABLES = [Var("t_event", "Real", "parameter", 0, 0.25), Var("t_end", "Real", "parameter", 1, 0.65),
                     Var("step_events", "Integer", "output", 0)]


@pytest.fixture(scope="module")
def me_fmus(tmp_path_factory):
    """``Restless``, ``Alarm`` and ``Stepper`` (above; Model Exchange only, declared like the Ticker), and
    ``LooseBall``: BouncingBall declaring a DefaultExperiment tolerance of 1e-4."""
    dest = tmp_path_factory.mktemp("own-me-fmus")
    frame = (SOURCES / "fmu_frame.c").read_text()
    assert COMPLETED_STEP in frame
    stepper = (TICKER_HEAD + "#define N_REAL 2\n#define N_INTEGER 1\n#define N_BOOLEAN 0\n#define N_STRING 0\n"
               + frame.replace(COMPLETED_STEP, STEPPER_STEP) + STEPPER_MODEL)
    loose = (dest / "loose")
    loose.mkdir()
    return {"Restless": build("Restless", dest, code=RESTLESS, variables=RESTLESS_VARIABLES, like="Ticker"),
            "Alarm": build("Alarm", dest, code=ALARM, variables=ALARM_VARIABLES, like="Ticker"),
            "Stepper": build("Stepper", dest, code=stepper, variables=STEPPER_VARIABLES, like="Ticker"),
            "LooseBall": build("BouncingBall", loose, experiment={**EXPERIMENTS["BouncingBall"], "tolerance": 1e-4})}


def test_an_event_iteration_of_100_updates_converges(me_fmus):
    result = Master(System([Instance("restless", me_fmus["Restless"])]), step=0.1).simulate(0.0, 1.0)
    assert [e.time for e in result.statistics.events] == pytest.approx([0.25, 0.5, 0.75, 1.0], abs=1e-15)
    assert result.values["restless.updates"][-1] == 100


def test_an_event_iteration_that_needs_more_than_100_updates_stops_the_run_naming_the_event(me_fmus):
    system = System([Instance("restless", me_fmus["Restless"], {"needed": 101})])
    with pytest.raises(MasterError, match=r"restless: the event iteration at t = 0\.25 s did not converge in 100 "
                                          r"updates of the discrete states") as caught:
        Master(system, step=0.1).simulate(0.0, 1.0)
    assert caught.value.result.values["time"][-1] == pytest.approx(0.25)


@pytest.mark.parametrize("method", ["cvode", "scipy"])
def test_a_state_event_of_an_fmu_without_continuous_states_is_located(me_fmus, method):
    """The alarm's indicator t - 0.35 depends on time only: the integrator finds its root inside the step."""
    system = System([Instance("alarm", me_fmus["Alarm"])])
    result = Master(system, step=0.1, integrator=IntegratorOptions(method)).simulate(0.0, 1.0)
    (event,) = result.statistics.events
    assert (event.indicator, event.direction, event.kind) == ("alarm.event_indicator[0]", 1, "state")
    assert event.time == pytest.approx(0.35, abs=1e-9)
    assert result.values["alarm.rung"][-1] and result.values["alarm.t_rung"][-1] == pytest.approx(0.35, abs=1e-9)


def test_a_step_event_and_the_end_asked_for_by_completed_integrator_step(me_fmus):
    """fmi2CompletedIntegratorStep asks for event mode after the step ending at 0.3 s (the first at or after
    0.25), and ends the simulation after the one ending at 0.7 s (the first at or after 0.65)."""
    result = Master(System([Instance("stepper", me_fmus["Stepper"])]), step=0.1).simulate(0.0, 1.0)
    assert [(e.indicator, e.direction, e.kind) for e in result.statistics.events] == [
        ("stepper.completedIntegratorStep", 0, "state")]
    assert result.statistics.events[0].time == pytest.approx(0.3)
    assert result.values["stepper.step_events"][-1] == 1
    assert result.complete and result.ended_by.startswith("instance 'stepper' ended the simulation at t = 0.7")
    assert "terminateSimulation from fmi2CompletedIntegratorStep" in result.ended_by
    assert result.values["time"][-1] == pytest.approx(0.7)


def test_the_tolerance_an_fmu_declares_is_used_unless_one_is_given(me_fmus, c_fmus):
    """BouncingBall declaring tolerance 1e-4: its bounce is found with fewer derivative evaluations and less
    accurately than at the default 1e-10, which a tolerance given to the master restores."""
    first = bounce_times(1.0)[0]

    def run(fmu, tolerance=None):
        result = Master(System([Instance("ball", fmu, interface=MODEL_EXCHANGE)]), step=0.1,
                        integrator=IntegratorOptions("cvode", tolerance)).simulate(0.0, 1.0)
        return result.statistics.events[0].time, result.statistics.derivative_calls["ball"]

    default, declared, given = run(c_fmus["BouncingBall"]), run(me_fmus["LooseBall"]), run(me_fmus["LooseBall"], 1e-10)
    assert abs(default[0] - first) <= 1e-9 and abs(given[0] - first) <= 1e-9
    assert abs(declared[0] - first) > 1e-8
    assert declared[1] < default[1] and given[1] == default[1]


def test_the_model_exchange_ball_bounces_as_an_event_of_its_indicator_h(c_fmus3):
    """FMI 3.0 names its event indicators: the bounce is an event of ball.h, falling."""
    events = Master(System([Instance("ball", c_fmus3["BouncingBall3"], interface=MODEL_EXCHANGE)]),
                    step=0.1).simulate(0.0, 1.5).statistics.events
    bounces = bounce_times(1.5)
    assert [(e.indicator, e.direction, e.kind) for e in events] == [("ball.h", -1, "state")] * len(bounces) == \
        [("ball.h", -1, "state")] * 2
    assert [e.time for e in events] == pytest.approx(bounces, abs=1e-8)


def test_a_solver_that_cannot_advance_stops_the_run_naming_the_instance_and_keeping_the_result(c_fmus):
    """CVODE refuses a relative tolerance of 1e-300 at its first step: a MasterError naming the instance, the
    step and CVODE's reason, with the rows recorded before it (once a bare InstanceError without them)."""
    system = System([Instance("ball", c_fmus["BouncingBall"], interface=MODEL_EXCHANGE)])
    with pytest.raises(MasterError, match=r"^instance 'ball' \(BouncingBall\.fmu\) failed in doStep\(t=0\.0, h=0\.1\): "
                                          r"CVODE could not advance from t = 0\.0 to 0\.1 s \(flag -2\): At t = 0, "
                                          r"too much accuracy requested") as caught:
        Master(system, step=0.1, integrator=IntegratorOptions("cvode", 1e-300)).simulate(0.0, 1.0)
    assert list(caught.value.result.values["time"]) == [0.0]
    assert caught.value.result.values["ball.h"][0] == 1.0


@pytest.mark.parametrize("method", ["cvode", "scipy"])
def test_a_state_event_on_a_communication_point_is_located(me_fmus, method):
    """The alarm's indicator t - 0.5 is exactly 0 at the communication point 0.5 and positive after it: the
    event is at 0.5 (FMI 3.0, 3.1.1: the indicator leaves the domain z <= 0 there)."""
    system = System([Instance("alarm", me_fmus["Alarm"], {"t_alarm": 0.5})])
    result = Master(system, step=0.25, integrator=IntegratorOptions(method)).simulate(0.0, 1.0)
    assert [(e.indicator, e.direction, e.kind) for e in result.statistics.events] == [
        ("alarm.event_indicator[0]", 1, "state")]
    assert result.statistics.events[0].time == pytest.approx(0.5, abs=1e-9)
    assert result.values["alarm.rung"][-1] and result.values["alarm.t_rung"][-1] == pytest.approx(0.5, abs=1e-9)


@pytest.mark.parametrize("tolerance", [0.0, 1.0, -1e-6, float("nan"), float("inf")])
def test_a_relative_tolerance_outside_0_to_1_is_refused_naming_it(tolerance):
    with pytest.raises(ValueError, match=rf"^relative_tolerance = {tolerance!r}; allowed: a number between 0 and 1$"):
        IntegratorOptions("cvode", tolerance)


def test_a_relative_tolerance_just_inside_0_to_1_is_taken():
    assert IntegratorOptions("cvode", 5e-324).relative_tolerance == 5e-324
    assert IntegratorOptions("scipy", 0.9999999999999999).relative_tolerance == 0.9999999999999999


@pytest.mark.parametrize("method", ["cvode", "scipy"])
def test_a_bounce_that_leaves_the_indicator_at_exactly_0_is_one_event(c_fmus, method):
    """BouncingBall's event puts h back at exactly 0 and the ball rises: leaving 0 there is not a second event
    (the event iteration handled that crossing; CVODE in FMPy sees it so too), so the bounce has two rows, its
    left and right limits, and the next row is on the grid."""
    system = System([Instance("ball", c_fmus["BouncingBall"], interface=MODEL_EXCHANGE)])
    result = Master(system, step=0.1, integrator=IntegratorOptions(method)).simulate(0.0, 0.6)
    (bounce,) = result.statistics.events
    times = list(result.values["time"])
    at = times.index(bounce.time)
    assert times[at:at + 3] == [bounce.time, bounce.time, pytest.approx(0.5, abs=1e-12)]
    assert result.values["ball.h"][at + 1] == 0.0 and result.statistics.steps == 7

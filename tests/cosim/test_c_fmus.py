"""The master on FMUs that are not ours: small C FMUs (``tests/cfmus/``) built here with the system compiler."""

from __future__ import annotations

import numpy as np
import pytest
from c_fmus import MODELS, SOURCES, Var, bounce_times, build
from fmpy import simulate_fmu
from fmpy.validation import validate_fmu

from harness.cosim.master import Connection, EventIndicator, Instance, Master, MasterError, System


@pytest.mark.parametrize("name", [*MODELS, "BouncingBallNoRollback"])
def test_the_c_fmus_validate(c_fmus, name):
    assert validate_fmu(str(c_fmus[name])) == []


def test_the_bounces_of_a_c_ball_are_located(c_fmus):
    system = System([Instance("ball", c_fmus["BouncingBall"])], indicators=[EventIndicator("ball.bounces")])
    result = Master(system, step=0.01, tolerance=1e-10).simulate(0.0, 2.0)
    located = [event.time for event in result.statistics.events]
    expected = bounce_times(2.0)
    assert len(located) == len(expected) == 4
    assert max(abs(a - b) for a, b in zip(located, expected)) <= 1e-10


def test_the_master_and_fmpy_agree_on_the_grid(c_fmus):
    """Where both apply (the grid points; the FMU integrates exactly, whatever its steps) the master's rows
    are FMPy's simulate_fmu rows."""
    system = System([Instance("ball", c_fmus["BouncingBall"])], indicators=[EventIndicator("ball.bounces")])
    values = Master(system, step=0.01).simulate(0.0, 2.0).values
    fmpy_result = simulate_fmu(str(c_fmus["BouncingBall"]), stop_time=2.0, output_interval=0.01)
    times, first = np.unique(values["time"], return_index=True)  # the first row at each time: a grid point
    on_grid = np.isclose(times / 0.01, np.round(times / 0.01), rtol=0, atol=1e-9)
    ours = values[first[on_grid]]
    assert len(ours) == len(fmpy_result) == 201
    assert np.allclose(ours["time"], fmpy_result["time"], rtol=0, atol=1e-12)
    for name in ("h", "v"):
        assert np.allclose(ours[f"ball.{name}"], fmpy_result[name], rtol=0, atol=1e-12), name
    assert np.array_equal(ours["ball.bounces"], fmpy_result["bounces"])


def test_a_c_fmu_that_cannot_roll_back_gets_events_at_communication_points(c_fmus):
    system = System([Instance("ball", c_fmus["BouncingBallNoRollback"])],
                    indicators=[EventIndicator("ball.bounces")])
    with pytest.warns(UserWarning, match="cannot get and set their state"):
        result = Master(system, step=0.01).simulate(0.0, 2.0)
    located = [event.time for event in result.statistics.events]
    expected = bounce_times(2.0)
    assert len(located) == len(expected)
    for seen, happened in zip(located, expected):
        assert 0.0 <= seen - happened < 0.01 + 1e-12  # at the first communication point after it


@pytest.mark.parametrize("reverse", [False, True])
def test_a_chain_of_feedthrough_fmus_answers_at_the_same_instant(c_fmus, reverse):
    """ramp.y -> first.u, first.y -> second.u (y = k u, declared as direct feedthrough): at every
    communication point second.y = 2 * 3 * t, whichever order the connections are listed in."""
    connections = [Connection("ramp.y", "first.u"), Connection("first.y", "second.u")]
    system = System([Instance("second", c_fmus["Gain"], {"k": 3.0}), Instance("first", c_fmus["Gain"]),
                     Instance("ramp", c_fmus["Ramp"])],
                    connections=connections[::-1] if reverse else connections)
    values = Master(system, step=0.1).simulate(0.0, 1.0).values
    assert len(values) == 11
    assert np.allclose(values["second.y"], 6.0 * values["time"], rtol=0, atol=1e-12)


def test_an_fmu_that_ends_the_simulation_ends_it_cleanly_as_in_fmpy(c_fmus):
    """fmi2Discard with fmi2Terminated true: a complete result up to the last successful step, and a message
    saying who ended it; FMPy's simulate_fmu stops at the same instant."""
    system = System([Instance("counter", c_fmus["Counter"], {"limit": 5})])
    result = Master(system, step=0.1).simulate(0.0, 3.0)
    assert result.complete and result.error is None
    assert result.ended_by == "instance 'counter' ended the simulation at t = 0.5 s (fmi2Discard with fmi2Terminated)"
    assert result.values["time"][-1] == pytest.approx(0.5)
    assert list(result.values["counter.count"]) == [0, 1, 2, 3, 4, 5]
    fmpy_result = simulate_fmu(str(c_fmus["Counter"]), stop_time=3.0, output_interval=0.1)
    assert fmpy_result["time"][-1] == pytest.approx(result.values["time"][-1])
    assert fmpy_result["count"][-1] == result.values["counter.count"][-1]
    assert any(m.status == 1 and "count is at its limit" in m.message for m in result.messages)  # the warning


def test_a_discard_without_terminated_is_an_error_naming_the_fmu(tmp_path, c_fmus):
    """The same FMU whose status function says 'not terminated' (a PythonFMU-style refusal): an error."""
    from harness.cosim.instances.fmi2_cs import Fmi2CoSimulation as _Slave
    from harness.cosim.master import MasterError

    system = System([Instance("counter", c_fmus["Counter"], {"limit": 2})])
    original = _Slave.asks_to_terminate
    try:
        _Slave.asks_to_terminate = lambda self: False
        with pytest.raises(MasterError, match=r"instance 'counter' \(Counter.fmu\) failed in doStep\(t=0.2"):
            Master(system, step=0.1).simulate(0.0, 1.0)
    finally:
        _Slave.asks_to_terminate = original


def test_every_fmi_type_is_set_connected_recorded_and_written(c_fmus, tmp_path):
    """Real, Integer, Enumeration, Boolean and String: start values set, outputs connected to inputs of a second
    instance, recorded, and written by results_io."""
    from harness.cosim.results_io import column_types, read_csv_rows, write_csv

    starts = {"r_in": 2.5, "i_in": 7, "e_in": 2, "b_in": True, "s_in": 'a "quoted", text'}
    pairs = [("r_out", "r_in"), ("i_out", "i_in"), ("e_out", "e_in"), ("b_out", "b_in"), ("s_out", "s_in")]
    system = System([Instance("first", c_fmus["AllTypes"], starts), Instance("second", c_fmus["AllTypes"])],
                    connections=[Connection(f"first.{out}", f"second.{inp}") for out, inp in pairs])
    values = Master(system, step=0.1).simulate(0.0, 0.3).values
    assert values.dtype["first.s_out"].kind == "O" and values.dtype["first.b_out"].kind == "b"
    last = values[-1]
    assert (last["first.r_out"], last["first.i_out"], last["first.e_out"], last["first.b_out"],
            last["first.s_out"]) == (2.5, 7, 2, True, 'a "quoted", text')
    assert (last["second.r_out"], last["second.i_out"], last["second.e_out"], last["second.b_out"],
            last["second.s_out"]) == (2.5, 7, 2, True, 'a "quoted", text')
    assert values["second.s_out"][0] == "start"  # its own start value until the first step
    out = write_csv(tmp_path / "types.csv", values, types=column_types(values, system))
    header, rows = read_csv_rows(out)
    last_row = dict(zip(header, rows[-1]))
    assert last_row["second.s_out"] == 'a "quoted", text' and last_row["second.b_out"] == 1


def test_a_variable_that_cannot_be_set_is_named_with_those_that_can(c_fmus):
    from harness.cosim.master import StartValueError

    system = System([Instance("ball", c_fmus["BouncingBall"], {"v": 1.0})])
    with pytest.raises(StartValueError, match=r"ball\.v is an output .* cannot be set; settable variables of "
                                              r"'ball': e, g$"):
        Master(system, step=0.1).simulate(0.0, 1.0)


def test_a_string_cannot_be_an_event_indicator(c_fmus):
    from harness.cosim.master import MasterError

    system = System([Instance("types", c_fmus["AllTypes"])], indicators=[EventIndicator("types.s_out")])
    with pytest.raises(MasterError, match=r"types\.s_out is a String and cannot be an event indicator"):
        Master(system, step=0.1).simulate(0.0, 1.0)


def test_an_event_within_the_tolerance_of_the_step_start_records_the_state_at_the_start(c_fmus):
    """A located event whose left end is the step's start (``lo = 0``): the left-limit row holds the restored
    state, not the last trial's (the ball still falling, before its bounce is counted)."""
    system = System([Instance("ball", c_fmus["BouncingBall"])], indicators=[EventIndicator("ball.bounces")])
    result = Master(system, step=0.01, tolerance=0.009).simulate(0.0, 0.5)
    values = result.values
    (event,) = [e.time for e in result.statistics.events]
    left, right = np.flatnonzero(values["time"] == event)
    before = np.flatnonzero(values["time"] < event)[-1]
    assert [values[name][left] for name in ("ball.h", "ball.v", "ball.bounces")] == \
        [values[name][before] for name in ("ball.h", "ball.v", "ball.bounces")]
    assert values["ball.bounces"][left] == 0 and values["ball.bounces"][right] == 1
    assert values["ball.v"][left] < 0 < values["ball.v"][right]


def test_an_indicator_on_a_local_is_read_after_every_input_is_set(c_fmus):
    """FMI declares no dependencies for a local: the probe's z follows its input u, fed by the ramp listed after
    it, so z must be read after the exchange, or its crossing is seen a step late."""
    system = System([Instance("probe", c_fmus["Probe"]), Instance("ramp", c_fmus["Ramp"])],
                    connections=[Connection("ramp.y", "probe.u")],
                    indicators=[EventIndicator("probe.z", level=0.355)])
    result = Master(system, step=0.1, tolerance=1e-9).simulate(0.0, 1.0)
    assert [e.time for e in result.statistics.events] == [pytest.approx(0.355, abs=1e-9)]


def test_a_connection_into_a_fixed_parameter_is_refused_before_the_run(c_fmus):
    system = System([Instance("ramp", c_fmus["Ramp"]), Instance("gain", c_fmus["Gain"])],
                    connections=[Connection("ramp.y", "gain.k")])
    with pytest.raises(MasterError, match=r"a connection into gain\.k: it is a fixed parameter.*start value"):
        Master(system, step=0.1).simulate(0.0, 1.0)


def test_a_gain_fed_by_itself_through_its_feedthrough_is_an_algebraic_loop(c_fmus):
    system = System([Instance("gain", c_fmus["Gain"])], connections=[Connection("gain.y", "gain.u")])
    with pytest.raises(MasterError, match="algebraic loop through direct feedthrough: gain -> gain"):
        Master(system, step=0.1).simulate(0.0, 1.0)


def test_strings_read_through_the_profiled_calls_are_text_too(c_fmus):
    system = System([Instance("a", c_fmus["AllTypes"], {"s_in": "hello"}), Instance("b", c_fmus["AllTypes"])],
                    connections=[Connection("a.s_out", "b.s_in")])
    plain, profiled = (Master(system, step=0.1, profile=profile).simulate(0.0, 0.3).values for profile in (False, True))
    assert list(profiled["a.s_out"]) == list(plain["a.s_out"]) == ["start", "hello", "hello", "hello"]
    assert list(profiled["b.s_out"]) == list(plain["b.s_out"])


def test_an_fmi_error_while_reading_outputs_stops_with_the_fmus_message_and_the_rows_so_far(c_fmus, tmp_path):
    """The ramp with one more output, at a value reference its code does not know: fmi2GetReal fails in the
    first exchange, as a ``MasterError`` naming the instance and quoting its log, with the partial result."""
    import zipfile

    broken = tmp_path / "Ramp.fmu"
    with zipfile.ZipFile(c_fmus["Ramp"]) as source, zipfile.ZipFile(broken, "w") as target:
        for name in source.namelist():
            data = source.read(name)
            if name == "modelDescription.xml":
                text = data.decode()
                text = text.replace("  </ModelVariables>", '    <ScalarVariable name="z" valueReference="7" '
                                    'causality="output" variability="continuous">\n      <Real/>\n'
                                    "    </ScalarVariable>\n  </ModelVariables>")
                output = '      <Unknown index="1" dependencies=""/>'
                text = text.replace(output, output + "\n" + output.replace('"1"', '"2"'))
                data = text.encode()
            target.writestr(name, data)
    with pytest.raises(MasterError, match=r"instance 'ramp' \(Ramp.fmu\) failed in the exchange \(reading its "
                                          r"outputs\).*no Real variable with value reference 7") as failure:
        Master(System([Instance("ramp", broken)]), step=0.1).simulate(0.0, 1.0)
    assert failure.value.result is not None and failure.value.result.complete is False


def test_an_output_that_turns_nan_stops_the_run_naming_it_and_the_time(c_fmus):
    """NaN has no sign: as an indicator it looked like a crossing and was "located"; as an output it was written
    and the run succeeded.  Now the run stops there with the rows so far (the NaN row last), unless allowed."""
    system = System([Instance("probe", c_fmus["NanAt"])])
    with pytest.raises(MasterError, match=r"probe.y is NaN at t = 0.4 s") as caught:
        Master(system, step=0.1).simulate(0.0, 1.0)
    assert np.isnan(caught.value.result.values["probe.y"][-1]) and len(caught.value.result.values) == 5
    watched = System(system.instances, indicators=[EventIndicator("probe.y", level=0.2)])
    with pytest.raises(MasterError, match=r"event indicator probe.y is NaN at t = 0.4 s"):
        Master(watched, step=0.1).simulate(0.0, 1.0)
    allowed = Master(watched, step=0.1, allow_nan=True).simulate(0.0, 1.0)
    assert allowed.complete and np.isnan(allowed.values["probe.y"][-1])


STRICT = """/* Refuses (fmi2Error) a value of x0 (Real 0, initial approx) set from fmi2EnterInitializationMode on, as
 * FMI 2.0 allows (4.2.4: an approx variable may be set in the Instantiated state only); Real k (2, parameter)
 * and u (3, input) may be set in either.  y (Real 1, output) = k x0 + u.  v.i[0]: 1 from
 * fmi2EnterInitializationMode on (not a variable). */
#define N_REAL 4
#define N_INTEGER 1
#define N_BOOLEAN 0
#define N_STRING 0
#define REFUSED(m, kind, vr) ((m)->v.i[0] && (kind)[0] == 'R' && (vr) == 0 \\
    && (log_message((m), fmi2Error, "logStatusError", "x0 has initial approx: set it before initialization"), 1))
"""
STRICT_MODEL = """
static void model_start(Model *m) { m->v.r[0] = 1.0; m->v.r[2] = 2.0; }
static void model_outputs(Model *m) { m->v.r[1] = m->v.r[2] * m->v.r[0] + m->v.r[3]; }
static fmi2Status model_step(Model *m, double t, double h) { (void)m; (void)t; (void)h; return fmi2OK; }
"""
ENTER = "fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }"
SET = "m->v.field[vr[k]] = value[k];"


def test_a_start_value_of_an_approx_variable_is_set_before_initialization_mode(tmp_path):
    """FMI 2.0 lets a variable with initial="approx" be set only before fmi2EnterInitializationMode (an exact
    one before or in it, an input in it): a strict FMU that refuses x0 later takes all three start values (the
    master once set every FMI 2.0 start value in initialization mode)."""
    frame = (SOURCES / "fmu_frame.c").read_text()
    assert ENTER in frame and SET in frame
    frame = frame.replace(ENTER, ENTER.replace("(void)c;", "((Model *)c)->v.i[0] = 1;"))
    frame = frame.replace(SET, f"if (REFUSED(m, #Kind, vr[k])) return fmi2Error; else {SET}")
    variables = [Var("x0", "Real", "local", 0, 1.0, initial="approx"), Var("y", "Real", "output", 1),
                 Var("k", "Real", "parameter", 2, 2.0), Var("u", "Real", "input", 3, 0.0)]
    fmu = build("Strict", tmp_path, code=STRICT + frame + STRICT_MODEL, variables=variables)
    result = Master(System([Instance("strict", fmu, {"x0": 3.0, "k": 4.0, "u": 0.5})]), step=0.1).simulate(0.0, 0.2)
    assert list(result.values["strict.y"]) == [12.5] * 3

@pytest.fixture(scope="module")
def picky_fmus(tmp_path_factory):
    """AllTypes (tests/cfmus/AllTypes.c) made picky, on its own copy of tests/cfmus/fmu_frame.c:

    * ``Grumbler`` — every call that would return fmi2OK returns fmi2Warning (FMI 2.0: the call succeeded);
    * ``StrictBooleans`` — b_out is true only where b_in is exactly fmi2True (1), as a C FMU may compare it;
    * ``SlowSaver`` — fmi2GetFMUstate takes 50 ms."""
    from c_fmus import SOURCES, build

    dest = tmp_path_factory.mktemp("picky-c-fmus")
    frame = (SOURCES / "fmu_frame.c").read_text()
    model = (SOURCES / "AllTypes.c").read_text()
    grumbler = model.replace('#include "fmu_frame.c"', frame).replace("return fmi2OK;", "return fmi2Warning;")
    assert "fmi2OK;" not in grumbler
    strict = model.replace("m->v.b[1] = m->v.b[0];", "m->v.b[1] = m->v.b[0] == fmi2True;")
    assert strict != model
    slow = model.replace('#include "fmu_frame.c"', "#include <time.h>\n" + frame.replace(
        "    memcpy(*state, &m->v, sizeof(Values));\n",
        "    memcpy(*state, &m->v, sizeof(Values));\n"
        "    { struct timespec pause = {0, 50000000}; nanosleep(&pause, NULL); }\n"))
    assert "nanosleep" in slow
    return {"Grumbler": build("Grumbler", dest, code=grumbler, like="AllTypes"),
            "SlowSaver": build("SlowSaver", dest, code=slow, like="AllTypes"),
            "StrictBooleans": build("StrictBooleans", dest, code=strict, like="AllTypes")}


def _all_types_run(c_fmus, fmu):
    """A ramp into ``fmu``'s r_in, an event located where r_out crosses 0.35 (state saved, restored, freed), a
    start value of every type, and a String and a Boolean bound from a plain AllTypes before the run."""
    from harness.cosim.master import ParameterBinding

    starts = {"i_in": 7, "e_in": 2, "b_in": False, "s_in": "own"}
    system = System([Instance("ramp", c_fmus["Ramp"]), Instance("source", c_fmus["AllTypes"], {"b_in": True}),
                     Instance("types", fmu, starts)],
                    connections=[Connection("ramp.y", "types.r_in")],
                    indicators=[EventIndicator("types.r_out", level=0.35)],
                    bindings=[ParameterBinding("source.s_out", "types.s_in")])
    return Master(system, step=0.1, tolerance=1e-9).simulate(0.0, 0.5)


def test_an_fmu_answering_every_call_with_a_warning_runs_as_one_answering_ok(c_fmus, picky_fmus):
    """fmi2Warning is a success (FMI 2.0, 2.1.3): every get, set and state call of the master accepts it."""
    plain, grumbling = (_all_types_run(c_fmus, fmu) for fmu in (c_fmus["AllTypes"], picky_fmus["Grumbler"]))
    assert grumbling.complete and grumbling.error is None
    assert [e.time for e in grumbling.statistics.events] == [e.time for e in plain.statistics.events] \
        == [pytest.approx(0.4, abs=1e-6)]  # r_out holds r_in of the step's start
    for name in ("time", "types.r_out", "types.i_out", "types.e_out", "types.b_out", "types.s_out"):
        assert list(grumbling.values[name]) == list(plain.values[name]), name


def test_a_string_bound_before_the_run_is_the_sources_text(c_fmus):
    """The binding sets types.s_in from source.s_out ("start", AllTypes' own start) over its start value "own"."""
    values = _all_types_run(c_fmus, c_fmus["AllTypes"]).values
    assert list(values["types.s_out"]) == ["start", *["start"] * (len(values) - 1)]
    assert set(values["types.s_out"]) == {"start"} and values["types.i_out"][-1] == 7


def test_a_boolean_is_set_as_fmi2true_exactly(c_fmus, picky_fmus):
    """FMI 2.0 defines fmi2True as 1: an FMU comparing its input with it sees true for True."""
    system = System([Instance("a", picky_fmus["StrictBooleans"], {"b_in": True}),
                     Instance("b", picky_fmus["StrictBooleans"])], connections=[Connection("a.b_out", "b.b_in")])
    values = Master(system, step=0.1).simulate(0.0, 0.3).values
    assert list(values["a.b_out"]) == [False, True, True, True]
    assert list(values["b.b_out"]) == [False, False, True, True]


def test_a_profiled_run_times_the_state_saves_too(c_fmus, picky_fmus):
    """Profiling times every FMU call of the loop: SlowSaver's fmi2GetFMUstate (50 ms, at least once before the
    event's rollback) is in its FMU time."""
    system = System([Instance("ramp", c_fmus["Ramp"]), Instance("types", picky_fmus["SlowSaver"])],
                    connections=[Connection("ramp.y", "types.r_in")],
                    indicators=[EventIndicator("types.r_out", level=0.35)])
    statistics = Master(system, step=0.1, profile=True).simulate(0.0, 0.5).statistics
    assert statistics.rollbacks >= 1
    assert statistics.fmu_seconds["types"] >= 0.05 > statistics.fmu_seconds["ramp"]

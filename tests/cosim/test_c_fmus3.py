"""The FMI 3.0 C test FMUs (tests/c_fmus3.py, tests/cfmus/*3.c) checked against FMPy itself, so that the master's
tests can rely on them: FMPy's validation, its ``simulate_fmu`` (Model Exchange with CVode, Co-Simulation with
and without early return and event mode) against closed forms, and its FMU3Slave / FMU3Model calls for every
type, the FMU state, and the calls the FMUs refuse."""

from __future__ import annotations

import ctypes
import math
import re
import struct

import numpy as np
import pytest
from c_fmus import HEADERS
from c_fmus3 import BALL_E, BALL_G, BALL_H0, MODELS, ball_state, bounce_times
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import FMU3Model, FMU3ScheduledExecution, FMU3Slave
from fmpy.validation import validate_fmu

ALL = [*MODELS, "BouncingBall3NoEarlyReturn", "NoState3"]


class Opened:
    """One instance of an FMU through FMPy's FMU3Slave or FMU3Model, its log messages collected."""

    def __init__(self, fmu, tmp_path, kind=FMU3Slave, **instantiate):
        self.description = read_model_description(str(fmu))
        self.vr = {v.name: v.valueReference for v in self.description.modelVariables}
        interface = self.description.modelExchange if kind is FMU3Model else self.description.coSimulation
        identifier = (interface or self.description.modelExchange or self.description.coSimulation).modelIdentifier
        self.messages: list[tuple[int, str]] = []
        self.fmu = kind(guid=self.description.guid, unzipDirectory=extract(str(fmu), tmp_path / f"x{id(self)}"),
                        modelIdentifier=identifier, instanceName="it")
        self.fmu.instantiate(logMessage=self._log, **instantiate)

    def _log(self, environment, status, category, message):
        self.messages.append((status, message.decode()))

    def refused(self, call, match: str) -> None:
        """``call`` fails with fmi3Error and logs a message matching ``match``."""
        before = len(self.messages)
        with pytest.raises(FMICallException) as failure:
            call()
        assert failure.value.status == 3
        assert any(re.search(match, text) for _, text in self.messages[before:]), self.messages[before:]

    def initialize(self, start=0.0):
        self.fmu.enterInitializationMode(startTime=start)
        self.fmu.exitInitializationMode()

    def get(self, name):
        (value,) = self.fmu.getFloat64([self.vr[name]])
        return value


@pytest.fixture
def opened(tmp_path):
    instances = []

    def open_(fmu, kind=FMU3Slave, **instantiate):
        instances.append(Opened(fmu, tmp_path, kind, **instantiate))
        return instances[-1]

    yield open_
    for instance in instances:
        instance.fmu.freeInstance()


def bounce_instants(result) -> np.ndarray:
    """The rows' times at which ``bounces`` has just gone up."""
    return result["time"][1:][np.diff(result["bounces"]) > 0]


# --- the model descriptions ------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ALL)
def test_each_fmi3_c_fmu_validates(c_fmus3, name):
    assert validate_fmu(str(c_fmus3[name])) == []


def test_the_model_descriptions_declare_what_the_fmus_do(c_fmus3):
    ball = read_model_description(str(c_fmus3["BouncingBall3"]))
    assert ball.fmiVersion == "3.0" and ball.modelExchange and ball.coSimulation
    assert ball.coSimulation.canGetAndSetFMUstate and ball.modelExchange.canGetAndSetFMUstate
    assert ball.coSimulation.mightReturnEarlyFromDoStep and ball.coSimulation.hasEventMode
    assert (ball.numberOfContinuousStates, ball.numberOfEventIndicators) == (2, 1)
    assert [d.variable.derivative.name for d in ball.derivatives] == ["h", "v"]
    assert [u.variable.name for u in ball.eventIndicators] == ["h"]
    units = {v.name: v.unit for v in ball.modelVariables}
    assert (units["h"], units["v"], units["der_v"], units["g"]) == ("m", "m/s", "m/s2", "m/s2")
    assert (float(ball.defaultExperiment.stopTime), float(ball.defaultExperiment.stepSize)) == (3.0, 0.01)
    never = read_model_description(str(c_fmus3["BouncingBall3NoEarlyReturn"]))
    assert not never.coSimulation.mightReturnEarlyFromDoStep
    nostate = read_model_description(str(c_fmus3["NoState3"]))
    for interface in (nostate.coSimulation, nostate.modelExchange):
        assert not interface.canGetAndSetFMUstate and not interface.canSerializeFMUstate
    ticker = read_model_description(str(c_fmus3["Ticker3"]))
    assert ticker.coSimulation is None and ticker.modelExchange is not None
    assert (ticker.numberOfContinuousStates, ticker.numberOfEventIndicators) == (0, 1)
    assert [d.name for d in ticker.eventIndicators[0].dependencies] == ["u"]
    types = read_model_description(str(c_fmus3["AllTypes3"]))
    declared = {v.name: v for v in types.modelVariables}
    assert sorted({v.type for v in types.modelVariables}) == sorted(
        ["Float32", "Float64", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64", "Boolean",
         "String", "Binary", "Enumeration"])
    assert declared["array_in"].shape == (3,) and declared["array_out"].shape == (3,)
    for output in types.outputs:  # each output depends directly on its input, and on nothing else
        assert [d.name for d in output.dependencies] == [output.variable.name.replace("_out", "_in")]


def test_every_fmi3_function_of_the_header_is_exported_and_fmpy_loads_them(c_fmus3, tmp_path):
    """FMPy's FMU3Model, FMU3Slave and FMU3ScheduledExecution look up every function of their class when they
    load the library; the frame exports every function fmi3Functions.h declares, whatever the model supports."""
    declared = set(re.findall(r"FMI3_Export\s+fmi3\w+TYPE\s+(fmi3\w+);", (HEADERS / "fmi3Functions.h").read_text()))
    assert len(declared) == 75
    for name in ALL:
        unzipped = extract(str(c_fmus3[name]), tmp_path / name)
        (library,) = (tmp_path / name / "binaries" / "x86_64-linux").glob("*.so")
        exported = ctypes.CDLL(str(library))
        assert [f for f in sorted(declared) if not hasattr(exported, f)] == [], name
        description = read_model_description(str(c_fmus3[name]))
        identifier = library.stem
        for kind in (FMU3Model, FMU3Slave, FMU3ScheduledExecution):
            loaded = kind(guid=description.guid, unzipDirectory=unzipped, modelIdentifier=identifier)
            loaded.freeLibrary()
    for function in sorted(declared - {"fmi3GetVersion", "fmi3FreeInstance"}):
        if not function.startswith("fmi3Instantiate"):  # a NULL instance: fmi3Error, never a crash
            call = getattr(exported, function)
            call.restype = ctypes.c_int
            assert call(*[None] * 10) == 3, function


# --- the bouncing ball ------------------------------------------------------------------------------------


def test_the_model_exchange_ball_bounces_where_the_closed_form_says(c_fmus3):
    """FMPy's CVode (relative tolerance 1e-10) locates the bounces on the event indicator h.  Measured error:
    3.5e-11 s at the first bounce, growing as 1/v_n with the falling speed (7e-9 at the 11th, 2.4 s; 1.4e-7 at
    the 18th and last, v = 0.011 m/s); afterwards the ball rests on the floor."""
    expected = np.array(bounce_times(3.0))
    result = simulate_fmu(str(c_fmus3["BouncingBall3"]), fmi_type="ModelExchange", relative_tolerance=1e-10,
                          stop_time=3.0, output_interval=0.01)
    found = bounce_instants(result)
    assert len(found) == len(expected) == 18
    error = np.abs(found - expected)
    assert error[expected < 2.0].max() <= 1e-9
    assert error[expected < 2.45].max() <= 1e-8
    assert error.max() <= 3e-7
    assert result["h"].min() >= -1e-12  # never through the floor
    assert result["h"][-1] == result["v"][-1] == 0.0 and result["bounces"][-1] == 18


@pytest.mark.parametrize("options", [{"early_return_allowed": True},
                                     {"early_return_allowed": True, "use_event_mode": True}])
def test_the_co_simulation_ball_returns_early_at_each_bounce_exactly(c_fmus3, options):
    """With early return the rows include each bounce instant (the closed form's to 1e-12; with event mode
    FMPy records it before and after the event); every row, grid point or bounce, is the closed form's to
    1e-12."""
    result = simulate_fmu(str(c_fmus3["BouncingBall3"]), stop_time=3.0, output_interval=0.01, **options)
    expected = bounce_times(3.0)
    np.testing.assert_allclose(bounce_instants(result), expected, rtol=0, atol=1e-12)
    assert len(np.unique(result["time"])) == 301 + len(expected)
    rows = result[np.r_[np.diff(result["time"]) > 0, True]]  # without the rows before an event's handling
    exact = [ball_state(t) for t in rows["time"]]
    np.testing.assert_allclose(rows["h"], [h for h, _, _ in exact], rtol=0, atol=1e-12)
    np.testing.assert_allclose(rows["v"], [v for _, v, _ in exact], rtol=0, atol=1e-12)
    assert list(rows["bounces"]) == [n for _, _, n in exact]


@pytest.mark.parametrize(("name", "options"), [("BouncingBall3NoEarlyReturn", {"early_return_allowed": True}),
                                               ("BouncingBall3", {}), ("NoState3", {})])
def test_without_early_return_the_ball_is_exact_on_the_grid(c_fmus3, name, options):
    result = simulate_fmu(str(c_fmus3[name]), stop_time=3.0, output_interval=0.01, **options)
    assert len(result) == 301  # no early return: only the grid
    exact = [ball_state(t) for t in result["time"]]
    np.testing.assert_allclose(result["h"], [h for h, _, _ in exact], rtol=0, atol=1e-12)
    np.testing.assert_allclose(result["v"], [v for _, v, _ in exact], rtol=0, atol=1e-12)
    assert list(result["bounces"]) == [n for _, _, n in exact]


def test_do_step_says_early_return_and_event_handling_as_fmi3_defines_them(c_fmus3, opened):
    first, second = bounce_times(3.0)[:2]
    early = opened(c_fmus3["BouncingBall3"], earlyReturnAllowed=True)
    early.initialize()
    event, terminate, returned_early, last = early.fmu.doStep(0.0, 1.0)
    assert (event, terminate, returned_early) == (False, False, True)
    assert last == pytest.approx(first, abs=1e-15)
    assert early.get("h") == 0.0 and early.get("v") == pytest.approx(BALL_E * math.sqrt(2 * BALL_G * BALL_H0))
    assert early.fmu.getInt32([early.vr["bounces"]]) == [1]  # handled before returning
    early.refused(lambda: early.fmu.doStep(0.0, 1.0), r"fmi3DoStep from t = 0, but the FMU is at t = 0\.45")
    assert early.fmu.doStep(last, 2.0 - last)[2:] == (True, pytest.approx(second, abs=1e-15))

    events = opened(c_fmus3["BouncingBall3"], earlyReturnAllowed=True, eventModeUsed=True)
    events.initialize()
    events.fmu.updateDiscreteStates()
    events.fmu.enterStepMode()
    assert events.fmu.doStep(0.0, 1.0) == (True, False, True, pytest.approx(first, abs=1e-15))
    assert events.get("v") < 0 and events.fmu.getInt32([events.vr["bounces"]]) == [0]  # not handled yet
    events.fmu.enterEventMode()
    need_update, terminate, _, values_changed, _, _ = events.fmu.updateDiscreteStates()
    assert (need_update, terminate, values_changed) == (False, False, True)
    assert events.get("v") > 0 and events.fmu.getInt32([events.vr["bounces"]]) == [1]
    events.fmu.enterStepMode()
    assert events.fmu.doStep(first, 0.1) == (False, False, False, pytest.approx(first + 0.1, abs=1e-15))

    never = opened(c_fmus3["BouncingBall3NoEarlyReturn"], earlyReturnAllowed=True)
    never.initialize()
    assert never.fmu.doStep(0.0, 1.2) == (False, False, False, 1.2)
    assert never.fmu.getInt32([never.vr["bounces"]]) == [2]


def test_an_fmu_without_event_mode_is_not_instantiated_with_it(c_fmus3, opened):
    with pytest.raises(Exception, match="Failed to instantiate"):
        opened(c_fmus3["Counter3"], eventModeUsed=True)


# --- the counter ------------------------------------------------------------------------------------------


def test_counter3_ends_the_co_simulation_itself_at_its_limit(c_fmus3, opened):
    result = simulate_fmu(str(c_fmus3["Counter3"]), stop_time=3.0, output_interval=0.1)
    assert list(result["count"]) == [0, 1, 2, 3, 4, 5] and result["time"][-1] == pytest.approx(0.5, abs=1e-15)
    counter = opened(c_fmus3["Counter3"])
    counter.fmu.setInt32([counter.vr["limit"]], [3])
    counter.initialize()
    steps = [counter.fmu.doStep(t, 0.25) for t in (0.0, 0.25, 0.5)]
    assert steps == [(False, False, False, 0.25), (False, False, False, 0.5), (False, True, False, 0.75)]
    counter.refused(lambda: counter.fmu.doStep(0.75, 0.25), r"after the FMU ended the simulation at t = 0\.75")
    assert counter.fmu.getInt32([counter.vr["count"]]) == [3]


def test_counter3_model_exchange_counts_time_events_and_ends_at_the_limit(c_fmus3, opened):
    result = simulate_fmu(str(c_fmus3["Counter3"]), fmi_type="ModelExchange", stop_time=10.0, output_interval=0.5)
    assert result["time"][-1] == 5.0  # FMPy stops there (its last row is the one before the event)
    counter = opened(c_fmus3["Counter3"], kind=FMU3Model)
    counter.initialize()
    events = []
    while True:
        _, terminate, _, _, defined, next_time = counter.fmu.updateDiscreteStates()
        if terminate:
            break
        assert defined
        events.append(next_time)
        counter.fmu.enterContinuousTimeMode()
        counter.fmu.setTime(next_time)
        counter.fmu.enterEventMode()
    assert events == [1.0, 2.0, 3.0, 4.0, 5.0]
    assert counter.fmu.getInt32([counter.vr["count"]]) == [5]


# --- every type -------------------------------------------------------------------------------------------

VALUES = {  # extremes of each type; floats compared bit for bit
    "float32": ("Float32", [struct.unpack("f", struct.pack("f", 3.4028234663852886e38))[0]]),
    "float64": ("Float64", [-0.0]),
    "int8": ("Int8", [-128]), "uint8": ("UInt8", [255]),
    "int16": ("Int16", [-32768]), "uint16": ("UInt16", [65535]),
    "int32": ("Int32", [-(2 ** 31)]), "uint32": ("UInt32", [2 ** 32 - 1]),
    "int64": ("Int64", [-(2 ** 63)]), "uint64": ("UInt64", [2 ** 64 - 1]),
    "boolean": ("Boolean", [True]),
    "string": ("String", ["héllo wörld ✓ 日本"]),
    "binary": ("Binary", [b"\x00\x01\xff\x00zero\x00"]),
    "enumeration": ("Int64", [2]),
    "array": ("Float64", [1.25, 5e-324, -1e300]),
}


def _bits(kind, values):
    if kind in ("Float32", "Float64"):
        return [struct.pack("f" if kind == "Float32" else "d", v) for v in values]
    return list(values)


@pytest.mark.parametrize("kind", [FMU3Slave, FMU3Model])
def test_every_output_of_all_types_is_its_input(c_fmus3, opened, kind):
    """Set through FMPy's typed setters, each output equals its input at once (direct feedthrough), a String with
    non-ASCII text and a Binary with zero bytes included; the starts are the model description's."""
    types = opened(c_fmus3["AllTypes3"], kind=kind)
    declared = {v.name: v for v in types.description.modelVariables}
    for name, (kind_name, values) in VALUES.items():
        getter = getattr(types.fmu, f"get{kind_name}")
        start = declared[f"{name}_in"].start
        assert getter([types.vr[f"{name}_out"]], nValues=len(values)) == getter([types.vr[f"{name}_in"]],
                                                                                nValues=len(values)), name
        if name == "binary":
            assert getter([types.vr[f"{name}_out"]]) == [bytes.fromhex(start)]
    types.initialize()
    for name, (kind_name, values) in VALUES.items():
        getattr(types.fmu, f"set{kind_name}")([types.vr[f"{name}_in"]], values)
    if kind is FMU3Slave:
        types.fmu.doStep(0.0, 0.1)
    for name, (kind_name, values) in VALUES.items():
        got = getattr(types.fmu, f"get{kind_name}")([types.vr[f"{name}_out"]], nValues=len(values))
        assert _bits(kind_name, got) == _bits(kind_name, values), name


@pytest.mark.parametrize("interface", ["CoSimulation", "ModelExchange"])
def test_fmpy_simulates_all_types_with_start_values_of_every_type(c_fmus3, interface):
    """FMPy's simulate_fmu sets the start values (a Binary as hex text) and records the numeric outputs (it
    records no String or Binary column)."""
    starts = {"float32_in": 0.25, "uint64_in": 2 ** 64 - 1, "int8_in": -128, "boolean_in": True,
              "enumeration_in": 2, "array_in": [4.0, 5.0, 6.0], "string_in": "héllo", "binary_in": "0061"}
    result = simulate_fmu(str(c_fmus3["AllTypes3"]), fmi_type=interface, stop_time=0.1, output_interval=0.05,
                          start_values=starts)
    assert "string_out" not in result.dtype.names and "binary_out" not in result.dtype.names
    for name in ("float32", "uint64", "int8", "boolean", "enumeration"):
        assert list(result[f"{name}_out"]) == [starts[f"{name}_in"]] * 3, name
    assert result["array_out"].tolist() == [[4.0, 5.0, 6.0]] * 3
    assert list(result["int16_out"]) == [-16] * 3  # the model description's start


def test_all_types_refuses_what_it_cannot_hold_or_set(c_fmus3, opened):
    types = opened(c_fmus3["AllTypes3"])
    types.initialize()
    types.refused(lambda: types.fmu.setString([types.vr["string_in"]], ["x" * 256]), "at most 255 bytes, not 256")
    types.refused(lambda: types.fmu.setBinary([types.vr["binary_in"]], [bytes(257)]), "at most 256 bytes, not 257")
    types.refused(lambda: types.fmu.setFloat64([types.vr["float64_out"]], [1.0]),
                  r"float64_out \(output\) cannot be set at all")
    types.refused(lambda: types.fmu.getInt32([types.vr["float64_out"]]), r"float64_out .* is a Float64 variable")
    types.refused(lambda: types.fmu.getFloat64([types.vr["array_out"]], nValues=1), "1 values given for 3 elements")
    types.refused(lambda: types.fmu.getFloat64([999]), "no variable with value reference 999")
    assert types.fmu.getString([types.vr["string_out"]]) == ["start"]  # nothing changed


def test_the_calls_the_fmus_do_not_support_fail_cleanly_with_a_message(c_fmus3, opened):
    ball = opened(c_fmus3["BouncingBall3"])
    ball.initialize()
    f, c = ball.fmu, ball.fmu.component
    ball.refused(lambda: f.fmi3GetClock(c, None, 0, None), "fmi3GetClock: not supported")
    ball.refused(lambda: f.fmi3EnterConfigurationMode(c), "no structural parameters")
    ball.refused(lambda: f.fmi3EvaluateDiscreteStates(c), "providesEvaluateDiscreteStates is false")
    ball.refused(lambda: f.fmi3GetDirectionalDerivative(c, None, 0, None, 0, None, 0, None, 0),
                 "providesDirectionalDerivatives is false")
    ball.refused(lambda: f.fmi3GetOutputDerivatives(c, None, 0, None, None, 0), "maxOutputDerivativeOrder is 0")
    ball.refused(lambda: f.fmi3SetIntervalDecimal(c, None, 0, None), "no clocks")
    ball.refused(lambda: f.fmi3ActivateModelPartition(c, 0, 0.0), "no Scheduled Execution")
    set_time = f.dll.fmi3SetTime  # (FMU3Slave does not load the Model Exchange functions)
    set_time.argtypes, set_time.restype = [ctypes.c_void_p, ctypes.c_double], ctypes.c_int
    assert set_time(c, 1.0) == 3
    assert ball.messages[-1] == (3, "fmi3SetTime is a Model Exchange function; this instance is Co-Simulation")
    ball.refused(lambda: f.setFloat64([ball.vr["g"]], [1.0]), r"g \(parameter\) cannot be set after fmi3ExitInitiali")
    assert f.doStep(0.0, 0.1)[3] == pytest.approx(0.1)  # still working
    with pytest.raises(Exception, match="Failed to instantiate"):
        opened(c_fmus3["Ticker3"])  # no Co-Simulation interface
    wrong = FMU3Slave(guid="{not-its-token}", unzipDirectory=ball.fmu.unzipDirectory,
                      modelIdentifier="BouncingBall3", instanceName="wrong")
    logged = []
    with pytest.raises(Exception, match="Failed to instantiate"):
        wrong.instantiate(logMessage=lambda env, status, category, message: logged.append(message.decode()))
    assert logged == ["instantiation token {not-its-token} is not BouncingBall3's " + ball.description.guid]
    wrong.freeLibrary()
    ticker = opened(c_fmus3["Ticker3"], kind=FMU3Model)
    ticker.refused(lambda: ticker.fmu.fmi3DoStep(ticker.fmu.component, 0.0, 0.1, True, None, None, None, None),
                   "fmi3DoStep is a Co-Simulation function")


# --- the FMU state ----------------------------------------------------------------------------------------


def _ball_run(ball, start, steps, h=0.07):
    rows, t = [], start
    for _ in range(steps):
        t = ball.fmu.doStep(t, h)[3]
        rows.append((t, ball.get("h"), ball.get("v"), *ball.fmu.getInt32([ball.vr["bounces"]])))
    return rows


def test_the_co_simulation_state_round_trips_bit_for_bit(c_fmus3, opened):
    ball = opened(c_fmus3["BouncingBall3"], earlyReturnAllowed=True)
    ball.initialize()
    start = _ball_run(ball, 0.0, 5)[-1][0]
    state = ball.fmu.getFMUState()
    serialized = ball.fmu.serializeFMUState(state)
    first = _ball_run(ball, start, 30)
    assert first[-1][3] >= 2  # through bounces (early returns)
    ball.fmu.setFMUState(state)
    assert _ball_run(ball, start, 30) == first
    other = ball.fmu.deserializeFMUState(serialized)
    ball.fmu.setFMUState(other)
    assert _ball_run(ball, start, 30) == first
    ball.fmu.freeFMUState(state)
    ball.fmu.freeFMUState(other)
    ball.refused(lambda: ball.fmu.deserializeFMUState(serialized[:-1]), "a serialized state of BouncingBall3 has")


def test_the_model_exchange_state_round_trips_bit_for_bit(c_fmus3, opened):
    ball = opened(c_fmus3["BouncingBall3"], kind=FMU3Model)
    ball.initialize()
    ball.fmu.updateDiscreteStates()
    ball.fmu.enterContinuousTimeMode()
    ball.fmu.setTime(0.3)
    ball.fmu.setContinuousStates((ctypes.c_double * 2)(0.5, -2.9), 2)
    state = ball.fmu.getFMUState()

    def snapshot():
        x, dx, z = (ctypes.c_double * 2)(), (ctypes.c_double * 2)(), (ctypes.c_double * 1)()
        ball.fmu.getContinuousStates(x, 2)
        ball.fmu.getContinuousStateDerivatives(dx, 2)
        ball.fmu.getEventIndicators(z, 1)
        return [*x, *dx, *z, ball.get("time"), *ball.fmu.getInt32([ball.vr["bounces"]])]

    before = snapshot()
    ball.fmu.setTime(0.6)
    ball.fmu.setContinuousStates((ctypes.c_double * 2)(-1e-3, -4.0), 2)
    ball.fmu.enterEventMode()
    ball.fmu.updateDiscreteStates()  # a bounce
    assert snapshot() != before
    ball.fmu.setFMUState(state)
    assert snapshot() == before == [0.5, -2.9, -2.9, -BALL_G, 0.5, 0.3, 0]
    ball.refused(ball.fmu.enterContinuousTimeMode, "not allowed in Continuous-Time Mode")  # the mode restored too


def test_all_types_state_restores_strings_and_binaries(c_fmus3, opened):
    types = opened(c_fmus3["AllTypes3"])
    types.initialize()
    types.fmu.setString([types.vr["string_in"]], ["ünïcode"])
    types.fmu.setBinary([types.vr["binary_in"]], [b"\x00\x00a"])
    state = types.fmu.getFMUState()
    types.fmu.setString([types.vr["string_in"]], ["other"])
    types.fmu.setBinary([types.vr["binary_in"]], [b""])
    types.fmu.setFMUState(state)
    assert types.fmu.getString([types.vr["string_out"]]) == ["ünïcode"]
    assert types.fmu.getBinary([types.vr["binary_out"]]) == [b"\x00\x00a"]


def test_no_state3_declares_no_state_access_and_refuses_it(c_fmus3, opened):
    ball = opened(c_fmus3["NoState3"], earlyReturnAllowed=True)
    ball.initialize()
    ball.refused(ball.fmu.getFMUState, r"NoState3 cannot get and set its state: canGetAndSetFMUState is false")
    ball.refused(lambda: ball.fmu.setFMUState(ctypes.c_void_p(1)), "cannot get and set its state")
    ball.refused(lambda: ball.fmu.serializeFMUState(ctypes.c_void_p(1)), "cannot get and set its state")
    assert ball.fmu.doStep(0.0, 1.0)[2:] == (True, pytest.approx(bounce_times(1.0)[0], abs=1e-15))  # otherwise the ball
    model = opened(c_fmus3["NoState3"], kind=FMU3Model)
    model.refused(model.fmu.getFMUState, "cannot get and set its state")


# --- the ticker (Model Exchange only) ---------------------------------------------------------------------


def test_ticker3_time_events_and_the_input_event_at_their_instants(c_fmus3):
    """u falls through 0 at 0.37 s (touched latches, t_touch records it) and rises through it at 0.83 s (an event
    that changes nothing); ticks steps at 0.25, 0.5, 0.75 and 1 s exactly (FMPy integrates to nextEventTime)."""
    u = np.array([(0.0, 0.37), (0.6, -0.23), (1.0, 0.17)], dtype=[("time", float), ("u", float)])
    result = simulate_fmu(str(c_fmus3["Ticker3"]), input=u, relative_tolerance=1e-10, stop_time=1.0,
                          output_interval=0.1, output=["ticks", "touched", "t_touch"])
    ticks = result["time"][1:][np.diff(result["ticks"]) > 0]
    np.testing.assert_array_equal(ticks, [0.25, 0.5, 0.75, 1.0])
    (touch,) = result["time"][1:][np.diff(result["touched"].astype(int)) > 0]
    assert touch == pytest.approx(0.37, abs=1e-9)
    assert set(result["t_touch"][result["touched"]]) == {touch}
    assert result["touched"][-1] and not result["touched"][result["time"] < touch].any()
    event_rows = np.flatnonzero(np.diff(result["time"]) == 0)  # FMPy records each event twice
    assert [round(result["time"][i], 6) for i in event_rows] == [0.25, 0.37, 0.5, 0.75, 0.83, 1.0]

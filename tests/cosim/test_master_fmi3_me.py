"""The master on FMI 3.0 Co-Simulation and on Model Exchange FMUs (FMI 2.0 and 3.0), with the small C FMUs of
tests/c_fmus.py and tests/c_fmus3.py as subjects: results equal to FMPy's simulate_fmu where both apply (CS to
1e-12, ME within the solver's tolerance), events at their closed-form instants, every FMI 3.0 type connected,
recorded and written, termination, early return, and FMUs without state access."""

from __future__ import annotations

import json
import math
import warnings

import numpy as np
import pytest
from c_fmus import bounce_times
from c_fmus3 import ball_state
from fmpy import simulate_fmu

from harness.cosim.instances.integrators import IntegratorOptions
from harness.cosim.master import (
    MODEL_EXCHANGE,
    Connection,
    EventIndicator,
    Instance,
    Master,
    MasterError,
    StartValueError,
    System,
)
from harness.cosim.results_io import column_types, column_units, instances_document, read_csv_rows, write_csv

CS_TOLERANCE = 1e-12
FIRST_BOUNCE = math.sqrt(2 * 1.0 / 9.81)


def rows_at(values, times):
    return np.isin(values["time"], times)


# --- FMI 3.0 Co-Simulation ----------------------------------------------------------------------------------


def test_an_fmi3_cs_ball_matches_fmpy_on_the_grid_and_its_closed_form(c_fmus3):
    result = Master(System([Instance("ball", c_fmus3["BouncingBall3NoEarlyReturn"])]), step=0.01).simulate(0.0, 2.0)
    fmpy_result = simulate_fmu(str(c_fmus3["BouncingBall3NoEarlyReturn"]), stop_time=2.0, output_interval=0.01)
    ours = result.values
    assert np.allclose(ours["time"], fmpy_result["time"], rtol=0, atol=1e-12)
    for name in ("h", "v"):
        assert np.max(np.abs(ours[f"ball.{name}"] - fmpy_result[name])) <= CS_TOLERANCE
    exact = np.array([ball_state(t)[0] for t in ours["time"]])
    assert np.max(np.abs(ours["ball.h"] - exact)) <= CS_TOLERANCE
    assert ours["ball.bounces"][-1] == len(bounce_times(2.0))


def test_an_early_return_ends_every_instances_step_at_the_fmus_own_event(c_fmus3, c_fmus):
    """BouncingBall3 returns early at each bounce: the step of every instance (an FMI 2.0 ramp beside it) ends
    there, so the bounces are communication points, exact to round-off, without any indicator of the master."""
    system = System([Instance("ball", c_fmus3["BouncingBall3"]), Instance("clock", c_fmus["Ramp"])])
    result = Master(system, step=0.1).simulate(0.0, 2.0)
    times = result.values["time"]
    for bounce in bounce_times(2.0):
        assert np.min(np.abs(times - bounce)) <= 1e-12
    assert np.array_equal(result.values["clock.y"], times)  # the ramp stepped to the same instants
    assert result.statistics.rollbacks == 0


def test_an_early_return_is_verified_like_a_hint_when_an_indicator_crosses(c_fmus3):
    """With an indicator on h the early return's instant is checked with one trial just before it."""
    system = System([Instance("ball", c_fmus3["BouncingBall3"])], indicators=[EventIndicator("ball.bounces")])
    result = Master(system, step=0.1).simulate(0.0, 1.0)
    state = [e for e in result.statistics.events if e.kind == "state"]
    assert abs(state[0].time - FIRST_BOUNCE) <= 1e-10
    assert result.statistics.location_trials <= 2 * len(state)


def test_an_fmi3_cs_fmu_that_ends_the_simulation_has_its_last_row_at_its_last_successful_time(c_fmus3):
    result = Master(System([Instance("counter", c_fmus3["Counter3"], {"limit": 5})]), step=0.1).simulate(0.0, 3.0)
    assert result.complete and result.ended_by.startswith("instance 'counter' ended the simulation at t = 0.5")
    assert "terminateSimulation" in result.ended_by
    assert result.values["time"][-1] == pytest.approx(0.5) and result.values["counter.count"][-1] == 5
    fmpy_result = simulate_fmu(str(c_fmus3["Counter3"]), stop_time=3.0, output_interval=0.1)
    assert fmpy_result["time"][-1] == pytest.approx(result.values["time"][-1])
    assert fmpy_result["count"][-1] == result.values["counter.count"][-1]


def test_an_fmi2_fmu_that_ends_the_simulation_is_read_at_its_last_successful_time(c_fmus):
    """fmi2Discard with fmi2Terminated: the FMU says where it got to (fmi2LastSuccessfulTime); a row there, with
    the values read then, unless it is the step's start (already recorded)."""
    result = Master(System([Instance("counter", c_fmus["Counter"], {"limit": 5})]), step=0.1).simulate(0.0, 3.0)
    assert list(result.values["counter.count"]) == [0, 1, 2, 3, 4, 5]
    assert result.values["time"][-1] == pytest.approx(0.5)


FMI3_VALUES = {"float32": 0.25, "float64": -1.0e300, "int8": -128, "uint8": 255, "int16": -32768, "uint16": 65535,
               "int32": -2147483648, "uint32": 4294967295, "int64": -9223372036854775808,
               "uint64": 18446744073709551615, "boolean": True, "string": "ünï \"q\", x", "binary": b"\x00\x01\xfe",
               "enumeration": 2}


def test_every_fmi3_type_is_set_connected_recorded_and_written(c_fmus3, tmp_path):
    starts = {f"{name}_in": value for name, value in FMI3_VALUES.items()}
    starts["array_in"] = [1.5, -2.5, 3.5]
    system = System([Instance("a", c_fmus3["AllTypes3"], starts), Instance("b", c_fmus3["AllTypes3"])],
                    connections=[Connection(f"a.{name}_out", f"b.{name}_in") for name in [*FMI3_VALUES, "array"]])
    result = Master(system, step=0.1).simulate(0.0, 0.3)
    last = result.values[-1]
    for name, value in FMI3_VALUES.items():
        expected = value.hex() if isinstance(value, bytes) else value
        assert last[f"a.{name}_out"] == expected and last[f"b.{name}_out"] == expected, name
    assert [last[f"b.array_out[{i}]"] for i in (1, 2, 3)] == [1.5, -2.5, 3.5]
    path = write_csv(tmp_path / "types.csv", result.values, units=column_units(result.values, system),
                     types=column_types(result.values, system), instances=instances_document(system))
    header, rows = read_csv_rows(path)
    assert rows[-1][header.index("b.uint64_out")] == float(2**64 - 1)
    assert rows[-1][header.index("b.string_out")] == FMI3_VALUES["string"]
    assert rows[-1][header.index("b.binary_out")] == "0001fe"
    sidecar = json.loads((tmp_path / "types.units.json").read_text())
    assert sidecar["types"]["b.binary_out"] == "Binary" and sidecar["types"]["b.uint8_out"] == "UInt8"
    assert sidecar["instances"]["a"] == {"fmi_version": "3.0", "interface": "CoSimulation"}


@pytest.mark.parametrize(("variable", "value", "allowed"), [
    ("uint8_in", 256, "from 0 to 255"), ("int8_in", -129, "from -128 to 127"), ("uint64_in", -1, "from 0 to"),
    ("float32_in", 1e39, "a finite number"), ("binary_in", "xyz", "hexadecimal"),
    ("array_in", [1.0, 2.0], "a list of 3 values")])
def test_fmi3_start_values_out_of_their_types_range_are_refused(c_fmus3, variable, value, allowed):
    system = System([Instance("a", c_fmus3["AllTypes3"], {variable: value})])
    with pytest.raises(StartValueError, match=allowed):
        Master(system, step=0.1).simulate(0.0, 0.1)


def test_an_fmi3_fmu_without_state_access_runs_and_says_which_events_it_cannot_locate(c_fmus3):
    system = System([Instance("ball", c_fmus3["NoState3"])], indicators=[EventIndicator("ball.h", -1)])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = Master(system, step=0.1).simulate(0.0, 1.0)
    assert any("cannot get and set their state" in str(w.message) and "ball" in str(w.message) for w in caught)
    assert result.statistics.rollbacks == 0 and result.values["ball.bounces"][-1] == 1


# --- Model Exchange -----------------------------------------------------------------------------------------


@pytest.mark.parametrize("method", ["cvode", "scipy"])
@pytest.mark.parametrize("ball", ["BouncingBall3", "BouncingBall"])
def test_a_model_exchange_ball_bounces_at_its_closed_form_instants(c_fmus, c_fmus3, ball, method):
    """FMI 3.0 and 2.0 balls through Model Exchange, CVODE and solve_ivp at a relative tolerance of 1e-10: each
    bounce before 2 s a state event within 1e-8 s of the closed form (the error grows as the ball slows)."""
    fmu = (c_fmus3 if ball.endswith("3") else c_fmus)[ball]
    system = System([Instance("ball", fmu, interface=MODEL_EXCHANGE)])
    result = Master(system, step=0.1, integrator=IntegratorOptions(method, 1e-10)).simulate(0.0, 2.0)
    located = [e.time for e in result.statistics.events if e.kind == "state"]
    exact = bounce_times(2.0)
    assert len(located) == len(exact)
    assert max(abs(a - b) for a, b in zip(located, exact)) <= 1e-8
    assert abs(located[0] - FIRST_BOUNCE) <= 1e-9
    assert result.values["ball.bounces"][-1] == len(exact) and np.min(result.values["ball.h"]) >= -1e-9
    assert result.statistics.derivative_calls["ball"] > 0


def test_a_model_exchange_ball_agrees_with_fmpys_model_exchange_run(c_fmus3):
    fmu = str(c_fmus3["BouncingBall3"])
    ours = Master(System([Instance("ball", fmu, interface=MODEL_EXCHANGE)]), step=0.01,
                  integrator=IntegratorOptions("cvode", 1e-10)).simulate(0.0, 1.5).values
    theirs = simulate_fmu(fmu, fmi_type="ModelExchange", stop_time=1.5, output_interval=0.01,
                          relative_tolerance=1e-10)
    grid = np.round(np.arange(0, 151) * 0.01, 12)
    ours_h = np.array([ours["ball.h"][np.flatnonzero(np.isclose(ours["time"], t, rtol=0, atol=1e-12))[-1]]
                       for t in grid])
    theirs_h = np.array([theirs["h"][np.flatnonzero(np.isclose(theirs["time"], t, rtol=0, atol=1e-12))[-1]]
                         for t in grid])
    assert np.max(np.abs(ours_h - theirs_h)) <= 1e-7


@pytest.mark.parametrize("ticker", ["Ticker3", "Ticker"])
def test_time_events_of_a_model_exchange_fmu_fire_exactly(c_fmus, c_fmus3, ticker):
    fmu = (c_fmus3 if ticker.endswith("3") else c_fmus)[ticker]
    result = Master(System([Instance("ticker", fmu)]), step=0.1).simulate(0.0, 1.0)  # ME: its only interface
    fired = [e.time for e in result.statistics.events if e.kind == "time"]
    assert fired == pytest.approx([0.25, 0.5, 0.75, 1.0][:len(fired)], abs=1e-15) and len(fired) >= 3
    assert result.values["ticker.ticks"][-1] == len(fired)


def test_an_input_that_changes_sign_at_a_communication_point_is_an_event_there(c_fmus3):
    """Ticker3 latches the first fall of its input u through 0; u is the height of a CS ball that returns early
    at its bounce: the latch's time is the bounce, and it is seen in the same exchange (the right limit)."""
    system = System([Instance("ball", c_fmus3["BouncingBall3"]), Instance("ticker", c_fmus3["Ticker3"])],
                    connections=[Connection("ball.h", "ticker.u")])
    result = Master(system, step=0.1).simulate(0.0, 1.0)
    values = result.values
    assert values["ticker.touched"][-1] and abs(values["ticker.t_touch"][-1] - FIRST_BOUNCE) <= 1e-12
    first = np.flatnonzero(values["ticker.touched"])[0]
    assert abs(values["time"][first] - FIRST_BOUNCE) <= 1e-12


def test_a_model_exchange_and_a_co_simulation_fmu_roll_back_together(c_fmus, c_fmus3):
    """A master indicator on a CS FMU (the FMI 2.0 ramp crossing 0.3) is located by rollback with an ME ball
    beside it: both are set back and stepped again, the ball's result unchanged by it."""
    ball = Instance("ball", c_fmus3["BouncingBall3"], interface=MODEL_EXCHANGE)
    alone = Master(System([ball]), step=0.1).simulate(0.0, 1.0).values
    system = System([ball, Instance("clock", c_fmus["Ramp"])], indicators=[EventIndicator("clock.y", level=0.3)])
    together = Master(system, step=0.1).simulate(0.0, 1.0)
    state = [e for e in together.statistics.events if e.indicator == "clock.y"]
    assert len(state) == 1 and abs(state[0].time - 0.3) <= 1e-10 and together.statistics.rollbacks >= 1
    grid = np.round(np.arange(11) * 0.1, 12)
    pick = lambda v: v["ball.h"][[np.flatnonzero(np.isclose(v["time"], t, atol=1e-12))[-1] for t in grid]]  # noqa: E731
    assert np.max(np.abs(pick(together.values) - pick(alone))) <= 1e-8


def test_a_model_exchange_fmu_that_ends_the_simulation_ends_it_at_its_event(c_fmus3):
    result = Master(System([Instance("counter", c_fmus3["Counter3"], {"limit": 3}, MODEL_EXCHANGE)]),
                    step=0.5).simulate(0.0, 10.0)
    assert result.complete and "terminateSimulation" in result.ended_by
    assert result.values["time"][-1] == pytest.approx(3.0)


def test_asking_for_an_interface_the_fmu_lacks_names_the_ones_it_has(c_fmus):
    system = System([Instance("ramp", c_fmus["Ramp"], interface=MODEL_EXCHANGE)])
    with pytest.raises(MasterError, match="has no ModelExchange interface.*CoSimulation"):
        Master(system, step=0.1).simulate(0.0, 0.1)


# --- how a system says which interface -----------------------------------------------------------------------


def test_an_ssp_components_implementation_attribute_picks_the_interface(c_fmus, c_fmus3, tmp_path):
    """SSP 1.0's ``implementation="ModelExchange"`` is written for an instance run through ME and read back."""
    from harness.cosim.ssp import load_ssp, write_ssp

    system = System([Instance("ball", c_fmus3["BouncingBall3NoEarlyReturn"], interface=MODEL_EXCHANGE),
                     Instance("clock", c_fmus["Ramp"])])
    path = write_ssp(tmp_path / "mixed.ssp", system)
    read = load_ssp(path, tmp_path / "extracted").system
    assert [instance.interface for instance in read.instances] == [MODEL_EXCHANGE, None]
    result = Master(read, step=0.1).simulate(0.0, 1.0)
    assert result.statistics.derivative_calls.get("ball", 0) > 0 and "clock" not in result.statistics.derivative_calls


def test_an_ssp_component_with_an_unknown_implementation_is_refused(c_fmus, tmp_path):
    import zipfile

    from harness.cosim.ssp import SspError, load_ssp, write_ssp

    path = write_ssp(tmp_path / "one.ssp", System([Instance("clock", c_fmus["Ramp"])]))
    with zipfile.ZipFile(path) as archive:
        members = {name: archive.read(name) for name in archive.namelist()}
    members["SystemStructure.ssd"] = members["SystemStructure.ssd"].replace(
        b'<ssd:Component ', b'<ssd:Component implementation="ScheduledExecution" ', 1)
    with zipfile.ZipFile(tmp_path / "bad.ssp", "w") as archive:
        for name, data in members.items():
            archive.writestr(name, data)
    with pytest.raises(SspError, match="implementation 'ScheduledExecution'; allowed: any, CoSimulation, ModelExch"):
        load_ssp(tmp_path / "bad.ssp", tmp_path / "x", validate=False)


def run_cli(*args, cwd):
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    return subprocess.run([sys.executable, "-m", "harness.cosim", "simulate", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=300,
                          env={**__import__("os").environ, "PYTHONPATH": str(root)})


def test_the_cli_runs_a_model_exchange_fmu_beside_a_co_simulation_one(c_fmus, c_fmus3, tmp_path):
    done = run_cli("--fmu", f"ball={c_fmus3['BouncingBall3NoEarlyReturn']}", "--model-exchange", "ball",
                   "--fmu", f"ticker={c_fmus3['Ticker3']}", "--connect", "ball.h", "ticker.u",
                   "--stop-time", "1", "--step", "0.1", "--output", "r.csv", "--stats-json", "r.json", "--no-plot",
                   cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "state event at t = 0.451523640" in done.stdout and "derivative evaluations" in done.stdout
    stats = json.loads((tmp_path / "r.json").read_text())
    assert [(f["instance"], f["fmi_version"], f["interface"]) for f in stats["fmus"]] == [
        ("ball", "3.0", "ModelExchange"), ("ticker", "3.0", "ModelExchange")]
    assert stats["counts"]["derivative_calls"]["ball"] > 0


@pytest.mark.parametrize(("args", "needle"), [
    (["--model-exchange", "nobody"], "--model-exchange nobody: no instance 'nobody'; instances: clock"),
    (["--model-exchange", "clock"], "--model-exchange clock: Ramp.fmu has no ModelExchange interface; it has: "
                                    "CoSimulation"),
    (["--model-exchange", "clock", "--model-exchange", "clock"], "given twice"),
    (["--integrator", "euler"], "invalid choice: 'euler'"),
])
def test_model_exchange_options_that_cannot_apply_are_usage_errors(c_fmus, tmp_path, args, needle):
    done = run_cli("--fmu", f"clock={c_fmus['Ramp']}", *args, "--no-plot", cwd=tmp_path)
    assert done.returncode == 2 and needle in done.stderr, done.stderr
    assert not (tmp_path / "results").exists()


def test_time_events_of_a_model_exchange_fmu_fire_in_fixed_step_mode_too(c_fmus3):
    """Without event location the master does not cut its steps at announced times; the ME instance still stops
    at its own time event (and every instance with it), so no time event is lost."""
    result = Master(System([Instance("ticker", c_fmus3["Ticker3"])]), step=0.1, fixed_step=True).simulate(0.0, 1.0)
    assert [e.time for e in result.statistics.events if e.kind == "time"] == pytest.approx([0.25, 0.5, 0.75, 1.0])
    assert result.values["ticker.ticks"][-1] == 4


def test_an_fmu_that_ends_the_simulation_at_the_end_of_its_step_keeps_its_last_row_as_fmpy_does(c_fmus):
    """Stair (as the Reference-FMUs' one): the step from 0.9 to 1.0 counts to 10 and returns fmi2Discard with
    fmi2Terminated; its fmi2LastSuccessfulTime is 1.0, and the result ends there with the counter at 10, as
    FMPy's simulate_fmu records it (the master's ended at 0.9 with 9)."""
    result = Master(System([Instance("stair", c_fmus["Stair"])]), step=0.1).simulate(0.0, 3.0)
    assert result.complete and result.ended_by.startswith("instance 'stair' ended the simulation at t = 1.0")
    assert result.values["time"][-1] == pytest.approx(1.0) and result.values["stair.counter"][-1] == 10
    theirs = simulate_fmu(str(c_fmus["Stair"]), stop_time=3.0, output_interval=0.1)
    assert theirs["time"][-1] == pytest.approx(1.0) and theirs["counter"][-1] == 10


# --- FMI 3.0 calls answered with a warning, profiled, read in batches -----------------------------------------


@pytest.fixture(scope="module")
def grumbler3(tmp_path_factory):
    """AllTypes3 whose every call that would return fmi3OK returns fmi3Warning (FMI 3.0: the call succeeded),
    built from a copy of tests/cfmus/ with fmu3_frame.c and AllTypes3.c changed so."""
    import shutil

    import c_fmus3

    sources = tmp_path_factory.mktemp("grumbler3-sources")
    for name in ("fmu3_frame.c", "AllTypes3.c"):
        text = (c_fmus3.SOURCES / name).read_text()
        assert "fmi3OK" in text
        (sources / name).write_text(text.replace("fmi3OK", "fmi3Warning"))
    for other in c_fmus3.SOURCES.iterdir():
        if not (sources / other.name).exists():
            shutil.copy(other, sources / other.name)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(c_fmus3, "SOURCES", sources)
        return c_fmus3.build("AllTypes3", tmp_path_factory.mktemp("grumbler3"), identifier="Grumbler3")


def _types3_run(c_fmus, fmu, profile=False):
    starts = {f"{name}_in": value for name, value in FMI3_VALUES.items() if name != "float64"}
    system = System([Instance("ramp", c_fmus["Ramp"]), Instance("types", fmu, starts)],
                    connections=[Connection("ramp.y", "types.float64_in")],
                    indicators=[EventIndicator("types.float64_out", level=0.35)])
    return Master(system, step=0.1, tolerance=1e-9, profile=profile).simulate(0.0, 0.5)


def test_an_fmi3_fmu_answering_every_call_with_a_warning_runs_as_one_answering_ok(c_fmus, c_fmus3, grumbler3):
    """fmi3Warning is a success: every get, set (Binary too) and state call of the master accepts it."""
    plain, grumbling = (_types3_run(c_fmus, fmu) for fmu in (c_fmus3["AllTypes3"], grumbler3))
    assert grumbling.complete and grumbling.error is None
    assert [e.time for e in grumbling.statistics.events] == [e.time for e in plain.statistics.events] \
        == [pytest.approx(0.35, abs=1e-6)]
    assert grumbling.statistics.rollbacks == plain.statistics.rollbacks >= 1
    for name in plain.values.dtype.names:
        assert list(grumbling.values[name]) == list(plain.values[name]), name
    assert grumbling.values["types.binary_out"][-1] == FMI3_VALUES["binary"].hex()


def test_a_profiled_fmi3_run_spends_less_time_in_its_fmus_than_it_took(c_fmus, c_fmus3):
    import time

    started = time.perf_counter()
    statistics = _types3_run(c_fmus, c_fmus3["AllTypes3"], profile=True).statistics
    took = time.perf_counter() - started
    assert 0 < statistics.fmu_seconds["types"] < took and statistics.fmu_calls["types"] > 0


def test_fmi3_outputs_of_one_type_apart_in_the_batch_are_all_read(c_fmus, c_fmus3):
    """ball.der_h (a Float64 local, connected) is read with the outputs after bounces (Int32): the Float64s h, v
    and der_h are one batch at positions that are not consecutive."""
    system = System([Instance("ball", c_fmus3["BouncingBall3NoEarlyReturn"]), Instance("gain", c_fmus["Gain"])],
                    connections=[Connection("ball.der_h", "gain.u")])
    values = Master(system, step=0.01).simulate(0.0, 0.3).values
    exact = np.array([ball_state(t)[:2] for t in values["time"]])
    assert np.max(np.abs(values["ball.h"] - exact[:, 0])) <= CS_TOLERANCE
    assert np.max(np.abs(values["ball.v"] - exact[:, 1])) <= CS_TOLERANCE
    assert np.allclose(values["gain.y"], 2.0 * values["ball.v"], rtol=0, atol=1e-12)  # der_h = v, fed through

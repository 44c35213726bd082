"""The FMI 2.0 C test FMUs' Model Exchange interfaces (tests/cfmus/fmu_frame.c: BouncingBall, Ticker) and the
Co-Simulation status calls, checked against FMPy itself (its CVode for Model Exchange, FMU2Slave / FMU2Model)."""

from __future__ import annotations

import ctypes

import numpy as np
import pytest
from c_fmus import BALL_G, INTERFACES, MODELS, bounce_times
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Model, FMU2Slave, fmi2LastSuccessfulTime, fmi2Terminated


def _open(fmu, tmp_path, kind):
    description = read_model_description(str(fmu))
    interface = description.modelExchange if kind is FMU2Model else description.coSimulation
    opened = kind(guid=description.guid, unzipDirectory=extract(str(fmu), tmp_path / kind.__name__),
                  modelIdentifier=interface.modelIdentifier, instanceName="it")
    opened.instantiate()
    return opened


def test_the_interfaces_are_declared_as_built(c_fmus):
    for name in MODELS:
        description = read_model_description(str(c_fmus[name]))
        declared = tuple(kind for kind, element in (("CoSimulation", description.coSimulation),
                                                    ("ModelExchange", description.modelExchange)) if element)
        assert sorted(declared) == sorted(INTERFACES.get(name, ("CoSimulation",))), name
    ball = read_model_description(str(c_fmus["BouncingBall"]))
    assert (ball.numberOfContinuousStates, ball.numberOfEventIndicators) == (2, 1)
    assert [d.variable.derivative.name for d in ball.derivatives] == ["h", "v"]


def test_the_model_exchange_ball_bounces_where_the_closed_form_says(c_fmus):
    """FMPy's CVode at relative tolerance 1e-10 on the event indicator h: 3.4e-11 s off at the first bounce,
    growing as 1/v_n (7e-9 at the 11th, 2.4 s; 1.4e-7 at the 18th, the last before the ball rests)."""
    expected = np.array(bounce_times(3.0))
    result = simulate_fmu(str(c_fmus["BouncingBall"]), fmi_type="ModelExchange", relative_tolerance=1e-10,
                          stop_time=3.0, output_interval=0.01)
    found = result["time"][1:][np.diff(result["bounces"]) > 0]
    assert len(found) == len(expected) == 18
    error = np.abs(found - expected)
    assert error[expected < 2.0].max() <= 1e-9
    assert error[expected < 2.45].max() <= 1e-8
    assert error.max() <= 3e-7
    assert result["h"].min() >= -1e-12 and result["h"][-1] == result["v"][-1] == 0.0


def test_the_same_ball_in_co_simulation_and_model_exchange_agrees_on_the_grid(c_fmus):
    cs = simulate_fmu(str(c_fmus["BouncingBall"]), stop_time=2.0, output_interval=0.01)
    me = simulate_fmu(str(c_fmus["BouncingBall"]), fmi_type="ModelExchange", relative_tolerance=1e-10,
                      stop_time=2.0, output_interval=0.01, record_events=False)
    assert len(cs) == len(me) == 201
    np.testing.assert_allclose(me["h"], cs["h"], rtol=0, atol=1e-8)
    np.testing.assert_array_equal(me["bounces"], cs["bounces"])


def test_the_ticker_time_events_and_the_input_event_at_their_instants(c_fmus):
    u = np.array([(0.0, 0.37), (0.6, -0.23), (1.0, 0.17)], dtype=[("time", float), ("u", float)])
    result = simulate_fmu(str(c_fmus["Ticker"]), input=u, relative_tolerance=1e-10, stop_time=1.0,
                          output_interval=0.1)
    np.testing.assert_array_equal(result["time"][1:][np.diff(result["ticks"]) > 0], [0.25, 0.5, 0.75, 1.0])
    (touch,) = result["time"][1:][np.diff(result["touched"].astype(int)) > 0]
    assert touch == pytest.approx(0.37, abs=1e-9) and result["t_touch"][-1] == touch
    assert [round(t, 6) for t in result["time"][:-1][np.diff(result["time"]) == 0]] == [0.25, 0.37, 0.5, 0.75,
                                                                                       0.83, 1.0]


def test_a_counter_that_ended_the_simulation_reports_its_last_successful_time(c_fmus, tmp_path):
    """fmi2Discard with fmi2Terminated true: fmi2GetRealStatus(fmi2LastSuccessfulTime) is the time the counter
    reached, the end of its last completed step (what a master records the last row at)."""
    counter = _open(c_fmus["Counter"], tmp_path, FMU2Slave)
    counter.setupExperiment(startTime=0.0)
    counter.enterInitializationMode()
    counter.exitInitializationMode()
    t, steps = 0.0, 0
    with pytest.raises(FMICallException) as failure:
        while steps < 100:
            counter.doStep(currentCommunicationPoint=t, communicationStepSize=0.1)
            t += 0.1
            steps += 1
    assert failure.value.status == 2 and steps == 5  # fmi2Discard on the sixth step
    assert counter.getBooleanStatus(fmi2Terminated) is True
    assert counter.getRealStatus(fmi2LastSuccessfulTime) == t == pytest.approx(0.5, abs=1e-15)
    assert counter.getInteger([0]) == [5]
    counter.terminate()
    counter.freeInstance()


def test_the_model_exchange_state_of_the_ball_round_trips_bit_for_bit(c_fmus, tmp_path):
    ball = _open(c_fmus["BouncingBall"], tmp_path, FMU2Model)
    ball.setupExperiment(startTime=0.0)
    ball.enterInitializationMode()
    ball.exitInitializationMode()
    ball.newDiscreteStates()
    ball.enterContinuousTimeMode()
    ball.setTime(0.3)
    ball.setContinuousStates((ctypes.c_double * 2)(0.5, -2.9), 2)
    state = ball.getFMUstate()

    def snapshot():
        x, dx, z = (ctypes.c_double * 2)(), (ctypes.c_double * 2)(), (ctypes.c_double * 1)()
        ball.getContinuousStates(x, 2)
        ball.getDerivatives(dx, 2)
        ball.getEventIndicators(z, 1)
        return [*x, *dx, *z, *ball.getInteger([0])]

    before = snapshot()
    ball.setContinuousStates((ctypes.c_double * 2)(-1e-3, -4.0), 2)
    ball.enterEventMode()
    ball.newDiscreteStates()  # a bounce
    assert snapshot() != before
    ball.setFMUstate(state)
    assert snapshot() == before == [0.5, -2.9, -2.9, -BALL_G, 0.5, 0]
    ball.freeFMUstate(state)
    ball.terminate()
    ball.freeInstance()


def test_an_interface_the_fmu_lacks_is_not_instantiated(c_fmus, tmp_path):
    for name, kind in (("Ticker", FMU2Slave), ("Counter", FMU2Model)):
        description = read_model_description(str(c_fmus[name]))
        loaded = kind(guid=description.guid, unzipDirectory=extract(str(c_fmus[name]), tmp_path / name),
                      modelIdentifier=name, instanceName="it")  # every function is there
        with pytest.raises(Exception, match="Failed to instantiate"):
            loaded.instantiate()
        loaded.freeLibrary()

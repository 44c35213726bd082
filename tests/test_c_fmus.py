"""The master on FMUs that are not ours: small C FMUs (``tests/cfmus/``) built here with the system compiler."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest
from c_fmus import MODELS, build, compiler
from fmpy import simulate_fmu
from fmpy.validation import validate_fmu

from harness.master import Connection, EventIndicator, Instance, Master, System

G, E, H0 = 9.81, 0.7, 1.0


@pytest.fixture(scope="module")
def c_fmus(tmp_path_factory):
    if compiler() is None:
        reason = "no C compiler: install gcc to build the C test FMUs"
        if os.environ.get("CI"):
            pytest.fail(f"{reason} (CI is set: a missing tool is a failure, not a skip)")
        pytest.skip(reason)
    dest = tmp_path_factory.mktemp("c-fmus")
    fmus = {name: build(name, dest) for name in MODELS}
    fmus["BouncingBallNoRollback"] = build("BouncingBall", dest, can_roll_back=False)
    return fmus


def bounce_times(stop: float) -> list[float]:
    """The ball's impacts, in closed form: the first after sqrt(2 h0 / g), then 2 v_n / g apart."""
    t, v = math.sqrt(2 * H0 / G), math.sqrt(2 * G * H0)
    times = []
    while t < stop:
        times.append(t)
        v *= E
        t += 2 * v / G
    return times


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

"""The transport delay on connections (``harness.cosim.delay.DelayedInputMaster``) on small C FMUs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from harness.cosim.delay import DelayedInputMaster
from harness.cosim.master import Connection, Instance, System

STEP, DELAY = 0.1, 0.25


def held(t: float) -> float:
    """The ramp's value (y = time) recorded at the last communication point at or before t - DELAY, 0 before."""
    return max(0.0, STEP * math.floor((t - DELAY) / STEP + 1e-9))


def test_delayed_inputs_take_the_sources_recorded_value_delay_seconds_late(c_fmus):
    """A ramp feeds a (k = 1) and b (k = 2) through the same delay of 0.25 s, and a constant (AllTypes' r_out,
    listed first) feeds c through 0.1 s: each change of the ramp at a communication point s is a time event of
    both a.u and b.u at s + 0.25, where their outputs step (left and right rows); the constant gives none."""
    system = System([Instance("still", c_fmus["AllTypes"]), Instance("ramp", c_fmus["Ramp"]),
                     Instance("a", c_fmus["Gain"], {"k": 1.0}), Instance("b", c_fmus["Gain"], {"k": 2.0}),
                     Instance("c", c_fmus["Gain"], {"k": 1.0})],
                    connections=[Connection("still.r_out", "c.u"), Connection("ramp.y", "a.u"),
                                 Connection("ramp.y", "b.u")])
    result = DelayedInputMaster(system, step=STEP, delays={"a.u": DELAY, "b.u": DELAY, "c.u": 0.1}).simulate()
    instants = [STEP * k + DELAY for k in range(1, 8)]  # 0.35 ... 0.95 (the ramp changes at 0.1, 0.2, ...)
    events = [(e.time, e.indicator) for e in result.statistics.events]
    assert events == [(pytest.approx(t, abs=1e-9), name) for t in instants for name in ("a.u", "b.u")]
    values = result.values
    grid = [STEP * k for k in range(11)]
    assert values["time"] == pytest.approx(sorted([*grid, *instants, *instants]), abs=1e-9)
    expected = []
    for i, t in enumerate(values["time"]):
        left = i + 1 < len(values) and math.isclose(values["time"][i + 1], t, abs_tol=1e-12)
        expected.append(held(t - 1e-6) if left else held(t))
    assert values["a.y"] == pytest.approx(expected, abs=1e-9)
    assert values["b.y"] == pytest.approx(2 * np.array(expected), abs=1e-9)
    assert set(values["c.y"]) == {0.0}

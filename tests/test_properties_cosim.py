"""Co-simulation properties under random underdamped parameters: the designed approach velocity is the
edge of a single impact (hypothesis, the fixed profile of conftest.py)."""

from __future__ import annotations

import math

from hypothesis import assume, given
from hypothesis import strategies as st

from harness.cosim.master import Master
from harness.design import design
from harness.scenario import approach_and_touch_system

parameter_sets = st.fixed_dictionaries({
    "m": st.floats(0.5, 5.0),
    "k": st.floats(20.0, 500.0),
    "zeta": st.floats(0.02, 0.5),
    "Fd": st.floats(1.0, 10.0),
    "ratio": st.floats(1.2, 5.0),  # Qm / Fd
    "delta": st.floats(0.02, 0.2),
})


def cosimulate(fmus, strategy, p, plan, factor, step):
    c = 2 * p["zeta"] * math.sqrt(p["k"] * p["m"])
    model = {"m": p["m"], "k": p["k"], "c": c, "Fd": p["Fd"], "Qm": p["ratio"] * p["Fd"]}
    start = {f"plant.{n}": model[n] for n in ("m", "k", "c")}
    start.update({f"controller.{n}": v for n, v in model.items()})
    start.update({"plant.delta": p["delta"], "plant.v_start": factor * plan.v_approach})
    period = 2 * math.pi / math.sqrt(p["k"] / p["m"])
    stop = p["delta"] / (factor * plan.v_approach) + plan.switch_times[-1] + 2 * period
    system = approach_and_touch_system(strategy, start, fmus["ContactPlant"], fmus["BangBangController"])
    return Master(system, step=step).simulate(0.0, stop)


def planned(strategy, p):
    c = 2 * p["zeta"] * math.sqrt(p["k"] * p["m"])
    return design(strategy, p["m"], p["k"], c, p["Fd"], p["ratio"] * p["Fd"])


@given(p=parameter_sets, strategy=st.integers(1, 4), step=st.sampled_from([1e-2, 5e-2, 0.1]))
def test_slightly_slower_than_designed_touches_once(built_fmus, p, strategy, step):
    plan = planned(strategy, p)
    assume(plan.feasible)
    result = cosimulate(built_fmus, strategy, p, plan, 0.99, step)
    assert result["plant.impacts"][-1] == 1


@given(p=parameter_sets, step=st.sampled_from([1e-2, 5e-2, 0.1]))
def test_four_steps_slightly_faster_than_designed_bounces(built_fmus, p, step):
    plan = planned(4, p)
    assume(plan.feasible)
    result = cosimulate(built_fmus, 4, p, plan, 1.01, step)
    assert result["plant.impacts"][-1] > 1

"""Plant and controller FMUs co-simulated by the event-locating master: the paper's four strategies."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from harness.cosim.master import Master
from harness.design import design
from harness.scenario import approach_and_touch_system

PAPER = {"m": 1.0, "k": 100.0, "c": 2.0, "Fd": 5.0, "Qm": 10.0}
DELTA = 0.1


def cosimulate(built_fmus, strategy, start_values=None, **master_options):
    system = approach_and_touch_system(strategy, start_values, built_fmus["ContactPlant"],
                                       built_fmus["BangBangController"])
    return Master(system, **master_options).simulate(0.0, 1.0)


@pytest.mark.parametrize("step", [1e-1, 1e-2, 1e-3])
@pytest.mark.parametrize("strategy", [1, 2, 3, 4])
def test_each_strategy_touches_once_and_rests_at_the_desired_force(built_fmus, strategy, step):
    result = cosimulate(built_fmus, strategy, step=step)
    values, planned = result.values, design(strategy, **PAPER)
    assert values["plant.impacts"][-1] == 1
    contacts = [e for e in result.statistics.events if e.kind == "state"]
    switches = [e.time for e in result.statistics.events if e.kind == "time"]
    assert len(contacts) == 1
    t_contact = contacts[0].time
    assert t_contact == pytest.approx(DELTA / planned.v_approach, abs=1e-9)
    assert values["controller.t_contact"][-1] == t_contact
    assert switches == pytest.approx([t_contact + s for s in planned.switch_times], abs=1e-9)
    after_contact = values["time"] >= t_contact
    assert values["plant.Fc"][after_contact & values["plant.in_contact"]].min() >= -1e-9
    assert values["plant.Fc_min"][-1] >= -1e-9  # the exact minimum between communication points too
    assert values["plant.x2"][-1] == pytest.approx(-PAPER["Fd"] / PAPER["k"], abs=1e-8)
    assert values["plant.v"][-1] == pytest.approx(0.0, abs=1e-8)  # dx2/dt = -v in contact


def test_the_controller_answers_at_the_contact_instant(built_fmus):
    result = cosimulate(built_fmus, 2, step=1e-2)
    t_contact = result.statistics.events[0].time
    rows = np.flatnonzero(result["time"] == t_contact)
    assert len(rows) == 2  # left and right limits at the event
    assert list(result["controller.Q"][rows]) == [0.0, -10.0]
    assert list(result["plant.in_contact"][rows]) == [False, True]


def test_strategy_4_above_its_approach_velocity_bounces_and_below_does_not(built_fmus):
    v_a = design(4, **PAPER).v_approach
    faster = cosimulate(built_fmus, 4, {"plant.v_start": 1.01 * v_a}, step=1e-2)
    slower = cosimulate(built_fmus, 4, {"plant.v_start": 0.99 * v_a}, step=1e-2)
    assert faster["plant.impacts"][-1] >= 2
    onsets = [e for e in faster.statistics.events if e.kind == "state" and e.direction == -1]
    assert len(onsets) == faster["plant.impacts"][-1]
    assert faster["plant.Fc_min"].min() <= 0.0
    assert slower["plant.impacts"][-1] == 1
    assert len([e for e in slower.statistics.events if e.kind == "state"]) == 1


def test_fixed_step_detects_contact_late_and_strategy_4_bounces(built_fmus):
    """Without event location the contact is seen at the next communication point (up to h late) and the
    controller's switches come on the grid: the 4-step schedule, designed for the grazing limit, then
    loses contact and hits the wall a second time, and no strategy ends at rest at x2,d."""
    h = 1e-2
    planned = design(4, **PAPER)
    result = cosimulate(built_fmus, 4, step=h, fixed_step=True)
    detected = result.statistics.events[0].time
    lateness = detected - DELTA / planned.v_approach
    assert 0 < lateness <= h
    assert result["controller.t_contact"][-1] == pytest.approx(detected)
    assert result["plant.impacts"][-1] == 2
    assert abs(result["plant.x2"][-1] + 0.05) > 1e-3
    for strategy in (1, 2, 3):
        values = cosimulate(built_fmus, strategy, step=h, fixed_step=True).values
        assert values["plant.impacts"][-1] == 1
        assert abs(values["plant.x2"][-1] + 0.05) > 1e-4 or abs(values["plant.v"][-1]) > 1e-3


def test_each_exchange_reads_each_fmus_outputs_once(built_fmus, monkeypatch):
    """One fmi2Get call per FMU and variable type per exchange, and none elsewhere in the stepping loop:
    connections, indicators, time events, hints and rows all take the values read there."""
    from harness.cosim import fmu_cache

    reads: list[tuple[str, str, str]] = []  # (where, instance, function)
    where = ["outside the loop"]
    acquire = fmu_cache.acquire

    def counting_acquire(fmu, name, log, *interface):
        instance = acquire(fmu, name, log, *interface)
        functions = instance.slave._functions
        for function in ("fmi2GetReal", "fmi2GetInteger", "fmi2GetBoolean", "fmi2GetString"):
            def counted(*args, call=functions[function], function=function):
                reads.append((where[0], name, function))
                return call(*args)

            monkeypatch.setitem(functions, function, counted)
        return instance

    def tagged(method, tag):
        def run(self, *args):
            outer, where[0] = where[0], tag
            try:
                return method(self, *args)
            finally:
                where[0] = outer

        return run

    monkeypatch.setattr(fmu_cache, "acquire", counting_acquire)
    monkeypatch.setattr(Master, "_run", tagged(Master._run, "loop"))
    exchanges = []
    exchange = tagged(Master._exchange, "exchange")
    monkeypatch.setattr(Master, "_exchange", lambda self: (exchanges.append(1), exchange(self)))
    result = cosimulate(built_fmus, 4, step=1e-2)
    assert result.statistics.rollbacks == 1 and len(exchanges) > result.statistics.steps
    assert [r for r in reads if r[0] == "loop"] == []
    per_exchange = {("plant", "fmi2GetReal"), ("plant", "fmi2GetInteger"), ("plant", "fmi2GetBoolean"),
                    ("controller", "fmi2GetReal"), ("controller", "fmi2GetInteger")}
    inside = [(instance, function) for tag, instance, function in reads if tag == "exchange"]
    assert sorted(set(inside)) == sorted(per_exchange)
    assert len(inside) == len(per_exchange) * len(exchanges)


def test_event_location_costs_few_fmu_calls(built_fmus):
    result = cosimulate(built_fmus, 4, step=1e-2)
    calls = result.statistics.do_step_calls
    assert calls["plant"] == calls["controller"]
    assert calls["plant"] < 100 + 3 + 40  # grid steps + switches + the location trials of one contact
    assert result.statistics.rollbacks == 1


@pytest.mark.parametrize("step", [1e-2, 0.2, 1.0])
@pytest.mark.parametrize("strategy", [1, 2])
def test_an_elastic_bumper_touching_on_a_grid_point_is_seen_at_the_onset(built_fmus, strategy, step):
    """c = 0: the force at the onset is 0 and rises continuously, so the controller's threshold (0) is crossed
    only after the onset.  With the onset exactly on a communication point it used to be seen one whole step
    late (strategy 1 at h = 0.2: five impacts)."""
    elastic = {**PAPER, "c": 0.0}
    v_a = design(strategy, **elastic).v_approach
    t_onset = 1.0 if step == 1.0 else 0.2
    start_values = {"plant.c": 0.0, "controller.c": 0.0, "plant.delta": v_a * t_onset}
    system = approach_and_touch_system(strategy, start_values, built_fmus["ContactPlant"],
                                       built_fmus["BangBangController"])
    result = Master(system, step=step).simulate(0.0, 3.0)
    values = result.values
    onsets = [e.time for e in result.statistics.events if e.kind == "state" and e.indicator == "plant.gap"]
    assert onsets == [pytest.approx(t_onset, abs=1e-12)]
    assert values["plant.impacts"][-1] == 1
    assert values["controller.t_contact"][-1] == pytest.approx(t_onset, abs=1e-9)
    assert values["plant.Fc"][-1] == pytest.approx(PAPER["Fd"], abs=1e-6)


def test_the_result_does_not_depend_on_the_order_the_connections_are_listed_in(built_fmus):
    """The exchange follows direct feedthrough, not the order of the list: Fc reaches the controller before
    its Q is read, whichever connection is written first."""
    system = approach_and_touch_system(4, None, built_fmus["ContactPlant"], built_fmus["BangBangController"])
    listed = Master(system, step=1e-2).simulate(0.0, 1.0).values
    reversed_system = replace(system, connections=system.connections[::-1])
    assert [c.source for c in reversed_system.connections] == ["controller.Q", "plant.Fc"]
    other = Master(reversed_system, step=1e-2).simulate(0.0, 1.0).values
    assert other.dtype == listed.dtype and len(other) == len(listed)
    for name in listed.dtype.names:
        assert np.array_equal(other[name], listed[name]), name


def test_an_ordinary_run_logs_nothing(built_fmus):
    """PythonFMU 0.7.0 keeps every logged message alive for good (README, Known limits): a run with 11 impacts
    and every switch must not log at all, so that a long sweep does not grow."""
    system = approach_and_touch_system(0, {"plant.delta": 0.2, "plant.c": 0.0, "controller.c": 0.0},
                                       built_fmus["ContactPlant"], built_fmus["BangBangController"])
    result = Master(system, step=1e-2).simulate(0.0, 10.0)
    assert result["plant.impacts"][-1] > 5
    assert [str(m) for m in result.messages] == []
    assert cosimulate(built_fmus, 4, step=1e-2).messages == []

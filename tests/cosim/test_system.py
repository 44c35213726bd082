"""What a system is made of (``harness.cosim.system``), as a user writes one: the interfaces an instance may ask
for, the one it gets by default, the defaults of an event indicator, names written instance.variable, and parts
that are values (compared, collected, never changed in place)."""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import pytest

from harness.cosim.system import (
    CO_SIMULATION,
    MODEL_EXCHANGE,
    Connection,
    EventIndicator,
    Instance,
    ParameterBinding,
    System,
    chosen_interface,
    split,
)


@pytest.mark.parametrize("interface", [None, "CoSimulation", "ModelExchange"])
def test_an_instance_may_ask_for_either_interface_or_none(interface):
    assert Instance("a", "a.fmu", interface=interface).interface == interface


@pytest.mark.parametrize("interface", ["CS", "cosimulation", ""])
def test_any_other_interface_is_refused_naming_it_and_what_is_allowed(interface):
    with pytest.raises(ValueError, match=rf"^instance 'a': interface = {interface!r}; allowed: CoSimulation, "
                                         r"ModelExchange or None \(the FMU's Co-Simulation interface"):
        Instance("a", "a.fmu", interface=interface)


@pytest.mark.parametrize(("asked", "cs", "me", "chosen"), [
    (None, True, True, CO_SIMULATION), (None, False, True, MODEL_EXCHANGE), (None, True, False, CO_SIMULATION),
    (None, False, False, None), (MODEL_EXCHANGE, True, True, MODEL_EXCHANGE), (CO_SIMULATION, False, True,
                                                                                CO_SIMULATION),
])
def test_the_interface_asked_for_else_co_simulation_where_the_fmu_has_it(asked, cs, me, chosen):
    description = SimpleNamespace(coSimulation=object() if cs else None, modelExchange=object() if me else None)
    assert chosen_interface(asked, description) == chosen


def test_an_event_indicator_watches_both_directions_at_zero_by_default():
    indicator = EventIndicator("ball.h")
    assert (indicator.direction, indicator.level) == (0, 0.0)


def test_a_name_is_split_at_its_first_dot_and_one_without_a_dot_is_refused():
    assert split("ball.h") == ("ball", "h") and split("ball.der(h).x") == ("ball", "der(h).x")
    with pytest.raises(ValueError, match=r"^'ballh' must be written instance.variable$"):
        split("ballh")


def test_a_systems_parts_are_values():
    parts = [Connection("a.y", "b.u"), ParameterBinding("a.k", "b.k"), EventIndicator("a.y", -1, 0.5)]
    assert len({*parts, Connection("a.y", "b.u"), ParameterBinding("a.k", "b.k"),
                EventIndicator("a.y", -1, 0.5)}) == 3
    system = System([Instance("a", "a.fmu")], [parts[0]])
    assert (system.indicators, system.time_events, system.bindings, system.event_hints) == ([], [], [], [])
    for value, field in ((system, "connections"), (system.instances[0], "fmu"), (parts[0], "source"),
                         (parts[1], "target"), (parts[2], "level")):
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(value, field, None)

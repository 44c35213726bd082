"""What the engine tells the user: FMU log lines with the instance named once, failure messages that read as one
sentence, and the generic figure's labels, ticks and title."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pytest

from harness.cosim.fmi_log import LogMessage
from harness.cosim.master import EventIndicator, Instance, Master, MasterError, System


def test_the_instance_name_an_fmu_puts_before_its_message_is_shown_once():
    """PythonFMU logs "controller: the step ..." as the message of instance controller: main printed
    "[WARNING] controller: controller: the step ..."."""
    assert str(LogMessage("controller", 1, "logStatusWarning", "controller: the step [0.32, 0.33] passes over")) == \
        "[WARNING] controller: the step [0.32, 0.33] passes over"
    assert str(LogMessage("ball", 3, "logStatusError", "h is negative")) == "[ERROR] ball: h is negative"
    assert str(LogMessage("a", 0, "", "ab: not a prefix")) == "[OK] a: ab: not a prefix"


def test_a_failure_reads_as_one_sentence(c_fmus):
    """main said "failed with status 2 (discard).; FMU log: ..." (FMPy's full stop, then ours)."""
    from harness.cosim.instances.fmi2_cs import Fmi2CoSimulation as _Slave

    system = System([Instance("counter", c_fmus["Counter"], {"limit": 2})])
    original = _Slave.asks_to_terminate
    try:
        _Slave.asks_to_terminate = lambda self: False
        with pytest.raises(MasterError) as raised:
            Master(system, step=0.1).simulate(0.0, 1.0)
    finally:
        _Slave.asks_to_terminate = original
    message = str(raised.value)
    assert "fmi2DoStep failed with status 2 (discard); FMU log: [WARNING] counter: count is at its limit" in message
    assert ".;" not in message


def test_the_generic_figure_has_units_and_whole_number_ticks_for_integers():
    from harness.cosim.plots import draw_outputs

    values = np.zeros(5, dtype=[("time", float), ("ball.h", float), ("ball.bounces", np.int64)])
    values["time"] = np.linspace(0, 1, 5)
    values["ball.h"] = [1.0, 0.8, 0.3, 0.1, 0.0]
    values["ball.bounces"] = [0, 0, 1, 1, 3]
    figure = draw_outputs(values, ["ball.h", "ball.bounces"], [], "what ran", units={"ball.h": "m"},
                          integers={"ball.bounces"})
    heights, bounces = figure.axes
    assert heights.get_ylabel() == "ball.h [m]" and bounces.get_ylabel() == "ball.bounces"
    ticks = [t for t in bounces.get_yticks() if bounces.get_ylim()[0] <= t <= bounces.get_ylim()[1]]
    assert ticks and all(float(t).is_integer() for t in ticks)  # main put ticks at 0.5, 1.5, ...
    assert figure._suptitle.get_text() == "what ran"


def test_the_figure_title_says_what_ran_and_never_event_location_without_events(c_fmus):
    from harness.cosim.simulate_cli import _figure_title, _mode

    args = argparse.Namespace(fixed_step=False, ssp=None, start_time=0.0, stop_time=3.0, step=0.01)
    plain = System([Instance("ball", c_fmus["BouncingBall"])])
    assert _mode(args, plain) == "no events declared"
    assert _figure_title(args, plain, _mode(args, plain)) == "ball (BouncingBall.fmu, FMI 2.0 CS): 0.0 to 3.0 s, " \
                                                             "h = 0.01 s, no events declared"
    watched = System([Instance("BouncingBall", c_fmus["BouncingBall"])],
                     indicators=[EventIndicator("BouncingBall.bounces")])
    assert _figure_title(args, watched, _mode(args, watched)) == ("BouncingBall (FMI 2.0 CS): 0.0 to 3.0 s, h = 0.01 "
                                                                  "s, events located on BouncingBall.bounces")
    args.fixed_step, args.ssp = True, Path("chain.ssp")
    assert _figure_title(args, watched, _mode(args, watched)) == ("chain.ssp: BouncingBall (FMI 2.0 CS): 0.0 to 3.0 s, "
                                                                  "h = 0.01 s, fixed step")
    through_me = System([Instance("ball", c_fmus["BouncingBall"], interface="ModelExchange")])
    args.fixed_step, args.ssp = False, None
    assert _figure_title(args, through_me, _mode(args, through_me)).startswith(
        "ball (BouncingBall.fmu, FMI 2.0 ME):")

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


def test_a_logged_message_cannot_be_changed_afterwards():
    import dataclasses

    message = LogMessage("ball", 3, "logStatusError", "h is negative")
    with pytest.raises(dataclasses.FrozenInstanceError):
        message.message = "fine"
    assert {message, LogMessage("ball", 3, "logStatusError", "h is negative")} == {message}


def test_the_log_hands_each_message_to_its_echo_and_keeps_it_without_one():
    from harness.cosim.fmi_log import FmiLog

    seen = []
    echoed, quiet = FmiLog(echo=seen.append), FmiLog()
    first, second = LogMessage("a", 1, "w", "one"), LogMessage("b", 0, "", "two")
    for message in (first, second):
        echoed.add(message)
        quiet.add(message)
    assert seen == echoed.messages == quiet.messages == [first, second]


def test_problems_leave_out_pythonfmus_reasonless_fatal_after_the_instances_own_error():
    """PythonFMU's "Fatal py exception encountered" after an ERROR or FATAL of the same instance says nothing
    more; before one it is all there is and is kept; OK messages never are problems."""
    from harness.cosim.fmi_log import FmiLog

    log = FmiLog()
    fatal = "Fatal py exception encountered: [doStep] PyObject_CallMethod unknown error"
    messages = [LogMessage("b", 4, "logStatusFatal", fatal),  # nothing explained yet: kept
                LogMessage("a", 1, "logStatusWarning", "slow"), LogMessage("a", 3, "logStatusError", "h < 0"),
                LogMessage("a", 4, "logStatusFatal", fatal),  # after a's error: left out
                LogMessage("b", 4, "logStatusFatal", fatal),  # after b's first fatal: left out
                LogMessage("a", 0, "", "fine"), LogMessage("a", 2, "logStatusDiscard", "later")]
    for message in messages:
        log.add(message)
    assert log.problems() == [messages[0], messages[1], messages[2], messages[6]]
    assert log.problems("a") == [messages[1], messages[2], messages[6]]
    assert log.problems("b") == [messages[0]]


def test_an_instance_that_logs_fatal_is_marked_so_and_an_error_does_not():
    """FMI: after fmiXFatal no call is allowed on the instance; the relay of its log remembers it."""
    from harness.cosim.fmi_log import FmiLog, LogRelay

    log = FmiLog()
    erring, dying = LogRelay(log), LogRelay(log)
    erring.log(b"a", 3, b"logStatusError", b"bad")
    dying.log(b"b", 4, b"logStatusFatal", "worse")
    assert (erring.fatal, dying.fatal) == (False, True)
    assert [str(m) for m in log.messages] == ["[ERROR] a: bad", "[FATAL] b: worse"]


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

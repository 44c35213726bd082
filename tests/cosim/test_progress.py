"""A progress line for long runs: the master's ``progress`` hook, the bar (``harness.cosim.progress``), and
``simulate`` on a terminal."""

from __future__ import annotations

import fcntl
import io
import os
import pty
import re
import select
import struct
import subprocess
import sys
import termios
import time
from pathlib import Path

from harness.cosim.master import Instance, Master, System
from harness.cosim.progress import ProgressLine

ROOT = Path(__file__).resolve().parents[2]


def test_the_master_calls_its_progress_hook_after_every_step(c_fmus):
    seen = []
    master = Master(System([Instance("ramp", c_fmus["Ramp"])]), step=0.1, progress=seen.append)
    result = master.simulate(0.0, 1.0)
    assert len(seen) == result.statistics.steps == 10
    assert seen == sorted(seen) and seen[-1] == 1.0


class Terminal(io.StringIO):
    def isatty(self):
        return True


class Clock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


def run(line: ProgressLine, clock: Clock, seconds_per_step: float, steps: int) -> None:
    for n in range(1, steps + 1):
        clock.now += seconds_per_step
        line(n / steps)
    line.close()


def test_a_short_run_shows_nothing_and_a_long_one_a_bar():
    clock, screen = Clock(), Terminal()
    run(ProgressLine(0.0, 1.0, screen, clock=clock), clock, 2.5 / 1000, 1000)  # 2.5 s in all
    assert screen.getvalue() == ""
    clock, screen = Clock(), Terminal()
    line = ProgressLine(0.0, 1.0, screen, clock=clock)
    for n in range(1, 201):  # 0.01 s per step: 10 s in all, shown after 1 s
        clock.now += 0.01
        line(n / 1000)
        assert (line.bar is None) == (clock.now < 1.0 - 1e-9)
    assert "t = 0.1 of 1 s" in screen.getvalue() and "t = 0 of" not in screen.getvalue()
    line.close()


def test_simulate_shows_the_bar_on_a_terminal_only(c_fmus, tmp_path):
    """A run of several seconds (400 000 steps of the C ramp): on a terminal the bar appears on stderr (which is not
    a terminal in the other tests of the command: their stderr holds what they check, and no bar)."""
    args = [sys.executable, "-m", "harness.cosim", "simulate", "--fmu", str(c_fmus["Ramp"]), "--step", "2.5e-6",
            "--no-plot", "--output", str(tmp_path / "r.csv")]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    controller, terminal = pty.openpty()
    fcntl.ioctl(terminal, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))  # a terminal 100 columns wide
    started = time.monotonic()
    process = subprocess.Popen(args, cwd=tmp_path, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                               stderr=terminal)
    os.close(terminal)
    shown = b""
    while True:
        ready, _, _ = select.select([controller], [], [], 1.0)
        if ready:
            try:
                chunk = os.read(controller, 4096)
            except OSError:  # the process has ended and closed its end
                break
            if not chunk:
                break
            shown += chunk
        elif process.poll() is not None:
            break
    out, _ = process.communicate()
    os.close(controller)
    assert process.returncode == 0, shown
    took = time.monotonic() - started
    assert b"t = " in shown and b" of 1 s [" in shown, (took, shown)
    assert out.decode().startswith("wrote ")


def test_the_bar_counts_simulated_time_from_the_runs_start_and_redraws_five_times_a_second():
    """A run from 2 to 12 s on a clock that reads 100 s at its start, 0.1 s simulated per 0.05 s (5 s in all):
    the bar appears once 1 s has passed, at t = 2 of 10 s, is redrawn every 0.2 s."""
    clock, screen = Clock(), Terminal()
    clock.now = 100.0
    line = ProgressLine(2.0, 12.0, screen, clock=clock)
    shown = []
    for n in range(1, 101):
        clock.now = 100.0 + 0.05 * n
        line(2.0 + 0.1 * n)
        shown.append(line.bar is not None)
    assert shown.index(True) == 19  # the 20th step: 1.0 s
    text = screen.getvalue()
    assert "t = 2 of 10 s" in text and "of 14" not in text and "t = 4 of" not in text
    assert 16 <= text.count("t = ") <= 22  # 4 s of bar, redrawn every 0.2 s (every 4th or 5th step, in floats)
    line.close()


def test_a_run_expected_to_take_3_5_s_shows_the_bar_and_one_of_2_5_s_does_not():
    """The bar appears for runs that take longer than 3 s in all (LONGER_THAN), judged at their pace."""
    for seconds_per_step, shown in ((3.5 / 1000, True), (2.5 / 1000, False)):
        clock, screen = Clock(), Terminal()
        line = ProgressLine(0.0, 1.0, screen, clock=clock)
        for n in range(1, 400):
            clock.now += seconds_per_step
            line(n / 1000)
        assert (line.bar is not None) == shown, seconds_per_step
        line.close()


def test_a_call_at_the_start_or_at_the_end_of_a_slow_run_draws_nothing():
    """A slow initialization (the first call at t = start after 1.5 s) and a run of one 5-s step (its only call
    at t = stop): no bar, and no division by the zero progress at the start."""
    clock, screen = Clock(), Terminal()
    line = ProgressLine(0.0, 1.0, screen, clock=clock)
    clock.now = 1.5
    line(0.0)
    clock.now = 5.0
    line(1.0)
    assert line.bar is None and screen.getvalue() == ""


def test_the_first_bar_shows_where_the_run_is_and_the_time_left_at_its_average_pace():
    """A run from 2 to 12 s shown after 1 s at t = 4: 2 of 10 s done, 8 s left at 2 s of simulated time per
    second, drawn at 2 s done (never beyond it), and the bar is cleared when the run ends (no line left)."""
    clock, screen = Clock(), Terminal()
    line = ProgressLine(2.0, 12.0, screen, clock=clock)
    clock.now = 1.0
    line(4.0)
    text = screen.getvalue()
    assert re.findall(r"t = ([0-9.]+) of", text) and set(re.findall(r"t = ([0-9.]+) of", text)) == {"2"}, text
    assert "[00:01<00:04]" in text, text
    line.close()
    assert not screen.getvalue().endswith("\n")

"""A progress line for long runs: the master's ``progress`` hook, the bar (``harness.cosim.progress``), and
``simulate`` on a terminal."""

from __future__ import annotations

import fcntl
import io
import os
import pty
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

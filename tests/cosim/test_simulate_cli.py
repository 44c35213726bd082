"""``simulate`` (``harness.cosim.simulate_cli``) run in-process: what a run that fails part way keeps and says,
the FMU messages of a failed run printed once, and the memory limit of a result at its edge."""

from __future__ import annotations

import numpy as np
import pytest

import harness.__main__ as application
import harness.cosim.__main__ as engine


@pytest.fixture
def simulate(tmp_path, monkeypatch, capsys):
    """Run a command's ``simulate`` in-process; returns (exit status, stdout lines, stderr lines)."""
    monkeypatch.chdir(tmp_path)

    def run(*args, command=engine):
        try:
            status = command.main(["simulate", "--no-plot", "--output", str(tmp_path / "out.csv"), *map(str, args)])
        except SystemExit as stop:
            status = stop.code
        captured = capsys.readouterr()
        return status, captured.out.splitlines(), captured.err.splitlines()

    return run


def test_a_run_that_fails_part_way_keeps_its_rows_as_incomplete(c_fmus, simulate, tmp_path):
    status, _, err = simulate("--fmu", c_fmus["NanAt"], "--stop-time", "1")
    assert status == 1
    incomplete = tmp_path / "out.incomplete.csv"
    assert err == ["error: NanAt.y is NaN at t = 0.35000000000000003 s (the row is kept; allowed: a number, or "
                   "allow_nan=True, on the command line --allow-nan)",
                   f"the results recorded until then (t = 0.35000000000000003 s) are in {incomplete} (incomplete)"]
    assert not (tmp_path / "out.csv").exists()  # the run did not finish: no table under the name of a result
    rows = np.genfromtxt(incomplete, delimiter=",", names=True, deletechars="")
    assert len(rows) == 36 and rows["time"][-1] == pytest.approx(0.35) and np.isnan(rows["NanAt.y"][-1])


def test_the_fmu_messages_of_a_failed_run_are_printed_once(simulate, tmp_path):
    """The error names the messages worse than OK; --fmi-logging prints every one, before it."""
    status, _, err = simulate("--start-values", "plant.m", "-1", command=application)
    assert status == 1
    assert [line.partition(":")[0] for line in err] == ["error", "nothing was recorded"], err
    assert "FMU log: [ERROR] plant: cannot initialize ContactPlant: m = -1.0 is out of range" in err[0]
    status, _, err = simulate("--start-values", "plant.m", "-1", "--fmi-logging", command=application)
    assert status == 1
    assert err[0] == "FMU log: [ERROR] plant: cannot initialize ContactPlant: m = -1.0 is out of range; allowed: m > 0"
    assert err[-2].startswith("error: instance 'plant' (ContactPlant.fmu) failed") and err[-1] == "nothing was recorded"


def test_a_result_larger_than_2_gib_is_refused_before_the_run(c_fmus, simulate, tmp_path):
    """AllTypes records 6 values a row (time and 5 outputs), 48 bytes each: 2 GiB is 7456540.4 rows."""
    status, _, err = simulate("--fmu", c_fmus["AllTypes"], "--stop-time", "7456540", "--step", "1", "--timeout",
                              "0.2")  # (a timeout: a mistaken acceptance ends soon)
    assert status == 2
    assert err[-1].endswith("error: the run takes 7.45654e+06 communication steps: its result (7.45654e+06 rows of "
                            "6 values) would take about 2.15 GB of memory, above the limit of 2 GiB; allowed: a "
                            "larger --step or a shorter run, or --max-steps N to run up to N steps whatever the size")
    status, _, err = simulate("--fmu", c_fmus["AllTypes"], "--stop-time", "7456539", "--step", "1", "--timeout",
                              "0.2")
    assert status == 1 and err[0].startswith("error: timeout of 0.2 s exceeded"), err  # it ran
    status, _, err = simulate("--fmu", c_fmus["AllTypes"], "--stop-time", "7456540", "--step", "1", "--timeout",
                              "1.5", "--max-steps", "7456540")
    assert status == 1 and err[0].startswith("error: timeout of 1.5 s exceeded"), err  # given, only N counts
    assert len(err) == 2 and err[1].startswith("the results recorded until then")  # no progress bar: not a terminal


def test_the_summary_lists_the_first_20_events_and_counts_the_rest(c_fmus, simulate, tmp_path):
    status, out, err = simulate("--fmu", f"ball={c_fmus['BouncingBall']}", "--event", "ball.bounces", "--event",
                                "ball.h@0.001", "--stop-time", "5")
    assert status == 0, err
    counted = next(line for line in out if line.startswith("  events: "))
    total = int(counted.split()[1])
    assert total > 20 and counted == f"  events: {total} state, 0 time"
    assert len([line for line in out if line.startswith("  state event at t = ")]) == 20
    assert f"  ... and {total - 20} more events (all in --stats-json)" in out
    status, out, err = simulate("--fmu", f"ball={c_fmus['BouncingBall']}", "--event", "ball.bounces", "--event",
                                "ball.h@0.001", "--stop-time", "5", "--stats-json", tmp_path / "s.json")
    assert f"  ... and {total - 20} more events (all in {tmp_path / 's.json'})" in out


def test_the_figure_title_names_four_watched_outputs_and_counts_the_rest(c_fmus):
    import argparse

    from harness.cosim.master import EventIndicator, Instance, System
    from harness.cosim.simulate_cli import _figure_title

    args = argparse.Namespace(fixed_step=False, ssp=None, start_time=0.0, stop_time=1.0, step=0.01)
    ball = c_fmus["BouncingBall"]
    for count, tail in ((4, ""), (5, " and 1 more"), (6, " and 2 more")):
        indicators = [EventIndicator("ball.h", 0, 0.1 * n) for n in range(count)]
        system = System([Instance("ball", ball)], indicators=indicators)
        assert _figure_title(args, system, "event location") == (
            "ball (BouncingBall.fmu, FMI 2.0 CS): 0.0 to 1.0 s, h = 0.01 s, events located on "
            f"ball.h, ball.h, ball.h, ball.h{tail}")

"""``python -m harness.cosim sweep``: a sweep of any system (--fmu/--connect, --ssp) with the outcome columns the user
names (``harness.cosim.sweep_outcomes``), its map and its summary."""

from __future__ import annotations

import csv
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from harness.cosim.master import EventIndicator, Instance, LocatedEvent, Master, SimulationResult, Statistics, System
from harness.cosim.sweep_outcomes import Outcome, Outcomes, OutcomeSpecError, parse_outcome

ROOT = Path(__file__).resolve().parents[2]


def test_outcomes_on_hand_made_rows():
    values = np.zeros(4, dtype=[("time", float), ("ball.h", float), ("ball.bounces", np.int64)])
    values["time"], values["ball.h"], values["ball.bounces"] = [0, 1, 2, 3], [1.0, 0.2, 0.5, 0.1], [0, 1, 1, 2]
    events = [LocatedEvent(0.45, "ball.bounces", 1, "state"), LocatedEvent(1.1, "ball.bounces", 1, "state"),
              LocatedEvent(1.5, "timer.next", 0, "time")]
    result = SimulationResult(values, Statistics({}, events=events), [])
    measure = Outcomes((Outcome("final", "ball.h"), Outcome("min", "ball.h"), Outcome("max", "ball.h"),
                        Outcome("final", "ball.bounces", int), Outcome("events", "ball.bounces", int),
                        Outcome("events", None, int), Outcome("first_event", "ball.bounces")))
    assert measure(result) == {"final(ball.h)": 0.1, "min(ball.h)": 0.1, "max(ball.h)": 1.0, "final(ball.bounces)": 2,
                               "events(ball.bounces)": 2, "events": 3, "first_event(ball.bounces)": 0.45}
    assert measure.columns["events"] is int and measure.columns["max(ball.h)"] is float
    assert measure.__qualname__ == ("Outcomes(final(ball.h), min(ball.h), max(ball.h), final(ball.bounces), "
                                    "events(ball.bounces), events, first_event(ball.bounces))")
    assert parse_outcome("max:ball.h") == ("max", "ball.h") and parse_outcome("events") == ("events", None)
    with pytest.raises(OutcomeSpecError, match=r"no kind 'maxx' \(close: max\)"):
        parse_outcome("maxx:ball.h")
    with pytest.raises(OutcomeSpecError, match="final of what"):
        parse_outcome("final")


def test_outcome_types_follow_the_variable_and_the_refusals_name_the_text():
    from harness.cosim.sweep_outcomes import outcome

    assert outcome("final", "a.n", "Integer") == Outcome("final", "a.n", int)
    assert outcome("max", "a.on", "Boolean").kind_of_value is bool
    assert outcome("final", "a.mode", "Enumeration").kind_of_value is int
    assert outcome("final", "a.label", "String").kind_of_value is str  # the last value of a String is allowed
    assert outcome("min", "a.x", "Real").kind_of_value is float and outcome("min", "a.x", None).kind_of_value is float
    assert outcome("events", "a.z", "Real") == Outcome("events", "a.z", int)  # a count, whatever the indicator is
    assert outcome("first_event", "a.z", "Integer") == Outcome("first_event", "a.z", float)  # a time
    for kind in ("min", "max"):
        with pytest.raises(OutcomeSpecError, match=f"^--outcome {kind}:a.label: a.label is a String; allowed for it: "
                                                   "final$"):
            outcome(kind, "a.label", "String")
    assert parse_outcome("  max:  ball.h ") == ("max", "ball.h")
    with pytest.raises(OutcomeSpecError, match="--outcome 'final:': no name after the colon; allowed: KIND:"):
        parse_outcome("final:")
    with pytest.raises(OutcomeSpecError, match="--outcome 'events: ': no name after the colon"):
        parse_outcome("events: ")
    with pytest.raises(OutcomeSpecError, match=r"^--outcome 'maximum:h': no kind 'maximum' \(close: max\); allowed: "
                                               r"KIND:INSTANCE.VAR \(KIND: final, min, max, events, first_event\), "
                                               r"or events$"):
        parse_outcome("maximum:h")
    with pytest.raises(OutcomeSpecError, match=r"no kind 'mix' \(close: min, max\)"):
        parse_outcome("mix:h")
    with pytest.raises(OutcomeSpecError, match=r"no kind 'minax' \(close: min, max\);"):  # two at most (final too)
        parse_outcome("minax:h")
    with pytest.raises(OutcomeSpecError, match=r"^--outcome 'average:h': no kind 'average'; allowed"):
        parse_outcome("average:h")


def test_outcomes_of_a_run_without_events():
    values = np.zeros(3, dtype=[("time", float), ("a.x", float), ("a.n", np.int64)])
    values["time"], values["a.x"], values["a.n"] = [0, 1, 2], [2.0, -1.0, 0.5], [3, 4, 5]
    measure = Outcomes((Outcome("first_event", "a.x"), Outcome("events", "a.x", int), Outcome("events", None, int),
                        Outcome("min", "a.n", int), Outcome("max", "a.x"), Outcome("final", "a.n", int)))
    row = measure(SimulationResult(values, Statistics({}, events=[]), []))
    assert math.isnan(row.pop("first_event(a.x)"))
    assert row == {"events(a.x)": 0, "events": 0, "min(a.n)": 3, "max(a.x)": 2.0, "final(a.n)": 5}
    assert type(row["min(a.n)"]) is int and type(row["max(a.x)"]) is float  # plain Python values for the table


def run(*args, cwd):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "harness.cosim", "sweep", *args, "--no-progress", "--workers", "1"],
                          cwd=cwd, capture_output=True, text=True, env=env, timeout=300)


def read(path: Path) -> list[dict]:
    with open(path, newline="") as table:
        return list(csv.DictReader(table))


def test_a_sweep_of_one_fmu_with_the_outcomes_named(c_fmus, tmp_path):
    """Each row is what a single Master run of that scenario gives, over the FMU's own experiment (0 to 3 s)."""
    table = tmp_path / "ball.csv"
    done = run("--fmu", f"ball={c_fmus['BouncingBall']}", "--event", "bounces", "--vary", "e", "0.5,0.8",
               "--outcome", "final:bounces,max:v", "--outcome", "first_event:bounces", "--output", str(table),
               cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    rows = read(table)
    assert list(rows[0])[:5] == ["scenario", "ball.e", "final(ball.bounces)", "max(ball.v)",
                                 "first_event(ball.bounces)"]
    for row in rows:
        system = System([Instance("ball", c_fmus["BouncingBall"], {"e": float(row["ball.e"])})],
                        indicators=[EventIndicator("ball.bounces")])
        single = Master(system, step=0.01).simulate(0.0, 3.0)
        assert int(row["final(ball.bounces)"]) == single["ball.bounces"][-1]
        assert float(row["max(ball.v)"]) == single["ball.v"].max()
        # the first bounce, in closed form: after sqrt(2 h0 / g), whatever e is
        assert float(row["first_event(ball.bounces)"]) == pytest.approx(math.sqrt(2 / 9.81), abs=1e-9)
    assert (tmp_path / "ball.png").read_bytes()[:4] == b"\x89PNG"
    lines = done.stdout.splitlines()
    assert lines[0].startswith(f"wrote {table} (2 scenarios, 2 run now, ")
    assert lines[2] == "2 scenarios (ball.e from 0.5 to 0.8); 2 ok, 0 failed."
    assert lines[4].startswith("max(ball.v): from ") and " m/s at ball.e = 0.5 to " in lines[4]
    assert re.fullmatch(r"max\(ball\.v\): from [0-9.]{3,7} m/s at ball\.e = 0\.5 to [0-9.]{3,7} m/s at ball\.e = "
                        r"0\.8\.", lines[4]), lines[4]  # six significant digits
    assert "start 0.0 s, stop 3.0 s and h = 0.01 s from ball's DefaultExperiment" in done.stderr


def test_a_sweep_of_an_ssp(c_fmus, tmp_path):
    from harness.cosim.master import Connection
    from harness.cosim.ssp import Experiment, write_ssp

    ssp = write_ssp(tmp_path / "chain.ssp", System([Instance("ramp", c_fmus["Ramp"]), Instance("gain", c_fmus["Gain"])],
                                                   [Connection("ramp.y", "gain.u")]), Experiment(0.0, 0.5, 1e-3))
    table = tmp_path / "chain.csv"
    done = run("--ssp", str(ssp), "--vary", "gain.k", "1,3", "--outcome", "final:gain.y", "--no-map", "--output",
               str(table), cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    # the ramp is y = t; the gain passes k u on at once (direct feedthrough): k * 0.5 at the SSP's stop time
    assert [float(row["final(gain.y)"]) for row in read(table)] == pytest.approx([0.5, 1.5], abs=1e-12)


@pytest.mark.parametrize(("args", "needle"), [
    (["--vary", "e", "0.5", "--outcome", "mean:h"], "no kind 'mean'; allowed: KIND:INSTANCE.VAR"),
    (["--vary", "e", "0.5", "--outcome", "events:h"], "ball.h is not an event indicator of the system; give it with "
                                                      "--event ball.h"),
    (["--vary", "e", "0.5", "--outcome", "final:hh"], "(close: ball.h)"),
    (["--vary", "ee", "0.5"], "cannot vary"),
    (["--vary", "e", "0.5", "--outcome", "final:h", "--outcome", "final:ball.h"], "final(ball.h) is given twice"),
    (["--outcome", "final:h"], "nothing varies: give --vary, --vary-rel or --sample (e.g. --vary plant.k 90:110:41)"),
])
def test_bad_outcomes_and_names_are_usage_errors(c_fmus, tmp_path, args, needle):
    done = run("--fmu", f"ball={c_fmus['BouncingBall']}", *args, "--output", str(tmp_path / "t.csv"), cwd=tmp_path)
    assert done.returncode == 2, done.stderr
    assert needle in done.stderr.splitlines()[-1], done.stderr
    assert not (tmp_path / "t.csv").exists()


def test_a_sweeps_connections_are_checked_before_it_runs(tmp_path):
    from harness.scenario import CONTROLLER_FMU, PLANT_FMU

    system = ["--fmu", f"plant={PLANT_FMU}", "--fmu", f"controller={CONTROLLER_FMU}", "--connect", "plant.x1",
              "controller.Fc", "--vary", "plant.k", "100,101", "--stop-time", "0.05", "--outcome", "final:plant.x1",
              "--no-map", "--output", str(tmp_path / "u.csv")]
    refused = run(*system, cwd=tmp_path)
    assert refused.returncode == 2 and "plant.x1 is in m and controller.Fc in N" in refused.stderr.splitlines()[-1]
    assert not (tmp_path / "u.csv").exists()
    allowed = run(*system, "--allow-unit-mismatch", cwd=tmp_path)
    assert allowed.returncode == 0, allowed.stderr
    assert ("warning: connection plant.x1 -> controller.Fc: units differ, plant.x1 is in m and controller.Fc in N "
            "(nothing is converted)") in allowed.stderr.splitlines()


def test_a_random_sweep_takes_64_samples_unless_told(c_fmus, tmp_path):
    table = tmp_path / "random.csv"
    done = run("--fmu", f"ball={c_fmus['BouncingBall']}", "--sample", "e", "0.5:0.8", "--stop-time", "0.1",
               "--outcome", "final:h", "--no-map", "--output", str(table), cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    values = [float(row["ball.e"]) for row in read(table)]
    assert len(values) == 64 and all(0.5 <= e <= 0.8 for e in values) and len(set(values)) == 64

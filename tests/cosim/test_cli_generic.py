"""``python -m harness simulate`` for any system: the plain ``--fmu``/``--connect`` form, ``--event`` specs, an SSP
of another system, a user's plant in the approach-and-touch scenario, FMPy's flag names, ``--version``, and the
usage errors given before any run."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from c_fmus import BALL_E as E
from c_fmus import BALL_G as G
from c_fmus import BALL_H0 as H0
from c_fmus import bounce_times

ROOT = Path(__file__).resolve().parents[2]


def run_cli(*args, cwd, module="harness"):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", module, *args], cwd=cwd, capture_output=True, text=True, env=env)


def test_the_engines_own_command_runs_any_system_and_has_none_built_in(fmus, tmp_path):
    """``python -m harness.cosim simulate`` (the engine alone) writes what ``python -m harness simulate`` writes
    for the same system, and without --fmu or --ssp says how to give one."""
    chain = ["simulate", "--fmu", str(fmus["Ramp"]), "--fmu", f"g1={fmus['Gain']}", "--connect", "Ramp.y", "g1.u",
             "--stop-time", "0.2", "--no-plot"]
    engine = run_cli(*chain, "--output", str(tmp_path / "engine.csv"), cwd=tmp_path, module="harness.cosim")
    application = run_cli(*chain, "--output", str(tmp_path / "app.csv"), cwd=tmp_path)
    assert engine.returncode == application.returncode == 0, engine.stderr + application.stderr
    assert (tmp_path / "engine.csv").read_bytes() == (tmp_path / "app.csv").read_bytes()
    nothing = run_cli("simulate", "--no-plot", cwd=tmp_path, module="harness.cosim")
    assert nothing.returncode == 2 and "no system: give one with --fmu" in nothing.stderr
    assert not (tmp_path / "results").exists()
    foreign = run_cli("simulate", "--strategy", "2", cwd=tmp_path, module="harness.cosim")
    assert foreign.returncode == 2 and "simulate: error: unrecognized arguments: --strategy 2" in foreign.stderr


@pytest.fixture
def fmus(c_fmus):
    return c_fmus


def read(path: Path) -> np.ndarray:
    return np.genfromtxt(path, delimiter=",", names=True, deletechars="")


def test_a_chain_ramp_gain_gain_from_the_plain_form(fmus, tmp_path):
    out = tmp_path / "chain.csv"
    done = run_cli("simulate", "--fmu", str(fmus["Ramp"]), "--fmu", f"g1={fmus['Gain']}", "--fmu",
                   f"g2={fmus['Gain']}", "--connect", "Ramp.y", "g1.u", "--connect", "g1.y", "g2.u",
                   "--start-values", "g2.k", "3", "--stop-time", "0.5", "--output", str(out), cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    data = read(out)
    assert data.dtype.names == ("time", "Ramp.y", "g1.y", "g2.y")
    # Gain declares y depending on u: each gain reads its input at the same communication point
    np.testing.assert_allclose(data["g1.y"], 2.0 * data["time"], atol=1e-12)
    np.testing.assert_allclose(data["g2.y"], 6.0 * data["time"], atol=1e-12)
    lines = done.stdout.splitlines()
    assert lines[0].startswith(f"wrote {out} (51 rows, 0.0 to 0.5 s")
    assert "  events: 0 state, 0 time" in lines and "  final g2.y = 3" in lines
    assert "impacts" not in done.stdout
    figure = out.with_suffix(".png")
    assert lines[-1] == f"wrote {figure}" and figure.read_bytes()[:4] == b"\x89PNG"


def test_the_bouncing_ball_with_an_event_on_its_counter(fmus, tmp_path):
    out, stats = tmp_path / "ball.csv", tmp_path / "ball.json"
    done = run_cli("simulate", "--fmu", f"ball={fmus['BouncingBall']}", "--event", "ball.bounces", "--stop-time",
                   "2", "--output", str(out), "--stats-json", str(stats), "--no-plot", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    expected = bounce_times(2.0)
    located = [e["time"] for e in json.loads(stats.read_text())["events"]]
    assert len(located) == len(expected) == 4
    np.testing.assert_allclose(located, expected, atol=1e-9)
    assert f"  events: {len(expected)} state, 0 time" in done.stdout.splitlines()
    assert f"  final ball.bounces = {len(expected)}" in done.stdout.splitlines()
    assert not out.with_suffix(".png").exists()


@pytest.mark.parametrize(("spec", "direction", "level"),
                         [("ball.h:falling@0.5", -1, 0.5), ("ball.h:falling@0.2", -1, 0.2),
                          ("ball.h:rising@0.2", 1, 0.2), ("ball.h@0.2", 0, 0.2)])
def test_event_specs_direction_and_level(fmus, tmp_path, spec, direction, level):
    stats = tmp_path / "s.json"
    done = run_cli("simulate", "--fmu", f"ball={fmus['BouncingBall']}", "--event", spec, "--stop-time", "1.2",
                   "--output", str(tmp_path / "b.csv"), "--stats-json", str(stats), "--no-plot", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    events = json.loads(stats.read_text())["events"]
    # closed form of the height: falling from h0, bouncing at t_b with speed e sqrt(2 g h0)
    t_b, v_b = math.sqrt(2 * H0 / G), E * math.sqrt(2 * G * H0)
    reached = v_b ** 2 > 2 * G * level  # after the bounce the ball rises above the level again
    root = math.sqrt(v_b ** 2 - 2 * G * level) if reached else 0.0
    up, down = t_b + (v_b - root) / G, t_b + (v_b + root) / G
    rising = [up] if reached else []
    falling = [math.sqrt(2 * (H0 - level) / G)] + ([down] if reached and down < 1.2 else [])
    expected = {-1: falling, 1: rising, 0: sorted([*falling, *rising])}[direction]
    assert expected
    assert [e["direction"] for e in events] == [(-1 if t in falling else 1) for t in expected]
    np.testing.assert_allclose([e["time"] for e in events], expected, atol=1e-8)


def test_an_ssp_of_another_system_with_an_event_from_the_command_line(fmus, tmp_path):
    from harness.cosim.master import Connection, EventIndicator, Instance, System
    from harness.cosim.ssp import write_ssp

    ssp = write_ssp(tmp_path / "chain.ssp", System(
        [Instance("ramp", fmus["Ramp"]), Instance("gain", fmus["Gain"], {"k": 3.0})],
        [Connection("ramp.y", "gain.u")], indicators=[EventIndicator("gain.y", level=0.1)]))
    out, stats = tmp_path / "s.csv", tmp_path / "s.json"
    done = run_cli("simulate", "--ssp", str(ssp), "--event", "ramp.y:rising@0.05", "--stop-time", "0.1",
                   "--output", str(out), "--stats-json", str(stats), "--no-plot", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    events = json.loads(stats.read_text())["events"]
    assert [e["indicator"] for e in events] == ["gain.y", "ramp.y"]  # the SSD's, then the command line's
    np.testing.assert_allclose([e["time"] for e in events], [0.1 / 3, 0.05], atol=1e-9)
    assert "  final gain.y = 0.3" in done.stdout.splitlines()


PENALTY_WALL = '''
"""A user's plant: a block of 1 kg pushed by Q against a penalty wall at delta (no x2, no m, k, c)."""

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real


class PenaltyWall(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.delta, self.x1_start, self.v_start, self.stiffness = 0.1, 0.0, 0.0, 1e4
        self.Q, self.x1, self.v, self.impacts = 0.0, 0.0, 0.0, 0
        for name in ("delta", "x1_start", "v_start", "stiffness"):
            self.register_variable(Real(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self.register_variable(Real("Q", causality=Fmi2Causality.input, variability=Fmi2Variability.continuous))
        for name, getter in {"x1": lambda: self.x1, "v": lambda: self.v, "gap": lambda: self.delta - self.x1,
                             "Fc": lambda: self.stiffness * max(0.0, self.x1 - self.delta)}.items():
            self.register_variable(Real(name, causality=Fmi2Causality.output, initial=Fmi2Initial.exact,
                                        getter=getter))
        self.register_variable(Integer("impacts", causality=Fmi2Causality.output, initial=Fmi2Initial.exact,
                                       variability=Fmi2Variability.discrete, getter=lambda: self.impacts))

    def exit_initialization_mode(self):
        self.x1, self.v = self.x1_start, self.v_start

    def do_step(self, current_time, step_size):
        steps = max(1, int(step_size / 1e-5))
        for _ in range(steps):
            before = self.delta - self.x1
            force = self.stiffness * max(0.0, self.x1 - self.delta)
            self.v += (self.Q - force) * step_size / steps
            self.x1 += self.v * step_size / steps
            if before > 0.0 >= self.delta - self.x1:
                self.impacts += 1
        return True

    def to_xml(self, model_options=None):
        root = super().to_xml(model_options or {})
        for unknown in root.find("ModelStructure").find("Outputs"):
            unknown.set("dependencies", "")  # no direct feedthrough from Q
        return root

    def _get_fmu_state(self):
        return {"x1": self.x1, "v": self.v, "impacts": self.impacts, "Q": self.Q}

    def _set_fmu_state(self, state):
        self.x1, self.v, self.impacts, self.Q = state["x1"], state["v"], state["impacts"], state["Q"]
'''


@pytest.fixture(scope="module")
def penalty_wall(tmp_path_factory):
    from pythonfmu import FmuBuilder

    folder = tmp_path_factory.mktemp("user-plant")
    script = folder / "PenaltyWall.py"
    script.write_text(textwrap.dedent(PENALTY_WALL))
    return FmuBuilder.build_FMU(script, dest=folder, canGetAndSetFMUstate=True)


def test_a_users_plant_without_the_figures_variables_gets_the_generic_summary(penalty_wall, tmp_path):
    out, stats = tmp_path / "wall.csv", tmp_path / "wall.json"
    done = run_cli("simulate", "--plant-fmu", str(penalty_wall), "--output", str(out), "--stats-json", str(stats),
                   cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    notes = [line for line in done.stderr.splitlines() if line.startswith("note:")]
    assert len(notes) == 1 and "plant.x2" in notes[0] and "plant.m" in notes[0] and "generic" in notes[0]
    data = read(out)
    assert "plant.Fc" in data.dtype.names and "plant.x2" not in data.dtype.names
    assert f"  final plant.impacts = {int(data['plant.impacts'][-1])}" in done.stdout.splitlines()
    assert json.loads(stats.read_text())["complete"]
    assert out.with_suffix(".png").read_bytes()[:4] == b"\x89PNG"


def test_a_plant_without_what_the_scenario_connects_is_a_usage_error(fmus, tmp_path):
    out = tmp_path / "kept.csv"
    out.write_text("precious")
    done = run_cli("simulate", "--plant-fmu", str(fmus["Gain"]), "--output", str(out), cwd=tmp_path)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    message = done.stderr.splitlines()[-1]
    for name in ("plant.Fc", "plant.Q", "plant.gap", "plant.impacts", "plant.v_start", "plant.x1_start",
                 "plant.delta"):
        assert name in message
    assert out.read_text() == "precious"


def test_fmpy_flag_names_are_aliases(tmp_path):
    out = tmp_path / "a.csv"
    done = run_cli("simulate", "--output-file", str(out), "--step-size", "0.02", "--no-plot", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith(f"wrote {out} (") and "h = 0.02 s" in done.stdout.splitlines()[0]
    other = tmp_path / "b.csv"
    again = run_cli("simulate", "--output-file", str(other), "--output-interval", "0.02", "--no-plot", cwd=tmp_path)
    assert again.returncode == 0 and other.read_text() == out.read_text()
    assert again.stdout.replace(str(other), "X") == done.stdout.replace(str(out), "X")


def test_output_variables_select_the_columns_of_the_csv_and_the_figure(tmp_path):
    out = tmp_path / "o.csv"
    done = run_cli("simulate", "--output", str(out), "--output-variables", "plant.Fc", "controller.Q", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    data = read(out)
    assert data.dtype.names == ("time", "plant.Fc", "controller.Q")
    assert json.loads((tmp_path / "o.units.json").read_text())["units"]["plant.Fc"] == "N"
    assert "  impacts: 1; final x2" in done.stdout  # the approach-and-touch summary still applies
    assert out.with_suffix(".png").read_bytes()[:4] == b"\x89PNG"
    assert abs(data["plant.Fc"][-1] - 5.0) < 1e-6


def test_fmi_logging_prints_the_messages_with_status_ok(tmp_path):
    from pythonfmu import FmuBuilder

    chatty = FmuBuilder.build_FMU(ROOT / "tests" / "fmus" / "Chatty.py", dest=tmp_path, canGetAndSetFMUstate=True)
    run = ["simulate", "--fmu", f"chatty={chatty}", "--no-plot"]
    quiet = run_cli(*run, "--output", str(tmp_path / "q.csv"), cwd=tmp_path)
    loud = run_cli(*run, "--output", str(tmp_path / "l.csv"), "--fmi-logging", cwd=tmp_path)
    assert quiet.returncode == loud.returncode == 0, quiet.stderr + loud.stderr
    assert "FMU log" not in quiet.stderr
    assert "FMU log: [OK] chatty: half time at t = 0.5" in loud.stderr


@pytest.mark.parametrize("command", [["simulate", "--version"], ["--version"]])
def test_version(tmp_path, command):
    from harness.cosim.results_io import project_version

    done = run_cli(*command, cwd=tmp_path)
    text = (ROOT / "pyproject.toml").read_text()
    declared = next(line.split('"')[1] for line in text.splitlines() if line.startswith("version"))
    assert done.returncode == 0 and done.stdout == f"harness {declared}\n" == f"harness {project_version()}\n"


@pytest.mark.parametrize(
    ("args", "needles"),
    [(["--start-values", "controller.v_approach", "3"],
      ["controller.v_approach", "calculatedParameter", "settable variables of 'controller': Fc, Fd, Qm, c,"]),
     (["--start-values", "plant.x1", "0.2"],
      ["plant.x1", "causality output", "settable variables of 'plant': Q, c, delta, force_tolerance, k, m, "
                                       "v_start, x1_start, x2_start"]),
     (["--start-values", "plant.nothing", "1"], ["plant.nothing", "no such variable"]),
     (["--output-variables", "plant.x9"], ["--output-variables plant.x9", "outputs: plant.x1"]),
     (["--event", "plant.x1:up"], ["'plant.x1:up'", "rising, falling"]),
     (["--event", "plant.x1@high"], ["'plant.x1@high'", "not a number"]),
     (["--event", "plant.x1@inf"], ["'plant.x1@inf'", "finite"]),
     (["--event", "xx1"], ["--event 'xx1'", "no instance has an output of that name (close: plant.x1)"]),
     (["--event", "plant.m"], ["--event 'plant.m'", "causality parameter", "output variables of 'plant'"]),
     (["--time-event", "ball.t"], ["--time-event 'ball.t'", "no instance 'ball'"]),
     (["--event-hint", "plant"], ["--event-hint 'plant'", "INSTANCE.VAR"]),
     (["--connect", "plant.Fc", "controller.Fc"], ["--connect", "with --fmu only"]),
     (["--fmu", "9x=Gain.fmu"], ["'9x'", "[NAME=]PATH"]),
     (["--fmu", "missing.fmu"], ["'missing.fmu'", "does not exist"]),
     (["--fmu", "a.fmu", "--ssp", "b.ssp"], ["--fmu and --ssp"]),
     (["--fmu", "a.fmu", "--strategy", "2"], ["--strategy"])],
)
def test_bad_specs_are_usage_errors_before_any_run(tmp_path, args, needles):
    out = tmp_path / "kept.csv"
    out.write_text("precious")
    done = run_cli("simulate", "--output", str(out), *args, cwd=tmp_path)
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr and done.stderr.startswith("usage: python -m harness simulate")
    for needle in needles:
        assert needle in done.stderr.splitlines()[-1], done.stderr
    assert out.read_text() == "precious"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["kept.csv"]


def test_bad_specs_of_the_plain_form(fmus, tmp_path):
    cases = [(["--fmu", str(fmus["Ramp"]), "--fmu", str(fmus["Ramp"])], "'Ramp' is used twice"),
             (["--fmu", str(fmus["Ramp"]), "--fmu", str(fmus["Gain"]), "--connect", "Ramp.y", "Gain.y"],
              "--connect target 'Gain.y': it is causality output"),
             (["--fmu", str(fmus["Ramp"]), "--start-values", "Gain.k", "2"], "instances: Ramp"),
             (["--fmu", str(fmus["Ramp"]), "--fmu", str(fmus["Gain"]), "--connect", "Ramp.z", "Gain.u"],
              "--connect source 'Ramp.z': no such variable; output variables of 'Ramp': y")]
    for args, needle in cases:
        done = run_cli("simulate", "--output", str(tmp_path / "x.csv"), *args, cwd=tmp_path)
        assert done.returncode == 2 and "Traceback" not in done.stderr, done.stderr
        assert needle in done.stderr.splitlines()[-1], done.stderr
        assert not (tmp_path / "x.csv").exists()


def test_the_approach_and_touch_system_in_the_plain_form_is_the_scenario(tmp_path):
    """Every kind of spec at once: the scenario's system spelt out with --fmu, --connect, --event, --time-event and
    --event-hint (v_start written out, as the SSP has it) locates the scenario's events and prints its summary."""
    from harness.scenario import CONTROLLER_FMU, PLANT_FMU

    plain_stats, scenario_stats = tmp_path / "plain.json", tmp_path / "scenario.json"
    plain = run_cli("simulate", "--fmu", f"plant={PLANT_FMU}", "--fmu", f"controller={CONTROLLER_FMU}",
                    "--connect", "plant.Fc", "controller.Fc", "--connect", "controller.Q", "plant.Q",
                    "--event", "plant.gap", "--event", "plant.impacts", "--event", "plant.Fc:rising@0",
                    "--time-event", "controller.next_event_time", "--event-hint", "plant.event_time",
                    "--start-values", "plant.v_start", "3.5404967036280044", "plant.delta", "0.1",
                    "controller.strategy", "4", "--stop-time", "1", "--output", str(tmp_path / "plain.csv"),
                    "--stats-json", str(plain_stats), "--no-plot", cwd=tmp_path)
    scenario = run_cli("simulate", "--output", str(tmp_path / "scenario.csv"), "--stats-json", str(scenario_stats),
                       "--no-plot", cwd=tmp_path)
    assert plain.returncode == scenario.returncode == 0, plain.stderr
    assert "  impacts: 1; final x2 = -0.04999999999 m" in plain.stdout  # the approach-and-touch summary
    events = [json.loads(path.read_text())["events"] for path in (plain_stats, scenario_stats)]
    assert [(e["kind"], e["indicator"]) for e in events[0]] == [(e["kind"], e["indicator"]) for e in events[1]]
    np.testing.assert_allclose([e["time"] for e in events[0]], [e["time"] for e in events[1]], atol=1e-9)


def test_string_start_values_are_taken_as_typed(fmus, tmp_path):
    """``--start-values a.s_in 05`` sets the text "05" on a String (the same token is the number 5 elsewhere);
    text for a Real is refused naming the type."""
    out = tmp_path / "types.csv"
    done = run_cli("simulate", "--fmu", f"a={fmus['AllTypes']}", "--start-values", "a.s_in", "05", "a.r_in", "2",
                   "--stop-time", "0.02", "--no-plot", "--output", str(out), cwd=tmp_path,
                   module="harness.cosim")
    assert done.returncode == 0, done.stderr
    assert "  final a.s_out = 05" in done.stdout.splitlines() and "  final a.r_out = 2" in done.stdout.splitlines()
    wrong = run_cli("simulate", "--fmu", f"a={fmus['AllTypes']}", "--start-values", "a.r_in", "two", "--no-plot",
                    cwd=tmp_path, module="harness.cosim")
    assert wrong.returncode == 2 and "a.r_in is a Real; allowed: a finite number" in wrong.stderr

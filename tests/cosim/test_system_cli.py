"""Any system from the command line (``harness.cosim.system_cli``), run in-process through
``python -m harness.cosim simulate``: the specs and checks at the edges of what they accept, each refusal one line
(exit 2) naming the bad text and what is allowed, and nothing written."""

from __future__ import annotations

import pytest

from harness.cosim.__main__ import main


@pytest.fixture
def fmus(c_fmus):
    return c_fmus


@pytest.fixture
def simulate(tmp_path, monkeypatch, capsys):
    """Run ``simulate`` in-process; returns (exit status, stdout, stderr)."""
    monkeypatch.chdir(tmp_path)

    def run(*args):
        try:
            status = main(["simulate", "--no-plot", "--output", str(tmp_path / "out.csv"), *map(str, args)])
        except SystemExit as stop:
            status = stop.code
        captured = capsys.readouterr()
        return status, captured.out, captured.err

    return run


@pytest.fixture
def refused(simulate, tmp_path):
    """The error line of a usage error (exit 2, nothing written)."""
    def run(*args):
        status, _, err = simulate(*args)
        assert status == 2, err
        assert not (tmp_path / "out.csv").exists()
        return err.splitlines()[-1].removeprefix("python -m harness.cosim simulate: error: ")

    return run


# --- --fmu ------------------------------------------------------------------------------------------------------

def test_an_fmu_spec_needs_a_file_and_an_identifier(fmus, refused):
    assert refused("--fmu", "a=") == "--fmu 'a=': no file; allowed: [NAME=]PATH"
    assert refused("--fmu", f"9x={fmus['Gain']}") == (
        f"--fmu '9x={fmus['Gain']}': instance name '9x' is not an identifier (letters, digits, _); allowed: "
        "[NAME=]PATH, e.g. ball=BouncingBall.fmu")
    assert refused("--fmu", f"g={fmus['Gain']}", "--fmu", f"g={fmus['Ramp']}") == (
        f"--fmu 'g={fmus['Ramp']}': instance name 'g' is used twice; give each FMU a name of its own with NAME=PATH")


def test_an_fmu_is_named_after_its_file_unless_named(fmus, simulate):
    status, out, err = simulate("--fmu", fmus["Ramp"], "--fmu", f"_g1={fmus['Gain']}", "--connect", "Ramp.y",
                                "_g1.u", "--stop-time", "0.1")
    assert status == 0, err
    assert "  final Ramp.y = 0.1" in out.splitlines() and "  final _g1.y = 0.2" in out.splitlines()


def test_an_fmu_that_is_missing_or_not_an_fmu_is_named(fmus, refused, tmp_path):
    assert refused("--fmu", tmp_path / "none.fmu") == (
        f"instance 'none': FMU file {str(tmp_path / 'none.fmu')!r} does not exist")
    (tmp_path / "bad.fmu").write_text("not a zip")
    assert refused("--fmu", tmp_path / "bad.fmu").startswith(
        f"instance 'bad': {str(tmp_path / 'bad.fmu')!r} is not a readable FMU: ")


# --- names ------------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", [".y", "Ramp.", " ", "."])
def test_a_name_with_an_empty_half_is_refused(fmus, refused, name):
    assert refused("--fmu", fmus["Ramp"], "--time-event", name) == (
        f"--time-event {name!r}: allowed: INSTANCE.VAR, e.g. plant.Fc (or VAR where one instance has it)")


def test_a_bare_name_is_the_one_instance_that_has_it(fmus, simulate, refused, tmp_path):
    status, out, err = simulate("--fmu", fmus["Ramp"], "--fmu", fmus["Gain"], "--connect", "Ramp.y", "u",
                                "--start-values", "k", "3", "--stop-time", "0.1")
    assert status == 0, err
    assert "  final Gain.y = 0.3" in out.splitlines()
    (tmp_path / "out.csv").unlink()
    assert refused("--fmu", fmus["Ramp"], "--fmu", f"g={fmus['Gain']}", "--connect", "y", "g.u") == (
        "--connect source 'y' is ambiguous: Ramp.y or g.y; write INSTANCE.VAR")
    assert refused("--fmu", fmus["Ramp"], "--fmu", fmus["Gain"], "--connect", "Ramp.y", "uu") == (
        "--connect target 'uu': no instance has an input or tunable parameter of that name "
        "(close: Gain.u); write INSTANCE.VAR, instances: Ramp, Gain")
    assert refused("--fmu", fmus["Ramp"], "--fmu", fmus["Gain"], "--connect", "Ramp.y", "zeta") == (
        "--connect target 'zeta': no instance has an input or tunable parameter of that name; write "
        "INSTANCE.VAR, instances: Ramp, Gain")
    assert refused("--fmu", fmus["Ramp"], "--fmu", fmus["Gain"], "--connect", "Rmp.y", "Gain.u") == (
        "--connect source 'Rmp.y': no instance 'Rmp' (close: Ramp); instances: Ramp, Gain")


def test_a_start_value_must_name_a_settable_variable_of_an_instance(fmus, refused):
    assert refused("--fmu", fmus["Gain"], "--start-values", "Gain.y", "1") == (
        "start value Gain.y: Gain.y has causality output, variability continuous, and cannot be set; settable "
        "variables of 'Gain': k, u")
    assert refused("--fmu", fmus["Gain"], "--start-values", "Gain.kk", "1") == (
        "start value Gain.kk: no such variable (close: k), and cannot be set; settable variables of 'Gain': k, u")
    assert refused("--fmu", fmus["Gain"], "--start-values", "Gain.", "1") == (
        "--start-values 'Gain.': names must be INSTANCE.VAR with an instance of --fmu; instances: Gain")


# --- connections ------------------------------------------------------------------------------------------------

def test_a_connection_runs_from_an_output_to_an_input(fmus, refused):
    ramp_gain = ["--fmu", fmus["Ramp"], "--fmu", fmus["Gain"]]
    assert refused(*ramp_gain, "--connect", "Gain.u", "Gain.u") == (
        "--connect source 'Gain.u': it is causality input, variability continuous; output variables of 'Gain': y")
    assert refused(*ramp_gain, "--connect", "Ramp.y", "Gain.k") == (
        "--connect target 'Gain.k': it is causality parameter, variability fixed, which can be set only before the "
        "run (give it with --start-values); inputs and tunable parameters of 'Gain': u")
    assert refused(*ramp_gain, "--connect", "Ramp.y", "Ramp.u") == (
        "--connect target 'Ramp.u': no such variable; input or parameter variables of 'Ramp': none")


# --- events -----------------------------------------------------------------------------------------------------

def test_an_event_spec_has_a_direction_and_a_finite_level(fmus, refused):
    ball = ["--fmu", f"ball={fmus['BouncingBall']}"]
    assert refused(*ball, "--event", "ball.h:up") == (
        "--event 'ball.h:up': direction 'up'; allowed: rising, falling (none: both), as in "
        "INSTANCE.VAR[:rising|falling][@LEVEL]")
    assert refused(*ball, "--event", "ball.h@high") == (
        "--event 'ball.h@high': level 'high' is not a number; allowed: INSTANCE.VAR[:rising|falling][@LEVEL]")
    assert refused(*ball, "--event", "ball.h@inf") == (
        "--event 'ball.h@inf': level 'inf' must be finite; allowed: INSTANCE.VAR[:rising|falling][@LEVEL]")


def test_an_event_indicator_is_a_scalar_output_of_a_type_that_crosses(fmus, refused):
    types = ["--fmu", f"a={fmus['AllTypes']}"]
    assert refused(*types, "--event", "a.s_out") == (
        "--event 'a.s_out': it is a String; allowed: Real, Integer, Enumeration, Boolean outputs (FMI 3.0: Float64, "
        "Float32, the integer types, Enumeration, Boolean), scalars")
    assert refused(*types, "--time-event", "a.i_out") == (
        "--time-event 'a.i_out': it is an Integer; allowed: Real outputs (FMI 3.0: Float64, Float32), scalars")
    assert refused(*types, "--event-hint", "a.b_out") == (
        "--event-hint 'a.b_out': it is a Boolean; allowed: Real outputs (FMI 3.0: Float64, Float32), scalars")
    assert refused(*types, "--event", "a.r_in") == (
        "--event 'a.r_in': it is causality input, variability continuous; output variables of 'a': b_out, e_out, "
        "i_out, r_out, s_out")


# --- interfaces -------------------------------------------------------------------------------------------------

def test_model_exchange_is_asked_of_instances_that_have_it(fmus, refused):
    gain = ["--fmu", fmus["Gain"]]
    assert refused(*gain, "--model-exchange", "Gian") == "--model-exchange Gian: no instance 'Gian'; instances: Gain"
    assert refused(*gain, "--model-exchange", "Gain", "--model-exchange", "Gain") == (
        "--model-exchange Gain: given twice; allowed: each instance once")
    assert refused(*gain, "--model-exchange", "Gain") == (
        f"--model-exchange Gain: {fmus['Gain'].name} has no ModelExchange interface; it has: CoSimulation")

"""Connections are checked before a run (``harness.cosim.connections``): one source per input, matching types
(or an exact conversion asked for), the same unit at both ends; on literal variable descriptions, through the
master's Python API and through the command line (exit 2, the pair named)."""

from __future__ import annotations

import os
import subprocess
import sys
import warnings
from pathlib import Path
from types import SimpleNamespace

import pytest

from harness.cosim.connections import (
    ConnectionCheckError,
    ConvertingConnection,
    UnitMismatchWarning,
    check_connections,
    connection_problems,
    same_unit,
    type_problem,
    unit_of,
)
from harness.cosim.master import Connection, Instance, Master, System

ROOT = Path(__file__).resolve().parents[2]


def var(kind: str, unit: str | None = None, declared_unit: str | None = None):
    return SimpleNamespace(type=kind, unit=unit,
                           declaredType=SimpleNamespace(unit=declared_unit) if declared_unit else None)


def base(**exponents):
    return SimpleNamespace(baseUnit=SimpleNamespace(**{"factor": 1.0, "offset": 0.0, **exponents}))


VARIABLES = {
    "a": {"x": var("Real", "m"), "f": var("Real", "N"), "i": var("Integer"), "b": var("Boolean"),
          "s": var("String"), "e": var("Enumeration"), "free": var("Real")},
    "b": {"u": var("Real", declared_unit="m"), "w": var("Real", "N"), "i": var("Integer"), "b": var("Boolean"),
          "s": var("String"), "free": var("Real")},
}


def test_two_sources_into_one_input_are_refused_naming_both():
    errors, _ = connection_problems([Connection("a.x", "b.u"), Connection("a.free", "b.u")], VARIABLES)
    assert errors == ["b.u has two sources, a.x and a.free: an input takes one connection (the last set would win)"]


@pytest.mark.parametrize(("source", "target"), [("a.s", "b.free"), ("a.free", "b.s"), ("a.free", "b.b"),
                                                 ("a.free", "b.i"), ("a.i", "b.b"), ("a.b", "b.s")])
def test_types_that_do_not_convert_exactly_are_refused(source, target):
    errors, _ = connection_problems([Connection(source, target)], VARIABLES)
    assert len(errors) == 1 and errors[0].startswith(f"connection {source} -> {target}: types differ")
    assert "no conversion is exact" in errors[0]
    # asking for a conversion does not make it exact
    assert connection_problems([ConvertingConnection(source, target)], VARIABLES)[0] == errors


@pytest.mark.parametrize(("source", "target"), [("a.i", "b.free"), ("a.b", "b.free"), ("a.b", "b.i"),
                                                 ("a.e", "b.i"), ("a.e", "b.free")])
def test_exact_conversions_run_only_when_asked_for(source, target):
    errors, _ = connection_problems([Connection(source, target)], VARIABLES)
    assert len(errors) == 1 and "ask for it with --convert SRC DST" in errors[0]
    assert connection_problems([ConvertingConnection(source, target)], VARIABLES) == ([], [])


def test_same_types_pass():
    links = [Connection(f"a.{n}", f"b.{n}") for n in ("i", "b", "s", "free")]
    assert connection_problems(links, VARIABLES) == ([], [])
    assert type_problem("Real", "Real", False) is None


def test_units_from_the_variable_or_its_declared_type():
    assert unit_of(VARIABLES["b"]["u"]) == "m" and unit_of(VARIABLES["a"]["x"]) == "m"
    assert unit_of(VARIABLES["a"]["free"]) is None and unit_of(VARIABLES["a"]["i"]) is None


def test_a_unit_mismatch_names_both_units_and_is_an_error_unless_allowed():
    links = [Connection("a.x", "b.w")]
    _, mismatches = connection_problems(links, VARIABLES)
    assert mismatches == ["connection a.x -> b.w: units differ, a.x is in m and b.w in N (nothing is converted)"]
    with pytest.raises(ConnectionCheckError, match=r"a.x is in m and b.w in N .*--allow-unit-mismatch"):
        check_connections(links, VARIABLES)
    assert check_connections(links, VARIABLES, allow_unit_mismatch=True) == mismatches
    # a unit on one end only, or the same unit by its declared type: nothing to say
    assert check_connections([Connection("a.x", "b.u"), Connection("a.x", "b.free"), Connection("a.free", "b.w")],
                             VARIABLES) == []


def test_two_names_of_one_unit_agree_by_their_definitions():
    newton = base(kg=1, m=1, s=-2)
    assert same_unit("N", "kg.m/s2", {"N": newton}, {"kg.m/s2": newton})
    assert not same_unit("m", "mm", {"m": base(m=1)}, {"mm": base(m=1, factor=0.001)})
    assert not same_unit("m", "ft")  # no definitions: only the same name is the same unit
    variables = {"a": {"y": var("Real", "N")}, "b": {"u": var("Real", "kg.m/s2")}}
    definitions = {"a": {"N": newton}, "b": {"kg.m/s2": newton}}
    assert check_connections([Connection("a.y", "b.u")], variables, definitions) == []


@pytest.mark.parametrize(("source", "target", "exact"), [
    ("Float32", "Float64", True), ("Float32", "Real", True), ("Float64", "Float32", False), ("Real", "Float32", False),
    ("Int32", "Float64", True), ("UInt32", "Float64", True), ("Int64", "Float64", False), ("UInt64", "Real", False),
    ("Int16", "Float32", True), ("UInt16", "Float32", True), ("Int32", "Float32", False), ("Integer", "Float32", False),
    ("Int8", "Int16", True), ("UInt8", "Int16", True), ("UInt32", "Int64", True), ("Int32", "Int64", True),
    ("Int32", "UInt32", False), ("UInt8", "Int8", False), ("Int8", "UInt64", False), ("Int64", "Int32", False),
    ("Enumeration", "Int32", True), ("Enumeration", "Int64", True), ("Enumeration", "Int16", False),
    ("Boolean", "Float32", True), ("Boolean", "UInt8", True), ("Float64", "Boolean", False),
])
def test_exact_conversions_between_fmi3_types(source, target, exact):
    """A double holds every integer up to 2**53, a float up to 2**24; a wider integer type every value of a
    narrower one of the same signedness (or an unsigned one of half its width)."""
    variables = {"a": {"y": var(source)}, "b": {"u": var(target)}}
    errors, _ = connection_problems([ConvertingConnection("a.y", "b.u")], variables)
    assert errors == ([] if exact else [f"connection a.y -> b.u: types differ ({source} into {target}) and no "
                                        "conversion is exact (exact ones: an integer into a real or a wider integer "
                                        "that holds every value, a Float32 into a Float64, a Boolean into a "
                                        "number)"])


def test_a_converting_connection_is_a_value_as_a_connection_is():
    """Equal when it names the same ends, hashable (a set of connections, a dict keyed by them), immutable."""
    from dataclasses import FrozenInstanceError

    link = ConvertingConnection("a.i", "b.free")
    assert link == ConvertingConnection("a.i", "b.free") and len({link, ConvertingConnection("a.i", "b.free")}) == 1
    with pytest.raises(FrozenInstanceError):
        link.target = "b.w"


def test_every_connection_is_checked_and_the_first_problem_raised():
    links = [Connection("a.x", "b.u"), Connection("a.free", "b.u"),  # two sources
             Connection("a.nothing", "b.b"), Connection("a.x", "b.nothing"),  # names left to the checks of names
             Connection("a.s", "b.free"),  # a String into a Real
             Connection("a.b", "b.i"),  # exact, not asked for
             Connection("a.x", "b.w")]  # m into N
    errors, mismatches = connection_problems(links, VARIABLES)
    assert [error.split(":")[0] for error in errors] == ["b.u has two sources, a.x and a.free",
                                                         "connection a.s -> b.free", "connection a.b -> b.i"]
    assert mismatches == ["connection a.x -> b.w: units differ, a.x is in m and b.w in N (nothing is converted)"]
    with pytest.raises(ConnectionCheckError) as raised:
        check_connections(links, VARIABLES, allow_unit_mismatch=True)
    assert str(raised.value) == errors[0]


def test_only_real_variables_have_units_to_compare():
    variables = {"a": {"n": SimpleNamespace(type="Integer", unit="m", declaredType=None)},
                 "b": {"n": SimpleNamespace(type="Integer", unit="s", declaredType=None)}}
    assert unit_of(variables["a"]["n"]) is None and unit_of(None) is None
    assert connection_problems([Connection("a.n", "b.n")], variables) == ([], [])


def test_an_exponent_a_base_unit_leaves_out_is_zero():
    assert same_unit("m", "metre", {"m": base(m=1)}, {"metre": base(m=1, kg=0, s=0)})


def test_the_set_up_check_compares_units_by_the_fmus_unit_definitions():
    """``check_instances``, the master's check at set-up: units of two names with one definition agree, a
    mismatch is a warning (the Python API has no flag for it), an error only where warnings are made errors."""
    from harness.cosim.connections import check_instances

    newton = base(kg=1, m=1, s=-2)
    instances = {"a": SimpleNamespace(variables={"y": var("Real", "N")},
                                      description=SimpleNamespace(unitDefinitions=[SimpleNamespace(name="N",
                                                                                                   **vars(newton))])),
                 "b": SimpleNamespace(variables={"u": var("Real", "kg.m/s2"), "w": var("Real", "m")},
                                      description=SimpleNamespace(unitDefinitions=[
                                          SimpleNamespace(name="kg.m/s2", **vars(newton))])),
                 "c": SimpleNamespace(variables={"u": var("Real", "N")}, description=SimpleNamespace())}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_instances([Connection("a.y", "b.u"), Connection("a.y", "c.u")], instances)  # nothing to say
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_instances([Connection("a.y", "b.w")], instances)
    assert [(w.category, str(w.message)) for w in caught] == [
        (UnitMismatchWarning, "connection a.y -> b.w: units differ, a.y is in N and b.w in m (nothing is converted)")]


# --- through the master and the command line, on the C test FMUs and the project's FMUs --------------------

def test_the_master_refuses_a_string_into_a_real_before_the_run(c_fmus):
    """On main this died in the first exchange with a raw ``ValueError: could not convert string to float``."""
    system = System([Instance("a", c_fmus["AllTypes"]), Instance("b", c_fmus["AllTypes"])],
                    [Connection("a.s_out", "b.r_in")])
    with pytest.raises(ConnectionCheckError, match=r"a.s_out -> b.r_in: types differ \(String into Real\)"):
        Master(system).simulate(0.0, 0.1)


def test_the_master_converts_an_integer_into_a_real_only_when_asked(c_fmus):
    instances = [Instance("a", c_fmus["AllTypes"], {"i_in": 7}), Instance("b", c_fmus["AllTypes"])]
    with pytest.raises(ConnectionCheckError, match="--convert"):
        Master(System(instances, [Connection("a.i_out", "b.r_in")])).simulate(0.0, 0.05)
    result = Master(System(instances, [ConvertingConnection("a.i_out", "b.r_in")])).simulate(0.0, 0.05)
    assert result["b.r_out"][-1] == 7.0  # (AllTypes passes its inputs on in its next step)


def test_the_master_refuses_two_sources_and_warns_of_units(c_fmus):
    from harness.scenario import CONTROLLER_FMU, PLANT_FMU

    ramps = [Instance("r1", c_fmus["Ramp"]), Instance("r2", c_fmus["Ramp"]), Instance("g", c_fmus["Gain"])]
    with pytest.raises(ConnectionCheckError, match="g.u has two sources, r1.y and r2.y"):
        Master(System(ramps, [Connection("r1.y", "g.u"), Connection("r2.y", "g.u")])).simulate(0.0, 0.05)
    mixed = System([Instance("plant", PLANT_FMU), Instance("controller", CONTROLLER_FMU)],
                   [Connection("plant.x1", "controller.Fc")])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        Master(mixed).simulate(0.0, 0.02)
    assert [str(w.message) for w in caught if w.category is UnitMismatchWarning] == [
        "connection plant.x1 -> controller.Fc: units differ, plant.x1 is in m and controller.Fc in N "
        "(nothing is converted)"]
    # the warning names the line that called simulate (it named a line of master.py)
    assert [Path(w.filename).name for w in caught if w.category is UnitMismatchWarning] == [Path(__file__).name]


def run_cli(*args, cwd):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "harness.cosim", "simulate", *args], cwd=cwd, capture_output=True,
                          text=True, env=env)


def test_the_command_line_names_the_offending_pair_and_exits_2(c_fmus, tmp_path):
    from harness.scenario import CONTROLLER_FMU, PLANT_FMU

    two = ["--fmu", f"a={c_fmus['AllTypes']}", "--fmu", f"b={c_fmus['AllTypes']}"]
    cases = [([*two, "--connect", "a.s_out", "b.r_in"], "a.s_out -> b.r_in: types differ (String into Real)"),
             ([*two, "--connect", "a.r_out", "b.s_in"], "a.r_out -> b.s_in: types differ (Real into String)"),
             ([*two, "--connect", "a.r_out", "b.b_in"], "a.r_out -> b.b_in: types differ (Real into Boolean)"),
             ([*two, "--connect", "a.i_out", "b.r_in"], "ask for it with --convert SRC DST"),
             ([*two, "--connect", "a.r_out", "b.r_in", "--connect", "b.r_out", "b.r_in"],
              "b.r_in has two sources, a.r_out and b.r_out"),
             (["--fmu", f"plant={PLANT_FMU}", "--fmu", f"controller={CONTROLLER_FMU}", "--connect", "plant.x1",
               "controller.Fc"], "plant.x1 is in m and controller.Fc in N")]
    for args, needle in cases:
        done = run_cli(*args, "--output", str(tmp_path / "x.csv"), cwd=tmp_path)
        assert done.returncode == 2, done.stderr
        assert needle in done.stderr.splitlines()[-1], done.stderr
        assert not (tmp_path / "x.csv").exists()
    allowed = run_cli("--fmu", f"plant={PLANT_FMU}", "--fmu", f"controller={CONTROLLER_FMU}", "--connect", "plant.x1",
                      "controller.Fc", "--allow-unit-mismatch", "--stop-time", "0.02", "--no-plot", "--output",
                      str(tmp_path / "x.csv"), cwd=tmp_path)
    assert allowed.returncode == 0, allowed.stderr
    assert allowed.stderr.splitlines() == ["warning: connection plant.x1 -> controller.Fc: units differ, plant.x1 is "
                                           "in m and controller.Fc in N (nothing is converted)"]
    converted = run_cli(*two, "--convert", "a.i_out", "b.r_in", "--start-values", "a.i_in", "3", "--stop-time", "0.02",
                        "--no-plot", "--output", str(tmp_path / "c.csv"), cwd=tmp_path)
    assert converted.returncode == 0, converted.stderr
    assert "  final b.r_out = 3" in converted.stdout.splitlines()

"""The pieces every command line is made of (``harness.cosim.cli_util``), at the edges of what they accept: the
values taken and the one-line errors given for those refused, as a user of ``--start-values``, ``--step-size``,
``--timeout``, ``--vary-rel`` ... sees them."""

from __future__ import annotations

import argparse

import pytest

from harness.cosim.cli_util import (
    CommandParser,
    Once,
    VersionAction,
    accept_negative_values,
    check_run_length,
    finite_float,
    parse_relative,
    parse_start_values,
    plain,
    plural,
    positive_float,
    positive_int,
    timeout_seconds,
)
from harness.cosim.results_io import project_version


def refused(parse, *args, **kwargs) -> str:
    with pytest.raises(argparse.ArgumentTypeError) as error:
        parse(*args, **kwargs)
    return str(error.value)


# --- --start-values ----------------------------------------------------------------------------------------------

def test_start_values_are_numbers_by_name():
    assert parse_start_values(None) == {}
    assert parse_start_values(["m", "1", "k", "-2.5e3"]) == {"m": 1.0, "k": -2500.0}
    assert parse_start_values(["m", "1"], {"m": "mass"}) == {"m": 1.0}


def test_a_start_value_without_its_value_is_named():
    assert refused(parse_start_values, ["m", "1", "k"]) == "--start-values takes NAME VALUE pairs; 'k' has no value"


def test_a_start_value_given_twice_names_both_values():
    assert refused(parse_start_values, ["m", "1", "m", "2"]) == (
        "start value m is given twice (1 and 2); give each once")


@pytest.mark.parametrize("text", ["abc", "1,5", ""])
def test_a_start_value_that_is_not_a_number_is_refused_unless_texts_are_allowed(text):
    assert refused(parse_start_values, ["m", text]) == f"start value m={text!r} is not a number"
    assert refused(parse_start_values, ["m", text], booleans=True) == f"start value m={text!r} is not a number"
    assert parse_start_values(["s", text, "m", "2"], texts=True) == {"s": text, "m": 2.0}


@pytest.mark.parametrize("text", ["inf", "-inf", "nan", "1e999"])
def test_a_start_value_must_be_finite(text):
    assert refused(parse_start_values, ["m", text]) == f"start value m={text!r} must be finite"
    assert refused(parse_start_values, ["m", text], texts=True) == f"start value m={text!r} must be finite"


def test_true_and_false_are_booleans_only_where_asked():
    assert parse_start_values(["a", "TRUE", "b", "false"], booleans=True) == {"a": True, "b": False}
    assert parse_start_values(["a", "true"], texts=True) == {"a": "true"}
    assert "is not a number" in refused(parse_start_values, ["a", "true"])


def test_an_unknown_start_value_lists_the_allowed_names_and_the_close_ones():
    allowed = {name: "" for name in ("k1", "k2", "k3", "k4", "m")}
    assert refused(parse_start_values, ["k", "1"], allowed) == (
        "unknown start value 'k' (close: k4, k3, k2); allowed names: k1, k2, k3, k4, m")
    assert refused(parse_start_values, ["zeta", "1"], allowed) == (
        "unknown start value 'zeta'; allowed names: k1, k2, k3, k4, m")


# --- numbers of the options --------------------------------------------------------------------------------------

def test_a_positive_number_is_above_zero_and_finite():
    assert positive_float("1e-300") == 1e-300 and positive_float("2") == 2.0
    assert refused(positive_float, "0") == "'0': must be a finite number > 0"
    assert refused(positive_float, "-1e-300") == "'-1e-300': must be a finite number > 0"
    assert refused(positive_float, "inf") == "'inf': must be a finite number > 0"
    assert refused(positive_float, "nan") == "'nan': must be a finite number > 0"
    assert refused(positive_float, "one") == "'one' is not a number"


def test_a_timeout_is_above_zero_and_at_most_1e9_seconds():
    assert timeout_seconds("1e9") == 1e9 and timeout_seconds("0.001") == 0.001
    for text in ("1000000001", "0", "-5", "inf", "nan"):
        assert refused(timeout_seconds, text) == f"{text!r}: must be a number of seconds > 0 and at most 1e+09"


def test_a_finite_number_may_be_negative_or_zero():
    assert finite_float("-3") == -3.0 and finite_float("0") == 0.0
    assert refused(finite_float, "-inf") == "'-inf': must be a finite number"


def test_a_count_is_a_whole_number_from_1():
    assert positive_int("1") == 1 and positive_int("40") == 40
    assert refused(positive_int, "0") == "'0': must be >= 1"
    assert refused(positive_int, "1.5") == "'1.5' is not a whole number"


def test_plurals():
    assert [plural(n, "impact") for n in (0, 1, 2)] == ["0 impacts", "1 impact", "2 impacts"]
    assert plural(1, "this", "these") == "1 this" and plural(3, "this", "these") == "3 these"


# --- relative values (--vary-rel, --uncertainty) ------------------------------------------------------------------

@pytest.mark.parametrize(("text", "fraction"), [
    ("5%", 0.05), ("+2.5 %", 0.025), ("-2.5%", -0.025), (" 0.05 ", 0.05), (".5", 0.5), ("1", 1.0), ("-1", -1.0),
    ("1e-2", 0.01), ("150%", 1.5), ("5e1%", 0.5)])
def test_a_relative_value_is_a_percentage_or_a_fraction(text, fraction):
    assert parse_relative(text, "--vary-rel") == pytest.approx(fraction, rel=1e-15)


def test_a_bare_number_beyond_one_is_taken_for_a_percentage_without_its_sign():
    assert refused(parse_relative, "1.01", "--vary-rel") == (
        "--vary-rel: '1.01' as a fraction is +101 %; write 1.01% for 1.01 percent, or a fraction like 0.0101")
    assert refused(parse_relative, "-5", "--uncertainty") == (
        "--uncertainty: '-5' as a fraction is -500 %; write -5% for -5 percent, or a fraction like -0.05")


@pytest.mark.parametrize("text", ["abc", "5%%", "", "5 percent", "%"])
def test_what_is_not_a_relative_value_says_what_is(text):
    assert refused(parse_relative, text, "--vary-rel") == (
        f"--vary-rel: {text!r} is not a relative value; allowed: a percentage like 5% or -2.5%, or a fraction like "
        "0.05")


# --- the parser's behaviour -------------------------------------------------------------------------------------

def a_parser() -> CommandParser:
    parser = CommandParser(prog="tool")
    parser.add_argument("--step-size", "--output-interval", dest="step", type=float, action=Once)
    parser.add_argument("--pair", nargs=2, action=Once)
    parser.add_argument("--level", type=float)
    parser.add_argument("--version", action=VersionAction)
    return parser


def usage_error(parser, argv, capsys) -> list[str]:
    with pytest.raises(SystemExit) as stop:
        parser.parse_args(argv)
    assert stop.value.code == 2
    return capsys.readouterr().err.splitlines()


def test_a_usage_error_is_one_line_after_one_line_of_usage(capsys):
    assert usage_error(a_parser(), ["--bogus"], capsys) == [
        "usage: tool [OPTION ...]; all options: tool --help", "tool: error: unrecognized arguments: --bogus"]


def test_an_option_given_twice_under_any_of_its_names_is_refused(capsys):
    assert a_parser().parse_args(["--output-interval", "0.5"]).step == 0.5
    assert usage_error(a_parser(), ["--step-size", "0.01", "--output-interval", "0.001"], capsys)[-1] == (
        "tool: error: --output-interval 0.001: already given as --step-size 0.01; give it once")
    assert usage_error(a_parser(), ["--pair", "a", "b", "--pair", "c", "d"], capsys)[-1] == (
        "tool: error: --pair c d: already given as --pair a b; give it once")


def test_values_that_start_with_a_minus_and_a_digit_are_values(capsys):
    parser = a_parser()
    accept_negative_values(parser)
    assert parser.parse_args(["--level", "-1e-3"]).level == -1e-3
    assert parser.parse_args(["--level", "-.5"]).level == -0.5
    assert parser.parse_args(["--pair", "-5%:+5%:11", "-1"]).pair == ["-5%:+5%:11", "-1"]
    assert usage_error(a_parser(), ["--pair", "-5%:+5%:11", "x"], capsys)[-1] == (
        "tool: error: argument --pair: expected 2 arguments")  # argparse alone takes it for an option


def test_version_prints_the_projects_version_and_exits_0(capsys):
    with pytest.raises(SystemExit) as stop:
        a_parser().parse_args(["--version"])
    assert stop.value.code == 0
    assert capsys.readouterr().out == f"harness {project_version()}\n"


def test_help_texts_lose_the_literal_quotes():
    assert plain("run ``python -m harness`` now") == "run python -m harness now"
    assert plain(None) is None and plain("") == ""


# --- the length of a run ----------------------------------------------------------------------------------------

def test_a_run_must_be_longer_than_the_masters_resolution():
    check_run_length(0.0, 1.5e-12)  # 1e-12 absolute below a stop time of 1 s
    check_run_length(1.0 - 2e-12, 1.0)
    check_run_length(-5.0, -4.0)
    with pytest.raises(ValueError) as error:
        check_run_length(0.0, 1e-12)
    assert str(error.value) == (
        "--stop-time 1e-12 is less than 1e-12 s after --start-time 0.0: the master takes no step in so short a run; "
        "allowed: a stop time more than 1e-12 s after the start")
    with pytest.raises(ValueError, match="less than 1e-12 s after"):
        check_run_length(1.0, 1.0 - 1e-9)  # before the start
    with pytest.raises(ValueError, match="less than 1e-09 s after --start-time 1000.0"):
        check_run_length(1000.0, 1000.0 + 5e-10)  # relative to the stop time
    with pytest.raises(ValueError, match="less than 1e-09 s after --start-time -1000.0"):
        check_run_length(-1000.0 - 5e-10, -1000.0)  # its size, whatever its sign

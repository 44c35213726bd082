"""Small helpers shared by the command-line tools (``python -m harness.cosim``, ``python -m harness``)."""

from __future__ import annotations

import argparse
import math
import re


def parse_start_values(tokens: list[str] | None, allowed: dict[str, str] | None = None,
                       booleans: bool = False, texts: bool = False) -> dict[str, float]:
    """Turn ``["m", "1", "k", "100"]`` into ``{"m": 1.0, "k": 100.0}``.

    ``allowed`` maps the accepted names to a short description; an unknown name, a missing value or a
    value that is not a finite number raises ``argparse.ArgumentTypeError`` naming it.  With ``booleans``
    the words ``true`` and ``false`` are accepted too (as True and False); with ``texts`` a value that is not a
    number is kept as its text (for a String variable; the master refuses it for any other).
    """
    tokens = tokens or []
    if len(tokens) % 2:
        raise argparse.ArgumentTypeError(
            f"--start-values takes NAME VALUE pairs; {tokens[-1]!r} has no value"
        )
    values: dict[str, float] = {}
    for name, text in zip(tokens[::2], tokens[1::2]):
        if allowed is not None and name not in allowed:
            known = ", ".join(sorted(allowed))
            raise argparse.ArgumentTypeError(f"unknown start value {name!r}; allowed names: {known}")
        if booleans and text.lower() in ("true", "false"):
            values[name] = text.lower() == "true"
            continue
        try:
            value = float(text)
        except ValueError:
            if texts:
                values[name] = text
                continue
            raise argparse.ArgumentTypeError(
                f"start value {name}={text!r} is not a number"
            ) from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"start value {name}={text!r} must be finite")
        values[name] = value
    return values


class VersionAction(argparse.Action):
    """``--version``: print the project's version (looked up only when asked) and exit."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS, help=None):
        super().__init__(option_strings, dest=dest, default=default, nargs=0,
                         help=help or "print the project's version and exit")

    def __call__(self, parser, namespace, values, option_string=None):
        from harness.cosim.results_io import project_version

        print(f"harness {project_version() or 'unknown'}")
        parser.exit()


def number_type(kind: type, allowed, requirement: str):
    """An argparse type: ``kind(text)`` for which ``allowed(value)`` holds, else an error naming the text and
    ``requirement``."""
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{text!r} is not a {'whole number' if kind is int else 'number'}") from None
        if not allowed(value):
            raise argparse.ArgumentTypeError(f"{text!r}: must be {requirement}")
        return value

    return parse


positive_float = number_type(float, lambda value: math.isfinite(value) and value > 0, "a finite number > 0")
MAX_TIMEOUT = 1e9  # s (about 31 years); Python's timers take at most threading.TIMEOUT_MAX (about 9.2e9 s)
timeout_seconds = number_type(float, lambda value: math.isfinite(value) and 0 < value <= MAX_TIMEOUT,
                              f"a number of seconds > 0 and at most {MAX_TIMEOUT:g}")
finite_float = number_type(float, math.isfinite, "a finite number")
positive_int = number_type(int, lambda value: value >= 1, ">= 1")


def accept_negative_values(parser: argparse.ArgumentParser) -> None:
    """Take any word that starts with "-" and a digit (``-1e-3``, ``-5%:+5%:11``) as a value, not an option
    (argparse does so for plain negative numbers such as ``-1`` and ``-0.5`` only)."""
    parser._negative_number_matcher = re.compile(r"^-\.?\d")


def check_run_length(start_time: float, stop_time: float) -> None:
    """``ValueError`` for a run too short for the master to take a step: it stops within 1e-12 of the stop time
    (relative to it, absolute below 1 s), so a shorter run would take none and look like a success."""
    resolution = 1e-12 * max(1.0, abs(stop_time))
    if not stop_time - start_time > resolution:
        raise ValueError(f"--stop-time {stop_time!r} is less than {resolution:g} s after --start-time "
                         f"{start_time!r}: the master takes no step in so short a run; allowed: a stop time more "
                         f"than {resolution:g} s after the start")


def plain(docstring: str | None) -> str | None:
    """A docstring as --help text: without the reStructuredText ``literal`` quotes."""
    return docstring.replace("``", "") if docstring else docstring

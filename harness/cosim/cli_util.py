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
    given: dict[str, str] = {}
    for name, text in zip(tokens[::2], tokens[1::2]):
        if allowed is not None and name not in allowed:
            import difflib

            known = ", ".join(sorted(allowed))
            close = difflib.get_close_matches(name, list(allowed), n=3, cutoff=0.6)
            hint = f" (close: {', '.join(close)})" if close else ""
            raise argparse.ArgumentTypeError(f"unknown start value {name!r}{hint}; allowed names: {known}")
        if name in given:
            raise argparse.ArgumentTypeError(f"start value {name} is given twice ({given[name]} and {text}); "
                                             "give each once")
        given[name] = text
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


def plural(count: int, word: str, many: str | None = None) -> str:
    """``1 impact``, ``2 impacts`` (``many``: the plural where it is not ``word + "s"``)."""
    return f"{count} {word if count == 1 else (many or word + 's')}"


_RELATIVE = re.compile(r"\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(%?)\s*")


def parse_relative(text: str, what: str) -> float:
    """A relative change or half-width as a fraction: ``5%``, ``+2.5 %`` or ``0.05`` (a fraction).  A bare
    number beyond [-1, 1] is refused as most likely a percentage without its sign (``5`` would be +500 %)."""
    found = _RELATIVE.fullmatch(text)
    if found is None:
        raise argparse.ArgumentTypeError(f"{what}: {text!r} is not a relative value; allowed: a percentage like "
                                         "5% or -2.5%, or a fraction like 0.05")
    value = float(found.group(1))
    if found.group(2):
        return value / 100.0
    if abs(value) > 1.0:
        raise argparse.ArgumentTypeError(f"{what}: {text!r} as a fraction is {100 * value:+g} %; write {text}% for "
                                         f"{text} percent, or a fraction like {value / 100:g}")
    return value


class Once(argparse.Action):
    """An option that takes one value and may be given once: giving it again, under any of its names (e.g.
    ``--output-interval`` after ``--step-size``), is a usage error naming both, instead of keeping the last."""

    def __call__(self, parser, namespace, values, option_string=None):
        given = namespace.__dict__.setdefault("_given_once", {})
        shown = " ".join(map(str, values)) if isinstance(values, list) else str(values)
        if self.dest in given:
            parser.error(f"{option_string} {shown}: already given as {given[self.dest]}; give it once")
        given[self.dest] = f"{option_string} {shown}"
        setattr(namespace, self.dest, values)


class CommandParser(argparse.ArgumentParser):
    """Usage errors as git gives them: one line of usage that points to --help, then the error (argparse's own
    prints the whole synopsis, some twenty lines, before the one line that says what is wrong)."""

    def error(self, message: str):
        self.exit(2, f"usage: {self.prog} [OPTION ...]; all options: {self.prog} --help\n"
                     f"{self.prog}: error: {message}\n")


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

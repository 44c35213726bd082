"""python -m harness COMMAND: the project's command line."""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from harness.cosim.cli_util import CommandParser, VersionAction, plain

# Each command's module is imported only when that command runs (``simulate`` needs neither matplotlib nor
# the reference solutions); the one-line help is for the list of commands.
COMMANDS = {
    "simulate": ("harness.simulate_cli", "co-simulate FMUs (by default the plant and the controller), locating "
                                         "state and time events"),
    "design": ("harness.design", "offline design of the four bang-bang strategies (the paper's Table 1)"),
    "references": ("harness.reference", "regenerate the independent reference traces (tests/reference/)"),
    "figures": ("harness.figures", "write the paper's Figs. 2-6 (PNG) and Table 1 (Markdown)"),
    "bench": ("harness.bench", "work-precision benchmark of the masters"),
    "sweep": ("harness.sweep_cli", "parameter sweeps and robustness maps over many co-simulations"),
    "exitcheck": ("harness.exitcheck", "count clean exits of processes that load the FMUs"),
    "memcheck": ("harness.memcheck", "many runs in one process: memory, memory maps and time per scenario"),
}


def build_parser(command: str | None = None) -> tuple[argparse.ArgumentParser, dict[str, argparse.ArgumentParser]]:
    """The parser and the sub-parser of each command; only ``command``'s is complete (None: every one)."""
    parser = CommandParser(prog="python -m harness", description=plain(__doc__))
    parser.add_argument("--version", action=VersionAction)
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (module, summary) in COMMANDS.items():
        if command is None or name == command:
            importlib.import_module(module).register_cli(commands)
        else:
            commands.add_parser(name, help=summary, add_help=False)
    for subparser in commands.choices.values():  # the commands' descriptions are their modules' docstrings
        subparser.description = plain(subparser.description)
    return parser, commands.choices


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    command = next((word for word in argv if not word.startswith("-")), None)
    parser, subparsers = build_parser(command if command in COMMANDS else "")
    args, unknown = parser.parse_known_args(argv)
    if unknown:
        subparsers[args.command].error(f"unrecognized arguments: {' '.join(unknown)}")
    try:  # the command's errors show the command's usage
        return int(args.func(args, subparsers[args.command]) or 0)
    except BrokenPipeError:  # the reader went away (``| head``): stop quietly, as a Unix tool does
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141


if __name__ == "__main__":
    try:
        status = main()
    except SystemExit as stop:  # argparse errors and --help
        status = stop.code if isinstance(stop.code, int) else (0 if stop.code is None else 1)
        if isinstance(stop.code, str):
            print(stop.code, file=sys.stderr)
    except KeyboardInterrupt:  # Ctrl-C outside a run (simulate handles it during one)
        print("interrupted", file=sys.stderr)
        status = 130
    sys.exit(status)

"""python -m harness.cosim simulate|sweep: co-simulate any system of FMI 2.0 Co-Simulation FMUs (--fmu/--connect
or --ssp) with the event-locating master, once or over many scenarios."""

from __future__ import annotations

import os
import sys

from harness.cosim import simulate_cli, sweep_cli
from harness.cosim.cli_util import CommandParser, VersionAction, plain


def main(argv: list[str] | None = None) -> int:
    parser = CommandParser(prog="python -m harness.cosim", description=__doc__)
    parser.add_argument("--version", action=VersionAction)
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    simulate_cli.register_cli(commands)
    sweep_cli.register_cli(commands)
    for subparser in commands.choices.values():
        subparser.description = plain(subparser.description)
    args, unknown = parser.parse_known_args(sys.argv[1:] if argv is None else argv)
    if unknown:  # the command's usage, not the top level's
        commands.choices[args.command].error(f"unrecognized arguments: {' '.join(unknown)}")
    try:
        return int(args.func(args, commands.choices[args.command]) or 0)
    except BrokenPipeError:  # the reader went away (``| head``): stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141


if __name__ == "__main__":
    sys.exit(main())

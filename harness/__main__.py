"""``python -m harness <command>``: the project's command line."""

from __future__ import annotations

import argparse
import sys

from harness import design, figures, reference, simulate_cli


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m harness", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    simulate_cli.register_cli(commands)
    design.register_cli(commands)
    reference.register_cli(commands)
    figures.register_cli(commands)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    return int(args.func(args, parser) or 0)


if __name__ == "__main__":
    sys.exit(main())

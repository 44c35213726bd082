"""``python -m harness <command>``: the project's command line."""

from __future__ import annotations

import argparse
import os
import sys

from harness import bench, design, figures, fmu_cache, memcheck, reference, simulate_cli


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m harness", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    simulate_cli.register_cli(commands)
    design.register_cli(commands)
    reference.register_cli(commands)
    figures.register_cli(commands)
    bench.register_cli(commands)
    memcheck.register_cli(commands)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    return int(args.func(args, parser) or 0)


def exit_without_finalization(code: int) -> None:
    """End the process without Python's interpreter finalization.

    With PythonFMU FMUs loaded, finalization sometimes corrupts the heap (glibc aborts, exit status 134,
    in about 1 of 12 runs measured here), after every result has been written. Every file is closed and
    both streams are flushed before this is called, so nothing is lost by skipping it.
    """
    sys.stdout.flush()
    sys.stderr.flush()
    fmu_cache.remove_folders()  # what atexit would have done
    os._exit(code)


if __name__ == "__main__":
    try:
        status = main()
    except SystemExit as stop:  # argparse errors and --help
        status = stop.code if isinstance(stop.code, int) else (0 if stop.code is None else 1)
        if isinstance(stop.code, str):
            print(stop.code, file=sys.stderr)
    exit_without_finalization(status)

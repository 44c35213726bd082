"""``--help`` shows the modules' docstrings as plain text, without reStructuredText's ``literal`` quotes."""

from __future__ import annotations

import subprocess
import sys

import pytest

import build_fmu
from harness.__main__ import COMMANDS, build_parser


@pytest.mark.parametrize("command", [None, *sorted(COMMANDS)])
def test_harness_help_has_no_double_backticks(command, capsys):
    parser, _ = build_parser(command)
    with pytest.raises(SystemExit) as exit_info:
        parser.parse_args([command, "--help"] if command else ["--help"])
    text = capsys.readouterr().out
    assert exit_info.value.code == 0 and "usage:" in text
    assert "``" not in text, text


def test_build_fmu_help_has_no_double_backticks():
    text = subprocess.run([sys.executable, str(build_fmu.ROOT / "build_fmu.py"), "--help"], capture_output=True,
                          text=True, timeout=60, cwd=build_fmu.ROOT).stdout
    assert "usage:" in text and "dist/ApproachAndTouch.ssp" in text and "``" not in text, text

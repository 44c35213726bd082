"""One vocabulary across ``simulate``, ``sweep`` and ``design``: qualified names everywhere (bare ones where
unambiguous), relative bounds as percentages or fractions everywhere, a setting given twice refused, close-name
hints everywhere, and every usage error one line of usage and one of the error (exit 2)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from harness.cosim.sweep import parse_vary_rel
from harness.design import parse_uncertainty

ROOT = Path(__file__).resolve().parent.parent


def run(*args, cwd, module="harness"):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", module, *args], cwd=cwd, capture_output=True, text=True, env=env,
                          timeout=300)


def usage_error(done, command: str) -> str:
    """The error line of a usage error: exit 2, one usage line pointing to --help, one error line."""
    assert done.returncode == 2, done.stderr
    lines = done.stderr.splitlines()
    assert len(lines) == 2, done.stderr
    assert lines[0] == f"usage: {command} [OPTION ...]; all options: {command} --help"
    assert lines[1].startswith(f"{command}: error: ")
    return lines[1]


def test_qualified_names_everywhere_and_bare_ones_where_one_instance_has_them(tmp_path):
    bare = run("simulate", "--start-values", "Qm", "12", "--no-plot", "--output", str(tmp_path / "a.csv"),
               "--stats-json", str(tmp_path / "a.json"), cwd=tmp_path)
    qualified = run("simulate", "--start-values", "controller.Qm", "12", "--no-plot", "--output",
                    str(tmp_path / "b.csv"), cwd=tmp_path)
    assert bare.returncode == qualified.returncode == 0, bare.stderr + qualified.stderr
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()
    assert '"controller.Qm": 12.0' in (tmp_path / "a.json").read_text().replace("\n", " ").replace("  ", " ")
    error = usage_error(run("simulate", "--start-values", "k", "120", cwd=tmp_path), "python -m harness simulate")
    assert error.endswith("--start-values 'k' is ambiguous: plant.k or controller.k; write INSTANCE.VAR")
    error = usage_error(run("sweep", "--vary", "k", "99,100", cwd=tmp_path), "python -m harness sweep")
    assert "'k' is ambiguous: plant.k or controller.k" in error
    qualified = run("design", "--start-values", "controller.k", "120", "controller.c", "3", cwd=tmp_path)
    bare = run("design", "--start-values", "k", "120", "c", "3", cwd=tmp_path)
    assert qualified.returncode == bare.returncode == 0 and qualified.stdout == bare.stdout
    assert "k = 120, c = 3" in bare.stdout


def test_relative_bounds_as_percentages_or_fractions_everywhere(tmp_path):
    assert parse_uncertainty("m=5%,k=0.05,plant.c=2.5 %") == {"m": 0.05, "k": 0.05, "c": 0.025}
    as_percent = parse_vary_rel("plant.k", "-0.1%:+0.1%:3", lambda name: 100.0)
    as_fraction = parse_vary_rel("plant.k", "-0.001:0.001:3", lambda name: 100.0)
    assert as_percent == as_fraction
    percent = run("design", "--uncertainty", "m=5%,k=5%,c=5%", "--max-delay", "0.003", cwd=tmp_path)
    fraction = run("design", "--uncertainty", "m=0.05,k=0.05,c=0.05", "--max-delay", "0.003", cwd=tmp_path)
    assert percent.returncode == fraction.returncode == 0 and percent.stdout == fraction.stdout
    error = usage_error(run("design", "--uncertainty", "k=5", cwd=tmp_path), "python -m harness design")
    assert "'5' as a fraction is +500 %; write 5% for 5 percent" in error


@pytest.mark.parametrize(("command", "args", "needle"), [
    ("design", ["--uncertainty", "k=0.05,k=0.1"], "k=0.05 and k=0.1 set k twice; give it once"),
    ("design", ["--max-delay", "0.001", "--max-delay", "0.002"], "--max-delay 0.002: already given as --max-delay"),
    ("simulate", ["--step-size", "0.01", "--output-interval", "0.001"],
     "--output-interval 0.001: already given as --step-size 0.01; give it once"),
    ("simulate", ["--stop-time", "1", "--stop-time", "2"], "--stop-time 2.0: already given as --stop-time 1.0"),
    ("simulate", ["--start-values", "plant.k", "100", "plant.k", "101"], "start value plant.k is given twice"),
    ("simulate", ["--start-values", "plant.k", "100", "--start-values", "plant.k", "101"],
     "start value plant.k is given twice"),
    ("sweep", ["--vary", "plant.k", "1,2", "--stop-time", "1", "--stop-time", "2"], "--stop-time 2.0: already given"),
])
def test_a_setting_given_twice_is_refused(tmp_path, command, args, needle):
    assert needle in usage_error(run(command, *args, cwd=tmp_path), f"python -m harness {command}")


@pytest.mark.parametrize(("command", "args", "needle"), [
    ("simulate", ["--start-values", "plant.kk", "1"], "plant.kk: no such variable (close: k)"),
    ("simulate", ["--start-values", "Qmm", "1"], "(close: controller.Qm)"),
    ("simulate", ["--output-variables", "plant.x22"], "(close: x2)"),
    ("simulate", ["--start-values", "plnt.k", "1"], "no instance 'plnt' (close: plant)"),
    ("sweep", ["--vary", "plant.kk", "1,2"], "(close: plant.k)"),
    ("design", ["--start-values", "kk", "1"], "(close: k)"),
])
def test_close_name_hints_everywhere(tmp_path, command, args, needle):
    assert needle in usage_error(run(command, *args, cwd=tmp_path), f"python -m harness {command}")


def test_the_engines_commands_give_the_same_short_usage_errors(tmp_path):
    for command in ("simulate", "sweep"):
        error = usage_error(run(command, "--bogus", cwd=tmp_path, module="harness.cosim"),
                            f"python -m harness.cosim {command}")
        assert error.endswith("unrecognized arguments: --bogus")

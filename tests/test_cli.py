"""``python -m harness simulate`` as a user runs it."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from harness.__main__ import main
from harness.scenario import CONTROLLER_FMU, PLANT_FMU


def run_cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "harness", *args], cwd=cwd, capture_output=True, text=True)


def test_simulate_writes_csv_stats_and_figure(tmp_path):
    out, stats, figure = tmp_path / "r.csv", tmp_path / "s.json", tmp_path / "f.png"
    done = main(["simulate", "--strategy", "4", "--output", str(out), "--stats-json", str(stats),
                 "--plot", str(figure)])
    assert done == 0
    data = np.genfromtxt(out, delimiter=",", names=True)
    assert data.dtype.names[0] == "time" and "plantimpacts" in data.dtype.names  # genfromtxt drops the dots
    assert data["plantimpacts"][-1] == 1
    summary = json.loads(stats.read_text())
    assert summary["counts"]["rollbacks"] == 1 and [e["kind"] for e in summary["events"]] == ["state"] + ["time"] * 3
    assert summary["schema_version"] == 1 and summary["complete"] and summary["final_values"]["plant.impacts"] == 1
    assert json.loads((tmp_path / "r.units.json").read_text())["units"]["plant.Fc"] == "N"
    assert figure.stat().st_size > 20_000 and figure.read_bytes()[:4] == b"\x89PNG"
    assert PLANT_FMU.exists() and CONTROLLER_FMU.exists()


@pytest.mark.parametrize(
    ("args", "needle"),
    [(["--step", "-0.1"], "-0.1"), (["--step", "0"], "must be a finite number > 0"),
     (["--stop-time", "0"], "--stop-time"), (["--strategy", "7"], "invalid choice"),
     (["--start-values", "plant.k"], "has no value"), (["--start-values", "wall.k", "3"], "wall.k"),
     (["--tolerance", "nan"], "nan")],
)
def test_bad_values_exit_2_and_leave_existing_output_alone(tmp_path, args, needle):
    out = tmp_path / "kept.csv"
    out.write_text("precious")
    done = run_cli("simulate", "--output", str(out), *args, cwd=tmp_path)
    assert done.returncode == 2
    assert needle in done.stderr
    assert out.read_text() == "precious"


def test_an_fmu_error_reaches_the_user_with_the_fmu_message(tmp_path):
    done = run_cli("simulate", "--start-values", "plant.m", "-1", "--output", str(tmp_path / "x.csv"), cwd=tmp_path)
    assert done.returncode == 1
    assert "m = -1.0 is out of range; allowed: m > 0" in done.stderr
    assert "instance 'plant'" in done.stderr


def test_a_bad_argument_of_a_command_shows_that_commands_usage(tmp_path):
    for args, usage in ((["design", "--bogus"], "usage: python -m harness design"),
                        (["simulate", "--step", "-1"], "usage: python -m harness simulate")):
        done = run_cli(*args, cwd=tmp_path)
        assert done.returncode == 2 and done.stderr.startswith(usage), done.stderr
        assert "Traceback" not in done.stderr


def test_simulate_imports_no_other_commands_modules(tmp_path):
    code = ("import sys; from harness.__main__ import main; "
            f"status = main(['simulate', '--no-plot', '--output', {str(tmp_path / 'r.csv')!r}]); "
            "print(status, sorted(m for m in sys.modules if m in ('matplotlib', 'harness.figures', "
            "'harness.bench', 'harness.reference', 'harness.design')))")
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True)
    assert done.stdout.splitlines()[-1] == "0 []", done.stdout + done.stderr


def test_a_closed_pipe_ends_quietly(tmp_path):
    """``python -m harness simulate | head -1``: the reader leaves before the summary is written."""
    done = subprocess.run(["bash", "-c", f"set -o pipefail; {sys.executable} -m harness simulate --no-plot "
                                         f"--output {tmp_path / 'r.csv'} | true"],
                          cwd=tmp_path, capture_output=True, text=True)
    assert done.returncode == 141 and done.stderr == "", done.stderr

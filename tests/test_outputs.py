"""Output paths (issue 24, B, E, X and issue 23's --mkdir): only regular files are outputs, written atomically;
device nodes, FIFOs and links to file descriptors are refused, never replaced; outputs that collide with each
other or with an input are refused before the run; long names are checked before the run; a folder that does
not exist needs --mkdir.  The nodes are made here, in tmp_path (never the system's /dev/null)."""

from __future__ import annotations

import os
import shutil
import stat
import threading

import pytest
from test_hardening import ROOT, assert_clean_failure, run_cli

from harness.cosim.outputs import OutputPathError, write_text

PLANT = ROOT / "dist" / "ContactPlant.fmu"
SSP = ROOT / "dist" / "ApproachAndTouch.ssp"


def char_device(path):
    """A node like /dev/null (character device 1, 3), made where the test says; skipped where mknod is not
    allowed (not root)."""
    try:
        os.mknod(path, stat.S_IFCHR | 0o666, os.makedev(1, 3))
    except PermissionError:
        pytest.skip("making a character device needs root")
    return path


@pytest.mark.parametrize("kind", ["fifo", "char device"])
@pytest.mark.parametrize("option", ["--output", "--stats-json", "--plot"])
def test_a_device_or_fifo_output_is_refused_and_left_as_it_was(tmp_path, kind, option):
    node = tmp_path / ("node.png" if option == "--plot" else "node")
    if kind == "fifo":
        os.mkfifo(node)
    else:
        char_device(node)
    before = node.lstat()
    args = ["--output", tmp_path / "r.csv", option, node] if option != "--output" else ["--output", node]
    done = run_cli("--no-plot" if option != "--plot" else "--mkdir", *args, cwd=tmp_path, timeout=60)
    assert_clean_failure(done, 2)
    assert "not a regular file" in done.stderr
    after = node.lstat()
    assert stat.S_IFMT(after.st_mode) == stat.S_IFMT(before.st_mode) and after.st_ino == before.st_ino
    assert not (tmp_path / "r.csv").exists()


def test_the_writers_refuse_a_fifo_at_the_rename_too(tmp_path):
    """The library, not only the command line: a target that is a FIFO is never replaced."""
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    with pytest.raises(OutputPathError, match="FIFO"):
        write_text(fifo, "text")
    assert stat.S_ISFIFO(fifo.lstat().st_mode)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pipe"]


def test_a_link_to_a_file_descriptor_is_refused(tmp_path):
    link = tmp_path / "stdout"
    link.symlink_to("/proc/self/fd/1")  # what /dev/stdout is
    done = run_cli("--no-plot", "--stats-json", link, "--output", tmp_path / "r.csv", cwd=tmp_path)
    assert_clean_failure(done, 2)
    assert "open file descriptor" in done.stderr
    assert link.is_symlink()


def test_a_link_to_a_regular_file_is_followed_and_kept(tmp_path):
    real = tmp_path / "real.csv"
    real.write_text("old")
    link = tmp_path / "link.csv"
    link.symlink_to(real.name)
    write_text(link, "new")
    assert link.is_symlink() and real.read_text() == "new"


def test_a_folder_that_does_not_exist_needs_mkdir(tmp_path):
    target = tmp_path / "typo" / "deeper" / "r.csv"
    done = run_cli("--no-plot", "--output", target, cwd=tmp_path)
    assert_clean_failure(done, 2)
    assert f"the folder {str(tmp_path / 'typo')!r} does not exist; create it, or give --mkdir" in done.stderr
    assert not (tmp_path / "typo").exists()
    done = run_cli("--no-plot", "--output", target, "--mkdir", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert target.is_file()


def test_the_default_output_folder_is_created(tmp_path):
    done = run_cli("--no-plot", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "results" / "approach_and_touch.csv").is_file()


@pytest.mark.parametrize("case", ["stats on the units sidecar", "stats on the incomplete csv", "output is the FMU",
                                  "output is the SSP", "plot is a hard link of the output"])
def test_outputs_that_collide_with_each_other_or_an_input_are_refused_before_the_run(tmp_path, case):
    fmu = shutil.copy(PLANT, tmp_path / "plant.fmu")
    ssp = shutil.copy(SSP, tmp_path / "system.ssp")
    out = tmp_path / "run.csv"
    (tmp_path / "hard.png").write_text("x")
    os.link(tmp_path / "hard.png", tmp_path / "run.png")
    args = {"stats on the units sidecar": ["--output", out, "--stats-json", tmp_path / "run.units.json"],
            "stats on the incomplete csv": ["--output", out, "--stats-json", tmp_path / "run.incomplete.csv"],
            "output is the FMU": ["--plant-fmu", fmu, "--output", fmu, "--no-plot"],
            "output is the SSP": ["--ssp", ssp, "--output", ssp, "--no-plot"],
            "plot is a hard link of the output": ["--output", tmp_path / "hard.png", "--plot",
                                                  tmp_path / "run.png"]}[case]
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    done = run_cli(*args, cwd=tmp_path)
    assert_clean_failure(done, 2)
    assert "are the same file" in done.stderr
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before


def test_a_name_too_long_for_the_file_system_is_refused_before_the_run(tmp_path):
    for name, said in [("a" * 252 + ".csv", "is 256 bytes long"),  # the name itself
                       ("é" * 125 + ".csv", "is 261 bytes long"),  # 129 characters, 254 bytes: its units sidecar
                       ("c" * 240 + ".csv", "is 262 bytes long"),  # its .incomplete.units.json
                       ]:
        done = run_cli("--no-plot", "--output", tmp_path / name, cwd=tmp_path)
        assert_clean_failure(done, 2)
        assert said in done.stderr and "allowed: at most 255 bytes per name" in done.stderr
        assert "wrote" not in done.stdout
    assert list(tmp_path.iterdir()) == []


def test_a_long_name_that_fits_is_written(tmp_path):
    """Names that fit, with every file derived from them (the longest: NAME.incomplete.units.json); the
    temporary name each is written under must fit too (it was the name and 19 bytes more)."""
    name = "b" * 233 + ".csv"
    stats = "s" * 245 + ".json"
    done = run_cli("--output", tmp_path / name, "--stats-json", tmp_path / stats, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([name, "b" * 233 + ".png", "b" * 233 + ".units.json",
                                                                stats])


def test_a_successful_run_removes_the_incomplete_result_of_an_earlier_one(tmp_path):
    (tmp_path / "r.incomplete.csv").write_text('"time"\n0.0\n')
    (tmp_path / "r.incomplete.units.json").write_text("{}")
    done = run_cli("--no-plot", "--output", tmp_path / "r.csv", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.csv", "r.units.json"]


def test_a_fifo_reader_is_not_left_waiting(tmp_path):
    """A refused FIFO is not opened: a reader waiting on it would otherwise get the output (or hang the run)."""
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    got = []
    reader = threading.Thread(target=lambda: got.append(open(fifo).read()), daemon=True)  # noqa: SIM115
    reader.start()
    done = run_cli("--no-plot", "--output", fifo, cwd=tmp_path)
    assert_clean_failure(done, 2)
    with open(fifo, "w"):  # release the reader
        pass
    reader.join(5)
    assert got == [""]


def test_the_session_check_of_dev_null_tells_a_character_device_from_a_replaced_one(tmp_path):
    """tests/conftest.py ends every run with this check on the system's /dev/null."""
    from conftest import null_device_problem

    assert null_device_problem("/dev/null") is None
    (tmp_path / "replaced").write_text("")
    assert "is no longer a character device (mode -rw" in null_device_problem(str(tmp_path / "replaced"))
    assert "is gone" in null_device_problem(str(tmp_path / "missing"))
    assert null_device_problem(str(char_device(tmp_path / "null"))) is None


@pytest.mark.parametrize("command", [["references", "--outdir", "{missing}"], ["figures", "--outdir", "{missing}"],
                                     ["bench", "--quick", "--output", "{missing}/b.json"],
                                     ["bench", "--quick", "--plot", "{missing}/b.png"],
                                     ["memcheck", "--runs", "1", "--json", "{missing}/m.json"],
                                     ["sweep", "--vary", "plant.k", "100", "--output", "{missing}/s.csv"]])
def test_every_command_that_writes_files_refuses_a_missing_folder_before_its_work(tmp_path, command):
    import subprocess
    import sys

    missing = tmp_path / "typo"
    args = [part.format(missing=missing) for part in command]
    done = subprocess.run([sys.executable, "-m", "harness", *args], cwd=tmp_path, capture_output=True, text=True,
                          env={**os.environ, "PYTHONPATH": str(ROOT)}, timeout=60)
    assert_clean_failure(done, 2)
    assert f"{str(missing)!r}" in done.stderr and "does not exist; create it, or give --mkdir" in done.stderr
    assert not missing.exists() and done.stdout == ""


def test_design_frontier_in_a_folder_that_does_not_exist_needs_mkdir(tmp_path, monkeypatch, capsys):
    from harness.__main__ import main

    monkeypatch.chdir(tmp_path)
    args = ["design", "--uncertainty", "k=5%", "--frontier", "typo/frontier.png"]
    with pytest.raises(SystemExit) as refused:
        main(args)
    assert refused.value.code == 2 and "typo" in capsys.readouterr().err
    assert not (tmp_path / "typo").exists()
    assert main([*args, "--mkdir"]) == 0 and (tmp_path / "typo" / "frontier.png").is_file()

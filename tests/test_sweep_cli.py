"""``python -m harness sweep`` when things go wrong (issue 24: A, K, T/J, U, M, X, E, B): the previous table is
kept until the new one replaces it, SIGTERM leaves nothing running, --resume trusts nothing, and every bad
input is one line and exit 2 before anything runs or is written."""

from __future__ import annotations

import os
import shutil
import signal
import socket
import stat
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PLANT = ROOT / "dist" / "ContactPlant.fmu"
ENV = {"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"}
QUICK = ["--no-progress", "--no-map", "--workers", "1"]


def cli(*args, cwd, env=None, timeout=180):
    return subprocess.run([sys.executable, "-m", "harness", "sweep", *map(str, args)], cwd=cwd, capture_output=True,
                          text=True, env={**ENV, **(env or {})}, timeout=timeout)


def assert_one_line_error(done, code=2):
    assert done.returncode == code, done.stderr
    assert "Traceback" not in done.stderr + done.stdout
    return done.stderr.strip().splitlines()[-1]


def files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A finished 3-scenario table (and its .sweep.json) to be kept or resumed."""
    folder = tmp_path_factory.mktemp("finished")
    done = cli("--vary", "plant.k", "99.9,100,100.1", "--output", folder / "t.csv", *QUICK, cwd=folder)
    assert done.returncode == 0, done.stderr
    return folder


def copy_of(finished: Path, tmp_path: Path) -> Path:
    for name in ("t.csv", "t.csv.sweep.json"):
        shutil.copy(finished / name, tmp_path / name)
    return tmp_path / "t.csv"


# --- A and K: an early failure or a signal keeps the previous table; SIGTERM leaves no process behind -----

def _closed_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def test_an_unreachable_scheduler_is_one_line_and_keeps_the_previous_table(finished, tmp_path):
    table = copy_of(finished, tmp_path)
    before = files(tmp_path)
    done = cli("--vary", "plant.k", "99,100", "--output", table, "--scheduler", f"tcp://127.0.0.1:{_closed_port()}",
               "--no-progress", cwd=tmp_path, env={"DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT": "2s"})
    line = assert_one_line_error(done, 1)
    assert line.startswith("error: cannot reach the Dask scheduler tcp://127.0.0.1:") and "is as it was" in line
    assert files(tmp_path) == before


def _group_members(group: int) -> list[str]:
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rpartition(")")[2].split()
            except OSError:
                continue
            if int(fields[2]) == group:  # (state, ppid, pgrp, ...)
                found.append(f"{entry.name}: {(entry / 'cmdline').read_bytes()[:120]!r}")
    return found


def test_sigterm_stops_the_sweep_with_a_message_keeps_the_table_and_leaves_no_process(finished, tmp_path):
    table = copy_of(finished, tmp_path)
    before = {name: data for name, data in files(tmp_path).items()}
    partial = tmp_path / "t.incomplete.csv"
    args = [sys.executable, "-m", "harness", "sweep", "--vary", "plant.k", "99.96:100.04:40", "--output", str(table),
            "--no-progress", "--no-map", "--workers", "2", "--chunk-size", "1", "--stop-time", "10"]
    running = subprocess.Popen(args, cwd=tmp_path, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               start_new_session=True)  # its own process group: the forkserver and workers join it
    def rows_written() -> int:  # (in the incomplete table; before, the sweep truncated and appended to the table)
        written = partial if partial.exists() else table
        return len(written.read_text().splitlines()) if written.read_bytes() != before[table.name] else 0

    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and rows_written() < 4:
        time.sleep(0.05)
    assert _group_members(running.pid)[2:], "the sweep had no worker processes"
    running.send_signal(signal.SIGTERM)
    _, err = running.communicate(timeout=60)
    assert running.returncode == 143, err
    assert f"stopped by SIGTERM: the finished scenarios are in {partial}; --resume continues" in err
    assert "Traceback" not in err
    left = _group_members(running.pid)
    for _ in range(50):  # the forkserver and the resource tracker end when they see the sweep gone
        if not left:
            break
        time.sleep(0.1)
        left = _group_members(running.pid)
    assert not left, left
    assert {name: files(tmp_path)[name] for name in before} == before  # the previous table, untouched
    assert len(partial.read_text().splitlines()) >= 4


# --- T/J: --resume trusts nothing ---------------------------------------------------------------------------

def _rewritten_fmu(source: Path, target: Path) -> Path:
    """The same FMU with other bytes (a comment in its model description): other content, same behaviour."""
    with zipfile.ZipFile(source) as original, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as copy:
        for info in original.infolist():
            data = original.read(info)
            if info.filename == "modelDescription.xml":
                data = data.replace(b"</fmiModelDescription>", b"<!-- rebuilt -->\n</fmiModelDescription>")
            copy.writestr(info, data)
    return target


def test_resume_follows_the_fmus_content_not_its_path(tmp_path):
    fmu = shutil.copy(PLANT, tmp_path / "plant.fmu")
    table = tmp_path / "t.csv"
    run = ["--vary", "plant.k", "99.9,100", "--output", table, *QUICK]
    assert cli(*run, "--plant-fmu", fmu, cwd=tmp_path).returncode == 0
    kept = table.read_bytes()
    moved = shutil.move(fmu, tmp_path / "moved.fmu")  # same content elsewhere: the same sweep
    done = cli(*run, "--plant-fmu", moved, "--resume", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "2 scenarios, 0 run now" in done.stdout
    _rewritten_fmu(PLANT, tmp_path / "plant.fmu")  # other content at the first path: another sweep
    done = cli(*run, "--plant-fmu", tmp_path / "plant.fmu", "--resume", cwd=tmp_path)
    line = assert_one_line_error(done)
    assert "was written by a different sweep (other values, settings, FMU contents or system)" in line
    assert table.read_bytes() == kept


@pytest.mark.parametrize(("change", "said"), [
    (lambda rows: rows + [rows[1].replace("2,", "999,", 1)],
     "line 5: scenario 999 is not one of this sweep's (0 to 2)"),
    (lambda rows: rows + [rows[1].replace("2,", "-5,", 1)], "line 5: scenario -5 is not one of this sweep's"),
    (lambda rows: [rows[0], rows[1].replace(",100.1,", ",555.5,", 1), *rows[2:]],
     "line 2: scenario 2 has plant.k = 555.5, but this sweep's scenario 2 has plant.k = 100.1"),
    (lambda rows: [rows[0], rows[1].replace(",2,", ",two,", 1), *rows[2:]],
     "line 2: column 'impacts': 'two' is not a whole number: the table is damaged"),
    (lambda rows: [rows[0], rows[1] + ",extra", *rows[2:]], "line 2: 15 fields, not 14: the table is damaged"),
])
def test_resume_refuses_rows_that_are_not_this_sweeps_with_one_line(finished, tmp_path, change, said):
    table = copy_of(finished, tmp_path)
    header, *rows = table.read_text().splitlines()
    rows = sorted(rows, key=lambda row: -int(row.split(",")[0]))  # scenario 2 first, then 1 and 0
    table.write_text("\n".join(change([header, *rows])) + "\n")
    before = files(tmp_path)
    done = cli("--vary", "plant.k", "99.9,100,100.1", "--output", table, *QUICK, "--resume", cwd=tmp_path)
    line = assert_one_line_error(done)
    assert f"--resume: {table}, {said}" in line, line
    assert files(tmp_path) == before


def test_resume_refuses_a_table_that_is_not_utf8(finished, tmp_path):
    table = copy_of(finished, tmp_path)
    table.write_bytes(table.read_bytes().replace(b",ok,", b",\xff\xfe,", 1))
    done = cli("--vary", "plant.k", "99.9,100,100.1", "--output", table, *QUICK, "--resume", cwd=tmp_path)
    line = assert_one_line_error(done)
    assert f"--resume: {table} is not UTF-8 text (byte 0xff at offset" in line


# --- U, M, X, E, B: bad inputs are one line and exit 2, before anything runs or is written ----------------

def _fifo(tmp_path: Path) -> Path:
    os.mkfifo(tmp_path / "pipe")
    return tmp_path / "pipe"


def _char_device(tmp_path: Path) -> Path:
    try:
        os.mknod(tmp_path / "null.png", stat.S_IFCHR | 0o666, os.makedev(1, 3))
    except PermissionError:
        pytest.skip("making a character device needs root")
    return tmp_path / "null.png"


BAD = {
    "missing plant FMU": (lambda d: ["--plant-fmu", d / "none.fmu"], "FMU file '{d}/none.fmu' does not exist"),
    "plant FMU not a zip": (lambda d: ["--plant-fmu", (d / "x.fmu", (d / "x.fmu").write_text("no"))[0]],
                            "is not a readable FMU (not a zip archive"),
    "output is a folder": (lambda d: ["--output", d], "--output '{d}' is a folder; give a file name"),
    "scheduler garbage": (lambda d: ["--scheduler", "garbage"],
                          "--scheduler 'garbage': missing port number in address 'garbage'"),
    "map .txt": (lambda d: ["--map", d / "x.txt"], "--map '{d}/x.txt' has suffix '.txt'; allowed: .png, .pdf, .svg"),
    "map folder": (lambda d: ["--map", (d / "maps", (d / "maps").mkdir())[0]], "--map '{d}/maps' is a folder"),
    "map without suffix": (lambda d: ["--map", d / "map"], "--map '{d}/map' has no suffix"),
    "start value not a number": (lambda d: ["--start-values", "plant.m", "abc"],
                                 "start value plant.m='abc' is not a number"),
    "latency inf": (lambda d: ["--latency", "inf"], "--latency: 'inf': must be a finite number"),
    "stop time inf": (lambda d: ["--stop-time", "inf"], "--stop-time: 'inf': must be a finite number"),
    "stop time 1e-13": (lambda d: ["--stop-time", "1e-13"], "the master takes no step in so short a run"),
    "grid of 1e11": (lambda d: ["--vary", "plant.c", "1:2:100000000000"],
                     "the count '100000000000'; allowed: at most 1000000"),
    "2e6 scenarios": (lambda d: ["--vary", "plant.c", "1:2:1000", "--vary", "plant.m", "1:2:2000"],
                      "4000000 scenarios; allowed: at most 1000000 in one sweep"),
    "workers beyond the cores": (lambda d: ["--workers", "512"], "--workers 512: this machine has"),
    "output is the plant FMU": (lambda d: ["--plant-fmu", shutil.copy(PLANT, d / "p.fmu"), "--output", d / "p.fmu"],
                                "--output and --plant-fmu are the same file"),
    "map is the table": (lambda d: ["--output", d / "t.png"], "--output (its map) and --output are the same file"),
    "derived name too long": (lambda d: ["--output", d / ("t" * 236 + ".csv")], "the name is 262 bytes long"),
    "output is a FIFO": (lambda d: ["--output", _fifo(d)], "is a FIFO (named pipe), not a regular file"),
    "map is a character device": (lambda d: ["--map", _char_device(d)], "is a character device, not a regular file"),
    "folder does not exist": (lambda d: ["--output", d / "typo" / "t.csv"],
                              "the folder '{d}/typo' does not exist; create it, or give --mkdir"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_input_is_one_line_and_exit_2_before_anything_is_written(tmp_path, case):
    make, said = BAD[case]
    args = make(tmp_path)
    if "--output" not in args:
        args += ["--output", tmp_path / "t.csv"]
    before = {p.name: (p.lstat().st_mode, p.read_bytes() if p.is_file() else None) for p in tmp_path.iterdir()}
    started = time.monotonic()
    done = cli("--vary", "plant.k", "99,100", "--no-progress", *args, cwd=tmp_path)
    line = assert_one_line_error(done)
    assert said.format(d=tmp_path) in line, line
    after = {p.name: (p.lstat().st_mode, p.read_bytes() if p.is_file() else None) for p in tmp_path.iterdir()}
    assert after == before  # no table, no .sweep.json, no node replaced
    assert "scenarios on" not in done.stderr  # refused before the run
    assert time.monotonic() - started < 60


@pytest.mark.parametrize("edition", ["--fmi3", "--plant-me"])
def test_the_fmi3_plant_a_sweep_runs_is_no_output(tmp_path, monkeypatch, capsys, edition):
    """With --fmi3 (or --plant-me) the sweep runs dist/fmi3/ContactPlant.fmu: --output at that file is refused
    before anything is written (main compared the outputs with dist/ContactPlant.fmu, the FMU it does not run).
    The FMI 3.0 plant here is a copy, so that a regression cannot truncate dist/."""
    import harness.scenario
    from harness.__main__ import main

    plant = Path(shutil.copy(ROOT / "dist" / "fmi3" / "ContactPlant.fmu", tmp_path / "ContactPlant.fmu"))
    content = plant.read_bytes()
    monkeypatch.setattr(harness.scenario, "PLANT_FMU3", plant)
    with pytest.raises(SystemExit) as ended:
        main(["sweep", edition, "--vary", "plant.k", "99,100", "--output", str(plant), *QUICK])
    assert ended.value.code == 2
    assert "--output and --plant-fmu are the same file" in capsys.readouterr().err
    assert plant.read_bytes() == content


def test_mkdir_creates_the_output_folder(tmp_path):
    table = tmp_path / "new" / "deeper" / "t.csv"
    done = cli("--vary", "plant.k", "99.9,100", "--output", table, "--mkdir", *QUICK, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert table.is_file()


def test_a_map_that_fails_half_way_leaves_the_previous_map(finished, tmp_path, monkeypatch, capsys):
    """The map (and the Parquet table) are written beside their target and renamed onto it."""
    import harness.sweep_report
    from harness.__main__ import main

    table = copy_of(finished, tmp_path)
    (tmp_path / "t.png").write_bytes(b"the previous map")

    def broken(result, path, *_):
        Path(path).write_bytes(b"\x89PNG half")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(harness.sweep_report, "draw_map", broken)
    with pytest.raises(OSError):
        main(["sweep", "--vary", "plant.k", "99.9,100,100.1", "--output", str(table), "--resume", "--no-progress",
              "--workers", "1"])
    assert (tmp_path / "t.png").read_bytes() == b"the previous map"
    assert not [p.name for p in tmp_path.iterdir() if p.name.startswith(".part-")]

"""The worker processes of a sweep (``harness.cosim.sweep_workers``) with hand-made work: how a child that dies is
named, that stopping the pool leaves no child behind, and that an idle child is let go without a signal."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import pytest

from harness.cosim.sweep_workers import DIED, Chunk, Worker, resident_bytes, run_local


def work(item):
    """A row per item: ``("exit", n)`` ends the child with status n, ``("hang", path)`` ignores SIGTERM, writes
    its pid to ``path`` and sleeps; ``("mark", path)`` writes "terminated" to ``path`` when sent SIGTERM."""
    what, value = item
    if what == "exit":
        os._exit(value)
    if what == "hang":
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        Path(value).write_text(str(os.getpid()))
        time.sleep(600)
    if what == "mark":
        signal.signal(signal.SIGTERM, lambda number, frame: Path(value).write_text("terminated"))
    return {"item": item, "pid": os.getpid()}


def failed(item, message):
    return {"item": item, "failed": message}


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f"/proc/{pid}/stat") as stat:  # a zombie is gone but for its entry
        return stat.read().split(")")[-1].split()[0] != "Z"


def test_a_child_that_exits_with_a_status_is_named_by_it_and_only_its_item_fails():
    got = []
    run_local([Chunk(0, (("ok", 1), ("exit", 3), ("ok", 2)), work, failed)], 1, got.append)
    rows = got[0].rows
    assert [row["item"] for row in rows] == [("ok", 1), ("exit", 3), ("ok", 2)]
    assert rows[1]["failed"] == f"{DIED} (exit status 3; exit status 3)"
    assert "failed" not in rows[0] and "failed" not in rows[2]


def test_stopping_the_pool_ends_every_child_even_one_that_ignores_sigterm(tmp_path):
    pid_file = tmp_path / "hanging.pid"
    pools = []

    def on_result(result):
        deadline = time.monotonic() + 60
        while not pid_file.exists() and time.monotonic() < deadline:
            time.sleep(0.02)
        raise KeyboardInterrupt  # Ctrl-C while the other child hangs

    chunks = [Chunk(0, (("ok", 1),), work, failed), Chunk(1, (("hang", str(pid_file)),), work, failed)]
    with pytest.raises(KeyboardInterrupt):
        run_local(chunks, 2, on_result, on_start=pools.append)
    hanging = int(pid_file.read_text())
    assert not _alive(hanging)  # killed after STOP_GRACE_SECONDS
    assert pools[0].pids() == [] and not any(_alive(pid) for pid in (hanging,))


def test_after_a_sweep_no_child_is_left():
    pools, pids = [], []
    run_local([Chunk(n, (("ok", n),), work, failed) for n in range(4)], 2,
              lambda result: pids.extend(row["pid"] for row in result.rows), on_start=pools.append)
    assert len(set(pids)) == 2
    assert not any(_alive(pid) for pid in set(pids))


@pytest.mark.parametrize("start", ["forkserver", "subprocess"])
def test_an_idle_child_asked_to_stop_exits_on_its_own_without_sigterm(tmp_path, start):
    mark = tmp_path / "mark"
    worker = Worker(start)
    rows, finished, how = worker.run(Chunk(0, (("mark", str(mark)),), work, failed))
    assert finished is not None and how == "" and rows[0]["item"] == ("mark", str(mark))
    pid = rows[0]["pid"]
    worker.stop()
    assert not _alive(pid)
    assert not mark.exists()  # its pipe closed, it ended within the half second it is given


def test_resident_memory_without_proc_comes_from_getrusage(monkeypatch):
    import builtins

    real_open = builtins.open

    def no_proc(path, *args, **kwargs):
        if str(path).startswith("/proc/"):
            raise FileNotFoundError(path)
        return real_open(path, *args, **kwargs)

    measured = resident_bytes()
    monkeypatch.setattr(builtins, "open", no_proc)
    peak = resident_bytes()
    assert peak >= measured * 0.5 and peak > 10_000_000  # the peak in bytes (ru_maxrss is in KiB on Linux)


def test_a_dask_worker_that_exits_ends_the_child_its_task_left_running(tmp_path):
    """``run_in_child`` as a Dask task runs it: the thread's subprocess child hangs (ignoring SIGTERM) when the
    process exits; the child is stopped at exit, not left running."""
    import subprocess
    import sys

    pid_file = tmp_path / "child.pid"
    script = (f"import sys, threading, time; sys.path[:0] = {[str(Path(__file__).parent), *sys.path]!r}\n"
              "from harness.cosim.sweep_workers import Chunk, run_in_child\n"
              "from test_sweep_workers import failed, work\n"
              f"chunk = Chunk(0, (('hang', {str(pid_file)!r}),), work, failed)\n"
              "threading.Thread(target=run_in_child, args=(chunk,), daemon=True).start()\n"
              f"while not __import__('os').path.exists({str(pid_file)!r}): time.sleep(0.02)\n")
    with open(tmp_path / "out.txt", "w") as out:  # a file, not a pipe: a child left running would hold a pipe open
        done = subprocess.run([sys.executable, "-c", script], stdout=out, stderr=subprocess.STDOUT, timeout=120)
    assert done.returncode == 0, (tmp_path / "out.txt").read_text()
    child = int(pid_file.read_text())
    try:
        assert not _alive(child)
    finally:
        if _alive(child):
            os.kill(child, signal.SIGKILL)

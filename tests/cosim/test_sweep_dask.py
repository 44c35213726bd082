"""Sweeps on a real Dask cluster on localhost (a `dask scheduler` and two `dask worker` processes)."""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("distributed")

from sweep_crash import STOP_TIME, check_only_the_crashers_failed, crash_source, crash_values, final_y  # noqa: E402

from harness.cosim.sweep import Settings, parse_vary, scenario_values, sweep  # noqa: E402
from harness.outcomes import contact_outcomes  # noqa: E402
from harness.scenario_sweep import ApproachAndTouchSource  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
OUTCOMES = [*contact_outcomes.columns, "do_steps", "status", "message"]
DASK = shutil.which("dask", path=str(Path(sys.executable).parent)) or shutil.which("dask")


def _same(a, b) -> bool:
    return a == b or (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b))


def _cluster(folder: Path, nanny: bool):
    """A scheduler and two workers on 127.0.0.1 (with ``nanny``: as ``dask worker`` starts them by default, each
    worker a daemon process its nanny restarts); yields the address and the worker processes started."""
    if DASK is None:
        pytest.skip("the dask command is not installed")
    address_file = folder / "scheduler.json"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), str(ROOT / "tests")])}
    if not nanny:
        env["DASK_DISTRIBUTED__WORKER__DAEMON"] = "False"
    started = [subprocess.Popen([DASK, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                                 "--scheduler-file", str(address_file)], cwd=folder, env=env,
                                stdout=subprocess.DEVNULL, stderr=open(folder / "scheduler.log", "w"))]
    try:
        deadline = time.monotonic() + 60
        while not address_file.exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        address = json.loads(address_file.read_text())["address"]
        workers = []
        for n in range(2):
            workers.append(subprocess.Popen(
                [DASK, "worker", "--scheduler-file", str(address_file), "--host", "127.0.0.1", "--nworkers", "1",
                 "--nthreads", "1", "--nanny" if nanny else "--no-nanny", "--no-dashboard", "--name", f"w{n}"],
                cwd=folder, env=env, stdout=subprocess.DEVNULL, stderr=open(folder / f"worker{n}.log", "w")))
        started.extend(workers)
        from distributed import Client

        with Client(address, timeout="30s") as client:
            client.wait_for_workers(2, timeout=60)
        yield address, workers
    finally:
        for process in reversed(started):  # only the processes this fixture started, by their id
            if process.poll() is None:
                process.send_signal(signal.SIGTERM)
        for process in started:
            try:
                process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                process.kill()


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    yield from _cluster(tmp_path_factory.mktemp("dask"), nanny=False)


@pytest.fixture(scope="module")
def nanny_cluster(tmp_path_factory):
    yield from _cluster(tmp_path_factory.mktemp("dask-nanny"), nanny=True)


@pytest.fixture(scope="module")
def source(built_fmus):
    return ApproachAndTouchSource(4, {}, str(built_fmus["ContactPlant"]), str(built_fmus["BangBangController"]))


def test_dask_cluster_gives_the_local_table(cluster, source, tmp_path):
    address, _ = cluster
    values = scenario_values([parse_vary("plant.k", "99.9,100,100.1"), parse_vary("latency", "0,0.001")])
    local = sweep(source, values, contact_outcomes, Settings(), tmp_path / "local.csv", workers=2, chunk_size=2)
    remote = sweep(source, values, contact_outcomes, Settings(), tmp_path / "dask.csv", scheduler=address,
                   chunk_size=2)
    assert len(remote.rows) == len(values)
    for a, b in zip(local.rows, remote.rows):
        assert all(_same(a[name], b[name]) for name in ["scenario", *values[0], *OUTCOMES]), (a, b)
    strip = [line.rsplit(",", 3)[0] for line in (tmp_path / "local.csv").read_text().splitlines()]
    assert strip == [line.rsplit(",", 3)[0] for line in (tmp_path / "dask.csv").read_text().splitlines()]


def test_killing_a_dask_worker_mid_sweep_loses_no_scenario(cluster, source, tmp_path):
    address, workers = cluster
    values = scenario_values([parse_vary("plant.k", "99.96:100.04:16")])
    reference = sweep(source, values, contact_outcomes, workers=1).rows
    killed = []
    from distributed import Client

    observer = Client(address, timeout="30s")
    pid_of = observer.run(os.getpid)  # worker address: process id

    def kill_one(result):
        if killed:
            return
        busy = {address for address, tasks in observer.processing().items() if tasks}
        victims = [w for w in workers if w.poll() is None and any(pid_of[a] == w.pid for a in busy)]
        assert victims, "no worker was running a task"  # so the kill interrupts one
        victim = next((w for w in victims if w.pid != result.pid), victims[0])
        victim.send_signal(signal.SIGKILL)
        victim.wait(timeout=20)
        killed.append(victim.pid)

    result = sweep(source, values, contact_outcomes, Settings(), tmp_path / "dask.csv", scheduler=address,
                   chunk_size=1, on_chunk=kill_one)
    observer.close()
    assert killed
    assert [row["scenario"] for row in result.rows] == list(range(len(values)))
    for row, expected in zip(result.rows, reference):
        assert row["status"] == "ok", row["message"]
        assert all(_same(row[name], expected[name]) for name in OUTCOMES)
    assert set(result.worker_memory) - set(killed)  # the survivor ran the rest


def test_only_the_crashing_scenarios_fail_on_dask(nanny_cluster, crash_fmu, tmp_path):
    """200 scenarios, 2 of which segfault their process: 198 ok, 2 failed, and the Dask workers live on."""
    address, workers = nanny_cluster
    result = sweep(crash_source(crash_fmu), crash_values(), final_y, Settings(stop_time=STOP_TIME),
                   tmp_path / "t.csv", scheduler=address)
    check_only_the_crashers_failed(result)
    assert all(worker.poll() is None for worker in workers)

"""The test run fails when a pytest-xdist worker process does not end with exit status 0.

xdist reads a worker's results before the worker exits, and never looks at how it exited: a worker that
crashed in Python's finalization, after its last report (SIGSEGV, exit status -11), left the run's status at
0.  This plugin, in the controlling process only, checks every worker's exit status once the workers have
been shut down, names each one that did not exit 0 and sets the run's exit status to 1.  Without xdist
(``-n 0``) the process's own exit status says it already.  ``tests/conftest.py`` loads it; elsewhere:
``pytest -p worker_exit`` with ``tests/`` on the path.
"""

from __future__ import annotations

import signal

import pytest

_workers: list = []  # xdist's WorkerControllers of this run, in the controlling process


@pytest.hookimpl(optionalhook=True)
def pytest_testnodeready(node) -> None:
    _workers.append(node)


def exit_status_text(status: int) -> str:
    """``-11`` -> ``'SIGSEGV'``, ``3`` -> ``'exit status 3'``."""
    if status < 0:
        try:
            return signal.Signals(-status).name
        except ValueError:
            return f"signal {-status}"
    return f"exit status {status}"


@pytest.hookimpl(trylast=True)
def pytest_sessionfinish(session) -> None:
    """After xdist's own ``pytest_sessionfinish`` has shut the workers down and waited for their processes."""
    failed = []
    for node in _workers:
        popen = getattr(getattr(node.gateway, "_io", None), "popen", None)  # execnet's subprocess.Popen
        status = None if popen is None else popen.poll()
        if status is None:  # not a local process, or (after xdist's wait) still running
            continue
        if status != 0:
            failed.append(f"worker {node.gateway.id} ended with {exit_status_text(status)} after its last report")
    _workers.clear()
    if failed:
        reporter = session.config.pluginmanager.get_plugin("terminalreporter")
        if reporter is not None:
            reporter.write("\n")
            for line in failed:
                reporter.write_line(line, red=True, bold=True)
        if session.exitstatus == pytest.ExitCode.OK:
            session.exitstatus = pytest.ExitCode.TESTS_FAILED

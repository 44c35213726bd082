"""The processes that run a sweep's chunks, each scenario's crash charged to that scenario alone.

A ``Chunk`` is a few items (scenarios) and what to do with each: ``work(item)`` gives its row, in a child
process; ``failed(item, message)`` gives the row of an item that could not be run.  A ``Worker`` is one child
process that takes chunks over a pipe and answers with each item's row as soon as it is done, so that when the
child dies (an FMU that segfaults, aborts or is killed) the parent knows which item was running: the rows
before it are kept, that item is run again in a new child, and if that child dies on it too it is recorded
as failed; the items after it run on.  Nothing else is charged: not the chunk's other items, not other
chunks, not other workers.

``run_local`` runs chunks on a few such workers (one thread each in this process, children started with a
``multiprocessing`` context: ``forkserver`` where available); ``run_in_child`` is what a Dask task runs: the
same worker, started as a plain subprocess of the Dask worker (which may be a daemon process, and those may
not start ``multiprocessing`` children), kept for the next task of that thread.  A child ends with
``os._exit`` after its last chunk, so an abort in interpreter finalization cannot touch it, and ignores
SIGINT (Ctrl-C stops the parent, which keeps what is done and stops the children).
"""

from __future__ import annotations

import atexit
import multiprocessing
import os
import queue
import signal
import subprocess
import sys
import threading
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, replace
from multiprocessing.connection import Connection

DIED = "the worker process died running it"
STOP_GRACE_SECONDS = 5.0  # a child asked to stop (its pipe closed) gets this long before SIGKILL


@dataclass(frozen=True)
class Chunk:
    number: int
    items: tuple
    work: Callable  # work(item) -> row, in the child
    failed: Callable  # failed(item, message) -> row, for an item whose child died on it twice


@dataclass
class ChunkResult:
    number: int
    rows: list
    pid: int  # of the (last) child that ran the chunk; 0 if none finished it
    rss_bytes: int  # that child's resident memory after the chunk
    cpu_seconds: float = 0.0  # CPU time of the children over the chunk


class WorkerError(RuntimeError):
    """A child that cannot run a chunk at all (e.g. it cannot unpickle it): the sweep cannot go on."""


class _Stopping(Exception):
    """The pool is being stopped: a child's death is not a crash to charge."""


def default_context() -> str:
    return "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn"


def resident_bytes() -> int:
    try:
        with open("/proc/self/statm") as statm:
            return int(statm.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError):
        import resource

        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


# --- the child --------------------------------------------------------------------------------------------

def serve(connection: Connection) -> None:
    """The child's loop: a chunk in, ("row", row) for each item, then ("done", pid, rss, cpu); None ends it.
    Every archive the child reads (each FMU, extracted once per process) counts against one budget."""
    from harness.cosim.archive import run_budget

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with run_budget():
            while True:
                try:
                    chunk = connection.recv()
                except EOFError:
                    break
                except Exception:  # noqa: BLE001 - e.g. a chunk naming a module this process cannot import
                    connection.send(("broken", traceback.format_exc(limit=3)))
                    break
                if chunk is None:
                    break
                cpu = time.process_time()
                for item in chunk.items:
                    connection.send(("row", chunk.work(item)))
                connection.send(("done", os.getpid(), resident_bytes(), time.process_time() - cpu))
    except (BrokenPipeError, ConnectionResetError):  # the parent went away
        pass
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(0)


def _serve_subprocess() -> None:
    """``python -c`` entry of a subprocess child: ``argv[1]`` is its end of the socket pair."""
    serve(Connection(int(sys.argv[1])))


_BOOT = ("import sys; sys.path[:0] = sys.argv[2:]; "
         "from harness.cosim.sweep_workers import _serve_subprocess; _serve_subprocess()")


# --- the parent's side ------------------------------------------------------------------------------------

def _signal_name(code: int | None) -> str:
    if code is not None and code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit status {code}" if code is not None else "gone"


class Worker:
    """One child process running chunks; ``start`` is a ``multiprocessing`` start method or "subprocess"."""

    def __init__(self, start: str | None = None):
        self.start_method = start or default_context()
        self.stopping = threading.Event()
        self.started = 0  # children started so far (a restart after a crash counts)
        self._process = None
        self._connection: Connection | None = None
        self._lock = threading.Lock()

    @property
    def pid(self) -> int | None:
        process = self._process
        return None if process is None else process.pid

    def _start(self) -> None:
        if self.stopping.is_set():
            raise _Stopping
        if self.start_method == "subprocess":
            import socket

            parent, child = socket.socketpair()
            process = subprocess.Popen([sys.executable, "-c", _BOOT, str(child.fileno()), *sys.path],
                                       pass_fds=(child.fileno(),), stdin=subprocess.DEVNULL)
            child.close()
            connection = Connection(parent.detach())
        else:
            ctx = multiprocessing.get_context(self.start_method)
            connection, child_end = ctx.Pipe()
            process = ctx.Process(target=serve, args=(child_end,), daemon=True)
            process.start()
            child_end.close()
        with self._lock:
            self._process, self._connection = process, connection
        self.started += 1

    def _exit_code(self) -> int | None:
        process = self._process
        if process is None:
            return None
        if isinstance(process, subprocess.Popen):
            try:
                return process.wait(timeout=STOP_GRACE_SECONDS)
            except subprocess.TimeoutExpired:
                process.kill()
                return process.wait()
        process.join(STOP_GRACE_SECONDS)
        if process.exitcode is None:
            process.kill()
            process.join()
        return process.exitcode

    def run(self, chunk: Chunk) -> tuple[list, tuple | None, str]:
        """The rows the child gave for ``chunk``, its (pid, rss, cpu) if it finished it, else None and how
        it died."""
        if self._process is None:
            self._start()
        rows = []
        try:
            self._connection.send(chunk)
            while True:
                message = self._connection.recv()
                if message[0] == "row":
                    rows.append(message[1])
                elif message[0] == "done":
                    return rows, tuple(message[1:]), ""
                else:
                    raise WorkerError(f"a worker process could not run the scenarios: {message[1].strip()}")
        except (EOFError, OSError):
            pass
        if self.stopping.is_set():
            raise _Stopping
        how = _signal_name(self._exit_code())
        self._discard()
        return rows, None, how

    def _discard(self) -> None:
        with self._lock:
            connection, self._connection, self._process = self._connection, None, None
        if connection is not None:
            connection.close()

    def stop(self) -> None:
        """End the child: its pipe closed (it exits at once when idle), SIGTERM if busy, SIGKILL if stuck."""
        self.stopping.set()
        with self._lock:
            process, connection = self._process, self._connection
        if process is None:
            return
        try:
            connection.send(None)
        except OSError:
            pass
        alive = (process.poll() is None) if isinstance(process, subprocess.Popen) else process.is_alive()
        if alive:
            deadline = time.monotonic() + 0.5
            while time.monotonic() < deadline and (
                    process.poll() is None if isinstance(process, subprocess.Popen) else process.is_alive()):
                time.sleep(0.02)
            process.terminate()
        self._exit_code()
        self._discard()


def run_isolated(chunk: Chunk, worker: Worker) -> ChunkResult:
    """Run ``chunk`` on ``worker``: a child that dies is replaced; the item it was running is run again, and
    recorded as failed (``chunk.failed``) if it kills the next child too; the items after it run on."""
    rows: list = []
    remaining = list(chunk.items)
    deaths: dict[int, list[str]] = {}  # position in the chunk: how the children died on it
    while remaining:
        got, finished, how = worker.run(replace(chunk, items=tuple(remaining)))
        rows += got
        remaining = remaining[len(got):]
        if finished is not None:
            pid, rss, seconds = finished
            return ChunkResult(chunk.number, rows, pid, rss, seconds)
        if not remaining:  # it died after its last row
            break
        position = len(chunk.items) - len(remaining)
        deaths.setdefault(position, []).append(how)
        if len(deaths[position]) >= 2:
            rows.append(chunk.failed(remaining.pop(0), f"{DIED} ({'; '.join(deaths[position])})"))
    return ChunkResult(chunk.number, rows, 0, 0)


class LocalPool:
    """``workers`` threads, each with a ``Worker``, taking chunks from one queue (see ``run_local``)."""

    def __init__(self, workers: int, context: str | None):
        self.workers = [Worker(context) for _ in range(workers)]

    def pids(self) -> list[int]:
        return [w.pid for w in self.workers if w.pid is not None]

    @property
    def started(self) -> int:
        return sum(w.started for w in self.workers)

    def stop(self) -> None:
        for worker in self.workers:
            worker.stopping.set()
        for worker in self.workers:
            worker.stop()


def run_local(chunks: list[Chunk], workers: int, on_result, context: str | None = None, on_start=None) -> None:
    """Run the chunks on ``workers`` child processes (never more than there are chunks); ``on_result`` is
    called in this thread with each ``ChunkResult`` as it arrives, ``on_start(pool)`` once the pool exists.
    An exception here (Ctrl-C, SIGTERM turned into one, a failed ``on_result``) stops every child first."""
    if not chunks:
        return
    pool = LocalPool(max(1, min(workers, len(chunks))), context)
    todo: queue.Queue = queue.Queue()
    for chunk in chunks:
        todo.put(chunk)
    done: queue.Queue = queue.Queue()

    def serve_queue(worker: Worker) -> None:
        try:
            while not worker.stopping.is_set():
                try:
                    chunk = todo.get_nowait()
                except queue.Empty:
                    break
                done.put(run_isolated(chunk, worker))
        except _Stopping:
            pass
        except BaseException as error:  # noqa: BLE001 - handed to the main thread, which raises it
            done.put(error)
        finally:
            worker.stop()

    threads = [threading.Thread(target=serve_queue, args=(w,), daemon=True, name=f"sweep-worker-{n}")
               for n, w in enumerate(pool.workers)]
    try:
        for thread in threads:
            thread.start()
        if on_start is not None:
            on_start(pool)
        for _ in chunks:
            while True:
                try:
                    result = done.get(timeout=0.2)  # a timeout, so that signal handlers run in this thread
                    break
                except queue.Empty:
                    if not any(t.is_alive() for t in threads) and done.empty():
                        raise WorkerError("every worker process stopped before the sweep was done") from None
            if isinstance(result, BaseException):
                raise result
            on_result(result)
    finally:
        pool.stop()
        for thread in threads:
            thread.join(timeout=2 * STOP_GRACE_SECONDS)


# --- Dask ---------------------------------------------------------------------------------------------------

_children: dict[int, Worker] = {}  # thread id -> the subprocess child of that thread of a Dask worker
_children_lock = threading.Lock()


def _stop_children() -> None:
    for worker in list(_children.values()):
        worker.stop()


def run_in_child(chunk: Chunk) -> ChunkResult:
    """What a Dask task runs: ``run_isolated`` on a subprocess child of this thread, kept for the next task."""
    with _children_lock:
        if not _children:
            atexit.register(_stop_children)
        worker = _children.setdefault(threading.get_ident(), Worker("subprocess"))
    return run_isolated(chunk, worker)

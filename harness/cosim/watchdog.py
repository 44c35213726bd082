"""Stopping a run from outside: a timeout, a signal or another thread (``Watchdog``, a base of ``Master``).

A stop is taken at the next point between FMU calls.  An FMU call that does not return within
``HANG_GRACE_SECONDS`` after the stop is interrupted where Python can do it (an exception raised in the
simulating thread stops a PythonFMU slave's Python code); a call blocked in native code cannot be, and after a
second grace period ``on_hang(error)`` is called from the watchdog's thread with the ``MasterError``.
"""

from __future__ import annotations

import ctypes
import threading

from harness.cosim.result import MasterError

HANG_GRACE_SECONDS = 2.0  # how long a stop request waits for an FMU call to return before escalating


class _Interrupted(BaseException):
    """Raised asynchronously in the simulating thread by the watchdog, inside an FMU call that does not
    return (PythonFMU runs the slave's Python code in that thread, where it can be raised)."""


def _describe(activity: tuple) -> str:
    """An activity (instance or None, call[, t, h]) as words."""
    name, call, *step = activity
    if step:
        call = f"{call}(t={step[0]!r}, h={step[1]!r})"
    return f"the master was in {call}" if name is None else f"instance {name!r} was in {call}"


class Watchdog:
    """The stop requests, the timeout and the escalation of a hang; the master sets ``_activity`` (what it is
    doing: ``(instance or None, call[, t, h])``) and counts ``_seq`` around every FMU call."""

    def _init_watch(self) -> None:
        self._activity = None  # (instance, FMU call) while inside one, else None; read by the watchdog
        self._stop_reason: str | None = None
        self._stop_message: str | None = None
        self._watch_lock = threading.RLock()
        self._seq = 0  # counts FMU calls entered, so that the watchdog can tell one call from the next
        self._running = False
        self._pending_stop: str | None = None
        self._timers: list[threading.Timer] = []

    # --- stopping ---------------------------------------------------------------------------------------

    def request_stop(self, reason: str = "stop requested") -> None:
        """Stop the running simulation at the next point between FMU calls (safe to call from a signal
        handler or another thread).  Requested while no run is going on, it stops the next run at once."""
        with self._watch_lock:
            if not self._running:
                self._pending_stop = reason
                return
            if self._stop_reason is not None:
                return
            self._stop_reason = reason
            self._stop_message = self._describe_stop(reason)
            self._start_timer(HANG_GRACE_SECONDS, self._escalate, self._activity, self._seq, 1)

    def _describe_stop(self, reason: str) -> str:
        what = f"timeout of {self.timeout!r} s exceeded" if reason == "timeout" else f"stopped by {reason}"
        activity = self._activity
        return what if activity is None else f"{what} while {_describe(activity)}"

    def _start_timer(self, seconds: float, action, *args) -> None:
        timer = threading.Timer(seconds, action, args)
        timer.daemon = True
        self._timers.append(timer)
        timer.start()

    def _expire(self) -> None:
        self.request_stop("timeout")

    def _escalate(self, activity, seq: int, attempt: int) -> None:
        """The stop was requested ``HANG_GRACE_SECONDS`` ago; if the same FMU call is still running, interrupt
        it (first attempt) or give up on it (second)."""
        with self._watch_lock:
            if not self._running or activity is None or self._activity is not activity or self._seq != seq:
                return
            if attempt == 1:
                self._stop_message += f" (the call did not return within {HANG_GRACE_SECONDS:g} s of the stop)"
                ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(self._thread), ctypes.py_object(_Interrupted))
                self._interrupted = True
                self._start_timer(HANG_GRACE_SECONDS, self._escalate, activity, seq, 2)
                return
            message = (f"{self._stop_message}; it could not be interrupted and had still not returned "
                       f"{2 * HANG_GRACE_SECONDS:g} s after the stop")
            error = MasterError(message, self._result(complete=getattr(self, "_loop_done", False), error=message),
                                self._stop_reason)
        if self.on_hang is not None:
            self.on_hang(error)

    def _begin_watch(self) -> None:
        with self._watch_lock:
            self._running = True
            self._stop_reason = self._stop_message = None
            self._interrupted = False
            self._thread = threading.get_ident()
            pending, self._pending_stop = self._pending_stop, None
            if pending is not None:
                self._stop_reason, self._stop_message = pending, self._describe_stop(pending)
        if self.timeout is not None:
            self._start_timer(self.timeout, self._expire)

    def _end_watch(self) -> None:
        with self._watch_lock:
            self._running = False
            for timer in self._timers:
                timer.cancel()
            self._timers = []
            if self._interrupted:  # an interruption raised but not yet delivered must not escape
                ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(self._thread), None)

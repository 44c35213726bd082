"""Collecting what FMUs write to their FMI log, so the master can pass it on to the user."""

from __future__ import annotations

from dataclasses import dataclass

from fmpy import calloc, free
from fmpy.fmi2 import (
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)

STATUS_NAMES = ("OK", "WARNING", "DISCARD", "ERROR", "FATAL", "PENDING")
FATAL = STATUS_NAMES.index("FATAL")
_PYTHONFMU_FATAL = "Fatal py exception encountered"


@dataclass(frozen=True)
class LogMessage:
    instance: str
    status: int
    category: str
    message: str

    def __str__(self) -> str:
        return f"[{STATUS_NAMES[self.status]}] {self.instance}: {self.message}"


class FmiLog:
    """The messages of one co-simulation: ``self.messages``, in the order the FMUs logged them.

    ``callbacks`` is an fmi2CallbackFunctions that logs here; keep this object alive as long as any FMU
    instance created with it.  Instances that outlive one co-simulation (``harness.cosim.fmu_cache``) log through
    a ``LogRelay`` of their own instead, pointed at the current FmiLog.
    """

    def __init__(self, echo=None):
        self.messages: list[LogMessage] = []
        self._echo = echo
        self._relay: LogRelay | None = None

    def add(self, entry: LogMessage) -> None:
        self.messages.append(entry)
        if self._echo is not None:
            self._echo(entry)

    @property
    def callbacks(self) -> fmi2CallbackFunctions:
        if self._relay is None:
            self._relay = LogRelay(self)
        return self._relay.callbacks

    def problems(self, instance: str | None = None) -> list[LogMessage]:
        """Messages with a status worse than OK (of one instance, if named).

        PythonFMU answers an exception raised in a slave with a FATAL message of its own that carries no
        reason ("Fatal py exception encountered: [exitInitializationMode] PyObject_CallMethod unknown
        error"); after the slave has logged why (an ERROR or FATAL of the same instance before it), that
        message is left out."""
        found, explained = [], set()
        for m in self.messages:
            if m.status == 0 or (instance is not None and m.instance != instance):
                continue
            if m.message.startswith(_PYTHONFMU_FATAL) and m.instance in explained:
                continue
            if m.status >= 3:
                explained.add(m.instance)
            found.append(m)
        return found


def _text(value) -> str:
    if value is None:
        return ""
    return value.decode("utf-8", "replace") if isinstance(value, bytes) else str(value)


class LogRelay:
    """An fmi2CallbackFunctions whose logger hands every message to ``self.target`` (an FmiLog or None).

    An FMU may keep the pointer to the callbacks it was instantiated with and call the logger through it
    from any later call (PythonFMU does): this object, and with it the struct and the logger's C thunk,
    must live as long as the instance.  Point ``target`` at the log of whoever uses the instance now.

    FMPy's printf-formatting proxy (``fmpy.logging.addLoggerProxy``) is not used: it keeps one logger for
    the whole process, the last one given to it (FMPy's ``simulate_fmu`` gives it one of its own that is
    freed when it returns), so an instance that outlives its Master would log through someone else's, or a
    freed, logger.  Messages are recorded as the FMU passes them: PythonFMU FMUs format their own; a C
    FMU's printf arguments are not substituted.
    """

    def __init__(self, target: FmiLog | None = None, instance_name: str = ""):
        self.target = target
        self.fatal = False  # the instance has logged fmi2Fatal: no FMI call is allowed on it any more
        self.instance_name = instance_name  # FMI 3.0's logger is not told which instance logs
        self._callbacks = None

    def log(self, instance_name, status, category, message) -> None:
        if status == FATAL:
            self.fatal = True
        target = self.target
        if target is not None:
            target.add(LogMessage(_text(instance_name), int(status), _text(category), _text(message)))

    @property
    def callbacks(self) -> fmi2CallbackFunctions:
        """The fmi2CallbackFunctions of an FMI 2.0 instance (made once, kept as long as this relay)."""
        if self._callbacks is None:
            def logger(_environment, instance_name, status, category, message):
                self.log(instance_name, status, category, message)

            self._logger = fmi2CallbackLoggerTYPE(logger)
            self._callbacks = fmi2CallbackFunctions()
            self._callbacks.logger = self._logger
            self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
            self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        return self._callbacks

    def fmi3_logger(self, _environment, status, category, message) -> None:
        """The fmi3LogMessageCallback of an FMI 3.0 instance (FMPy wraps it in a C thunk it keeps)."""
        self.log(self.instance_name, status, category, message)

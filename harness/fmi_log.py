"""Collecting what FMUs write to their FMI log, so the master can pass it on to the user."""

from __future__ import annotations

from ctypes import byref
from dataclasses import dataclass

from fmpy import calloc, free
from fmpy.fmi2 import (
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)

STATUS_NAMES = ("OK", "WARNING", "DISCARD", "ERROR", "FATAL", "PENDING")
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
    """An fmi2CallbackFunctions whose logger appends every message to ``self.messages``.

    Keep the object alive as long as the FMU instance that uses ``self.callbacks``.
    """

    def __init__(self, echo=None):
        self.messages: list[LogMessage] = []
        self._echo = echo

        def logger(_environment, instance_name, status, category, message):
            entry = LogMessage(_text(instance_name), int(status), _text(category), _text(message))
            self.messages.append(entry)
            if self._echo is not None:
                self._echo(entry)

        self._logger = fmi2CallbackLoggerTYPE(logger)
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = self._logger
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        try:  # formats printf-style messages; absent on some platforms
            from fmpy.logging import addLoggerProxy

            addLoggerProxy(byref(self.callbacks))
        except Exception:  # noqa: BLE001 - the unformatted message is still recorded
            pass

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

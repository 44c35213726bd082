"""A clean process exit with PythonFMU binaries loaded (README, Known limits), and freeing a bare FMPy instance.

A PythonFMU 0.7.0 library is never unloaded, and at process exit its static ``PyState`` pointer is freed by one
destructor and then written by another; calling the exported ``finalizePythonInterpreter`` first, while Python
finalizes, leaves both with nothing to do.  Not at once: called after every freed instance while the process
goes on, it made the garbage collector crash later (a test session segfaulted in 3 of 3 runs).
"""

from __future__ import annotations

import atexit

_GUARDED_LIBRARIES: dict[int, object] = {}


def release_exit_guard(slave) -> None:
    """Have Python's exit empty the static ``PyState`` pointer of a PythonFMU binary (other FMUs: nothing to
    do), once per library."""
    release_guard = getattr(slave.dll, "finalizePythonInterpreter", None)
    if release_guard is not None and id(slave.dll) not in _GUARDED_LIBRARIES:
        _GUARDED_LIBRARIES[id(slave.dll)] = slave.dll  # kept: the library stays loaded anyway
        release_guard.restype = None
        atexit.register(release_guard)


def release(slave) -> None:
    """fmiXTerminate and fmiXFreeInstance of a bare FMPy instance, then ``release_exit_guard``; the library stays
    loaded."""
    try:
        slave.terminate()
    finally:
        free = getattr(slave, "fmi3FreeInstance", None) or slave.fmi2FreeInstance
        free(slave.component)
        release_exit_guard(slave)

"""A clean process exit for PythonFMU 0.7.0 binaries in a Python host.

PythonFMU's binary keeps its interpreter guard in a static ``std::shared_ptr<PyState>`` and also resets that
pointer from an ELF destructor (``onLibraryUnload`` -> ``finalizePythonInterpreter``).  The library is never
unloaded (its STB_GNU_UNIQUE symbols make ``dlclose`` a no-op), so at process exit the C++ static destructor
frees the ``PyState`` first and the ELF destructor then writes into the freed block: glibc aborts ("corrupted
double-linked list") or crashes in a later ``free``.  Calling the exported ``finalizePythonInterpreter``
once before that, while Python finalizes, empties the pointer, so both destructors find nothing to do.

Linux only, and only in a Python host: where PythonFMU started the interpreter itself (a native host), the
same call would finalize the interpreter from inside its own finalization.

The plant FMU ships the same code as ``contact_plant_pythonfmu`` (``tests/test_fmu_imports.py`` keeps the
two identical).
"""

from __future__ import annotations

import atexit
import ctypes
import os
import sys

_registered: set[str] = set()


def binary_path(resources: str, model_identifier: str) -> str:
    """The FMU's own Linux shared library, beside its resources folder."""
    root = os.path.dirname(os.path.normpath(resources))
    return os.path.join(root, "binaries", "linux64", model_identifier + ".so")


def host_is_python() -> bool:
    """True where a Python program loaded the FMU; False where PythonFMU started the interpreter (it calls
    ``Py_Initialize`` without arguments, which leaves ``sys.orig_argv`` empty)."""
    return bool(getattr(sys, "orig_argv", None))


def release_interpreter_guard_at_exit(resources: str, model_identifier: str) -> None:
    """Have Python's exit call this FMU binary's ``finalizePythonInterpreter`` (once per binary)."""
    if not sys.platform.startswith("linux") or not resources or not host_is_python():
        return
    path = binary_path(resources, model_identifier)
    if path in _registered:
        return
    _registered.add(path)
    atexit.register(_release_interpreter_guard, path)


def _release_interpreter_guard(path: str) -> None:
    try:  # RTLD_NOLOAD: only the library the host has loaded, never a second copy
        library = ctypes.CDLL(path, mode=os.RTLD_NOLOAD)
        release = library.finalizePythonInterpreter
    except (OSError, AttributeError):
        return
    release.restype = None
    release()

"""A clean process exit for pythonfmu3 0.3.4 binaries in a Python host (the FMI 3.0 editions).

pythonfmu3's binary is PythonFMU's, ported to FMI 3.0, with the same exit defect: it keeps its interpreter
guard in a static ``std::shared_ptr<PyState>`` and also resets that pointer from an ELF destructor
(``onLibraryUnload`` -> ``finalizePythonInterpreter``); the library is never unloaded, so at process exit the
C++ static destructor frees the ``PyState`` first and the ELF destructor then writes into the freed block.
Calling the exported ``finalizePythonInterpreter`` once before that, while Python finalizes, empties the
pointer, so both destructors find nothing to do.

Linux only, and only in a Python host: where the binary started the interpreter itself (a native host), the
same call would finalize the interpreter from inside its own finalization.

The FMI 2.0 editions carry the same guard as ``bangbang_pythonfmu`` (for PythonFMU's ``linux64`` folder;
that module is left as it is so that the FMI 2.0 FMUs stay byte for byte what they were).  The plant's
FMI 3.0 edition ships this code as ``contact_plant_pythonfmu3`` (``tests/test_fmu_imports.py`` keeps the
two identical).
"""

from __future__ import annotations

import atexit
import ctypes
import os
import sys

PLATFORM_FOLDER = "x86_64-linux"  # FMI 3.0's name for the Linux binaries' folder

_registered: set[str] = set()


def binary_path(resources: str, model_identifier: str) -> str:
    """The FMU's own Linux shared library, beside its resources folder."""
    root = os.path.dirname(os.path.normpath(resources))
    return os.path.join(root, "binaries", PLATFORM_FOLDER, model_identifier + ".so")


def host_is_python() -> bool:
    """True where a Python program loaded the FMU; False where the binary started the interpreter (it calls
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

"""Access to the model code in ``fmu_src/`` as plain Python.

Every FMU ships its modules at the top level of its ``resources/`` folder, under names unique to that FMU
(``contact_plant_physics``, ``bangbang_design``, ...).  To call the same code without building an FMU,
the model folders are put on ``sys.path`` and the modules imported by those same names.
"""

from __future__ import annotations

import importlib
import sys
from pathlib import Path
from types import ModuleType

REPO_ROOT = Path(__file__).resolve().parent.parent
FMU_SRC = REPO_ROOT / "fmu_src"
MODEL_DIRS = {"plant": FMU_SRC / "plant", "controller": FMU_SRC / "controller"}


def model_module(name: str) -> ModuleType:
    """Import a module of ``fmu_src/<model>/`` by the name it has inside its FMU."""
    for folder in MODEL_DIRS.values():
        if str(folder) not in sys.path:
            sys.path.insert(0, str(folder))
    return importlib.import_module(name)

"""The engine (``harness/cosim/``) imports nothing of the approach-and-touch application beside it."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
ENGINE = ROOT / "harness" / "cosim"


def imported_modules(path: Path) -> set[str]:
    """Every module an ``import`` or ``from ... import`` statement of ``path`` names, at any depth."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
            names.update(f"{node.module}.{alias.name}" for alias in node.names if node.module == "harness")
    return names


def test_no_engine_module_names_an_application_module():
    offending = {}
    for path in sorted(ENGINE.glob("*.py")):
        outside = sorted(name for name in imported_modules(path)
                         if name.startswith("harness.") and not name.startswith("harness.cosim"))
        if outside:
            offending[path.name] = outside
    assert offending == {}


def test_importing_every_engine_module_loads_no_application_module():
    modules = [f"harness.cosim.{path.stem}" for path in sorted(ENGINE.glob("*.py")) if path.stem != "__main__"]
    script = ("import importlib, json, sys\n"
              f"for name in {modules!r}: importlib.import_module(name)\n"
              "print(json.dumps(sorted(m for m in sys.modules if m.startswith('harness'))))")
    done = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    loaded = json.loads(done.stdout.splitlines()[-1])
    assert set(modules) <= set(loaded)
    assert [name for name in loaded if name != "harness" and not name.startswith("harness.cosim")] == []


def test_the_detector_sees_an_application_import(tmp_path):
    planted = tmp_path / "planted.py"
    planted.write_text("def f():\n    from harness.scenario import approach_and_touch_system\n\n"
                       "from harness import design\n")
    assert {"harness.scenario", "harness.design"} <= imported_modules(planted)

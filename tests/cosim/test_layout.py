"""The engine (``harness/cosim/``) imports nothing of the approach-and-touch application beside it, and no
module of ``harness`` imports, at any depth, one that imports it back (no import cycles)."""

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
            names.update(f"{node.module}.{alias.name}" for alias in node.names)  # a name or a submodule
    return names


def test_no_engine_module_names_an_application_module():
    offending = {}
    for path in sorted(ENGINE.rglob("*.py")):
        outside = sorted(name for name in imported_modules(path)
                         if name.startswith("harness.") and not name.startswith("harness.cosim"))
        if outside:
            offending[path.name] = outside
    assert offending == {}


def test_importing_every_engine_module_loads_no_application_module():
    modules = [module_name(path) for path in sorted(ENGINE.rglob("*.py")) if path.stem != "__main__"]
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


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def import_graph(root: Path, package: str) -> dict[str, set[str]]:
    """Module -> the modules of ``package`` it imports (a ``from p import m`` of a submodule counts as ``p.m``)."""
    paths = {module_name(path): path for path in sorted((root / package).rglob("*.py"))} if root == ROOT else {
        ".".join(path.relative_to(root).with_suffix("").parts): path for path in sorted((root / package).rglob("*.py"))}
    graph = {}
    for name, path in paths.items():
        found = set()
        for imported in imported_modules(path):
            while imported and imported not in paths:
                imported = imported.rpartition(".")[0]
            if imported and imported != name and not name.startswith(imported + "."):
                found.add(imported)
        graph[name] = found
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on_stack, found, counter = {}, {}, [], set(), [], [0]

    def visit(node):
        index[node] = low[node] = counter[0]
        counter[0] += 1
        stack.append(node)
        on_stack.add(node)
        for other in graph.get(node, ()):
            if other not in index:
                visit(other)
                low[node] = min(low[node], low[other])
            elif other in on_stack:
                low[node] = min(low[node], index[other])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return found


def test_no_module_of_harness_is_in_an_import_cycle():
    assert cycles(import_graph(ROOT, "harness")) == []


def test_the_cycle_detector_sees_a_cycle_through_a_function_level_import(tmp_path):
    package = tmp_path / "pkg"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "a.py").write_text("from pkg import b\n")
    (package / "b.py").write_text("def f():\n    from pkg.c import g\n")
    (package / "c.py").write_text("import pkg.a\n")
    assert cycles(import_graph(tmp_path, "pkg")) == [["pkg.a", "pkg.b", "pkg.c"]]

"""The FMUs' shipped code needs only the standard library and pythonfmu; the two copies of each module that
both FMUs ship (under names unique to each) stay identical (Brent's method itself: tests/test_roots.py)."""

from __future__ import annotations

import ast
import json
import math
import subprocess
import sys
import zipfile

import pytest

SHARED_PAIRS = [("plant/contact_plant_roots.py", "controller/bangbang_roots.py"),
                ("plant/contact_plant_pythonfmu.py", "controller/bangbang_pythonfmu.py"),
                ("plant/contact_plant_pythonfmu3.py", "controller/bangbang_pythonfmu3.py")]


def shipped_modules(fmu) -> dict[str, str]:
    """Name -> source of every module in the FMU's resources/, PythonFMU's own package left out."""
    with zipfile.ZipFile(fmu) as archive:
        return {name.removeprefix("resources/").removesuffix(".py"): archive.read(name).decode()
                for name in archive.namelist()
                if name.startswith("resources/") and name.endswith(".py") and "/pythonfmu/" not in name}


def imported_top_level_names(source: str) -> set[str]:
    """Top-level packages the module imports, except inside ``to_xml`` (run by PythonFMU's builder only)."""
    tree = ast.parse(source)
    build_time = {id(node) for function in ast.walk(tree)
                  if isinstance(function, ast.FunctionDef) and function.name == "to_xml"
                  for node in ast.walk(function)}
    names = set()
    for node in ast.walk(tree):
        if id(node) in build_time:
            continue
        if isinstance(node, ast.Import):
            names |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            names.add(node.module.split(".")[0])
    return names


@pytest.mark.parametrize("model", ["ContactPlant", "BangBangController"])
def test_shipped_modules_import_only_the_standard_library_and_pythonfmu(built_fmus, model):
    modules = shipped_modules(built_fmus[model])
    assert model in modules
    allowed = set(sys.stdlib_module_names) | {"pythonfmu"} | set(modules)
    for name, source in modules.items():
        outside = imported_top_level_names(source) - allowed
        assert not outside, f"{model}.fmu: resources/{name}.py imports {sorted(outside)}"


RUN_WITHOUT_NUMPY_AND_SCIPY = """
import json, sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
fmu = sys.argv[1]
md = read_model_description(fmu)
slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu), modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="x")
refs = {v.name: v.valueReference for v in md.modelVariables}
for name in [name for name in sys.modules if name.split(".")[0] in ("numpy", "scipy")]:
    sys.modules[name] = None  # FMPy keeps the modules it holds; any new import of them now fails
for name in ("numpy", "scipy"):
    sys.modules[name] = None
slave.instantiate()
slave.setupExperiment(startTime=0.0)
slave.enterInitializationMode()
if "v_start" in refs:
    slave.setReal([refs["v_start"]], [1.0])
slave.exitInitializationMode()
for n in range(20):
    slave.doStep(currentCommunicationPoint=n * 0.01, communicationStepSize=0.01)
output = "x1" if "x1" in refs else "Q"
print(json.dumps({"value": slave.getReal([refs[output]])[0], "numpy": sys.modules.get("numpy") is not None}))
slave.terminate()
slave.freeInstance()
"""


@pytest.mark.parametrize("model", ["ContactPlant", "BangBangController"])
def test_each_fmu_runs_with_numpy_and_scipy_unimportable(built_fmus, model):
    done = subprocess.run([sys.executable, "-c", RUN_WITHOUT_NUMPY_AND_SCIPY, str(built_fmus[model])],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert math.isfinite(result["value"]) and result["numpy"] is False


def _code(path) -> str:
    """The module's code without its docstring (which names the other copy)."""
    tree = ast.parse(path.read_text())
    body = tree.body[1:] if isinstance(tree.body[0], ast.Expr) else tree.body
    return ast.dump(ast.Module(body=body, type_ignores=[]))


@pytest.mark.parametrize("pair", SHARED_PAIRS, ids=lambda pair: pair[0])
def test_the_copies_each_fmu_ships_are_the_same_code(pair):
    from harness.fmu_sources import FMU_SRC

    plant, controller = (FMU_SRC / path for path in pair)
    assert _code(plant) == _code(controller), f"{plant.name} and {controller.name} differ"

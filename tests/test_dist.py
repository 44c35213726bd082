"""dist/ holds the FMUs users import: they must be what build_fmu.py makes of the current fmu_src/."""

from __future__ import annotations

import re
import zipfile

import pytest

import build_fmu


def normalized_description(fmu) -> str:
    with zipfile.ZipFile(fmu) as archive:
        text = archive.read("modelDescription.xml").decode("utf-8")
    return re.sub(r'(guid|generationDateAndTime)="[^"]*"', r'\1=""', text)


def shipped_sources(fmu) -> dict[str, bytes]:
    with zipfile.ZipFile(fmu) as archive:
        return {name: archive.read(name) for name in archive.namelist()
                if name.startswith("resources/") and name.endswith(".py") and "/pythonfmu/" not in name}


@pytest.mark.parametrize("model", build_fmu.MODELS, ids=lambda model: model.name)
def test_dist_fmu_is_up_to_date(model, built_fmus):
    committed = build_fmu.DIST / f"{model.name}.fmu"
    assert committed.exists(), f"{committed} is missing: run `python build_fmu.py`"
    fresh = built_fmus[model.name]
    stale = "dist/ is stale against fmu_src/: run `python build_fmu.py` and commit dist/"
    assert shipped_sources(committed) == shipped_sources(fresh), stale
    assert normalized_description(committed) == normalized_description(fresh), stale


LOAD_AN_FMU_THEN_BUILD = """
import sys, zipfile
sys.path.insert(0, {root!r})
{first}
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
md = read_model_description({fmu!r})
slave = FMU2Slave(guid=md.guid, unzipDirectory=extract({fmu!r}), modelIdentifier="ContactPlant", instanceName="x")
slave.instantiate()  # imports the pythonfmu shipped in the FMU, unless the installed one came first
import build_fmu
try:
    built = build_fmu.build(build_fmu.MODELS[0], __import__("pathlib").Path({dest!r}))
except RuntimeError as error:
    print("REFUSED", error)
else:
    print("BINARIES", [n for n in zipfile.ZipFile(built).namelist() if n.startswith("binaries/")])
"""


@pytest.mark.parametrize("first", ["", "import harness.master"])
def test_building_after_an_fmu_was_loaded_never_makes_an_fmu_without_binaries(tmp_path, first):
    import subprocess
    import sys

    script = LOAD_AN_FMU_THEN_BUILD.format(root=str(build_fmu.ROOT), first=first,
                                           fmu=str(build_fmu.DIST / "ContactPlant.fmu"), dest=str(tmp_path))
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120).stdout
    if first:
        assert "BINARIES" in out and "/ContactPlant." in out, out
    else:
        assert "REFUSED" in out and "has no FMU binaries" in out, out

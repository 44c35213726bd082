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

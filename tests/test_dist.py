"""dist/ holds the FMUs users import: they must be what build_fmu.py makes of the current fmu_src/."""

from __future__ import annotations

import io
import re
import zipfile

import pytest

import build_fmu

FMUS = [*(f"{model.name}.fmu" for model in build_fmu.MODELS),
        *(f"{build_fmu.FMI3_FOLDER}/{model.name}.fmu" for model in build_fmu.FMI3_MODELS)]


@pytest.fixture(scope="module")
def built_dist(built_fmus, built_fmi3_fmus):
    """What ``python build_fmu.py`` writes, from the current sources, in a temporary folder."""
    dest = built_fmus[build_fmu.MODELS[0].name].parent
    if not (dest / build_fmu.SSP_NAME).exists():
        build_fmu.build_ssp(dest, built_fmus)
    return dest


def archive_content(archive_file) -> list[tuple]:
    """Every member of a zip as (name, date, permissions, content), in archive order, an FMU inside an SSP
    by its own members: what the archive holds, whatever the zlib at hand makes of it compressed."""
    with zipfile.ZipFile(archive_file) as archive:
        return [(info.filename, info.date_time, info.external_attr >> 16,
                 archive_content(io.BytesIO(archive.read(info))) if info.filename.endswith(".fmu")
                 else archive.read(info))
                for info in archive.infolist()]


def differences(committed, fresh) -> list[str]:
    old, new = archive_content(committed), archive_content(fresh)
    if old == new:
        return []
    old_members, new_members = ({name: rest for name, *rest in content} for content in (old, new))
    return [name for name in sorted(set(old_members) | set(new_members))
            if old_members.get(name) != new_members.get(name)] or ["the member order"]


@pytest.mark.parametrize("name", [*FMUS, build_fmu.SSP_NAME])
def test_dist_is_what_build_fmu_makes_of_the_sources(name, built_dist):
    committed = build_fmu.DIST / name
    assert committed.exists(), f"{committed} is missing: run `python build_fmu.py`"
    changed = differences(committed, built_dist / name)
    assert not changed, f"dist/{name} is stale against fmu_src/ (differs in {changed}): " \
                        "run `python build_fmu.py` and commit dist/"


def test_building_twice_gives_the_same_bytes(tmp_path, built_dist):
    assert build_fmu.main(["--dest", str(tmp_path)]) == 0
    for name in [*FMUS, build_fmu.SSP_NAME]:
        assert (tmp_path / name).read_bytes() == (built_dist / name).read_bytes(), name


def rewritten(fmu, path, change: dict[str, bytes]):
    """A copy of ``fmu`` at ``path`` with the members in ``change`` replaced, in reversed member order."""
    with zipfile.ZipFile(fmu) as source, zipfile.ZipFile(path, "w") as target:
        for info in reversed(source.infolist()):
            target.writestr(info.filename, change.get(info.filename, source.read(info)))
    return path


def test_the_guid_and_bytes_follow_the_content_only(tmp_path, built_dist):
    from fmpy import read_model_description

    fmu = built_dist / f"{build_fmu.MODELS[0].name}.fmu"
    with zipfile.ZipFile(fmu) as archive:
        description = archive.read("modelDescription.xml").decode()
    guid = read_model_description(fmu).guid
    assert re.fullmatch(r"\{[0-9a-f-]{36}\}", guid) and "generationDateAndTime" not in description
    as_pythonfmu_writes_it = description.replace(guid, "5f6e5e3a-f73a-11f1-9cf9-02fc00000001").replace(
        "generationTool=", 'generationDateAndTime="2026-12-13T21:14:25+00:00" generationTool=')
    again = build_fmu.make_reproducible(rewritten(fmu, tmp_path / "again.fmu",
                                                  {"modelDescription.xml": as_pythonfmu_writes_it.encode()}))
    assert again.read_bytes() == fmu.read_bytes()

    source = next(name for name in zipfile.ZipFile(fmu).namelist() if name.endswith("_physics.py"))
    changed = build_fmu.make_reproducible(rewritten(fmu, tmp_path / "changed.fmu", {source: b"# changed\n"}))
    assert read_model_description(changed).guid != guid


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


@pytest.mark.parametrize("first", ["", "import harness.cosim.master"])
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


def test_the_fmi3_instantiation_token_and_bytes_follow_the_content_only(tmp_path, built_dist):
    """pythonfmu3 writes a random instantiationToken (uuid1) and the build time: both are rewritten."""
    from fmpy import read_model_description

    fmu = built_dist / FMUS[len(build_fmu.MODELS)]
    with zipfile.ZipFile(fmu) as archive:
        description = archive.read("modelDescription.xml").decode()
    token = read_model_description(fmu).guid
    assert 'fmiVersion="3.0"' in description and re.fullmatch(r"\{[0-9a-f-]{36}\}", token)
    assert "generationDateAndTime" not in description
    as_pythonfmu3_writes_it = description.replace(token, "5f6e5e3a-f73a-11f1-9cf9-02fc00000001").replace(
        "generationTool=", 'generationDateAndTime="2026-12-13T21:14:25+00:00" generationTool=')
    again = build_fmu.make_reproducible(rewritten(fmu, tmp_path / "again.fmu",
                                                  {"modelDescription.xml": as_pythonfmu3_writes_it.encode()}))
    assert again.read_bytes() == fmu.read_bytes()
    source = next(name for name in zipfile.ZipFile(fmu).namelist() if name.endswith("_physics.py"))
    changed = build_fmu.make_reproducible(rewritten(fmu, tmp_path / "changed.fmu", {source: b"# changed\n"}))
    assert read_model_description(changed).guid != token

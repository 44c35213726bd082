"""Build every FMU of ``fmu_src/`` into ``dist/``.

    python build_fmu.py                  # all models, both editions
    python build_fmu.py ContactPlant     # only the ones named (both editions)
    python build_fmu.py --dest some/dir  # elsewhere

Each model is built twice: the FMI 2.0 Co-Simulation edition with PythonFMU into ``dist/``, and the FMI 3.0
edition (Model Exchange and Co-Simulation in one FMU) with pythonfmu3 into ``dist/fmi3/``, with the same model
identifier.  After the FMUs, ``dist/ApproachAndTouch.ssp`` is written from the two FMI 2.0 FMUs in the
destination folder (the coupled system as an SSP 1.0 package, see ``harness/scenario_ssp.py``).

Each model is one folder of ``fmu_src/``: its slave for each edition plus the modules it ships, every one under
a name unique to that model (two FMUs in one process that ship a module of the same name share it: the two
editions of a model ship the same physics and schedule modules, from the same files).  The FMI 3.0 slave module
has a name of its own (``ContactPlantFmi3``): the binaries import the slave module by name, and one named like
the FMI 2.0 one would be the FMI 2.0 class in a process that loaded both.  ``fmu_src/model_description.py``
completes the modelDescription.xml at build time and is not shipped.

Builds are reproducible: the same sources (and the same PythonFMU and pythonfmu3) give byte-identical FMUs and
SSP.  Both builders write a random GUID (instantiationToken in FMI 3.0), the build time and the zip members in
file-system order; each FMU is rewritten with a GUID derived from the FMU's content, no generationDateAndTime
(optional in FMI 2.0 and 3.0; set SOURCE_DATE_EPOCH to have one), and members in a fixed order with fixed dates
and permissions.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import re
import sys
import time
import uuid
import zipfile
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent
FMU_SRC = ROOT / "fmu_src"
DIST = ROOT / "dist"
SSP_NAME = "ApproachAndTouch.ssp"  # plant + controller as an SSP system, built after the FMUs
ZIP_DATE = (1980, 1, 1, 0, 0, 0)  # the earliest date a zip entry can hold
# Name-based (uuid5) GUIDs from the SHA-256 of an FMU's content live in this namespace.
GUID_NAMESPACE = uuid.uuid5(uuid.NAMESPACE_URL, "https://github.com/approach-and-touch-fmu/guid")
SSP_FIXED_STEP = 1e-3  # the SSP's second parameter set keeps one impact in fixed-step hosts up to this step [s]


FMI3_FOLDER = "fmi3"  # the FMI 3.0 editions, under the destination folder
# pythonfmu3 0.3.4 writes canHandleVariableCommunicationStepSize (CS) and needsCompletedIntegratorStep (ME)
# with canSerializeFMUState's value unless they are passed explicitly; its binary implements no
# fmi3CompletedIntegratorStep of the slave's (it answers "no event" itself), nor event mode in CS, nor
# early return.
FMI3_OPTIONS = {"canGetAndSetFMUState": True, "canSerializeFMUState": True,
                "canHandleVariableCommunicationStepSize": True, "needsCompletedIntegratorStep": False}


@dataclass(frozen=True)
class Model:
    name: str  # model identifier, the FMU's file name and its slave class
    folder: str  # under fmu_src/
    modules: tuple[str, ...]  # modules shipped beside the slave, in resources/
    fmi_version: str = "2.0"
    slave_module: str = ""  # the slave's module, if not named as the model

    @property
    def slave(self) -> Path:
        return FMU_SRC / self.folder / f"{self.slave_module or self.name}.py"

    def destination(self, dest: Path) -> Path:
        """The folder the FMU is built into: ``dest`` for FMI 2.0, ``dest/fmi3`` for FMI 3.0."""
        return dest if self.fmi_version == "2.0" else dest / FMI3_FOLDER

    @property
    def project_files(self) -> list[Path]:
        return [FMU_SRC / self.folder / f"{module}.py" for module in self.modules]


MODELS = (
    Model("ContactPlant", "plant", ("contact_plant_physics", "contact_plant_pythonfmu", "contact_plant_roots")),
    Model("BangBangController", "controller",
          ("bangbang_design", "bangbang_pythonfmu", "bangbang_robust", "bangbang_roots",
           "bangbang_schedule")),
)
FMI3_MODELS = (
    Model("ContactPlant", "plant",
          ("contact_plant_me", "contact_plant_physics", "contact_plant_pythonfmu3", "contact_plant_roots"),
          fmi_version="3.0", slave_module="ContactPlantFmi3"),
    Model("BangBangController", "controller",
          ("bangbang_contact", "bangbang_design", "bangbang_pythonfmu3", "bangbang_robust", "bangbang_roots",
           "bangbang_schedule"),
          fmi_version="3.0", slave_module="BangBangControllerFmi3"),
)


def build(model: Model, dest: Path = DIST) -> Path:
    """Build ``model`` into ``model.destination(dest)``; returns the FMU's path."""
    if model.fmi_version == "3.0":
        import pythonfmu3 as package
        from pythonfmu3 import FmuBuilder

        options = FMI3_OPTIONS
    else:
        import pythonfmu as package
        from pythonfmu import FmuBuilder

        options = {"canGetAndSetFMUstate": True, "canSerializeFMUstate": True}
    if not FmuBuilder.has_binary():
        name = package.__name__
        raise RuntimeError(
            f"{name} was imported from {Path(package.__file__).parent}, which has no FMU binaries for "
            f"this platform (a copy shipped inside an FMU, imported when that FMU was loaded?): import the "
            f"installed {name} before loading any FMU"
        )

    dest = model.destination(dest)
    dest.mkdir(parents=True, exist_ok=True)
    for folder in (FMU_SRC, FMU_SRC / model.folder):
        if str(folder) not in sys.path:
            sys.path.insert(0, str(folder))
    # PythonFMU takes the FMU's path, pythonfmu3 the folder (it names the FMU after the model identifier)
    target = dest if model.fmi_version == "3.0" else dest / f"{model.name}.fmu"
    fmu = FmuBuilder.build_FMU(model.slave, dest=target, project_files=model.project_files, **options)
    return make_reproducible(Path(fmu))


_GUID = re.compile(rb'\b(guid|instantiationToken)="[^"]*"')
_GENERATION_DATE = re.compile(rb'\s+generationDateAndTime="[^"]*"')


def make_reproducible(fmu: Path) -> Path:
    """Rewrite ``fmu`` in place so that its bytes depend on its content only (see the module docstring)."""
    with zipfile.ZipFile(fmu) as archive:
        members = {info.filename: archive.read(info) for info in archive.infolist() if not info.is_dir()}
    description = _GENERATION_DATE.sub(b"", members.pop("modelDescription.xml"))
    found = _GUID.search(description)
    if found is None:
        raise ValueError(f"{fmu}: modelDescription.xml has no guid or instantiationToken attribute")
    empty = found.group(1) + b'=""'
    description = _GUID.sub(empty, description, count=1)
    epoch = os.environ.get("SOURCE_DATE_EPOCH")
    if epoch:
        stamp = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(int(epoch)))
        description = description.replace(empty, empty + f' generationDateAndTime="{stamp}"'.encode(), 1)
    digest = hashlib.sha256()
    for name in sorted(members):
        digest.update(f"{name}\0{len(members[name])}\0".encode())
        digest.update(members[name])
    digest.update(description)
    guid = uuid.uuid5(GUID_NAMESPACE, digest.hexdigest())
    members["modelDescription.xml"] = description.replace(empty, empty[:-1] + f'{{{guid}}}"'.encode(), 1)

    partial = fmu.with_name(fmu.name + ".partial")
    with zipfile.ZipFile(partial, "w") as archive:
        for name in ["modelDescription.xml", *sorted(set(members) - {"modelDescription.xml"})]:
            entry = zipfile.ZipInfo(name, date_time=ZIP_DATE)
            entry.compress_type = zipfile.ZIP_DEFLATED
            entry.create_system = 3  # Unix, so that the permissions below are read as such
            executable = name.startswith("binaries/")
            entry.external_attr = (0o100755 if executable else 0o100644) << 16
            archive.writestr(entry, members[name], compresslevel=9)
    partial.replace(fmu)
    return fmu


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.replace("``", ""),
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    names = [model.name for model in MODELS]
    parser.add_argument("models", nargs="*", metavar="MODEL", help=f"models to build (default: all of {names})")
    parser.add_argument("--dest", type=Path, default=DIST, help="output folder (default: dist/)")
    args = parser.parse_args(argv)
    unknown = [name for name in args.models if name not in names]
    if unknown:
        parser.error(f"unknown model(s) {unknown}; known: {names}")
    for model in (*MODELS, *FMI3_MODELS):
        if not args.models or model.name in args.models:
            print(f"built {build(model, args.dest)}")
    fmus = {model.name: args.dest / f"{model.name}.fmu" for model in MODELS}
    if all(fmu.is_file() for fmu in fmus.values()):
        print(f"built {build_ssp(args.dest, fmus)}")
    return 0


def build_ssp(dest: Path, fmus: dict[str, Path]) -> Path:
    """The coupled system as an SSP 1.0 package, ``SSP_NAME`` beside the FMUs (the 4-step case, and a second
    parameter set designed for fixed-step hosts with a step up to ``SSP_FIXED_STEP``)."""
    from harness.scenario_ssp import approach_and_touch_ssp

    return approach_and_touch_ssp(dest / SSP_NAME, strategy=4, plant_fmu=fmus["ContactPlant"],
                                  controller_fmu=fmus["BangBangController"], fixed_step=SSP_FIXED_STEP)


if __name__ == "__main__":
    sys.exit(main())

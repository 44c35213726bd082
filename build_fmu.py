"""Build every FMU of ``fmu_src/`` into ``dist/``.

    python build_fmu.py                  # all models
    python build_fmu.py ContactPlant     # only the ones named
    python build_fmu.py --dest some/dir  # elsewhere

After the FMUs, ``dist/ApproachAndTouch.ssp`` is written from the two FMUs in the destination folder (the coupled
system as an SSP 1.0 package, see ``harness/ssp.py``).

Each model is one folder of ``fmu_src/``: its PythonFMU slave plus the modules it ships, every one under a name
unique to that FMU (two FMUs in one process that ship a module of the same name would share it).
``fmu_src/model_description.py`` completes the modelDescription.xml at build time and is not shipped.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent
FMU_SRC = ROOT / "fmu_src"
DIST = ROOT / "dist"
SSP_NAME = "ApproachAndTouch.ssp"  # plant + controller as an SSP system, built after the FMUs
SSP_FIXED_STEP = 1e-3  # the SSP's second parameter set keeps one impact in fixed-step hosts up to this step [s]


@dataclass(frozen=True)
class Model:
    name: str  # model identifier, the FMU's file name and its slave class
    folder: str  # under fmu_src/
    modules: tuple[str, ...]  # modules shipped beside the slave, in resources/

    @property
    def slave(self) -> Path:
        return FMU_SRC / self.folder / f"{self.name}.py"

    @property
    def project_files(self) -> list[Path]:
        return [FMU_SRC / self.folder / f"{module}.py" for module in self.modules]


MODELS = (
    Model("ContactPlant", "plant", ("contact_plant_physics",)),
    Model("BangBangController", "controller", ("bangbang_design", "bangbang_robust", "bangbang_schedule")),
)


def build(model: Model, dest: Path = DIST) -> Path:
    import pythonfmu
    from pythonfmu import FmuBuilder

    if not FmuBuilder.has_binary():
        raise RuntimeError(
            f"pythonfmu was imported from {Path(pythonfmu.__file__).parent}, which has no FMU binaries for "
            "this platform (a copy shipped inside an FMU, imported when that FMU was loaded?): import the "
            "installed pythonfmu before loading any FMU"
        )

    dest.mkdir(parents=True, exist_ok=True)
    for folder in (FMU_SRC, FMU_SRC / model.folder):
        if str(folder) not in sys.path:
            sys.path.insert(0, str(folder))
    return FmuBuilder.build_FMU(
        model.slave,
        dest=dest / f"{model.name}.fmu",
        project_files=model.project_files,
        canGetAndSetFMUstate=True,
        canSerializeFMUstate=True,
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    names = [model.name for model in MODELS]
    parser.add_argument("models", nargs="*", metavar="MODEL", help=f"models to build (default: all of {names})")
    parser.add_argument("--dest", type=Path, default=DIST, help="output folder (default: dist/)")
    args = parser.parse_args(argv)
    unknown = [name for name in args.models if name not in names]
    if unknown:
        parser.error(f"unknown model(s) {unknown}; known: {names}")
    for model in MODELS:
        if not args.models or model.name in args.models:
            print(f"built {build(model, args.dest)}")
    fmus = {model.name: args.dest / f"{model.name}.fmu" for model in MODELS}
    if all(fmu.is_file() for fmu in fmus.values()):
        print(f"built {build_ssp(args.dest, fmus)}")
    return 0


def build_ssp(dest: Path, fmus: dict[str, Path]) -> Path:
    """The coupled system as an SSP 1.0 package, ``SSP_NAME`` beside the FMUs (the 4-step case, and a second
    parameter set designed for fixed-step hosts with a step up to ``SSP_FIXED_STEP``)."""
    from harness.ssp import approach_and_touch_ssp

    return approach_and_touch_ssp(dest / SSP_NAME, strategy=4, plant_fmu=fmus["ContactPlant"],
                                  controller_fmu=fmus["BangBangController"], fixed_step=SSP_FIXED_STEP)


if __name__ == "__main__":
    sys.exit(main())

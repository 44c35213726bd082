"""Small FMI 2.0 FMUs written in C (``tests/cfmus/``), built with the system compiler against the FMI 2 headers
that FMPy ships: FMUs that are not PythonFMU ones, for the master's tests.  Co-Simulation, and Model Exchange
where :data:`INTERFACES` says so: ``BouncingBall`` has both (ME: states h, v, event indicator h), ``Ticker`` is
ME only (time events every ``period``, an event indicator on its input ``u``).  The FMI 3.0 ones are in
``c_fmus3.py``.  Like the Modelica Reference-FMUs, BouncingBall declares units and a DefaultExperiment (0 to 3 s,
step 0.01 s).

``python tests/c_fmus.py NAME ... [--dest DIR]`` builds them from the command line (the README does)."""

from __future__ import annotations

import math
import shutil
import subprocess
import sysconfig
import uuid
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

import fmpy

SOURCES = Path(__file__).resolve().parent / "cfmus"
HEADERS = Path(fmpy.__file__).resolve().parent / "c-code"


@dataclass(frozen=True)
class Var:
    name: str
    type: str  # Real, Integer, Enumeration, Boolean, String
    causality: str  # parameter, input, output, local
    vr: int
    start: object = None
    depends_on: tuple[str, ...] = ()  # outputs, derivatives: the variables they depend on directly
    derivative_of: str | None = None  # a state derivative (Model Exchange): the state's name
    variability: str | None = None  # default: fixed for parameters, continuous for Reals, else discrete
    unit: str | None = None  # Reals only
    initial: str | None = None  # default: exact for parameters, else not declared


MODELS: dict[str, list[Var]] = {
    "BouncingBall": [Var("h", "Real", "output", 0, unit="m"), Var("v", "Real", "output", 1, unit="m/s"),
                     Var("g", "Real", "parameter", 2, 9.81, unit="m/s2"), Var("e", "Real", "parameter", 3, 0.7),
                     Var("der_h", "Real", "local", 4, depends_on=("v",), derivative_of="h", unit="m/s"),
                     Var("der_v", "Real", "local", 5, derivative_of="v", unit="m/s2"),
                     Var("bounces", "Integer", "output", 0)],
    "Counter": [Var("count", "Integer", "output", 0), Var("limit", "Integer", "parameter", 1, 5)],
    "Gain": [Var("u", "Real", "input", 0, 0.0), Var("y", "Real", "output", 1, depends_on=("u",)),
             Var("k", "Real", "parameter", 2, 2.0)],
    "Ramp": [Var("y", "Real", "output", 0)],
    "NanAt": [Var("y", "Real", "output", 0), Var("t_nan", "Real", "parameter", 1, 0.35)],
    "LeakyReset": [Var("count", "Integer", "output", 0)],
    "Stair": [Var("counter", "Integer", "output", 0), Var("limit", "Integer", "parameter", 1, 10)],
    "Probe": [Var("u", "Real", "input", 0, 0.0), Var("y", "Real", "output", 1), Var("z", "Real", "local", 2)],
    "AllTypes": [Var("r_in", "Real", "input", 0, 0.0), Var("r_out", "Real", "output", 1),
                 Var("i_in", "Integer", "input", 0, 0), Var("i_out", "Integer", "output", 1),
                 Var("e_in", "Enumeration", "input", 2, 1), Var("e_out", "Enumeration", "output", 3),
                 Var("b_in", "Boolean", "input", 0, False), Var("b_out", "Boolean", "output", 1),
                 Var("s_in", "String", "input", 0, "start"), Var("s_out", "String", "output", 1)],
    "Ticker": [Var("u", "Real", "input", 0, 1.0), Var("t_touch", "Real", "output", 1, variability="discrete"),
               Var("period", "Real", "parameter", 2, 0.25),
               Var("ticks", "Integer", "output", 0), Var("u_sign", "Integer", "local", 1),
               Var("touched", "Boolean", "output", 0)],
}
INTERFACES: dict[str, tuple[str, ...]] = {"BouncingBall": ("CoSimulation", "ModelExchange"),
                                          "Ticker": ("ModelExchange",)}  # the others: CoSimulation
EVENT_INDICATORS = {"BouncingBall": 1, "Ticker": 1}  # Model Exchange models


# the DefaultExperiment of a model, as the Reference-FMUs declare one (attribute: value)
EXPERIMENTS: dict[str, dict[str, float]] = {"BouncingBall": {"startTime": 0.0, "stopTime": 3.0, "stepSize": 0.01}}
UNITS = {"m": {"m": 1}, "m/s": {"m": 1, "s": -1}, "m/s2": {"m": 1, "s": -2}}  # their UnitDefinitions


def _start(var: Var) -> str:
    if var.start is None:
        return ""
    if var.type == "Boolean":
        text = "true" if var.start else "false"
    else:
        text = str(var.start)
    return f" start={quoteattr(text)}"


def model_description(name: str, can_roll_back: bool, variables: list[Var] | None = None, like: str | None = None,
                      experiment: dict[str, float] | None = None) -> str:
    """``like``: the model whose variables (unless given), interfaces, event indicators and DefaultExperiment
    (unless ``experiment`` is given) are declared, under the identifier ``name``."""
    like = like or name
    variables = MODELS[like] if variables is None else variables
    index = {var.name: position for position, var in enumerate(variables, start=1)}
    scalars = []
    for var in variables:
        variability = var.variability or ("fixed" if var.causality == "parameter" else
                                          ("discrete" if var.type != "Real" else "continuous"))
        initial = var.initial or ("exact" if var.causality == "parameter" else None)
        initial = f' initial="{initial}"' if initial else ""
        declared = ' declaredType="Mode"' if var.type == "Enumeration" else ""
        derivative = f' derivative="{index[var.derivative_of]}"' if var.derivative_of else ""
        unit = f' unit="{var.unit}"' if var.unit else ""
        scalars.append(f'    <ScalarVariable name="{var.name}" valueReference="{var.vr}" causality="{var.causality}" '
                       f'variability="{variability}"{initial}>\n'
                       f"      <{var.type}{declared}{unit}{derivative}{_start(var)}/>\n    </ScalarVariable>")
    derivatives = [var for var in variables if var.derivative_of]
    initial_unknowns = "\n".join(f'      <Unknown index="{index[var.name]}"/>'
                                 for var in variables if var.causality == "output" or var in derivatives)

    def unknowns(chosen: list[Var]) -> str:
        return "\n".join(f'      <Unknown index="{index[var.name]}" '
                         f'dependencies="{" ".join(str(index[d]) for d in var.depends_on)}"/>' for var in chosen)

    outputs = unknowns([var for var in variables if var.causality == "output"])
    interfaces = INTERFACES.get(like, ("CoSimulation",))
    types = ('  <TypeDefinitions>\n    <SimpleType name="Mode">\n      <Enumeration>\n'
             '        <Item name="off" value="1"/>\n        <Item name="on" value="2"/>\n'
             '      </Enumeration>\n    </SimpleType>\n  </TypeDefinitions>\n')
    flag = "true" if can_roll_back else "false"
    used = sorted({var.unit for var in variables if var.unit})
    base = {unit: " ".join(f"{k}={quoteattr(str(v))}" for k, v in UNITS[unit].items()) for unit in used}
    units = "".join(f'    <Unit name="{unit}">\n      <BaseUnit {base[unit]}/>\n    </Unit>\n' for unit in used)
    units = f"  <UnitDefinitions>\n{units}  </UnitDefinitions>\n" if used else ""
    experiment = EXPERIMENTS.get(like) if experiment is None else experiment
    default = ("  <DefaultExperiment " + " ".join(f'{k}={quoteattr(str(v))}' for k, v in experiment.items()) + "/>\n"
               if experiment else "")
    state = f'canGetAndSetFMUstate="{flag}" canSerializeFMUstate="{flag}"'
    indicators = (f' numberOfEventIndicators="{EVENT_INDICATORS.get(like, 0)}"'
                  if "ModelExchange" in interfaces else "")
    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        f'<fmiModelDescription fmiVersion="2.0" modelName="{name}" guid="{{{uuid.uuid5(uuid.NAMESPACE_URL, name)}}}" '
        f'generationTool="tests/c_fmus.py" variableNamingConvention="flat"{indicators}>\n'
        + (f'  <ModelExchange modelIdentifier="{name}" {state}/>\n' if "ModelExchange" in interfaces else "")
        + (f'  <CoSimulation modelIdentifier="{name}" canHandleVariableCommunicationStepSize="true" {state}/>\n'
           if "CoSimulation" in interfaces else "")
        + units + (types if any(var.type == "Enumeration" for var in variables) else "") + default
        + "  <ModelVariables>\n" + "\n".join(scalars) + "\n  </ModelVariables>\n"
        "  <ModelStructure>\n    <Outputs>\n" + outputs + "\n    </Outputs>\n"
        + ("    <Derivatives>\n" + unknowns(derivatives) + "\n    </Derivatives>\n" if derivatives else "")
        + "    <InitialUnknowns>\n" + initial_unknowns + "\n    </InitialUnknowns>\n  </ModelStructure>\n"
        "</fmiModelDescription>\n"
    )


def platform_folder() -> str:
    machine = sysconfig.get_platform()
    if machine.startswith("linux") and machine.endswith("x86_64"):
        return "linux64"
    raise RuntimeError(f"the C test FMUs are built for x86_64 Linux only, not {machine}")


def compiler() -> str | None:
    return shutil.which("cc") or shutil.which("gcc")


def build(name: str, dest: Path, can_roll_back: bool = True, code: str | None = None,
          variables: list[Var] | None = None, like: str | None = None,
          experiment: dict[str, float] | None = None) -> Path:
    """Compile ``tests/cfmus/<name>.c`` and package it as ``dest/<name>.fmu`` (or ``<name>NoRollback.fmu``).

    ``code`` and ``variables``: a model of the test's own (its C text, which includes ``fmu_frame.c``, and its
    variables) instead of one of ``MODELS``; the source is written into ``dest``.  ``like``: declared with the
    variables (unless given), interfaces, event indicators and DefaultExperiment of that model of ``MODELS``;
    ``experiment``: another DefaultExperiment (attribute: value)."""
    cc = compiler()
    if cc is None:
        raise RuntimeError("no C compiler (cc or gcc) on PATH: install gcc to build the C test FMUs")
    folder = dest / f"{name}{'' if can_roll_back else 'NoRollback'}"
    binaries = folder / "binaries" / platform_folder()
    binaries.mkdir(parents=True, exist_ok=True)
    library = binaries / f"{name}.so"
    source = SOURCES / f"{name}.c"
    if code is not None:
        source = dest / f"{name}.c"
        source.write_text(code)
    subprocess.run([cc, "-shared", "-fPIC", "-O1", "-Wall", "-Werror", f"-I{HEADERS}", f"-I{SOURCES}",
                    f"-DCAN_ROLL_BACK={int(can_roll_back)}", "-o", str(library), str(source), "-lm"],
                   check=True, capture_output=True, text=True)
    (folder / "modelDescription.xml").write_text(model_description(name, can_roll_back, variables, like, experiment))
    fmu = dest / f"{folder.name}.fmu"
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.write(folder / "modelDescription.xml", "modelDescription.xml")
        archive.write(library, f"binaries/{platform_folder()}/{name}.so")
    return fmu


BALL_G, BALL_E, BALL_H0 = 9.81, 0.7, 1.0  # BouncingBall's start values (g, e, h)
BALL_REST_SPEED = 0.01  # m/s (BouncingBall.c's REST_SPEED)


def bounce_times(stop: float, h0: float = BALL_H0, g: float = BALL_G, e: float = BALL_E,
                 rest_speed: float = BALL_REST_SPEED) -> list[float]:
    """The ball's impacts before ``stop``, in closed form: the first after sqrt(2 h0 / g), then 2 v_n / g apart,
    v shrinking by e each time; none after the one that leaves slower than rest_speed (with the start values:
    18 bounces, the last at 2.55 s).  BouncingBall3 (c_fmus3.py) bounces the same way."""
    t, v, times = math.sqrt(2 * h0 / g), math.sqrt(2 * g * h0), []
    while t < stop:
        times.append(t)
        v *= e
        if v < rest_speed:
            break
        t += 2 * v / g
    return times


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(prog="python tests/c_fmus.py", description="build C test FMUs of tests/cfmus/")
    parser.add_argument("names", nargs="+", choices=sorted(MODELS), metavar="NAME",
                        help=f"one of {', '.join(sorted(MODELS))}")
    parser.add_argument("--dest", type=Path, default=Path("."), help="the folder for the FMUs (default: here)")
    options = parser.parse_args()
    with __import__("tempfile").TemporaryDirectory() as scratch:
        for model in options.names:
            built = build(model, Path(scratch))
            options.dest.mkdir(parents=True, exist_ok=True)
            print(f"wrote {shutil.move(str(built), options.dest / built.name)}")

"""Small FMI 3.0 FMUs written in C (``tests/cfmus/*3.c`` on the frame ``tests/cfmus/fmu3_frame.c``), Model
Exchange and Co-Simulation, built with the system compiler against the FMI 3 headers that FMPy ships.

Each model's variables are declared once, here: :func:`build` writes both the modelDescription.xml and the C
header ``variables.h`` (the struct of the variables, named as they are, their value references, types, start
values and when they may be set) from the same list, so the two cannot disagree.

The FMUs (:data:`MODELS`; value references in :data:`MODELS` ``[name].variables``, ``time`` is 0 in each):

- ``BouncingBall3`` (ME and CS, state get/set, units): states ``h`` (m), ``v`` (m/s), outputs with them;
  parameters ``g``, ``e``, ``v_min`` (a bounce leaving slower than ``v_min`` leaves the ball resting); output
  ``bounces``.  ME: one event indicator (``h``).  CS: exact between bounces; with ``earlyReturnAllowed`` doStep
  returns at each bounce (``earlyReturn`` true, ``lastSuccessfulTime`` the bounce, handled), with
  ``eventModeUsed`` too it returns there before the bounce with ``eventHandlingNeeded``.
  ``build("BouncingBall3", dest, early_return=False)`` never returns early (``mightReturnEarlyFromDoStep`` false).
- ``Counter3`` (ME and CS): ``count`` ends the simulation at ``limit``: CS counts doSteps, ME time events at
  1, 2, 3 ... s.
- ``AllTypes3`` (ME and CS): ``<type>_in`` -> ``<type>_out`` for every FMI 3.0 type, direct feedthrough, and
  ``array_in`` -> ``array_out`` (Float64, 3 elements).
- ``Ticker3`` (ME only, no continuous states): ``ticks`` counts time events every ``period`` (0.25 s); the event
  indicator ``z`` is the input ``u``; ``touched`` latches (and ``t_touch`` records) u's first fall through 0.
- ``build("BouncingBall3", dest, identifier="NoState3", can_get_and_set_state=False)``: the ball without state
  access (the conftest fixture's ``NoState3``).

The ball's closed forms, for references that share no code with the C: ``bounce_times(stop)`` (c_fmus.py's:
BouncingBall3 bounces as BouncingBall does) and :func:`ball_state` (h, v, bounces at a time).
"""

from __future__ import annotations

import math
import subprocess
import uuid
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

from c_fmus import BALL_E, BALL_G, BALL_H0, BALL_REST_SPEED, HEADERS, SOURCES, bounce_times, compiler

PLATFORM = "x86_64-linux"  # FMI 3.0's platform tuple (c_fmus builds for x86_64 Linux only as well)
CAPACITY = 256  # bytes of a String (with its terminating zero) or Binary variable (fmu3_frame.c)

C_TYPES = {"Float32": "fmi3Float32", "Float64": "fmi3Float64", "Int8": "fmi3Int8", "UInt8": "fmi3UInt8",
           "Int16": "fmi3Int16", "UInt16": "fmi3UInt16", "Int32": "fmi3Int32", "UInt32": "fmi3UInt32",
           "Int64": "fmi3Int64", "UInt64": "fmi3UInt64", "Boolean": "fmi3Boolean", "String": "char",
           "Binary": "Bytes", "Enumeration": "fmi3Int64"}
UNITS = {"m": {"m": 1}, "m/s": {"m": 1, "s": -1}, "m/s2": {"m": 1, "s": -2}, "s": {"s": 1}}
MODE_ITEMS = (("off", 1), ("on", 2))  # the items of the enumeration type Mode (AllTypes3)


@dataclass(frozen=True)
class Var:
    name: str
    type: str  # a key of C_TYPES
    causality: str  # independent, parameter, input, output, local
    vr: int
    start: object = None  # a value, or a tuple of them for an array; bytes for a Binary
    variability: str | None = None  # default: fixed for parameters, continuous for floats, else discrete
    unit: str | None = None
    shape: tuple[int, ...] = ()
    depends_on: tuple[str, ...] = ()  # outputs, derivatives, event indicators: what they depend on directly
    derivative_of: str | None = None  # a derivative: the state it is the derivative of

    @property
    def size(self) -> int:
        return math.prod(self.shape)

    @property
    def initial(self) -> str | None:
        if self.causality in ("independent", "input"):
            return None
        return "exact" if self.start is not None else "calculated"

    @property
    def settable(self) -> str:
        """When fmu3_frame.c lets it be set: inputs and tunable parameters always; other variables with a start
        value (fixed parameters, states' start values) before fmi3ExitInitializationMode; the rest never."""
        if self.causality == "input" or (self.causality == "parameter" and self.variability == "tunable"):
            return "SET_ALWAYS"
        return "SET_BEFORE_INITIALIZED" if self.start is not None else "SET_NEVER"


@dataclass(frozen=True)
class Model:
    source: str  # tests/cfmus/<source>.c
    variables: tuple[Var, ...]
    interfaces: tuple[str, ...] = ("ModelExchange", "CoSimulation")
    event_indicators: tuple[str, ...] = ()
    might_return_early: bool = False
    has_event_mode: bool = False
    default_experiment: dict[str, float] | None = None

    def var(self, name: str) -> Var:
        return next(v for v in self.variables if v.name == name)

    @property
    def derivatives(self) -> tuple[Var, ...]:
        return tuple(v for v in self.variables if v.derivative_of is not None)


TIME = Var("time", "Float64", "independent", 0, unit="s")

_TYPES = ("Float32", "Float64", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64", "Boolean",
          "String", "Binary", "Enumeration")
_STARTS = {"Float32": 0.5, "Float64": 1.5, "Int8": -8, "UInt8": 8, "Int16": -16, "UInt16": 16, "Int32": -32,
           "UInt32": 32, "Int64": -64, "UInt64": 64, "Boolean": False, "String": "start", "Binary": b"\x00\xff",
           "Enumeration": 1}


def _all_types() -> tuple[Var, ...]:
    variables = []
    for position, kind in enumerate(_TYPES):
        name = kind.lower()
        variables += [Var(f"{name}_in", kind, "input", 2 * position + 1, _STARTS[kind]),
                      Var(f"{name}_out", kind, "output", 2 * position + 2, depends_on=(f"{name}_in",))]
    first = 2 * len(_TYPES) + 1
    return (*variables, Var("array_in", "Float64", "input", first, (1.0, 2.0, 3.0), shape=(3,)),
            Var("array_out", "Float64", "output", first + 1, shape=(3,), depends_on=("array_in",)))


MODELS: dict[str, Model] = {
    "BouncingBall3": Model(
        "BouncingBall3",
        (TIME,
         Var("h", "Float64", "output", 1, BALL_H0, unit="m", depends_on=("h",)),
         Var("der_h", "Float64", "local", 2, unit="m/s", depends_on=("v",), derivative_of="h"),
         Var("v", "Float64", "output", 3, 0.0, unit="m/s", depends_on=("v",)),
         Var("der_v", "Float64", "local", 4, unit="m/s2", derivative_of="v"),
         Var("g", "Float64", "parameter", 5, BALL_G, unit="m/s2"),
         Var("e", "Float64", "parameter", 6, BALL_E),
         Var("v_min", "Float64", "parameter", 7, BALL_REST_SPEED, unit="m/s"),
         Var("bounces", "Int32", "output", 8),
         Var("resting", "Boolean", "local", 9)),
        event_indicators=("h",), might_return_early=True, has_event_mode=True,
        default_experiment={"startTime": 0.0, "stopTime": 3.0, "stepSize": 0.01}),
    "Counter3": Model(
        "Counter3",
        (TIME, Var("count", "Int32", "output", 1), Var("limit", "Int32", "parameter", 2, 5)),
        default_experiment={"startTime": 0.0, "stopTime": 10.0, "stepSize": 1.0}),
    "AllTypes3": Model("AllTypes3", (TIME, *_all_types())),
    "Ticker3": Model(
        "Ticker3",
        (TIME,
         Var("u", "Float64", "input", 1, 1.0),
         Var("z", "Float64", "local", 2, depends_on=("u",)),
         Var("period", "Float64", "parameter", 3, 0.25, unit="s"),
         Var("ticks", "Int32", "output", 4),
         Var("touched", "Boolean", "output", 5),
         Var("t_touch", "Float64", "output", 6, variability="discrete", unit="s"),
         Var("u_sign", "Int32", "local", 7)),
        interfaces=("ModelExchange",), event_indicators=("z",),
        default_experiment={"startTime": 0.0, "stopTime": 1.0, "stepSize": 0.01}),
}


def _variability(var: Var) -> str:
    if var.variability is not None:
        return var.variability
    if var.causality == "parameter":
        return "fixed"
    return "continuous" if var.type in ("Float32", "Float64") else "discrete"


def _xml_value(kind: str, value: object) -> str:
    if kind == "Boolean":
        return "true" if value else "false"
    if kind in ("Float32", "Float64"):
        return repr(float(value))
    return str(value)


def _variable_xml(var: Var, model: Model) -> str:
    attributes = (f'name="{var.name}" valueReference="{var.vr}" causality="{var.causality}" '
                  f'variability="{_variability(var)}"')
    if var.initial is not None:
        attributes += f' initial="{var.initial}"'
    if var.type == "Enumeration":
        attributes += ' declaredType="Mode"'
    if var.unit is not None:
        attributes += f' unit="{var.unit}"'
    if var.type == "Binary":
        attributes += f' maxSize="{CAPACITY}"'
    if var.derivative_of is not None:
        attributes += f' derivative="{model.var(var.derivative_of).vr}"'
    children = [f'      <Dimension start="{n}"/>' for n in var.shape]
    values = var.start if var.shape else (var.start,)
    if var.start is not None and var.type in ("String", "Binary"):
        children = [f"      <Start value={quoteattr(v.hex() if var.type == 'Binary' else v)}/>"
                    for v in values] + children
    elif var.start is not None:
        attributes += f" start={quoteattr(' '.join(_xml_value(var.type, v) for v in values))}"
    if not children:
        return f"    <{var.type} {attributes}/>"
    return f"    <{var.type} {attributes}>\n" + "\n".join(children) + f"\n    </{var.type}>"


def _unknown(element: str, var: Var, model: Model) -> str:
    if element == "InitialUnknown":  # no dependencies attribute: on every known (parameters, start values too)
        return f'    <{element} valueReference="{var.vr}"/>'
    dependencies = " ".join(str(model.var(name).vr) for name in var.depends_on)
    return f'    <{element} valueReference="{var.vr}" dependencies="{dependencies}"/>'


def identifier_of(name: str, *, can_get_and_set_state: bool = True, early_return: bool = True) -> str:
    return name + ("" if can_get_and_set_state else "NoState") + (
        "" if early_return or not MODELS[name].might_return_early else "NoEarlyReturn")


def model_description(name: str, identifier: str, *, can_get_and_set_state: bool = True,
                      early_return: bool = True) -> str:
    model = MODELS[name]
    state = "true" if can_get_and_set_state else "false"
    common = f'modelIdentifier="{identifier}" canGetAndSetFMUState="{state}" canSerializeFMUState="{state}"'
    interfaces = []
    if "ModelExchange" in model.interfaces:
        interfaces.append(f"  <ModelExchange {common}/>")
    if "CoSimulation" in model.interfaces:
        early = "true" if model.might_return_early and early_return else "false"
        event_mode = "true" if model.has_event_mode else "false"
        interfaces.append(f'  <CoSimulation {common} canHandleVariableCommunicationStepSize="true" '
                          f'mightReturnEarlyFromDoStep="{early}" hasEventMode="{event_mode}"/>')
    units = sorted({v.unit for v in model.variables if v.unit is not None})
    unit_xml = ""
    if units:
        unit_xml = "  <UnitDefinitions>\n" + "".join(
            f'    <Unit name="{unit}">\n      <BaseUnit '
            + " ".join(f'{base}="{power}"' for base, power in UNITS[unit].items()) + "/>\n    </Unit>\n"
            for unit in units) + "  </UnitDefinitions>\n"
    types = ""
    if any(v.type == "Enumeration" for v in model.variables):
        types = ('  <TypeDefinitions>\n    <EnumerationType name="Mode">\n'
                 + "".join(f'      <Item name="{item}" value="{value}"/>\n' for item, value in MODE_ITEMS)
                 + "    </EnumerationType>\n  </TypeDefinitions>\n")
    experiment = ""
    if model.default_experiment:
        experiment = ("  <DefaultExperiment " + " ".join(f'{k}="{v!r}"' for k, v in model.default_experiment.items())
                      + "/>\n")
    structure = [_unknown("Output", v, model) for v in model.variables if v.causality == "output"]
    structure += [_unknown("ContinuousStateDerivative", v, model) for v in model.derivatives]
    structure += [_unknown("InitialUnknown", v, model) for v in _initial_unknowns(model)]
    structure += [_unknown("EventIndicator", model.var(name), model) for name in model.event_indicators]
    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        f'<fmiModelDescription fmiVersion="3.0" modelName="{name}" '
        f'instantiationToken="{_token(identifier)}" generationTool="tests/c_fmus3.py" '
        'variableNamingConvention="flat">\n'
        + "\n".join(interfaces) + "\n" + unit_xml + types
        + '  <LogCategories>\n    <Category name="logEvents"/>\n    <Category name="logStatusError"/>\n'
        "  </LogCategories>\n" + experiment
        + "  <ModelVariables>\n" + "\n".join(_variable_xml(v, model) for v in model.variables)
        + "\n  </ModelVariables>\n"
        "  <ModelStructure>\n" + "\n".join(structure) + "\n  </ModelStructure>\n"
        "</fmiModelDescription>\n"
    )


def _initial_unknowns(model: Model) -> list[Var]:
    """FMI 3.0: the outputs, states and derivatives whose initial is calculated (or approx)."""
    states = {d.derivative_of for d in model.derivatives}
    return [v for v in model.variables if v.initial == "calculated" and
            (v.causality == "output" or v.derivative_of is not None or v.name in states)]


def _token(identifier: str) -> str:
    return f"{{{uuid.uuid5(uuid.NAMESPACE_URL, 'tests/c_fmus3.py/' + identifier)}}}"


def _c_value(kind: str, value: object) -> str:
    if kind == "Boolean":
        return "fmi3True" if value else "fmi3False"
    if kind in ("Float32", "Float64"):
        value = float(value)
        return "INFINITY" if value == math.inf else "-INFINITY" if value == -math.inf else repr(value)
    if kind.startswith("UInt"):
        return f"{int(value)}ULL"
    return f"{int(value)}LL"


def _c_bytes(data: bytes) -> str:
    return ", ".join(str(b) for b in data) or "0"


def variables_header(name: str, identifier: str, *, can_get_and_set_state: bool = True,
                     early_return: bool = True) -> str:
    """The C header ``variables.h`` of fmu3_frame.c for the model ``name``."""
    model = MODELS[name]
    fields, table, starts = [], [], []
    for var in model.variables:
        suffix = ("[CAPACITY]" if var.type == "String" else "")
        array = f"[{var.size}]" if var.shape else ""
        fields.append(f"    {C_TYPES[var.type]} {var.name}{array}{suffix};")
        table.append(f'    {{{var.vr}, "{var.name}", "{var.causality}", T_{var.type.upper()}, '
                     f"offsetof(Variables, {var.name}), {var.size}, {var.settable}}},")
        if var.start is None:
            continue
        values = var.start if var.shape else (var.start,)
        for index, value in enumerate(values):
            target = f"v->{var.name}" + (f"[{index}]" if var.shape else "")
            if var.type == "String":
                data = _c_bytes(value.encode() + bytes(1))
                starts.append(f"    {{ static const unsigned char s[] = {{{data}}}; memcpy({target}, s, "
                              f"sizeof s); }}")
            elif var.type == "Binary":
                starts.append(f"    {{ static const fmi3Byte b[] = {{{_c_bytes(value)}}}; memcpy({target}.data, b, "
                              f"{len(value)}); {target}.size = {len(value)}; }}")
            else:
                starts.append(f"    {target} = {_c_value(var.type, value)};")
    states = [model.var(d.derivative_of) for d in model.derivatives]
    n_indicators = sum(model.var(n).size for n in model.event_indicators)

    def offsets(variables: list[Var]) -> str:
        return ", ".join(f"offsetof(Variables, {v.name})" for v in variables) or "0"

    flags = {"HAS_MODEL_EXCHANGE": "ModelExchange" in model.interfaces,
             "HAS_CO_SIMULATION": "CoSimulation" in model.interfaces,
             "CAN_GET_AND_SET_STATE": can_get_and_set_state, "MIGHT_RETURN_EARLY": model.might_return_early and
             early_return, "HAS_EVENT_MODE": model.has_event_mode}
    return (
        f"/* Generated by tests/c_fmus3.py for {identifier} (model {name}): do not edit. */\n"
        f'#define MODEL_NAME "{identifier}"\n#define INSTANTIATION_TOKEN "{_token(identifier)}"\n'
        + "".join(f"#define {flag} {int(value)}\n" for flag, value in flags.items())
        + f"#define N_STATES {len(states)}\n#define N_EVENT_INDICATORS {n_indicators}\n\n"
        "typedef struct {\n" + "\n".join(fields) + "\n} Variables;\n\n"
        "static const VariableInfo VARIABLES[] = {\n" + "\n".join(table) + "\n};\n\n"
        f"static const size_t STATES[] = {{{offsets(states)}}};\n"
        f"static const size_t DERIVATIVES[] = {{{offsets(list(model.derivatives))}}};\n\n"
        "static void variables_start(Variables *v) {\n    memset(v, 0, sizeof *v);\n" + "\n".join(starts) + "\n}\n"
    )


def build(name: str, dest: Path, *, can_get_and_set_state: bool = True, early_return: bool = True,
          identifier: str | None = None) -> Path:
    """Compile ``tests/cfmus/<name>.c`` on fmu3_frame.c and package it as ``dest/<identifier>.fmu``.

    ``can_get_and_set_state=False``: no state access (declared false, the state functions refuse);
    ``early_return=False``: a model that might return early from doStep never does (declared false).
    ``identifier`` (the FMU's modelIdentifier and file name) defaults to the name with ``NoState`` /
    ``NoEarlyReturn`` appended for those variants."""
    cc = compiler()
    if cc is None:
        raise RuntimeError("no C compiler (cc or gcc) on PATH: install gcc to build the C test FMUs")
    flags = {"can_get_and_set_state": can_get_and_set_state, "early_return": early_return}
    identifier = identifier or identifier_of(name, **flags)
    folder = dest / identifier
    binaries = folder / "binaries" / PLATFORM
    binaries.mkdir(parents=True, exist_ok=True)
    (folder / "variables.h").write_text(variables_header(name, identifier, **flags))
    library = binaries / f"{identifier}.so"
    source = SOURCES / f"{MODELS[name].source}.c"
    done = subprocess.run([cc, "-shared", "-fPIC", "-O1", "-Wall", "-Wextra", "-Werror", f"-I{folder}",
                           f"-I{HEADERS}", f"-I{SOURCES}", "-o", str(library), str(source), "-lm"],
                          capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"{cc} could not compile {source} for {identifier}:\n{done.stderr}")
    (folder / "modelDescription.xml").write_text(model_description(name, identifier, **flags))
    fmu = dest / f"{identifier}.fmu"
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.write(folder / "modelDescription.xml", "modelDescription.xml")
        archive.write(library, f"binaries/{PLATFORM}/{identifier}.so")
    return fmu


def ball_state(t: float, h0: float = BALL_H0, g: float = BALL_G, e: float = BALL_E,
               v_min: float = BALL_REST_SPEED) -> tuple[float, float, int]:
    """(h, v, bounces) of BouncingBall3 at ``t`` (after the bounce, at a bounce instant), in closed form; its
    bounce instants are c_fmus.bounce_times (imported here)."""
    impacts = bounce_times(math.nextafter(t, math.inf), h0, g, e, v_min)
    if not impacts:
        return h0 - 0.5 * g * t * t, -g * t, 0
    speed = math.sqrt(2 * g * h0) * e ** len(impacts)
    if speed < v_min:
        return 0.0, 0.0, len(impacts)
    tau = t - impacts[-1]
    return speed * tau - 0.5 * g * tau * tau, speed - g * tau, len(impacts)

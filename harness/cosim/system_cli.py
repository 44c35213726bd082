"""Any system from the command line: ``--fmu``, ``--connect``, ``--event`` ... specs, and the checks made on a
``System`` before it runs (variables that exist, start values that can be set, connections that fit), from the
FMUs' model descriptions.  Every problem is a ``SpecError`` (a usage error) naming the bad text and what is
allowed.

Names are ``instance.variable``; a bare variable name is accepted where exactly one instance has a variable of
that name that fits (``qualify``): ``--start-values e 0.8`` is ``ball.e`` when only ``ball`` has an ``e``."""

from __future__ import annotations

import difflib
import math
import re
from dataclasses import replace
from pathlib import Path

from harness.cosim.connections import ConnectionCheckError, ConvertingConnection, check_connections
from harness.cosim.master import (
    CO_SIMULATION,
    INDICATOR_FAMILIES,
    INDICATOR_TYPES,
    MODEL_EXCHANGE,
    Connection,
    EventIndicator,
    Instance,
    System,
    article,
    connectable,
    family,
    settable,
)

_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
EVENT_SYNTAX = "INSTANCE.VAR[:rising|falling][@LEVEL]"
_DIRECTIONS = {"rising": 1, "falling": -1, "both": 0}


class SpecError(ValueError):
    """A command-line spec or a system that cannot run as given; the message names what is allowed."""


def parse_fmu_spec(text: str) -> tuple[str, Path]:
    """``NAME=PATH`` or ``PATH`` (NAME: the file's stem)."""
    name, equals, path = text.partition("=")
    if not equals:
        name, path = Path(text).stem, text
    if not path:
        raise SpecError(f"--fmu {text!r}: no file; allowed: [NAME=]PATH")
    if not _NAME.match(name):
        raise SpecError(f"--fmu {text!r}: instance name {name!r} is not an identifier (letters, digits, _); "
                        "allowed: [NAME=]PATH, e.g. ball=BouncingBall.fmu")
    return name, Path(path)


def parse_qualified(text: str, option: str) -> str:
    """A variable's name as given: ``instance.variable``, or a bare name that ``qualify`` resolves later."""
    instance, dot, variable = text.partition(".")
    if not text.strip() or (dot and (not instance or not variable)):
        raise SpecError(f"{option} {text!r}: allowed: INSTANCE.VAR, e.g. plant.Fc (or VAR where one instance has it)")
    return text


def close_hint(name: str, candidates, count: int = 3) -> str:
    """`` (close: a, b)`` for the candidates that look like ``name``, or ``""``."""
    close = difflib.get_close_matches(name, list(candidates), n=count, cutoff=0.6)
    return f" (close: {', '.join(close)})" if close else ""


def qualify(name: str, variables: dict[str, dict], option: str, fits=None, kind: str = "variable") -> str:
    """``name`` as ``instance.variable``: as given where it names an instance, else the one instance that has a
    variable of that name for which ``fits(variable)`` holds (a ``SpecError`` where none or several do)."""
    instance, dot, _ = name.partition(".")
    if dot and instance in variables:
        return name
    owners = [owner for owner, declared in variables.items()
              if name in declared and (fits is None or fits(declared[name]))]
    if len(owners) == 1:
        return f"{owners[0]}.{name}"
    if owners:
        raise SpecError(f"{option} {name!r} is ambiguous: {' or '.join(f'{owner}.{name}' for owner in owners)}; "
                        "write INSTANCE.VAR")
    fitting = [(owner, v) for owner, declared in variables.items() for v, variable in declared.items()
               if fits is None or fits(variable)]
    if dot:  # an instance that is not there (and no variable of the whole name)
        raise SpecError(f"{option} {name!r}: no instance {instance!r}{close_hint(instance, variables)}; "
                        f"instances: {', '.join(variables)}")
    close = difflib.get_close_matches(name, {v for _, v in fitting}, n=3, cutoff=0.6)
    hint = f" (close: {', '.join(f'{owner}.{v}' for owner, v in fitting if v in close)})" if close else ""
    raise SpecError(f"{option} {name!r}: no instance has {article(kind)} {kind} of that name{hint}; write "
                    f"INSTANCE.VAR, instances: {', '.join(variables)}")


def is_output(variable) -> bool:
    return variable.causality == "output"


def parse_event_spec(text: str) -> EventIndicator:
    """``ball.h``, ``ball.h:falling``, ``plant.Fc:rising@0.5``, ``ball.h@0.1``."""
    head, at, level_text = text.partition("@")
    variable, colon, direction_text = head.partition(":")
    parse_qualified(variable, "--event")
    if colon and direction_text not in _DIRECTIONS:
        raise SpecError(f"--event {text!r}: direction {direction_text!r}; allowed: rising, falling "
                        f"(none: both), as in {EVENT_SYNTAX}")
    level = 0.0
    if at:
        try:
            level = float(level_text)
        except ValueError:
            raise SpecError(f"--event {text!r}: level {level_text!r} is not a number; allowed: {EVENT_SYNTAX}") \
                from None
        if not math.isfinite(level):
            raise SpecError(f"--event {text!r}: level {level_text!r} must be finite; allowed: {EVENT_SYNTAX}")
    return EventIndicator(variable, _DIRECTIONS[direction_text] if colon else 0, level)


def plain_system(fmus: list[str], connections: list[list[str]], start_values: dict,
                 converting: list[list[str]] = ()) -> System:
    """The ``System`` of ``--fmu [NAME=]PATH ... --connect SRC DST ... --convert SRC DST ...`` with
    ``--start-values``."""
    instances: dict[str, Path] = {}
    for text in fmus:
        name, path = parse_fmu_spec(text)
        if name in instances:
            raise SpecError(f"--fmu {text!r}: instance name {name!r} is used twice; give each FMU a name of its "
                            "own with NAME=PATH")
        instances[name] = path
    per_instance: dict[str, dict] = {name: {} for name in instances}
    for qualified, value in start_values.items():
        instance, _, variable = qualified.partition(".")
        if instance not in per_instance or not variable:
            raise SpecError(f"--start-values {qualified!r}: names must be INSTANCE.VAR with an instance of "
                            f"--fmu; instances: {', '.join(instances)}")
        per_instance[instance][variable] = value
    links = [Connection(parse_qualified(source, "--connect"), parse_qualified(target, "--connect"))
             for source, target in connections]
    links += [ConvertingConnection(parse_qualified(source, "--convert"), parse_qualified(target, "--convert"))
              for source, target in converting]
    return System(instances=[Instance(name, path, per_instance[name]) for name, path in instances.items()],
                  connections=links)


def with_events(system: System, indicators: list[EventIndicator], time_events: list[str],
                event_hints: list[str]) -> System:
    """``system`` with more event indicators, time-event sources and event hints (those it has are kept)."""
    return replace(system, indicators=[*system.indicators, *indicators],
                   time_events=[*system.time_events, *(t for t in time_events if t not in system.time_events)],
                   event_hints=[*system.event_hints, *(h for h in event_hints if h not in system.event_hints)])


def with_interfaces(system: System, model_exchange: list[str]) -> System:
    """``system`` with the instances named in ``--model-exchange`` run through Model Exchange."""
    names = [instance.name for instance in system.instances]
    unknown = [name for name in model_exchange if name not in names]
    if unknown:
        raise SpecError(f"--model-exchange {unknown[0]}: no instance {unknown[0]!r}; instances: {', '.join(names)}")
    repeated = sorted({name for name in model_exchange if model_exchange.count(name) > 1})
    if repeated:
        raise SpecError(f"--model-exchange {repeated[0]}: given twice; allowed: each instance once")
    return replace(system, instances=[replace(instance, interface=MODEL_EXCHANGE) if instance.name in model_exchange
                                      else instance for instance in system.instances])


def check_interfaces(system: System) -> None:
    """Every instance's FMU has the interface it asks for (``SpecError`` naming the ones it has)."""
    from harness.cosim.archive import ArchiveError, read_model_description

    for instance in system.instances:
        if instance.interface is None:
            continue
        try:
            description = read_model_description(instance.fmu)
        except ArchiveError:  # model_variables has said why already
            continue
        has = [name for name, element in ((CO_SIMULATION, description.coSimulation),
                                          (MODEL_EXCHANGE, description.modelExchange)) if element is not None]
        if instance.interface not in has:
            option = "--model-exchange " + instance.name if instance.interface == MODEL_EXCHANGE else "the system"
            raise SpecError(f"{option}: {Path(instance.fmu).name} has no {instance.interface} interface; it has: "
                            f"{', '.join(has) or 'none'}")


def model_descriptions(system: System) -> dict[str, object]:
    """``{instance: ModelDescription}`` of every instance (FMPy's, read from its FMU through the archive's limits)."""
    from harness.cosim.archive import ArchiveError, check_fmu_file_name, read_model_description

    found = {}
    for instance in system.instances:
        path = Path(instance.fmu)
        if not path.is_file():
            raise SpecError(f"instance {instance.name!r}: FMU file {str(path)!r} does not exist")
        try:
            check_fmu_file_name(path.name, f"instance {instance.name!r}")
            found[instance.name] = read_model_description(path)
        except ArchiveError as error:  # anything that cannot be read within the limits is not an FMU for us
            raise SpecError(f"instance {instance.name!r}: {str(path)!r} is not a readable FMU: {error}") from None
    return found


def model_variables(system: System, descriptions: dict[str, object] | None = None) -> dict[str, dict]:
    """``{instance: {variable name: ModelVariable}}`` of every instance, from its FMU's model description."""
    descriptions = model_descriptions(system) if descriptions is None else descriptions
    return {name: {v.name: v for v in description.modelVariables} for name, description in descriptions.items()}


def unit_definitions(descriptions: dict[str, object]) -> dict[str, dict]:
    """``{instance: {unit name: Unit}}`` from the model descriptions."""
    return {name: {unit.name: unit for unit in (description.unitDefinitions or [])}
            for name, description in descriptions.items()}


def qualified_system(system: System, variables: dict[str, dict]) -> System:
    """``system`` with every connection, event indicator, time-event source and event hint named
    ``instance.variable`` (``qualify``: bare names where one instance has a fitting variable)."""
    def link(connection):
        return replace(connection, source=qualify(connection.source, variables, "--connect source", is_output,
                                                  "output"),
                       target=qualify(connection.target, variables, "--connect target", connectable,
                                      "input or tunable parameter"))

    return replace(system, connections=[link(c) for c in system.connections],
                   indicators=[replace(i, variable=qualify(i.variable, variables, "--event", is_output, "output"))
                               for i in system.indicators],
                   time_events=[qualify(t, variables, "--time-event", is_output, "output") for t in system.time_events],
                   event_hints=[qualify(h, variables, "--event-hint", is_output, "output") for h in system.event_hints])


def _describe(variable) -> str:
    return f"causality {variable.causality}, variability {variable.variability}"


def missing_variables(variables: dict[str, dict], names) -> list[str]:
    """Those of ``names`` (``instance.variable``) that no instance declares."""
    missing = []
    for qualified in names:
        instance, _, name = qualified.partition(".")
        if name not in variables.get(instance, {}):
            missing.append(qualified)
    return missing


def outputs_of(variables: dict[str, dict]) -> list[str]:
    """Every output, as the master records them (instance by instance, in declaration order)."""
    return [f"{instance}.{v.name}" for instance, declared in variables.items()
            for v in declared.values() if v.causality == "output"]


def check_system(system: System, variables: dict[str, dict], units: dict[str, dict] | None = None,
                 allow_unit_mismatch: bool = False) -> list[str]:
    """Every variable the system names exists with a causality that fits; every start value can be set; every
    connection fits (``harness.cosim.connections``: one source per input, matching types and units).  Returns
    the unit mismatches allowed by ``allow_unit_mismatch`` (one line each)."""
    known = ", ".join(variables)
    for qualified, role, causalities in (
            [(c.source, "--connect source", ("output",)) for c in system.connections]
            + [(c.target, "--connect target", ("input", "parameter")) for c in system.connections]  # (tunable)
            + [(i.variable, "--event", ("output",)) for i in system.indicators]
            + [(t, "--time-event", ("output",)) for t in system.time_events]
            + [(h, "--event-hint", ("output",)) for h in system.event_hints]):
        instance, _, name = qualified.partition(".")
        if instance not in variables:
            raise SpecError(f"{role} {qualified!r}: no instance {instance!r}{close_hint(instance, variables)}; "
                            f"instances: {known}")
        variable = variables[instance].get(name)
        if variable is None or variable.causality not in causalities:
            fitting = sorted(v.name for v in variables[instance].values() if v.causality in causalities)
            what = (f"no such variable{close_hint(name, fitting)}" if variable is None
                    else f"it is {_describe(variable)}")
            raise SpecError(f"{role} {qualified!r}: {what}; {' or '.join(causalities)} variables of "
                            f"{instance!r}: {', '.join(fitting) or 'none'}")
        if role == "--connect target" and not connectable(variable):
            fitting = sorted(v.name for v in variables[instance].values() if connectable(v))
            raise SpecError(f"{role} {qualified!r}: it is {_describe(variable)}, which can be set only before the "
                            f"run (give it with --start-values); inputs and tunable parameters of {instance!r}: "
                            f"{', '.join(fitting) or 'none'}")
        allowed = {"--event": INDICATOR_FAMILIES, "--time-event": ("real",), "--event-hint": ("real",)}.get(role)
        if allowed and (family(variable.type) not in allowed or variable.dimensions):
            kinds = ", ".join(INDICATOR_TYPES) if role == "--event" else "Real"
            raise SpecError(f"{role} {qualified!r}: it is {article(variable.type)} {variable.type}"
                            f"{' array' if variable.dimensions else ''}; allowed: {kinds} outputs (FMI 3.0: Float64, "
                            f"Float32{', the integer types, Enumeration, Boolean' if role == '--event' else ''}), "
                            "scalars")
    bound = [b.target for b in system.bindings]
    for instance in system.instances:
        names = [*instance.start_values, *(t.partition(".")[2] for t in bound if t.partition(".")[0] == instance.name)]
        for name in names:
            declared = variables[instance.name]
            variable = declared.get(name)
            if variable is not None and settable(variable):
                continue
            names = sorted(v.name for v in declared.values() if settable(v))
            what = (f"no such variable{close_hint(name, names)}" if variable is None
                    else f"{instance.name}.{name} has {_describe(variable)}")
            raise SpecError(f"start value {instance.name}.{name}: {what}, and cannot be set; settable variables "
                            f"of {instance.name!r}: {', '.join(names) or 'none'}")
    try:
        return check_connections(system.connections, variables, units, allow_unit_mismatch)
    except ConnectionCheckError as error:
        raise SpecError(str(error)) from None


def names_used(system: System) -> list[str]:
    """Every ``instance.variable`` the system connects, watches, binds or sets, in that order, once each."""
    names = [name for c in system.connections for name in (c.source, c.target)]
    names += [i.variable for i in system.indicators] + list(system.time_events) + list(system.event_hints)
    names += [name for b in system.bindings for name in (b.source, b.target)]
    names += [f"{i.name}.{variable}" for i in system.instances for variable in i.start_values]
    return list(dict.fromkeys(names))

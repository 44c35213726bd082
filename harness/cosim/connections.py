"""Checks on a system's connections before it runs: one source per input, types that match, units that agree.

The checks are pure functions of the connections and the variables' descriptions (FMPy's ``ModelVariable``s,
or anything with ``type``, ``unit`` and ``declaredType``), so that they can be tested on literal
descriptions.  ``check_connections`` raises ``ConnectionCheckError`` naming the offending pair; the master
calls it when it sets a system up, the command line before anything runs.

* **One source per input**: two connections into one input would leave the last one set winning.
* **Types**: an output goes into an input of the same FMI type (an FMI 2.0 Real is an FMI 3.0 Float64, an
  Integer an Int32).  A *converting* connection (``ConvertingConnection``, ``--convert SRC DST``) asks for a
  conversion that is exact (``exact_conversion``): an integer (up to 32 bits, or an FMI 2.0 Enumeration) or a
  Float32 into a Float64/Real, an integer of up to 16 bits into a Float32, an integer into a wider integer
  type, a Boolean into a number (0 or 1).  Nothing else converts: a real into an integer or a Boolean would
  round or truncate, a wider type into a narrower one could overflow, and a String or Binary holds text or
  bytes.
* **Units**: where both ends declare a unit (the variable's, or its declared type's) they must be the same
  unit: the same name, or two names whose ``UnitDefinitions`` give the same base units, factor and offset.
  A mismatch is an error unless allowed (``allow_unit_mismatch``, ``--allow-unit-mismatch``); then it is a
  warning naming both units.  Nothing is ever converted between units.  An end without a unit agrees with
  any.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from harness.cosim.variables import BOOLEAN, INTEGER, INTEGER_RANGES, REAL, family

SAME = {"Real": "Float64", "Integer": "Int32"}  # FMI 2.0 types that are an FMI 3.0 type under another name
# the integers every value of which a real type holds exactly (a double has 53 bits, a float 24)
EXACT_IN = {"Float64": 2**53, "Float32": 2**24}


class ConnectionCheckError(ValueError):
    """A connection that cannot run as given; the message names the pair and what is allowed."""


class UnitMismatchWarning(UserWarning):
    """A connection between two different units that was allowed to run (nothing is converted)."""


@dataclass(frozen=True)
class ConvertingConnection:
    """A connection that asks for an exact type conversion (one of ``CONVERSIONS``); used as
    ``harness.cosim.master.Connection`` is, with ``source`` and ``target``."""

    source: str  # "instance.output"
    target: str  # "instance.input"


def unit_of(variable) -> str | None:
    """The unit a real variable declares, on itself or on its declared type (None: none)."""
    if variable is None or family(getattr(variable, "type", None)) != REAL:
        return None
    declared = getattr(variable, "declaredType", None)
    return getattr(variable, "unit", None) or (getattr(declared, "unit", None) if declared is not None else None) \
        or None


def _base(definitions: Mapping[str, object] | None, unit: str):
    """The unit's base units, factor and offset from its definition, or None if it has none."""
    definition = (definitions or {}).get(unit)
    base = getattr(definition, "baseUnit", None)
    if base is None:
        return None
    return tuple(getattr(base, name, 0) for name in ("kg", "m", "s", "A", "K", "mol", "cd", "rad", "factor",
                                                       "offset"))


def same_unit(source: str, target: str, source_definitions=None, target_definitions=None) -> bool:
    """Whether two unit names are one unit: the same name, or the same base units, factor and offset in the
    FMUs' ``UnitDefinitions`` (``{name: Unit}``, each with a ``baseUnit``)."""
    if source == target:
        return True
    a, b = _base(source_definitions, source), _base(target_definitions, target)
    return a is not None and a == b


def exact_conversion(source_type: str, target_type: str) -> bool:
    """Whether every value of ``source_type`` has the same value in ``target_type``."""
    source, target = SAME.get(source_type, source_type), SAME.get(target_type, target_type)
    if family(source) == BOOLEAN:
        return family(target) in (REAL, INTEGER)
    if family(target) == REAL:
        if family(source) == REAL:
            return source == "Float32" and target == "Float64"
        if family(source) == INTEGER:
            low, high = INTEGER_RANGES["Integer" if source_type == "Enumeration" else source]
            return max(-low, high) <= EXACT_IN[target]
        return False
    if family(target) == INTEGER and family(source) == INTEGER:
        low, high = INTEGER_RANGES["Integer" if source_type == "Enumeration" else source]
        target_low, target_high = INTEGER_RANGES[target]
        return target_low <= low and high <= target_high
    return False


def type_problem(source_type: str, target_type: str, converting: bool) -> str | None:
    """Why an output of ``source_type`` cannot go into an input of ``target_type`` (None: it can)."""
    if SAME.get(source_type, source_type) == SAME.get(target_type, target_type):
        return None
    if exact_conversion(source_type, target_type):
        return None if converting else (
            f"types differ ({source_type} into {target_type}); this conversion is exact: ask for it with "
            "--convert SRC DST instead of --connect (Python: harness.cosim.connections.ConvertingConnection)")
    return (f"types differ ({source_type} into {target_type}) and no conversion is exact (exact ones: an integer "
            "into a real or a wider integer that holds every value, a Float32 into a Float64, a Boolean into a "
            "number)")


def _pair(connection) -> str:
    return f"{connection.source} -> {connection.target}"


def _variable(variables: Mapping[str, Mapping[str, object]], qualified: str):
    instance, _, name = qualified.partition(".")
    return variables.get(instance, {}).get(name)


def connection_problems(connections: Iterable, variables: Mapping[str, Mapping[str, object]],
                        unit_definitions: Mapping[str, Mapping[str, object]] | None = None
                        ) -> tuple[list[str], list[str]]:
    """``(errors, unit mismatches)``: one line each, naming the pair.

    ``variables``: ``{instance: {variable name: description}}``; ``unit_definitions``: ``{instance: {unit
    name: Unit}}``.  Connections naming a variable that is not there are left to the checks of names."""
    errors, mismatches = [], []
    into: dict[str, object] = {}
    for connection in connections:
        if connection.target in into:
            errors.append(f"{connection.target} has two sources, {into[connection.target].source} and "
                          f"{connection.source}: an input takes one connection (the last set would win)")
            continue
        into[connection.target] = connection
        source, target = _variable(variables, connection.source), _variable(variables, connection.target)
        if source is None or target is None:
            continue
        problem = type_problem(source.type, target.type, isinstance(connection, ConvertingConnection))
        if problem is not None:
            errors.append(f"connection {_pair(connection)}: {problem}")
            continue
        source_unit, target_unit = unit_of(source), unit_of(target)
        definitions = unit_definitions or {}
        if source_unit and target_unit and not same_unit(
                source_unit, target_unit, definitions.get(connection.source.partition(".")[0]),
                definitions.get(connection.target.partition(".")[0])):
            mismatches.append(f"connection {_pair(connection)}: units differ, {connection.source} is in "
                              f"{source_unit} and {connection.target} in {target_unit} (nothing is converted)")
    return errors, mismatches


def check_connections(connections: Iterable, variables: Mapping[str, Mapping[str, object]],
                      unit_definitions: Mapping[str, Mapping[str, object]] | None = None,
                      allow_unit_mismatch: bool = False) -> list[str]:
    """``ConnectionCheckError`` for the first problem of ``connection_problems``; a unit mismatch is one
    unless ``allow_unit_mismatch``, which returns the mismatches (one line each) instead."""
    errors, mismatches = connection_problems(connections, variables, unit_definitions)
    if errors:
        raise ConnectionCheckError(errors[0])
    if mismatches and not allow_unit_mismatch:
        raise ConnectionCheckError(f"{mismatches[0]}; allowed: the same unit at both ends, or "
                                   "--allow-unit-mismatch to run anyway")
    return mismatches


def check_instances(connections: Iterable, instances: Mapping[str, object]) -> None:
    """The master's check at set-up: ``instances`` maps each instance name to an object with ``variables``
    (``{name: ModelVariable}``) and ``description`` (its model description).  Errors raise
    ``ConnectionCheckError``; unit mismatches are warnings (``UnitMismatchWarning``, attributed to the line that
    called ``Master.simulate``), as the Python API has no flag for them (``warnings.simplefilter("error",
    UnitMismatchWarning)`` makes them errors)."""
    variables = {name: instance.variables for name, instance in instances.items()}
    definitions = {name: {unit.name: unit for unit in getattr(instance.description, "unitDefinitions", None) or []}
                   for name, instance in instances.items()}
    for mismatch in check_connections(connections, variables, definitions, allow_unit_mismatch=True):
        # up from here: Master._plan, _load, _simulate, simulate, and the caller's line
        warnings.warn(mismatch, UnitMismatchWarning, stacklevel=6)

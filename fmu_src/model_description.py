"""Build-time completion of PythonFMU's modelDescription.xml (not shipped inside any FMU).

PythonFMU writes no units, no variable descriptions, no ``<InitialUnknowns>`` and no output dependencies.
Each slave's ``to_xml()`` hands its XML tree and a few declarative tables to ``complete()``, which adds:

* ``unit`` on every Real variable named in ``units`` and the matching ``<UnitDefinitions>`` (SI base units);
* ``description`` on the variables named in ``descriptions``;
* ``dependencies`` on every output (``output_dependencies`` lists the inputs it depends on directly; an
  output not listed depends on none, i.e. it is a function of the FMU's internal state only);
* ``<InitialUnknowns>``: every output and calculated parameter whose initial value the FMU calculates,
  with the parameters and inputs it is calculated from (``initial_dependencies``).

``build_fmu.py`` puts this folder on ``sys.path`` before it builds; ``to_xml()`` is only called at build time.
"""

from __future__ import annotations

from xml.etree.ElementTree import Element, SubElement

# SI base-unit exponents of the units the models use.
BASE_UNITS = {
    "m": {"m": 1},
    "s": {"s": 1},
    "kg": {"kg": 1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N/m": {"kg": 1, "s": -2},
    "N.s/m": {"kg": 1, "s": -1},
    "N/s": {"kg": 1, "m": 1, "s": -3},
}

# Order of the optional elements of fmiModelDescription in the FMI 2.0 schema, after the interface types.
_SCHEMA_ORDER = ["ModelExchange", "CoSimulation", "UnitDefinitions", "TypeDefinitions", "LogCategories",
                 "DefaultExperiment", "VendorAnnotations", "ModelVariables", "ModelStructure"]


def documented(*tables: dict[str, tuple]) -> tuple[dict[str, str], dict[str, str]]:
    """``(units, descriptions)`` from a slave's tables ``{name: (..., unit or None, description)}``."""
    units, descriptions = {}, {}
    for table in tables:
        for name, entry in table.items():
            unit, text = entry[-2:]
            if unit:
                units[name] = unit
            descriptions[name] = text
    return units, descriptions


def complete(
    root: Element,
    units: dict[str, str],
    descriptions: dict[str, str] | None = None,
    output_dependencies: dict[str, list[str]] | None = None,
    initial_dependencies: dict[str, list[str]] | None = None,
) -> Element:
    descriptions = descriptions or {}
    output_dependencies = output_dependencies or {}
    initial_dependencies = initial_dependencies or {}
    variables = root.find("ModelVariables")
    index_of = {}
    for index, variable in enumerate(variables.findall("ScalarVariable"), start=1):
        name = variable.get("name")
        index_of[name] = index
        if name in descriptions:
            variable.set("description", descriptions[name])
        if name in units:
            real = variable.find("Real")
            if real is None:
                raise ValueError(f"variable {name!r} has a unit but is not a Real")
            real.set("unit", units[name])
    unknown_names = set(units) | set(descriptions) | set(output_dependencies) | set(initial_dependencies)
    missing = sorted(unknown_names - set(index_of))
    if missing:
        raise ValueError(f"model_description tables name variables the model does not have: {missing}")

    _insert_in_schema_order(root, _unit_definitions(sorted(set(units.values()))))

    structure = root.find("ModelStructure")
    for child in list(structure):
        structure.remove(child)
    outputs = [v for v in variables.findall("ScalarVariable") if v.get("causality") == "output"]
    if outputs:
        outputs_node = SubElement(structure, "Outputs")
        for variable in outputs:
            name = variable.get("name")
            _unknown(outputs_node, index_of[name], output_dependencies.get(name, []), index_of)
    calculated = [
        v for v in variables.findall("ScalarVariable")
        if v.get("causality") == "calculatedParameter"
        or (v.get("causality") == "output" and v.get("initial") in (None, "approx", "calculated"))
    ]
    if calculated:
        initial_node = SubElement(structure, "InitialUnknowns")
        for variable in sorted(calculated, key=lambda v: index_of[v.get("name")]):
            name = variable.get("name")
            if name not in initial_dependencies:
                raise ValueError(f"initial_dependencies must say what {name!r} is calculated from")
            _unknown(initial_node, index_of[name], initial_dependencies[name], index_of)
    return root


def _unknown(parent: Element, index: int, depends_on: list[str], index_of: dict[str, int]) -> None:
    indices = " ".join(str(i) for i in sorted(index_of[name] for name in depends_on))
    SubElement(parent, "Unknown", attrib={"index": str(index), "dependencies": indices})


def _unit_definitions(unit_names: list[str]) -> Element:
    definitions = Element("UnitDefinitions")
    for name in unit_names:
        if name not in BASE_UNITS:
            raise ValueError(f"unit {name!r} has no SI definition here; known: {sorted(BASE_UNITS)}")
        unit = SubElement(definitions, "Unit", attrib={"name": name})
        SubElement(unit, "BaseUnit", attrib={k: str(v) for k, v in BASE_UNITS[name].items()})
    return definitions


def _insert_in_schema_order(root: Element, element: Element, order: list[str] = _SCHEMA_ORDER) -> None:
    rank = order.index(element.tag)
    position = 0
    for position, child in enumerate(list(root)):  # noqa: B007 - position is used after the loop
        if child.tag in order and order.index(child.tag) > rank:
            break
    else:
        position = len(root)
    root.insert(position, element)


# --- FMI 3.0 (pythonfmu3) -----------------------------------------------------------------------------

# Order of the optional elements of fmiModelDescription in the FMI 3.0 schema, after the interface types.
_SCHEMA_ORDER_FMI3 = ["ModelExchange", "CoSimulation", "ScheduledExecution", "UnitDefinitions", "TypeDefinitions",
                      "LogCategories", "DefaultExperiment", "ModelVariables", "ModelStructure"]
_FMI3_TYPES = ("Float64", "Int32", "Boolean")  # all these FMUs use (pythonfmu3 implements no smaller types)


def complete_fmi3(
    root: Element,
    units: dict[str, str],
    descriptions: dict[str, str],
    dependencies: dict[str, list[str]],
    initial_dependencies: dict[str, list[str]],
    nominals: dict[str, float] | None = None,
) -> Element:
    """The FMI 3.0 counterpart of ``complete``: pythonfmu3 writes no units on its own variables' elements
    (its ``Unit`` API needs the definitions by hand), no descriptions, and a ``ModelStructure`` without
    dependencies, which a master reads as "every output depends on every input": an algebraic loop between
    plant and controller.  Dependencies are by value reference in FMI 3.0.

    * ``dependencies``: for every output, state derivative and event indicator, the variables (inputs and
      continuous states) it depends on in continuous time or at a communication point; required for each;
    * ``initial_dependencies``: what each initial unknown (outputs and states calculated at initialization,
      calculated parameters, state derivatives) is calculated from; required for each;
    * ``nominals``: the ``nominal`` attribute of Float64 variables (pythonfmu3 has no argument for it)."""
    nominals = nominals or {}
    variables = root.find("ModelVariables")
    elements = [variable for variable in variables if variable.tag in _FMI3_TYPES]
    if len(elements) != len(variables):
        raise ValueError(f"variables of types other than {_FMI3_TYPES}: "
                         f"{sorted({v.tag for v in variables} - set(_FMI3_TYPES))}")
    by_name = {variable.get("name"): variable for variable in elements}
    missing = sorted((set(units) | set(descriptions) | set(dependencies) | set(initial_dependencies) | set(nominals)
                      | {name for names in [*dependencies.values(), *initial_dependencies.values()]
                         for name in names}) - set(by_name))
    if missing:
        raise ValueError(f"model_description tables name variables the model does not have: {missing}")
    for name, variable in by_name.items():
        if name in descriptions:
            variable.set("description", descriptions[name])
        if name in units:
            if variable.tag != "Float64":
                raise ValueError(f"variable {name!r} has a unit but is not a Float64")
            variable.set("unit", units[name])
        if name in nominals:
            variable.set("nominal", repr(float(nominals[name])))
    _insert_in_schema_order(root, _unit_definitions(sorted(set(units.values()))), _SCHEMA_ORDER_FMI3)

    structure = root.find("ModelStructure")
    indicators = [child.get("valueReference") for child in structure if child.tag == "EventIndicator"]
    for child in list(structure):
        structure.remove(child)
    name_of = {variable.get("valueReference"): name for name, variable in by_name.items()}

    def unknown(tag: str, name: str, table: dict[str, list[str]]) -> None:
        if name not in table:
            raise ValueError(f"the model_description tables must say what {name!r} ({tag}) depends on")
        references = " ".join(sorted((by_name[known].get("valueReference") for known in table[name]), key=int))
        SubElement(structure, tag, attrib={"valueReference": by_name[name].get("valueReference"),
                                           "dependencies": references})

    derivatives = [name for name, v in by_name.items() if v.get("derivative") is not None]
    states = [name_of[by_name[name].get("derivative")] for name in derivatives]
    for name, variable in by_name.items():
        if variable.get("causality") == "output":
            unknown("Output", name, dependencies)
    for name in derivatives:
        unknown("ContinuousStateDerivative", name, dependencies)
    for name, variable in by_name.items():
        calculated = variable.get("initial") in (None, "approx", "calculated")
        if (variable.get("causality") == "output" and calculated) \
                or variable.get("causality") == "calculatedParameter" \
                or ((name in derivatives or name in states) and calculated):
            unknown("InitialUnknown", name, initial_dependencies)
    for reference in indicators:
        unknown("EventIndicator", name_of[reference], dependencies)
    return root

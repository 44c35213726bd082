"""A master's ``System`` as an SSP 1.0 package (``.ssp``), and an SSP reader for the master.

An ``.ssp`` is a zip holding ``SystemStructure.ssd`` (the system: components, their connectors, the
connections, parameter values, a default experiment) and the FMUs under ``resources/``.  The same file runs
in FMPy (``fmpy.ssp.simulation.simulate_ssp``), OSP libcosim (``libcosimpy``), ecos (``ecospy``) and in
this project's master (``python -m harness.cosim simulate --ssp FILE``).  What is written, and why:

* one component per FMU instance, ``source="resources/<file>.fmu"``, with a connector for every input and
  output of the FMU (type and unit from its modelDescription; the units are declared in ``ssd:Units``);
* the start values as a ``ssd:ParameterBinding`` *inside each component* with an inline
  ``ssv:ParameterSet`` whose parameter names are the FMU's variable names.  That is the form every one of
  those tools reads: libcosim applies a component's first set by default, ecos applies the sets named in
  ``init(parameter_set=NAME)``, FMPy reads it (but does not apply it: its ``simulate_ssp`` takes the values
  as its ``parameter_set`` argument, see ``fmpy_parameter_set``);
* a ``ssd:DefaultExperiment`` with the OSP annotation ``osp:FixedStepAlgorithm`` (libcosim then needs no step
  size of its own);
* an annotation of this project on the system (type ``ANNOTATION_TYPE``) listing the event indicators and
  time-event sources of the master's ``System``; other tools ignore it.

The SSP has no way to say "this parameter takes that FMU's calculated parameter" (the master's
``ParameterBinding``, e.g. ``controller.v_approach -> plant.v_start``): the writer refuses such a system
(``harness.scenario_ssp`` writes ``plant.v_start`` as the number the controller will calculate).  Every
namespace is declared on the root element (libcosim reads the XML without namespace processing: the
prefixes ``ssd``, ``ssc``, ``ssv`` and ``osp`` must be spelled exactly so, and an ``xmlns`` attribute on an
inner element would be taken for a child).  The zip is deterministic (fixed entry dates): the same FMUs
give the same bytes.
"""

from __future__ import annotations

import atexit
import math
import shutil
import tempfile
import zipfile
from dataclasses import dataclass, field, replace
from pathlib import Path, PurePosixPath

from lxml import etree

from harness.cosim.archive import (
    ArchiveError,
    Limits,
    SafeArchive,
    check_fmu_file_name,
    normalised_name,
    read_model_description,
)
from harness.cosim.outputs import atomic_path
from harness.cosim.system import (
    CO_SIMULATION,
    MODEL_EXCHANGE,
    Connection,
    EventIndicator,
    Instance,
    ParameterBinding,
    System,
)
from harness.cosim.variables import article, family

SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
OSP = "http://opensimulationplatform.com/SSP/OSPAnnotations"
MASTER = "urn:approach-and-touch-fmu:master"
NSMAP = {"ssd": SSD, "ssc": SSC, "ssv": SSV, "osp": OSP, "master": MASTER}
ANNOTATION_TYPE = "approach-and-touch-fmu.master"  # events for harness.cosim.master; other tools skip it
OSP_ANNOTATION_TYPE = "com.opensimulationplatform"

SSD_NAME = "SystemStructure.ssd"
DEFAULT_STEP = 1e-4  # the fixed communication step written for fixed-step masters [s]
DEFAULT_STOP_TIME = 1.0
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)

class SspError(ValueError):
    """An SSP file this module cannot write or read, with the reason."""


SSC_TYPES = {"real": "Real", "integer": "Integer", "boolean": "Boolean"}  # FMI type family -> SSP connector type
# SSP 1.0's Component implementation attribute -> the interface the instance runs through (None: the default)
IMPLEMENTATIONS = {"any": None, "CoSimulation": CO_SIMULATION, "ModelExchange": MODEL_EXCHANGE}


def _q(namespace: str, tag: str) -> str:
    return f"{{{namespace}}}{tag}"


def _number(value) -> str:
    """A value as SSP text: booleans as true/false, integers as integers, floats round-trip exact (repr)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    value = float(value)
    if not math.isfinite(value):
        raise SspError(f"value {value!r} is not finite; an SSP parameter value must be")
    return repr(value)


# --- writing --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Experiment:
    start_time: float = 0.0
    stop_time: float = DEFAULT_STOP_TIME
    step: float = DEFAULT_STEP  # written as the OSP fixed-step algorithm's baseStepSize
    # what a file read declared of these ("start_time", "stop_time", "step"); the others are the defaults
    declared: frozenset = field(default=frozenset(), compare=False)


def _typed_value(variable, value):
    """``value`` converted to the FMU variable's type (Integer and Boolean start values arrive as floats)."""
    group = family(variable.type)
    if group == "real":
        return float(value)
    if group == "integer":
        if float(value) != int(value):
            raise SspError(f"{variable.name} is {article(variable.type)} {variable.type}; {value!r} is not a whole "
                           "number")
        return int(value)
    if group == "boolean":
        return bool(value)
    raise SspError(f"{variable.name}: type {variable.type} is not supported")


def system_structure(system: System, experiment: Experiment = Experiment(), name: str = "System",
                     parameter_set: str = "default", description: str | None = None,
                     more_parameter_sets: dict[str, dict[str, dict]] | None = None) -> tuple[bytes, dict]:
    """The SystemStructure.ssd text of ``system`` and the FMUs to ship: ``{"resources/X.fmu": Path}``.

    The instances' start values are the parameter set ``parameter_set``, the first of each component (the
    one libcosim applies); ``more_parameter_sets`` ({set name: {instance: {variable: value}}}) follow it."""
    if system.bindings:
        listed = ", ".join(f"{b.source} -> {b.target}" for b in system.bindings)
        raise SspError(f"an SSP cannot express parameter bindings ({listed}): set the target values instead")
    root = etree.Element(_q(SSD, "SystemStructureDescription"), nsmap=NSMAP)
    root.set("version", "1.0")
    root.set("name", name)
    root.set("generationTool", "approach-and-touch-fmu harness.cosim.ssp")
    system_node = etree.SubElement(root, _q(SSD, "System"), name=name)
    if description:
        system_node.set("description", description)
    elements = etree.SubElement(system_node, _q(SSD, "Elements"))
    resources: dict[str, Path] = {}
    units: dict[str, dict[str, str]] = {}  # unit -> its ssc:BaseUnit attributes
    defined_by: dict[str, str] = {}  # unit -> the FMU whose UnitDefinitions gave them
    kinds: dict[str, dict[str, str]] = {}
    for instance in system.instances:
        fmu = Path(instance.fmu)
        source = f"resources/{fmu.name}"
        if source in resources and resources[source].resolve() != fmu.resolve():
            raise SspError(f"two different FMUs are both named {fmu.name}")
        resources[source] = fmu
        try:
            model = read_model_description(fmu)
        except ArchiveError as error:
            raise SspError(f"{instance.name}: {error}") from None
        variables = {v.name: v for v in model.modelVariables}
        unit_definitions = {u.name: u.baseUnit for u in model.unitDefinitions}
        component = etree.SubElement(elements, _q(SSD, "Component"), name=instance.name,
                                     type="application/x-fmu-sharedlibrary", source=source)
        if instance.interface is not None:  # SSP 1.0's implementation attribute: "any" (absent), CS or ME
            component.set("implementation", instance.interface)
        connectors = etree.SubElement(component, _q(SSD, "Connectors"))
        kinds[instance.name] = {}
        for v in model.modelVariables:
            if v.causality not in ("input", "output"):
                continue
            kind = SSC_TYPES.get(family(v.type))
            if kind is None or v.dimensions:
                raise SspError(f"{instance.name}.{v.name}: type {v.type}{' array' if v.dimensions else ''} is not "
                               "supported (SSP 1.0 connectors: scalar Real, Integer and Boolean)")
            connector = etree.SubElement(connectors, _q(SSD, "Connector"), name=v.name, kind=v.causality)
            typed = etree.SubElement(connector, _q(SSC, kind))
            unit = v.unit or (v.declaredType.unit if v.declaredType is not None else None)
            if kind == "Real" and unit:
                typed.set("unit", unit)
                _declare_unit(units, defined_by, unit, unit_definitions.get(unit), fmu.name)
            kinds[instance.name][v.name] = kind
        sets = [(parameter_set, instance.start_values)] + [
            (set_name, per_instance[instance.name]) for set_name, per_instance in (more_parameter_sets or {}).items()
            if per_instance.get(instance.name)]
        if instance.start_values:
            bindings = etree.SubElement(component, _q(SSD, "ParameterBindings"))
            for set_name, start_values in sets:
                _parameter_binding(bindings, set_name, start_values, variables, f"{instance.name} ({fmu.name})")
    # (SSD's schema wants an ssd:Connections element to hold at least one connection)
    connections = etree.SubElement(system_node, _q(SSD, "Connections")) if system.connections else None
    for connection in system.connections:
        (start, start_name), (end, end_name) = _split(connection.source), _split(connection.target)
        for instance, variable in ((start, start_name), (end, end_name)):
            if variable not in kinds.get(instance, {}):
                raise SspError(f"connection {connection.source} -> {connection.target}: {instance}.{variable} "
                               "is no input or output of an instance")
        if kinds[start][start_name] != kinds[end][end_name]:
            raise SspError(f"connection {connection.source} -> {connection.target} joins different types")
        etree.SubElement(connections, _q(SSD, "Connection"), startElement=start, startConnector=start_name,
                         endElement=end, endConnector=end_name)
    if system.indicators or system.time_events or system.event_hints:
        annotations = etree.SubElement(system_node, _q(SSD, "Annotations"))
        annotation = etree.SubElement(annotations, _q(SSC, "Annotation"), type=ANNOTATION_TYPE)
        events = etree.SubElement(annotation, _q(MASTER, "Events"))
        for indicator in system.indicators:
            node = etree.SubElement(events, _q(MASTER, "StateEvent"), variable=indicator.variable)
            if indicator.direction:
                node.set("direction", str(indicator.direction))
            if indicator.level:
                node.set("level", _number(indicator.level))
        for source in system.time_events:
            etree.SubElement(events, _q(MASTER, "TimeEvent"), variable=source)
        for source in system.event_hints:
            etree.SubElement(events, _q(MASTER, "EventHint"), variable=source)
    if units:
        units_node = etree.SubElement(root, _q(SSD, "Units"))
        for unit, attributes in sorted(units.items()):
            unit_node = etree.SubElement(units_node, _q(SSC, "Unit"), name=unit)
            etree.SubElement(unit_node, _q(SSC, "BaseUnit"), attributes)
    default = etree.SubElement(root, _q(SSD, "DefaultExperiment"), startTime=_number(experiment.start_time),
                               stopTime=_number(experiment.stop_time))
    annotations = etree.SubElement(default, _q(SSD, "Annotations"))
    osp = etree.SubElement(annotations, _q(SSC, "Annotation"), type=OSP_ANNOTATION_TYPE)
    algorithm = etree.SubElement(osp, _q(OSP, "Algorithm"))
    etree.SubElement(algorithm, _q(OSP, "FixedStepAlgorithm"), baseStepSize=_number(experiment.step))
    etree.indent(root, space="  ")
    text = etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)
    validate_ssd(text)
    return text, resources


def _base_unit(base) -> dict[str, str]:
    """The ssc:BaseUnit attributes of a modelDescription's BaseUnit (None: none declared): the exponents
    that are not 0, factor and offset where they are not 1 and 0."""
    attributes = {}
    for exponent in ("kg", "m", "s", "A", "K", "mol", "cd", "rad"):
        power = getattr(base, exponent, 0) if base is not None else 0
        if power:
            attributes[exponent] = str(int(power))
    for attribute, neutral in (("factor", 1.0), ("offset", 0.0)):
        number = getattr(base, attribute, neutral) if base is not None else neutral
        if number != neutral:
            attributes[attribute] = _number(number)
    return attributes


def _declare_unit(units: dict, defined_by: dict, unit: str, base, fmu_name: str) -> None:
    """Add ``unit`` to the SSD's units; the SSD declares each unit once, so two FMUs defining it differently
    are refused (an FMU that declares no definition of it takes the other's)."""
    if base is None:
        units.setdefault(unit, {})
        return
    attributes = _base_unit(base)
    if unit in defined_by and units[unit] != attributes:
        def shown(found):
            return " ".join(f"{name}={value}" for name, value in found.items()) or "dimensionless"

        raise SspError(f"unit {unit!r} is {shown(units[unit])} in {defined_by[unit]} but {shown(attributes)} in "
                       f"{fmu_name}; an SSP declares each unit once")
    units[unit], defined_by[unit] = attributes, fmu_name


def _parameter_binding(bindings, set_name: str, start_values: dict, variables: dict, where: str) -> None:
    """One ssd:ParameterBinding holding an inline ssv:ParameterSet ``set_name``, in modelDescription order."""
    binding = etree.SubElement(bindings, _q(SSD, "ParameterBinding"))
    values = etree.SubElement(binding, _q(SSD, "ParameterValues"))
    parameter_set_node = etree.SubElement(values, _q(SSV, "ParameterSet"), version="1.0", name=set_name)
    parameters = etree.SubElement(parameter_set_node, _q(SSV, "Parameters"))
    unknown = [name for name in start_values if name not in variables]
    if unknown:
        raise SspError(f"{where} has no variable {unknown[0]!r}")
    order = list(variables)
    for variable_name, value in sorted(start_values.items(), key=lambda item: order.index(item[0])):
        variable = variables[variable_name]
        parameter = etree.SubElement(parameters, _q(SSV, "Parameter"), name=variable_name)
        kind = SSC_TYPES.get(family(variable.type))
        if kind is None:
            raise SspError(f"{where}: {variable_name} is {article(variable.type)} {variable.type}; parameter sets hold "
                           "Real, Integer and Boolean values")
        etree.SubElement(parameter, _q(SSV, kind), value=_number(_typed_value(variable, value)))


def write_ssp(path: Path | str, system: System, experiment: Experiment = Experiment(), **ssd_options) -> Path:
    """Write ``system`` as an SSP 1.0 package: SystemStructure.ssd and the FMUs under resources/."""
    text, resources = system_structure(system, experiment, **ssd_options)
    path = Path(path)
    with atomic_path(path) as partial, zipfile.ZipFile(partial, "w") as archive:
        entry = zipfile.ZipInfo(SSD_NAME, date_time=_ZIP_DATE)
        entry.compress_type = zipfile.ZIP_DEFLATED
        entry.external_attr = 0o644 << 16
        archive.writestr(entry, text)
        for name, fmu in sorted(resources.items()):
            entry = zipfile.ZipInfo(name, date_time=_ZIP_DATE)
            entry.compress_type = zipfile.ZIP_STORED  # an FMU is compressed already
            entry.external_attr = 0o644 << 16
            archive.writestr(entry, Path(fmu).read_bytes())
    return path


# --- validation and reading ----------------------------------------------------------------------------


def parse_xml(text: bytes, where: str):
    """Parse untrusted XML: no DTD (so no entities to expand, no entity bomb), no network, no huge trees;
    any error is an ``SspError`` of one line naming ``where``."""
    parser = etree.XMLParser(resolve_entities=False, no_network=True, huge_tree=False, load_dtd=False,
                             dtd_validation=False, remove_comments=False)
    try:
        root = etree.fromstring(text, parser)
    except etree.XMLSyntaxError as error:
        raise SspError(f"{where}: malformed XML: {_one_line(error)}") from None
    docinfo = root.getroottree().docinfo
    if docinfo.doctype or docinfo.internalDTD is not None or docinfo.externalDTD is not None:
        raise SspError(f"{where}: a DOCTYPE (DTD, entity declarations) is not allowed in an SSP file")
    return root


def _one_line(error) -> str:
    return " ".join(str(error).split())


def validate_ssd(text: bytes, where: str = SSD_NAME) -> None:
    """Validate SystemStructure.ssd against the SSP 1.0 schemas (the copies that ship with FMPy).

    The SSD schema takes the content of ``ssd:ParameterValues`` as any XML (an XML Schema 1.0 restriction):
    every inline ``ssv:ParameterSet`` is validated on its own against the SSV schema.
    """
    from fmpy.ssp.ssd import validate_tree

    root = parse_xml(text, where)
    try:
        validate_tree(root, "SystemStructureDescription.xsd")
    except Exception as error:  # noqa: BLE001 - fmpy raises a bare Exception with the schema's messages
        raise SspError(_one_line(str(error).replace("SystemStructure.ssd", where))) from None
    for number, parameter_set in enumerate(root.iter(_q(SSV, "ParameterSet")), start=1):
        try:
            validate_tree(etree.fromstring(etree.tostring(parameter_set)), "SystemStructureParameterValues.xsd")
        except Exception as error:  # noqa: BLE001
            message = str(error).replace("Failed to validate SystemStructure.ssd",
                                         f"{where}: inline ssv:ParameterSet {number} "
                                         f"({parameter_set.get('name')!r}, line {parameter_set.sourceline})")
            raise SspError(_one_line(message)) from None


def _split(qualified: str) -> tuple[str, str]:
    instance, dot, variable = qualified.partition(".")
    if not dot:
        raise SspError(f"{qualified!r} must be written instance.variable")
    return instance, variable


def _finite(text, what: str) -> float:
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise SspError(f"{what} = {text!r} is not a number") from None
    if not math.isfinite(value):
        raise SspError(f"{what} = {text!r}; allowed: a finite number")
    return value


def _parameter_value(node, where: str):
    name = node.get("name")
    for kind in ("Real", "Integer", "Boolean"):
        typed = node.find(_q(SSV, kind))
        if typed is not None:
            text = (typed.get("value") or "").strip()
            what = f"{where}: parameter {name!r} ({kind})"
            if kind == "Real":
                return _finite(text, what)
            if kind == "Integer":
                try:
                    return int(text)
                except ValueError:
                    raise SspError(f"{what} = {text!r}; allowed: a whole number") from None
            if text not in ("true", "false", "1", "0"):
                raise SspError(f"{what} = {text!r}; allowed: true, false, 1, 0")
            return text in ("true", "1")
    raise SspError(f"{where}: parameter {name!r} has a type this reader does not support")


#: Characters a component name may not hold: it becomes a folder name, and the master splits
#: ``instance.variable`` at the first dot.
_NAME_FORBIDDEN = set('/\\:.*?"<>|') | {chr(c) for c in range(32)} | {"\x7f"}


def check_component_name(name) -> str:
    """An SSP component name that is safe as an instance name and a folder name, or an ``SspError``."""
    if not name or not name.strip():
        raise SspError(f"component name {name!r}: allowed: a non-empty name")
    size = len(name.encode("utf-8", "surrogatepass"))
    if size > 200:
        raise SspError(f"component name {name[:20] + '...' + name[-10:]!r} is {size} bytes long (UTF-8); allowed: "
                       "at most 200 bytes (it becomes a folder name)")
    bad = sorted(set(name) & _NAME_FORBIDDEN)
    if bad or name != name.strip():
        shown = ", ".join(repr(c) for c in bad) if bad else "leading or trailing blanks"
        raise SspError(f"component name {name!r} holds {shown}; allowed: a name without path separators, "
                       "dots, colons, control characters, <>\"|?* or surrounding blanks, at most 200 bytes (UTF-8)")
    return name


@dataclass
class SspSystem:
    """An .ssp read for the master: the ``System``, its default experiment and where its FMUs were put."""

    system: System
    experiment: Experiment
    name: str
    parameter_sets: list[str] = field(default_factory=list)
    folder: Path | None = None  # the extracted FMUs


def _member_name(source: str | None, where: str) -> str:
    normal = normalised_name(source or "")
    if normal is None or normal.endswith("/"):
        raise SspError(f"{where}: source {source!r} is not a relative path to a file inside the SSP file")
    return normal


def _parameter_sets(archive: SafeArchive, element, where: str, validate: bool) -> list[tuple[str, dict]]:
    """The (name, {parameter: value}) sets of an element's ParameterBindings, in document order."""
    found = []
    for binding in element.findall(f"{{{SSD}}}ParameterBindings/{{{SSD}}}ParameterBinding"):
        if binding.find(_q(SSD, "ParameterMapping")) is not None:
            raise SspError(f"{where}: ParameterMapping is not supported by this reader")
        if binding.get("prefix"):
            raise SspError(f"{where}: ParameterBinding prefix is not supported by this reader")
        source = binding.get("source")
        if source:
            if binding.get("sourceBase", "SSD") != "SSD":
                raise SspError(f"{where}: ParameterBinding sourceBase other than SSD is not supported")
            member = _member_name(source, f"{where}: ParameterBinding")
            if member not in archive:
                raise SspError(f"{where}: parameter file {source!r} is not in the SSP file")
            parameter_set = parse_xml(archive.read(member), member)
            if validate:
                from fmpy.ssp.ssd import validate_tree

                try:
                    validate_tree(parameter_set, "SystemStructureParameterValues.xsd")
                except Exception as error:  # noqa: BLE001
                    raise SspError(f"{member}: {_one_line(error)}") from None
        else:
            parameter_set = binding.find(f"{{{SSD}}}ParameterValues/{{{SSV}}}ParameterSet")
            if parameter_set is None:
                continue
        values = {p.get("name"): _parameter_value(p, where)
                  for p in parameter_set.findall(f"{{{SSV}}}Parameters/{{{SSV}}}Parameter")}
        found.append((parameter_set.get("name", ""), values))
    return found


_EVENT_ATTRIBUTES = {"StateEvent": {"variable", "direction", "level"}, "TimeEvent": {"variable"},
                     "EventHint": {"variable"}}


def _events(annotation, components: set[str]) -> tuple[list[EventIndicator], list[str], list[str]]:
    """The event indicators, time-event sources and event hints of this project's annotation, every attribute
    checked."""
    indicators, time_events, event_hints = [], [], []
    for events in annotation:
        if not isinstance(events.tag, str):
            continue
        if events.tag != _q(MASTER, "Events"):
            raise SspError(f"annotation {ANNOTATION_TYPE!r}: unknown element {etree.QName(events).localname!r} "
                           f"(line {events.sourceline}); allowed: master:Events")
        for event in events:
            if not isinstance(event.tag, str):
                continue
            qname = etree.QName(event)
            kind = qname.localname
            where = f"annotation {ANNOTATION_TYPE!r}, line {event.sourceline}"
            if qname.namespace != MASTER or kind not in _EVENT_ATTRIBUTES:
                raise SspError(f"{where}: unknown element {kind!r}; allowed: "
                               + ", ".join(f"master:{allowed}" for allowed in _EVENT_ATTRIBUTES))
            unknown = sorted(set(event.attrib) - _EVENT_ATTRIBUTES[kind])
            if unknown:
                raise SspError(f"{where}: {kind} has unknown attribute(s) {', '.join(unknown)}; allowed: "
                               f"{', '.join(sorted(_EVENT_ATTRIBUTES[kind]))}")
            variable = event.get("variable")
            instance, dot, name = (variable or "").partition(".")
            if not dot or not instance or not name:
                raise SspError(f"{where}: {kind} variable={variable!r}; allowed: instance.variable")
            if instance not in components:
                raise SspError(f"{where}: {kind} variable={variable!r} names no component; components: "
                               f"{', '.join(sorted(components))}")
            if kind in ("TimeEvent", "EventHint"):
                (time_events if kind == "TimeEvent" else event_hints).append(variable)
                continue
            direction = event.get("direction", "0").strip()
            if direction not in ("-1", "0", "1"):
                raise SspError(f"{where}: StateEvent {variable} direction={direction!r}; allowed: -1, 0, 1")
            level = _finite(event.get("level", "0"), f"{where}: StateEvent {variable} level")
            indicators.append(EventIndicator(variable, int(direction), level))
    return indicators, time_events, event_hints


def _experiment(root) -> Experiment:
    default = root.find(_q(SSD, "DefaultExperiment"))
    if default is None:
        return Experiment()
    where = "DefaultExperiment"
    declared = {name for name, attribute in (("start_time", "startTime"), ("stop_time", "stopTime"))
                if default.get(attribute) is not None}
    start = _finite(default.get("startTime", 0.0), f"{where} startTime")
    stop = _finite(default.get("stopTime", DEFAULT_STOP_TIME), f"{where} stopTime")
    if not stop > start:
        raise SspError(f"{where}: stopTime = {stop!r} must be after startTime = {start!r}")
    step = default.find(f"{{{SSD}}}Annotations/{{{SSC}}}Annotation/{{{OSP}}}Algorithm/{{{OSP}}}FixedStepAlgorithm")
    base = DEFAULT_STEP
    if step is not None:
        base = _finite(step.get("baseStepSize"), f"{where} osp:FixedStepAlgorithm baseStepSize")
        if not base > 0:
            raise SspError(f"{where}: osp:FixedStepAlgorithm baseStepSize = {base!r}; allowed: a step > 0")
        declared.add("step")
    return Experiment(start, stop, base, frozenset(declared))


def _chosen(sets: list[tuple[str, dict]], name: str | None, where: str) -> dict:
    """The values of the parameter set ``name`` of an element, or of its first set (as libcosim applies)."""
    if not sets:
        return {}
    if name is None:
        return dict(sets[0][1])
    for set_name, values in sets:
        if set_name == name:
            return dict(values)
    raise SspError(f"{where} has no parameter set {name!r}; it has {', '.join(repr(n) for n, _ in sets)}")


def load_ssp(path: Path | str, extract_to: Path | str | None = None, validate: bool = True,
             limits: Limits | None = None, parameter_set: str | None = None) -> SspSystem:
    """Read an .ssp into a ``harness.cosim.master.System``.

    Components become instances (their FMUs extracted into ``extract_to``, by default a temporary folder
    removed by an atexit handler, one per SSP content and process: reading the same file again reuses it),
    connections become connections, the parameter bindings of the components and of the system become start
    values (applied in document order, the system's last, as the standard orders
    them; of a component's several sets only the one named ``parameter_set``, by default its first, as
    libcosim does), and this project's annotation gives the event indicators and time-event sources (without it
    the master has none and steps like a fixed-step master).  Supported: one flat system of FMU
    components, inline or ``.ssv`` parameter sets; not supported (an ``SspError`` says so): nested
    systems, system connectors, parameter mappings, connection transformations.

    The file is untrusted: it is read through ``harness.cosim.archive`` (names checked, sizes limited by
    ``limits``, by default ``Limits.from_environment()``), its XML is parsed without DTDs or network, every
    component name is checked (``check_component_name``) before anything is written, and each FMU is
    written only to ``<folder>/<component>/<file name>``, inside the folder.  Every problem is an
    ``SspError`` of one line naming the file.
    """
    path = Path(path)
    if not path.is_file():
        raise SspError(f"SSP file {str(path)!r} does not exist")
    created = extract_to is None
    folder = Path(extract_to) if extract_to is not None else None
    key = None
    if created:  # one temporary folder per SSP content and process, however often it is read
        key = _content_key(path)
        folder = _extracted.get(key)
        created = folder is None or not folder.is_dir()
    try:
        try:
            archive = SafeArchive(path, limits, kind="SSP file")
        except ArchiveError as error:
            raise SspError(str(error)) from None
        with archive:
            if SSD_NAME not in archive:
                raise SspError(f"{str(path)!r} has no {SSD_NAME}")
            if folder is None or created:
                folder = _temporary_folder()
            loaded = _read(archive, path, folder, validate, parameter_set, reuse=key is not None and not created)
            if key is not None:
                _extracted[key] = folder
            return loaded
    except ArchiveError as error:
        _remove(folder, created)
        raise SspError(str(error)) from None
    except SspError as error:
        _remove(folder, created)
        message = str(error)
        raise SspError(message if str(path) in message else f"{path}: {message}") from None


def _remove(folder: Path | None, created: bool) -> None:
    if created and folder is not None:
        shutil.rmtree(folder, ignore_errors=True)


def _read(archive: SafeArchive, path: Path, folder: Path, validate: bool, parameter_set: str | None,
          reuse: bool = False) -> SspSystem:
    """The system of ``archive``, its FMUs written into ``folder`` (with ``reuse``: a folder this content was
    extracted to before, whose FMU files are kept)."""
    text = archive.read(SSD_NAME)
    if validate:
        validate_ssd(text)
    root = parse_xml(text, SSD_NAME)
    if root.tag != _q(SSD, "SystemStructureDescription"):
        raise SspError(f"{SSD_NAME}: the root element is {etree.QName(root).localname!r}, "
                       "not ssd:SystemStructureDescription")
    system_node = root.find(_q(SSD, "System"))
    if system_node is None:
        raise SspError(f"{SSD_NAME} has no ssd:System")
    if system_node.find(f"{{{SSD}}}Connectors") is not None:
        raise SspError("system connectors are not supported by this reader")
    components = []  # (name, member, element): everything checked before the first FMU is written
    seen: dict[str, str] = {}
    elements = system_node.find(_q(SSD, "Elements"))
    for element in (elements if elements is not None else []):
        if not isinstance(element.tag, str):
            continue
        if element.tag != _q(SSD, "Component"):
            raise SspError(f"element {etree.QName(element).localname} {element.get('name')!r} is not "
                           "supported by this reader (only FMU components)")
        name = check_component_name(element.get("name"))
        if name.casefold() in seen:
            raise SspError(f"component name {name!r} is used twice (as {seen[name.casefold()]!r} before)")
        seen[name.casefold()] = name
        kind = element.get("type", "application/x-fmu-sharedlibrary")
        if kind != "application/x-fmu-sharedlibrary":
            raise SspError(f"component {name!r} has type {kind!r}; only FMUs are supported")
        implementation = element.get("implementation", "any")
        if implementation not in IMPLEMENTATIONS:
            raise SspError(f"component {name!r} has implementation {implementation!r}; allowed: "
                           f"{', '.join(IMPLEMENTATIONS)} (ScheduledExecution is not supported)")
        source = element.get("source")
        member = _member_name(source, f"component {name!r}")
        check_fmu_file_name(PurePosixPath(member).name, f"component {name!r}")
        if member not in archive:
            raise SspError(f"component {name!r}: {source!r} is not in the SSP file (only FMUs inside it "
                           "are supported)")
        components.append((name, member, element, IMPLEMENTATIONS[implementation]))
    folder.mkdir(parents=True, exist_ok=True)
    instances: list[Instance] = []
    set_names: list[str] = []
    for name, member, element, interface in components:
        target = folder / name / PurePosixPath(member).name
        if not (reuse and target.is_file() and target.stat().st_size == archive.info(member).file_size):
            archive.copy_to(member, target, inside=folder)
        sets = _parameter_sets(archive, element, f"component {name!r}", validate)
        set_names += [set_name for set_name, _ in sets]
        instances.append(Instance(name, target, _chosen(sets, parameter_set, f"component {name!r}"), interface))
    by_name = {instance.name: instance for instance in instances}
    for set_name, values in _parameter_sets(archive, system_node, "system", validate):
        set_names.append(set_name)
        for qualified, value in values.items():
            instance, variable = _split(qualified)
            if instance not in by_name:
                raise SspError(f"system parameter {qualified!r} names no component")
            by_name[instance].start_values[variable] = value
    connections = []
    for node in system_node.findall(f"{{{SSD}}}Connections/{{{SSD}}}Connection"):
        if node.get("startElement") is None or node.get("endElement") is None:
            raise SspError("connections to system connectors are not supported by this reader")
        if len(node):
            raise SspError(f"connection {node.get('startElement')}.{node.get('startConnector')} -> "
                           f"{node.get('endElement')}.{node.get('endConnector')}: transformations are "
                           "not supported by this reader")
        connections.append(Connection(f"{node.get('startElement')}.{node.get('startConnector')}",
                                      f"{node.get('endElement')}.{node.get('endConnector')}"))
    indicators, time_events, event_hints = [], [], []
    for annotation in system_node.findall(f"{{{SSD}}}Annotations/{{{SSC}}}Annotation"):
        if annotation.get("type") == ANNOTATION_TYPE:
            found, sources, hints = _events(annotation, set(by_name))
            indicators += found
            time_events += sources
            event_hints += hints
    experiment = _experiment(root)
    system = System(instances=instances, connections=connections, indicators=indicators, time_events=time_events,
                    event_hints=event_hints)
    return SspSystem(system, experiment, root.get("name"), list(dict.fromkeys(set_names)), folder)


def ssp_system(path: Path | str, start_values: dict[str, float] | None = None,
               extract_to: Path | str | None = None) -> System:
    """The ``System`` of an .ssp, with ``start_values`` (``instance.variable`` names) applied on top."""
    return with_start_values(load_ssp(path, extract_to).system, dict(start_values or {}))


def with_start_values(system: System, start_values: dict, bindings: list[ParameterBinding] = ()) -> System:
    """``system`` with ``start_values`` (``instance.variable``) merged into its instances' start values;
    the targets of ``bindings`` lose their start values and are set by the bindings instead."""
    per_instance = {instance.name: dict(instance.start_values) for instance in system.instances}
    for qualified, value in start_values.items():
        instance, variable = _split(qualified)
        if instance not in per_instance:
            raise ValueError(f"start value {qualified!r}: the SSP has no instance {instance!r}; "
                             f"instances: {', '.join(per_instance)}")
        per_instance[instance][variable] = value
    for binding in bindings:
        instance, variable = _split(binding.target)
        per_instance[instance].pop(variable, None)
    instances = [replace(instance, start_values=per_instance[instance.name]) for instance in system.instances]
    return replace(system, instances=instances, bindings=[*system.bindings, *bindings])


def fmpy_parameter_set(path: Path | str, name: str | None = None):
    """The parameter values of an .ssp as the ``parameter_set`` argument of FMPy's ``simulate_ssp``.

    FMPy's ``simulate_ssp`` reads the SSD's parameter bindings but does not apply them; it applies a
    parameter set passed to it, whose names carry the component (``plant.v_start``).  This gathers the
    components' bindings (as FMPy's ``read_ssd`` parsed them) into such a set: of each component the set
    named ``name``, by default its first.
    """
    import io

    from fmpy.ssp.ssd import Parameter, ParameterSet, find_components, read_ssd

    # FMPy reads the SSD and .ssv members only, from a copy read through the archive's checks
    copy = io.BytesIO()
    try:
        with SafeArchive(path, kind="SSP file") as archive, zipfile.ZipFile(copy, "w") as parts:
            for member in archive.names:
                if member == SSD_NAME or member.lower().endswith((".ssv", ".ssm")):
                    parts.writestr(member, archive.read(member))
    except ArchiveError as error:
        raise SspError(str(error)) from None
    copy.seek(0)
    ssd = read_ssd(copy)
    merged = ParameterSet(name="from SystemStructure.ssd")
    for component in find_components(ssd.system):
        sets = [(s.name, s) for binding in component.parameterBindings for s in binding.parameterValues]
        chosen = _chosen([(set_name, {"set": s}) for set_name, s in sets], name, f"component {component.name!r}")
        for parameter in chosen["set"].parameters if chosen else []:
            merged.parameters.append(Parameter(name=f"{component.name}.{parameter.name}",
                                               type=parameter.type, value=parameter.value))
    return merged


_extracted: dict[tuple, Path] = {}  # (size, SHA-256) of an SSP file: the temporary folder of its FMUs


def _content_key(path: Path) -> tuple:
    import hashlib

    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        while block := handle.read(1 << 20):
            digest.update(block)
    return path.stat().st_size, digest.hexdigest()


def _temporary_folder() -> Path:
    folder = Path(tempfile.mkdtemp(prefix="ssp-"))
    atexit.register(shutil.rmtree, folder, ignore_errors=True)
    return folder

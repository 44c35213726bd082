"""A co-simulation's results as files: the CSV, its units sidecar and the run's statistics JSON.

Generic: it knows FMI 2.0 and the master's ``System``/``SimulationResult``, nothing of any one application.

**CSV** (``write_csv``), the FMI cross-check layout: the first line is the header, every name in double
quotes (``"time","plant.x1",...``), ``time`` first; then one row per recorded instant (an event gives two
rows with the same time, its left and right limits).  Reals are written with ``repr`` (the shortest text
that reads back to the same double, ``inf``, ``-inf`` and ``nan`` included), Integers and Enumerations as
integers, Booleans as ``1``/``0`` (not True/False: so ``fmpy.util.read_csv``, ``numpy.genfromtxt`` and
pandas read them as numbers).  Strings are always in double quotes, a quote inside doubled (RFC 4180), so an
empty String is ``""``; numbers are never quoted.  The file is UTF-8 with ``\\n`` line ends, and is read back
exactly by ``csv.reader(f, quoting=csv.QUOTE_NONNUMERIC)`` (numbers as floats, Strings as str) and by
pandas.  ``fmpy.util.read_csv`` and ``numpy.genfromtxt(delimiter=",")`` split at every comma and know no
quotes: they cannot read String columns (read_csv fails, genfromtxt keeps the quotes and breaks on a comma
inside a String), nor names containing commas or quotes.  There is no comment line, before the header or
anywhere: units go to the sidecar.

**Units sidecar** (``write_units``; ``write_csv(..., units=...)`` writes both): ``<name>.units.json`` beside
``<name>.csv`` (``units_path``) with ``schema_version``, ``csv`` (the CSV's file name), ``units`` (column ->
unit as the FMU declares it, ``null`` where it declares none; ``time`` is ``"s"``) and ``types`` (column ->
FMI type: Real, Integer, Enumeration, Boolean, String).  Schema: ``docs/units.schema.json``.

**Statistics JSON** (``stats_dict``, ``write_stats_json``): see ``docs/stats.schema.json``, which describes
every field.  Real values that are not finite (JSON has no such numbers) are written as the strings
``"inf"``, ``"-inf"`` and ``"nan"`` (``float()`` reads them back); the file is strict JSON.

Every file is written atomically: to a temporary file beside the target, renamed onto it when complete, so
that a failure leaves the previous file (or none), never a fragment.
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import inspect
import json
import math
import os
import platform
import re
import sys
from collections.abc import Iterable, Mapping
from importlib import metadata
from pathlib import Path

import numpy as np

from harness.cosim.outputs import write_text
from harness.cosim.system import MODEL_EXCHANGE, chosen_interface

_ELEMENT = re.compile(r"\[\d+\]$")
STATS_SCHEMA_VERSION = 1
UNITS_SCHEMA_VERSION = 1
PROJECT = "approach-and-touch-fmu"
MAX_LOGGED_MESSAGES = 1000  # FMU log messages (worse than OK) kept in the stats JSON; the rest are counted
_STATUS_NAMES = ("OK", "WARNING", "DISCARD", "ERROR", "FATAL", "PENDING")


# --- atomic files -----------------------------------------------------------------------------------------


def _write_json(target: Path | str, data) -> Path:
    return write_text(target, json.dumps(data, indent=2, allow_nan=False, ensure_ascii=False) + "\n")


# --- CSV --------------------------------------------------------------------------------------------------


def _column_kind(values: np.ndarray, name: str) -> str:
    """The FMI type a column's dtype holds (Enumerations are integers: ``Integer`` here)."""
    dtype = values.dtype[name]
    if dtype.shape:
        raise ValueError(f"column {name!r} holds arrays of shape {dtype.shape}; allowed: one scalar per row")
    if dtype.kind == "b":
        return "Boolean"
    if dtype.kind in "iu":
        return "Integer"
    if dtype.kind == "f":
        return "Real"
    if dtype.kind in "USO":
        return "String"
    raise ValueError(f"column {name!r} has dtype {dtype}; allowed: float (Real), integer (Integer, Enumeration), "
                     "bool (Boolean), str, bytes or object holding str (String)")


def _quoted(text: str) -> str:
    return '"' + text.replace('"', '""') + '"'


def _string_cells(column: np.ndarray, name: str) -> list[str]:
    cells = []
    for row, item in enumerate(column.tolist()):
        if isinstance(item, bytes):
            item = item.decode("utf-8")
        if not isinstance(item, str):
            raise ValueError(f"column {name!r}, row {row}: {item!r} is not a string; allowed in a String column: "
                             "str (or UTF-8 bytes)")
        cells.append(_quoted(item))
    return cells


def _cells(values: np.ndarray, name: str) -> list[str]:
    kind = _column_kind(values, name)
    column = values[name]
    if kind == "Real":
        return [repr(x) for x in column.astype(np.float64).tolist()]
    if kind == "Boolean":
        return ["1" if x else "0" for x in column.tolist()]
    if kind == "Integer":
        return [str(x) for x in column.tolist()]
    return _string_cells(column, name)


def _check_result(values) -> tuple[str, ...]:
    names = getattr(getattr(values, "dtype", None), "names", None)
    if not names:
        raise ValueError(f"values must be a numpy structured array with named columns, not {type(values).__name__}")
    if names[0] != "time":
        raise ValueError(f"the first column must be 'time', not {names[0]!r} (columns: {', '.join(names[:5])}...)")
    if values.ndim != 1:
        raise ValueError(f"values must be one-dimensional (one row per instant), not of shape {values.shape}")
    return names


def csv_text(values: np.ndarray) -> str:
    """The CSV of a result (see the module docstring for the layout)."""
    names = _check_result(values)
    columns = [_cells(values, name) for name in names]
    lines = [",".join(_quoted(name) for name in names)]
    lines.extend(",".join(row) for row in zip(*columns))
    return "\n".join(lines) + "\n"


def units_path(csv_path: Path | str) -> Path:
    """Where the units sidecar of ``csv_path`` goes: ``run.csv`` -> ``run.units.json``."""
    csv_path = Path(csv_path)
    return csv_path.with_name(csv_path.stem + ".units.json")


def write_csv(path: Path | str, values: np.ndarray, units: Mapping[str, str | None] | None = None,
              types: Mapping[str, str] | None = None, instances: Mapping[str, dict] | None = None) -> Path:
    """Write ``values`` (``time`` first, then ``instance.variable`` columns) as CSV, atomically.

    With ``units`` (e.g. ``column_units(values, system)``) the units sidecar ``units_path(path)`` is written
    too (``types`` default: the dtype's type per column; ``instances``: ``instances_document(system)``, each
    instance's FMI version and interface).  Nothing is written when a column cannot be
    (a ``ValueError`` names it), and an existing file is then left as it was.
    """
    text = csv_text(values)
    if units is not None:
        sidecar = units_document(values, units, types, Path(path).name, instances)
    written = write_text(path, text)
    if units is not None:
        _write_json(units_path(path), sidecar)
    return written


# --- units and types --------------------------------------------------------------------------------------


def _split(qualified: str) -> tuple[str, str]:
    instance, _, variable = qualified.partition(".")
    return instance, variable


def _model_descriptions(system) -> dict[str, object]:
    from harness.cosim.archive import read_model_description

    found = {}
    for spec in system.instances:
        try:
            found[spec.name] = read_model_description(str(spec.fmu))
        except Exception:  # noqa: BLE001 - a file gone since the run: its columns get no unit
            found[spec.name] = None
    return found


def _variable(descriptions: Mapping[str, object], qualified: str):
    instance, variable = _split(qualified)
    variable = _ELEMENT.sub("", variable)  # an array's element column, name[i]: the array
    description = descriptions.get(instance)
    if description is None:
        return None
    return next((v for v in description.modelVariables if v.name == variable), None)


def _unit_of(variable) -> str | None:
    if variable is None or variable.type not in ("Real", "Float64", "Float32"):
        return None
    declared = getattr(variable, "declaredType", None)
    return variable.unit or (getattr(declared, "unit", None) if declared is not None else None) or None


def column_units(values: np.ndarray, system, descriptions: Mapping[str, object] | None = None
                 ) -> dict[str, str | None]:
    """Column -> unit from the FMUs' model descriptions (``None``: none declared); ``time`` is ``"s"``."""
    names = _check_result(values)
    descriptions = _model_descriptions(system) if descriptions is None else descriptions
    return {"time": "s", **{name: _unit_of(_variable(descriptions, name)) for name in names[1:]}}


def column_types(values: np.ndarray, system=None, descriptions: Mapping[str, object] | None = None
                 ) -> dict[str, str]:
    """Column -> FMI type: the model description's where ``system`` is given and names it, else the dtype's."""
    names = _check_result(values)
    if descriptions is None:
        descriptions = _model_descriptions(system) if system is not None else {}
    types = {}
    for name in names:
        variable = _variable(descriptions, name) if name != "time" else None
        types[name] = variable.type if variable is not None else _column_kind(values, name)
    return types


def units_document(values: np.ndarray, units: Mapping[str, str | None], types: Mapping[str, str] | None = None,
                   csv_name: str | None = None, instances: Mapping[str, dict] | None = None) -> dict:
    """The units sidecar's content (``docs/units.schema.json``)."""
    names = _check_result(values)
    unknown = [name for name in units if name not in names]
    if unknown:
        raise ValueError(f"units given for columns the result does not have: {unknown}; columns: {list(names)}")
    types = column_types(values) if types is None else types
    document = {
        "schema_version": UNITS_SCHEMA_VERSION,
        "csv": csv_name,
        "units": {name: units.get(name) for name in names},
        "types": {name: types.get(name) or _column_kind(values, name) for name in names},
    }
    if instances is not None:
        document["instances"] = {name: dict(entry) for name, entry in instances.items()}
    return document


def write_units(path: Path | str, values: np.ndarray, units: Mapping[str, str | None],
                types: Mapping[str, str] | None = None, csv_name: str | None = None,
                instances: Mapping[str, dict] | None = None) -> Path:
    return _write_json(path, units_document(values, units, types, csv_name, instances))


# --- statistics JSON --------------------------------------------------------------------------------------


def json_value(value):
    """A variable's value as JSON: bool, int, float or str; a non-finite Real as "inf", "-inf" or "nan"."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        number = float(value)
        return number if math.isfinite(number) else repr(number)
    if isinstance(value, bytes):
        return value.decode("utf-8", "replace")
    if isinstance(value, (str, type(None))):
        return value
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    raise TypeError(f"{value!r} ({type(value).__name__}) is not a variable value")


def _scalar(value):
    return value.item() if isinstance(value, np.generic) else value  # (an object column holds Python objects)


def sha256_of(path: Path | str) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as stream:
        for chunk in iter(lambda: stream.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


def fmu_info(name: str, fmu: Path | str, description=None, interface: str | None = None) -> dict:
    """One instance's FMU: path, SHA-256, GUID (FMI 3.0: instantiationToken), names and tool, the FMI version
    and the interface it runs through (``interface``: the one the instance asks for, None: its default);
    ``error`` says why a field is null."""
    info = {"instance": name, "path": os.fspath(fmu), "sha256": None, "size_bytes": None, "guid": None,
            "model_name": None, "model_identifier": None, "fmi_version": None, "interface": interface,
            "generation_tool": None, "generation_date_and_time": None, "can_get_and_set_fmu_state": None,
            "error": None}
    try:
        info["sha256"] = sha256_of(fmu)
        info["size_bytes"] = Path(fmu).stat().st_size
        if description is None:
            from harness.cosim.archive import read_model_description

            description = read_model_description(fmu)
    except Exception as error:  # noqa: BLE001 - the record says what could not be read, the rest stays
        info["error"] = f"{type(error).__name__}: {error}"
        return info
    interface = chosen_interface(interface, description)
    element = description.modelExchange if interface == MODEL_EXCHANGE else description.coSimulation
    info.update(guid=description.guid, model_name=description.modelName,
                model_identifier=element.modelIdentifier if element is not None else None,
                fmi_version=description.fmiVersion, interface=interface, generation_tool=description.generationTool,
                generation_date_and_time=description.generationDateAndTime,
                can_get_and_set_fmu_state=bool(element.canGetAndSetFMUstate) if element is not None else None)
    return info


def interface_labels(system, descriptions: Mapping[str, object] | None = None) -> dict[str, str]:
    """Instance -> "FMI 3.0 ME", "FMI 2.0 CS", ... (for titles and summaries)."""
    short = {"CoSimulation": "CS", "ModelExchange": "ME"}
    return {name: f"FMI {entry['fmi_version'] or '?'} {short.get(entry['interface'], '?')}"
            for name, entry in instances_document(system, descriptions).items()}


def instances_document(system, descriptions: Mapping[str, object] | None = None) -> dict[str, dict]:
    """Instance -> its FMI version and the interface it runs through (for the units sidecar)."""
    descriptions = _model_descriptions(system) if descriptions is None else descriptions
    found = {}
    for spec in system.instances:
        description = descriptions.get(spec.name)
        found[spec.name] = {
            "fmi_version": description.fmiVersion if description is not None else None,
            "interface": (chosen_interface(spec.interface, description) if description is not None
                          else spec.interface)}
    return found


def _distribution_version(name: str) -> str | None:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


def project_version() -> str | None:
    """This project's version: the installed distribution's, else the ``pyproject.toml`` beside the package."""
    installed = _distribution_version(PROJECT)
    if installed is not None:
        return installed
    pyproject = Path(__file__).resolve().parents[2] / "pyproject.toml"
    try:
        text = pyproject.read_text(encoding="utf-8")
    except OSError:
        return None
    project = re.search(r"^\[project\]\s*$(.*?)(?=^\[|\Z)", text, re.M | re.S)
    version = re.search(r'^version\s*=\s*"([^"]+)"', project.group(1), re.M) if project else None
    return version.group(1) if version else None


def software_versions() -> dict[str, str | None]:
    return {PROJECT: project_version(), "python": platform.python_version(),
            "python_implementation": platform.python_implementation(),
            "fmpy": _distribution_version("fmpy"), "pythonfmu": _distribution_version("pythonfmu"),
            "numpy": _distribution_version("numpy"), "platform": f"{sys.platform}-{platform.machine()}"}


def master_settings(master, start_time: float, stop_time: float) -> dict:
    """start/stop time and every option of the Master's constructor that it keeps as an attribute of the
    same name and that JSON can hold (numbers, bool, str, None; callables such as callbacks are left out)."""
    settings = {"start_time": float(start_time), "stop_time": float(stop_time)}
    options = dict.fromkeys(("step", "tolerance", "fixed_step", *inspect.signature(type(master).__init__).parameters))
    for name in options:
        if name in ("self", "system", "args", "kwargs") or not hasattr(master, name):
            continue
        value = getattr(master, name)
        if isinstance(value, (bool, int, float, str, type(None), np.generic)):
            settings[name] = json_value(value)
    return settings


def _plain(item):
    if dataclasses.is_dataclass(item) and not isinstance(item, type):
        return {f.name: _plain(getattr(item, f.name)) for f in dataclasses.fields(item)}
    if isinstance(item, Mapping):
        return {str(k): _plain(v) for k, v in item.items()}
    if isinstance(item, (list, tuple)):
        return [_plain(v) for v in item]
    return json_value(item)


def system_document(system) -> dict:
    """The system's wiring (every field of ``System`` but the instances, which are in ``fmus``)."""
    return {f.name: _plain(getattr(system, f.name)) for f in dataclasses.fields(system) if f.name != "instances"}


def start_values(system) -> dict:
    return {f"{spec.name}.{name}": json_value(value) for spec in system.instances
            for name, value in spec.start_values.items()}


def _messages(messages: Iterable) -> tuple[list[dict], int]:
    worse = [m for m in messages if getattr(m, "status", 0) > 0]
    kept = [{"instance": m.instance, "status": _STATUS_NAMES[m.status] if 0 <= m.status < 6 else str(m.status),
             "category": m.category, "message": m.message} for m in worse[:MAX_LOGGED_MESSAGES]]
    return kept, len(worse) - len(kept)


def stats_dict(result, master, start_time: float, stop_time: float, error: str | None = None) -> dict:
    """The statistics JSON of a run (``docs/stats.schema.json``).

    ``result``: the ``SimulationResult`` of ``master.simulate(start_time, stop_time)``, or a failed run's
    ``MasterError.result`` (``complete`` false, values up to the failure), or None when the run failed before
    recording anything (then ``error`` must say why).  ``error`` overrides ``result.error``.
    """
    if result is None and error is None:
        raise ValueError("stats_dict: without a result, error must say why the run produced none")
    system = master.system
    descriptions = _model_descriptions(system)
    values = result.values if result is not None else None
    has_rows = values is not None and len(values) > 0
    stats = result.statistics if result is not None else None
    events = [{"time": float(e.time), "indicator": e.indicator, "direction": int(e.direction), "kind": e.kind}
              for e in (stats.events if stats is not None else [])]
    do_steps = {name: int(n) for name, n in (stats.do_step_calls.items() if stats is not None else [])}
    messages, omitted = _messages(result.messages if result is not None else [])
    final = {}
    if has_rows:
        last = values[-1]
        final = {name: json_value(_scalar(last[name])) for name in values.dtype.names[1:]}
    return {
        "schema_version": STATS_SCHEMA_VERSION,
        "complete": bool(result.complete) if result is not None else False,
        "error": error if error is not None else result.error,
        "settings": master_settings(master, start_time, stop_time),
        "fmus": [fmu_info(spec.name, spec.fmu, descriptions.get(spec.name), spec.interface)
                 for spec in system.instances],
        "system": system_document(system),
        "software": software_versions(),
        "counts": {
            "do_step_calls": do_steps,
            "do_step_calls_total": sum(do_steps.values()),
            "rollbacks": int(stats.rollbacks) if stats is not None else 0,
            "location_trials": int(stats.location_trials) if stats is not None else 0,
            "communication_steps": int(stats.steps) if stats is not None else 0,
            "derivative_calls": {k: int(v) for k, v in (stats.derivative_calls.items() if stats is not None else [])},
            "state_events": sum(e["kind"] == "state" for e in events),
            "time_events": sum(e["kind"] == "time" for e in events),
            "rows": len(values) if values is not None else 0,
        },
        "events": events,
        "final_time": json_value(_scalar(values["time"][-1])) if has_rows else None,
        "final_values": final,
        "start_values": start_values(system),
        "parameters": {name: json_value(v) for name, v in (result.parameters.items() if result is not None else [])},
        "units": column_units(values, system, descriptions) if values is not None else {},
        "types": column_types(values, system, descriptions) if values is not None else {},
        "timing": {
            "loop_seconds": float(stats.loop_seconds) if stats is not None else 0.0,
            "fmu_seconds": {k: float(v) for k, v in (stats.fmu_seconds.items() if stats is not None else [])},
            "fmu_calls": {k: int(v) for k, v in (stats.fmu_calls.items() if stats is not None else [])},
        },
        "fmu_log": messages,
        "fmu_log_omitted": omitted,
    }


def write_stats_json(path: Path | str, result, master, start_time: float, stop_time: float,
                     error: str | None = None) -> Path:
    """``stats_dict(...)`` written to ``path`` as strict JSON (UTF-8, indented), atomically."""
    return _write_json(path, stats_dict(result, master, start_time, stop_time, error))


def read_stats_json(path: Path | str) -> dict:
    """A stats JSON as written (strict: no NaN tokens); non-finite Reals stay the strings "inf", "-inf", "nan"."""
    def refuse(token):
        raise ValueError(f"{os.fspath(path)}: {token} is not JSON")

    return json.loads(Path(path).read_text(encoding="utf-8"), parse_constant=refuse)


def read_csv_rows(path: Path | str) -> tuple[list[str], list[list]]:
    """The header and rows of a CSV in this layout with the standard csv module: numbers as floats,
    Strings as str (a reader that needs no numpy, and reads String columns)."""
    with open(path, encoding="utf-8", newline="") as stream:
        reader = csv.reader(stream, quoting=csv.QUOTE_NONNUMERIC)
        header = [str(name) for name in next(reader)]
        return header, [row for row in reader]


__all__ = [
    "STATS_SCHEMA_VERSION", "UNITS_SCHEMA_VERSION", "column_types", "column_units", "csv_text", "fmu_info",
    "json_value", "master_settings", "project_version", "read_csv_rows", "read_stats_json", "sha256_of",
    "instances_document", "interface_labels", "software_versions", "start_values", "stats_dict", "system_document",
    "units_document", "units_path", "write_csv", "write_stats_json", "write_units",
]

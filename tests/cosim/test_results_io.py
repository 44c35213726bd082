"""harness.cosim.results_io: the result CSV, its units sidecar and the stats JSON, read back by other readers.

The reference values come from elsewhere: the master's own result array, the FMUs' modelDescription.xml
parsed here with xml.etree (results_io reads it with FMPy), importlib.metadata, and readers that share no
code with the writer (fmpy.util.read_csv, numpy.genfromtxt, the csv module, pandas if installed).
"""

from __future__ import annotations

import ast
import csv
import hashlib
import json
import os
import platform
import stat
import xml.etree.ElementTree as ET
import zipfile
from importlib import metadata
from pathlib import Path
from types import SimpleNamespace

import c_fmus
import jsonschema
import numpy as np
import pytest
from fmpy.util import read_csv

from harness.cosim import results_io
from harness.cosim.master import (
    Connection,
    EventIndicator,
    Instance,
    Master,
    MasterError,
    ParameterBinding,
    Statistics,
    System,
)

ROOT = Path(__file__).resolve().parents[2]
STATS_SCHEMA = json.loads((ROOT / "docs" / "stats.schema.json").read_text())
UNITS_SCHEMA = json.loads((ROOT / "docs" / "units.schema.json").read_text())


def contact_system(fmus, **plant_values) -> System:
    """Plant and controller wired as in the paper (strategy 4), written out here, not taken from the scenario."""
    return System(
        instances=[Instance("plant", fmus["ContactPlant"], {"x1_start": 0.0, "delta": 0.1, **plant_values}),
                   Instance("controller", fmus["BangBangController"], {"strategy": 4})],
        connections=[Connection("plant.Fc", "controller.Fc"), Connection("controller.Q", "plant.Q")],
        indicators=[EventIndicator("plant.gap"), EventIndicator("plant.impacts"),
                    EventIndicator("plant.Fc", direction=+1)],
        time_events=["controller.next_event_time"],
        event_hints=["plant.event_time"],
        bindings=[ParameterBinding("controller.v_approach", "plant.v_start")],
    )


@pytest.fixture(scope="module")
def run(built_fmus, tmp_path_factory):
    master = Master(contact_system(built_fmus), step=1e-2, tolerance=1e-10)
    result = master.simulate(0.0, 1.0)
    folder = tmp_path_factory.mktemp("results")
    csv_path = folder / "run.csv"
    units = results_io.column_units(result.values, master.system)
    results_io.write_csv(csv_path, result.values, units=units,
                         types=results_io.column_types(result.values, master.system))
    stats_path = results_io.write_stats_json(folder / "run.stats.json", result, master, 0.0, 1.0)
    return master, result, csv_path, stats_path


def xml_variables(fmu: Path) -> dict[str, dict]:
    """name -> {"type", "unit", "causality"} straight from modelDescription.xml."""
    with zipfile.ZipFile(fmu) as archive:
        root = ET.fromstring(archive.read("modelDescription.xml"))
    found = {}
    for scalar in root.iter("ScalarVariable"):
        typed = next(iter(scalar))
        found[scalar.get("name")] = {"type": typed.tag, "unit": typed.get("unit"),
                                     "causality": scalar.get("causality")}
    return found


def xml_root(fmu: Path):
    with zipfile.ZipFile(fmu) as archive:
        return ET.fromstring(archive.read("modelDescription.xml"))


# --- the CSV of a real run --------------------------------------------------------------------------------


def test_the_run_has_what_the_csv_tests_need(run):
    _, result, _, _ = run
    values = result.values
    assert set(values["plant.in_contact"].tolist()) == {False, True}
    assert values["plant.impacts"][-1] == 1
    assert np.isneginf(values["plant.event_time"]).any() and np.isposinf(values["controller.next_event_time"]).any()


def test_fmpy_read_csv_reads_every_column_back_exactly(run):
    _, result, csv_path, _ = run
    read = read_csv(csv_path)
    assert read.dtype.names == result.values.dtype.names
    assert len(read) == len(result.values)
    for name in result.values.dtype.names:
        assert np.array_equal(read[name], result.values[name].astype(np.float64), equal_nan=True), name


def test_numpy_genfromtxt_reads_booleans_as_0_and_1(run):
    _, result, csv_path, _ = run
    data = np.genfromtxt(csv_path, names=True, delimiter=",")
    assert not np.isnan(data["plantin_contact"]).any()  # genfromtxt drops the dots of the names
    assert np.array_equal(data["plantin_contact"], result.values["plant.in_contact"].astype(float))
    assert np.array_equal(data["plantx2"], result["plant.x2"])
    typed = np.genfromtxt(csv_path, names=True, delimiter=",", dtype=None, deletechars="")
    assert typed.dtype["plant.in_contact"].kind == "i" and typed.dtype["plant.impacts"].kind == "i"
    assert typed.dtype["plant.x1"].kind == "f"
    assert np.array_equal(typed["plant.impacts"], result["plant.impacts"])


def test_the_csv_module_reads_the_cells_as_written(run):
    _, result, csv_path, _ = run
    with open(csv_path, newline="") as stream:
        lines = list(csv.reader(stream))
    names = result.values.dtype.names
    assert lines[0] == list(names)
    for row, cells in zip(result.values, lines[1:], strict=True):
        for name, cell in zip(names, cells, strict=True):
            value = row[name].item()
            if isinstance(value, bool):
                assert cell == ("1" if value else "0")
            elif isinstance(value, int):
                assert cell == str(value)
            else:
                assert float(cell) == value or (value != value and cell == "nan")
    header, rows = results_io.read_csv_rows(csv_path)
    assert header == list(names) and rows[-1][0] == result["time"][-1]


def test_the_first_line_is_the_quoted_header(run):
    _, result, csv_path, _ = run
    first = csv_path.read_text().splitlines()[0]
    assert first == ",".join(f'"{name}"' for name in result.values.dtype.names)


def test_pandas_reads_the_csv_with_the_right_types(run):
    pandas = pytest.importorskip("pandas")
    _, result, csv_path, _ = run
    frame = pandas.read_csv(csv_path)
    assert list(frame.columns) == list(result.values.dtype.names)
    assert frame["plant.in_contact"].dtype.kind == "i" and frame["plant.impacts"].dtype.kind == "i"
    assert np.array_equal(frame["plant.x1"].to_numpy(), result["plant.x1"])


# --- the CSV of a hand-made result: every type, awkward values -------------------------------------------

AWKWARD_REALS = [0.0, -0.0, 5e-324, 2.2250738585072014e-308, 0.1 + 0.2, 1 / 3, 1.7976931348623157e308,
                 float("inf"), float("-inf"), float("nan")]
STRINGS = ["", 'say "hi"', "a,b", "ünï", "line\nbreak", "plain", "  spaces ", "'", "\"\"", "x"]


def every_type() -> np.ndarray:
    n = len(AWKWARD_REALS)
    values = np.zeros(n, dtype=[("time", np.float64), ("a.r", np.float64), ("a.i", np.int64), ("a.b", np.bool_),
                                ("a.s", object), ("a.u", "U12")])
    values["time"] = np.arange(n) * 0.1
    values["a.r"] = AWKWARD_REALS
    values["a.i"] = [0, 1, -1, 2**31 - 1, -(2**31), 7, 8, 9, 10, 11]
    values["a.b"] = [True, False] * (n // 2)
    values["a.s"] = STRINGS
    values["a.u"] = [s[:12] for s in reversed(STRINGS)]
    return values


def test_every_type_reads_back_exactly_with_the_csv_module(tmp_path):
    values = every_type()
    path = results_io.write_csv(tmp_path / "types.csv", values)
    header, rows = results_io.read_csv_rows(path)
    assert header == list(values.dtype.names)
    assert len(rows) == len(values)
    for row, expected in zip(rows, values):
        time, real, integer, boolean, string, unicode = row
        assert time == expected["time"]
        want = float(expected["a.r"])
        assert real == want or (want != want and real != real)
        assert str(real) == str(want)  # -0.0 stays -0.0
        assert integer == int(expected["a.i"]) and boolean == int(expected["a.b"])
        assert string == expected["a.s"] and unicode == expected["a.u"]


def test_strings_are_quoted_and_numbers_are_not(tmp_path):
    values = every_type()[["time", "a.i", "a.s"]][:3]
    text = results_io.csv_text(values)
    assert text == '"time","a.i","a.s"\n0.0,0,""\n0.1,1,"say ""hi"""\n0.2,-1,"a,b"\n'


def test_fmpy_read_csv_cannot_read_string_columns_as_documented(tmp_path):
    values = every_type()[["time", "a.s"]]
    path = results_io.write_csv(tmp_path / "strings.csv", values)
    with pytest.raises(ValueError):
        read_csv(path)
    numeric = results_io.write_csv(tmp_path / "numbers.csv", every_type()[["time", "a.r", "a.i", "a.b"]])
    read = read_csv(numeric)
    assert np.array_equal(read["a.r"], np.array(AWKWARD_REALS), equal_nan=True)
    assert np.array_equal(read["a.b"], every_type()["a.b"].astype(float))


def test_pandas_reads_every_type(tmp_path):
    pandas = pytest.importorskip("pandas")
    path = results_io.write_csv(tmp_path / "types.csv", every_type())
    frame = pandas.read_csv(path, keep_default_na=False)
    assert frame["a.s"].tolist() == STRINGS
    assert frame["a.b"].tolist() == [1, 0] * 5


# --- bad input, atomic writing ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("values", "needle"),
    [(np.zeros(2, dtype=[("t", float), ("a.x", float)]), "first column must be 'time', not 't'"),
     (np.zeros(2, dtype=[("time", float), ("a.z", complex)]), "column 'a.z' has dtype complex128; allowed"),
     (np.zeros(2, dtype=[("time", float), ("a.v", float, (3,))]), "column 'a.v' holds arrays of shape (3,)"),
     (np.array([(0.0, "x"), (1.0, 3)], dtype=[("time", float), ("a.s", object)]), "column 'a.s', row 1: 3"),
     (np.zeros((2, 2)), "structured array with named columns, not ndarray")],
)
def test_bad_values_are_refused_by_name_and_the_old_file_stays(tmp_path, values, needle):
    target = tmp_path / "kept.csv"
    target.write_text("precious")
    with pytest.raises(ValueError) as caught:
        results_io.write_csv(target, values, units={})
    assert needle in str(caught.value)
    assert target.read_text() == "precious"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["kept.csv"]


def test_a_failure_while_writing_leaves_the_previous_file_and_no_fragment(tmp_path, monkeypatch):
    target = tmp_path / "kept.csv"
    target.write_text("precious")

    def full_disk(*_args):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(results_io.os, "replace", full_disk)
    with pytest.raises(OSError, match="No space left"):
        results_io.write_csv(target, every_type())
    assert target.read_text() == "precious"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["kept.csv"]


def test_a_new_file_gets_the_usual_permissions_and_a_replaced_one_keeps_its_own(tmp_path):
    fresh = results_io.write_csv(tmp_path / "new.csv", every_type())
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE(fresh.stat().st_mode) == 0o666 & ~mask
    kept = tmp_path / "old.csv"
    kept.write_text("x")
    kept.chmod(0o640)
    results_io.write_csv(kept, every_type())
    assert stat.S_IMODE(kept.stat().st_mode) == 0o640


def test_units_for_a_column_the_result_lacks_are_refused(tmp_path):
    with pytest.raises(ValueError, match=r"columns the result does not have: \['a.nope'\]"):
        results_io.write_csv(tmp_path / "x.csv", every_type(), units={"a.nope": "m"})
    assert list(tmp_path.iterdir()) == []


# --- the units sidecar ------------------------------------------------------------------------------------


def test_the_units_sidecar_holds_every_columns_declared_unit_and_type(run, built_fmus):
    _, result, csv_path, _ = run
    sidecar = results_io.units_path(csv_path)
    assert sidecar.name == "run.units.json"
    document = json.loads(sidecar.read_text())
    jsonschema.validate(document, UNITS_SCHEMA)
    assert document["csv"] == "run.csv"
    assert list(document["units"]) == list(result.values.dtype.names)
    declared = {"plant": xml_variables(built_fmus["ContactPlant"]),
                "controller": xml_variables(built_fmus["BangBangController"])}
    assert document["units"]["time"] == "s" and document["types"]["time"] == "Real"
    for name in result.values.dtype.names[1:]:
        instance, variable = name.split(".", 1)
        assert document["units"][name] == declared[instance][variable]["unit"], name
        assert document["types"][name] == declared[instance][variable]["type"], name
    assert document["units"]["plant.x1"] == "m" and document["units"]["plant.in_contact"] is None
    assert read_csv(csv_path).dtype.names[0] == "time"  # the sidecar keeps the CSV readable


def test_a_unit_given_by_the_declared_type_is_the_columns_unit(built_fmus, tmp_path):
    """FMI 2.0: a Real without a unit of its own takes its declaredType's (here Fc, made a "Force")."""
    plant = tmp_path / "ContactPlant.fmu"
    with zipfile.ZipFile(built_fmus["ContactPlant"]) as source, zipfile.ZipFile(plant, "w") as copy:
        for name in source.namelist():
            data = source.read(name)
            if name == "modelDescription.xml":
                typed = b'<TypeDefinitions><SimpleType name="Force"><Real unit="N"/></SimpleType></TypeDefinitions>'
                fc = data.index(b'name="Fc"')
                assert b"</UnitDefinitions>" in data and data.index(b'<Real unit="N"/>', fc) < data.index(b"</", fc)
                data = data[:fc] + data[fc:].replace(b'<Real unit="N"/>', b'<Real declaredType="Force"/>', 1)
                data = data.replace(b"</UnitDefinitions>", b"</UnitDefinitions>" + typed, 1)
            copy.writestr(name, data)
    values = np.zeros(2, dtype=[("time", float), ("plant.Fc", float), ("plant.x1", float)])
    assert results_io.column_units(values, System([Instance("plant", plant)])) == {
        "time": "s", "plant.Fc": "N", "plant.x1": "m"}


# --- the stats JSON ---------------------------------------------------------------------------------------


def refuse_constant(token):
    raise AssertionError(f"{token} is not JSON")


def test_the_stats_json_of_a_real_run_validates_and_says_what_ran(run, built_fmus):
    master, result, _, stats_path = run
    stats = json.loads(stats_path.read_text(), parse_constant=refuse_constant)
    jsonschema.Draft202012Validator.check_schema(STATS_SCHEMA)
    jsonschema.validate(stats, STATS_SCHEMA)
    assert stats["schema_version"] == 1 and stats["complete"] is True and stats["error"] is None
    assert stats["settings"] == {"start_time": 0.0, "stop_time": 1.0, "step": 1e-2, "tolerance": 1e-10,
                                 "fixed_step": False, **{k: v for k, v in stats["settings"].items()
                                                         if k not in ("start_time", "stop_time", "step",
                                                                      "tolerance", "fixed_step")}}
    for entry, (name, key) in zip(stats["fmus"], [("plant", "ContactPlant"), ("controller", "BangBangController")]):
        fmu = built_fmus[key]
        root = xml_root(fmu)
        assert entry["instance"] == name and entry["path"] == str(fmu)
        assert entry["sha256"] == hashlib.sha256(fmu.read_bytes()).hexdigest()
        assert entry["size_bytes"] == fmu.stat().st_size
        assert entry["guid"] == root.get("guid") and entry["generation_tool"] == root.get("generationTool")
        assert entry["model_identifier"] == root.find("CoSimulation").get("modelIdentifier")
        assert entry["error"] is None
    software = stats["software"]
    assert software["fmpy"] == metadata.version("fmpy") and software["pythonfmu"] == metadata.version("pythonfmu")
    assert software["numpy"] == np.__version__ and software["python"] == platform.python_version()
    assert software["approach-and-touch-fmu"] == "0.1.0"


def test_fmu_info_reads_the_model_description_when_not_given_one(built_fmus):
    fmu = built_fmus["ContactPlant"]
    info = results_io.fmu_info("plant", fmu)
    root = xml_root(fmu)
    assert info["error"] is None and info["guid"] == root.get("guid") and info["fmi_version"] == "2.0"
    assert info["model_identifier"] == root.find("CoSimulation").get("modelIdentifier")
    assert info["interface"] == "CoSimulation" and info["model_name"] == root.get("modelName")


def pyproject_version() -> str:
    text = (ROOT / "pyproject.toml").read_text()
    return next(line.split('"')[1] for line in text.splitlines() if line.startswith("version"))


@pytest.mark.parametrize(("installed", "expected"), [("9.9.9", "9.9.9"), (None, "pyproject")])
def test_the_project_version_is_the_installed_one_else_the_checkouts(monkeypatch, installed, expected):
    """Installed, the distribution's version counts; in a checkout that is not installed, pyproject.toml's."""
    real = metadata.version

    def version(name):
        if name != results_io.PROJECT:
            return real(name)
        if installed is None:
            raise metadata.PackageNotFoundError(name)
        return installed

    monkeypatch.setattr(results_io.metadata, "version", version)
    assert results_io.project_version() == (pyproject_version() if expected == "pyproject" else expected)


def test_the_stats_json_counts_events_and_final_values(run):
    master, result, _, stats_path = run
    stats = json.loads(stats_path.read_text())
    s = result.statistics
    assert stats["events"] == [{"time": e.time, "indicator": e.indicator, "direction": e.direction, "kind": e.kind}
                               for e in s.events]
    assert [e["kind"] for e in stats["events"]] == ["state"] + ["time"] * 3
    counts = stats["counts"]
    assert counts["do_step_calls"] == s.do_step_calls and counts["do_step_calls_total"] == sum(s.do_step_calls.values())
    assert (counts["rollbacks"], counts["location_trials"], counts["communication_steps"]) == \
        (s.rollbacks, s.location_trials, s.steps)
    assert (counts["state_events"], counts["time_events"], counts["rows"]) == (1, 3, len(result.values))
    last = result.values[-1]
    assert stats["final_time"] == last["time"]
    assert set(stats["final_values"]) == set(result.values.dtype.names[1:])
    for name, value in stats["final_values"].items():
        expected = last[name].item()
        assert type(value) is type(expected) or isinstance(value, str), name  # bool stays bool, int int
        assert (float(value) == expected) if isinstance(value, str) else value == expected, name
    assert stats["final_values"]["plant.impacts"] == 1 and stats["final_values"]["plant.in_contact"] is True
    assert stats["start_values"] == {"plant.x1_start": 0.0, "plant.delta": 0.1, "controller.strategy": 4}
    assert stats["parameters"] == {k: v for k, v in result.parameters.items()}
    assert stats["parameters"]["controller.v_approach"] == result["plant.v"][0]
    assert stats["units"]["plant.Fc"] == "N" and stats["types"]["plant.impacts"] == "Integer"
    assert stats["system"]["connections"] == [{"source": "plant.Fc", "target": "controller.Fc"},
                                              {"source": "controller.Q", "target": "plant.Q"}]


def test_a_failed_run_gets_stats_that_say_so(built_fmus, tmp_path):
    master = Master(contact_system(built_fmus, m=-1.0), step=1e-2)
    with pytest.raises(MasterError) as caught:
        master.simulate(0.0, 1.0)
    path = results_io.write_stats_json(tmp_path / "failed.json", caught.value.result, master, 0.0, 1.0)
    stats = json.loads(path.read_text())
    jsonschema.validate(stats, STATS_SCHEMA)
    assert stats["complete"] is False and "m = -1.0 is out of range" in stats["error"]
    assert stats["start_values"]["plant.m"] == -1.0
    assert stats["fmus"][0]["guid"] == xml_root(built_fmus["ContactPlant"]).get("guid")
    nothing = results_io.stats_dict(None, master, 0.0, 1.0, error="could not load")
    jsonschema.validate(nothing, STATS_SCHEMA)
    assert nothing["error"] == "could not load" and nothing["counts"]["rows"] == 0 and nothing["final_time"] is None
    assert nothing["counts"] == {"do_step_calls": {}, "do_step_calls_total": 0, "rollbacks": 0, "location_trials": 0,
                                 "communication_steps": 0, "derivative_calls": {}, "state_events": 0,
                                 "time_events": 0, "rows": 0}
    with pytest.raises(ValueError, match="error must say why"):
        results_io.stats_dict(None, master, 0.0, 1.0)


def test_a_missing_fmu_file_is_recorded_not_fatal(run, tmp_path):
    master, result, _, _ = run
    gone = System([Instance("plant", tmp_path / "gone.fmu")])
    info = results_io.stats_dict(result, type("M", (), {"system": gone, "step": 0.1, "tolerance": 1e-9,
                                                        "fixed_step": False})(), 0.0, 1.0)
    assert info["fmus"][0]["sha256"] is None and "gone.fmu" in info["fmus"][0]["error"]
    jsonschema.validate(info, STATS_SCHEMA)


def test_the_schema_rejects_what_it_should(run):
    _, _, _, stats_path = run
    stats = json.loads(stats_path.read_text())
    for broken in ({**stats, "schema_version": 2}, {k: v for k, v in stats.items() if k != "fmus"},
                   {**stats, "counts": {**stats["counts"], "rollbacks": -1}},
                   {**stats, "events": [{**stats["events"][0], "kind": "other"}]},
                   {**stats, "final_values": {"plant.x1": None}}):
        with pytest.raises(jsonschema.ValidationError):
            jsonschema.validate(broken, STATS_SCHEMA)


def test_settings_carry_every_option_of_the_master_json_can_hold(built_fmus):
    class OptionsMaster(Master):
        def __init__(self, system, step=1e-2, max_steps=1000, timeout=None, on_hang=print, label="x"):
            super().__init__(system, step=step)
            self.max_steps, self.timeout, self.on_hang, self.label = max_steps, timeout, on_hang, label

    master = OptionsMaster(contact_system(built_fmus), step=0.5, max_steps=7)
    settings = results_io.master_settings(master, 0.0, 2.0)
    assert settings == {"start_time": 0.0, "stop_time": 2.0, "step": 0.5, "tolerance": 1e-10, "fixed_step": False,
                        "max_steps": 7, "timeout": None, "label": "x"}  # on_hang, a callable, is left out


def test_a_result_with_strings_and_non_finite_reals_gives_strict_json(tmp_path):
    values = every_type()
    result = SimpleNamespace(values=values, statistics=Statistics({"a": 3}), messages=[], complete=True, error=None,
                             parameters={"a.p": float("nan")})
    master = SimpleNamespace(system=System([Instance("a", tmp_path / "a.fmu", {"s_in": "start"})]), step=0.1,
                             tolerance=1e-9, fixed_step=True)
    path = results_io.write_stats_json(tmp_path / "s.json", result, master, 0.0, 1.0)
    stats = results_io.read_stats_json(path)  # strict: a NaN token would fail
    jsonschema.validate(stats, STATS_SCHEMA)
    assert stats["final_values"] == {"a.r": "nan", "a.i": 11, "a.b": False, "a.s": "x", "a.u": ""}
    assert stats["parameters"] == {"a.p": "nan"} and stats["start_values"] == {"a.s_in": "start"}
    assert stats["types"] == {"time": "Real", "a.r": "Real", "a.i": "Integer", "a.b": "Boolean", "a.s": "String",
                              "a.u": "String"}
    (tmp_path / "nan.json").write_text('{"x": NaN}')
    with pytest.raises(ValueError, match="NaN is not JSON"):
        results_io.read_stats_json(tmp_path / "nan.json")


def test_non_finite_reals_become_strings():
    assert [results_io.json_value(v) for v in (float("inf"), -np.inf, np.nan, np.float64(1.5), np.int64(3),
                                               np.bool_(True))] == ["inf", "-inf", "nan", 1.5, 3, True]
    assert type(results_io.json_value(np.int64(3))) is int


# --- a compiled C FMU (not PythonFMU) ---------------------------------------------------------------------


def test_a_c_fmu_run_writes_and_reads_back(tmp_path):
    if c_fmus.compiler() is None:
        if os.environ.get("CI"):
            pytest.fail("no C compiler (CI is set: a missing tool is a failure, not a skip)")
        pytest.skip("no C compiler: install gcc to build the C test FMUs")
    ball = c_fmus.build("BouncingBall", tmp_path)
    master = Master(System([Instance("ball", ball)], indicators=[EventIndicator("ball.bounces")]), step=0.01)
    result = master.simulate(0.0, 2.0)
    csv_path = results_io.write_csv(tmp_path / "ball.csv", result.values,
                                    units=results_io.column_units(result.values, master.system))
    read = read_csv(csv_path)
    assert np.array_equal(read["ball.bounces"], result["ball.bounces"].astype(float))
    assert np.array_equal(read["ball.h"], result["ball.h"])
    stats = json.loads(results_io.write_stats_json(tmp_path / "ball.json", result, master, 0.0, 2.0).read_text())
    jsonschema.validate(stats, STATS_SCHEMA)
    assert stats["fmus"][0]["generation_tool"] == "tests/c_fmus.py"
    assert stats["counts"]["state_events"] == 4 and stats["final_values"]["ball.bounces"] == 4


# --- the module is generic --------------------------------------------------------------------------------


def test_results_io_imports_nothing_of_the_application():
    tree = ast.parse((ROOT / "harness" / "cosim" / "results_io.py").read_text())
    imported = {alias.name for node in ast.walk(tree) if isinstance(node, ast.Import) for alias in node.names}
    imported |= {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)}
    engine = {"harness.cosim.outputs", "harness.cosim.system", "harness.cosim.archive"}  # generic: files, what a
    # System is, and model descriptions read within the archive's limits
    assert {name for name in imported if name.startswith("harness")} <= engine, imported
    assert imported <= {"__future__", "csv", "dataclasses", "hashlib", "inspect", "json", "math", "os", "platform",
                        "re", "sys", "collections.abc", "importlib", "pathlib", "numpy", "fmpy", *engine}, imported

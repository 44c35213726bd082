"""dist/ApproachAndTouch.ssp: what it holds, that it is valid SSP 1.0 and up to date, and harness.cosim.ssp's reader."""

from __future__ import annotations

import io
import shutil
import zipfile
from dataclasses import replace

import numpy as np
import pytest
from fmpy.ssp.ssd import find_components, read_ssd
from lxml import etree

import build_fmu
from harness import scenario_ssp
from harness.__main__ import main
from harness.cosim import ssp
from harness.cosim.archive import Limits
from harness.cosim.master import Connection, EventIndicator, Master, ParameterBinding
from harness.design import design
from harness.scenario import CONTROLLER_FMU, PLANT_FMU, approach_and_touch_system

SHIPPED = build_fmu.DIST / build_fmu.SSP_NAME
PAPER = {"m": 1.0, "k": 100.0, "c": 2.0, "Fd": 5.0, "Qm": 10.0}


def ssd_of(path) -> bytes:
    with zipfile.ZipFile(path) as archive:
        return archive.read("SystemStructure.ssd")


def rezip(path, target, ssd_text: bytes):
    """A copy of the SSP at ``path`` with another SystemStructure.ssd."""
    with zipfile.ZipFile(path) as source, zipfile.ZipFile(target, "w") as copy:
        for name in source.namelist():
            copy.writestr(name, ssd_text if name == "SystemStructure.ssd" else source.read(name))
    return target


# --- the shipped file -------------------------------------------------------------------------------------


def test_the_shipped_ssp_is_what_build_fmu_makes_of_the_dist_fmus(tmp_path):
    assert SHIPPED.exists(), f"{SHIPPED} is missing: run `python build_fmu.py`"
    fresh = build_fmu.build_ssp(tmp_path, {"ContactPlant": PLANT_FMU, "BangBangController": CONTROLLER_FMU})
    stale = ("dist/ApproachAndTouch.ssp is stale against dist/*.fmu, harness/scenario_ssp.py or harness/cosim/ssp.py: "
             "run `python build_fmu.py`")
    assert ssd_of(SHIPPED) == ssd_of(fresh), stale
    with zipfile.ZipFile(SHIPPED) as archive:
        assert sorted(archive.namelist()) == ["SystemStructure.ssd", "resources/BangBangController.fmu",
                                              "resources/ContactPlant.fmu"]
        assert archive.read("resources/ContactPlant.fmu") == PLANT_FMU.read_bytes(), stale
        assert archive.read("resources/BangBangController.fmu") == CONTROLLER_FMU.read_bytes(), stale
    assert fresh.read_bytes() == SHIPPED.read_bytes()  # deterministic: same FMUs, same bytes


def test_build_fmu_writes_the_ssp_after_the_fmus(built_fmus, tmp_path):
    written = build_fmu.build_ssp(tmp_path, built_fmus)
    assert written == tmp_path / "ApproachAndTouch.ssp"
    plant = ssp.load_ssp(written, extract_to=tmp_path / "fmus").system.instances[0]
    assert plant.start_values["v_start"] == design(4, **PAPER).v_approach


def test_the_shipped_ssp_validates_against_the_ssp_schemas():
    ssp.validate_ssd(ssd_of(SHIPPED))  # the SSD schema, and every inline parameter set against the SSV schema
    described = read_ssd(str(SHIPPED), validate=True)  # FMPy reads it with validation on
    assert described.version == "1.0" and described.name == "ApproachAndTouch"
    assert [(c.name, c.source) for c in find_components(described.system)] == [
        ("plant", "resources/ContactPlant.fmu"), ("controller", "resources/BangBangController.fmu")]


@pytest.mark.parametrize(("old", "new", "message"), [
    (b'kind="input"', b'kind="sideways"', "kind"),
    (b'<ssv:Real value="100.0"/>', b'<ssv:Real valu="100.0"/>', "valu"),
    (b'ssv:ParameterSet version="1.0"', b"ssv:ParameterSet", "version"),
])
def test_validation_catches_a_broken_ssd(old, new, message):
    text = ssd_of(SHIPPED)
    assert old in text
    with pytest.raises(ssp.SspError, match=message):
        ssp.validate_ssd(text.replace(old, new, 1))


def test_the_shipped_ssp_holds_the_4_step_case():
    root = etree.fromstring(ssd_of(SHIPPED))
    ns = ssp.NSMAP
    connections = [(c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
                   for c in root.iterfind("ssd:System/ssd:Connections/ssd:Connection", ns)]
    assert connections == [("plant", "Fc", "controller", "Fc"), ("controller", "Q", "plant", "Q")]

    def parameters(component):
        found = root.find(f"ssd:System/ssd:Elements/ssd:Component[@name='{component}']", ns)
        parameter_set, fixed_step = found.iterfind("ssd:ParameterBindings/ssd:ParameterBinding/"
                                                   "ssd:ParameterValues/ssv:ParameterSet", ns)
        assert (parameter_set.get("name"), fixed_step.get("name")) == ("strategy4", "strategy4_fixed_step")
        return {p.get("name"): (etree.QName(p[0]).localname, p[0].get("value"))
                for p in parameter_set.iterfind("ssv:Parameters/ssv:Parameter", ns)}

    plant, controller = parameters("plant"), parameters("controller")
    assert controller["strategy"] == ("Integer", "4")
    assert {name: float(controller[name][1]) for name in PAPER} == PAPER
    v_approach = design(4, **PAPER).v_approach  # what the controller calculates (the same code is in its FMU)
    assert plant["v_start"] == ("Real", repr(v_approach))
    assert float(plant["v_start"][1]) == pytest.approx(3.540496703628003, abs=1e-14)  # tests/reference/fig6
    assert {name: float(plant[name][1]) for name in ("m", "k", "c", "delta", "x1_start")} == \
        {"m": 1.0, "k": 100.0, "c": 2.0, "delta": 0.1, "x1_start": 0.0}

    default = root.find("ssd:DefaultExperiment", ns)
    assert (float(default.get("startTime")), float(default.get("stopTime"))) == (0.0, 1.0)
    (algorithm,) = default.iterfind("ssd:Annotations/ssc:Annotation[@type='com.opensimulationplatform']/"
                                    "osp:Algorithm/osp:FixedStepAlgorithm", ns)
    assert float(algorithm.get("baseStepSize")) == 1e-4


def test_every_namespace_is_declared_on_the_root_element():
    """libcosim reads the SSD without namespaces: an xmlns attribute on an inner element becomes a child."""
    text = ssd_of(SHIPPED)
    assert text.count(b"xmlns:") == len(ssp.NSMAP)
    root = etree.fromstring(text)
    assert root.nsmap == ssp.NSMAP
    prefixes = {etree.QName(element).namespace: element.prefix for element in root.iter()}
    assert prefixes == {ssp.SSD: "ssd", ssp.SSC: "ssc", ssp.SSV: "ssv", ssp.OSP: "osp", ssp.MASTER: "master"}


def test_fmpy_parameter_set_carries_the_component_names():
    values = {p.name: p.value for p in ssp.fmpy_parameter_set(SHIPPED).parameters}
    assert values["plant.v_start"] == repr(design(4, **PAPER).v_approach)
    assert values["controller.strategy"] == "4"
    assert len(values) == 13


# --- the reader and our master ---------------------------------------------------------------------------


def test_the_reader_gives_the_scenarios_system(tmp_path):
    read = ssp.load_ssp(SHIPPED, extract_to=tmp_path)
    expected = approach_and_touch_system(4, scenario_ssp.approach_and_touch_start_values(4))
    assert read.name == "ApproachAndTouch" and read.parameter_sets == ["strategy4", "strategy4_fixed_step"]
    assert read.experiment == ssp.Experiment(0.0, 1.0, 1e-4)
    assert read.system.connections == expected.connections
    assert read.system.indicators == expected.indicators
    assert read.system.time_events == expected.time_events
    assert read.system.bindings == []
    for got, want in zip(read.system.instances, expected.instances):
        assert got.name == want.name and got.fmu.name == want.fmu.name
        assert got.fmu.read_bytes() == want.fmu.read_bytes()
        assert got.start_values == want.start_values


def test_our_master_on_the_ssp_is_our_master_on_the_scenario(tmp_path):
    from_ssp = Master(ssp.ssp_system(SHIPPED, extract_to=tmp_path), step=1e-2).simulate(0.0, 1.0)
    from_scenario = Master(approach_and_touch_system(4), step=1e-2).simulate(0.0, 1.0)
    assert from_ssp.values.dtype == from_scenario.values.dtype
    for name in from_ssp.values.dtype.names:
        assert np.array_equal(from_ssp.values[name], from_scenario.values[name]), name
    assert from_ssp.statistics.events == from_scenario.statistics.events


def test_a_strategy_replaces_the_files_and_binds_v_start(tmp_path):
    system = scenario_ssp.approach_and_touch_ssp_system(SHIPPED, {"controller.Qm": 12.0}, strategy=2,
                                                        extract_to=tmp_path / "a")
    plant, controller = system.instances
    assert "v_start" not in plant.start_values
    assert controller.start_values["strategy"] == 2 and controller.start_values["Qm"] == 12.0
    assert system.bindings == [ParameterBinding("controller.v_approach", "plant.v_start")]
    explicit = scenario_ssp.approach_and_touch_ssp_system(SHIPPED, {"plant.v_start": 1.0}, strategy=2,
                                                          extract_to=tmp_path / "b")
    assert explicit.instances[0].start_values["v_start"] == 1.0 and explicit.bindings == []
    with pytest.raises(ValueError, match="no instance 'wall'"):
        scenario_ssp.approach_and_touch_ssp_system(SHIPPED, {"wall.k": 1.0}, extract_to=tmp_path / "c")


def test_write_then_read_keeps_the_system(tmp_path):
    system = approach_and_touch_system(2, {"plant.v_start": 1.0, "controller.contact_threshold": 0.5})
    written = ssp.write_ssp(tmp_path / "s.ssp", system, ssp.Experiment(0.0, 2.0, 1e-3), parameter_set="mine")
    read = ssp.load_ssp(written, extract_to=tmp_path / "fmus")
    assert read.experiment == ssp.Experiment(0.0, 2.0, 1e-3) and read.parameter_sets == ["mine"]
    assert read.folder == tmp_path / "fmus" and read.system.instances[0].fmu.is_file()
    assert read.system.indicators == [EventIndicator("plant.gap"), EventIndicator("plant.impacts"),
                                      EventIndicator("plant.Fc", direction=+1, level=0.5)]
    assert [i.start_values for i in read.system.instances] == [i.start_values for i in system.instances]
    assert isinstance(read.system.instances[1].start_values["strategy"], int)


def test_the_writer_refuses_what_an_ssp_cannot_say(tmp_path):
    with pytest.raises(ssp.SspError, match="parameter bindings"):
        ssp.write_ssp(tmp_path / "a.ssp", approach_and_touch_system(4))  # v_start bound to v_approach
    system = approach_and_touch_system(4, {"plant.v_start": 1.0, "plant.mass": 2.0})
    with pytest.raises(ssp.SspError, match="no variable 'mass'"):
        ssp.write_ssp(tmp_path / "b.ssp", system)
    wrong = replace(approach_and_touch_system(4, {"plant.v_start": 1.0}),
                    connections=[Connection("plant.impacts", "controller.Fc")])
    with pytest.raises(ssp.SspError, match="different types"):
        ssp.write_ssp(tmp_path / "c.ssp", wrong)
    assert not list(tmp_path.glob("*.ssp"))


def test_the_reader_applies_system_bindings_last_and_reads_ssv_files(tmp_path):
    text = ssd_of(SHIPPED).decode()
    system_binding = (
        '<ssd:ParameterBindings><ssd:ParameterBinding source="resources/late.ssv"/></ssd:ParameterBindings>')
    text = text.replace("    <ssd:Elements>", f"    {system_binding}\n    <ssd:Elements>", 1)  # schema order
    ssv = (b'<?xml version="1.0" encoding="UTF-8"?>\n'
           b'<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
           b'version="1.0" name="late"><ssv:Parameters><ssv:Parameter name="plant.k">'
           b'<ssv:Real value="120.0"/></ssv:Parameter></ssv:Parameters></ssv:ParameterSet>')
    target = rezip(SHIPPED, tmp_path / "bound.ssp", text.encode())
    with zipfile.ZipFile(target, "a") as archive:
        archive.writestr("resources/late.ssv", ssv)
    read = ssp.load_ssp(target, extract_to=tmp_path / "fmus")
    assert read.system.instances[0].start_values["k"] == 120.0
    assert read.parameter_sets == ["strategy4", "strategy4_fixed_step", "late"]


@pytest.mark.parametrize(("edit", "message"), [
    (lambda t: t.replace('<ssd:Connection startElement="plant" startConnector="Fc" endElement="controller" '
                         'endConnector="Fc"/>',
                         '<ssd:Connection startElement="plant" startConnector="Fc" endElement="controller" '
                         'endConnector="Fc"><ssc:LinearTransformation factor="2.0"/></ssd:Connection>'),
     "transformations"),
    (lambda t: t.replace('source="resources/ContactPlant.fmu"', 'source="elsewhere/ContactPlant.fmu"'),
     "not in the SSP file"),
])
def test_the_reader_says_what_it_does_not_support(tmp_path, edit, message):
    text = ssd_of(SHIPPED).decode()
    edited = edit(text)
    assert edited != text
    with pytest.raises(ssp.SspError, match=message):
        ssp.load_ssp(rezip(SHIPPED, tmp_path / "x.ssp", edited.encode()), extract_to=tmp_path / "fmus")


def test_the_reader_rejects_what_is_not_an_ssp(tmp_path):
    with pytest.raises(ssp.SspError, match="does not exist"):
        ssp.load_ssp(tmp_path / "missing.ssp")
    (tmp_path / "plain.ssp").write_text("not a zip")
    with pytest.raises(ssp.SspError, match="not a zip"):
        ssp.load_ssp(tmp_path / "plain.ssp")
    empty = io.BytesIO()
    with zipfile.ZipFile(empty, "w") as archive:
        archive.writestr("readme.txt", "")
    (tmp_path / "empty.ssp").write_bytes(empty.getvalue())
    with pytest.raises(ssp.SspError, match="no SystemStructure.ssd"):
        ssp.load_ssp(tmp_path / "empty.ssp")


# --- python -m harness simulate --ssp ---------------------------------------------------------------------


def test_simulate_with_the_ssp_prints_what_the_default_scenario_prints(tmp_path, capsys):
    assert main(["simulate", "--no-plot", "--output", str(tmp_path / "scenario.csv")]) == 0
    from_scenario = capsys.readouterr().out
    assert main(["simulate", "--ssp", str(SHIPPED), "--no-plot", "--output", str(tmp_path / "ssp.csv")]) == 0
    from_ssp = capsys.readouterr().out
    # the same, and one line more: where start, stop and step came from (the file's DefaultExperiment)
    lines = from_ssp.replace("ssp.csv", "scenario.csv").splitlines()
    assert lines[1] == ("  start 0.0 s and stop 1.0 s from ApproachAndTouch.ssp's DefaultExperiment; h = 0.01 s: this "
                        "command's defaults (not in the SSP's DefaultExperiment)")
    assert "\n".join(lines[:1] + lines[2:]) + "\n" == from_scenario
    assert (tmp_path / "ssp.csv").read_bytes() == (tmp_path / "scenario.csv").read_bytes()
    assert "impacts: 1;" in from_ssp and "state event at t = 0.028244624523 s" in from_ssp


def test_simulate_with_the_ssp_takes_a_strategy_and_start_values(tmp_path, capsys):
    assert main(["simulate", "--ssp", str(SHIPPED), "--strategy", "2", "--start-values", "plant.delta", "0.2",
                 "--no-plot", "--output", str(tmp_path / "r.csv")]) == 0
    out = capsys.readouterr().out
    t_contact = 0.2 / design(2, **PAPER).v_approach
    assert "impacts: 1;" in out and f"state event at t = {t_contact:.9f}" in out


def test_simulate_with_a_missing_ssp_file_exits_2(tmp_path, capsys):
    with pytest.raises(SystemExit) as stopped:
        main(["simulate", "--ssp", str(tmp_path / "none.ssp"), "--output", str(tmp_path / "r.csv")])
    assert stopped.value.code == 2
    assert "does not exist" in capsys.readouterr().err


def test_simulate_with_the_ssp_refuses_other_fmus(tmp_path, capsys):
    with pytest.raises(SystemExit) as stopped:
        main(["simulate", "--ssp", str(SHIPPED), "--plant-fmu", str(PLANT_FMU.with_name("Other.fmu")),
              "--output", str(tmp_path / "r.csv")])
    assert stopped.value.code == 2
    assert "do not apply with --ssp" in capsys.readouterr().err
    assert not (tmp_path / "r.csv").exists()


def test_the_second_parameter_set_is_designed_for_fixed_step_hosts(tmp_path):
    """Every reader takes a component's first set unless told another; the second differs only in the
    controller's max_delay (2 h for h = 1 ms, harness.design.jacobi_max_delay) and the v_start it designs."""
    from harness.design import Uncertainty, robust_design

    first = ssp.load_ssp(SHIPPED, extract_to=tmp_path / "a").system.instances
    second = ssp.load_ssp(SHIPPED, extract_to=tmp_path / "b", parameter_set="strategy4_fixed_step").system.instances
    assert "max_delay" not in first[1].start_values
    assert second[1].start_values == {**first[1].start_values, "max_delay": 2e-3}
    robust = robust_design(4, **PAPER, uncertainty=Uncertainty(max_delay=2e-3))
    assert second[0].start_values == {**first[0].start_values, "v_start": robust.v_approach}
    assert 3.5 < robust.v_approach < first[0].start_values["v_start"]
    fmpy_values = {p.name: p.value for p in ssp.fmpy_parameter_set(SHIPPED, "strategy4_fixed_step").parameters}
    assert fmpy_values["controller.max_delay"] == repr(2e-3) and len(fmpy_values) == 14
    with pytest.raises(ssp.SspError, match="no parameter set 'fast'.*'strategy4', 'strategy4_fixed_step'"):
        ssp.load_ssp(SHIPPED, extract_to=tmp_path / "c", parameter_set="fast")


# --- the reader's and the writer's edges (from the mutation round) -----------------------------------------


def shipped_with(tmp_path, old: str, new: str, name: str = "x.ssp"):
    """A copy of the shipped SSP whose SystemStructure.ssd has ``old`` replaced by ``new`` (once)."""
    text = ssd_of(SHIPPED).decode()
    assert old in text
    return rezip(SHIPPED, tmp_path / name, text.replace(old, new, 1).encode())


def test_comments_in_the_elements_and_the_annotation_are_skipped(tmp_path):
    text = ssd_of(SHIPPED).decode()
    for old in ("<ssd:Elements>", '<ssc:Annotation type="approach-and-touch-fmu.master">', "<master:Events>"):
        assert old in text
        text = text.replace(old, f"{old}<!-- a note -->", 1)
    read = ssp.load_ssp(rezip(SHIPPED, tmp_path / "noted.ssp", text.encode()), extract_to=tmp_path / "fmus")
    shipped = ssp.load_ssp(SHIPPED, extract_to=tmp_path / "plain")
    assert [i.name for i in read.system.instances] == ["plant", "controller"]
    assert read.system.indicators == shipped.system.indicators and len(read.system.indicators) == 3
    assert read.system.time_events == ["controller.next_event_time"]
    assert read.system.event_hints == ["plant.event_time"]


def test_an_event_variable_without_an_instance_is_refused(tmp_path):
    crafted = shipped_with(tmp_path, '<master:StateEvent variable="plant.gap"/>',
                           '<master:StateEvent variable=".gap"/>')
    with pytest.raises(ssp.SspError, match=r"StateEvent variable='\.gap'; allowed: instance\.variable"):
        ssp.load_ssp(crafted, extract_to=tmp_path / "fmus")


def test_a_stop_time_equal_to_the_start_time_is_refused(tmp_path):
    crafted = shipped_with(tmp_path, 'startTime="0.0"', 'startTime="1.0"')
    with pytest.raises(ssp.SspError, match="stopTime = 1.0 must be after startTime = 1.0"):
        ssp.load_ssp(crafted, extract_to=tmp_path / "fmus")


def test_the_reader_validates_the_ssd_unless_told_not_to(tmp_path):
    crafted = shipped_with(tmp_path, 'kind="input"', 'kind="sideways"')  # a connector kind the reader ignores
    with pytest.raises(ssp.SspError, match="x.ssp.*sideways"):
        ssp.load_ssp(crafted, extract_to=tmp_path / "a")
    assert [i.name for i in ssp.load_ssp(crafted, extract_to=tmp_path / "b", validate=False).system.instances] == [
        "plant", "controller"]


def test_the_reader_validates_an_ssv_file_unless_told_not_to(tmp_path):
    binding = '<ssd:ParameterBindings><ssd:ParameterBinding source="resources/late.ssv"/></ssd:ParameterBindings>'
    target = shipped_with(tmp_path, "    <ssd:Elements>", f"    {binding}\n    <ssd:Elements>")
    ssv = (b'<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
           b'name="late"><ssv:Parameters><ssv:Parameter name="plant.k">'  # no version: the schema wants one
           b'<ssv:Real value="120.0"/></ssv:Parameter></ssv:Parameters></ssv:ParameterSet>')
    with zipfile.ZipFile(target, "a") as archive:
        archive.writestr("resources/late.ssv", ssv)
    with pytest.raises(ssp.SspError, match="resources/late.ssv: .*version"):
        ssp.load_ssp(target, extract_to=tmp_path / "a")
    unchecked = ssp.load_ssp(target, extract_to=tmp_path / "b", validate=False)
    assert unchecked.system.instances[0].start_values["k"] == 120.0


def test_a_failed_read_leaves_the_folder_it_was_given(tmp_path):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("precious")
    crafted = shipped_with(tmp_path, 'startTime="0.0"', 'startTime="2.0"')
    with pytest.raises(ssp.SspError, match="must be after startTime"):
        ssp.load_ssp(crafted, extract_to=mine)
    assert (mine / "notes.txt").read_text() == "precious"


def test_the_fmus_are_extracted_into_a_folder_made_with_its_parents(tmp_path):
    read = ssp.load_ssp(SHIPPED, extract_to=tmp_path / "not" / "yet")
    assert read.system.instances[0].fmu == tmp_path / "not" / "yet" / "plant" / "ContactPlant.fmu"
    assert read.system.instances[0].fmu.read_bytes() == PLANT_FMU.read_bytes()


def plant_fmu_with(target, old: bytes, new: bytes):
    """A copy of the ContactPlant FMU whose modelDescription.xml has ``old`` replaced by ``new``."""
    with zipfile.ZipFile(PLANT_FMU) as source, zipfile.ZipFile(target, "w") as copy:
        for name in source.namelist():
            data = source.read(name)
            if name == "modelDescription.xml":
                assert old in data
                data = data.replace(old, new, 1)
            copy.writestr(name, data)
    return target


def system_with_plant(plant):
    system = approach_and_touch_system(2, {"plant.v_start": 1.0})
    return replace(system, instances=[replace(system.instances[0], fmu=plant), system.instances[1]])


def test_a_unit_with_a_factor_and_an_offset_is_written_with_them(tmp_path):
    plant = plant_fmu_with(tmp_path / "ContactPlant.fmu", b'<BaseUnit m="1"/>',
                           b'<BaseUnit m="1" factor="0.001" offset="0.5"/>')  # only the plant declares m
    root = etree.fromstring(ssd_of(ssp.write_ssp(tmp_path / "s.ssp", system_with_plant(plant))))
    (metre,) = root.iterfind("ssd:Units/ssc:Unit[@name='m']/ssc:BaseUnit", ssp.NSMAP)
    assert dict(metre.attrib) == {"m": "1", "factor": "0.001", "offset": "0.5"}
    (newton,) = root.iterfind("ssd:Units/ssc:Unit[@name='N']/ssc:BaseUnit", ssp.NSMAP)
    assert dict(newton.attrib) == {"kg": "1", "m": "1", "s": "-2"}  # factor 1 and offset 0 are left out


def test_a_unit_two_fmus_define_differently_is_refused(tmp_path):
    """The SSD declares each unit once: the plant's N of 1000 kg m/s2 and the controller's N of 1 kg m/s2
    cannot both be said (the writer used to keep the last FMU's silently)."""
    plant = plant_fmu_with(tmp_path / "ContactPlant.fmu", b'<BaseUnit kg="1" m="1" s="-2"/>',
                           b'<BaseUnit kg="1" m="1" s="-2" factor="1000.0"/>')
    with pytest.raises(ssp.SspError, match=r"unit 'N' is kg=1 m=1 s=-2 factor=1000.0 in ContactPlant.fmu but "
                                           r"kg=1 m=1 s=-2 in BangBangController.fmu; an SSP declares each unit once"):
        ssp.write_ssp(tmp_path / "s.ssp", system_with_plant(plant))
    assert not (tmp_path / "s.ssp").exists()


def test_a_broken_inline_parameter_set_is_named_by_its_place_and_name():
    text = ssd_of(SHIPPED)
    with pytest.raises(ssp.SspError, match=r"inline ssv:ParameterSet 1 \('strategy4', line \d+\)"):
        ssp.validate_ssd(text.replace(b'ssv:ParameterSet version="1.0"', b"ssv:ParameterSet", 1))


def test_a_component_name_of_200_bytes_is_allowed_and_one_of_201_is_not():
    assert ssp.check_component_name("a" * 200) == "a" * 200
    with pytest.raises(ssp.SspError, match="is 201 bytes long"):
        ssp.check_component_name("a" * 201)


def test_a_refused_read_of_a_file_whose_temporary_folder_is_gone_says_why(tmp_path, monkeypatch):
    monkeypatch.setattr(ssp, "_extracted", {})
    folder = ssp.load_ssp(SHIPPED).folder
    shutil.rmtree(folder)  # e.g. a cleaner of /tmp
    with pytest.raises(ssp.SspError, match="above the limit"):
        ssp.load_ssp(SHIPPED, limits=Limits(member_bytes=1000))
    assert ssp.load_ssp(SHIPPED).system.instances[0].fmu.is_file()  # extracted again

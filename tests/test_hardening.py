"""Issue 12, as an attacker and a careless user would try it: crafted SSP files, outputs that cannot be
written, values that would hang or mislead, FMUs that hang, signals.  Every archive is built here."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
import zipfile
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from pythonfmu import FmuBuilder

import harness.cosim.master as master_module
import harness.cosim.watchdog as watchdog_module
from harness.__main__ import main
from harness.cosim import ssp
from harness.cosim.master import Master, MasterError
from harness.cosim.variables import typed_start_value as _typed_start_value
from harness.scenario import approach_and_touch_system

ROOT = Path(__file__).resolve().parent.parent
TEST_FMUS = Path(__file__).parent / "fmus"
SHIPPED = ROOT / "dist" / "ApproachAndTouch.ssp"


def run_cli(*args, cwd, env=None, timeout=120):
    environment = {**os.environ, "PYTHONPATH": str(ROOT), **(env or {})}
    return subprocess.run([sys.executable, "-m", "harness", "simulate", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, env=environment, timeout=timeout)


def assert_clean_failure(done, code):
    assert done.returncode == code, done.stderr
    assert "Traceback" not in done.stderr and "Traceback" not in done.stdout


def ssd_of(path) -> str:
    with zipfile.ZipFile(path) as archive:
        return archive.read("SystemStructure.ssd").decode()


def crafted_ssp(target: Path, ssd: str, extra: dict[str, bytes] | None = None) -> Path:
    """The shipped SSP's members with another SystemStructure.ssd and ``extra`` members added."""
    with zipfile.ZipFile(SHIPPED) as source, zipfile.ZipFile(target, "w") as copy:
        for name in source.namelist():
            copy.writestr(name, ssd.encode() if name == "SystemStructure.ssd" else source.read(name))
        for name, data in (extra or {}).items():
            copy.writestr(name, data)
    return target


# --- 1. a crafted SSP cannot write outside its folder --------------------------------------------------


def plant_component_as(name: str, source: str) -> str:
    old = 'name="plant" type="application/x-fmu-sharedlibrary" source="resources/ContactPlant.fmu"'
    ssd = ssd_of(SHIPPED)
    assert old in ssd
    return ssd.replace(old, f'name="{name}" type="application/x-fmu-sharedlibrary" source="{source}"')


@pytest.mark.parametrize("name", ["../../../../../../../{victim}", "{victim}", "a/b", "a\\b", "..", ".", "",
                                  "plant.x", "C:evil", " plant"])
def test_a_component_name_that_is_not_a_plain_name_writes_nothing(tmp_path, name):
    victim = tmp_path / "victim"
    victim.mkdir()
    (victim / "notes.txt").write_text("precious")
    name = name.format(victim=victim)
    ssd = plant_component_as(name, "resources/notes.txt")
    assert f'name="{name}"' in ssd
    crafted = crafted_ssp(tmp_path / "crafted.ssp", ssd, {"resources/notes.txt": b"overwritten"})
    folder = tmp_path / "extracted"
    with pytest.raises(ssp.SspError) as caught:
        ssp.load_ssp(crafted, extract_to=folder, validate=False)
    assert "crafted.ssp" in str(caught.value) and "component name" in str(caught.value)
    assert "\n" not in str(caught.value)
    assert (victim / "notes.txt").read_text() == "precious"
    assert not folder.exists() or not any(folder.rglob("*"))  # checked before the first FMU is written


def test_the_cli_refuses_the_crafted_ssp_of_the_issue_with_exit_2(tmp_path):
    victim = tmp_path / "victim"
    ssd = plant_component_as(f"../../../../../../..{victim}", "resources/notes.txt")
    crafted = crafted_ssp(tmp_path / "crafted.ssp", ssd, {"resources/notes.txt": b"overwritten"})
    done = run_cli("--ssp", crafted, "--output", tmp_path / "r.csv", cwd=tmp_path)
    assert_clean_failure(done, 2)
    assert "component name" in done.stderr
    assert not victim.exists() and not (tmp_path / "r.csv").exists()


def test_duplicate_component_names_are_refused(tmp_path):
    ssd = ssd_of(SHIPPED).replace('name="controller" type=', 'name="Plant" type=')
    assert 'name="Plant"' in ssd
    crafted = crafted_ssp(tmp_path / "dup.ssp", ssd)
    with pytest.raises(ssp.SspError, match="used twice"):
        ssp.load_ssp(crafted, extract_to=tmp_path / "x", validate=False)


def test_a_member_name_that_climbs_out_of_the_ssp_is_refused(tmp_path):
    crafted = crafted_ssp(tmp_path / "climb.ssp", ssd_of(SHIPPED), {"../../outside.txt": b"x"})
    with pytest.raises(ssp.SspError, match=r"climb.ssp: member '../../outside.txt': unsafe name"):
        ssp.load_ssp(crafted, extract_to=tmp_path / "x")


# --- 2. zip bombs ---------------------------------------------------------------------------------------


def _peak_rss_bytes() -> int:
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def test_a_zip_bomb_in_an_ssp_is_refused_before_it_is_expanded(tmp_path):
    bomb = tmp_path / "bomb.ssp"
    with zipfile.ZipFile(SHIPPED) as source, zipfile.ZipFile(bomb, "w", zipfile.ZIP_DEFLATED) as copy:
        for name in source.namelist():
            copy.writestr(name, source.read(name))
        with copy.open("resources/zeros.bin", "w", force_zip64=True) as member:
            chunk = bytes(1 << 20)
            for _ in range(300):  # 300 MiB of zeros, about 300 kB compressed
                member.write(chunk)
    assert bomb.stat().st_size < 5 << 20
    before = _peak_rss_bytes()
    with pytest.raises(ssp.SspError, match=r"bomb.ssp: member 'resources/zeros.bin': 314572800 bytes "
                                           r"uncompressed, above the limit of 209715200 bytes per member"):
        ssp.load_ssp(bomb, extract_to=tmp_path / "x")
    assert _peak_rss_bytes() - before < 50 << 20
    assert not (tmp_path / "x").exists() or sum(p.stat().st_size for p in (tmp_path / "x").rglob("*")) == 0


def test_archive_limits_come_from_the_environment_in_the_cli(tmp_path):
    done = run_cli("--ssp", SHIPPED, "--no-plot", "--output", tmp_path / "r.csv", cwd=tmp_path,
                   env={"HARNESS_ARCHIVE_MAX_MEMBER_BYTES": "100000"})
    assert_clean_failure(done, 2)
    assert "above the limit of 100000 bytes per member (raise it with HARNESS_ARCHIVE_MAX_MEMBER_BYTES)" \
        in done.stderr


# --- 3. XML and the annotation --------------------------------------------------------------------------

ENTITY_BOMB = """<?xml version="1.0"?>
<!DOCTYPE lolz [<!ENTITY lol "lol"><!ENTITY lol2 "&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;">
<!ENTITY lol3 "&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;">
<!ENTITY lol4 "&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;">]>
<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
  version="1.0" name="&lol4;"><ssd:System name="s"/></ssd:SystemStructureDescription>"""


@pytest.mark.parametrize(("ssd", "message"), [
    (ENTITY_BOMB, "SystemStructure.ssd: a DOCTYPE"),
    ("<ssd:SystemStructureDescription", "SystemStructure.ssd: malformed XML"),
    ("not xml at all", "SystemStructure.ssd: malformed XML"),
])
def test_malformed_and_hostile_xml_is_a_one_line_error(tmp_path, ssd, message):
    crafted = crafted_ssp(tmp_path / "x.ssp", ssd)
    for validate in (True, False):
        with pytest.raises(ssp.SspError) as caught:
            ssp.load_ssp(crafted, extract_to=tmp_path / "f", validate=validate)
        assert message in str(caught.value) and "x.ssp" in str(caught.value) and "\n" not in str(caught.value)


EVENTS = '<master:StateEvent variable="plant.gap"/>'


@pytest.mark.parametrize(("replacement", "message"), [
    ('<master:StateEvent variable="plant.gap" level="nan"/>', "level = 'nan'; allowed: a finite number"),
    ('<master:StateEvent variable="plant.gap" level="1e999"/>', "allowed: a finite number"),
    ('<master:StateEvent variable="plant.gap" direction="2"/>', "direction='2'; allowed: -1, 0, 1"),
    ('<master:StateEvent variable="plant.gap" hysteresis="1"/>', "unknown attribute(s) hysteresis"),
    ('<master:StateEvent variable="gap"/>', "variable='gap'; allowed: instance.variable"),
    ('<master:StateEvent variable="wall.gap"/>', "names no component"),
    ('<master:StateEvent/>', "variable=None"),
    ('<master:Event variable="plant.gap"/>', "unknown element 'Event'"),
    ('<master:TimeEvent variable="controller.next_event_time" level="1"/>', "unknown attribute(s) level"),
])
def test_every_annotation_attribute_is_validated(tmp_path, replacement, message):
    ssd = ssd_of(SHIPPED)
    assert EVENTS in ssd
    crafted = crafted_ssp(tmp_path / "x.ssp", ssd.replace(EVENTS, replacement))
    with pytest.raises(ssp.SspError) as caught:
        ssp.load_ssp(crafted, extract_to=tmp_path / "f")
    assert message in str(caught.value) and "\n" not in str(caught.value)


def test_a_valid_level_and_direction_are_read(tmp_path):
    ssd = ssd_of(SHIPPED).replace(EVENTS, '<master:StateEvent variable="plant.Fc" direction="1" level="2.5"/>')
    read = ssp.load_ssp(crafted_ssp(tmp_path / "x.ssp", ssd), extract_to=tmp_path / "f")
    assert read.system.indicators[0] == master_module.EventIndicator("plant.Fc", 1, 2.5)


@pytest.mark.parametrize(("old", "new", "message"), [
    ('stopTime="1.0"', 'stopTime="inf"', "stopTime = 'inf'; allowed: a finite number"),
    ('startTime="0.0"', 'startTime="2.0"', "stopTime = 1.0 must be after startTime = 2.0"),
    ('baseStepSize="0.0001"', 'baseStepSize="-1"', "baseStepSize = -1.0; allowed: a step > 0"),
    ('<ssv:Real value="100.0"/>', '<ssv:Real value="nan"/>', "parameter 'k' (Real) = 'nan'"),
    ('<ssv:Integer value="4"/>', '<ssv:Integer value="2.5"/>', "parameter 'strategy' (Integer) = '2.5'"),
])
def test_experiment_and_parameter_numbers_are_validated(tmp_path, old, new, message):
    ssd = ssd_of(SHIPPED)
    assert old in ssd
    crafted = crafted_ssp(tmp_path / "x.ssp", ssd.replace(old, new, 1))
    with pytest.raises(ssp.SspError) as caught:
        ssp.load_ssp(crafted, extract_to=tmp_path / "f", validate=False)
    assert message in str(caught.value)


# --- 4. outputs -----------------------------------------------------------------------------------------


@pytest.mark.parametrize("case", ["output is a folder", "parent is a file", "plot .txt", "plot folder",
                                  "plot without suffix", "stats is a folder", "plot is the output"])
def test_unwritable_output_paths_are_usage_errors_before_the_run(tmp_path, case):
    (tmp_path / "folder").mkdir()
    (tmp_path / "file").write_text("a file")
    kept = tmp_path / "kept.csv"
    kept.write_text("precious")
    args = {"output is a folder": ["--output", tmp_path / "folder"],
            "parent is a file": ["--output", tmp_path / "file" / "r.csv"],
            "plot .txt": ["--output", kept, "--plot", tmp_path / "x.txt"],
            "plot folder": ["--output", kept, "--plot", tmp_path / "folder"],
            "plot without suffix": ["--output", kept, "--plot", tmp_path / "figure"],
            "stats is a folder": ["--output", kept, "--stats-json", tmp_path / "folder"],
            "plot is the output": ["--output", tmp_path / "r.png", "--plot", tmp_path / "r.png"]}[case]
    started = time.perf_counter()
    done = run_cli(*args, cwd=tmp_path)
    assert_clean_failure(done, 2)
    assert "wrote" not in done.stdout and "impacts" not in done.stdout
    assert kept.read_text() == "precious"
    assert not (tmp_path / "figure.png").exists() and not (tmp_path / "folder.png").exists()
    assert time.perf_counter() - started < 60


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write into any folder")
def test_an_unwritable_folder_is_a_usage_error(tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    done = run_cli("--output", locked / "r.csv", cwd=tmp_path)
    assert_clean_failure(done, 2)
    assert "not writable" in done.stderr


class _HalfThenFail:
    """``open`` for the output writer: the file it opens takes half a line, then the disk is full."""

    def __init__(self, path, mode="r", **options):
        self.handle = open(path, mode, **options)  # noqa: SIM115 - closed in __exit__

    def __enter__(self):
        return self

    def write(self, text):
        self.handle.write(text[: len(text) // 2])
        raise OSError(28, "No space left on device")

    def __exit__(self, *exc):
        self.handle.close()


def test_a_failed_write_leaves_the_previous_file_and_no_fragment(tmp_path, monkeypatch, capsys):
    import harness.cosim.outputs

    out = tmp_path / "r.csv"
    out.write_text("an earlier good result")
    monkeypatch.setattr(harness.cosim.outputs, "open", _HalfThenFail, raising=False)
    assert main(["simulate", "--no-plot", "--output", str(out)]) == 1
    assert "cannot write the results: [Errno 28] No space left on device" in capsys.readouterr().err
    assert out.read_text() == "an earlier good result"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.csv"]


def test_a_figure_that_fails_half_way_leaves_no_file(tmp_path, monkeypatch):
    import matplotlib.figure

    from harness.cosim.outputs import save_figure

    def broken(self, path, **options):
        Path(path).write_bytes(b"\x89PNG half")
        raise OSError(28, "No space left on device")

    figure = matplotlib.figure.Figure()
    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", broken)
    with pytest.raises(OSError):
        save_figure(figure, tmp_path / "f.png")
    assert list(tmp_path.iterdir()) == []


def test_an_output_that_succeeds_replaces_the_file_and_keeps_its_mode(tmp_path):
    from harness.cosim.outputs import write_text

    target = tmp_path / "t.txt"
    target.write_text("old")
    target.chmod(0o640)
    write_text(target, "new")
    assert target.read_text() == "new" and (target.stat().st_mode & 0o777) == 0o640
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.txt"]


# --- 5. limits on every input ---------------------------------------------------------------------------


@pytest.mark.parametrize(("args", "needle"), [
    (["--step", "1e-300", "--tolerance", "1e-310"], "communication steps, above the limit of 10000000"),
    (["--fixed-step", "--step", "1e-300"], "communication steps, above the limit of 10000000"),
    (["--step", "1e-7", "--tolerance", "1e-12", "--stop-time", "10"], "takes 1e+08 communication steps"),
    (["--max-steps", "50"], "takes 100 communication steps, above the limit of 50"),
    (["--tolerance", "0.5"], "tolerance = 0.5 s is not smaller than the step = 0.01 s"),
    (["--start-values", "controller.strategy", "2.5"], "controller.strategy = 2.5: controller.strategy is an "
                                                       "Integer; allowed: a whole number"),
    (["--start-values", "controller.strategy", "1e10"], "controller.strategy is an Integer"),
    (["--stop-time", "inf"], "--stop-time: 'inf': must be a finite number"),
    (["--stop-time", "nan"], "--stop-time: 'nan': must be a finite number"),
    (["--start-time=-inf"], "--start-time: '-inf'"),
    (["--start-time", "1e6", "--stop-time", "1000000.0000000001", "--fixed-step", "--step", "1e-12"],
     "below the resolution of the times"),
    (["--timeout", "0"], "--timeout: '0'"),
    (["--max-steps", "0"], "--max-steps: '0'"),
    # issue 24, M: a timer that would crash its thread, a run too short to take a step, a result too big
    (["--timeout", "1e10"], "--timeout: '1e10': must be a number of seconds > 0 and at most 1e+09"),
    (["--stop-time", "1e-13"], "the master takes no step in so short a run"),
    (["--step", "1e-7", "--tolerance", "1e-12"], "would take about 6.72 GB of memory, above the limit of 2 GiB"),
])
def test_values_that_would_hang_or_mislead_are_usage_errors(tmp_path, args, needle):
    out = tmp_path / "kept.csv"
    out.write_text("precious")
    done = run_cli("--no-plot", "--output", out, *args, cwd=tmp_path)
    assert_clean_failure(done, 2)
    assert needle in done.stderr
    assert out.read_text() == "precious"


def test_a_negative_value_in_exponent_form_is_a_value(tmp_path):
    """``-1e-3`` after an option is its value, not an unknown option (argparse takes only -1 and -0.5 so)."""
    done = run_cli("--no-plot", "--output", tmp_path / "r.csv", "--start-time", "-1e-3", "--stop-time", "0.05",
                   "--start-values", "plant.x1_start", "-1e-3", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "-0.001 to 0.05 s" in done.stdout


def test_max_steps_can_be_raised(tmp_path):
    done = run_cli("--no-plot", "--max-steps", "100", "--output", tmp_path / "r.csv", cwd=tmp_path)
    assert_clean_failure(done, 0)
    assert "impacts: 1" in done.stdout


@pytest.mark.parametrize(("value", "needles"), [
    ("1e308", ["k = 1e+308", "overflows", "allowed: k/m < 1e+200"]),
    ("1e30", ["a step of 0.01 s spans 3.18e+12 half-periods", "k = 1e+30", "allowed: at most 100000"]),
])
def test_an_extreme_stiffness_fails_with_a_message_naming_it(tmp_path, value, needles):
    done = run_cli("--no-plot", "--start-values", "plant.k", value, "--output", tmp_path / "r.csv", cwd=tmp_path)
    assert_clean_failure(done, 1)
    for needle in needles:
        assert needle in done.stderr
    assert "NaN" not in done.stderr


def test_extreme_but_harmless_values_run(tmp_path):
    done = run_cli("--no-plot", "--start-values", "plant.delta", "1e308", "controller.k", "1e308",
                   "--output", tmp_path / "r.csv", cwd=tmp_path)
    assert_clean_failure(done, 0)
    assert "impacts: 0" in done.stdout


@pytest.mark.parametrize(("kind", "value", "expected"), [
    ("Integer", 2.0, 2), ("Integer", 2.5, None), ("Integer", float("nan"), None), ("Integer", 2**31, None),
    ("Integer", True, None), ("Enumeration", "3", 3), ("Boolean", 1.0, True), ("Boolean", "false", False),
    ("Boolean", 0.5, None), ("Boolean", 2, None), ("Boolean", "yes", None), ("Real", "inf", None),
    ("Real", 1e308, 1e308), ("Real", True, None),
])
def test_start_values_are_converted_to_their_type_or_refused(kind, value, expected):
    assert _typed_start_value(kind, value) == expected


def test_the_api_refuses_a_non_integer_strategy_before_initializing():
    system = approach_and_touch_system(4, {"controller.strategy": 2.5})
    with pytest.raises(master_module.StartValueError, match="controller.strategy = 2.5"):
        Master(system).simulate(0.0, 1.0)
    assert system.instances[1].start_values["strategy"] == 2.5  # the caller's system is not changed


def test_boolean_start_values_are_words_or_0_and_1_on_the_command_line():
    from harness.cosim.cli_util import parse_start_values

    assert parse_start_values(["a.b", "true", "a.c", "False", "a.d", "1"], booleans=True) == {
        "a.b": True, "a.c": False, "a.d": 1.0}


# --- 6. wall-clock limit and hanging FMUs ---------------------------------------------------------------


@pytest.fixture(scope="module")
def hanging_plant(tmp_path_factory):
    return FmuBuilder.build_FMU(TEST_FMUS / "HangingPlant.py", dest=tmp_path_factory.mktemp("hanging"),
                                canGetAndSetFMUstate=True)


def hanging_system(fmu, **plant_values):
    system = approach_and_touch_system(2, None, fmu)
    plant = system.instances[0]
    return replace(system, instances=[replace(plant, start_values={**plant.start_values, **plant_values}),
                                      system.instances[1]])


def test_a_slow_run_stops_at_the_timeout_with_what_it_recorded(hanging_plant):
    master = Master(hanging_system(hanging_plant, step_sleep=0.02), step=0.01, timeout=1.5)
    started = time.perf_counter()
    with pytest.raises(MasterError) as caught:
        master.simulate(0.0, 10.0)
    assert time.perf_counter() - started < 5.0
    error = caught.value
    assert error.stopped_by == "timeout" and "timeout of 1.5 s exceeded" in str(error)
    assert "stopped at t = " in str(error)
    assert error.result is not None and not error.result.complete and 2 < len(error.result.values) < 150


def test_a_doStep_looping_in_python_is_interrupted_and_named(hanging_plant, monkeypatch):
    monkeypatch.setattr(watchdog_module, "HANG_GRACE_SECONDS", 0.3)
    master = Master(hanging_system(hanging_plant, hang_mode=1, hang_time=0.3), step=0.01, timeout=2.0)
    outcome = []

    def run():  # in a thread of its own, so that the test fails instead of hanging if nothing interrupts it
        try:
            master.simulate(0.0, 1.0)
        except MasterError as error:
            outcome.append(error)

    worker = threading.Thread(target=run, daemon=True)
    worker.start()
    worker.join(timeout=15.0)
    assert not worker.is_alive(), "the doStep that loops in Python was not interrupted"
    assert len(outcome) == 1
    message = str(outcome[0])
    assert "timeout of 2.0 s exceeded while instance 'plant' was in doStep(t=0.3" in message
    assert "did not return within 0.3 s" in message
    assert outcome[0].result.values["time"][-1] == pytest.approx(0.3)
    # the master is usable again afterwards
    assert Master(approach_and_touch_system(2), step=0.01).simulate(0.0, 0.2).complete


def test_on_hang_is_called_when_a_native_call_cannot_be_interrupted(hanging_plant, monkeypatch):
    """The CLI's answer is to end the process; here the call is released by the test instead."""
    monkeypatch.setattr(watchdog_module, "HANG_GRACE_SECONDS", 0.2)
    seen = []
    master = Master(hanging_system(hanging_plant, step_sleep=3.0, hang_time=100.0), step=0.01, timeout=1.0,
                    on_hang=seen.append)
    with pytest.raises(MasterError):
        master.simulate(0.0, 1.0)
    assert len(seen) == 1
    assert "could not be interrupted" in str(seen[0]) and "instance 'plant' was in doStep(t=0.0" in str(seen[0])
    assert seen[0].result is not None and not seen[0].result.complete


def test_the_cli_ends_a_run_that_hangs_in_native_code_and_keeps_the_rows(tmp_path, hanging_plant):
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    out = tmp_path / "r.csv"
    started = time.perf_counter()
    done = run_cli("--plant-fmu", hanging_plant, "--strategy", "2", "--start-values", "plant.hang_mode", "2",
                   "plant.hang_time", "0.25", "--timeout", "1", "--output", out, cwd=tmp_path,
                   env={"TMPDIR": str(scratch)})
    assert time.perf_counter() - started < 30
    assert_clean_failure(done, 1)
    assert "timeout of 1.0 s exceeded while instance 'plant' was in doStep(t=0.25" in done.stderr
    assert "could not be interrupted" in done.stderr and "incomplete" in done.stderr
    partial = np.genfromtxt(tmp_path / "r.incomplete.csv", delimiter=",", names=True)
    assert partial["time"][-1] == pytest.approx(0.25)
    assert not out.exists()
    assert list(scratch.iterdir()) == []  # the extracted FMUs are gone


def test_a_terminate_looping_in_python_is_interrupted_and_the_complete_result_kept(hanging_plant, monkeypatch):
    """Every step taken, then fmi2Terminate never returns: the timeout interrupts it, and the result (complete)
    is kept with the error."""
    monkeypatch.setattr(watchdog_module, "HANG_GRACE_SECONDS", 0.3)
    error = error_of_a_run_in_a_thread(Master(hanging_system(hanging_plant, hang_mode=3), step=0.01, timeout=2.0),
                                       0.5)
    assert "timeout of 2.0 s exceeded while instance 'plant' was in fmiTerminate" in str(error)
    assert error.result.complete and error.result.values["time"][-1] == pytest.approx(0.5)


def test_a_parameter_read_after_initialization_that_hangs_is_interrupted_and_named(hanging_plant, monkeypatch):
    monkeypatch.setattr(watchdog_module, "HANG_GRACE_SECONDS", 0.3)
    error = error_of_a_run_in_a_thread(Master(hanging_system(hanging_plant, hang_mode=5), step=0.01, timeout=2.0),
                                       0.5)
    assert "instance 'plant' was in reading its parameters after initialization" in str(error)


def error_of_a_run_in_a_thread(master, stop: float) -> MasterError:
    """The MasterError of ``master.simulate(0, stop)``, run in a thread of its own so that a test fails instead of
    hanging when nothing interrupts the FMU."""
    outcome = []

    def run():
        try:
            master.simulate(0.0, stop)
        except MasterError as error:
            outcome.append(error)

    worker = threading.Thread(target=run, daemon=True)
    worker.start()
    worker.join(timeout=15.0)
    assert not worker.is_alive(), "the hanging call was not interrupted"
    assert len(outcome) == 1, "the run did not fail"
    return outcome[0]


@pytest.mark.parametrize("stop", ["timeout", "SIGTERM"])
def test_the_cli_keeps_a_finished_run_whose_terminate_hangs_in_native_code(tmp_path, hanging_plant, stop):
    """fmi2Terminate blocks in one call that Python cannot interrupt: the run had finished, so its CSV is
    written as a complete result, and the process ends with the error."""
    out = tmp_path / "r.csv"
    args = ["--plant-fmu", hanging_plant, "--strategy", "2", "--start-values", "plant.hang_mode", "4",
            "--stop-time", "0.3", "--output", out, "--no-plot"]
    if stop == "timeout":
        done = run_cli(*args, "--timeout", "3", cwd=tmp_path)
        assert done.returncode == 1 and "was in fmiTerminate" in done.stderr, done.stderr
    else:
        process = subprocess.Popen([sys.executable, "-m", "harness", "simulate", *map(str, args)], cwd=tmp_path,
                                   stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                   env={**os.environ, "PYTHONPATH": str(ROOT)})
        time.sleep(4.0)  # long enough to have taken the 30 steps and be in fmi2Terminate
        process.send_signal(signal.SIGTERM)
        _, stderr = process.communicate(timeout=30)
        assert process.returncode == 143 and "fmiTerminate" in stderr, stderr
    written = np.genfromtxt(out, delimiter=",", names=True)
    assert written["time"][-1] == pytest.approx(0.3)
    assert not (tmp_path / "r.incomplete.csv").exists()


# --- 7. signals -----------------------------------------------------------------------------------------


def _start_and_wait(tmp_path, *args, env=None):
    marker = tmp_path / "started"
    scratch = tmp_path / "tmp"
    scratch.mkdir(exist_ok=True)
    environment = {**os.environ, "PYTHONPATH": str(ROOT), "HANGING_PLANT_MARKER": str(marker),
                   "TMPDIR": str(scratch), **(env or {})}
    process = subprocess.Popen([sys.executable, "-m", "harness", "simulate", *map(str, args)], cwd=tmp_path,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=environment)
    deadline = time.monotonic() + 60
    while not marker.exists():
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < deadline
        time.sleep(0.05)
    time.sleep(0.3)
    return process, scratch


@pytest.mark.parametrize(("number", "code"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_stops_the_run_writes_the_partial_result_and_cleans_up(tmp_path, hanging_plant, number, code):
    out = tmp_path / "r.csv"
    out.write_text("an earlier good result")
    process, scratch = _start_and_wait(tmp_path, "--plant-fmu", hanging_plant, "--start-values",
                                       "plant.step_sleep", "0.02", "--stop-time", "100", "--output", out)
    process.send_signal(number)
    stdout, stderr = process.communicate(timeout=30)
    name = signal.Signals(number).name
    assert process.returncode == code, stderr
    assert "Traceback" not in stderr
    assert len(stderr.strip().splitlines()) == 1 and stderr.startswith(f"stopped by {name}")
    assert "r.incomplete.csv (incomplete)" in stderr
    partial = np.genfromtxt(tmp_path / "r.incomplete.csv", delimiter=",", names=True)
    assert len(partial) > 2
    assert out.read_text() == "an earlier good result"
    assert list(scratch.iterdir()) == []


def test_a_signal_during_an_ssp_run_removes_the_extracted_ssp(tmp_path, hanging_plant):
    slow = approach_and_touch_system(2, {"plant.v_start": 1.0, "plant.step_sleep": 0.02}, hanging_plant)
    written = ssp.write_ssp(tmp_path / "slow.ssp", slow)
    process, scratch = _start_and_wait(tmp_path, "--ssp", written, "--stop-time", "100", "--no-plot",
                                       "--output", tmp_path / "r.csv")
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=30)
    assert process.returncode == 130, stderr
    assert "Traceback" not in stderr
    assert list(scratch.iterdir()) == []


def test_a_signal_while_an_fmu_hangs_in_native_code_still_ends_the_process(tmp_path, hanging_plant):
    process, scratch = _start_and_wait(tmp_path, "--plant-fmu", hanging_plant, "--start-values",
                                       "plant.hang_mode", "2", "plant.hang_time", "0.1", "--output",
                                       tmp_path / "r.csv")
    time.sleep(0.5)
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=30)
    assert process.returncode == 143, stderr
    assert "Traceback" not in stderr
    assert "stopped by SIGTERM while instance 'plant' was in doStep(t=0.1" in stderr
    assert (tmp_path / "r.incomplete.csv").exists()
    assert list(scratch.iterdir()) == []


# --- the plant's own limits (pure functions) ------------------------------------------------------------


def test_the_plant_refuses_rates_that_overflow_and_steps_it_cannot_follow():
    from harness.fmu_sources import model_module

    physics = model_module("contact_plant_physics")
    paper = physics.PlantParameters()
    assert physics.parameter_errors(paper) == [] and physics.step_errors(paper, 1.0) == []
    for params in (physics.PlantParameters(k=1e308), physics.PlantParameters(m=1e-300),
                   physics.PlantParameters(c=1e150)):
        (message,) = physics.parameter_errors(params)
        assert "overflows" in message and f"k = {params.k!r}" in message and f"m = {params.m!r}" in message
    stiff = physics.PlantParameters(k=1e30)
    assert physics.parameter_errors(stiff) == []
    (message,) = physics.step_errors(stiff, 0.01)
    assert "3.18e+12 half-periods" in message and "k = 1e+30" in message
    assert physics.step_errors(stiff, 1e-12) == []  # a step it can follow
    overdamped = physics.PlantParameters(k=1e30, c=1e20)  # no oscillation at all
    assert physics.step_errors(overdamped, 0.01) == []


# --- issue 24: G, L1, E and the SSP's temporary folders -------------------------------------------------


def _ssp_with_plant(tmp_path, fmu: Path, member: str = "resources/ContactPlant.fmu", name: str = "plant") -> Path:
    """The shipped SSP with its plant component's FMU replaced by ``fmu`` (stored as ``member``)."""
    ssd = plant_component_as(name, member)
    target = tmp_path / "crafted.ssp"
    with zipfile.ZipFile(SHIPPED) as source, zipfile.ZipFile(target, "w") as copy:
        for entry in source.namelist():
            if entry == "SystemStructure.ssd":
                copy.writestr(entry, ssd)
            elif entry != "resources/ContactPlant.fmu":
                copy.writestr(entry, source.read(entry))
        copy.writestr(member, fmu.read_bytes())
    return target


@pytest.mark.parametrize("how", ["fmu", "ssp", "sweep"])
def test_a_model_description_that_expands_1000_fold_is_refused_before_it_is_parsed(tmp_path, how, capsys):
    """25 kB of FMU whose modelDescription.xml expands to 20 MB: FMPy parsing it peaked at 670 MB."""
    from crafted_archives import description_bomb

    import harness.cosim.__main__ as engine

    bomb = description_bomb(tmp_path / "bomb.fmu")
    out = str(tmp_path / "r.csv")
    argv = {"fmu": (engine.main, ["simulate", "--fmu", f"plant={bomb}", "--no-plot", "--output", out]),
            "ssp": (main, ["simulate", "--ssp", str(_ssp_with_plant(tmp_path, bomb)), "--no-plot", "--output",
                           str(tmp_path / "r.csv")]),
            "sweep": (main, ["sweep", "--plant-fmu", str(bomb), "--vary", "plant.k", "99,100", "--no-progress",
                             "--output", str(tmp_path / "r.csv")])}[how]
    before = _peak_rss_bytes()
    with pytest.raises(SystemExit) as stopped:
        argv[0](argv[1])
    assert stopped.value.code == 2
    assert _peak_rss_bytes() - before < 100 << 20
    err = capsys.readouterr().err
    assert "member 'modelDescription.xml': expands" in err and "Traceback" not in err
    assert not (tmp_path / "r.csv").exists()


def test_the_ssp_and_the_fmus_inside_it_share_one_budget(tmp_path):
    """Each archive is within 1 MB (the SSP 472 kB, the FMUs 697 and 719 kB); together they are not."""
    done = run_cli("--ssp", SHIPPED, "--no-plot", "--output", tmp_path / "r.csv", cwd=tmp_path,
                   env={"HARNESS_ARCHIVE_MAX_TOTAL_BYTES": "1000000"})
    assert_clean_failure(done, 1)
    assert "the run's archives (nested ones included) past the limit of 1000000 bytes in total" in done.stderr
    assert not (tmp_path / "r.csv").exists()


@pytest.mark.parametrize("case", ["component name of 400 bytes", "FMU member name of 254 bytes",
                                  "--fmu file name of 254 bytes"])
def test_long_names_are_a_one_line_usage_error_before_the_run(tmp_path, case):
    plant = ROOT / "dist" / "ContactPlant.fmu"
    if case == "component name of 400 bytes":
        args, said = ["--ssp", _ssp_with_plant(tmp_path, plant, name="é" * 200)], "is 400 bytes long (UTF-8)"
    elif case == "FMU member name of 254 bytes":
        member = "resources/" + "p" * 250 + ".fmu"
        args = ["--ssp", _ssp_with_plant(tmp_path, plant, member=member)]
        said = "is 254 bytes long; allowed: at most 200"
    else:
        long = tmp_path / ("p" * 250 + ".fmu")
        long.write_bytes(plant.read_bytes())
        args, said = ["--fmu", f"plant={long}"], "is 254 bytes long; allowed: at most 200"
    done = run_cli(*args, "--no-plot", "--output", tmp_path / "r.csv", cwd=tmp_path)
    assert_clean_failure(done, 2)
    assert said in done.stderr
    assert not (tmp_path / "r.csv").exists()


def test_reading_an_ssp_again_reuses_its_temporary_folder(tmp_path, monkeypatch):
    """Each ssp_system() call left 0.46 MB in the temporary folder until the process ended."""
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    monkeypatch.setattr(ssp, "_extracted", {}, raising=False)
    systems = [ssp.ssp_system(SHIPPED, {"plant.k": 100.0 + n}) for n in range(5)]
    folders = [p for p in tmp_path.iterdir() if p.name.startswith("ssp-")]
    assert len(folders) == 1
    assert {str(Path(i.fmu).parent.parent) for s in systems for i in s.instances} == {str(folders[0])}
    assert [s.instances[0].start_values["k"] for s in systems] == [100.0, 101.0, 102.0, 103.0, 104.0]

"""The FMI 3.0 editions of both FMUs (dist/fmi3/), built from the sources, in FMPy, fmutool and ecos.

The plant's Model Exchange interface is run by FMPy's CVode, which locates contact and lift-off on the
FMU's event indicators; the times and states are checked against closed forms that share no code with
fmu_src (``harness.reference``, and the elastic case written out here).  Its Co-Simulation interface must
give what the FMI 2.0 edition gives.  The controller's Model Exchange interface must switch exactly at
t_contact + t_i.  Every pythonfmu3 0.3.4 pitfall the FMUs work around has a test here that fails without
the work-around.

FMPy runs in a process of its own (this file run as a script), which exits normally: the FMUs' exit guard
is exercised on the way (``python -m harness exitcheck`` counts such exits).
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import zipfile
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from harness import reference  # noqa: E402
from harness.cosim import compare  # noqa: E402

EVENT_TIME_TOLERANCE = 1e-8  # s, the bound for the host-located onset and lift-off times
REST_TOLERANCE = 1e-6  # the final state against the exact one
CS_MATCH = 1e-12  # the FMI 3.0 Co-Simulation interface against the FMI 2.0 plant
SWITCH_TOLERANCE = 1e-12  # the controller's ME switches against t_contact + t_i
RTOL = 1e-10


# --- FMPy in a process of its own --------------------------------------------------------------------------


def run_fmpy(tmp_path: Path, *jobs: dict) -> list[np.ndarray]:
    """``fmpy.simulate_fmu(job["fmu"], **job["kwargs"])`` for each job, in one fresh process, in order;
    ``job["input"]``: rows (time, value) of an input signal named ``job["input_name"]``."""
    out = tmp_path / "results.npz"
    done = subprocess.run([sys.executable, __file__, str(out), json.dumps(jobs)], capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, done.stdout + done.stderr
    with np.load(out) as results:
        return [results[f"job{i}"] for i in range(len(jobs))]


def _run_jobs(out: str, jobs: list[dict]) -> None:
    from fmpy import simulate_fmu

    results = {}
    for i, job in enumerate(jobs):
        kwargs = dict(job["kwargs"])
        if job.get("input"):
            kwargs["input"] = np.array([tuple(row) for row in job["input"]],
                                       dtype=[("time", float), (job["input_name"], float)])
        results[f"job{i}"] = simulate_fmu(job["fmu"], **kwargs)
    np.savez(out, **results)


def run_fmu3_slave(fmu, start_values: dict, steps: list[tuple[float, float]]) -> str:
    """What FMPy prints (the FMU's log, each refused call) when it instantiates ``fmu`` as a FMU3Slave in a
    fresh process, sets ``start_values`` (Float64) in initialization mode and takes ``steps`` (t, h)."""
    code = f"""
import json
from fmpy import extract, read_model_description
from fmpy.fmi3 import FMU3Slave
path, start_values, steps = {str(fmu)!r}, json.loads({json.dumps(start_values)!r}), {steps!r}
md = read_model_description(path)
refs = {{v.name: v.valueReference for v in md.modelVariables}}
slave = FMU3Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=md.coSimulation.modelIdentifier)
slave.instantiate(loggingOn=True)
try:
    slave.enterInitializationMode()
    for name, value in start_values.items():
        slave.setFloat64([refs[name]], [value])
    slave.exitInitializationMode()
    for t, h in steps:
        slave.doStep(t, h)
except Exception as error:
    print("refused:", error, flush=True)
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    return done.stdout + done.stderr


def job(fmu, fmi_type, **kwargs) -> dict:
    return {"fmu": str(fmu), "kwargs": {"fmi_type": fmi_type, **kwargs}}


def mode_changes(result) -> list[tuple[float, bool]]:
    """(time, in_contact after) of every row where in_contact changes (FMPy records both sides of an event)."""
    contact = result["in_contact"].astype(bool)
    return [(float(result["time"][i]), bool(contact[i])) for i in np.flatnonzero(contact[1:] != contact[:-1]) + 1]


@pytest.fixture(scope="module")
def fmi3(built_fmi3_fmus):
    return built_fmi3_fmus


@pytest.fixture(scope="module")
def fmi2(built_fmus):
    return built_fmus


def fmpy_command() -> list[str]:
    script = Path(sys.executable).with_name("fmpy")
    return [str(script)] if script.exists() else [sys.executable, "-m", "fmpy.cli"]


def description(fmu) -> ElementTree.Element:
    with zipfile.ZipFile(fmu) as archive:
        return ElementTree.fromstring(archive.read("modelDescription.xml"))


# --- validation and the model description ------------------------------------------------------------------


@pytest.mark.parametrize("model", ["ContactPlant", "BangBangController"])
def test_fmpy_validate_is_clean(fmi3, model):
    done = subprocess.run([*fmpy_command(), "validate", str(fmi3[model])], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0 and "No problems found" in done.stdout, done.stdout + done.stderr


@pytest.mark.parametrize("model", ["ContactPlant", "BangBangController"])
def test_fmutool_check_is_clean(fmi3, model):
    fmutool = Path(sys.executable).with_name("fmutool")
    done = subprocess.run([str(fmutool), "-input", str(fmi3[model]), "-check"], capture_output=True, text=True,
                          timeout=120)
    log = done.stdout + done.stderr
    assert done.returncode == 0, log
    assert "This FMU seems to be compliant with FMI-3.0." in log and "No semantic error" in log, log
    assert "ERROR" not in log and "WARNING" not in log, log


def test_fmpy_refuses_an_fmu_without_the_independent_variable(fmi3, tmp_path):
    """pythonfmu3 declares no ``time``: the slaves register it by hand (without it FMPy refuses the FMU)."""
    from fmpy.validation import validate_fmu

    fmu = fmi3["ContactPlant"]
    root = description(fmu)
    variables = root.find("ModelVariables")
    variables.remove(next(v for v in variables if v.get("causality") == "independent"))
    broken = tmp_path / "ContactPlant.fmu"
    with zipfile.ZipFile(fmu) as source, zipfile.ZipFile(broken, "w") as target:
        for name in source.namelist():
            data = ElementTree.tostring(root) if name == "modelDescription.xml" else source.read(name)
            target.writestr(name, data)
    assert "Exactly one independent variable must be defined." in validate_fmu(str(broken))
    assert validate_fmu(str(fmu)) == []


@pytest.mark.parametrize("model", ["ContactPlant", "BangBangController"])
def test_capabilities_are_passed_explicitly(fmi3, model):
    root = description(fmi3[model])
    me, cs = root.find("ModelExchange"), root.find("CoSimulation")
    assert me.get("modelIdentifier") == cs.get("modelIdentifier") == model
    assert me.get("needsCompletedIntegratorStep") == "false"  # the binary has no completedIntegratorStep of ours
    assert cs.get("canHandleVariableCommunicationStepSize") == "true"
    for interface in (me, cs):
        assert interface.get("canGetAndSetFMUState") == interface.get("canSerializeFMUState") == "true"
    assert root.get("instantiationToken") and root.get("generationDateAndTime") is None


def test_pythonfmu3_copies_can_serialize_into_the_interface_flags(tmp_path):
    """The defect the explicit flags work around (if this fails, pythonfmu3 fixed it: update README, Known
    limits): without them, both interface flags take the value of the last common option its ``to_xml``
    looked at, canSerializeFMUState's default (false), whatever the builder is given: a CS FMU that says it
    cannot handle a variable communication step."""
    from pythonfmu3 import FmuBuilder

    slave = tmp_path / "Tiny.py"
    slave.write_text(
        "from pythonfmu3 import CoSimulation, Float64, Fmi3Causality, Fmi3SlaveBase, Fmi3Variability, ModelExchange\n"
        "class Tiny(Fmi3SlaveBase, ModelExchange, CoSimulation):\n"
        "    def __init__(self, **kwargs):\n"
        "        super().__init__(**kwargs)\n"
        "        self.time = 0.0\n"
        "        self.register_variable(Float64('time', causality=Fmi3Causality.independent,\n"
        "                                       variability=Fmi3Variability.continuous))\n"
        "    def get_continuous_state_derivatives(self):\n"
        "        return []\n"
        "    def do_step(self, current_time, step_size):\n"
        "        return True\n")
    for serialize in (True, False):
        root = description(FmuBuilder.build_FMU(slave, dest=tmp_path / str(serialize), canSerializeFMUState=serialize))
        assert root.find("CoSimulation").get("canSerializeFMUState") == str(serialize).lower()
        assert root.find("ModelExchange").get("needsCompletedIntegratorStep") == "false"
        assert root.find("CoSimulation").get("canHandleVariableCommunicationStepSize") == "false"


@pytest.mark.parametrize("model", ["ContactPlant", "BangBangController"])
def test_only_what_the_binary_implements_is_declared(fmi3, model):
    root = description(fmi3[model])
    assert {variable.tag for variable in root.find("ModelVariables")} <= {"Float64", "Int32", "Boolean"}
    assert not [v for v in root.iter() if v.get("clocks") is not None or v.tag == "Clock"]
    assert [v.get("name") for v in root.find("ModelVariables") if v.get("causality") == "independent"] == ["time"]
    for variable in root.find("ModelVariables"):
        if variable.tag == "Float64" and variable.get("name") not in ("uncertainty_m", "uncertainty_k",
                                                                      "uncertainty_c"):
            assert variable.get("unit"), f"{model}.{variable.get('name')} has no unit"


CALL_FLOAT32 = """
import ctypes, sys
from fmpy import extract, read_model_description
from fmpy.fmi3 import FMU3Slave
md = read_model_description(sys.argv[1])
slave = FMU3Slave(guid=md.guid, unzipDirectory=extract(sys.argv[1]), modelIdentifier="ContactPlant", instanceName="x")
slave.instantiate()
print("instantiated", flush=True)
values = (ctypes.c_float * 1)()
reference = (ctypes.c_uint32 * 1)(0)
slave.dll.fmi3GetFloat32(slave.component, reference, 1, values, 1)
print("returned")
"""


def test_a_call_the_binary_does_not_implement_kills_the_host(fmi3):
    """Why nothing is declared that pythonfmu3's binary does not implement: fmi3GetFloat32 aborts the process
    (an uncaught C++ exception), it does not return an error."""
    done = subprocess.run([sys.executable, "-c", CALL_FLOAT32, str(fmi3["ContactPlant"])], capture_output=True,
                          text=True, timeout=120)
    assert "instantiated" in done.stdout and "returned" not in done.stdout
    assert done.returncode == -signal.SIGABRT, (done.returncode, done.stderr[-2000:])


def test_the_shipped_modules_import_only_the_standard_library_and_pythonfmu3(fmi3):
    from test_fmu_imports import imported_top_level_names

    for model, fmu in fmi3.items():
        with zipfile.ZipFile(fmu) as archive:
            modules = {name.removeprefix("resources/").removesuffix(".py"): archive.read(name).decode()
                       for name in archive.namelist()
                       if name.startswith("resources/") and name.endswith(".py") and "/pythonfmu3/" not in name}
        assert f"{model}Fmi3" in modules
        allowed = set(sys.stdlib_module_names) | {"pythonfmu3"} | set(modules)
        for name, source in modules.items():
            outside = imported_top_level_names(source) - allowed
            assert not outside, f"{model}.fmu: resources/{name}.py imports {sorted(outside)}"


# --- the plant: Model Exchange against the closed forms -------------------------------------------------------


def test_model_exchange_locates_contact_and_lift_off_with_damping(fmi3, tmp_path, capsys):
    """Approach at 0.5 m/s under a constant Q = 5 N: an impact, a bounce, a second impact, then rest on the
    wall at x2 = -Q/k (harness.reference)."""
    start = {"v_start": 0.5, "Q": 5.0}
    stop = 20.0
    (result,) = run_fmpy(tmp_path, job(fmi3["ContactPlant"], "ModelExchange", relative_tolerance=RTOL,
                                       start_values=start, stop_time=stop, output_interval=0.01))
    exact = reference.simulate(reference.Plant(1.0, 100.0, 2.0, 0.1), 0.0, 0.0, 0.5, [5.0], [], stop)
    expected = [(event.time, event.kind == "contact") for event in exact.events]
    changes = mode_changes(result)
    assert [kind for _, kind in changes] == [True, False, True] == [kind for _, kind in expected]
    errors = [t - t_exact for (t, _), (t_exact, _) in zip(changes, expected)]
    final = exact.state(stop)
    off = max(abs(result[name][-1] - final[name]) for name in ("x1", "x2", "v", "Fc"))
    with capsys.disabled():
        print(f"\n  ME, c = 2: {len(changes)} mode changes, largest time error {max(map(abs, errors)):.2g} s, "
              f"final state off by {off:.2g}")
    assert max(map(abs, errors)) < EVENT_TIME_TOLERANCE, errors
    rows = np.flatnonzero(result["in_contact"][1:] != result["in_contact"][:-1]) + 1
    assert list(result["event_time"][rows]) == list(result["time"][rows])  # the output names each change's instant
    for name in ("x1", "x2", "v", "Fc"):
        assert result[name][-1] == pytest.approx(final[name], abs=REST_TOLERANCE), name
    rest = {"x1": 0.1 + 5.0 / 100.0, "x2": -5.0 / 100.0, "v": 0.0, "Fc": 5.0}  # delta + Q/k, -Q/k, 0, Q
    for name, value in rest.items():
        assert result[name][-1] == pytest.approx(value, abs=REST_TOLERANCE), name


def elastic_events(Q, v0, gap0, m, k, stop):
    """Onsets and lift-offs of the elastic (c = 0) plant under constant Q > 0 from free flight at v0 > 0: the
    gap closes as gap0 - v0 t - Q t^2 / 2m; in contact x2 = -Q/k + (Q/k) cos(wt) - (v/w) sin(wt), so
    Fc = -k x2 = Q (1 - cos wt) + (k v / w) sin wt, zero again at wt = 2 (pi - atan(k v / (w Q))); it leaves
    at -v (energy is conserved) and Q brings it back after 2 m v / Q."""
    a, w = Q / m, math.sqrt(k / m)
    t = (-v0 + math.sqrt(v0 * v0 + 2 * a * gap0)) / a
    v = v0 + a * t
    in_contact = 2 * (math.pi - math.atan(k * v / (w * Q))) / w
    events = []
    while t < stop:
        events.append((t, True))
        events.append((t + in_contact, False))
        t += in_contact + 2 * v / a
    return [e for e in events if e[0] < stop], v, w, in_contact


def test_model_exchange_locates_contact_and_lift_off_without_damping(fmi3, tmp_path, capsys):
    Q, v0, stop = 2.0, 1.0, 2.5
    (result,) = run_fmpy(tmp_path, job(fmi3["ContactPlant"], "ModelExchange", relative_tolerance=RTOL,
                                       start_values={"v_start": v0, "Q": Q, "c": 0.0}, stop_time=stop,
                                       output_interval=0.01))
    expected, v_impact, w, in_contact = elastic_events(Q, v0, 0.1, 1.0, 100.0, stop)
    changes = mode_changes(result)
    assert [kind for _, kind in changes] == [kind for _, kind in expected] and len(changes) >= 4
    errors = [t - t_exact for (t, _), (t_exact, _) in zip(changes, expected)]
    with capsys.disabled():
        print(f"\n  ME, c = 0: {len(changes)} mode changes, largest time error {max(map(abs, errors)):.2g} s")
    assert max(map(abs, errors)) < EVENT_TIME_TOLERANCE, errors
    # the final state, in free flight since the last lift-off: leaving at -v_impact, decelerated by Q
    since = stop - expected[-1][0]
    assert not expected[-1][1] and result["in_contact"][-1] == 0
    assert result["v"][-1] == pytest.approx(-v_impact + Q * since, abs=REST_TOLERANCE)
    assert result["x1"][-1] == pytest.approx(0.1 - v_impact * since + Q * since**2 / 2, abs=REST_TOLERANCE)
    assert result["x2"][-1] == 0.0 and result["Fc"][-1] == 0.0
    assert int(result["impacts"][-1]) == sum(kind for _, kind in expected)


def test_model_exchange_follows_the_fig2_reference_trace(fmi3, tmp_path, capsys):
    meta = reference.scenario_metadata("fig2")
    (result,) = run_fmpy(tmp_path, job(fmi3["ContactPlant"], "ModelExchange", relative_tolerance=RTOL,
                                       start_values={"Q": 5.0, "delta": 0.2}, stop_time=3.0, output_interval=1e-3))
    changes = mode_changes(result)
    events = [(e["time"], e["kind"] == "contact") for e in meta["events"]]
    assert [kind for _, kind in changes] == [kind for _, kind in events]
    errors = [t - t_exact for (t, _), (t_exact, _) in zip(changes, events)]
    assert max(map(abs, errors)) < EVENT_TIME_TOLERANCE, errors
    grid = np.unique(result["time"])
    exact = reference.scenario_trajectory("fig2").sample(grid)
    last_rows = np.searchsorted(result["time"], grid, side="right") - 1  # the right limit at an event
    ours = np.zeros(grid.size, dtype=[(name, float) for name in ("time", "x1", "x2", "v", "Fc")])
    for name in ours.dtype.names:
        ours[name] = result[name][last_rows]
    # samples within the event time tolerance of an event are not compared (the host's event rows are there)
    comparison = compare.compare_traces(ours, exact, {n: n for n in ("x1", "x2", "v", "Fc")}, meta["tolerances"],
                                        [e["time"] for e in meta["events"]], EVENT_TIME_TOLERANCE)
    with capsys.disabled():
        print(f"\n  ME against tests/reference/fig2 (largest event time error {max(map(abs, errors)):.2g} s):\n"
              f"{comparison}")
    assert comparison.passed, str(comparison)


# --- the plant: Co-Simulation against the FMI 2.0 edition ------------------------------------------------------


CASES = {"fig2": {"Q": 5.0, "delta": 0.2}, "damped": {"v_start": 1.0, "Q": 2.0}, "elastic": {"v_start": 1.0, "Q": 2.0,
                                                                                             "c": 0.0}}


def test_co_simulation_matches_the_fmi2_plant(fmi2, fmi3, tmp_path):
    jobs = []
    for start in CASES.values():
        for fmu, fmi_type in ((fmi2["ContactPlant"], "CoSimulation"), (fmi3["ContactPlant"], "CoSimulation")):
            jobs.append(job(fmu, fmi_type, start_values=start, stop_time=3.0, output_interval=0.01))
    results = run_fmpy(tmp_path, *jobs)
    for case, (old, new) in zip(CASES, zip(results[::2], results[1::2])):
        assert old.dtype.names == new.dtype.names and len(old) == len(new) == 301, case
        assert int(new["impacts"][-1]) >= 1, case
        for name in old.dtype.names:
            a, b = old[name].astype(float), new[name].astype(float)
            with np.errstate(invalid="ignore"):  # inf - inf
                same = (a == b) | (np.abs(a - b) <= CS_MATCH)
            assert np.all(same), f"{case}: {name} differs by {np.nanmax(np.abs(a - b))}"


# --- FMI calls made by hand ------------------------------------------------------------------------------------


STATE_AND_FLAGS = """
import ctypes, json, sys
from fmpy import extract, read_model_description
from fmpy.fmi3 import FMU3Model, FMU3Slave, fmi3Boolean, fmi3Float64
fmu, out = sys.argv[1], sys.argv[2]
md = read_model_description(fmu)
refs = {v.name: v.valueReference for v in md.modelVariables}
unzipped = extract(fmu)
report = {}

# Co-Simulation: get state, steps across an impact and a lift-off, set state, the same steps: bit-identical
slave = FMU3Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier="ContactPlant", instanceName="cs")
slave.instantiate()
slave.enterInitializationMode(startTime=0.0)
slave.setFloat64([refs["Q"], refs["delta"]], [5.0, 0.2])
slave.exitInitializationMode()
names = ["x1", "x2", "v", "gap", "Fc", "Fc_min"]
def run(t0, t1, h=0.01):
    t = t0
    while t < t1 - 1e-12:
        slave.doStep(t, h)
        t += h
    return slave.getFloat64([refs[n] for n in names]) + slave.getInt32([refs["impacts"]])
run(0.0, 0.25)
saved = slave.getFMUState()
first = run(0.25, 0.9)
slave.setFMUState(saved)
again = run(0.25, 0.9)
slave.setFMUState(slave.deserializeFMUState(slave.serializeFMUState(saved)))
serialized = run(0.25, 0.9)
slave.freeFMUState(saved)
report["cs"] = [first, again, serialized]
slave.terminate()
slave.freeInstance()

# Model Exchange: fmi3UpdateDiscreteStates writes every flag, whatever the host had in them
model = FMU3Model(guid=md.guid, unzipDirectory=unzipped, modelIdentifier="ContactPlant", instanceName="me")
model.instantiate()
model.enterInitializationMode(startTime=0.0)
model.setFloat64([refs["v_start"], refs["x1_start"]], [1.0, 0.1])  # touching the wall at 1 m/s
model.exitInitializationMode()
flags = [fmi3Boolean(True) for _ in range(5)]
next_time = fmi3Float64(-1.0)
status = model.fmi3UpdateDiscreteStates(model.component, *[ctypes.byref(f) for f in flags], ctypes.byref(next_time))
report["flags"] = [bool(f.value) for f in flags]
report["in_contact"] = model.getBoolean([refs["in_contact"]])[0]
saved = model.getFMUState()
x = (fmi3Float64 * 3)()
model.getContinuousStates(x, 3)
before = list(x)
x[0] = 0.0
model.setContinuousStates(x, 3)
model.setFMUState(saved)
model.getContinuousStates(x, 3)
report["me"] = [before, list(x)]
json.dump(report, open(out, "w"))
"""


def test_fmu_state_round_trips_and_every_event_flag_is_written(fmi3, tmp_path):
    """The flags: pythonfmu3's own ``Fmi3UpdateDiscreteStatesResult`` spells discreteStatesNeedUpdate and
    nominalContinuousStatesChanged differently from what its binary reads, which then leaves the host's
    values in place (here True: a host that trusts them loops forever); the FMUs return the binary's names."""
    out = tmp_path / "report.json"
    done = subprocess.run([sys.executable, "-c", STATE_AND_FLAGS, str(fmi3["ContactPlant"]), str(out)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    report = json.loads(out.read_text())
    first, again, serialized = report["cs"]
    assert first == again == serialized and first[-1] >= 1
    # (discreteStatesNeedUpdate, terminateSimulation, nominalsChanged, valuesChanged, nextEventTimeDefined)
    assert report["flags"] == [False] * 5 and report["in_contact"]  # started on the wall: nothing changes
    assert report["me"][0] == report["me"][1]


# --- the controller ---------------------------------------------------------------------------------------------


def switch_rows(result) -> list[tuple[float, float]]:
    Q = result["Q"]
    return [(float(result["time"][i]), float(Q[i])) for i in np.flatnonzero(Q[1:] != Q[:-1]) + 1]


@pytest.mark.parametrize(("signal_rows", "threshold", "t_contact"), [
    ([(0.0, 0.0), (0.2, 0.0), (0.2, 2.0), (1.5, 2.0)], 0.0, 0.2),  # a step: an input event
    ([(0.0, 0.0), (0.2, 0.0), (0.4, 2.0), (1.5, 2.0)], 0.5, 0.25),  # a ramp through the threshold: a state event
    ([(0.0, 0.0), (0.2, 0.0), (0.4, 2.0), (1.5, 2.0)], 0.0, 0.2),  # a ramp from exactly the threshold
], ids=["step", "ramp", "ramp-from-threshold"])
def test_model_exchange_switches_at_contact_plus_each_switch_time(fmi3, tmp_path, signal_rows, threshold,
                                                                  t_contact):
    from harness.design import design

    planned = design(4, 1.0, 100.0, 2.0, 5.0, 10.0)
    (result,) = run_fmpy(tmp_path, {**job(fmi3["BangBangController"], "ModelExchange", stop_time=1.5,
                                          output_interval=0.01, start_values={"contact_threshold": threshold}),
                                    "input": signal_rows, "input_name": "Fc"})
    switches = switch_rows(result)
    assert [level for _, level in switches] == [-10.0, 10.0, -10.0, 5.0]
    detected = float(result["t_contact"][-1])
    assert detected == pytest.approx(t_contact, abs=SWITCH_TOLERANCE)
    expected = [detected, *(detected + t for t in planned.switch_times)]
    assert [t for t, _ in switches] == pytest.approx(expected, abs=SWITCH_TOLERANCE)
    assert [t for t, _ in switches] == pytest.approx([t_contact, *(t_contact + t for t in planned.switch_times)],
                                                     abs=SWITCH_TOLERANCE)
    assert int(result["phase"][-1]) == 4 and result["next_event_time"][-1] == math.inf


CONTROLLER_COLUMNS = ("Q", "phase", "next_event_time", "t_contact", "v_approach", "t1", "t2", "t3")


@pytest.mark.parametrize("strategy", [0, 1, 2, 3, 4])
@pytest.mark.parametrize("rows", [[(0.0, 0.0), (0.2, 0.0), (0.2, 2.0), (1.5, 2.0)],  # the README's fc.csv
                                  [(0.0, 2.0), (1.5, 2.0)]],  # in contact from the start
                         ids=["contact-at-0.2", "contact-at-0"])
def test_co_simulation_is_the_fmi2_controller(fmi2, fmi3, tmp_path, strategy, rows):
    """Every output and calculated parameter, row for row, for each strategy."""
    results = run_fmpy(tmp_path, *({**job(fmu, "CoSimulation", stop_time=1.5, output_interval=0.001,
                                          start_values={"strategy": strategy}, output=list(CONTROLLER_COLUMNS)),
                                    "input": rows, "input_name": "Fc"}
                                   for fmu in (fmi2["BangBangController"], fmi3["BangBangController"])))
    old, new = results
    for name in ("time", *CONTROLLER_COLUMNS):
        assert np.array_equal(old[name].astype(float), new[name].astype(float)), name
    assert (old["v_approach"][-1] > 0) == (strategy > 0)


CONTROLLER_LATE_AND_RESTORED = """
import json, sys
from fmpy import extract, read_model_description
from fmpy.fmi3 import FMU3Slave
path = sys.argv[1]
md = read_model_description(path)
refs = {v.name: v.valueReference for v in md.modelVariables}
slave = FMU3Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=md.coSimulation.modelIdentifier)
slave.instantiate(loggingOn=True)
slave.enterInitializationMode()
slave.setFloat64([refs["Fc"]], [2.0])
slave.exitInitializationMode()
names = ["Q", "next_event_time", "t_contact"]
state = slave.getFMUState()
first = slave.getFloat64([refs[n] for n in names])
slave.doStep(0.0, 0.2)
after = slave.getFloat64([refs[n] for n in names])
slave.setFMUState(state)
again = slave.getFloat64([refs[n] for n in names])
t1 = slave.getFloat64([refs["t1"]])[0]
print("REPORT " + json.dumps({"first": first, "after": after, "again": again, "t1": t1}), flush=True)
"""


def test_the_fmi3_controller_warns_of_a_switch_stepped_over_and_restores_its_state(fmi3):
    """In contact from the start, one step of 0.2 s passes over t1: the warning says how late it comes
    (0.2 - t1 s); the state saved before the step restores the outputs there."""
    done = subprocess.run([sys.executable, "-c", CONTROLLER_LATE_AND_RESTORED, str(fmi3["BangBangController"])],
                          capture_output=True, text=True, timeout=120)
    report = json.loads(done.stdout.split("REPORT ", 1)[1])
    assert report["again"] == report["first"] != report["after"], report
    late = f"passes over the switch at t = {report['t1']!r}; it is applied {0.2 - report['t1']:.3g} s late"
    assert late in done.stdout, done.stdout


def test_co_simulation_takes_the_time_from_the_host(fmi3, tmp_path):
    """pythonfmu3 passes no start time (setup_experiment is never called): the controller takes it from
    fmi3DoStep, so a contact at a start time of 1 s is at 1 s, not at 0."""
    (result,) = run_fmpy(tmp_path, {**job(fmi3["BangBangController"], "CoSimulation", start_time=1.0, stop_time=1.5,
                                          output_interval=0.01), "input": [(1.0, 2.0), (1.5, 2.0)],
                                    "input_name": "Fc"})
    assert result["t_contact"][-1] == 1.0


GUARD_WIRING = """
import ctypes, json, os, sys
from fmpy import extract, read_model_description
from fmpy.fmi3 import FMU3Model, FMU3Slave
fmu = sys.argv[1]
md = read_model_description(fmu)
name = md.coSimulation.modelIdentifier
instances = [kind(guid=md.guid, unzipDirectory=extract(fmu), modelIdentifier=name, instanceName=kind.__name__)
             for kind in (FMU3Model, FMU3Slave)]
for instance in instances:
    instance.instantiate()
guard = next(module for module_name, module in sys.modules.items() if module_name.endswith("_pythonfmu3"))
paths = sorted(guard._registered)
found = [hasattr(ctypes.CDLL(path, mode=os.RTLD_NOLOAD), "finalizePythonInterpreter") for path in paths]
print(json.dumps({"paths": paths, "found": found,
                  "loaded": sorted(os.path.realpath(instance.dll._name) for instance in instances)}))
for instance in instances:
    instance.freeInstance()
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the guard is for the Linux binary")
@pytest.mark.parametrize("model", ["ContactPlant", "BangBangController"])
def test_in_a_python_host_each_fmi3_binary_registers_its_exit_guard(fmi3, model):
    """pythonfmu3's binary has PythonFMU's exit use-after-free (README, Known limits): the FMU's guard is
    registered once per loaded binary (an ME and a CS instance, two extracted copies), for exactly the
    libraries the host loaded from ``binaries/x86_64-linux/``, each exporting ``finalizePythonInterpreter``."""
    done = subprocess.run([sys.executable, "-c", GUARD_WIRING, str(fmi3[model])], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    wiring = json.loads(done.stdout.strip().splitlines()[-1])
    assert [os.path.realpath(path) for path in wiring["paths"]] == wiring["loaded"], wiring
    assert len(wiring["loaded"]) == 2 and all(wiring["found"]), wiring
    assert all("/binaries/x86_64-linux/" in path for path in wiring["loaded"]), wiring


# --- both editions in one process, and in ecos -----------------------------------------------------------------


BOTH_EDITIONS = """
import json, sys
import numpy as np
from fmpy import simulate_fmu
order, out = json.loads(sys.argv[1]), sys.argv[2]
start = {"Q": 5.0, "delta": 0.2}
results = {}
for fmu, fmi_type in order:
    kwargs = {"start_values": start, "stop_time": 1.0, "output_interval": 0.01}
    if "BangBang" in fmu:
        kwargs = {"input": np.array([(0.0, 0.0), (0.2, 0.0), (0.2, 2.0), (1.0, 2.0)],
                                    dtype=[("time", float), ("Fc", float)]), "stop_time": 1.0}
    if fmi_type == "ModelExchange":
        kwargs["relative_tolerance"] = 1e-10
    r = simulate_fmu(fmu, fmi_type=fmi_type, **kwargs)
    results[fmu + " " + fmi_type] = {name: r[name].astype(float).tolist() for name in r.dtype.names}
json.dump(results, open(out, "w"))
"""


@pytest.mark.parametrize("fmi3_first", [False, True], ids=["fmi2-first", "fmi3-first"])
def test_both_editions_in_one_process(fmi2, fmi3, tmp_path, fmi3_first):
    """The editions share a model identifier and the modules they ship from the same files; the FMI 3.0
    slave modules have names of their own, or the second edition loaded would get the first one's class."""
    old = [(str(fmi2[name]), "CoSimulation") for name in ("ContactPlant", "BangBangController")]
    new = [(str(fmi3[name]), kind) for name in ("ContactPlant", "BangBangController")
           for kind in ("CoSimulation", "ModelExchange")]
    order = [*new, *old] if fmi3_first else [*old, *new]
    out = tmp_path / "both.json"
    done = subprocess.run([sys.executable, "-c", BOTH_EDITIONS, json.dumps(order), str(out)], capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    results = json.loads(out.read_text())
    for name in ("ContactPlant", "BangBangController"):
        a, b = results[f"{fmi2[name]} CoSimulation"], results[f"{fmi3[name]} CoSimulation"]
        for column, values in a.items():
            assert values == b[column], f"{name}.{column}"
    plant_me = results[f"{fmi3['ContactPlant']} ModelExchange"]
    assert plant_me["impacts"][-1] == 1 and plant_me["in_contact"][-1] == 0.0  # lifted off at 0.67 s
    controller_me = results[f"{fmi3['BangBangController']} ModelExchange"]
    assert controller_me["phase"][-1] == 4 and controller_me["t_contact"][-1] == 0.2


ECOS = """
import json, os, sys
sys.path.insert(0, sys.argv[1])
from ecospy import EcosSimulation, EcosSimulationStructure
from harness.cosim.ssp import fmpy_parameter_set
plant, controller, ssp, out = sys.argv[2:6]
chosen = fmpy_parameter_set(ssp, "strategy4_fixed_step")
values = {p.name.replace(".", "::"): int(p.value) if p.type == "Integer" else float(p.value) for p in chosen.parameters}
structure = EcosSimulationStructure()
structure.add_model("plant", plant)
structure.add_model("controller", controller)
structure.make_real_connection("plant::Fc", "controller::Fc")
structure.make_real_connection("controller::Q", "plant::Q")
structure.add_parameter_set("strategy4_fixed_step", values)
simulation = EcosSimulation(step_size=1e-3, structure=structure)
simulation.init(parameter_set="strategy4_fixed_step")
simulation.step_until(1.0)
result = {"impacts": simulation.get_integer("plant::impacts"), "Fc": simulation.get_real("plant::Fc"),
          "x2": simulation.get_real("plant::x2"), "v_start": simulation.get_real("plant::v_start")}
simulation.terminate()
json.dump(result, open(out, "w"))
sys.stdout.flush()
os._exit(0)  # as tests/test_interop.py's hosts: how ecos's processes exit is exitcheck's business
"""


def test_ecos_runs_the_fmi3_co_simulation_pair_with_one_impact(fmi2, fmi3, tmp_path, capsys):
    """The default scenario with the SSP's robust fixed-step parameter set (strategy4_fixed_step) at
    h = 1e-3 s: one impact, and the same final state as the FMI 2.0 pair in ecos."""
    from test_interop import require_ecos

    import build_fmu

    require_ecos()
    ssp = build_fmu.build_ssp(tmp_path, fmi2)
    results = {}
    for edition, fmus in (("2.0", fmi2), ("3.0", fmi3)):
        out = tmp_path / f"ecos-{edition}.json"
        done = subprocess.run([sys.executable, "-c", ECOS, str(ROOT), str(fmus["ContactPlant"]),
                               str(fmus["BangBangController"]), str(ssp), str(out)], capture_output=True, text=True,
                              timeout=300, env={**os.environ, "TMPDIR": str(tmp_path)})
        assert done.returncode == 0, done.stdout + done.stderr
        results[edition] = json.loads(out.read_text())
    with capsys.disabled():
        print(f"\n  ecos, strategy4_fixed_step at h = 1e-3 s: {results}")
    assert results["3.0"]["impacts"] == results["2.0"]["impacts"] == 1
    assert results["3.0"]["v_start"] == pytest.approx(3.519521072501091, abs=1e-12)
    assert results["3.0"]["Fc"] == pytest.approx(results["2.0"]["Fc"], abs=1e-12)
    assert results["3.0"]["x2"] == pytest.approx(results["2.0"]["x2"], abs=1e-12)


if __name__ == "__main__":
    _run_jobs(sys.argv[1], json.loads(sys.argv[2]))


@pytest.mark.parametrize(("start_values", "steps", "message"), [
    ({"Q": math.nan}, [], "cannot initialize ContactPlant: input Q = nan is not finite; allowed: any finite force"),
    ({"m": 0.0}, [], "cannot initialize ContactPlant: m = 0.0 is out of range; allowed: m > 0"),
    ({}, [(0.0, -1e-3)], "communication step -0.001 at t = 0.0; allowed: a finite step >= 0"),
    ({"k": 1e-300, "c": 1e-300, "Q": 1e300}, [(0.0, 0.01)],
     "failed numerically (cannot convert float NaN to integer) with m = 1.0, k = 1e-300, c = 1e-300"),
])
def test_the_fmi3_plant_refuses_what_it_cannot_do_and_says_why(fmi3, start_values, steps, message):
    """Co-Simulation: start values refused at initialization (fmi3Fatal, pythonfmu3's answer to an exception
    there), a step refused (fmi3Discard), each with the FMU's reason in its log."""
    printed = run_fmu3_slave(fmi3["ContactPlant"], start_values, steps)
    assert message in printed and "refused:" in printed, printed
    assert ("status 2 (discard)" if steps else "status 4 (fatal)") in printed, printed


def test_fmpy_runs_the_default_experiment_of_the_fmi3_plant(fmi3, tmp_path):
    (result,) = run_fmpy(tmp_path, job(fmi3["ContactPlant"], "CoSimulation"))
    assert len(result) == 201 and result["time"][-1] == pytest.approx(2.0)

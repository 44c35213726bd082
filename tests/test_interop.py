"""The dist/ FMUs and dist/ApproachAndTouch.ssp in other co-simulation tools.

Hosts: FMPy's ``fmpy simulate`` command (each FMU alone) and ``fmpy.ssp.simulation.simulate_ssp`` (the SSP),
OSP libcosim through ``libcosimpy`` (the FMUs connected by hand, and the SSP), ecos through ``ecospy`` (the
SSP) and ecos's native command-line program (the SSP; a host that is not a Python process).  Every coupled
run uses the fixed communication step 1e-4 s of the SSP file.  These masters see the contact only at a
communication point, and exchange outputs in Jacobi fashion (all FMUs step, then the outputs are passed on):
the controller sees the contact at the first communication point after it, and its braking force reaches
the plant one communication step after that.  Asserted, for strategy 2 in every host: one impact and a
final contact force within 1 % of Fd.  Reported (printed, not asserted to 1e-8): how far each host's trace
is from the closed-form reference (tests/reference), and when the contact was seen and the braking applied.

Every host runs in a Python process of its own (this file run as a script), which saves its trace and ends
with ``os._exit``: nothing of it is needed after that, and whether processes that load the FMUs exit cleanly
is what ``tests/test_exit.py`` checks.  The FMUs run inside the host's process and import only the standard
library.
"""

from __future__ import annotations

import ctypes
import json
import math
import os
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from harness import reference  # noqa: E402
from harness.cosim import compare  # noqa: E402
from harness.cosim.ssp import fmpy_parameter_set, load_ssp  # noqa: E402
from harness.exitcheck import native_host_environment  # noqa: E402
from harness.scenario_ssp import SSP_FILE, approach_and_touch_ssp  # noqa: E402

DIST = ROOT / "dist"
PLANT_FMU = DIST / "ContactPlant.fmu"
CONTROLLER_FMU = DIST / "BangBangController.fmu"
STEP = 1e-4  # the SSP file's fixed communication step [s]
STOP = 1.0  # the SSP file's stop time [s]
FD = 5.0
PAPER = {"m": 1.0, "k": 100.0, "c": 2.0}
REFERENCES = {2: "fig4", 4: "fig6"}  # strategy -> reference scenario (delta = 0.1 m, the paper's values)
# A trace has a row per communication point after the start; "plant.Q" is the force the plant is given for the
# step that *starts* at the row's time (each host function brings its host's recording to that convention).
COLUMNS = ("time", "plant.x1", "plant.x2", "plant.v", "plant.Fc", "plant.Q", "plant.impacts", "controller.Q",
           "controller.t_contact")
STEPS = round(STOP / STEP)
DTYPE = np.dtype([(name, np.int64 if name == "plant.impacts" else np.float64) for name in COLUMNS])
needs_libcosimpy = pytest.mark.skipif(sys.version_info < (3, 11), reason="libcosimpy needs Python >= 3.11")
TBB_RUNTIME = "libtbb.so.12"  # ecospy's native library and program link Intel TBB's runtime


def ecos_missing() -> str | None:
    """Why ecos cannot run on this machine, or None."""
    try:
        ctypes.CDLL(TBB_RUNTIME)
    except OSError:
        return f"ecos needs {TBB_RUNTIME}: install Debian's libtbb12 (apt-get install libtbb12)"
    return None


def require_ecos() -> None:
    """Skip where ecos cannot run, naming what to install; in CI (``CI`` set) fail instead, so that CI can
    never pass by skipping."""
    reason = ecos_missing()
    if reason is None:
        return
    if os.environ.get("CI"):
        pytest.fail(f"{reason} (CI is set: a missing system library is a failure, not a skip)")
    pytest.skip(reason)


# --- the hosts: each function runs in a fresh process (python tests/test_interop.py HOST OUT ARGS) --------


def host_fmpy_ssp(ssp: str, parameters: bool = True) -> np.ndarray:
    """FMPy's SSP runner.  It reads the SSD's parameter bindings but does not apply them; it applies the
    ``parameter_set`` passed to it (names with the component: ``plant.v_start``).  A row holds the time at
    the *start* of a step and the connector values at its *end* (an input connector: the value set for the
    next step); the time is accumulated (t += h), so here it takes one step more than stop / h."""
    import fmpy.ssp.simulation
    from fmpy.ssp.simulation import simulate_ssp

    fmpy.ssp.simulation.free_fmu = _free_fmu_keeping_its_library
    raw = simulate_ssp(ssp, stop_time=STOP, step_size=STEP,
                       parameter_set=fmpy_parameter_set(ssp) if parameters else None)
    assert len(raw) >= STEPS
    raw = raw[:STEPS]
    trace = np.zeros(len(raw), dtype=DTYPE)
    trace["time"] = STEP * (np.arange(len(raw)) + 1)  # the end of each step, counted
    assert np.allclose(trace["time"], raw["time"] + STEP, atol=1e-9)
    for name in COLUMNS[1:]:
        trace[name] = raw[name]
    return trace


def _free_fmu_keeping_its_library(component) -> None:
    """FMPy's ``free_fmu`` without unloading the FMU's library (``freeInstance`` does): the workaround
    harness.cosim.master uses too, as unloading a PythonFMU library corrupts the heap now and then."""
    from harness.cosim.exit_guard import release

    release(component.fmu)
    shutil.rmtree(component.unzipdir, ignore_errors=True)


def host_libcosim_ssp(ssp: str) -> tuple[np.ndarray, dict]:
    """OSP libcosim loading the SSP with no other argument: the step comes from the OSP annotation, the
    parameter values from each component's (first) parameter set."""
    from libcosimpy.CosimExecution import CosimExecution

    execution = CosimExecution.from_ssp_file(ssp)
    return _libcosim_run(execution)


def host_libcosim_by_hand(strategy: int) -> tuple[np.ndarray, dict]:
    """The two FMUs added to a libcosim execution and connected by hand (the README's code)."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimSlave import CosimLocalSlave

    from harness.design import design

    execution = CosimExecution.from_step_size(step_size=round(STEP * 1e9))  # nanoseconds
    plant = execution.add_local_slave(CosimLocalSlave(fmu_path=str(PLANT_FMU), instance_name="plant"))
    controller = execution.add_local_slave(CosimLocalSlave(fmu_path=str(CONTROLLER_FMU),
                                                           instance_name="controller"))
    ref = {(slave, v.name.decode()): v.reference
           for slave in (plant, controller) for v in execution.slave_variables(slave)}
    execution.integer_initial_value(controller, ref[controller, "strategy"], strategy)
    v_approach = design(strategy, **PAPER, Fd=FD, Qm=10.0).v_approach  # what the controller will calculate
    execution.real_initial_value(plant, ref[plant, "v_start"], v_approach)
    execution.connect_real_variables(plant, ref[plant, "Fc"], controller, ref[controller, "Fc"])
    execution.connect_real_variables(controller, ref[controller, "Q"], plant, ref[plant, "Q"])
    return _libcosim_run(execution)


def _libcosim_run(execution) -> tuple[np.ndarray, dict]:
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)  # the FMUs' warnings stay, libcosim's debug chatter goes
    slaves = {info.name.decode(): info.index for info in execution.slave_infos()}
    refs = {name: {v.name.decode(): v.reference for v in execution.slave_variables(index)}
            for name, index in slaves.items()}
    series = CosimObserver.create_time_series(buffer_size=STEPS + 1)
    last = CosimObserver.create_last_value()
    execution.add_observer(series)
    execution.add_observer(last)
    kinds = {column: CosimVariableType.INTEGER if column == "plant.impacts" else CosimVariableType.REAL
             for column in COLUMNS[1:]}
    for column, kind in kinds.items():
        instance, variable = column.split(".")
        assert series.start_time_series(slaves[instance], refs[instance][variable], kind)
    assert execution.simulate_until(target_time=round(STOP * 1e9))
    trace = np.zeros(STEPS, dtype=DTYPE)
    for column, kind in kinds.items():
        instance, variable = column.split(".")
        fetch = series.time_series_integer_samples if kind is CosimVariableType.INTEGER \
            else series.time_series_real_samples
        # from step 1: libcosimpy drops a sample per step number 0 it finds
        times, steps, values = fetch(slaves[instance], refs[instance][variable], from_step=1, sample_count=STEPS)
        assert list(steps) == list(range(1, STEPS + 1)), column
        trace[column] = values
    trace["time"] = np.asarray(times) * 1e-9
    applied = {name: last.last_real_values(slaves["plant"], [refs["plant"][name]])[0]
               for name in ("v_start", "delta")}
    # libcosim pushes the inputs into an FMU just before its next step, and an observer sees the value the
    # step just finished used: the force for the step starting at a row is the one observed a row later
    trace["plant.Q"] = np.append(trace["plant.Q"][1:], trace["controller.Q"][-1])
    return trace, {"plant": applied}


def host_ecos_ssp(ssp: str, parameter_set: str) -> np.ndarray:
    """ecos loading the SSP; it applies the component parameter sets named in ``init(parameter_set=...)``.
    After a step it has passed the outputs on: an input read then holds the value for the next step."""
    from ecospy import EcosSimulation

    simulation = EcosSimulation(step_size=STEP, ssp_path=ssp)
    assert simulation.init(parameter_set=parameter_set), "ecos init failed"
    rows = []
    for _ in range(STEPS):
        t = simulation.step()
        row = {"time": t, "plant.impacts": simulation.get_integer("plant::impacts")}
        for column in COLUMNS[1:]:
            if column != "plant.impacts":
                row[column] = simulation.get_real(column.replace(".", "::"))
        rows.append(tuple(row[name] for name in COLUMNS))
    simulation.terminate()
    return np.array(rows, dtype=DTYPE)


HOSTS = {"fmpy-ssp": host_fmpy_ssp, "libcosim-ssp": host_libcosim_ssp, "libcosim-by-hand": host_libcosim_by_hand,
         "ecos-ssp": host_ecos_ssp}


@dataclass
class Run:
    trace: np.ndarray
    info: dict  # what the host function reported besides the trace
    log: str  # the host process's stderr
    seconds: float


def run_host(host: str, out: Path, **arguments) -> Run:
    """Run ``HOSTS[host](**arguments)`` in a new Python process, which saves the trace and ends with
    ``os._exit`` (see the module docstring); the folders the hosts extract the FMUs into are under
    ``out``'s folder (TMPDIR)."""
    scratch = out.parent / f"{out.stem}-tmp"
    scratch.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    done = subprocess.run([sys.executable, __file__, host, str(out), json.dumps(arguments)],
                          capture_output=True, text=True, timeout=300, cwd=out.parent,
                          env={**os.environ, "TMPDIR": str(scratch)})
    seconds = time.perf_counter() - started
    assert done.returncode == 0, f"{host} failed ({done.returncode}):\n{done.stdout}\n{done.stderr}"
    info = out.with_suffix(".json")
    return Run(np.load(out), json.loads(info.read_text()) if info.exists() else {}, done.stderr, seconds)


# --- outcomes and the report ----------------------------------------------------------------------------


@dataclass
class Outcome:
    host: str
    strategy: int
    impacts: int
    final_fc: float
    t_contact_seen: float  # the controller's t_contact
    braking_from: float  # first communication point from which the plant gets a nonzero Q
    plant_switches: list[float]  # every time the force applied to the plant changes
    deviations: dict[str, tuple[float, float]]  # reference column -> (largest deviation, at time)
    reference: dict

    @property
    def fc_error(self) -> float:
        return (self.final_fc - FD) / FD

    def report(self) -> str:
        meta = self.reference
        t_ref = meta["t_contact"]
        switches = meta["schedule"]["switch_times"]
        late = [f"{b - a:+.2e}" for a, b in zip(switches, self.plant_switches)]
        units = {"x1": "m", "x2": "m", "v": "m/s", "Fc": "N"}
        lines = [
            f"{self.host}, strategy {self.strategy}, fixed step {STEP:g} s: {self.impacts} impact(s), "
            f"final Fc = {self.final_fc:.6f} N ({100 * self.fc_error:+.3f} % of Fd)",
            f"  contact at {t_ref:.9f} s (reference); the controller saw it at {self.t_contact_seen:.9f} s "
            f"({self.t_contact_seen - t_ref:+.2e} s), the plant was braked from {self.braking_from:.9f} s "
            f"({self.braking_from - t_ref:+.2e} s)",
            f"  force levels reach the plant late by [{', '.join(late)}] s (reference switches "
            f"{', '.join(f'{t:.6f}' for t in switches)} s)",
            "  largest deviation from tests/reference/" + meta["scenario"] + ".csv: " + ", ".join(
                f"{name} {value:.2e} {units[name]} (t = {at:.4f} s)" for name, (value, at) in self.deviations.items()),
        ]
        return "\n".join(lines)


def outcome(host: str, strategy: int, trace: np.ndarray) -> Outcome:
    name = REFERENCES[strategy]
    meta = reference.scenario_metadata(name)
    ref = reference.scenario_trace(name)
    ref = ref[(ref["time"] >= trace["time"][0]) & (ref["time"] <= trace["time"][-1] + 1e-12)]
    signals = {"x1": "plant.x1", "x2": "plant.x2", "v": "plant.v", "Fc": "plant.Fc"}
    comparison = compare.compare_traces(trace, ref, signals, meta["tolerances"],
                                        [event["time"] for event in meta["events"]], meta["event_margin"])
    q = trace["plant.Q"]
    changes = np.flatnonzero(q[1:] != q[:-1]) + 1
    braking = np.flatnonzero(q != 0.0)
    return Outcome(host, strategy, int(trace["plant.impacts"][-1]), float(trace["plant.Fc"][-1]),
                   float(trace["controller.t_contact"][-1]),
                   float(trace["time"][braking[0]]) if braking.size else math.nan,
                   [float(t) for t in trace["time"][changes]],
                   {e.name: (e.max_deviation, e.at_time) for e in comparison.signals}, meta)


def show(capsys, text: str) -> None:
    """Print into the test output even without -s (the measured deviations are the point of this file)."""
    with capsys.disabled():
        print("\n" + text)


def assert_strategy_2_outcome(result: Outcome) -> None:
    t_ref = result.reference["t_contact"]
    assert result.impacts == 1, result.report()
    assert abs(result.fc_error) < 0.01, result.report()
    # seen at the first communication point after the contact, braked there or one step later
    assert 0.0 < result.t_contact_seen - t_ref <= STEP + 1e-9, result.report()
    assert result.t_contact_seen - 1e-9 <= result.braking_from <= result.t_contact_seen + STEP + 1e-9, \
        result.report()
    assert len(result.plant_switches) == 2, result.report()  # 0 -> -Qm -> Fd


@pytest.fixture(scope="module")
def strategy_2_ssp(tmp_path_factory) -> Path:
    """The shipped system with the strategy-2 parameter set (the same writer as dist/ApproachAndTouch.ssp)."""
    return approach_and_touch_ssp(tmp_path_factory.mktemp("ssp") / "ApproachAndTouch2.ssp", strategy=2,
                                  plant_fmu=PLANT_FMU, controller_fmu=CONTROLLER_FMU)


@pytest.fixture(scope="module")
def runs(tmp_path_factory, strategy_2_ssp):
    """``runs(host, strategy)``: that host's run, once per module (strategy 2: the SSP built with the
    strategy-2 values; strategy 4: the shipped dist/ApproachAndTouch.ssp)."""
    folder = tmp_path_factory.mktemp("hosts")
    cache: dict[tuple[str, int], Run] = {}

    def get(host: str, strategy: int) -> Run:
        if (host, strategy) not in cache:
            ssp = str(strategy_2_ssp if strategy == 2 else SSP_FILE)
            arguments = {"fmpy-ssp": {"ssp": ssp}, "libcosim-ssp": {"ssp": ssp},
                         "libcosim-by-hand": {"strategy": strategy},
                         "ecos-ssp": {"ssp": ssp, "parameter_set": f"strategy{strategy}"}}[host]
            cache[host, strategy] = run_host(host, folder / f"{host}-{strategy}.npy", **arguments)
        return cache[host, strategy]

    return get


# --- FMPy -------------------------------------------------------------------------------------------------


def fmpy_command() -> list[str]:
    script = Path(sys.executable).with_name("fmpy")
    return [str(script)] if script.exists() else [sys.executable, "-m", "fmpy.command_line"]


README_PLANT = ("fmpy simulate dist/ContactPlant.fmu --start-values Q 5 delta 0.2 --stop-time 10 "
                "--output-interval 0.01 --output-file out.csv")
README_CONTROLLER_INPUT = r"""printf '"time","Fc"\n0,0\n0.2,0\n0.2,2\n1.5,2\n' > fc.csv"""
README_CONTROLLER = ("fmpy simulate dist/BangBangController.fmu --input-file fc.csv --stop-time 1.5 "
                     "--output-interval 0.001 --output-file controller.csv")


def run_readme_command(command: str, cwd: Path) -> None:
    """A README command line, run from ``cwd`` with dist/ resolved in this checkout."""
    arguments = command.split()
    assert arguments[0] == "fmpy"
    arguments = [*fmpy_command(), *(str(ROOT / a) if a.startswith("dist/") else a for a in arguments[1:])]
    done = subprocess.run(arguments, cwd=cwd, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr


def test_the_readme_documents_these_fmpy_commands():
    text = (ROOT / "README.md").read_text()
    for command in (README_PLANT, README_CONTROLLER_INPUT, README_CONTROLLER):
        assert command in text, f"README.md no longer shows {command!r}: update it or this test"


@pytest.mark.parametrize("fmu", [PLANT_FMU, CONTROLLER_FMU], ids=lambda path: path.stem)
def test_fmpy_validate_is_clean(fmu):
    done = subprocess.run([*fmpy_command(), "validate", str(fmu)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and "No problems found" in done.stdout, done.stdout + done.stderr


def test_fmpy_simulate_the_plant_alone_is_the_papers_fig2(tmp_path, capsys):
    run_readme_command(README_PLANT, tmp_path)
    result = np.genfromtxt(tmp_path / "out.csv", delimiter=",", names=True, deletechars="")
    assert result["impacts"][-1] == 3
    first_contact = result["time"][np.flatnonzero(result["impacts"] >= 1)[0]]
    onset = math.sqrt(2 * 1.0 * 0.2 / 5.0)  # sqrt(2 m delta / Q) = 0.2828427 s
    assert onset <= first_contact < onset + 0.01 + 1e-9
    assert result["x1"][-1] == pytest.approx(0.2 + 5.0 / 100.0, abs=1e-4)  # at rest at delta + Q/k
    # The plant integrates exactly: on FMPy's output grid it matches the closed-form Fig. 2 trace (3 s).
    trajectory = reference.scenario_trajectory("fig2")
    grid = result["time"][result["time"] <= 3.0]
    exact = trajectory.sample(grid)
    meta = reference.scenario_metadata("fig2")
    renamed = np.zeros(grid.size, dtype=[(name, float) for name in ("time", "x1", "x2", "v", "Fc")])
    for name in renamed.dtype.names:
        renamed[name] = result[name][: grid.size]
    comparison = compare.compare_traces(renamed, exact, {n: n for n in ("x1", "x2", "v", "Fc")},
                                        meta["tolerances"], [e["time"] for e in meta["events"]],
                                        meta["event_margin"])
    show(capsys, f"fmpy simulate ContactPlant.fmu (README command) against tests/reference/fig2:\n{comparison}")
    assert comparison.passed, str(comparison)


def test_fmpy_simulate_the_controller_alone_switches_on_its_output_grid(tmp_path):
    subprocess.run(["bash", "-c", README_CONTROLLER_INPUT], cwd=tmp_path, check=True)
    run_readme_command(README_CONTROLLER, tmp_path)
    result = np.genfromtxt(tmp_path / "controller.csv", delimiter=",", names=True)
    from harness.design import design

    planned = design(4, **PAPER, Fd=FD, Qm=10.0)
    assert result["t_contact"][-1] == pytest.approx(0.2, abs=1e-12)  # Fc steps to 2 N at 0.2 s, on the grid
    changes = np.flatnonzero(result["Q"][1:] != result["Q"][:-1]) + 1
    assert list(result["Q"][changes]) == [-10.0, 10.0, -10.0, 5.0]
    # -Qm from the first output point after the contact, each switch at the first output point after
    # t_contact + t_i (the FMU cannot switch inside a step)
    expected = [0.2 + 0.001] + [math.ceil(round((0.2 + t) / 0.001, 6)) * 0.001 for t in planned.switch_times]
    assert result["time"][changes] == pytest.approx(expected, abs=1e-9)


def test_fmpy_simulate_ssp_with_the_ssd_parameter_values(runs, capsys):
    run = runs("fmpy-ssp", 2)
    result = outcome("fmpy.ssp.simulation.simulate_ssp", 2, run.trace)
    show(capsys, f"{result.report()}\n  ({run.seconds:.1f} s)")
    assert_strategy_2_outcome(result)


def test_fmpy_simulate_ssp_alone_leaves_the_fmus_at_their_defaults(strategy_2_ssp, tmp_path):
    """Without ``parameter_set`` FMPy applies none of the SSD's values: the plant keeps v_start = 0 and the
    block never moves (every connector also starts at 0.0), so there is no contact at all."""
    run = run_host("fmpy-ssp", tmp_path / "trace.npy", ssp=str(strategy_2_ssp), parameters=False)
    assert run.trace["plant.impacts"][-1] == 0
    assert np.all(run.trace["plant.x1"] == 0.0) and np.all(run.trace["plant.Fc"] == 0.0)
    assert np.all(run.trace["controller.t_contact"] == -1.0)


def test_the_shipped_ssp_in_fmpy_is_the_4_step_case_and_bounces_at_a_fixed_step(runs, capsys):
    """At a fixed step the 4-step design, which grazes Fc = 0, loses contact once (see the README's master
    section); the shipped file's values do reach the FMUs."""
    run = runs("fmpy-ssp", 4)
    result = outcome("fmpy.ssp.simulation.simulate_ssp (dist/ApproachAndTouch.ssp)", 4, run.trace)
    show(capsys, result.report())
    assert result.t_contact_seen - result.reference["t_contact"] == pytest.approx(STEP / 2, abs=STEP / 2)
    assert result.impacts == 2


# --- libcosim ---------------------------------------------------------------------------------------------


@needs_libcosimpy
def test_libcosim_runs_the_fmus_connected_by_hand(runs, capsys):
    run = runs("libcosim-by-hand", 2)
    result = outcome("libcosim (FMUs connected by hand)", 2, run.trace)
    show(capsys, f"{result.report()}\n  ({run.seconds:.1f} s)")
    assert_strategy_2_outcome(result)


@needs_libcosimpy
def test_libcosim_runs_the_ssp(runs, capsys):
    run = runs("libcosim-ssp", 2)
    result = outcome("libcosim (SSP)", 2, run.trace)
    show(capsys, f"{result.report()}\n  ({run.seconds:.1f} s)")
    assert_strategy_2_outcome(result)
    assert run.trace["time"][0] == pytest.approx(STEP, abs=1e-12)  # the step came from the OSP annotation


@needs_libcosimpy
def test_libcosim_loads_the_shipped_ssp_without_extra_arguments(runs, capsys, tmp_path):
    run = runs("libcosim-ssp", 4)
    applied = run.info["plant"]
    assert applied["v_start"] == load_ssp(SSP_FILE, extract_to=tmp_path).system.instances[0].start_values["v_start"]
    result = outcome("libcosim (dist/ApproachAndTouch.ssp)", 4, run.trace)
    show(capsys, result.report())
    assert result.impacts == 2


# --- ecos -------------------------------------------------------------------------------------------------


def test_ecos_runs_the_ssp(runs, capsys):
    require_ecos()
    run = runs("ecos-ssp", 2)
    result = outcome("ecos (ecospy, SSP)", 2, run.trace)
    show(capsys, f"{result.report()}\n  ({run.seconds:.1f} s)")
    assert_strategy_2_outcome(result)


def test_ecos_runs_the_shipped_ssp(runs, capsys):
    require_ecos()
    run = runs("ecos-ssp", 4)
    result = outcome("ecos (dist/ApproachAndTouch.ssp)", 4, run.trace)
    show(capsys, result.report())
    assert result.impacts == 2


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the ecos program run here is the Linux one")
def test_the_native_ecos_program_needs_libpython_preloaded(strategy_2_ssp, tmp_path, capsys):
    """ecos's own command-line program is a native host.  The FMUs' binaries call the Python C API but do
    not link libpython, so the process must have it loaded (LD_PRELOAD; LD_LIBRARY_PATH is not enough);
    the FMUs need no packages of that Python (they import only the standard library and ship pythonfmu).
    Without libpython the program dies loading the first FMU; with it the simulation runs, writes its
    results and exits with status 0 (``python -m harness exitcheck`` counts the runs)."""
    require_ecos()
    import ecospy

    program = tmp_path / "ecos"
    shutil.copy(Path(ecospy.__file__).parent / "binaries" / "ecos", program)  # the wheel drops its x bit
    program.chmod(0o755)
    command = [str(program), "simulate", "--path", str(strategy_2_ssp), "--stepSize", repr(STEP),
               "--stopTime", repr(STOP), "--parameterSet", "strategy2", "--logLevel", "info"]
    environment = {k: v for k, v in os.environ.items() if k not in ("LD_PRELOAD", "PYTHONHOME", "PYTHONPATH")}
    environment["TMPDIR"] = str(tmp_path)  # where ecos extracts the FMUs
    bare = tmp_path / "bare"
    bare.mkdir()
    without = subprocess.run(command, cwd=bare, env=environment, capture_output=True, text=True, timeout=120)
    assert without.returncode != 0 and not list(bare.glob("*.csv")), without.stdout + without.stderr

    started = time.perf_counter()
    done = subprocess.run(command, cwd=tmp_path, env={**environment, **native_host_environment()},
                          capture_output=True, text=True, timeout=300)
    seconds = time.perf_counter() - started
    log = done.stdout + done.stderr
    assert done.returncode == 0, log
    assert "100% complete" in log and "Wrote CSV data" in log, log
    (csv,) = tmp_path.glob("*.csv")
    data = np.genfromtxt(csv, delimiter=",", names=True, deletechars="", autostrip=True)
    assert data["time"][-1] == pytest.approx(STOP, abs=1e-9)
    assert data["plant::impacts[INT]"][-1] == 1
    assert data["plant::Fc[REAL]"][-1] == pytest.approx(FD, rel=0.01)
    show(capsys, f"ecos program (native host, LD_PRELOAD={native_host_environment()['LD_PRELOAD']}), "
                 f"strategy 2: {int(data['plant::impacts[INT]'][-1])} impact(s), final Fc = "
                 f"{data['plant::Fc[REAL]'][-1]:.6f} N (its CSV has 6 decimals); exit status 0 "
                 f"({seconds:.1f} s)")


# --- the baseline: this project's master, fixed step, and with event location -------------------------------


def test_the_projects_master_reads_the_ssp_fixed_step_and_event_location(strategy_2_ssp, capsys, tmp_path):
    """The same SSP in harness.cosim.master: with --fixed-step like the hosts above (but its exchange follows
    direct feedthrough, so the braking starts where the contact is seen), and with event location."""
    from harness.cosim.master import Master
    from harness.cosim.ssp import ssp_system

    system = ssp_system(strategy_2_ssp, extract_to=tmp_path)
    fixed = Master(system, step=STEP, fixed_step=True).simulate(0.0, STOP).values
    trace = np.zeros(len(fixed), dtype=DTYPE)
    for name in COLUMNS:
        trace[name] = fixed["controller.Q"] if name == "plant.Q" else fixed[name]  # Q reaches the plant at once
    result = outcome("harness.cosim.master --fixed-step (SSP)", 2, trace[1:])
    show(capsys, result.report())
    assert_strategy_2_outcome(result)
    assert result.braking_from == result.t_contact_seen

    located = Master(system, step=1e-2).simulate(0.0, STOP)
    contact = [e.time for e in located.statistics.events if e.kind == "state"]
    assert contact == pytest.approx([result.reference["t_contact"]], abs=1e-9)
    assert located.values["plant.Fc"][-1] == pytest.approx(FD, abs=1e-6)


@pytest.mark.parametrize("strategy", [2, 4])
def test_the_fixed_step_hosts_compute_the_same_trajectory(runs, strategy):
    """FMPy, libcosim and ecos all run the same algorithm here (fixed step, Jacobi exchange): their traces
    agree with each other, so the deviation from the reference is the algorithm's, not a tool's."""
    require_ecos()
    hosts = [host for host in HOSTS if sys.version_info >= (3, 11) or not host.startswith("libcosim")]
    traces = {host: runs(host, strategy).trace for host in hosts}
    first = traces["fmpy-ssp"]
    for host, trace in traces.items():
        assert trace["time"] == pytest.approx(first["time"], abs=1e-9), host
        # (not controller.Q: ecos reads it after passing Fc on, the others before; it depends on Fc directly)
        for name in ("plant.x1", "plant.x2", "plant.v", "plant.Fc", "plant.Q"):
            assert np.max(np.abs(trace[name] - first[name])) <= 1e-9, f"{host}: {name}"
        assert np.array_equal(trace["plant.impacts"], first["plant.impacts"]), host


@pytest.mark.parametrize("ci", [None, "true"])
def test_a_missing_system_library_skips_with_what_to_install_but_fails_in_ci(monkeypatch, ci):
    monkeypatch.setattr(sys.modules[__name__], "TBB_RUNTIME", "libtbb-not-here.so.12")
    if ci is None:
        monkeypatch.delenv("CI", raising=False)
    else:
        monkeypatch.setenv("CI", ci)
    outcome_type = pytest.fail.Exception if ci else pytest.skip.Exception
    with pytest.raises(outcome_type, match="apt-get install libtbb12"):
        require_ecos()


def _main(argv: list[str]) -> None:
    host, out, arguments = argv[0], Path(argv[1]), json.loads(argv[2])
    result = HOSTS[host](**arguments)
    trace, info = result if isinstance(result, tuple) else (result, None)
    np.save(out, trace)
    if info is not None:
        out.with_suffix(".json").write_text(json.dumps(info))
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)  # see run_host


if __name__ == "__main__":
    _main(sys.argv[1:])


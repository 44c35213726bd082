"""The shipped SSP's second parameter set (``strategy4_fixed_step``) in fixed-step hosts at h = 1e-3 s.

The set is the 4-step design for force changes up to ``harness.design.jacobi_max_delay(h) = 2 h`` late.  In
FMPy's SSP runner, libcosim and ecos (driven as in tests/test_interop.py, each in a process of its own) it
must touch once and hold Fc within 1 % of Fd at 3 s, and every force change must indeed reach the plant
within [0, 2 h] of t_contact + t_i (the claim the design rests on; the braking, the first change, h to 2 h
late).  The paper's set ``strategy4`` in the same host bounces, for contrast.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
for folder in (ROOT, ROOT / "tests"):
    if str(folder) not in sys.path:
        sys.path.insert(0, str(folder))

import test_interop as interop  # noqa: E402

from harness.cosim.ssp import fmpy_parameter_set, load_ssp  # noqa: E402
from harness.scenario_ssp import SSP_FILE  # noqa: E402

STEP = 1e-3
STOP = 3.0
ROBUST_SET = "strategy4_fixed_step"
needs_libcosimpy = pytest.mark.skipif(sys.version_info < (3, 11), reason="libcosimpy needs Python >= 3.11")


def _use_step() -> None:
    """test_interop's host functions read these module constants."""
    interop.STEP, interop.STOP, interop.STEPS = STEP, STOP, round(STOP / STEP)


def host_fmpy(ssp: str, parameter_set: str) -> np.ndarray:
    import fmpy.ssp.simulation
    from fmpy.ssp.simulation import simulate_ssp

    fmpy.ssp.simulation.free_fmu = interop._free_fmu_keeping_its_library
    raw = simulate_ssp(ssp, stop_time=STOP, step_size=STEP, parameter_set=fmpy_parameter_set(ssp, parameter_set))
    raw = raw[:interop.STEPS]
    trace = np.zeros(len(raw), dtype=interop.DTYPE)
    trace["time"] = STEP * (np.arange(len(raw)) + 1)  # a row: the end of a step; plant.Q: the next step's force
    for name in interop.COLUMNS[1:]:
        trace[name] = raw[name]
    return trace


def host_libcosim(ssp: str, parameter_set: str) -> np.ndarray:
    """libcosim applies a component's first set from an SSP: the FMUs are connected by hand here, with the
    named set's values as read from the shipped file."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimSlave import CosimLocalSlave

    instances = load_ssp(ssp, extract_to=Path(os.environ["TMPDIR"]) / "fmus", parameter_set=parameter_set)
    execution = CosimExecution.from_step_size(step_size=round(STEP * 1e9))
    slaves = {}
    for instance in instances.system.instances:
        slaves[instance.name] = execution.add_local_slave(CosimLocalSlave(fmu_path=str(instance.fmu),
                                                                          instance_name=instance.name))
    ref = {(name, v.name.decode()): (v.reference, v.type) for name, index in slaves.items()
           for v in execution.slave_variables(index)}
    for instance in instances.system.instances:
        for variable, value in instance.start_values.items():
            reference, _ = ref[instance.name, variable]
            if isinstance(value, int):
                execution.integer_initial_value(slaves[instance.name], reference, value)
            else:
                execution.real_initial_value(slaves[instance.name], reference, value)
    for connection in instances.system.connections:
        (source, source_variable), (target, target_variable) = (c.split(".") for c in (connection.source,
                                                                                       connection.target))
        execution.connect_real_variables(slaves[source], ref[source, source_variable][0], slaves[target],
                                         ref[target, target_variable][0])
    return interop._libcosim_run(execution)[0]


def host_ecos(ssp: str, parameter_set: str) -> np.ndarray:
    return interop.host_ecos_ssp(ssp, parameter_set)


HOSTS = {"fmpy-ssp": host_fmpy, "libcosim": host_libcosim, "ecos-ssp": host_ecos}


def run_host(host: str, out: Path, parameter_set: str) -> np.ndarray:
    scratch = out.parent / f"{out.stem}-tmp"
    scratch.mkdir(parents=True, exist_ok=True)
    done = subprocess.run([sys.executable, __file__, host, str(out), json.dumps({"ssp": str(SSP_FILE),
                                                                                  "parameter_set": parameter_set})],
                          capture_output=True, text=True, timeout=600, cwd=out.parent,
                          env={**os.environ, "TMPDIR": str(scratch)})
    assert done.returncode == 0, f"{host} failed ({done.returncode}):\n{done.stdout}\n{done.stderr}"
    return np.load(out)


@pytest.fixture(scope="module")
def robust_values(tmp_path_factory):
    instances = load_ssp(SSP_FILE, extract_to=tmp_path_factory.mktemp("read"), parameter_set=ROBUST_SET)
    plant, controller = (instance.start_values for instance in instances.system.instances)
    from harness.design import Uncertainty, robust_design

    model = {name: controller[name] for name in ("m", "k", "c", "Fd", "Qm")}
    planned = robust_design(controller["strategy"], **model, uncertainty=Uncertainty(max_delay=controller["max_delay"]))
    assert planned.v_approach == plant["v_start"]
    return plant, controller, planned


def force_change_delays(trace, plant, planned):
    """How late each force level reached the plant after t_contact + t_i (t_contact = delta / v_start)."""
    q = trace["plant.Q"]
    changed = np.flatnonzero(q[1:] != q[:-1]) + 1
    applied_from = trace["time"][changed]  # plant.Q on a row is the force of the step that starts there
    assert list(q[changed]) == list(planned.levels)
    t_contact = plant["delta"] / plant["v_start"]
    return [float(t - (t_contact + s)) for t, s in zip(applied_from, (0.0, *planned.switch_times))]


@pytest.mark.parametrize("host", [
    "fmpy-ssp", pytest.param("libcosim", marks=needs_libcosimpy), "ecos-ssp"])
def test_the_fixed_step_set_touches_once_at_a_step_of_1ms(host, robust_values, tmp_path, capsys):
    if host == "ecos-ssp":
        interop.require_ecos()
    plant, controller, planned = robust_values
    trace = run_host(host, tmp_path / f"{host}.npy", ROBUST_SET)
    delays = force_change_delays(trace, plant, planned)
    with capsys.disabled():
        print(f"\n{host}, {ROBUST_SET} at h = {STEP:g} s: {int(trace['plant.impacts'][-1])} impact(s), "
              f"Fc(3 s) = {trace['plant.Fc'][-1]:.6f} N; force changes late by "
              f"[{', '.join(f'{1e3 * d:.3f}' for d in delays)}] ms (designed for <= {1e3 * controller['max_delay']:g})")
    assert trace["time"][-1] == pytest.approx(STOP, abs=1e-9)
    assert trace["plant.impacts"][-1] == 1
    assert abs(trace["plant.Fc"][-1] - controller["Fd"]) <= 0.01 * controller["Fd"]
    assert STEP - 1e-9 <= delays[0] <= 2 * STEP + 1e-9  # the braking: seen at the next point, passed on a step later
    assert all(-1e-9 <= d <= 2 * STEP + 1e-9 for d in delays[1:])
    assert controller["max_delay"] == 2 * STEP


def test_the_papers_set_bounces_there(tmp_path):
    trace = run_host("fmpy-ssp", tmp_path / "paper.npy", "strategy4")
    assert trace["plant.impacts"][-1] >= 2


def _main(argv: list[str]) -> None:
    host, out, arguments = argv[0], Path(argv[1]), json.loads(argv[2])
    _use_step()
    np.save(out, HOSTS[host](**arguments))
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)  # no teardown: see tests/test_interop.py


if __name__ == "__main__":
    _main(sys.argv[1:])

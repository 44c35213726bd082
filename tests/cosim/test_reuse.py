"""One loaded library per FMU file per process (harness.cosim.fmu_cache): reuse that changes no result, a changed file
that is loaded anew, instances that log to the Master using them, and flat memory over many runs."""

from __future__ import annotations

import gc
import json
import os
import shutil
import subprocess
import sys
import textwrap
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
from pythonfmu import FmuBuilder

from harness.cosim import fmu_cache
from harness.cosim.master import Instance, Master, MasterError, System
from harness.scenario import approach_and_touch_system

ROOT = Path(__file__).resolve().parents[2]

CONSTANT_SLAVE = '''
from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Real


class Constant(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.register_variable(Real("value", causality=Fmi2Causality.output, initial=Fmi2Initial.exact,
                                    getter=lambda: VALUE))

    def do_step(self, current_time, step_size):
        return True
'''


@pytest.fixture(scope="module")
def constant_fmus(tmp_path_factory) -> dict[float, Path]:
    """Two FMUs with the same model name, module name and size that differ in one constant."""
    built = {}
    for value in (1.0, 2.0):
        folder = tmp_path_factory.mktemp(f"constant{value:g}")
        script = folder / "Constant.py"
        script.write_text(f"VALUE = {value!r}\n" + CONSTANT_SLAVE)
        built[value] = Path(FmuBuilder.build_FMU(script, dest=folder / "out"))
    return built


def constant_value(fmu: Path, name: str = "constant") -> float:
    result = Master(System(instances=[Instance(name, fmu)]), step=0.5).simulate(0.0, 1.0)
    return float(result.values[f"{name}.value"][-1])


def test_a_changed_file_under_the_same_path_is_loaded_anew_not_from_the_stale_library(tmp_path, constant_fmus):
    path = tmp_path / "Constant.fmu"
    shutil.copyfile(constant_fmus[1.0], path)
    assert constant_value(path) == 1.0
    before = fmu_cache.counters()
    assert constant_value(path) == 1.0  # unchanged: the idle instance is reset, nothing is loaded
    again = fmu_cache.counters()
    assert (again.loads, again.instantiations, again.resets) == (before.loads, before.instantiations,
                                                                 before.resets + 1)
    shutil.copyfile(constant_fmus[2.0], path)  # same size, rewritten in place at once
    assert constant_value(path) == 2.0
    assert fmu_cache.counters().loads == again.loads + 1
    shutil.copyfile(constant_fmus[1.0], path)  # and back: the first content runs its own code again
    assert constant_value(path) == 1.0


def test_two_files_with_one_module_name_run_side_by_side_each_with_its_own_code(constant_fmus):
    system = System(instances=[Instance("one", constant_fmus[1.0]), Instance("two", constant_fmus[2.0])])
    for _ in range(2):
        values = Master(system, step=0.5).simulate(0.0, 1.0).values
        assert (values["one.value"][-1], values["two.value"][-1]) == (1.0, 2.0)


def test_reused_instances_give_bit_identical_results_to_fresh_ones():
    scenarios = [(4, {}), (2, {"plant.k": 120.0, "controller.k": 120.0}), (3, {"plant.c": 2.5}), (4, {})]
    reused = [Master(approach_and_touch_system(s, values), step=1e-2).simulate(0.0, 1.0).values
              for s, values in scenarios]
    assert np.array_equal(reused[0], reused[3])
    assert not np.array_equal(reused[0], reused[1])
    for (strategy, values), seen in zip(scenarios, reused):
        fmu_cache.clear()  # nothing idle, nothing extracted: the next run loads and instantiates anew
        before = fmu_cache.counters()
        fresh = Master(approach_and_touch_system(strategy, values), step=1e-2).simulate(0.0, 1.0).values
        after = fmu_cache.counters()
        assert (after.instantiations - before.instantiations, after.resets - before.resets) == (2, 0)
        assert np.array_equal(seen, fresh), (strategy, values)


def test_an_instance_reused_by_a_later_master_logs_into_that_masters_log_and_survives_the_first_masters_end(tmp_path):
    chatty = FmuBuilder.build_FMU(ROOT / "tests" / "fmus" / "Chatty.py", dest=tmp_path, canGetAndSetFMUstate=True)
    system = System([Instance("chatty", chatty)])
    first = Master(system, step=1e-2).simulate(0.0, 1.0)
    assert [m.message for m in first.messages] == ["half time at t = 0.5"]
    del first
    gc.collect()  # the first Master and its log are gone; its instance is idle in the pool
    resets = fmu_cache.counters().resets
    second = Master(system, step=1e-2).simulate(0.0, 1.0)  # logs from doStep
    assert fmu_cache.counters().resets == resets + 1
    assert [(m.instance, m.message) for m in second.messages] == [("chatty", "half time at t = 0.5")]


def test_an_instance_that_failed_is_not_handed_out_in_its_failed_state(built_fmus, tmp_path):
    failing = FmuBuilder.build_FMU(ROOT / "tests" / "fmus" / "FailingPlant.py", dest=tmp_path,
                                   canGetAndSetFMUstate=True)
    system = approach_and_touch_system(2, None, failing, built_fmus["BangBangController"])
    for _ in range(3):  # every run fails at the same place, with the message, from a clean instance
        with pytest.raises(MasterError, match="injected failure in the step from t = 0.5") as failure:
            Master(system, step=0.01).simulate(0.0, 1.0)
        assert len(failure.value.result.values) == 51


def _memcheck(tmp_path: Path, runs: int) -> dict:
    out = tmp_path / "memcheck.json"
    environment = {**os.environ, "PYTHONPATH": str(ROOT)}
    # Sampled every 250 runs, each sample after gc.collect(): the Python objects of an FMU instance that
    # fmi2Reset replaces hold reference cycles and wait for a full collection; sampled every 1 000 runs the
    # same check reads 1.0 % per 1 000 runs in its first 2 000 (the collector's high-water mark), 0.5 % here,
    # and 0.36 % over 100 000 runs (README, Reliability).
    done = subprocess.run([sys.executable, "-m", "harness", "memcheck", "--runs", str(runs), "--every", "250",
                           "--floor-runs", "5", "--json", str(out)],
                          cwd=tmp_path, env=environment, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    return json.loads(out.read_text())


def test_2000_scenarios_in_one_process_keep_memory_and_memory_maps_flat(tmp_path):
    summary = _memcheck(tmp_path, 2000)
    assert summary["runs"] == 2000 and len(summary["samples"]) == 8
    assert summary["maps_percent_per_1000"] < 1.0, summary
    assert summary["rss_percent_per_1000"] < 1.0, summary


def test_the_memcheck_growth_figure_is_relative_per_thousand_runs():
    from harness.memcheck import growth_per_thousand

    assert growth_per_thousand(100.0, 101.0, 1000) == pytest.approx(1.0)
    assert growth_per_thousand(100.0, 101.0, 2000) == pytest.approx(0.5)
    assert growth_per_thousand(200.0, 200.0, 500) == 0.0


def test_the_registry_folder_is_removed_at_exit(tmp_path):
    script = textwrap.dedent("""
        from harness.cosim import fmu_cache
        from harness.cosim.master import Master
        from harness.scenario import approach_and_touch_system
        Master(approach_and_touch_system(4), step=1e-2).simulate(0.0, 0.1)
        print(fmu_cache._registry.root)
    """)
    environment = {**os.environ, "PYTHONPATH": str(ROOT), "TMPDIR": str(tmp_path)}
    done = subprocess.run([sys.executable, "-c", script], env=environment, capture_output=True, text=True,
                          timeout=120)
    # (Python's finalization with PythonFMU loaded aborts now and then, after the atexit handlers: README)
    assert done.returncode in (0, -6, 134), done.stderr
    folder = Path(done.stdout.strip().splitlines()[-1])
    assert folder.parent == tmp_path and not folder.exists()


def test_folders_left_by_ended_processes_are_removed_and_those_of_live_ones_kept(tmp_path):
    from harness.cosim.fmu_cache import FOLDER_PREFIX, OWNER_FILE, _process_identity

    boot, namespace, _, _ = _process_identity(os.getpid()).split()
    ended = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                           text=True).stdout.strip()
    left = tmp_path / f"{FOLDER_PREFIX}{ended}-x"
    live = tmp_path / f"{FOLDER_PREFIX}{os.getpid()}-y"
    other_namespace = tmp_path / f"{FOLDER_PREFIX}{ended}-z"
    for folder, owner in ((left, f"{boot} {namespace} {ended} 1"), (live, _process_identity(os.getpid())),
                          (other_namespace, f"{boot} 1 {ended} 1")):
        folder.mkdir()
        (folder / OWNER_FILE).write_text(owner)
    script = "from harness.cosim import fmu_cache; fmu_cache.load('dist/ContactPlant.fmu')"
    environment = {**os.environ, "PYTHONPATH": str(ROOT), "TMPDIR": str(tmp_path)}
    done = subprocess.run([sys.executable, "-c", script], cwd=ROOT, env=environment, capture_output=True,
                          text=True, timeout=120)
    assert done.returncode in (0, -6, 134), done.stderr
    assert not left.exists() and live.exists() and other_namespace.exists()


def test_copies_of_one_fmu_at_new_paths_share_its_library_and_instances(tmp_path, monkeypatch):
    import zipfile

    monkeypatch.setattr(fmu_cache, "MAX_PATHS", 3)  # as an SSP extracted into a new folder per run does
    unique = tmp_path / "unique.fmu"  # content no other test loads: only the copies below name it
    shutil.copyfile(ROOT / "dist" / "ContactPlant.fmu", unique)
    with zipfile.ZipFile(unique, "a") as archive:
        archive.comment = f"{tmp_path}".encode()

    def run_a_copy(run: int) -> None:
        copy = tmp_path / str(run) / "ContactPlant.fmu"
        copy.parent.mkdir()
        shutil.copyfile(unique, copy)
        Master(approach_and_touch_system(4, plant_fmu=copy), step=1e-2).simulate(0.0, 0.1)
        shutil.rmtree(copy.parent)

    run_a_copy(0)
    before = fmu_cache.counters()
    for run in range(1, 9):
        run_a_copy(run)
    after = fmu_cache.counters()
    assert (after.loads, after.instantiations, after.resets) == (before.loads, before.instantiations,
                                                                 before.resets + 16)
    assert sum(not os.path.exists(path) for path in fmu_cache._registry.by_path) <= 3  # not all 8


# --- issue 24: reuse made safe, libraries only from the FMU, the host's modules left alone ----------------------


def rewritten_fmu(source: Path, target: Path, replace_in_description=(), extra_members=None,
                  drop=lambda name: False) -> Path:
    """A copy of ``source`` with text replaced in its modelDescription.xml, members added or left out."""
    with zipfile.ZipFile(source) as archive:
        members = {name: archive.read(name) for name in archive.namelist() if not drop(name)}
    for old, new in replace_in_description:
        members["modelDescription.xml"] = members["modelDescription.xml"].replace(old, new)
    members.update(extra_members or {})
    with zipfile.ZipFile(target, "w") as archive:
        for name, data in members.items():
            archive.writestr(name, data)
    return target


def test_an_fmu_whose_reset_does_not_reproduce_a_fresh_instance_is_never_reused(c_fmus):
    """LeakyReset's fmi2Reset keeps its count: reused, six identical runs would end at 5, 10, 15 ...  Its reset is
    checked against a fresh instance the first time it would be reused, and from then on it runs fresh each time."""
    system = System([Instance("leaky", c_fmus["LeakyReset"])])
    before = fmu_cache.counters()
    ends = [int(Master(system, step=0.2).simulate(0.0, 1.0).values["leaky.count"][-1]) for _ in range(6)]
    after = fmu_cache.counters()
    assert ends == [5] * 6
    assert after.reset_checks - before.reset_checks == 1 and after.instantiations - before.instantiations == 6


def test_a_reset_that_reproduces_a_fresh_instance_is_checked_once_and_reused(c_fmus):
    system = System([Instance("ramp", c_fmus["Ramp"])])
    Master(system, step=0.5).simulate(0.0, 1.0)
    before = fmu_cache.counters()
    for _ in range(3):
        Master(system, step=0.5).simulate(0.0, 1.0)
    after = fmu_cache.counters()
    assert after.instantiations == before.instantiations and after.resets - before.resets == 3
    assert after.reset_checks - before.reset_checks <= 1


def test_no_reuse_gives_fresh_instances_freed_after_the_run(c_fmus):
    system = System([Instance("gain", c_fmus["Gain"])])
    Master(system, step=0.5).simulate(0.0, 1.0)
    before = fmu_cache.counters()
    for _ in range(3):
        Master(system, step=0.5, reuse_instances=False).simulate(0.0, 1.0)
    after = fmu_cache.counters()
    assert (after.instantiations - before.instantiations, after.resets - before.resets) == (3, 0)
    assert after.frees - before.frees == 3


def test_idle_instances_are_bounded_per_fmu_not_per_instance_name(c_fmus):
    for i in range(3 * fmu_cache.MAX_IDLE_PER_FMU):
        Master(System([Instance(f"ramp{i}", c_fmus["Ramp"])]), step=0.5).simulate(0.0, 1.0)
    fmu = fmu_cache.load(c_fmus["Ramp"])
    assert len(fmu.idle_order) <= fmu_cache.MAX_IDLE_PER_FMU
    assert sum(len(waiting) for waiting in fmu.idle.values()) == len(fmu.idle_order)


@pytest.mark.parametrize("identifier", ["/usr/lib/x86_64-linux-gnu/libm.so", "../../../../lib/libm", "a b"])
def test_a_model_identifier_that_is_not_a_plain_name_is_refused(c_fmus, tmp_path, identifier):
    fmu = rewritten_fmu(c_fmus["Ramp"], tmp_path / "Evil.fmu",
                        [(b'modelIdentifier="Ramp"', f'modelIdentifier="{identifier}"'.encode())],
                        drop=lambda name: name.startswith("binaries/"))
    with pytest.raises(MasterError, match="modelIdentifier .* is not a plain name"):
        Master(System([Instance("evil", fmu)]), step=0.5).simulate(0.0, 1.0)


def test_an_fmu_without_its_own_binary_says_so(c_fmus, tmp_path):
    fmu = rewritten_fmu(c_fmus["Ramp"], tmp_path / "NoBinary.fmu", drop=lambda name: name.startswith("binaries/"))
    with pytest.raises(MasterError, match=r"has no binary for this platform: binaries/linux64/Ramp.so"):
        Master(System([Instance("ramp", fmu)]), step=0.5).simulate(0.0, 1.0)


def test_a_library_that_fails_to_load_leaves_the_working_folder_as_it_was(c_fmus, tmp_path):
    fmu = rewritten_fmu(c_fmus["Ramp"], tmp_path / "Broken.fmu",
                        extra_members={"binaries/linux64/Ramp.so": b"not a shared library"})
    here = os.getcwd()
    with pytest.raises(MasterError, match="cannot load"):
        Master(System([Instance("ramp", fmu)]), step=0.5).simulate(0.0, 1.0)
    assert os.getcwd() == here


def test_an_fmu_shipping_a_file_named_like_a_host_module_leaves_that_module_alone(tmp_path):
    """resources/numpy.py (a data file, say) must not make the master drop the host's numpy."""
    import numpy

    fmu = rewritten_fmu(ROOT / "dist" / "ContactPlant.fmu", tmp_path / "ContactPlant.fmu",
                        extra_members={"resources/numpy.py": b"# not numpy\n"})
    Master(System([Instance("plant", fmu, {"Q": 1.0})]), step=0.1).simulate(0.0, 0.2)
    assert sys.modules["numpy"] is numpy
    # nor shadow it for later imports (here, or in a process spawned from here: it gets this sys.path)
    own = str(fmu_cache.load(fmu).folder / "resources")
    resources = [i for i, entry in enumerate(sys.path) if entry == own]
    host = [i for i, entry in enumerate(sys.path) if entry == str(Path(numpy.__file__).parents[1])]
    assert host and all(i > host[0] for i in resources)
    spawned = subprocess.run([sys.executable, "-c", "import sys, json; sys.path[:] = json.loads(sys.argv[1]); "
                              "import numpy.typing; print('ok')", json.dumps(sys.path)],
                             capture_output=True, text=True, timeout=60)
    assert spawned.stdout.strip() == "ok", spawned.stderr


# --- issue 25: the survivors of the mutation round -------------------------------------------------------------


def _unique_copy(target: Path) -> Path:
    """The plant FMU with a zip comment that makes its content (its hash) one no other test loads."""
    shutil.copyfile(ROOT / "dist" / "ContactPlant.fmu", target)
    with zipfile.ZipFile(target, "a") as archive:
        archive.comment = f"{target}".encode()
    return target


def test_the_counters_start_at_zero():
    assert set(vars(fmu_cache.Counters()).values()) == {0}


def test_a_file_older_than_the_racy_window_is_not_hashed_again(tmp_path):
    fmu = _unique_copy(tmp_path / "ContactPlant.fmu")
    old = time.time() - 2.5  # older than RACY_SECONDS (2 s) when first looked at
    os.utime(fmu, (old, old))
    fmu_cache.load(fmu)
    before = fmu_cache.counters().hashes
    fmu_cache.load(fmu)
    assert fmu_cache.counters().hashes == before


def test_a_model_description_above_the_limit_is_refused_with_its_size(tmp_path, monkeypatch):
    fmu = _unique_copy(tmp_path / "ContactPlant.fmu")
    size = len(zipfile.ZipFile(fmu).read("modelDescription.xml"))
    monkeypatch.setenv("HARNESS_ARCHIVE_MAX_DESCRIPTION_BYTES", str(size - 1))
    with pytest.raises(fmu_cache.FmuLoadError) as caught:
        fmu_cache.load(fmu)
    assert str(caught.value) == (f"{str(fmu)!r}: its modelDescription.xml is {size} bytes; allowed: at most "
                                 f"{size - 1} (HARNESS_ARCHIVE_MAX_DESCRIPTION_BYTES)")


def test_the_fmus_of_one_process_share_one_folder_which_clear_removes(tmp_path):
    first = fmu_cache.load(_unique_copy(tmp_path / "A.fmu"))
    second = fmu_cache.load(_unique_copy(tmp_path / "B.fmu"))
    root = first.folder.parent
    assert second.folder.parent == root and root.name.startswith(f"harness-fmus-{os.getpid()}-")
    fmu_cache.clear()
    assert not root.exists()


def test_an_instance_whose_reset_is_checked_is_reused_and_the_fresh_one_kept(tmp_path):
    """The first reuse of a content compares its reset with a fresh instance: both stay usable, nothing discarded."""
    fmu = _unique_copy(tmp_path / "ContactPlant.fmu")
    system = System([Instance("plant", fmu, {"Q": 1.0})])
    Master(system, step=0.1).simulate(0.0, 0.2)
    before = fmu_cache.counters()
    Master(system, step=0.1).simulate(0.0, 0.2)
    after = fmu_cache.counters()
    assert (after.reset_checks - before.reset_checks, after.discarded - before.discarded) == (1, 0)
    assert after.instantiations == before.instantiations
    assert len(fmu_cache.load(fmu).idle_order) == 2

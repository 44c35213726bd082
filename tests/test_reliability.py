"""Faults a user will meet: bad files, bad names, an FMU that fails mid-run, many instances in one process."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pythonfmu import FmuBuilder

from harness.cosim.master import Connection, Instance, Master, MasterError, System
from harness.scenario import approach_and_touch_system

TEST_FMUS = Path(__file__).parent / "fmus"


@pytest.fixture(scope="module")
def failing_plant(tmp_path_factory):
    return FmuBuilder.build_FMU(TEST_FMUS / "FailingPlant.py", dest=tmp_path_factory.mktemp("failing"),
                                canGetAndSetFMUstate=True)


def test_a_file_that_is_not_an_fmu_is_named(tmp_path):
    fake = tmp_path / "notes.fmu"
    fake.write_text("not a zip")
    with pytest.raises(MasterError, match=r"instance 'x'.*notes.fmu.*is not a readable FMU"):
        Master(System(instances=[Instance("x", fake)])).simulate(0.0, 1.0)


def test_a_connection_to_a_missing_variable_names_it_and_close_names(built_fmus):
    system = System(instances=[Instance("plant", built_fmus["ContactPlant"]),
                               Instance("controller", built_fmus["BangBangController"])],
                    connections=[Connection("plant.Fcc", "controller.Fc")])
    with pytest.raises(MasterError, match=r"no variable 'Fcc'; close names: Fc"):
        Master(system).simulate(0.0, 1.0)


def test_an_fmu_failing_mid_run_stops_the_master_with_its_message_and_keeps_the_results(built_fmus, failing_plant):
    system = approach_and_touch_system(2, None, failing_plant, built_fmus["BangBangController"])
    with pytest.raises(MasterError) as failure:
        Master(system, step=0.01).simulate(0.0, 1.0)
    assert "injected failure in the step from t = 0.5" in str(failure.value)
    assert "instance 'plant'" in str(failure.value)
    partial = failure.value.result
    assert partial is not None and not partial.complete
    assert partial.values["time"][-1] == pytest.approx(0.5)
    assert len(partial.values) == 51


def test_the_cli_writes_the_partial_results_marked_incomplete(tmp_path, failing_plant):
    out = tmp_path / "run.csv"
    out.write_text("an earlier good result")
    done = subprocess.run([sys.executable, "-m", "harness", "simulate", "--plant-fmu", str(failing_plant),
                           "--output", str(out)], cwd=tmp_path, capture_output=True, text=True)
    assert done.returncode == 1
    assert "injected failure" in done.stderr and "incomplete" in done.stderr
    assert out.read_text() == "an earlier good result"
    partial = np.genfromtxt(tmp_path / "run.incomplete.csv", delimiter=",", names=True)
    assert partial["time"][-1] == pytest.approx(0.5)


def test_twenty_pairs_one_after_another_and_interleaved_agree_with_one(built_fmus):
    plant, controller = built_fmus["ContactPlant"], built_fmus["BangBangController"]
    single = Master(approach_and_touch_system(4, None, plant, controller), step=1e-2).simulate(0.0, 1.0).values
    for _ in range(20):
        again = Master(approach_and_touch_system(4, None, plant, controller), step=1e-2).simulate(0.0, 1.0).values
        assert np.array_equal(again, single)
    base = approach_and_touch_system(4, None, plant, controller)
    instances, connections, indicators, bindings = [], [], [], []
    for i in range(20):
        rename = {"plant": f"plant{i}", "controller": f"controller{i}"}

        def renamed(qualified, rename=rename):
            instance, _, variable = qualified.partition(".")
            return f"{rename[instance]}.{variable}"

        instances += [Instance(rename[spec.name], spec.fmu, dict(spec.start_values)) for spec in base.instances]
        connections += [Connection(renamed(c.source), renamed(c.target)) for c in base.connections]
        indicators += [type(e)(renamed(e.variable), e.direction, e.level) for e in base.indicators]
        bindings += [type(b)(renamed(b.source), renamed(b.target)) for b in base.bindings]
    system = System(instances, connections, indicators, [f"controller{i}.next_event_time" for i in range(20)],
                    bindings, [f"plant{i}.event_time" for i in range(20)])
    many = Master(system, step=1e-2).simulate(0.0, 1.0).values
    # the 20 pairs are identical, so they share every event: the interleaved run has the same rows
    assert np.array_equal(many["time"], single["time"])
    for i in range(20):
        for name in single.dtype.names[1:]:
            assert np.array_equal(many[name.replace("plant.", f"plant{i}.").replace("controller.", f"controller{i}.")],
                                  single[name]), (i, name)

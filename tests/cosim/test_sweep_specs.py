"""What varies in a sweep: grids, lists, relative changes, samples; bad specs are usage errors naming the text."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from harness.cosim.sweep import (
    Samples,
    SweepRunError,
    SweepSpecError,
    check_scheduler_address,
    connect,
    parse_sample,
    parse_vary,
    parse_vary_rel,
    scenario_values,
)

ROOT = Path(__file__).resolve().parents[2]


def test_grid_includes_both_ends_and_has_count_values():
    axis = parse_vary("plant.k", "90:110:41")
    assert len(axis.values) == 41
    assert axis.values[0] == 90.0 and axis.values[-1] == 110.0
    assert axis.values[20] == 100.0
    assert np.allclose(np.diff(axis.values), 0.5)


def test_a_grid_of_one_value_is_its_from():
    assert parse_vary("plant.k", "90:110:1").values == (90.0,)
    assert parse_vary_rel("plant.k", "-5%:+5%:1", lambda name: 100.0)[0].values == (95.0,)


def test_list_keeps_the_given_values_in_order():
    assert parse_vary("plant.k", "99.9,100,100.1").values == (99.9, 100.0, 100.1)
    assert parse_vary("strategy", "1,2,3,4").values == (1, 2, 3, 4)
    assert parse_vary("event_location", "on,off").values == (True, False)
    assert parse_vary("event_location", "ON, true,1,Off,FALSE, 0").values == (True, True, True, False, False, False)


def test_relative_changes_one_axis_per_name_around_the_nominal():
    nominal = {"plant.k": 100.0, "plant.c": 2.0}
    axes = parse_vary_rel("plant.k,plant.c", "-5%:+5%:11", nominal.__getitem__)
    assert [a.name for a in axes] == ["plant.k", "plant.c"]
    assert axes[0].values[0] == pytest.approx(95.0) and axes[0].values[-1] == pytest.approx(105.0)
    assert axes[1].values[5] == 2.0
    assert axes[1].relative[0] == pytest.approx(-0.05)
    values = scenario_values(axes)
    assert len(values) == 121
    assert values[12] == {"plant.k": axes[0].values[1], "plant.k (rel)": axes[0].relative[1],
                          "plant.c": axes[1].values[1], "plant.c (rel)": axes[1].relative[1]}


def test_product_varies_the_last_axis_fastest():
    values = scenario_values([parse_vary("plant.k", "1,2"), parse_vary("plant.c", "3,4,5")])
    assert [(v["plant.k"], v["plant.c"]) for v in values] == [(1, 3), (1, 4), (1, 5), (2, 3), (2, 4), (2, 5)]


@pytest.mark.parametrize("method", ["sobol", "lhs", "halton", "random"])
def test_samples_lie_in_the_box_and_repeat_with_the_seed(method):
    parsed = [parse_sample("plant.k", "90:110"), parse_sample("plant.c", "1.8:2.2")]
    spec = Samples(tuple(n for n, _ in parsed), tuple(d for _, d in parsed), 64, method, seed=3)
    points = spec.points()
    k = np.array([p["plant.k"] for p in points])
    c = np.array([p["plant.c"] for p in points])
    assert len(points) == 64
    assert k.min() >= 90 and k.max() <= 110 and c.min() >= 1.8 and c.max() <= 2.2
    assert points == spec.points()
    other = Samples(spec.names, spec.distributions, 64, method, seed=4).points()
    assert other != points
    # spread over the box: every quarter of k holds some samples
    assert all(((k >= lo) & (k < lo + 5)).any() for lo in (90, 95, 100, 105))


def test_normal_samples_have_the_asked_mean():
    spec = Samples(("plant.m",), (parse_sample("plant.m", "normal:1:0.01")[1],), 256, "sobol", seed=1)
    m = np.array([p["plant.m"] for p in spec.points()])
    assert abs(m.mean() - 1.0) < 2e-3 and 0.008 < m.std() < 0.012


@pytest.mark.parametrize("name, text, said", [
    ("plant.k", "90:110", "FROM:TO:COUNT"),
    ("plant.k", "90:110:0", "'0' must be a whole number >= 1"),
    ("plant.k", "90:abc:3", "'abc' is not a number"),
    ("plant.k", "1,,2", "empty value"),
    ("plant.k", "1,inf", "must be finite"),
    ("strategy", "1.5,2", "whole numbers"),
    ("step", "0,0.01", "allowed: > 0"),
    ("latency", "-0.001,0", "latency = -0.001"),
    ("event_location", "on,maybe", "'maybe'; allowed: a comma-separated list of on, off"),
    ("k", "1,2", "allowed: instance.variable"),
])
def test_bad_vary_names_the_text_and_what_is_allowed(name, text, said):
    with pytest.raises(SweepSpecError) as caught:
        parse_vary(name, text)
    assert said in str(caught.value)
    assert text in str(caught.value) or name in str(caught.value)


def test_bad_relative_and_sample_specs():
    with pytest.raises(SweepSpecError, match="'5' as a fraction is \\+500 %; write 5% for 5 percent"):
        parse_vary_rel("plant.k", "5:+5%:3", lambda name: 1.0)
    with pytest.raises(SweepSpecError, match="'5x' is not a relative value"):
        parse_vary_rel("plant.k", "5x:+5%:3", lambda name: 1.0)
    with pytest.raises(SweepSpecError, match="HI must be greater than LO"):
        parse_sample("plant.k", "110:90")
    with pytest.raises(SweepSpecError, match="normal:MEAN:SD"):
        parse_sample("plant.k", "gauss:1:2")
    with pytest.raises(SweepSpecError, match="--sample plant.k normal:1:0: SD must be > 0"):
        parse_sample("plant.k", "normal:1:0")
    with pytest.raises(SweepSpecError, match="plant.k varied twice"):
        scenario_values([parse_vary("plant.k", "1,2"), parse_vary("plant.k", "3")])


@pytest.mark.parametrize("call", [check_scheduler_address, connect])
def test_a_scheduler_without_dask_installed_says_how_to_install_it(monkeypatch, call):
    for name in ("distributed", "distributed.comm", "distributed.comm.registry"):
        monkeypatch.setitem(sys.modules, name, None)  # import distributed... raises ImportError
    with pytest.raises(SweepRunError, match=r"^--scheduler needs Dask: pip install -e '\.\[dask\]'$"):
        call("tcp://127.0.0.1:8786")


def _cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "harness", "sweep", *args], cwd=cwd, capture_output=True,
                          text=True, env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"}, timeout=120)


def test_cli_bad_spec_is_a_usage_error_and_touches_no_output(tmp_path):
    table = tmp_path / "t.csv"
    table.write_text("kept\n")
    for args, said in [(["--vary", "plant.k", "90:110"], "--vary plant.k 90:110: a grid is FROM:TO:COUNT"),
                       (["--vary", "plant.kk", "1,2"], "plant has no parameter or input 'kk' (close: plant.k)"),
                       (["--vary", "ctrl.k", "1,2"], "no instance 'ctrl'"),
                       (["--vary", "latency", "0,0.001", "--latency-input", "plant.v_start"],
                        "latency input 'plant.v_start' is not the target of a connection"),
                       ([], "nothing varies")]:
        done = _cli(*args, "--output", str(table), "--no-progress", cwd=tmp_path)
        assert done.returncode == 2, done.stderr
        assert said in done.stderr
        assert table.read_text() == "kept\n"


def test_cli_resume_of_another_sweep_is_refused(tmp_path):
    table = tmp_path / "t.csv"
    first = _cli("--vary", "plant.k", "100", "--output", str(table), "--no-progress", "--no-map", "--workers", "1",
                 cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    kept = table.read_text()
    second = _cli("--vary", "plant.k", "101", "--output", str(table), "--no-progress", "--resume", cwd=tmp_path)
    assert second.returncode == 2
    assert "was written by a different sweep" in second.stderr
    assert table.read_text() == kept


def test_cli_runs_a_relative_sweep_with_a_negative_spec(tmp_path):
    table = tmp_path / "rel.csv"
    done = _cli("--vary-rel", "plant.k", "-0.1%:+0.1%:3", "--output", str(table), "--no-progress", "--workers", "1",
                cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    with open(table) as rows:
        header, *lines = rows.read().splitlines()
    assert header.startswith("scenario,plant.k,plant.k (rel),impacts,")
    assert [float(line.split(",")[1]) for line in lines] == pytest.approx([99.9, 100.0, 100.1])
    assert [int(line.split(",")[3]) for line in lines] == [1, 1, 2]
    assert (tmp_path / "rel.png").stat().st_size > 10_000
    assert "3 scenarios (plant.k from 99.9 to 100.1); 3 ok, 0 failed.\nOne impact in 2 of 3" in done.stdout


def test_cli_sweeps_the_system_of_an_ssp_file(tmp_path):
    table = tmp_path / "ssp.csv"
    done = _cli("--ssp", str(ROOT / "dist" / "ApproachAndTouch.ssp"), "--vary", "plant.k", "100,100.1",
                "--output", str(table), "--no-progress", "--no-map", "--workers", "1", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    with open(table) as rows:
        header, *lines = rows.read().splitlines()
    assert [int(line.split(",")[2]) for line in lines] == [1, 2]


def test_cli_interrupted_then_resumed_runs_each_scenario_once(tmp_path):
    import signal
    import time

    from pythonfmu import FmuBuilder

    # A plant whose every doStep sleeps 5 ms: 0.5 s a scenario, so the six left when the signal is sent take
    # three seconds, and the sweep cannot finish before the signal arrives however loaded the machine is
    slow = FmuBuilder.build_FMU(ROOT / "tests" / "fmus" / "HangingPlant.py", dest=tmp_path / "fmu",
                                canGetAndSetFMUstate=True)
    table = tmp_path / "long.csv"
    args = [sys.executable, "-m", "harness", "sweep", "--vary", "plant.hang_time", "1:8:8", "--plant-fmu", str(slow),
            "--start-values", "plant.step_sleep", "0.005", "--output", str(table), "--no-progress", "--no-map",
            "--workers", "1", "--chunk-size", "1", "--stop-time", "1"]
    count = 8
    env = {"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"}
    # Ctrl-C as in a terminal: a suite started in the background (`pytest &` in a script) inherits SIGINT
    # ignored, and so would the sweep (Python then installs no KeyboardInterrupt handler; the sweep ran to its end)
    running = subprocess.Popen(args, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    partial = tmp_path / "long.incomplete.csv"  # the table until the sweep is done
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and (not partial.exists() or len(partial.read_text().splitlines()) < 3):
        time.sleep(0.05)
    running.send_signal(signal.SIGINT)  # Ctrl-C
    _, err = running.communicate(timeout=60)
    assert running.returncode == 130, err
    assert "--resume continues" in err
    assert not table.exists()
    before = {line.split(",")[0]: line for line in partial.read_text().splitlines()[1:]}
    assert 2 <= len(before) < count
    done = subprocess.run([*args, "--resume"], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert f"{count} scenarios, {count - len(before)} run now" in done.stdout
    after = {line.split(",")[0]: line for line in table.read_text().splitlines()[1:]}
    assert sorted(after, key=int) == [str(i) for i in range(count)]
    assert all(after[index] == line for index, line in before.items())  # kept as written, wall time included
    assert not partial.exists()


def test_bench_runs_and_prints_its_figures(tmp_path):
    done = _cli("--bench", "--bench-scenarios", "4", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    for said in ("bare FMU2Slave loop", "sweep, 1 worker:", "sweep, 2 workers:", "scenarios/min",
                 "x the bare loop", "resident memory", "scaling 1 -> 2 workers"):
        assert said in done.stdout

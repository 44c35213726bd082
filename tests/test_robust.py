"""The robust design (fmu_src/controller/bangbang_robust.py) against computations that share no code with it.

* The sweep runs every scenario on the plant FMU's own exact physics (``contact_plant_physics.advance``): the
  block approaches from delta = 0.1 m at the designed v_a, the force levels change at t_contact + t_i + d_i
  (written here), and the plant's own contact logic (lift-off below -force_tolerance, impact counter) and its
  exact running minimum of Fc decide.  Scenarios: every vertex of the box with every vertex of the delay cube,
  and 1 000 interior plants with random delays up to max_delay.
* The model trajectory is checked with a matrix exponential of the contact equation (scipy), sampled densely.
"""

from __future__ import annotations

import json
import math
import random
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from fmu_runner import SlaveRunner
from scipy.linalg import expm

from harness.design import design
from harness.fmu_sources import model_module

physics = model_module("contact_plant_physics")
robust = model_module("bangbang_robust")

REPO = Path(__file__).resolve().parent.parent
PAPER = {"m": 1.0, "k": 100.0, "c": 2.0, "Fd": 5.0, "Qm": 10.0}
OTHER = {"m": 2.5, "k": 400.0, "c": 3.0, "Fd": 2.0, "Qm": 15.0}
TARGET = robust.Uncertainty(m=0.05, k=0.05, c=0.05, max_delay=0.003)
DELTA = 0.1
STOP = 5.0


# --- independent references ----------------------------------------------------------------------------


def plant_run(d, model, e_m, e_k, e_c, delays, stop=STOP):
    """(impacts, Fc at ``stop``, smallest Fc since the last onset) of the true plant on its own physics."""
    params = physics.PlantParameters(m=model["m"] * (1 + e_m), k=model["k"] * (1 + e_k), c=model["c"] * (1 + e_c),
                                     delta=DELTA, force_tolerance=1e-6)
    start = physics.initial_state(0.0, 0.0, d.v_approach, 0.0, params)
    _, probe = physics.advance(start, 0.0, 2 * DELTA / d.v_approach, params)
    t_contact = probe[0].time
    assert probe[0].kind == "contact" and t_contact == pytest.approx(DELTA / d.v_approach, rel=1e-12)
    changes = [(t_contact + t, level) for t, level in zip((0.0, *d.switch_times), d.levels)]
    if d.levels[0] == 0.0:  # 1 step: no change at the contact
        changes = changes[1:]
    changes = [(t + delay, level) for (t, level), delay in zip(changes, delays, strict=True)]
    # the controller always outputs its newest level: one that arrives after a later one never applies
    changes = [(t, level) for i, (t, level) in enumerate(changes) if all(t < later for later, _ in changes[i + 1:])]
    state, now, Q = start, 0.0, 0.0
    for at, level in changes:
        state, _ = physics.advance(state, Q, at - now, params)
        now, Q = at, level
    state, _ = physics.advance(state, Q, stop - now, params)
    return state.impacts, physics.contact_force(state, params), state.min_contact_force


def model_trajectory(levels, switch_times, v_a, m, k, c, samples=4000):
    """(x2, x2') at the last level change and min Fc up to it: matrix exponential of x' = A x + b for each
    phase, sampled."""
    A = np.array([[0.0, 1.0], [-k / m, -c / m]])
    changes = [(0.0, 0.0)] + list(zip((0.0, *switch_times), levels))
    state, lowest = np.array([0.0, -v_a]), math.inf
    for (start, Q), (end, _) in zip(changes, changes[1:]):
        if end <= start:
            continue
        M = np.zeros((3, 3))
        M[:2, :2], M[1, 2] = A, -Q / m
        one_sample = expm(M * (end - start) / samples)
        point = np.array([*state, 1.0])
        for _ in range(samples):
            point = one_sample @ point
            lowest = min(lowest, -k * point[0] - c * point[1])
        state = (expm(M * (end - start)) @ np.array([*state, 1.0]))[:2]
    return state, lowest


def scenarios(uncertainty, changes, interior, seed=16):
    """Every vertex (box x delay cube), then ``interior`` random plants with random delays in [0, max_delay]."""
    ends = [(-w, w) if w else (0.0,) for w in (uncertainty.m, uncertainty.k, uncertainty.c)]
    delay_ends = (0.0, uncertainty.max_delay) if uncertainty.max_delay else (0.0,)
    out = []
    for e_m in ends[0]:
        for e_k in ends[1]:
            for e_c in ends[2]:
                for pattern in np.ndindex(*(len(delay_ends),) * changes):
                    out.append((e_m, e_k, e_c, tuple(delay_ends[i] for i in pattern)))
    rng = random.Random(seed)
    for _ in range(interior):
        out.append((rng.uniform(-uncertainty.m, uncertainty.m), rng.uniform(-uncertainty.k, uncertainty.k),
                    rng.uniform(-uncertainty.c, uncertainty.c),
                    tuple(rng.uniform(0.0, uncertainty.max_delay) for _ in range(changes))))
    return out


def changes_of(d):
    return len(d.levels) - (d.levels[0] == 0.0)


# --- zero bounds: the paper -----------------------------------------------------------------------------


@pytest.mark.parametrize("params", [PAPER, OTHER], ids=["paper", "other"])
@pytest.mark.parametrize("strategy", [1, 2, 3, 4])
def test_zero_bounds_give_the_papers_design(params, strategy):
    paper = design(strategy, **params)
    d = robust.robust_design(strategy, **params)
    assert (d.v_approach, d.switch_times, d.levels, d.feasible) == (paper.v_approach, paper.switch_times,
                                                                   paper.levels, paper.feasible)


def test_zero_bounds_print_table_1():
    printed = {1: 0.579, 2: 1.188, 3: 2.741}
    for strategy, v_a in printed.items():
        got = robust.robust_design(strategy, **PAPER).v_approach
        assert v_a in (round(got, 3), math.floor(got * 1000) / 1000)  # the paper truncates 0.57964 to 0.579
    assert robust.robust_design(4, **PAPER).v_approach == pytest.approx(3.5405, abs=1e-4)


# --- the target: +-5 % on m, k, c and 3 ms ----------------------------------------------------------------


@pytest.fixture(scope="module")
def target_designs():
    return {s: robust.robust_design(s, **PAPER, uncertainty=TARGET) for s in (1, 2, 3, 4)}


def test_four_steps_reaches_the_target_speed(target_designs):
    d = target_designs[4]
    assert d.feasible, d.reason
    assert d.v_approach >= 3.2
    assert d.v_approach > target_designs[3].v_approach * 1.17  # 17 % faster than the robust 3 steps
    assert abs(d.margin) <= 1e-6  # the worst case grazes: a faster approach would not keep contact


@pytest.mark.parametrize("strategy", [1, 2, 3, 4])
def test_the_design_ends_at_rest_on_the_model(target_designs, strategy):
    d = target_designs[strategy]
    m, k, c, Fd = (PAPER[n] for n in ("m", "k", "c", "Fd"))
    (x, v), lowest = model_trajectory(d.levels, d.switch_times, d.v_approach, m, k, c, samples=400)
    assert x == pytest.approx(-Fd / k, abs=1e-9) and v == pytest.approx(0.0, abs=1e-8)
    assert lowest > 0.0


@pytest.mark.parametrize("strategy", [1, 2, 3, 4])
def test_sweep_on_the_plant_physics_touches_once_and_settles_at_fd(target_designs, strategy):
    """Every vertex and 1 000 interior scenarios: one impact, |Fc - Fd| <= 1 % of Fd at 5 s, and nothing
    below the worst-case minimum force the design reports (its worst-case search missed nothing)."""
    d = target_designs[strategy]
    assert d.feasible, d.reason
    worst_seen = math.inf
    swept = scenarios(TARGET, changes_of(d), interior=1000)
    assert len(swept) == 8 * 2 ** changes_of(d) + 1000
    for e_m, e_k, e_c, delays in swept:
        impacts, fc_end, lowest = plant_run(d, PAPER, e_m, e_k, e_c, delays)
        assert impacts == 1, (e_m, e_k, e_c, delays, lowest)
        assert abs(fc_end - PAPER["Fd"]) <= 0.01 * PAPER["Fd"], (e_m, e_k, e_c, delays, fc_end)
        worst_seen = min(worst_seen, lowest)
    assert worst_seen >= d.margin - 1e-9
    assert worst_seen == pytest.approx(d.margin, abs=1e-6)  # the reported worst is a vertex, seen here too


def test_every_faster_approach_up_to_the_papers_bounces_somewhere(target_designs):
    """Bisection assumes the worst case only worsens with v_a: scanned here on the plant's physics, every
    faster schedule of the family up to the paper's v_a bounces for some vertex scenario."""
    d = target_designs[4]
    vertices = scenarios(TARGET, 4, interior=0)
    for v_a in np.linspace(d.v_approach, design(4, **PAPER).v_approach, 9)[1:]:
        times = robust.family_schedule(4, v_a, **PAPER)
        faster = robust.RobustDesign(4, v_a, times, d.levels, True, None, math.nan, None, TARGET)
        assert max(plant_run(faster, PAPER, *s, stop=1.5)[0] for s in vertices) >= 2, v_a


LIGHT = {"m": 2.5, "k": 400.0, "c": 3.0, "Fd": 2.0, "Qm": 15.0}
CASES = {  # other plants, other bounds: (model, bounds, strategies that must have a robust design)
    # zeta = 0.047, Fd/Qm = 0.13: +-5 % leaves the 3-step design at 40 % of the paper's and no 4-step one
    "light-damping-5%": (LIGHT, (0.05, 0.05, 0.05, 0.002), (1, 2, 3)),
    "light-damping-1%": (LIGHT, (0.01, 0.01, 0.01, 0.001), (1, 2, 3, 4)),
    "zeta-0.3": ({"m": 1.0, "k": 100.0, "c": 6.0, "Fd": 5.0, "Qm": 10.0}, (0.03, 0.08, 0.1, 0.004), (1, 2, 3, 4)),
    "zeta-0.55": ({"m": 1.0, "k": 100.0, "c": 11.0, "Fd": 5.0, "Qm": 10.0}, (0.05, 0.0, 0.0, 0.001), (1, 2, 3)),
    # zeta = 0.19, Fd/Qm = 0.055: the worst delay of the 3-step design's last change lies inside [0, Lambda]
    "interior-worst": ({"m": 6.0, "k": 1400.0, "c": 34.0, "Fd": 3.6, "Qm": 65.0}, (0.07, 0.0, 0.08, 0.0023), (1, 2, 3)),
}


@pytest.mark.parametrize("case", CASES)
def test_other_plants_and_bounds_on_the_plant_physics(case):
    """Also where the paper's 3-step design lifts off (zeta = 0.55: the robust family goes slower) and the
    4-step one does not exist; 300 interior scenarios each."""
    model, bounds, feasible = CASES[case]
    uncertainty = robust.Uncertainty(*bounds)
    for strategy in (1, 2, 3, 4):
        d = robust.robust_design(strategy, **model, uncertainty=uncertainty)
        assert d.feasible == (strategy in feasible), (strategy, d.reason)
        if not d.feasible:
            continue
        if case == "interior-worst" and strategy == 3:
            assert 0.1 * uncertainty.max_delay < d.worst.delays[2] < 0.99 * uncertainty.max_delay
        for e_m, e_k, e_c, delays in scenarios(uncertainty, changes_of(d), interior=300, seed=strategy):
            impacts, fc_end, lowest = plant_run(d, model, e_m, e_k, e_c, delays, stop=8.0)
            assert impacts == 1, (strategy, e_m, e_k, e_c, delays, lowest)
            assert lowest >= d.margin - 1e-9
            assert abs(fc_end - model["Fd"]) <= 0.01 * model["Fd"], (strategy, fc_end)


def test_a_faster_approach_bounces_in_the_reported_worst_case(target_designs):
    d = target_designs[4]
    faster = 1.002 * d.v_approach
    times = robust.family_schedule(4, faster, **PAPER)
    quicker = robust.RobustDesign(4, faster, times, d.levels, True, None, math.nan, None, TARGET)
    w = d.worst
    impacts, _, _ = plant_run(quicker, PAPER, w.e_m, w.e_k, w.e_c, w.delays)
    assert impacts >= 2
    assert plant_run(d, PAPER, w.e_m, w.e_k, w.e_c, w.delays)[0] == 1


def test_the_papers_four_steps_bounces_in_the_box():
    paper = design(4, **PAPER)
    results = [plant_run(paper, PAPER, *s)[0] for s in scenarios(TARGET, 4, interior=0)]
    assert max(results) >= 2 and results.count(1) < len(results)


@pytest.mark.parametrize("strategy", [1, 2, 3])
def test_where_the_papers_schedule_holds_it_is_the_robust_one(target_designs, strategy):
    paper = design(strategy, **PAPER)
    d = target_designs[strategy]
    assert (d.v_approach, d.switch_times) == (paper.v_approach, paper.switch_times)
    assert d.margin > 1.0


def test_three_steps_keeps_one_impact_across_ten_percent():
    d = robust.robust_design(3, **PAPER, uncertainty=robust.Uncertainty(0.1, 0.1, 0.1, 0.0))
    assert d.feasible and d.v_approach == design(3, **PAPER).v_approach
    assert d.margin > 1.0


# --- bounds and their errors --------------------------------------------------------------------------------


@pytest.mark.parametrize(("bounds", "named"), [
    ({"m": -0.1}, "m"), ({"k": 1.0}, "k"), ({"c": math.nan}, "c"), ({"max_delay": -1e-3}, "max_delay"),
])
def test_bad_bounds_are_named(bounds, named):
    with pytest.raises(ValueError, match=named):
        robust.robust_design(4, **PAPER, uncertainty=robust.Uncertainty(**bounds))


def test_a_box_reaching_overdamped_plants_is_reported():
    d = robust.robust_design(2, **dict(PAPER, c=19.0), uncertainty=robust.Uncertainty(m=0.1, k=0.1, c=0.1))
    assert not d.feasible and "zeta" in d.reason


# --- in the controller FMU ---------------------------------------------------------------------------------------


def test_the_controller_fmu_designs_for_its_bounds(built_fmus, capsys):
    bounds = {"uncertainty_m": 0.05, "uncertainty_k": 0.05, "uncertainty_c": 0.05, "max_delay": 0.003}
    runner = SlaveRunner(built_fmus["BangBangController"], {"strategy": 4, **bounds})
    try:
        started = time.perf_counter()
        runner.finish_initialization()
        seconds = time.perf_counter() - started
        expected = robust.robust_design(4, **PAPER, uncertainty=TARGET)
        assert runner.get("v_approach") == expected.v_approach
        assert [runner.get(n) for n in ("t1", "t2", "t3")] == list(expected.switch_times)
    finally:
        runner.close()
    with capsys.disabled():
        print(f"\ncontroller FMU: robust 4-step design at initialization in {seconds:.2f} s")


def test_the_controller_fmu_rejects_a_bad_bound(built_fmus):
    runner = SlaveRunner(built_fmus["BangBangController"], {"strategy": 4, "uncertainty_k": 1.5})
    try:
        with pytest.raises(Exception):  # noqa: B017, PT011 - PythonFMU turns it into fmi2Fatal
            runner.finish_initialization()
        assert any("uncertainty of k" in m.message and "1.5" in m.message for m in runner.log.problems())
    finally:
        runner.close()


# --- the command line ---------------------------------------------------------------------------------------


def run_design(*arguments):
    return subprocess.run([sys.executable, "-m", "harness", "design", *arguments], cwd=REPO, capture_output=True,
                          text=True, timeout=120)


def test_cli_robust_table_and_json():
    bounds = ("--uncertainty", "m=0.05,k=0.05,c=0.05", "--max-delay", "0.003")
    table = run_design(*bounds)
    assert table.returncode == 0, table.stderr
    assert "Robust designs" in table.stdout and "3.26984" in table.stdout and "3.54050" in table.stdout
    rows = json.loads(run_design(*bounds, "--json").stdout)
    assert [row["strategy"] for row in rows] == [1, 2, 3, 4]
    readme = (REPO / "README.md").read_text()
    assert f"$ python -m harness design {' '.join(bounds)}\n{table.stdout}```" in readme  # README shows it as is
    four = rows[3]
    assert four["tc"] == pytest.approx(0.41660, abs=5e-6)
    assert four["robust"]["v_approach"] >= 3.2 and four["robust"]["feasible"] is True
    assert four["robust"]["paper_margin"] < -1.0  # the paper's 4 steps lifts off within these bounds
    assert four["robust"]["worst_case"]["delays"][0] == 0.003  # the worst braking comes late
    assert all(row["robust"]["margin"] >= 0.0 for row in rows)


@pytest.mark.parametrize(("arguments", "named"), [
    (("--uncertainty", "m=0.05,q=0.1"), "'q=0.1'"), (("--uncertainty", "k=1.5"), "k=1.5"),
    (("--uncertainty", "c=abc"), "'abc'"), (("--max-delay", "-1"), "--max-delay -1"),
])
def test_cli_bad_bounds_exit_2(arguments, named):
    result = run_design(*arguments)
    assert result.returncode == 2 and named in result.stderr and not result.stdout


def test_cli_overdamped_says_why_once_and_fails():
    result = run_design("--start-values", "c", "25")
    assert result.returncode == 1
    assert result.stderr.count("not underdamped") == 1 and "1.25" in result.stderr and not result.stdout


def test_cli_frontier_is_drawn(tmp_path):
    picture = tmp_path / "frontier.png"
    result = run_design("--uncertainty", "m=0.05,k=0.05,c=0.05", "--max-delay", "0.003", "--frontier", str(picture))
    assert result.returncode == 0, result.stderr
    assert picture.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_simulate_overdamped_says_why_once(built_fmus, tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", "harness", "simulate", "--plant-fmu", str(built_fmus["ContactPlant"]),
         "--controller-fmu", str(built_fmus["BangBangController"]), "--start-values", "controller.c", "25",
         "--output", str(tmp_path / "out.csv")], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert result.returncode != 0
    assert result.stderr.count("not underdamped") == 1 and "1.25" in result.stderr
    assert "PyObject_CallMethod" not in result.stderr and "controller: controller:" not in result.stderr

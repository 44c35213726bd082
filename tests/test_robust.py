"""The robust design (fmu_src/controller/bangbang_robust.py) against computations that share no code with it.

* The sweep runs every scenario on the plant FMU's own exact physics (``contact_plant_physics.advance``): the
  block approaches from delta = 0.1 m at the designed v_a, the force levels change at t_contact + t_i + d_i
  (written here), and the plant's own contact logic (lift-off below -force_tolerance, impact counter) and its
  exact running minimum of Fc decide.  Scenarios: every vertex of the box with every vertex of the delay cube,
  and 1 000 interior plants with random delays up to max_delay.
* The model trajectory is checked with a matrix exponential of the contact equation (scipy), sampled densely.
"""

from __future__ import annotations

import itertools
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
from scipy.optimize import minimize_scalar

from harness import reference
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


def plant_run(d, model, e_m, e_k, e_c, delays, stop=STOP, force_tolerance=1e-6):
    """(impacts, Fc at ``stop``, smallest Fc since the last onset) of the true plant on its own physics.  With a
    huge ``force_tolerance`` the plant never lets go: the smallest force is then that of the bumper held on the
    wall (negative where a real plant would lift off), which the design's margin and reasons report."""
    params = physics.PlantParameters(m=model["m"] * (1 + e_m), k=model["k"] * (1 + e_k), c=model["c"] * (1 + e_c),
                                     delta=DELTA, force_tolerance=force_tolerance)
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


ZETA_055 = {"m": 1.0, "k": 100.0, "c": 11.0, "Fd": 5.0, "Qm": 10.0}  # the paper's 3 steps lifts off, no 4 steps


@pytest.mark.parametrize("params", [PAPER, OTHER, ZETA_055], ids=["paper", "other", "zeta-0.55"])
@pytest.mark.parametrize("strategy", [1, 2, 3, 4])
def test_zero_bounds_give_the_papers_design(params, strategy):
    """Also where the paper's design is refused: with no bounds there is no slower family member to fall back on."""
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


# --- what a user can check by hand: the fastest, its worst case, its margin, its reasons --------------------

HELD = 1e9  # a force tolerance no dip reaches: the plant holds the bumper on the wall (see plant_run)


def at_speed(d, model, v_a, uncertainty):
    """The schedule the design's family gives for ``v_a``, as a design to run on the plant."""
    times = robust.family_schedule(d.strategy, v_a, **model)
    return robust.RobustDesign(d.strategy, v_a, times, d.levels, True, None, math.nan, None, uncertainty)


def held_minimum(d, model, scenario):
    """The smallest contact force of ``d`` in ``scenario`` with the bumper held on the wall (plant physics)."""
    return plant_run(d, model, scenario.e_m, scenario.e_k, scenario.e_c, scenario.delays, stop=1.5,
                     force_tolerance=HELD)[2]


def in_the_box(scenario, uncertainty):
    return (abs(scenario.e_m) <= uncertainty.m and abs(scenario.e_k) <= uncertainty.k
            and abs(scenario.e_c) <= uncertainty.c and all(0.0 <= d <= uncertainty.max_delay for d in scenario.delays))


@pytest.mark.parametrize("bound", ["m", "k", "c", "max_delay"])
def test_each_bound_alone_slows_the_four_steps_down_to_a_graze(bound):
    """The paper's 4 steps grazes (Fc touches 0): any one bound alone makes it lift off, and the robust design
    is slower; its worst case varies that bound only; 1e-9 faster dips below zero there (the fastest)."""
    uncertainty = robust.Uncertainty(**{bound: 0.003 if bound == "max_delay" else 0.05})
    d = robust.robust_design(4, **PAPER, uncertainty=uncertainty)
    assert d.feasible, d.reason
    assert 3.2 < d.v_approach < 0.995 * design(4, **PAPER).v_approach
    assert 0.0 <= d.margin < 1e-8
    w = d.worst
    assert in_the_box(w, uncertainty) and w != robust.Scenario(0.0, 0.0, 0.0, (0.0,) * 4)
    assert [e for e, name in zip((w.e_m, w.e_k, w.e_c), "mkc") if name != bound] == [0.0] * (2 + (bound == "max_delay"))
    if bound != "max_delay":
        assert w.delays == (0.0,) * 4
    assert held_minimum(d, PAPER, w) == pytest.approx(d.margin, abs=1e-12)
    assert held_minimum(at_speed(d, PAPER, d.v_approach * (1 + 1e-9), uncertainty), PAPER, w) < -1e-9
    for e_m, e_k, e_c, delays in scenarios(uncertainty, 4, interior=20):
        impacts, _, lowest = plant_run(d, PAPER, e_m, e_k, e_c, delays, stop=1.5)
        assert impacts == 1 and lowest >= d.margin - 1e-9, (e_m, e_k, e_c, delays)


def test_the_target_four_steps_is_the_fastest_to_one_part_in_a_billion(target_designs):
    d = target_designs[4]
    assert held_minimum(d, PAPER, d.worst) == pytest.approx(d.margin, abs=1e-12)
    assert 0.0 <= d.margin < 1e-8
    assert held_minimum(at_speed(d, PAPER, d.v_approach * (1 + 1e-9), TARGET), PAPER, d.worst) < -1e-9


MARGIN_CASES = {  # model, bounds, strategy
    "paper-1": (PAPER, TARGET, 1), "paper-2": (PAPER, TARGET, 2), "paper-3": (PAPER, TARGET, 3),
    "other-2": (OTHER, TARGET, 2), "other-3": (OTHER, TARGET, 3),
    "paper-2-delays": (PAPER, robust.Uncertainty(max_delay=0.02), 2),
    "paper-3-mass": (PAPER, robust.Uncertainty(m=0.2), 3),
    "paper-2-lifts-off": (PAPER, robust.Uncertainty(0.3, 0.3, 0.3, 0.01), 2),
}


@pytest.mark.parametrize("case", MARGIN_CASES)
def test_the_margin_is_the_smallest_held_force_over_every_vertex(case):
    """The margin and the worst case reported are the smallest contact force over every vertex of the box and
    of the delay cube (brute force on the plant's physics, bumper held on the wall) and where it is reached."""
    model, uncertainty, strategy = MARGIN_CASES[case]
    d = robust.robust_design(strategy, **model, uncertainty=uncertainty)
    forces = {}
    for e_m, e_k, e_c, delays in scenarios(uncertainty, changes_of(d), interior=0):
        scenario = robust.Scenario(e_m, e_k, e_c, delays)
        forces[scenario] = held_minimum(d, model, scenario)
    lowest = min(forces.values())
    assert d.margin == pytest.approx(lowest, abs=1e-9)
    assert in_the_box(d.worst, uncertainty)
    assert held_minimum(d, model, d.worst) == pytest.approx(lowest, abs=1e-9)


def test_a_schedule_that_lifts_off_names_the_plant_and_the_delays():
    """The paper's 2 steps with +-30 % and 10 ms: refused, naming the plant (0.7 m, 1.3 k, 1.3 c) and the delays
    (the push 10 ms late) where the force goes lowest; that plant bounces there on its own physics."""
    uncertainty = robust.Uncertainty(0.3, 0.3, 0.3, 0.01)
    d = robust.robust_design(2, **PAPER, uncertainty=uncertainty)
    paper = design(2, **PAPER)
    assert not d.feasible and (d.v_approach, d.switch_times) == (paper.v_approach, paper.switch_times)
    assert d.worst == robust.Scenario(-0.3, 0.3, 0.3, (0.0, 0.01))
    assert d.reason == (f"at v_a = 1.18818 m/s the 2-step schedule lifts off (Fc down to {d.margin:.6g} N) for the "
                        "plant m, k, c x (0.7, 1.3, 1.3) with the force changes late by (0, 0.01) s")
    assert d.margin == pytest.approx(held_minimum(d, PAPER, d.worst), abs=1e-9) and d.margin < -0.5
    assert plant_run(d, PAPER, -0.3, 0.3, 0.3, (0.0, 0.01))[0] >= 2


@pytest.mark.parametrize(("strategy", "slowest"), [(3, 2), (4, 3)])
def test_a_family_whose_slowest_schedule_lifts_off_is_refused(strategy, slowest):
    """With +-30 % and 10 ms even the slowest schedule of the 3-step family (the paper's 2-step v_a) and of
    the 4-step one (the paper's 3-step v_a) lifts off: no design, the reason names that speed and the plant."""
    uncertainty = robust.Uncertainty(0.3, 0.3, 0.3, 0.01)
    d = robust.robust_design(strategy, **PAPER, uncertainty=uncertainty)
    v_slowest = design(slowest, **PAPER).v_approach
    assert not d.feasible and math.isnan(d.v_approach) and d.switch_times == ()
    w = d.worst
    assert d.reason == (f"even the slowest schedule of the family (v_a = {v_slowest:.6g} m/s) loses contact: at v_a "
                        f"= {v_slowest:.6g} m/s the {strategy}-step schedule lifts off (Fc down to {d.margin:.6g} N) "
                        f"for the plant m, k, c x ({1 + w.e_m:.4g}, {1 + w.e_k:.4g}, {1 + w.e_c:.4g}) with the force "
                        f"changes late by ({', '.join(f'{x:.4g}' for x in w.delays)}) s")
    assert in_the_box(w, uncertainty) and {abs(w.e_m), abs(w.e_k), abs(w.e_c)} == {0.3}
    slowest_schedule = at_speed(d, PAPER, v_slowest, uncertainty)
    assert held_minimum(slowest_schedule, PAPER, w) == pytest.approx(d.margin, abs=1e-9) and d.margin < -0.5


def test_the_papers_one_step_that_lifts_off_names_the_plant_and_the_delay():
    """1 step has no family to slow down: with +-50 % and 50 ms the paper's schedule is refused, naming the light,
    stiff, lightly damped plant with Fd 50 ms late, where the held force goes lowest; that plant bounces."""
    uncertainty = robust.Uncertainty(0.5, 0.5, 0.5, 0.05)
    d = robust.robust_design(1, **PAPER, uncertainty=uncertainty)
    paper = design(1, **PAPER)
    assert not d.feasible and (d.v_approach, d.switch_times) == (paper.v_approach, paper.switch_times)
    assert d.worst == robust.Scenario(-0.5, 0.5, -0.5, (0.05,))
    assert d.reason == (f"at v_a = 0.579643 m/s the 1-step schedule lifts off (Fc down to {d.margin:.6g} N) for the "
                        "plant m, k, c x (0.5, 1.5, 0.5) with the force changes late by (0.05) s")
    assert d.margin == pytest.approx(held_minimum(d, PAPER, d.worst), abs=1e-9) and d.margin < -1.0
    assert plant_run(d, PAPER, -0.5, 0.5, -0.5, (0.05,))[0] >= 2


@pytest.mark.parametrize("strategy", [1, 2, 3, 4])
def test_zero_bounds_report_the_papers_minimum_contact_force(strategy):
    """With no uncertainty the box is the model itself: the margin is the smallest contact force of the paper's
    schedule on it (plant physics, bumper held), reached in the model's scenario; the 4 steps grazes (0 N)."""
    d = robust.robust_design(strategy, **PAPER)
    model_scenario = robust.Scenario(0.0, 0.0, 0.0, (0.0,) * changes_of(d))
    assert d.worst == model_scenario
    assert d.margin == pytest.approx(held_minimum(d, PAPER, model_scenario), abs=1e-9)
    assert (abs(d.margin) < 1e-9) if strategy == 4 else (d.margin > 1.0)


def test_an_interior_worst_delay_is_found_to_the_bottom_of_its_dip():
    """Where the worst delay of the 3-step design's last change lies inside [0, Lambda] (CASES["interior-worst"]),
    the force has a sharp dip in that delay: an independent search (every vertex of the other coordinates, a
    grid of the delay, then scipy's bounded minimisation around its lowest point, on the plant's physics) finds
    nothing below the design's margin, which is >= 0 (one impact there), and 1e-6 faster dips below zero.
    (The golden-section search once stopped after 10 steps, 5e-7 s off a dip of 900 N/s: margin +1.7e-4 N
    reported where the plant reaches -2.6e-4 N and bounces.)"""
    model, bounds, _ = CASES["interior-worst"]
    uncertainty = robust.Uncertainty(*bounds)
    d = robust.robust_design(3, **model, uncertainty=uncertainty)
    assert d.feasible, d.reason
    assert 0.1 * uncertainty.max_delay < d.worst.delays[2] < 0.99 * uncertainty.max_delay

    def lowest(schedule):
        found = []
        for e_m, e_c, d1, d2 in itertools.product((-bounds[0], bounds[0]), (-bounds[2], bounds[2]),
                                                  (0.0, bounds[3]), (0.0, bounds[3])):
            def force(last, e_m=e_m, e_c=e_c, d1=d1, d2=d2):
                return held_minimum(schedule, model, robust.Scenario(e_m, 0.0, e_c, (d1, d2, last)))

            grid = np.linspace(0.0, bounds[3], 41)
            i = int(np.argmin([force(x) for x in grid]))
            best = minimize_scalar(force, bounds=(grid[max(i - 1, 0)], grid[min(i + 1, 40)]), method="bounded",
                                   options={"xatol": 1e-13})
            found.append((min(best.fun, force(grid[i])), robust.Scenario(e_m, 0.0, e_c, (d1, d2, best.x))))
        return min(found, key=lambda item: item[0])

    force, where = lowest(d)
    assert force >= d.margin - 1e-9 and d.margin >= 0.0
    assert force == pytest.approx(d.margin, abs=1e-6)
    assert plant_run(d, model, where.e_m, where.e_k, where.e_c, where.delays, stop=8.0)[0] == 1
    assert lowest(at_speed(d, model, d.v_approach * (1 + 1e-6), uncertainty))[0] < -1e-9


def test_switch_times_by_name(target_designs):
    one, three, four = target_designs[1], target_designs[3], target_designs[4]
    assert (one.t1, one.t2, one.t3) == (one.switch_times[0], None, None)
    assert (three.t1, three.t2, three.t3) == (*three.switch_times, None)
    assert (four.t1, four.t2, four.t3) == four.switch_times and len(set(four.switch_times)) == 3


def test_a_paper_design_that_does_not_exist_keeps_its_reason():
    """zeta = 0.55: the paper's 4-step design does not exist; with bounds the robust one gives the same reason."""
    model = {"m": 1.0, "k": 100.0, "c": 11.0, "Fd": 5.0, "Qm": 10.0}
    paper = design(4, **model)
    d = robust.robust_design(4, **model, uncertainty=robust.Uncertainty(0.05, 0.0, 0.0, 0.001))
    assert not paper.feasible and not d.feasible
    assert d.reason == paper.reason and math.isnan(d.v_approach) and d.worst is None


# --- the schedule families: the paper's designs at their ends, at rest at x2d in between ----------------------

FAMILY_MODELS = {"paper": PAPER, "other": OTHER, "zeta-0.3": {"m": 1.0, "k": 100.0, "c": 6.0, "Fd": 5.0, "Qm": 10.0},
                 "Fd-near-Qm": dict(PAPER, Fd=8.0)}  # the last: v3 < 2 v2


@pytest.mark.parametrize("name", FAMILY_MODELS)
def test_the_families_run_between_the_papers_designs(name):
    """The 3-step family runs from the paper's 2 steps (a +Qm phase of zero length) to its 3 steps, the 4-step
    family from the paper's 3 steps (a -Qm phase of zero length) through its 4 steps and beyond; the paper's
    designs here are those of the independent reference (harness/reference.py)."""
    model = FAMILY_MODELS[name]
    two, three, four = (reference.design_strategy(s, **model) for s in (2, 3, 4))
    v2, v3 = two.v_approach, three.v_approach
    # near v2 the +Qm phase grows as the square root of v_a - v2: 1e-12 above it, 1e-6 of t1
    assert robust.family_schedule(3, v2 * (1 + 1e-12), **model) == pytest.approx((two.t1, two.t1), rel=1e-5)
    assert robust.family_schedule(3, v3, **model) == pytest.approx(three.switch_times, rel=1e-9)
    assert robust.family_schedule(4, v3, **model) == pytest.approx((three.t1, three.t2, three.t2), rel=1e-9)
    assert robust.family_schedule(4, four.v_approach, **model) == pytest.approx(four.switch_times, rel=1e-9)
    for strategy, v_a in ((3, v2 * (1 - 1e-8)), (3, v3 * (1 + 1e-8)), (4, v3 * (1 - 1e-8)), (3, 0.5 * v2)):
        assert robust.family_schedule(strategy, v_a, **model) is None, (strategy, v_a)


@pytest.mark.parametrize("name", FAMILY_MODELS)
def test_every_schedule_of_the_families_ends_at_rest_at_x2d(name):
    """Between the ends, on the model (matrix exponential): every 3-step schedule stops at x2d at its last
    switch, every 4-step one too, its braking ending where x2' = 0 (the paper's t1)."""
    model = FAMILY_MODELS[name]
    m, k, c, Fd, Qm = (model[n] for n in ("m", "k", "c", "Fd", "Qm"))
    v2, v3 = (reference.design_strategy(s, **model).v_approach for s in (2, 3))
    for strategy, v_a in [(3, v) for v in np.linspace(v2, v3, 6)[1:-1]] + [(4, v3 * f) for f in (1.0001, 1.01, 1.3, 2)]:
        times = robust.family_schedule(strategy, v_a, **model)
        levels = (-Qm, Qm, Fd) if strategy == 3 else (-Qm, Qm, -Qm, Fd)
        assert 0.0 < times[0] < times[1] <= times[-1], (strategy, v_a, times)
        (x, v), _ = model_trajectory(levels, times, v_a, m, k, c, samples=2)
        assert x == pytest.approx(-Fd / k, abs=1e-12) and v == pytest.approx(0.0, abs=1e-11), (strategy, v_a)
        if strategy == 4:
            (_, v_turn), _ = model_trajectory(levels[:2], times[:1], v_a, m, k, c, samples=2)
            assert v_turn == pytest.approx(0.0, abs=1e-11), v_a


def test_only_the_three_and_four_step_schedules_have_a_family():
    for strategy in (1, 2, 5):
        with pytest.raises(ValueError, match=f"only the 3- and 4-step schedules have a free approach velocity, got "
                                             f"strategy={strategy}"):
            robust.family_schedule(strategy, 2.0, **PAPER)


# --- bounds and their errors --------------------------------------------------------------------------------


@pytest.mark.parametrize(("bounds", "named"), [
    ({"m": -0.1}, "m"), ({"k": 1.0}, "k"), ({"c": math.nan}, "c"), ({"max_delay": -1e-3}, "max_delay"),
])
def test_bad_bounds_are_named(bounds, named):
    with pytest.raises(ValueError, match=named):
        robust.robust_design(4, **PAPER, uncertainty=robust.Uncertainty(**bounds))


def test_a_box_reaching_overdamped_plants_is_reported():
    d = robust.robust_design(2, **dict(PAPER, c=19.0), uncertainty=robust.Uncertainty(m=0.1, k=0.1, c=0.1))
    zeta = 19.0 * 1.1 / (2.0 * math.sqrt(0.9 * 100.0 * 0.9 * 1.0))  # the lightest, softest, most damped plant
    assert not d.feasible and math.isnan(d.v_approach) and d.switch_times == ()
    assert d.reason == (f"the box reaches plants that are not underdamped (zeta up to {zeta:.6g} >= 1), outside the "
                        "scope of these designs (0 <= zeta < 1)")
    assert f"{zeta:.6g}" == "1.16111"


@pytest.mark.parametrize(("c", "bounds", "refused"), [
    (16.0, {"c": 0.25}, True), (18.0, {"m": 0.19}, True), (18.0, {"k": 0.19}, True),  # zeta = 1 exactly
    (15.9, {"c": 0.25}, False), (17.9, {"m": 0.19}, False), (17.9, {"k": 0.19}, False),  # zeta = 0.994, 0.994
])
def test_a_box_whose_most_damped_plant_is_critically_damped_is_refused(c, bounds, refused):
    d = robust.robust_design(1, **dict(PAPER, c=c), uncertainty=robust.Uncertainty(**bounds))
    assert d.feasible == (not refused), d.reason
    assert ("zeta up to 1 >= 1" in d.reason) if refused else d.reason is None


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

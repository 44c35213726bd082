"""The offline bang-bang design against an independent reference written here.

The reference trajectory is the paper's own closed forms -- eq. (11) for the free phase, (17) for
braking from contact, (19) for the +Qm phase from rest, (21) for braking from any state -- coded
directly, plus ``solve_ivp`` as a second, numerical check.  Nothing of the module's propagator is used.
"""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from harness.design import (
    bangbang_design,
    design,
    design_table,
    largest_contact_keeping_velocity,
    three_level_schedule,
)

REPO = Path(__file__).resolve().parent.parent
PAPER = {"m": 1.0, "k": 100.0, "c": 2.0, "Fd": 5.0, "Qm": 10.0}
OTHER_SETS = [
    {"m": 2.5, "k": 400.0, "c": 3.0, "Fd": 2.0, "Qm": 15.0},
    {"m": 0.3, "k": 3.0e4, "c": 12.0, "Fd": 40.0, "Qm": 55.0},
    {"m": 7.0, "k": 50.0, "c": 0.5, "Fd": 0.2, "Qm": 30.0},
    {"m": 1.0, "k": 100.0, "c": 6.0, "Fd": 9.0, "Qm": 10.0},
]
LIFT_OFF = {"m": 1.0, "k": 100.0, "c": 11.0, "Fd": 5.0, "Qm": 10.0}  # zeta = 0.55


# ---- independent reference: the paper's closed forms ------------------------------------------------


class Paper:
    """Constants of eq. (12) (with zeta = c / (2 m wn), NOTES.md) and the paper's solutions."""

    def __init__(self, m, k, c, Fd, Qm):
        self.m, self.k, self.c, self.Fd, self.Qm = m, k, c, Fd, Qm
        self.wn = math.sqrt(k / m)
        self.zeta = c / (2 * m * self.wn)
        self.s = self.zeta * self.wn
        self.wd = self.wn * math.sqrt(1 - self.zeta**2)
        self.f0 = Qm / k
        self.x2d = -Fd / k

    def _form(self, offset, cos_coef, sin_coef, tau):
        """x = offset + e^(-s tau) (A cos + B sin) and its derivative, differentiated by hand."""
        s, wd = self.s, self.wd
        e, co, si = math.exp(-s * tau), math.cos(wd * tau), math.sin(wd * tau)
        x = offset + e * (cos_coef * co + sin_coef * si)
        xdot = e * ((sin_coef * wd - s * cos_coef) * co - (cos_coef * wd + s * sin_coef) * si)
        return x, xdot

    def eq11(self, va, t):  # Q = 0 from contact
        return self._form(0.0, 0.0, -va / self.wd, t)

    def eq17(self, va, t):  # Q = -Qm from contact
        f0 = self.f0
        return self._form(f0, -f0, -(va + self.s * f0) / self.wd, t)

    def eq18(self, va):
        s, wd, f0 = self.s, self.wd, self.f0
        return math.atan2(wd * va, wd**2 * f0 + s * (s * f0 + va)) / wd

    def eq19(self, x21, tau):  # Q = +Qm from rest at x21
        f0 = self.f0
        return self._form(-f0, x21 + f0, (x21 + f0) * self.s / self.wd, tau)

    def eq21(self, x22, v22, tau):  # Q = -Qm from (x22, v22)
        f0 = self.f0
        A = x22 - f0
        return self._form(f0, A, A * self.s / self.wd + v22 / self.wd, tau)

    def contact_force(self, x, xdot):
        return -self.k * x - self.c * xdot

    def force_rate(self, x, xdot, Q):
        xddot = (-Q - self.c * xdot - self.k * x) / self.m
        return -self.k * xdot - self.c * xddot


def eq14(m, k, c, Fd):
    wn = math.sqrt(k / m)
    zeta = c / (2 * m * wn)
    angle = math.atan(math.sqrt(1 - zeta**2) / zeta) if zeta > 0 else math.pi / 2
    t1 = angle / (wn * math.sqrt(1 - zeta**2))  # eq. (13)
    return Fd / k * wn * math.exp(zeta / math.sqrt(1 - zeta**2) * angle), t1


def reference_two_steps(p: Paper):
    """v_a, t1 of eqs. (17)-(18) with x2(t1) = x2d, solved here by bisection on v_a."""

    def depth_error(va):
        return p.eq17(va, p.eq18(va))[0] - p.x2d

    upper = 1.0
    while depth_error(upper) > 0:
        upper *= 2
    va = brentq(depth_error, 1e-12, upper, xtol=1e-15, rtol=1e-15)
    return va, p.eq18(va)


def solve_ivp_trajectory(levels, switch_times, va, m, k, c, dense=400):
    """Numerical trajectory: end state at the last switch and the smallest sampled Fc up to it."""
    state, lowest = np.array([0.0, -va]), math.inf
    for Q, start, end in zip(levels, (0.0, *switch_times), switch_times):
        if end == start:
            continue
        sol = solve_ivp(
            lambda _t, y, Q=Q: [y[1], (-Q - c * y[1] - k * y[0]) / m],
            (start, end),
            state,
            method="DOP853",
            rtol=1e-12,
            atol=1e-14,
            dense_output=True,
        )
        samples = sol.sol(np.linspace(start, end, dense))
        lowest = min(lowest, float(np.min(-k * samples[0] - c * samples[1])))
        state = sol.y[:, -1]
    return state, lowest


def assert_close(actual, expected, scale, rtol=1e-9, what=""):
    assert abs(actual - expected) <= rtol * scale, f"{what}: {actual!r} != {expected!r}"


def check_residuals(params, d):
    """The paper's conditions for design ``d``, evaluated on the closed forms of this file."""
    p = Paper(**params)
    va, x_scale, v_scale, f_scale = d.v_approach, max(p.f0, -p.x2d), d.v_approach, p.Qm
    if d.strategy == 1:
        expected_va, expected_t1 = eq14(p.m, p.k, p.c, p.Fd)
        assert_close(va, expected_va, expected_va, what="eq. (14) v_a")
        assert_close(d.t1, expected_t1, expected_t1, what="eq. (13) t1")
        x, xdot = p.eq11(va, d.t1)
    elif d.strategy == 2:
        expected_va, expected_t1 = reference_two_steps(p)
        assert_close(va, expected_va, expected_va, what="2-step v_a")
        assert_close(d.t1, expected_t1, expected_t1, what="eq. (18) t1")
        x, xdot = p.eq17(va, d.t1)
    else:
        assert_close(d.t1, p.eq18(va), d.t1, what="eq. (18) t1")
        x1, v1 = p.eq17(va, d.t1)
        assert abs(v1) <= 1e-9 * v_scale
        if d.strategy == 3:
            assert_close(d.t2, d.t1 + math.pi / p.wd, d.t2, what="t2 = t1 + pi/wd")
            x, xdot = p.eq19(x1, d.t2 - d.t1)
        else:
            xc, vc = p.eq19(x1, d.t_graze - d.t1)  # grazing, eq. (20)
            assert abs(p.contact_force(xc, vc)) <= 1e-9 * f_scale
            assert abs(p.force_rate(xc, vc, p.Qm)) <= 1e-9 * f_scale * p.wn
            assert d.t1 < d.t_graze < d.t2 < d.t3
            x22, v22 = p.eq19(x1, d.t2 - d.t1)
            x, xdot = p.eq21(x22, v22, d.t3 - d.t2)
    assert abs(x - p.x2d) <= 1e-9 * x_scale, "x2 at the last switch is not x2d"
    assert abs(xdot) <= 1e-9 * v_scale, "x2' at the last switch is not 0"


# ---- Table 1 -------------------------------------------------------------------------------------


def test_table_1_to_the_printed_digits():
    table = {d.strategy: d for d in design_table()}
    assert all(d.feasible and d.reason is None for d in table.values())
    printed = {  # Table 1: v_a, t1, t2, t3
        1: (0.579, 0.148, None, None),
        2: (1.188, 0.082, None, None),
        3: (2.741, 0.114, 0.429, None),
        4: (None, 0.121, 0.523, 0.568),  # v_a printed 3.541, but it is 3.5405 (NOTES.md)
    }
    for strategy, values in printed.items():
        d = table[strategy]
        for got, want in zip((d.v_approach, d.t1, d.t2, d.t3), values):
            if want is None:
                continue
            # mostly rounded, but 0.57964 is printed 0.579 and 0.42968 as 0.429 (truncated)
            assert want in (round(got, 3), math.floor(got * 1000) / 1000), (strategy, got, want)
    assert abs(table[4].v_approach - 3.5405) <= 1e-4
    assert round(table[4].t_graze, 3) == 0.417  # Fig. 6
    assert table[1].t2 is None and table[2].t2 is None and table[3].t3 is None


def test_table_1_to_the_notes_five_decimals():
    fine = {
        1: (0.57964, 0.14780, None, None, None),
        2: (1.18818, 0.08170, None, None, None),
        3: (2.74054, 0.11394, 0.42968, None, None),
        4: (3.54050, 0.12099, 0.52318, 0.56832, 0.41660),
    }
    for d in design_table(**PAPER):
        for got, want in zip((d.v_approach, d.t1, d.t2, d.t3, d.t_graze), fine[d.strategy]):
            if want is None:
                assert got is None
            else:
                assert abs(got - want) <= 5e-6, (d.strategy, got, want)


def test_levels_and_grazing_only_for_four_steps():
    Fd, Qm = PAPER["Fd"], PAPER["Qm"]
    levels = {1: (0.0, Fd), 2: (-Qm, Fd), 3: (-Qm, Qm, Fd), 4: (-Qm, Qm, -Qm, Fd)}
    for d in design_table(**PAPER):
        assert d.levels == levels[d.strategy]
        assert len(d.switch_times) == len(d.levels) - 1
        assert (d.t_graze is None) == (d.strategy != 4)


# ---- residuals on the independent closed forms and on solve_ivp ------------------------------------


@pytest.mark.parametrize("params", [PAPER, *OTHER_SETS], ids=lambda p: "-".join(f"{v:g}" for v in p.values()))
@pytest.mark.parametrize("strategy", [1, 2, 3, 4])
def test_residuals_on_the_papers_closed_forms(params, strategy):
    d = design(strategy, **params)
    assert d.feasible, d.reason
    check_residuals(params, d)


@pytest.mark.parametrize("params", [PAPER, OTHER_SETS[0], OTHER_SETS[3]], ids=["paper", "set1", "set4"])
@pytest.mark.parametrize("strategy", [3, 4])
def test_end_state_and_contact_with_solve_ivp(params, strategy):
    d = design(strategy, **params)
    p = Paper(**params)
    state, lowest = solve_ivp_trajectory(d.levels, d.switch_times, d.v_approach, p.m, p.k, p.c)
    assert abs(state[0] - p.x2d) <= 1e-8 * p.f0
    assert abs(state[1]) <= 1e-8 * d.v_approach
    assert lowest >= -1e-7 * p.Qm  # 4 steps grazes zero, so only round-off below it


def test_simulate_contact_matches_the_papers_closed_forms():
    d = design(4, **PAPER)
    p = Paper(**PAPER)
    t = np.array([0.0, 0.05, d.t1, 0.3, d.t_graze, 0.5, d.t2, 0.55, d.t3, 0.7, 3.0])
    x2, x2dot, Fc = bangbang_design.simulate_contact(d.levels, d.switch_times, d.v_approach, p.m, p.k, p.c, t)
    x21 = p.eq17(d.v_approach, d.t1)[0]
    x22, v22 = p.eq19(x21, d.t2 - d.t1)
    for ti, xi, vi, fi in zip(t, x2, x2dot, Fc):
        if ti < d.t1:
            ref = p.eq17(d.v_approach, ti)
        elif ti < d.t2:
            ref = p.eq19(x21, ti - d.t1)
        elif ti < d.t3:
            ref = p.eq21(x22, v22, ti - d.t2)
        else:
            ref = (p.x2d, 0.0)
        assert abs(xi - ref[0]) <= 1e-10 and abs(vi - ref[1]) <= 1e-9
        assert abs(fi - p.contact_force(*ref)) <= 1e-7
    assert abs(Fc[4]) <= 1e-9 * p.Qm  # the grazing instant
    assert abs(Fc[-1] - p.Fd) <= 1e-8


def test_grazing_minimum_is_zero_to_round_off():
    d = design(4, **PAPER)
    t = np.linspace(d.t1, d.t2, 20001)
    Fc = np.asarray(bangbang_design.simulate_contact(d.levels, d.switch_times, d.v_approach, 1.0, 100.0, 2.0, t)[2])
    assert -1e-9 * PAPER["Qm"] <= Fc.min() <= 1e-6  # the sampled minimum sits on the exact zero
    assert abs(t[np.argmin(Fc)] - d.t_graze) <= 2 * (t[1] - t[0])


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    m=st.floats(0.05, 20.0),
    k=st.floats(1.0, 1e4),
    zeta=st.floats(0.0, 0.95),
    Qm=st.floats(0.5, 200.0),
    ratio=st.floats(0.02, 0.98),
)
def test_random_underdamped_contacts(m, k, zeta, Qm, ratio):
    params = {"m": m, "k": k, "c": 2 * zeta * math.sqrt(k * m), "Fd": ratio * Qm, "Qm": Qm}
    # 3 steps keeps contact, and 4 steps exists, exactly when the rebound decays enough (derived here
    # from eq. (19): the minimum of Fc over the half period vs. the required overshoot).
    keeps = 1 - ratio <= math.exp(-zeta * (math.pi - 2 * math.acos(zeta)) / math.sqrt(1 - zeta**2))
    for d in design_table(**params):
        expected = keeps if d.strategy in (3, 4) else True
        if abs((1 - ratio) - math.exp(-zeta * (math.pi - 2 * math.acos(zeta)) / math.sqrt(1 - zeta**2))) < 1e-9:
            continue  # on the boundary
        assert d.feasible == expected, (d.strategy, d.reason)
        if d.feasible:
            check_residuals(params, d)
        elif d.strategy == 3:
            assert d.reason.startswith("lift-off")


# ---- the undamped limit c -> 0 ---------------------------------------------------------------------


def test_one_step_undamped_limit_is_eq15():
    m, k, Fd, Qm = 1.0, 100.0, 5.0, 10.0
    eq15 = Fd / k * math.sqrt(k / m)
    for c in (0.0, 1e-6):
        d = design(1, m, k, c, Fd, Qm)
        assert d.feasible
        assert abs(d.v_approach - eq15) <= 1e-5
        assert abs(d.t1 - math.pi / 2 / math.sqrt(k / m)) <= 1e-5
    assert design(1, m, k, 0.0, Fd, Qm).v_approach == pytest.approx(eq15, rel=1e-14)


@pytest.mark.parametrize("strategy", [2, 3, 4])
def test_undamped_limit_is_continuous_and_exact(strategy):
    params = dict(PAPER, c=0.0)
    d0 = design(strategy, **params)
    d_small = design(strategy, **dict(params, c=1e-7))
    assert d0.feasible and d_small.feasible
    for a, b in zip((d0.v_approach, *d0.switch_times), (d_small.v_approach, *d_small.switch_times)):
        assert abs(a - b) <= 1e-6
    check_residuals(params, d0)
    f0, d_ = PAPER["Qm"] / PAPER["k"], PAPER["Fd"] / PAPER["k"]
    wn = 10.0
    # Undamped closed forms: braking from contact to depth p needs v_a = wn sqrt((f0 - p)^2 - f0^2).
    depth = {2: -d_, 3: -(2 * f0 - d_), 4: -2 * f0}[strategy]
    assert d0.v_approach == pytest.approx(wn * math.sqrt((f0 - depth) ** 2 - f0**2), rel=1e-12)
    if strategy == 4:  # grazing at c = 0: x2 touches 0 with x2' = 0 at the top of the rebound
        p = Paper(**params)
        x, xdot = p.eq19(depth, d0.t_graze - d0.t1)
        assert abs(x) <= 1e-12 and abs(xdot) <= 1e-10
        assert d0.t_graze == pytest.approx(d0.t1 + math.pi / wn, rel=1e-12)


# ---- infeasible designs ------------------------------------------------------------------------------


def test_three_steps_lifts_off_at_higher_damping():
    d = design(3, **LIFT_OFF)
    assert not d.feasible
    assert "lift-off" in d.reason and "phase 2" in d.reason
    # the same schedule, evaluated independently, really has Fc < 0 during the +Qm phase
    p = Paper(**LIFT_OFF)
    x1 = p.eq17(d.v_approach, d.t1)[0]
    lowest = min(p.contact_force(*p.eq19(x1, tau)) for tau in np.linspace(0, d.t2 - d.t1, 2001))
    assert lowest < -0.5
    named = re.search(r"Fc = (-[0-9.e+-]+) N at t = ([0-9.e+-]+) s", d.reason)  # how negative, and when
    assert named and float(named.group(1)) == pytest.approx(lowest, rel=1e-5)
    assert d.t1 < float(named.group(2)) < d.t2
    # the paper's conditions themselves still hold
    check_residuals(LIFT_OFF, d)
    # 1 and 2 steps keep contact; 4 steps does not exist there
    assert design(1, **LIFT_OFF).feasible and design(2, **LIFT_OFF).feasible
    d4 = design(4, **LIFT_OFF)
    assert not d4.feasible and math.isnan(d4.v_approach) and "does not exist" in d4.reason


def test_overdamped_contact_is_reported_not_raised():
    d = design(2, **dict(PAPER, c=25.0))
    assert not d.feasible and "zeta" in d.reason and "1.25" in d.reason


# ---- the extension (not in the paper) ------------------------------------------------------------------


def test_extension_largest_contact_keeping_velocity():
    m, k, c, Fd, Qm = LIFT_OFF.values()
    v = largest_contact_keeping_velocity(3, m, k, c, Fd, Qm)
    v2, v3 = design(2, **LIFT_OFF).v_approach, design(3, **LIFT_OFF).v_approach
    assert v is not None and v2 < v < v3
    levels = (-Qm, Qm, Fd)
    for speed, keeps in ((v, True), (v * 1.01, False)):
        t1, t2 = three_level_schedule(speed, m, k, c, Fd, Qm)
        state, lowest = solve_ivp_trajectory(levels, (t1, t2), speed, m, k, c, dense=4000)
        assert abs(state[0] + Fd / k) <= 1e-8 and abs(state[1]) <= 1e-7  # ends at rest at x2d
        assert (lowest >= -1e-6 * Qm) == keeps, (speed, lowest)
    # feasible designs have nothing to extend
    assert largest_contact_keeping_velocity(3, **PAPER) is None
    assert largest_contact_keeping_velocity(4, **LIFT_OFF) is None


# ---- invalid input ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("changes", "name"),
    [
        ({"m": 0.0}, "m"),
        ({"k": -1.0}, "k"),
        ({"c": -0.1}, "c"),
        ({"Fd": 0.0}, "Fd"),
        ({"Qm": 5.0}, "Qm"),
        ({"Qm": 4.0}, "Qm"),
        ({"m": math.nan}, "m"),
        ({"k": math.inf}, "k"),
        ({"strategy": 5}, "strategy"),
        ({"strategy": 0}, "strategy"),
    ],
)
def test_invalid_arguments_raise_value_error(changes, name):
    args = {"strategy": 2, **PAPER, **changes}
    bad_value = changes[name]
    with pytest.raises(ValueError, match=rf"\b{name}\b") as info:
        design(**args)
    assert f"{name}={bad_value!r}" in str(info.value)


# ---- command line ---------------------------------------------------------------------------------


def run_cli(*arguments):
    return subprocess.run(
        [sys.executable, "-m", "harness", "design", *arguments],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
    )


def test_cli_json_gives_table_1():
    result = run_cli("--json")
    assert result.returncode == 0, result.stderr
    rows = json.loads(result.stdout)
    assert [row["strategy"] for row in rows] == [1, 2, 3, 4]
    keys = {"strategy", "v_approach", "t1", "t2", "t3", "tc", "feasible", "reason"}
    assert all(set(row) == keys for row in rows)
    expected = [
        (0.57964, 0.14780, None, None, None),
        (1.18818, 0.08170, None, None, None),
        (2.74054, 0.11394, 0.42968, None, None),
        (3.54050, 0.12099, 0.52318, 0.56832, 0.41660),
    ]
    for row, values in zip(rows, expected):
        assert row["feasible"] is True and row["reason"] is None
        for key, want in zip(("v_approach", "t1", "t2", "t3", "tc"), values):
            assert (row[key] is None) if want is None else abs(row[key] - want) <= 5e-6


def test_cli_table_and_start_values():
    result = run_cli("--start-values", "c", "11")
    assert result.returncode == 0, result.stderr
    assert "c = 11" in result.stdout and "lift-off" in result.stdout and "extension" in result.stdout
    default = run_cli()
    assert "0.57964" in default.stdout and "3.54050" in default.stdout and "0.41660" in default.stdout


@pytest.mark.parametrize(
    ("arguments", "named"),
    [(("c", "abc"), "abc"), (("z", "1"), "z"), (("Qm", "2"), "Qm=2.0"), (("m", "-1"), "m=-1.0")],
)
def test_cli_bad_start_values_exit_2(arguments, named):
    result = run_cli("--start-values", *arguments)
    assert result.returncode == 2
    assert named in result.stderr


@pytest.mark.parametrize("k", [1e200, 1e300, 1e308])
def test_an_extreme_stiffness_is_designed_without_an_exception(k):
    """The root finder divides as C does: where an interpolation's denominator is 0 it bisects (Python's
    ZeroDivisionError made the controller FMU fail at initialization with no reason of its own)."""
    planned = design(4, m=1.0, k=k, c=2.0, Fd=5.0, Qm=10.0)
    assert planned.feasible
    # the design scales: v_a / (x2d wn) is a function of zeta (-> 0 here) alone
    assert planned.v_approach == pytest.approx(design(4, m=1.0, k=1e6, c=0.0, Fd=5.0, Qm=10.0).v_approach
                                               * math.sqrt(1e6 / k), rel=1e-6)


# ---- edges that mutation testing showed untested (mutation/run.py) ------------------------------------

design_module = bangbang_design


def _contact_force(x0, v0, Q, tau, m, k, c):
    """Fc = -k x2 - c x2' of m x2'' + c x2' + k x2 = -Q from (x0, v0), underdamped, written here."""
    sigma, wd = c / (2 * m), math.sqrt(k / m - (c / (2 * m)) ** 2)
    y0 = x0 + Q / k
    b = (v0 + sigma * y0) / wd
    decay = math.exp(-sigma * tau)
    y = decay * (y0 * math.cos(wd * tau) + b * math.sin(wd * tau))
    dy = decay * ((-sigma * y0 + wd * b) * math.cos(wd * tau) + (-sigma * b - wd * y0) * math.sin(wd * tau))
    return -k * (y - Q / k) - c * dy


@pytest.mark.parametrize(("x0", "v0", "c"), [
    (-0.06, 0.0, 0.0),  # undamped, from a maximum of Fc at rest: the minimum half a period later
    (-0.05, 0.1, 0.0),  # undamped, through the push's rest point: the minimum a quarter period later
    (-0.05, -0.01, 0.0),  # the same the other way, with k v0 = -1 exactly
    (-0.049, 0.0, 0.0),  # from a minimum at rest, with wd k (x0 + Q/k) = 1 exactly
    (0.02, -1.5, 2.0),  # damped, from a contact-like start
])
def test_the_smallest_contact_force_of_an_unbounded_phase_is_its_first_minimum(x0, v0, c):
    m, k, Q = 1.0, 100.0, 5.0
    force, tau = design_module.minimum_contact_force(x0, v0, Q, math.inf, m, k, c)
    samples = np.linspace(0.0, 4 * math.pi / math.sqrt(k / m), 40001)
    sampled = [_contact_force(x0, v0, Q, t, m, k, c) for t in samples]
    assert force == pytest.approx(min(sampled), abs=1e-6)
    assert _contact_force(x0, v0, Q, tau, m, k, c) == pytest.approx(force, abs=1e-9)


def test_the_smallest_force_of_a_constant_phase_is_its_force():
    force, tau = design_module.minimum_contact_force(-0.05, 0.0, 5.0, 2.0, 1.0, 100.0, 2.0)
    assert (force, tau) == (pytest.approx(5.0, abs=1e-12), 0.0)


def test_switch_times_out_of_order_are_named_in_the_verdict():
    levels = (-10.0, 10.0, -10.0, 5.0)
    reason = design_module.verify_schedule(levels, (0.2, 0.1, 0.3), 3.0, 1.0, 100.0, 2.0, 5.0)
    assert reason == "switch times (0.2, 0.1, 0.3) are not increasing from 0"
    reason = design_module.verify_schedule(levels[1:], (0.3, 0.1234567), 3.0, 1.0, 100.0, 2.0, 5.0)
    assert reason == "switch times (0.3, 0.123457) are not increasing from 0"


def test_a_schedule_that_ends_off_the_rest_position_but_at_rest_is_rejected():
    """The designed 2-step schedule verified for a 1 % larger Fd: at its last switch x2' = 0 but x2 is the
    old rest."""
    planned = design(2, **PAPER)
    reason = design_module.verify_schedule(planned.levels, planned.switch_times, planned.v_approach, 1.0, 100.0,
                                           2.0, 5.05)
    assert reason is not None and "not the rest x2d = -0.0505 m" in reason


@pytest.mark.parametrize("bad", [None, "abc", [1.0]])
@pytest.mark.parametrize("name", ["m", "Qm"])
def test_arguments_that_are_not_numbers_are_named(name, bad):
    with pytest.raises(ValueError, match=f"{name} must be a finite number, got {name}={re.escape(repr(bad))}"):
        design(2, **{**PAPER, name: bad})


def test_a_critically_damped_contact_is_out_of_scope():
    result = design(4, 1.0, 100.0, 20.0, 5.0, 10.0)  # zeta = 20 / (2 sqrt(100)) = 1 exactly
    assert not result.feasible and "zeta = c / (2 sqrt(k m)) = 1 >= 1" in result.reason


def test_a_three_step_design_whose_rebound_decay_overflows_says_so():
    """sigma pi / wd just above 700 (zeta close to 1): exp(700.5) would still be finite, but the braking depth it
    multiplies is not far from overflow; the design reports it instead of computing."""
    ratio = 700.5 / math.pi  # zeta / sqrt(1 - zeta^2)
    zeta = ratio / math.sqrt(1.0 + ratio**2)
    result = design(3, 1.0, 1.0, 2.0 * zeta, 0.5, 1.0)
    assert not result.feasible and "the 3-step design overflows" in result.reason


@pytest.mark.parametrize(("c", "feasible"), [(10.0, False), (2.0, True)])
def test_the_four_step_design_exists_only_where_the_rebound_reaches_the_rest(c, feasible):
    """It does not exist where 1 - Fd/Qm > exp(-zeta (pi - 2 acos zeta) / sqrt(1 - zeta^2)), with Fd/Qm = 0.1:
    zeta = 0.5 gives 0.9 > 0.546 (none), zeta = 0.1 gives 0.9 < 0.98 (one)."""
    zeta = c / 20.0
    assert (1 - 0.1 > math.exp(-zeta * (math.pi - 2 * math.acos(zeta)) / math.sqrt(1 - zeta**2))) is not feasible
    result = design(4, 1.0, 100.0, c, 1.0, 10.0)
    assert result.feasible is feasible
    if not feasible:
        assert result.reason.startswith("the 4-step design does not exist: after grazing, the +Qm rebound peaks")


def test_a_phase_of_zero_length_is_allowed():
    """Switch times need only not decrease: the 2-step schedule with a +Qm phase of no length between is valid."""
    planned = design(2, **PAPER)
    t1 = planned.switch_times[0]
    assert design_module.verify_schedule((-10.0, 10.0, 5.0), (t1, t1), planned.v_approach, 1.0, 100.0, 2.0,
                                         5.0) is None


@pytest.mark.parametrize(("name", "value", "bound"), [("m", 0.0, "> 0"), ("k", 0.0, "> 0"), ("c", -0.1, ">= 0"),
                                                      ("Fd", 0.0, "> 0")])
def test_a_value_out_of_range_is_named_with_its_bound(name, value, bound):
    with pytest.raises(ValueError) as refused:
        design(2, **{**PAPER, name: value})
    assert str(refused.value) == f"{name} must be finite and {bound}, got {name}={value!r}"

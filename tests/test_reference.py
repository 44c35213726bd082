"""The independent reference traces (harness.reference) and the trace comparison (harness.cosim.compare).

The reference is checked against itself (the paper's design conditions, rest at x2d, grazing), against
``solve_ivp`` and against the stored files; the comparison must accept the reference and reject traces
with a wrong stiffness or a late contact.
"""

from __future__ import annotations

import argparse
import math

import numpy as np
import pytest
from fmpy.util import read_csv
from scipy.integrate import solve_ivp
from scipy.optimize import minimize_scalar

from harness import reference as ref
from harness.cosim.compare import compare_event_times, compare_traces

M, K, C, FD, QM = 1.0, 100.0, 2.0, 5.0, 10.0
X2D = -FD / K
SIGNALS = {name: name for name in ("x1", "x2", "v", "Fc", "Q")}
NOTES = {  # NOTES.md, "Table 1 solved more finely"
    1: {"v_approach": 0.57964, "t1": 0.14780},
    2: {"v_approach": 1.18818, "t1": 0.08170},
    3: {"v_approach": 2.74054, "t1": 0.11394, "t2": 0.42968},
    4: {"v_approach": 3.54050, "t1": 0.12099, "t_graze": 0.41660, "t2": 0.52318, "t3": 0.56832},
}


def event_times(name):
    return [event["time"] for event in ref.scenario_metadata(name)["events"]]


def grid(stop):
    return np.arange(round(stop * 1000) + 1) / 1000.0


# ---- the reference's own consistency ----------------------------------------------------------------


@pytest.mark.parametrize("strategy", [1, 2, 3, 4])
def test_design_matches_the_five_digit_values(strategy):
    plan = ref.design_strategy(strategy, M, K, C, FD, QM)
    for key, expected in NOTES[strategy].items():
        assert getattr(plan, key) == pytest.approx(expected, abs=5.0001e-6), key


def test_one_step_closed_form_is_the_peak_of_eq_11():
    plan = ref.design_strategy(1)
    wn, zeta = 10.0, 0.1
    wd = wn * math.sqrt(1 - zeta**2)

    def x2(t):  # eq. (11)
        return -plan.v_approach / wd * math.exp(-zeta * wn * t) * math.sin(wd * t)

    peak = minimize_scalar(x2, bounds=(0.05, 0.25), method="bounded", options={"xatol": 1e-12})
    assert peak.x == pytest.approx(plan.t1, abs=1e-7)
    assert x2(plan.t1) == pytest.approx(X2D, abs=1e-15)


@pytest.mark.parametrize("name", ["fig3", "fig4", "fig5", "fig6"])
def test_each_strategy_ends_at_rest_at_x2d(name):
    meta = ref.scenario_metadata(name)
    trajectory = ref.scenario_trajectory(name)
    t_end = meta["schedule"]["switch_times"][-1]  # the switch to Fd
    for t in (t_end, 0.5 * (t_end + 1.5), 1.5):
        state = trajectory.state(t)
        assert state["x2"] == pytest.approx(X2D, abs=1e-9)
        assert state["v"] == pytest.approx(0.0, abs=1e-9)
        assert state["x1"] == pytest.approx(meta["parameters"]["delta"] + FD / K, abs=1e-9)  # eq. (8)
        assert state["Fc"] == pytest.approx(FD, abs=1e-7)
    trace = ref.scenario_trace(name)
    after = trace["time"] >= t_end
    assert np.max(np.abs(trace["x2"][after] - X2D)) < 1e-9
    assert np.max(np.abs(trace["v"][after])) < 1e-9


@pytest.mark.parametrize("name", ["fig4", "fig5", "fig6"])
def test_switches_happen_where_the_paper_puts_them(name):
    """x2' = 0 at t1 (eq. 16/18), x2' = 0 at t2 for 3 steps, and the graze of eq. (20) for 4 steps."""
    meta = ref.scenario_metadata(name)
    trajectory = ref.scenario_trajectory(name)
    t0, plan = meta["t_contact"], meta["design"]
    assert trajectory.state(t0 + plan["t1"])["v"] == pytest.approx(0.0, abs=1e-12)
    if plan["strategy"] == 3:
        assert trajectory.state(t0 + plan["t2"])["v"] == pytest.approx(0.0, abs=1e-12)
    if plan["strategy"] == 4:
        tc = t0 + plan["t_graze"]
        assert trajectory.state(tc)["Fc"] == pytest.approx(0.0, abs=1e-12)
        h = 1e-5  # dFc/dt by a central difference
        slope = (trajectory.state(tc + h)["Fc"] - trajectory.state(tc - h)["Fc"]) / (2 * h)
        assert abs(slope) < 1e-6


def test_fig6_grazes_without_losing_contact():
    meta = ref.scenario_metadata("fig6")
    trajectory = ref.scenario_trajectory("fig6")
    assert [event["kind"] for event in meta["events"]] == ["contact+switch", "switch", "switch", "switch"]
    (graze,) = meta["grazes"]
    assert graze["time"] == pytest.approx(meta["t_contact"] + meta["design"]["t_graze"], abs=1e-12)
    assert abs(graze["Fc"]) < 1e-9
    fine = np.linspace(graze["time"] - 1e-3, graze["time"] + 1e-3, 2001)
    forces = np.array([trajectory.state(t)["Fc"] for t in fine])
    assert forces.min() >= -1e-9
    assert forces.min() < 1e-9
    trace = ref.scenario_trace("fig6")
    in_contact = trace["time"] > meta["t_contact"]
    assert trace["Fc"][in_contact].min() >= -1e-9
    assert trace["Fc"][in_contact].min() < 1e-4  # the 1 ms grid passes close to the graze


@pytest.mark.parametrize("name", ["fig3", "fig4", "fig5"])
def test_designs_keep_contact(name):
    meta = ref.scenario_metadata(name)
    assert "lift-off" not in " ".join(event["kind"] for event in meta["events"])
    assert meta["grazes"] == []
    trace = ref.scenario_trace(name)
    in_contact = trace["time"] > meta["t_contact"]
    assert trace["Fc"][in_contact].min() > 0.1


def test_fig2_first_contact_and_alternating_events():
    meta = ref.scenario_metadata("fig2")
    events = meta["events"]
    assert events[0]["time"] == pytest.approx(0.2828427, abs=1e-7)
    assert events[0]["time"] == pytest.approx(math.sqrt(2 * M * 0.2 / FD), abs=1e-14)
    kinds = [event["kind"] for event in events]
    assert len(kinds) >= 3 and kinds == ["contact", "lift-off"] * (len(kinds) // 2) + ["contact"] * (len(kinds) % 2)
    trajectory = ref.scenario_trajectory("fig2")
    for event in events:  # the event conditions hold at the located instants
        state = trajectory.state(event["time"], side="left")
        if event["kind"] == "contact":
            assert 0.2 - state["x1"] - state["x2"] == pytest.approx(0.0, abs=1e-15)
        else:
            assert state["Fc"] == pytest.approx(0.0, abs=1e-12)


def _contact_rhs(t, s):
    x1, x2, v = s
    return [v, -v, (FD - (-K * x2 + C * v)) / M]


def _free_rhs(t, s):
    x1, x2, v = s
    return [v, -K / C * x2, FD / M]


def test_fig2_contact_and_free_phase_against_solve_ivp():
    events = event_times("fig2")
    trajectory = ref.scenario_trajectory("fig2")
    trace = ref.scenario_trace("fig2")
    start = trajectory.state(events[0], side="right")

    def lift(t, s):
        return -K * s[1] + C * s[2]

    lift.terminal, lift.direction = True, -1
    span = (events[0], events[1] + 0.05)
    sol = solve_ivp(_contact_rhs, span, [start["x1"], start["x2"], start["v"]], method="DOP853",
                    rtol=1e-12, atol=1e-14, events=lift, dense_output=True)
    assert sol.t_events[0][0] == pytest.approx(events[1], abs=1e-9)
    rows = (trace["time"] > events[0]) & (trace["time"] <= events[1])
    states = sol.sol(trace["time"][rows])
    for i, name in enumerate(("x1", "x2", "v")):
        np.testing.assert_allclose(trace[name][rows], states[i], rtol=0, atol=1e-9)
    np.testing.assert_allclose(trace["Fc"][rows], -K * states[1] + C * states[2], rtol=0, atol=1e-7)

    def touch(t, s):
        return 0.2 - s[0] - s[1]

    touch.terminal, touch.direction = True, -1
    lifted = trajectory.state(events[1], side="left")  # x1, x2, v are continuous at lift-off
    sol = solve_ivp(_free_rhs, (events[1], events[2] + 0.05), [lifted[n] for n in ("x1", "x2", "v")],
                    method="DOP853", rtol=1e-12, atol=1e-14, events=touch, dense_output=True)
    assert sol.t_events[0][0] == pytest.approx(events[2], abs=1e-9)
    rows = (trace["time"] > events[1]) & (trace["time"] <= events[2])
    states = sol.sol(trace["time"][rows])
    for i, name in enumerate(("x1", "x2", "v")):
        np.testing.assert_allclose(trace[name][rows], states[i], rtol=0, atol=1e-9)
    assert np.all(trace["Fc"][rows & (trace["time"] < events[2])] == 0.0)


def test_trace_layout():
    for name in ref.SCENARIOS:
        trace = ref.scenario_trace(name)
        meta = ref.scenario_metadata(name)
        assert trace.dtype.names == ("time", "x1", "x2", "v", "Fc", "Q")
        assert np.all(np.diff(trace["time"]) >= 0)
        times, counts = np.unique(trace["time"], return_counts=True)
        assert sorted(times[counts == 2].tolist()) == event_times(name)
        assert np.all(counts <= 2)
        assert np.isin(grid(meta["stop_time"]), trace["time"]).all()
        assert trace["time"][0] == 0.0 and trace["time"][-1] == meta["stop_time"]
    trace = ref.scenario_trace("fig5")
    at = np.flatnonzero(trace["time"] == event_times("fig5")[0])
    assert trace["Q"][at].tolist() == [0.0, -QM]  # left limit, then right limit
    assert trace["Fc"][at][0] == 0.0 and trace["Fc"][at][1] == pytest.approx(C * ref.design_strategy(3).v_approach)


# ---- the stored files ---------------------------------------------------------------------------


def test_stored_files_equal_a_regeneration(tmp_path):
    parser = argparse.ArgumentParser()
    ref.register_cli(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["references", "--outdir", str(tmp_path)])
    assert args.func(args, parser) == 0
    for name in ref.SCENARIOS:
        stored_json = ref.DEFAULT_FOLDER / f"{name}.json"
        assert stored_json.is_file(), f"{stored_json} missing: run python -m harness references"
        assert stored_json.read_text() == (tmp_path / f"{name}.json").read_text(), f"{stored_json} differs"
        # The traces are compared to round-off, not byte for byte: numpy's exp, sin and cos differ in the last
        # bit between releases (seen: numpy 2.4 against the release the files were written with, 7e-15 m).
        stored, fresh = read_csv(ref.DEFAULT_FOLDER / f"{name}.csv"), read_csv(tmp_path / f"{name}.csv")
        assert stored.dtype.names == fresh.dtype.names and stored.shape == fresh.shape, f"{name}.csv differs"
        assert np.array_equal(stored["time"], fresh["time"])
        for column in ref.COLUMNS:
            scale = max(1.0, float(np.max(np.abs(fresh[column]))))
            assert np.max(np.abs(stored[column] - fresh[column])) <= 1e-12 * scale, f"{name}.csv: {column} differs"
        assert stored.dtype.names == ref.COLUMNS


# ---- compare_traces -----------------------------------------------------------------------------


@pytest.mark.parametrize("name", ref.SCENARIOS)
def test_reference_matches_itself(name):
    trace = ref.scenario_trace(name)
    meta = ref.scenario_metadata(name)
    comparison = compare_traces(trace, trace, SIGNALS, meta["tolerances"], event_times(name), meta["event_margin"])
    assert comparison.passed, str(comparison)
    assert all(entry.max_deviation == 0.0 for entry in comparison.signals)
    assert comparison.skipped == 2 * len(meta["events"])


def test_renamed_result_columns():
    trace = ref.scenario_trace("fig4")
    meta = ref.scenario_metadata("fig4")
    names = ("time", "plant.x1", "plant.x2", "plant.v", "plant.Fc", "controller.Q")
    result = trace.astype([(name, np.float64) for name in names])
    signals = {"x1": "plant.x1", "x2": "plant.x2", "v": "plant.v", "Fc": "plant.Fc", "Q": "controller.Q"}
    assert compare_traces(result, trace, signals, meta["tolerances"], event_times("fig4")).passed
    with pytest.raises(ValueError, match="no column"):
        compare_traces(result, trace, {"x2": "x2"}, meta["tolerances"], [])


def _rerun(name, k=K, delay=0.0):
    meta = ref.scenario_metadata(name)
    p, init, schedule = meta["parameters"], meta["initial"], meta["schedule"]
    plant = ref.Plant(p["m"], k, p["c"], p["delta"])
    trajectory = ref.simulate(plant, init["x1"] - init["v"] * delay, init["x2"], init["v"], schedule["levels"],
                              [t + delay for t in schedule["switch_times"]], meta["stop_time"])
    return trajectory.sample(grid(meta["stop_time"])), [event.time for event in trajectory.events]


def test_rerun_with_the_same_data_reproduces_the_reference():
    result, located = _rerun("fig6")
    assert compare_traces(result, ref.scenario_trace("fig6"), SIGNALS, ref.TOLERANCES, event_times("fig6")).passed
    assert compare_event_times(located, event_times("fig6"), ref.EVENT_TIME_TOLERANCE) == []


@pytest.mark.parametrize("name", ["fig2", "fig5"])
def test_rejects_one_percent_error_in_k(name):
    result, located = _rerun(name, k=1.01 * K)
    comparison = compare_traces(result, ref.scenario_trace(name), SIGNALS, ref.TOLERANCES, event_times(name))
    assert not comparison.passed
    assert not comparison["x2"].passed and not comparison["Fc"].passed
    assert comparison["Q"].passed  # same schedule
    assert "FAIL" in str(comparison)


def test_rejects_a_contact_one_millisecond_late():
    result, located = _rerun("fig3", delay=1e-3)
    reference = ref.scenario_trace("fig3")
    comparison = compare_traces(result, reference, SIGNALS, ref.TOLERANCES, event_times("fig3"))
    assert not comparison.passed
    assert comparison["Fc"].max_deviation > 0.5  # the jump of Fc to c v_a at contact is 1.16 N
    t_contact = event_times("fig3")[0]
    assert t_contact <= comparison["Fc"].at_time <= t_contact + 1e-3 + 1e-12
    # the same trace shifted in time rather than re-simulated: the uncovered start counts as well
    shifted = reference.copy()
    shifted["time"] += 1e-3
    assert not compare_traces(shifted, reference, SIGNALS, ref.TOLERANCES, event_times("fig3")).passed
    problems = compare_event_times(located, event_times("fig3"), ref.EVENT_TIME_TOLERANCE)
    assert len(problems) == 2 and all("beyond tolerance" in text for text in problems)


def test_never_interpolates_across_an_event():
    dtype = [("time", float), ("y", float)]
    step = np.array([(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (2.0, 1.0)], dtype=dtype)
    sampled = np.array([(0.0, 0.0), (0.5, 0.0), (1.0, 0.0), (1.0, 1.0), (1.5, 1.0), (2.0, 1.0)], dtype=dtype)
    assert compare_traces(step, sampled, {"y": "y"}, {"y": 1e-12}, []).passed
    assert compare_traces(sampled, step, {"y": "y"}, {"y": 1e-12}, []).passed
    # without the repeated row at 1.0 the result would ramp from 0 to 1 over [0.5, 1.5]
    ramp = np.array([(0.0, 0.0), (0.5, 0.0), (1.5, 1.0), (2.0, 1.0)], dtype=dtype)
    comparison = compare_traces(ramp, sampled, {"y": "y"}, {"y": 1e-12}, [])
    assert not comparison.passed and comparison["y"].max_deviation == pytest.approx(0.5)
    # a single reference row where the result jumps is compared with both sides ...
    single = np.array([(0.0, 0.0), (1.0, 0.0), (2.0, 1.0)], dtype=dtype)
    assert compare_traces(step, single, {"y": "y"}, {"y": 1e-12}, [0.5])["y"].max_deviation == 1.0
    # ... unless it lies within the margin of an event
    assert compare_traces(step, single, {"y": "y"}, {"y": 1e-12}, [1.0]).passed


def test_a_result_that_stops_early_fails():
    trace = ref.scenario_trace("fig3")
    short = trace[trace["time"] <= 1.0]
    comparison = compare_traces(short, trace, SIGNALS, ref.TOLERANCES, event_times("fig3"))
    assert not comparison.passed
    assert comparison["x1"].max_deviation == math.inf and comparison["x1"].at_time > 1.0


# ---- compare_event_times ------------------------------------------------------------------------


def test_event_times_all_match():
    expected = event_times("fig2")
    located = [t + 3e-10 for t in expected]
    assert compare_event_times(located, expected, 1e-9) == []
    # a time event and a state event at the same instant count once
    assert compare_event_times(located + [located[0]], expected, 1e-9) == []


def test_event_times_missing_extra_and_off():
    expected = event_times("fig2")
    problems = compare_event_times(expected[:2] + expected[3:], expected, 1e-9)
    assert len(problems) == 1 and problems[0].startswith("missing event") and f"{expected[2]:.12g}" in problems[0]
    problems = compare_event_times(expected + [2.5], expected, 1e-9)
    assert len(problems) == 1 and problems[0].startswith("extra event at t = 2.5")
    off = list(expected)
    off[1] += 1e-8
    problems = compare_event_times(off, expected, 1e-9)
    assert len(problems) == 1 and "beyond tolerance" in problems[0] and "+1.000e-08" in problems[0]
    assert compare_event_times([], expected, 1e-9) == [f"missing event at t = {t:.12g} s" for t in expected]


# ---- refused inputs (from the mutation round) ---------------------------------------------------


def test_a_plant_without_damping_is_refused_by_the_parameter_check():
    with pytest.raises(ValueError, match=r"needs m > 0, k > 0 and c > 0"):
        ref.Plant(M, K, 0.0, 0.1)


@pytest.mark.parametrize(("levels", "switch_times"), [([10.0, -10.0, 0.0], [0.2]), ([10.0, -10.0, 0.0], [0.4, 0.2])])
def test_a_schedule_whose_levels_and_switch_times_do_not_fit_is_refused(levels, switch_times):
    with pytest.raises(ValueError, match=r"len\(levels\) == len\(switch_times\) \+ 1 and sorted switch times"):
        ref.simulate(ref.Plant(M, K, C, 0.1), 0.0, 0.0, 1.0, levels, switch_times, 1.0)

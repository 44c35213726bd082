"""The plant's plain functions against closed-form solutions written here, independently of the module."""

from __future__ import annotations

import math

import numpy as np
import pytest

from harness.fmu_sources import model_module

physics = model_module("contact_plant_physics")
PAPER = physics.PlantParameters(m=1.0, k=100.0, c=2.0, delta=0.1)


def run(state, Q, params, step, stop):
    """Step with a counter; return the states at every communication point and all mode changes."""
    states, changes = [state], []
    n_steps = round(stop / step)
    for n in range(n_steps):
        state, found = physics.advance(state, Q, step, params)
        changes += [(n * step + change.time, change.kind) for change in found]
        states.append(state)
    return states, changes


def oscillator_constants(m, k, c):
    omega_n = math.sqrt(k / m)
    zeta = c / (2 * m * omega_n)
    return omega_n, zeta, omega_n * math.sqrt(max(1 - zeta**2, 0.0))


def test_free_flight_is_a_parabola_and_the_bumper_relaxes():
    params = physics.PlantParameters(delta=10.0)
    start = physics.PlantState(x1=0.3, x2=0.02, v=-0.4, in_contact=False)
    Q, t = 2.5, 0.37
    end, changes = physics.advance(start, Q, t, params)
    assert changes == []
    assert end.x1 == pytest.approx(0.3 - 0.4 * t + 0.5 * Q / params.m * t**2, abs=1e-15)
    assert end.v == pytest.approx(-0.4 + Q / params.m * t, abs=1e-15)
    assert end.x2 == pytest.approx(0.02 * math.exp(-params.k / params.c * t), abs=1e-16)


def test_first_contact_from_rest_at_the_free_fall_time():
    params = physics.PlantParameters(delta=0.2)
    _, changes = run(physics.initial_state(0.0, 0.0, 0.0, 5.0, params), 5.0, params, 0.01, 0.5)
    assert changes[0] == (pytest.approx(math.sqrt(2 * 1.0 * 0.2 / 5.0), abs=1e-13), "contact")


def test_impact_follows_eq_11_until_lift_off():
    v_a = 0.8
    start = physics.PlantState(PAPER.delta, 0.0, v_a, in_contact=True, impacts=1)
    omega_n, zeta, omega_d = oscillator_constants(1.0, 100.0, 2.0)
    sigma = zeta * omega_n
    # Fc = (v/wd) e^{-sigma t} ((k - c sigma) sin wd t + c wd cos wd t) first vanishes at:
    t_lift = (math.pi - math.atan(2.0 * omega_d / (100.0 - 2.0 * sigma))) / omega_d
    for t in np.linspace(0.0, t_lift * 0.999, 17):
        state, changes = physics.advance(start, 0.0, float(t), PAPER)
        assert changes == []
        expected = -v_a / omega_d * math.exp(-sigma * t) * math.sin(omega_d * t)  # eq. (11)
        assert state.x2 == pytest.approx(expected, abs=1e-14)
        assert state.x1 + state.x2 == pytest.approx(PAPER.delta, abs=1e-15)
    _, changes = physics.advance(start, 0.0, 0.5, PAPER)
    assert changes[0].kind == "lift-off"
    assert changes[0].time == pytest.approx(t_lift, abs=1e-13)


def test_contact_from_rest_under_a_constant_push():
    Q = 5.0
    omega_n, zeta, omega_d = oscillator_constants(1.0, 100.0, 2.0)
    start = physics.initial_state(PAPER.delta, 0.0, 0.0, Q, PAPER)
    assert start.in_contact  # pressed against the wall from rest: Fc = 0 and rising
    for t in (0.05, 0.3, 1.7):
        state, changes = physics.advance(start, Q, t, PAPER)
        assert changes == []
        decay = math.exp(-zeta * omega_n * t)
        expected = -Q / 100.0 * (1 - decay * (math.cos(omega_d * t) + zeta / math.sqrt(1 - zeta**2)
                                              * math.sin(omega_d * t)))
        assert state.x2 == pytest.approx(expected, abs=1e-15)


@pytest.mark.parametrize("c", [50.0, 20.0])  # zeta = 2.5 (overdamped), 1.0 (critically damped)
def test_overdamped_and_critically_damped_contact(c):
    m, k, Q = 1.0, 100.0, 5.0
    params = physics.PlantParameters(m=m, k=k, c=c, delta=0.1)
    start = physics.initial_state(0.1, 0.0, 0.0, Q, params)
    sigma = c / (2 * m)
    for t in (0.01, 0.2, 1.0, 30.0):
        state, _ = physics.advance(start, Q, t, params)
        if c == 20.0:
            homogeneous = math.exp(-sigma * t) * (1 + sigma * t)
        else:
            r1, r2 = -sigma + math.sqrt(sigma**2 - k / m), -sigma - math.sqrt(sigma**2 - k / m)
            homogeneous = (r2 * math.exp(r1 * t) - r1 * math.exp(r2 * t)) / (r2 - r1)
        assert state.x2 == pytest.approx(-Q / k * (1 - homogeneous), abs=1e-15)
        assert physics.contact_force(state, params) > 0


def test_overdamped_impact_without_lift_off_rests_at_the_push():
    params = physics.PlantParameters(c=50.0)
    state = physics.PlantState(0.0, 0.0, 1.0, False)
    states, changes = run(state, 5.0, params, 0.01, 20.0)
    assert [kind for _, kind in changes] == ["contact"]
    assert states[-1].x2 == pytest.approx(-0.05, abs=1e-12)


def test_elastic_contact_conserves_energy_over_many_impacts():
    # c = 0 and a constant push: the block bounces for ever; E = m v^2/2 + k x2^2/2 - Q x1 is conserved.
    params = physics.PlantParameters(c=0.0, delta=0.05)
    Q = 3.0
    state = physics.initial_state(0.0, 0.0, 0.0, Q, params)
    energy = 0.5 * params.m * state.v**2 + 0.5 * params.k * state.x2**2 - Q * state.x1
    states, changes = run(state, Q, params, 0.01, 40.0)
    impacts = [t for t, kind in changes if kind == "contact"]
    assert len(impacts) > 50
    impact_energy = Q * params.delta  # kinetic energy at every impact
    drifts = [abs(0.5 * params.m * s.v**2 + 0.5 * params.k * s.x2**2 - Q * s.x1 - energy) / impact_energy
              for s in states]
    assert max(drifts) < 1e-9
    # the elastic bounce is periodic: equal intervals between impacts
    periods = np.diff(impacts)
    assert np.ptp(periods) < 1e-9


@pytest.mark.parametrize("step", [1e-1, 1e-2, 1e-3])
def test_results_do_not_depend_on_the_communication_step(step):
    params = physics.PlantParameters(delta=0.2)
    start = physics.initial_state(0.0, 0.0, 0.0, 5.0, params)
    reference, _ = run(start, 5.0, params, 1e-3, 3.0)
    states, _ = run(start, 5.0, params, step, 3.0)
    stride = round(step / 1e-3)
    for state, ref in zip(states, reference[::stride]):
        assert (state.in_contact, state.impacts) == (ref.in_contact, ref.impacts)
        assert abs(state.x1 - ref.x1) < 1e-10 and abs(state.x2 - ref.x2) < 1e-10 and abs(state.v - ref.v) < 1e-10


def test_fig2_bounces_twice_then_stays():
    params = physics.PlantParameters(delta=0.2)
    states, changes = run(physics.initial_state(0.0, 0.0, 0.0, 5.0, params), 5.0, params, 0.01, 10.0)
    assert [kind for _, kind in changes] == ["contact", "lift-off"] * 2 + ["contact"]
    assert states[-1].impacts == 3
    assert states[-1].x1 == pytest.approx(0.25, abs=1e-4)


def grazing_start(minimum_force, Q=5.0, before=0.05, params=PAPER):
    """A contact state from which Fc reaches a local minimum of ``minimum_force`` after ``before`` s.

    At the minimum -k x2 + c v = Fmin and dFc/dt = k v + c (k x2 - c v + Q)/m = 0: two linear equations in
    (x2, v); the state ``before`` seconds earlier comes from the contact solution run backwards."""
    m, k, c = params.m, params.k, params.c
    matrix = np.array([[-k, c], [c * k / m, k - c * c / m]])
    x2, v = np.linalg.solve(matrix, [minimum_force, -c * Q / m])
    at_minimum = physics.PlantState(params.delta - x2, float(x2), float(v), True, 1)
    return physics.in_contact(at_minimum, Q, -before, params)


@pytest.mark.parametrize("minimum", [-1e-12, 0.0, 1e-12])
def test_grazing_at_round_off_keeps_the_contact(minimum):
    _, changes = physics.advance(grazing_start(minimum), 5.0, 0.1, PAPER)
    assert changes == []


def test_a_force_dip_beyond_the_tolerance_opens_the_contact():
    _, changes = physics.advance(grazing_start(-1e-6), 5.0, 0.1, PAPER)
    assert [c.kind for c in changes][:1] == ["lift-off"]
    assert 0.04 < changes[0].time < 0.05
    strict = physics.PlantParameters(force_tolerance=0.0)
    _, changes = physics.advance(grazing_start(-1e-12, params=strict), 5.0, 0.1, strict)
    assert [c.kind for c in changes][:1] == ["lift-off"]


def test_a_tangent_touch_is_not_an_impact():
    # Moving away from the wall at rest distance zero: no impact is counted.
    params = physics.PlantParameters()
    state = physics.initial_state(params.delta, 0.0, -0.5, 0.0, params)
    assert not state.in_contact
    end, changes = physics.advance(state, 0.0, 0.1, params)
    assert changes == [] and end.impacts == 0


@pytest.mark.parametrize(
    ("field", "value", "allowed"),
    [("m", 0.0, "m > 0"), ("k", -1.0, "k > 0"), ("k", 0.0, "k > 0"), ("c", -0.1, "c >= 0"),
     ("delta", math.nan, "finite"), ("m", math.inf, "finite")],
)
def test_invalid_parameters_are_named_with_their_range(field, value, allowed):
    params = physics.PlantParameters(**{field: value})
    errors = physics.parameter_errors(params)
    assert len(errors) == 1
    assert field in errors[0] and repr(value) in errors[0] and allowed in errors[0]


def test_a_bumper_started_inside_the_wall_is_rejected():
    with pytest.raises(ValueError, match="into the wall"):
        physics.initial_state(0.2, 0.0, 0.0, 0.0, PAPER)


@pytest.mark.parametrize("after", [1e-12, 1e-10, 1e-8])
def test_lift_off_does_not_depend_on_where_a_step_ends(after):
    # A step that ends just after Fc crosses zero (the dip not yet below -force_tolerance) must open the
    # contact at the same instant as a step that spans the whole dip.
    params = physics.PlantParameters(delta=0.2)
    start = physics.initial_state(0.0, 0.0, 0.0, 5.0, params)
    at_0_66, _ = physics.advance(start, 5.0, 0.66, params)
    _, whole = physics.advance(at_0_66, 5.0, 0.1, params)
    t_lift = whole[0].time
    end, changes = physics.advance(at_0_66, 5.0, t_lift + after, params)
    assert [c.kind for c in changes] == ["lift-off"] and not end.in_contact
    assert changes[0].time == pytest.approx(t_lift, abs=1e-13)
    assert physics.gap(end, params) > 0


def test_a_touch_at_a_communication_point_is_located_the_same_whatever_the_stepping():
    # Found by hypothesis: with c = 0 the wall is reached exactly at a communication point (t = 0.25 s).
    # Stepping there in 250 steps or in 1750 rounds x1 differently (by ~1e-15 m), so one may say "in
    # contact" at that point and the other "just before"; both locate the contact at 0.25 s to 1e-13 s.
    params = physics.PlantParameters(m=1.0, k=10.0, c=0.0, delta=0.25)
    located = {}
    for substeps in (1, 7):
        state, t = physics.initial_state(0.0, 0.0, 1.0, 0.0, params), 0.0
        for n in range(300 * substeps):
            state, changes = physics.advance(state, 0.0, 1e-3 / substeps, params)
            located.setdefault(substeps, [t + c.time for c in changes if c.kind == "contact"])
            if located[substeps] == []:
                del located[substeps]
            t = (n + 1) * 1e-3 / substeps
        assert state.impacts == 1
    assert abs(located[1][0] - 0.25) < 1e-13 and abs(located[7][0] - 0.25) < 1e-13


@pytest.mark.parametrize(
    ("m", "k", "c", "delta", "v", "Q", "step"),
    # found by Hypothesis 6.173: k/c is finite, the bumper relaxes at once
    [(1.5, 769.71875, 5.600373048705735e-146, 0.0625, 0.0, 3.0, 0.0037),  # step and sub-steps disagreed
     (1.0, 66.0, 5.600373048705735e-146, 0.0625, 1.0, 1.0, 0.01),  # chattered: > 10 000 mode changes in a step
     (0.109375, 10.0, 1.4347524454790185e-199, 0.01171875, 0.0, 2.0, 0.1)],  # (k/c)**2 overflowed: no re-contact
)
def test_a_bumper_with_tiny_damping_behaves_like_an_elastic_one(m, k, c, delta, v, Q, step):
    """At lift-off x2 must be c v / k (Fc = 0) exactly: the contact solution's round-off (~1e-18 m) made the
    relaxing bumper push itself back into the wall, over and over; and the free flight's search for the
    extrema of the gap must not square k/c."""
    tiny = physics.PlantParameters(m=m, k=k, c=c, delta=delta, force_tolerance=0.0)
    elastic = physics.PlantParameters(m=m, k=k, c=0.0, delta=delta, force_tolerance=0.0)
    coarse, changes = run(physics.initial_state(0.0, 0.0, v, Q, tiny), Q, tiny, step, 1.0)
    fine, _ = run(physics.initial_state(0.0, 0.0, v, Q, tiny), Q, tiny, step / 7, 1.0)
    limit, limit_changes = run(physics.initial_state(0.0, 0.0, v, Q, elastic), Q, elastic, step, 1.0)
    for state in coarse + fine:
        assert physics.gap(state, tiny) >= -1e-15
    assert [kind for _, kind in changes] == [kind for _, kind in limit_changes]
    assert "lift-off" in [kind for _, kind in changes]
    for a, b, e in zip(coarse, fine[::7], limit):
        assert (a.in_contact, a.impacts) == (b.in_contact, b.impacts) == (e.in_contact, e.impacts)
        for name in ("x1", "x2", "v"):
            assert getattr(a, name) == pytest.approx(getattr(e, name), abs=1e-12)
            assert getattr(b, name) == pytest.approx(getattr(e, name), abs=1e-12)


@pytest.mark.parametrize("c", [0.0, 2.0])
def test_a_bumper_resting_on_the_wall_with_no_force_is_not_in_contact(c):
    """Fc = 0 and not rising: the contact does not close (a test of contact_closes' strict force rate)."""
    params = physics.PlantParameters(c=c, delta=0.1)
    state = physics.initial_state(0.1, 0.0, 0.0, 0.0, params)
    assert (state.in_contact, state.impacts) == (False, 0)
    later, changes = physics.advance(state, 0.0, 0.5, params)
    assert (later.in_contact, later.impacts, changes) == (False, 0, [])
    assert physics.contact_force(later, params) == 0.0


@pytest.mark.parametrize("c", [1e-300, 1e-200, 1e-100, 1e-20, 1e-12, 1e-9, 1e-6])
@pytest.mark.parametrize(("Q", "v"), [(5.0, 0.0), (0.0, 1.0), (-2.0, 3.0)])
def test_small_damping_converges_to_the_elastic_limit(c, Q, v):
    """The trajectory is continuous in c down to 0: off the c = 0 one by at most a few times c (measured:
    2.0 c for the Fig. 2 case), with the same impacts; below ~1e-13 identical to round-off."""
    def trajectory(damping):
        params = physics.PlantParameters(c=damping, delta=0.2, force_tolerance=0.0)
        return run(physics.initial_state(0.0, 0.0, v, Q, params), Q, params, 0.01, 2.0)

    (damped, damped_changes), (elastic, elastic_changes) = trajectory(c), trajectory(0.0)
    assert [kind for _, kind in damped_changes] == [kind for _, kind in elastic_changes]
    assert [t for t, _ in damped_changes] == pytest.approx([t for t, _ in elastic_changes], abs=1e-12 + 10 * c)
    for a, b in zip(damped, elastic):
        assert (a.in_contact, a.impacts) == (b.in_contact, b.impacts)
        for name in ("x1", "x2", "v"):
            assert abs(getattr(a, name) - getattr(b, name)) <= 1e-13 + 10 * c


# --- edges that mutation testing showed untested (mutation/run.py) ---------------------------------------


def test_a_force_tolerance_of_zero_is_allowed():
    assert physics.parameter_errors(physics.PlantParameters(force_tolerance=0.0)) == []
    assert physics.parameter_errors(physics.PlantParameters(force_tolerance=-1e-9)) != []


@pytest.mark.parametrize(("m", "k", "c", "named"), [
    (1e-190, 1e20, 0.0, "k/m = 1e+210"),  # a light block on a stiff spring: k/m overflows the closed forms
    (1e-190, 1e-200, 1e-80, "c/2m = 5e+109"),  # c/2m overflows, k/m is tiny
])
def test_parameters_whose_rates_overflow_are_refused_with_the_rates(m, k, c, named):
    errors = physics.parameter_errors(physics.PlantParameters(m=m, k=k, c=c))
    assert len(errors) == 1 and named in errors[0] and "overflows" in errors[0]


def test_rates_just_below_the_overflow_bounds_are_accepted():
    assert physics.parameter_errors(physics.PlantParameters(m=1e-190, k=1e9, c=1e-91)) == []


def test_a_deflected_bumper_counts_in_the_starting_gap():
    """The wall is reached when x1 + x2 = delta: a start with x2 > 0 that puts the bumper beyond it is refused
    with the sum and the depth, and a compressed one (x2 < 0) that puts it exactly on the wall starts in contact."""
    params = physics.PlantParameters(delta=0.0625)
    with pytest.raises(ValueError) as refused:
        physics.initial_state(0.0625, 0.0625, 0.0, 0.0, params)
    assert "x1_start + x2_start = 0.125 puts the bumper 0.0625 m into the wall at delta = 0.0625" in str(
        refused.value)
    on_wall = physics.initial_state(0.09375, -0.03125, 1.0, 0.0, params)
    assert (on_wall.in_contact, on_wall.impacts, on_wall.x1, on_wall.x2) == (True, 1, 0.09375, -0.03125)
    assert on_wall.min_contact_force == 100.0 * 0.03125 + 2.0 * 1.0  # Fc = -k x2 + c v at the start


def test_an_elastic_contact_from_its_rest_point_lifts_off_when_the_swing_exceeds_the_push():
    """c = 0, in contact at x2 = -Q/k with speed v into the wall: Fc = Q + (k v / wn) sin(wn t), which first
    reaches zero at wn t = pi + asin(Q wn / (k v))."""
    m, k, Q, v = 1.0, 100.0, 1.0, 1.0
    params = physics.PlantParameters(m=m, k=k, c=0.0, delta=0.1)
    wn = math.sqrt(k / m)
    x2 = -Q / k
    start = physics.PlantState(params.delta - x2, x2, v, in_contact=True, impacts=1)
    _, changes = physics.advance(start, Q, 0.5, params)
    assert changes[0].kind == "lift-off"
    assert changes[0].time == pytest.approx((math.pi + math.asin(Q * wn / (k * v))) / wn, abs=1e-12)


def test_small_positive_parameters_are_valid():
    assert physics.parameter_errors(physics.PlantParameters(m=0.5, k=0.5, c=0.5, delta=-0.5)) == []


def test_rates_of_exactly_the_bounds_are_refused():
    """Allowed: k/m < 1e200 and c/2m < 1e100; k/m = 1e200 and c/2m = 1e100 are not."""
    assert physics.parameter_errors(physics.PlantParameters(m=1.0, k=1e200, c=0.0)) != []
    assert physics.parameter_errors(physics.PlantParameters(m=1.0, k=1.0, c=2e100)) != []


def test_in_contact_the_gap_is_zero_and_the_energy_counts_the_spring():
    state = physics.PlantState(PAPER.delta + 0.01, -0.01, 0.5, in_contact=True, impacts=1)
    assert physics.gap(state, PAPER) == 0.0
    assert physics.mechanical_energy(state, PAPER) == pytest.approx(0.5 * 0.25 + 0.5 * 100.0 * 1e-4, rel=1e-15)


def test_at_lift_off_the_bumper_leaves_with_no_force_and_then_relaxes():
    """The contact opens where Fc = -k x2 + c v = 0, so the free bumper starts at x2 = c v / k and relaxes as
    exp(-k t / c); with Q = 0 the block keeps its speed."""
    start = physics.PlantState(PAPER.delta, 0.0, 0.8, in_contact=True, impacts=1)
    end, changes = physics.advance(start, 0.0, 0.5, PAPER)
    assert [change.kind for change in changes] == ["lift-off"]
    after = 0.5 - changes[0].time
    assert not end.in_contact
    assert end.x2 == pytest.approx(PAPER.c * end.v / PAPER.k * math.exp(-PAPER.k / PAPER.c * after), rel=1e-12)
    assert physics.gap(end, PAPER) == pytest.approx(PAPER.delta - end.x1 - end.x2, abs=1e-15)


def test_a_compressed_elastic_bumper_released_from_rest_lifts_off_at_a_quarter_period():
    """c = 0, Q = 0, x2(0) < 0, v = 0: Fc = -k x2(0) cos(wn t), zero at wn t = pi / 2."""
    params = physics.PlantParameters(c=0.0, delta=0.1)
    start = physics.PlantState(0.11, -0.01, 0.0, in_contact=True, impacts=1)
    _, changes = physics.advance(start, 0.0, 0.5, params)
    assert changes[0].kind == "lift-off"
    assert changes[0].time == pytest.approx(math.pi / 2 / 10.0, abs=1e-12)


def test_a_critically_damped_impact_lifts_off_at_c_over_k():
    """c = 2 sqrt(k m), Q = 0: x2 = -v t exp(-wn t), so Fc = v exp(-wn t) (c - k t), zero at t = c / k."""
    params = physics.PlantParameters(m=1.0, k=100.0, c=20.0, delta=0.1)
    start = physics.PlantState(0.1, 0.0, 1.0, in_contact=True, impacts=1)
    _, changes = physics.advance(start, 0.0, 1.0, params)
    assert [change.kind for change in changes] == ["lift-off"]
    assert changes[0].time == pytest.approx(0.2, abs=1e-12)


def test_an_overdamped_impact_with_no_push_lifts_off_where_its_closed_form_says():
    """x2 = A (exp(r1 t) - exp(r2 t)): Fc = 0 where exp((r1 - r2) t) = (k + c r2) / (k + c r1)."""
    m, k, c = 1.0, 100.0, 40.0
    params = physics.PlantParameters(m=m, k=k, c=c, delta=0.1)
    sigma, mu = c / (2 * m), math.sqrt((c / (2 * m)) ** 2 - k / m)
    r1, r2 = -sigma + mu, -sigma - mu
    start = physics.PlantState(0.1, 0.0, 1.0, in_contact=True, impacts=1)
    _, changes = physics.advance(start, 0.0, 1.0, params)
    assert [change.kind for change in changes] == ["lift-off"]
    assert changes[0].time == pytest.approx(math.log((k + c * r2) / (k + c * r1)) / (r1 - r2), abs=1e-12)


def test_a_block_at_rest_on_the_wall_under_a_small_push_stays_in_contact():
    """Fc = 0 and rising at c Q / m = 0.2 N/s: the contact closes, and Fc rises towards Q."""
    Q = 0.1
    start = physics.initial_state(PAPER.delta, 0.0, 0.0, Q, PAPER)
    assert (start.in_contact, start.impacts) == (True, 1)
    end, changes = physics.advance(start, Q, 20.0, PAPER)
    assert changes == [] and physics.contact_force(end, PAPER) == pytest.approx(Q, rel=1e-6)


def test_an_elastic_impact_on_a_soft_spring_lifts_off_after_half_a_period():
    """omega_n < 1 rad/s (k = 0.25, m = 1): the impact lasts pi / omega_n = 2 pi s."""
    params = physics.PlantParameters(m=1.0, k=0.25, c=0.0, delta=0.1)
    start = physics.PlantState(0.1, 0.0, 1.0, in_contact=True, impacts=1)
    _, changes = physics.advance(start, 0.0, 10.0, params)
    assert [change.kind for change in changes] == ["lift-off"]
    assert changes[0].time == pytest.approx(2 * math.pi, abs=1e-11)


def test_a_free_plant_reports_its_gap_as_delta_minus_x1_minus_x2():
    state = physics.PlantState(0.0625, 0.015625, 0.0, in_contact=False)
    assert physics.gap(state, PAPER) == PAPER.delta - 0.0625 - 0.015625


@pytest.mark.parametrize("x1", [0.0, 0.4])
def test_a_step_ending_within_round_off_before_the_wall_ends_in_contact(x1):
    """c = 0, v = 1 m/s towards the wall at delta = 0.5 m: a step that ends 3e-16 m short of the touch says
    "in contact" (within the round-off of delta - x1 - x2, 4 eps (|delta| + |x1| + |x2|)), wherever the block
    started."""
    params = physics.PlantParameters(c=0.0, delta=0.5)
    start = physics.initial_state(x1, 0.0, 1.0, 0.0, params)
    end, changes = physics.advance(start, 0.0, (0.5 - x1) - 3e-16, params)
    assert (end.in_contact, end.impacts, [change.kind for change in changes]) == (True, 1, ["contact"])


@pytest.mark.parametrize("c", [2.0, 20.0, 50.0])  # under-, critically and overdamped
def test_a_contact_at_rest_under_its_push_reports_the_push_as_its_smallest_force(c):
    params = physics.PlantParameters(c=c, delta=0.1)
    Q = 5.0
    start = physics.PlantState(0.1 + Q / 100.0, -Q / 100.0, 0.0, in_contact=True, impacts=1)
    end, changes = physics.advance(start, Q, 0.5, params)
    assert changes == [] and end.in_contact
    assert end.min_contact_force == pytest.approx(Q, rel=1e-12)


def test_after_a_bounce_the_smallest_contact_force_is_zero():
    start = physics.PlantState(PAPER.delta, 0.0, 0.8, in_contact=True, impacts=1)
    end, changes = physics.advance(start, 0.0, 0.5, PAPER)
    assert [change.kind for change in changes] == ["lift-off"] and end.min_contact_force == 0.0


@pytest.mark.parametrize("name", ["x1_start", "x2_start", "v_start"])
def test_a_start_value_that_is_not_finite_is_refused_by_name(name):
    values = {"x1_start": 0.0, "x2_start": 0.0, "v_start": 0.0, name: math.nan}
    with pytest.raises(ValueError, match=f"{name} = nan is not finite"):
        physics.initial_state(values["x1_start"], values["x2_start"], values["v_start"], 0.0, PAPER)


@pytest.mark.parametrize(("c", "x2_after"), [(2.0, 0.01), (0.0, 0.0)])
def test_a_free_start_keeps_its_deflection_unless_the_bumper_relaxes_at_once(c, x2_after):
    state = physics.initial_state(0.0, 0.01, 0.0, 0.0, physics.PlantParameters(c=c))
    assert (state.in_contact, state.x2) == (False, x2_after)


def test_the_longest_step_is_1e5_half_periods_of_the_contact_oscillation():
    """omega_d = pi rad/s (m = 1, k = pi^2, c = 0): one half period per second."""
    params = physics.PlantParameters(m=1.0, k=math.pi**2, c=0.0)
    assert math.sqrt(params.k) == math.pi
    assert physics.step_errors(params, 1e5) == []
    refused = physics.step_errors(params, 100000.5)
    assert len(refused) == 1 and "spans 1e+05 half-periods" in refused[0] and "at most 100000" in refused[0]


def test_a_relaxing_bumper_that_left_the_wall_touches_again_where_the_gap_closes():
    """Free flight from the wall with the bumper deflected (x2 = 0.02 m, relaxing at k/c = 50 1/s) and the
    block moving on at 0.5 m/s: gap(t) = -0.5 t + 0.02 (1 - exp(-50 t)) first opens, then closes again."""
    start = physics.PlantState(PAPER.delta - 0.02, 0.02, 0.5, in_contact=False, gap=0.0)

    def gap(t):
        return -0.5 * t + 0.02 * (1.0 - math.exp(-50.0 * t))

    lo, hi = 0.02, 0.05  # gap(lo) > 0 > gap(hi): bisection, independent of the plant's root finder
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if gap(mid) > 0.0 else (lo, mid)
    _, changes = physics.advance(start, 0.0, 0.1, PAPER)
    assert [change.kind for change in changes] == ["contact"]
    assert changes[0].time == pytest.approx(lo, abs=1e-12)


def test_a_bumper_pressed_with_exactly_the_tolerance_and_moving_off_does_not_start_in_contact():
    """force_tolerance = 1 N, Fc = -k x2 = 1 N but falling (v < 0, c = 0): the contact does not close."""
    params = physics.PlantParameters(k=128.0, c=0.0, delta=0.125, force_tolerance=1.0)  # binary fractions: exact
    x2 = -0.0078125  # Fc = -k x2 = 1 N exactly
    state = physics.initial_state(0.125 - x2, x2, -0.1, 0.0, params)
    assert (state.in_contact, state.impacts) == (False, 0)
    pressing = physics.initial_state(0.125 - x2, x2, 0.1, 0.0, params)  # the same, rising: in contact
    assert (pressing.in_contact, pressing.impacts) == (True, 1)


def test_the_smallest_force_at_an_impact_is_the_damper_force_at_onset():
    """Fc jumps to c v at the touch (x2 = 0) and rises from there; just after a touch at 1 m/s, c = 2: 2 N."""
    start = physics.PlantState(0.0, 0.0, 1.0, in_contact=False)
    end, changes = physics.advance(start, 0.0, 0.1 + 1e-9, PAPER)
    assert [change.kind for change in changes] == ["contact"]
    assert end.min_contact_force == pytest.approx(2.0, abs=1e-6)


def test_the_plain_functions_default_to_the_fmus_parameter_defaults():
    plant_fmu = model_module("ContactPlant")
    defaults = physics.PlantParameters()
    for name in ("m", "k", "c", "delta", "force_tolerance"):
        assert getattr(defaults, name) == plant_fmu.PARAMETERS[name][0], name


def test_an_overdamped_plant_takes_a_step_of_any_length():
    """No oscillation, no zeros to follow one by one: no half-period limit (steps of 1e6 s)."""
    assert physics.step_errors(physics.PlantParameters(c=50.0), 1e6) == []
    assert physics.step_errors(physics.PlantParameters(c=2.0), 1e6) != []


def test_a_heavily_damped_bumper_creeping_onto_the_wall_does_not_stay_on_it():
    """c = 30 > 2 sqrt(k m), v = 1e-8 m/s: Fc = c v is within the tolerance and falls (at (k - c^2 / m) v < 0),
    so the touch does not close the contact."""
    params = physics.PlantParameters(c=30.0)
    state = physics.initial_state(0.1, 0.0, 1e-8, 0.0, params)
    assert (state.in_contact, state.impacts) == (False, 0)

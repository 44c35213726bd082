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
    [("m", 0.0, "m > 0"), ("k", -1.0, "k > 0"), ("c", -0.1, "c >= 0"), ("delta", math.nan, "finite"),
     ("m", math.inf, "finite")],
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


@pytest.mark.parametrize("c", [0.0, 2.0])
def test_a_block_at_rest_on_the_wall_pushed_into_it_stays_in_contact(c):
    """Bumper on the wall, block at rest, Q > 0: the force rises (for c = 0 only its second derivative is not
    zero) and the contact closes; the block does not pass through the wall.  Closed form for c = 0:
    x2 = -(Q/k)(1 - cos(omega t)), Fc = Q (1 - cos(omega t)) >= 0."""
    params = physics.PlantParameters(m=1.0, k=100.0, c=c, delta=0.1)
    Q = 2.0
    state = physics.initial_state(0.1, 0.0, 0.0, Q, params)
    assert state.in_contact
    for _ in range(100):
        state, _ = physics.advance(state, Q, 0.01, params)
        assert state.in_contact and abs(params.delta - state.x1 - state.x2) <= 1e-12
    if c == 0.0:
        assert state.x2 == pytest.approx(-(Q / 100.0) * (1 - math.cos(10.0 * 1.0)), abs=1e-12)
    assert state.impacts == 1

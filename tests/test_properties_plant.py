"""Properties of the plant under random valid parameters (hypothesis, the fixed profile of conftest.py)."""

from __future__ import annotations

import math
from dataclasses import replace

from hypothesis import assume, given
from hypothesis import strategies as st

from harness.fmu_sources import model_module

physics = model_module("contact_plant_physics")
plant_slave = model_module("ContactPlant")

masses = st.floats(0.1, 10.0)
stiffnesses = st.floats(10.0, 1000.0)
dampings = st.floats(0.0, 40.0)
offsets = st.floats(0.01, 0.3)
speeds = st.floats(-1.0, 5.0)
forces = st.floats(-20.0, 20.0)
steps = st.sampled_from([3.7e-3, 1e-2, 0.05, 0.1])


def trajectory(params, state, Q, step, n_steps):
    states = [state]
    for _ in range(n_steps):
        state, _ = physics.advance(state, Q, step, params)
        states.append(state)
    return states


@given(m=masses, k=stiffnesses, c=dampings, delta=offsets, v=speeds, Q=forces, step=steps)
def test_contact_force_is_never_negative_and_in_contact_means_on_the_wall(m, k, c, delta, v, Q, step):
    params = physics.PlantParameters(m=m, k=k, c=c, delta=delta)
    states = trajectory(params, physics.initial_state(0.0, 0.0, v, Q, params), Q, step, round(1.0 / step))
    scale = abs(Q) + k * delta + c * (abs(v) + 1.0)
    for state in states:
        force = physics.contact_force(state, params)
        if state.in_contact:
            assert force >= -params.force_tolerance - 1e-12 * scale
            assert state.min_contact_force >= -params.force_tolerance - 1e-12 * scale
            assert abs(state.x1 + state.x2 - delta) <= 1e-14 * (1.0 + abs(state.x1) + abs(state.x2))
        else:
            assert force == 0.0
            assert physics.gap(state, params) >= -1e-15 * (1.0 + abs(state.x1))


@given(m=masses, k=stiffnesses, delta=offsets, v=st.floats(0.05, 5.0), step=steps)
def test_elastic_impacts_conserve_energy(m, k, delta, v, step):
    params = physics.PlantParameters(m=m, k=k, c=0.0, delta=delta)
    start = physics.initial_state(0.0, 0.0, v, 0.0, params)
    states = trajectory(params, start, 0.0, step, round(2.0 / step))
    energy = physics.mechanical_energy(start, params)
    assert states[-1].impacts >= 1 or delta / v >= 2.0 - 1e-9
    for state in states:
        assert abs(physics.mechanical_energy(state, params) - energy) <= 1e-9 * energy


@given(m=masses, k=stiffnesses, c=st.floats(0.01, 40.0), delta=offsets, v=speeds, Q=forces, step=steps)
def test_damped_energy_never_grows_beyond_the_work_of_q(m, k, c, delta, v, Q, step):
    params = physics.PlantParameters(m=m, k=k, c=c, delta=delta)
    start = physics.initial_state(0.0, 0.0, v, Q, params)
    energy = physics.mechanical_energy(start, params)
    scale = energy + abs(Q) * (delta + 1.0) + 1e-3
    for state in trajectory(params, start, Q, step, round(1.0 / step)):
        work = Q * (state.x1 - start.x1)
        assert physics.mechanical_energy(state, params) <= energy + work + 1e-9 * scale


def _decided_by_rounding(params, v, Q, step, force_change):
    """Whether the mode flags of the trajectory change when force_tolerance moves by ``force_change``: a dip
    of the contact force to -force_tolerance within round-off, a tie."""
    def flags(tolerance):
        changed = replace(params, force_tolerance=tolerance)
        return [(state.in_contact, state.impacts) for state in
                trajectory(changed, physics.initial_state(0.0, 0.0, v, Q, changed), Q, step, round(0.5 / step))]

    return flags(max(params.force_tolerance - force_change, 0.0)) != flags(params.force_tolerance + force_change)


@given(m=masses, k=stiffnesses, c=dampings, delta=offsets, v=speeds, Q=forces, step=steps,
       force_tolerance=st.sampled_from([0.0, 1e-6, 1e-3, 0.1]))
def test_a_step_and_seven_substeps_agree(m, k, c, delta, v, Q, step, force_tolerance):
    """States agree to 1e-10 at common instants; the mode flags too, except at an instant within 1e-12 s of
    a mode change, where rounding decides on which side of it the instant falls.  (Large force tolerances
    widen the window in which a step could end between Fc = 0 and Fc = -force_tolerance.)  A contact whose
    force dips to exactly -force_tolerance (to round-off) is a tie that rounding decides: such an example
    (Hypothesis found m = 0.1, k = 10, c = 0, v = 0.1, force_tolerance = 0.1, where the dip is -sqrt(k m) v)
    is not one this property can judge."""
    params = physics.PlantParameters(m=m, k=k, c=c, delta=delta, force_tolerance=force_tolerance)
    scale = abs(Q) + k * delta + c * (abs(v) + 1.0)
    coarse = fine = physics.initial_state(0.0, 0.0, v, Q, params)
    for _ in range(round(0.5 / step)):
        coarse, changes = physics.advance(coarse, Q, step, params)
        near_a_change = any(abs(change.time - step) < 1e-12 for change in changes)
        for substep in range(7):
            fine, changes = physics.advance(fine, Q, step / 7, params)
            near_a_change |= substep == 6 and any(abs(change.time - step / 7) < 1e-12 for change in changes)
        if not near_a_change and (coarse.in_contact, coarse.impacts) != (fine.in_contact, fine.impacts):
            assume(not _decided_by_rounding(params, v, Q, step, 1e-9 * scale))
            raise AssertionError(f"flags differ: one step {coarse}, seven sub-steps {fine}")
        for name in ("x1", "x2", "v"):
            assert abs(getattr(coarse, name) - getattr(fine, name)) <= 1e-10 * (1.0 + abs(getattr(fine, name)))


def make_slave(**parameters):
    slave = plant_slave.ContactPlant(instance_name="property")
    for name, value in parameters.items():
        setattr(slave, name, value)
    slave.setup_experiment(0.0)
    slave.enter_initialization_mode()
    slave.exit_initialization_mode()
    return slave


@given(m=masses, k=stiffnesses, c=dampings, delta=offsets, v=speeds, Q=forces,
       first=st.lists(st.floats(1e-4, 0.2), min_size=1, max_size=5),
       then=st.lists(st.tuples(st.floats(1e-4, 0.2), forces), min_size=1, max_size=8))
def test_get_state_steps_set_state_same_steps_is_bit_identical(m, k, c, delta, v, Q, first, then):
    slave = make_slave(m=m, k=k, c=c, delta=delta, v_start=v, Q=Q)
    t = 0.0
    for h in first:
        assert slave.do_step(t, h)
        t += h
    saved = slave._get_fmu_state()
    outputs = []
    for attempt in range(2):
        if attempt:
            slave._set_fmu_state(saved)
        time = t
        for h, force in then:
            slave.Q = force
            assert slave.do_step(time, h)
            time += h
        outputs.append([slave.vars[vr].getter() for vr in slave.vars])
    assert outputs[0] == outputs[1]
    assume(not any(isinstance(x, float) and math.isnan(x) for x in outputs[0]))

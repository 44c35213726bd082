"""The plant as Model Exchange: right-hand side, event indicators and event rules, as pure functions.

The host integrates the continuous states ``(x1, x2, v)``; the mode (``in_contact``), ``impacts`` and the
smallest contact force since the last onset are discrete states, changed only at events by
``event_update``.  The rules are those of the exact physics (``contact_plant_physics``, which the
Co-Simulation interface integrates in closed form):

* Free flight: ``x1' = v``, ``v' = Q/m``, ``x2' = -(k/c) x2``.  With ``c = 0`` (or a ``c`` so small that
  ``k/c`` overflows) the bumper relaxes at once: ``x2 = 0`` is kept as a state with ``x2' = 0``.
* Contact: ``x1' = v``, ``x2' = -v``, ``v' = (k x2 - c v + Q)/m`` (so ``x1 + x2 = delta`` is kept).
* Contact onset where the gap ``delta - x1 - x2`` reaches 0 and the contact closes
  (``contact_closes``: a force above ``force_tolerance``, or one within it and rising): the bumper is put
  on the wall, ``x1 = delta - x2``, and ``impacts`` counts it.
* Lift-off where ``Fc`` reaches 0 falling, if the dip it starts goes below ``-force_tolerance`` with ``Q``
  held (``dip_minimum``, from the contact mode's closed form; the Co-Simulation interface decides the
  same way on the same dip): ``x2 = c v / k`` exactly (``Fc = 0``), ``x1`` so that the gap is just above 0.
  A shallower dip (a graze) keeps the contact; so does a dip when ``Q`` changes inside it, unless the
  new ``Q`` deepens it below ``-force_tolerance``.

Event indicators (an event where one changes between ``> 0`` and ``<= 0``), each constant in the mode
where it plays no part, so that it cannot change sign there:

* ``onset``: the gap in free flight, 1 in contact;
* ``lift_off``: ``Fc`` in contact, 1 in free flight;
* ``force_extremum``: ``dFc/dt`` in contact, 1 in free flight.  Between two of its events ``Fc`` is
  monotone, so the smallest force since the last event is ``min(Fc at that event, Fc now)``: ``Fc_min``
  is exact in continuous time, whatever the host samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from contact_plant_physics import (
    Oscillator,
    PlantParameters,
    PlantState,
    contact_closes,
    contact_force,
    lift_off_deflection,
    relaxation_rate,
)

STATES = ("x1", "x2", "v")  # the continuous states, in this order
# Their nominal values (m, m, m/s): the paper's plant moves on the scale of centimetres.  Hosts scale their
# absolute tolerance with them (FMPy: nominal x relative tolerance); with 1 instead, FMPy's CVode at a
# relative tolerance of 1e-10 places the third onset of the paper's Fig. 2 1.7e-8 s late, with 0.01 3.6e-9 s.
STATE_NOMINALS = (0.01, 0.01, 0.01)
INDICATORS = ("onset", "lift_off", "force_extremum")  # the event indicators, in this order


@dataclass(frozen=True)
class EventOutcome:
    state: PlantState
    change: str | None  # "contact", "lift-off" or None


def continuous_state(x1: float, x2: float, v: float, state: PlantState) -> PlantState:
    """``state`` with the host's values of the continuous states (the gap is computed from them)."""
    return replace(state, x1=x1, x2=x2, v=v, gap=None)


def derivatives(state: PlantState, Q: float, params: PlantParameters) -> tuple[float, float, float]:
    """``(x1', x2', v')`` in the state's mode."""
    if state.in_contact:
        return state.v, -state.v, (params.k * state.x2 - params.c * state.v + Q) / params.m
    rate = relaxation_rate(params)
    return state.v, (-rate * state.x2 if rate is not None else 0.0), Q / params.m


def force_rate(state: PlantState, Q: float, params: PlantParameters) -> float:
    """dFc/dt in contact: ``Fc = -k x2 + c v`` with the contact mode's ``x2' = -v``, ``m v' = k x2 - c v + Q``."""
    return params.k * state.v + params.c * (params.k * state.x2 - params.c * state.v + Q) / params.m


def event_indicators(state: PlantState, Q: float, params: PlantParameters) -> tuple[float, float, float]:
    """``(onset, lift_off, force_extremum)``, see the module docstring."""
    if state.in_contact:
        return 1.0, contact_force(state, params), force_rate(state, Q, params)
    return params.delta - state.x1 - state.x2, 1.0, 1.0


def smallest_force(state: PlantState, params: PlantParameters) -> float:
    """Fc_min between events: the force is monotone since the last one (module docstring)."""
    if not state.in_contact:
        return state.min_contact_force
    return min(state.min_contact_force, contact_force(state, params))


def dip_minimum(state: PlantState, Q: float, params: PlantParameters) -> float:
    """The smallest contact force ahead, until Fc next stops falling, with ``Q`` held (in contact).

    ``Fc = Q + w`` with ``w`` a homogeneous solution of the contact mode (as in the physics' lift-off
    search); its extrema are the zeros of ``w'``, also a homogeneous solution, known in closed form."""
    oscillator = Oscillator.of(params)
    u0, du0 = state.x2 + Q / params.k, -state.v
    ddu0 = -2.0 * oscillator.sigma * du0 - oscillator.omega_n_squared * u0
    w0 = -params.k * u0 - params.c * du0
    dw0 = -params.k * du0 - params.c * ddu0
    if dw0 >= 0.0:
        return Q + w0  # not falling: this is the bottom
    ddw0 = -2.0 * oscillator.sigma * dw0 - oscillator.omega_n_squared * w0
    w2 = oscillator.omega_d_squared
    horizon = 2.0 * math.pi / math.sqrt(w2) if w2 > 0.0 else math.inf
    extrema = oscillator.zeros(dw0, ddw0, horizon)
    if not extrema:
        return Q  # falls monotonically towards the steady state Fc = Q
    return Q + oscillator.solution(w0, dw0, extrema[0])[0]


def lift_off(state: PlantState, params: PlantParameters) -> PlantState:
    """The state just after the contact opens: ``x2 = c v / k`` (where Fc = 0, as the physics sets it) and
    the block where the gap is the smallest positive value, so that the onset indicator starts above 0."""
    x2 = lift_off_deflection(state.v, params)
    x1 = params.delta - x2
    while params.delta - x1 - x2 <= 0.0:
        x1 = math.nextafter(x1, -math.inf)
    return replace(state, x1=x1, x2=x2, in_contact=False, gap=None,
                   min_contact_force=min(state.min_contact_force, 0.0))


def onset(state: PlantState, params: PlantParameters) -> PlantState:
    """The state just after a contact onset: the bumper on the wall, one impact more."""
    return replace(state, x1=params.delta - state.x2, in_contact=True, impacts=state.impacts + 1,
                   min_contact_force=-params.k * state.x2 + params.c * state.v, gap=None)


def event_update(state: PlantState, Q: float, params: PlantParameters) -> EventOutcome:
    """The discrete-state update at an event (any event: the rules look at the state only)."""
    if state.in_contact:
        force = contact_force(state, params)
        state = replace(state, min_contact_force=min(state.min_contact_force, force))
        if force <= 0.0 and dip_minimum(state, Q, params) < -params.force_tolerance:
            return EventOutcome(lift_off(state, params), "lift-off")
        return EventOutcome(state, None)
    if params.delta - state.x1 - state.x2 <= 0.0 and contact_closes(state, Q, params):
        return EventOutcome(onset(state, params), "contact")
    return EventOutcome(state, None)

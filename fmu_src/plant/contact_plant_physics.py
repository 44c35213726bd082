"""Exact piecewise-linear dynamics of the approach-and-touch plant (the paper's Section 2, eqs. (1)-(7)).

A block of mass ``m`` at ``x1`` with velocity ``v`` carries a massless bumper on a spring ``k`` and a damper
``c``; ``x2`` is the bumper's position relative to the block.  The wall stands where ``x1 + x2 = delta``.

* Free flight (gap = delta - x1 - x2 > 0): ``m dv/dt = Q`` and the massless bumper relaxes,
  ``c dx2/dt = -k x2`` (with ``c = 0`` it sits at ``x2 = 0``).
* Contact (gap = 0): ``dx2/dt = -v`` and ``m dv/dt = k x2 - c v + Q``, i.e. ``m x2'' + c x2' + k x2 = -Q``.
  The contact force is ``Fc = -k x2 - c x2' = -k x2 + c v``; the contact holds while ``Fc > 0``.

With ``Q`` constant over an interval both modes have closed-form solutions, so a step is integrated exactly:
every mode change inside it is located by bracketed root finding on those closed forms (each event function
is first cut into monotone pieces at the analytically known zeros of its derivative, so no crossing can
hide between samples), and the rest of the step continues in the new mode.

Round-off at grazing: when a designed schedule makes the contact force only touch zero (the paper's 4-step
strategy) the computed minimum lands within round-off of zero on either side.  The contact therefore opens
only where ``Fc`` would fall below ``-force_tolerance``; above that it stays closed (as if the wall held the
bumper with at most ``force_tolerance`` of adhesion) and the reported force is the computed one.  Likewise a
touch of the wall with an approach speed whose impact force ``c * v_rel`` does not exceed
``force_tolerance`` is a grazing touch, not an impact.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, replace

from contact_plant_roots import brent_root

ROOT_TIME_TOLERANCE = 1e-14  # absolute, s; with the 4 eps relative tolerance the located instant is good to ~1e-13 s
MAX_MODE_CHANGES_PER_STEP = 10_000
MAX_HALF_PERIODS_PER_STEP = 1e5  # of the contact oscillation, each a candidate zero of the force (step_errors)
MAX_RATE = 1e200  # k/m [1/s^2]; (c/2m)^2 too: beyond, the closed forms' squares overflow (parameter_errors)
EPSILON = sys.float_info.epsilon


def _touching_tolerance(delta: float, x1: float, x2: float) -> float:
    """How close to zero a gap computed as delta - x1 - x2 is "on the wall" (round-off of that sum)."""
    return 4.0 * EPSILON * (abs(delta) + abs(x1) + abs(x2))


@dataclass(frozen=True)
class PlantParameters:
    m: float = 1.0
    k: float = 100.0
    c: float = 2.0
    delta: float = 0.1
    force_tolerance: float = 1e-6


@dataclass(frozen=True)
class PlantState:
    x1: float
    x2: float
    v: float
    in_contact: bool
    impacts: int = 0
    min_contact_force: float = math.inf  # smallest Fc since the last contact onset (exact, not sampled)
    # The gap, carried in free flight in increment form so that a gap just opening is exact to its own
    # precision rather than to that of delta - x1 - x2; None: take delta - x1 - x2.
    gap: float | None = None


@dataclass(frozen=True)
class ModeChange:
    """A mode change located inside a step: ``time`` is measured from the start of the step."""

    time: float
    kind: str  # "contact" (onset, an impact) or "lift-off"


PARAMETER_RULES = {
    "m": ("m > 0", lambda value: value > 0),
    "k": ("k > 0", lambda value: value > 0),
    "c": ("c >= 0", lambda value: value >= 0),
    "delta": ("any finite value", lambda value: True),
    "force_tolerance": ("force_tolerance >= 0", lambda value: value >= 0),
}


def parameter_errors(params: PlantParameters) -> list[str]:
    """Messages naming each invalid parameter, its value and the allowed range (empty when all are valid)."""
    errors = []
    for name, (allowed, is_valid) in PARAMETER_RULES.items():
        value = getattr(params, name)
        if not math.isfinite(value):
            errors.append(f"{name} = {value!r} is not finite; allowed: {allowed}")
        elif not is_valid(value):
            errors.append(f"{name} = {value!r} is out of range; allowed: {allowed}")
    if not errors:
        rate, damping = params.k / params.m, params.c / (2.0 * params.m)
        if not (rate < MAX_RATE and damping < math.sqrt(MAX_RATE)):
            errors.append(f"k = {params.k!r}, c = {params.c!r} with m = {params.m!r} give k/m = {rate!r} and "
                          f"c/2m = {damping!r}, where the contact's closed-form solution overflows; allowed: "
                          f"k/m < {MAX_RATE:g} 1/s^2 and c/2m < {math.sqrt(MAX_RATE):g} 1/s")
    return errors


def step_errors(params: PlantParameters, step: float) -> list[str]:
    """Why a communication step of this size cannot be integrated (empty when it can): the contact mode's
    oscillation is followed zero by zero, so a step may span at most MAX_HALF_PERIODS_PER_STEP of them."""
    omega_d = math.sqrt(max(Oscillator.of(params).omega_d_squared, 0.0))
    half_periods = omega_d * step / math.pi
    if half_periods > MAX_HALF_PERIODS_PER_STEP:
        return [f"a step of {step!r} s spans {half_periods:.3g} half-periods of the contact oscillation "
                f"({omega_d:.3g} rad/s with m = {params.m!r}, k = {params.k!r}, c = {params.c!r}); "
                f"allowed: at most {MAX_HALF_PERIODS_PER_STEP:g}: a smaller step or a softer k"]
    return []


def relaxation_rate(params: PlantParameters) -> float | None:
    """k/c, the rate at which a free bumper relaxes; None where it relaxes at once (c = 0, or c so small
    that k/c overflows)."""
    if params.c == 0.0:
        return None
    rate = params.k / params.c
    return rate if math.isfinite(rate) else None


def lift_off_deflection(v: float, params: PlantParameters) -> float:
    """x2 at the instant the contact opens, where Fc = -k x2 + c v = 0: ``c v / k`` exactly.

    The contact solution gives x2 there only to its own round-off (about 1e-18 m), which for a bumper that
    relaxes much faster than that (c/k tiny) is far from ``c v / k``: its relaxation would push it straight
    back into the wall.  With the exact value the gap opens at zero rate, as it does in the model."""
    return params.c * v / params.k if relaxation_rate(params) is not None else 0.0


def gap(state: PlantState, params: PlantParameters) -> float:
    if state.in_contact:
        return 0.0
    return params.delta - state.x1 - state.x2 if state.gap is None else state.gap


def contact_force(state: PlantState, params: PlantParameters) -> float:
    """Eq. (4) in contact, ``Fc = -k x2 - c x2' = -k x2 + c v``; zero while apart."""
    if not state.in_contact:
        return 0.0
    return -params.k * state.x2 + params.c * state.v


def mechanical_energy(state: PlantState, params: PlantParameters) -> float:
    """Kinetic energy of the block plus the energy stored in the sensor spring."""
    return 0.5 * params.m * state.v**2 + 0.5 * params.k * state.x2**2


def initial_state(x1: float, x2: float, v: float, Q: float, params: PlantParameters) -> PlantState:
    """The state at the start time; raises ``ValueError`` if it cannot be a state of this plant.

    With the bumper on the wall (gap 0) and a contact that closes under ``Q`` (see ``contact_closes``) the
    plant starts in contact, and that contact counts as its first (``impacts = 1``).  With ``c = 0`` a free
    bumper sits at ``x2 = 0`` at once.
    """
    for name, value in (("x1_start", x1), ("x2_start", x2), ("v_start", v)):
        if not math.isfinite(value):
            raise ValueError(f"{name} = {value!r} is not finite; allowed: any finite value")
    start_gap = params.delta - x1 - x2
    if start_gap < -_touching_tolerance(params.delta, x1, x2):
        raise ValueError(
            f"x1_start + x2_start = {x1 + x2!r} puts the bumper {-start_gap!r} m into the wall at "
            f"delta = {params.delta!r}; allowed: x1_start + x2_start <= delta"
        )
    if start_gap <= 0.0 and contact_closes(PlantState(x1, x2, v, False), Q, params):
        return PlantState(params.delta - x2, x2, v, in_contact=True, impacts=1,
                          min_contact_force=-params.k * x2 + params.c * v)
    if relaxation_rate(params) is None:
        x2 = 0.0
    return PlantState(x1, x2, v, in_contact=False)


# --- closed-form solutions of the two modes -------------------------------------------------------------


def _damped_basis(t: float, sigma: float, omega_d_squared: float) -> tuple[float, float]:
    """``(exp(-sigma t) C(t), exp(-sigma t) S(t))`` for the homogeneous solutions of the contact mode.

    ``C`` and ``S`` solve ``u'' = -omega_d^2 u`` with ``C(0) = 1, C'(0) = 0`` and ``S(0) = 0, S'(0) = 1``:
    cos and sin/omega_d when underdamped, cosh and sinh/mu when overdamped, 1 and t when critically damped.
    Every solution of ``u'' + 2 sigma u' + omega_n^2 u = 0`` is ``exp(-sigma t) (u0 C + (u0' + sigma u0) S)``.
    """
    if omega_d_squared > 0.0:
        omega_d = math.sqrt(omega_d_squared)
        decay = math.exp(-sigma * t)
        return decay * math.cos(omega_d * t), decay * math.sin(omega_d * t) / omega_d
    if omega_d_squared < 0.0:
        # Written with decaying exponentials only (mu < sigma), so nothing overflows for large t.
        mu = math.sqrt(-omega_d_squared)
        slow = math.exp((mu - sigma) * t)
        fast = math.exp(-(mu + sigma) * t)
        if mu * t < 0.5:
            sinh_term = fast * math.expm1(2.0 * mu * t) / (2.0 * mu)  # no cancellation near critical damping
        else:
            sinh_term = (slow - fast) / (2.0 * mu)
        return 0.5 * (slow + fast), sinh_term
    decay = math.exp(-sigma * t)
    return decay, decay * t


@dataclass(frozen=True)
class Oscillator:
    """``u'' + 2 sigma u' + omega_n^2 u = 0`` for the contact mode: ``sigma = c/2m``, ``omega_n^2 = k/m``."""

    sigma: float
    omega_n_squared: float

    @classmethod
    def of(cls, params: PlantParameters) -> Oscillator:
        return cls(params.c / (2.0 * params.m), params.k / params.m)

    @property
    def omega_d_squared(self) -> float:
        return self.omega_n_squared - self.sigma**2

    def solution(self, u0: float, du0: float, t: float) -> tuple[float, float]:
        """Value and derivative at ``t`` of the homogeneous solution with ``u(0) = u0, u'(0) = du0``."""
        basis_c, basis_s = _damped_basis(t, self.sigma, self.omega_d_squared)
        value = u0 * basis_c + (du0 + self.sigma * u0) * basis_s
        derivative = du0 * basis_c - (self.sigma * du0 + self.omega_n_squared * u0) * basis_s
        return value, derivative

    def zeros(self, u0: float, du0: float, t_end: float) -> list[float]:
        """All zeros in ``(0, t_end)`` of the homogeneous solution with ``u(0) = u0, u'(0) = du0``."""
        slope = du0 + self.sigma * u0  # u = exp(-sigma t) (u0 C + slope S)
        w2 = self.omega_d_squared
        if w2 > 0.0:
            omega_d = math.sqrt(w2)
            if u0 == 0.0 and slope == 0.0:
                return []
            # u0 cos(wt) + (slope/w) sin(wt) = R cos(wt - phase): zeros at wt = phase + pi/2 + n pi.
            phase = math.atan2(slope / omega_d, u0)
            first = math.ceil((-phase - 0.5 * math.pi) / math.pi)
            zeros = []
            n = first
            while True:
                t = (phase + 0.5 * math.pi + n * math.pi) / omega_d
                if t >= t_end:
                    break
                if t > 0.0:
                    zeros.append(t)
                n += 1
            return zeros
        if w2 < 0.0:
            mu = math.sqrt(-w2)
            if slope == 0.0:
                return []
            ratio = -u0 * mu / slope  # tanh(mu t) = ratio
            if 0.0 < ratio < 1.0:
                t = math.atanh(ratio) / mu
                return [t] if t < t_end else []
            return []
        if slope != 0.0 and 0.0 < -u0 / slope < t_end:
            return [-u0 / slope]
        return []


def free_flight(state: PlantState, Q: float, t: float, params: PlantParameters) -> PlantState:
    x1 = state.x1 + state.v * t + 0.5 * Q / params.m * t * t
    rate = relaxation_rate(params)
    x2 = state.x2 * math.exp(-rate * t) if rate is not None else 0.0
    gap_at, _ = _free_gap_function(state, Q, params, gap(state, params))
    return replace(state, x1=x1, x2=x2, v=state.v + Q / params.m * t, in_contact=False, gap=gap_at(t))


def in_contact(state: PlantState, Q: float, t: float, params: PlantParameters) -> PlantState:
    """Contact mode: ``x2 = -Q/k + u`` with ``u`` a homogeneous solution, ``v = -x2'``, ``x1 = delta - x2``."""
    x2_rest = -Q / params.k
    u, du = Oscillator.of(params).solution(state.x2 - x2_rest, -state.v, t)
    x2 = x2_rest + u
    return replace(state, x1=params.delta - x2, x2=x2, v=-du, in_contact=True, gap=0.0)


# --- event functions, each cut into monotone pieces ---------------------------------------------------


def _free_gap_function(state: PlantState, Q: float, params: PlantParameters, start_gap: float):
    """gap(t) in free flight, written as increments from ``start_gap`` so that gap(0) is exact."""
    a = Q / params.m
    rate = relaxation_rate(params)
    if rate is not None:

        def gap_at(t: float) -> float:
            return start_gap - state.v * t - 0.5 * a * t * t - state.x2 * math.expm1(-rate * t)

        def gap_rate(t: float) -> float:
            return -state.v - a * t + rate * state.x2 * math.exp(-rate * t)

    else:

        def gap_at(t: float) -> float:
            return start_gap - state.v * t - 0.5 * a * t * t

        def gap_rate(t: float) -> float:
            return -state.v - a * t

    return gap_at, gap_rate


def _free_gap_extrema(state: PlantState, Q: float, params: PlantParameters, t_end: float, gap_rate) -> list[float]:
    """Zeros of gap'(t) in (0, t_end).  gap'' = -Q/m - (k/c)^2 x2 exp(-kt/c) is monotone, so gap' has at most
    two zeros, one on each side of the (analytic) zero of gap''."""
    a = Q / params.m
    rate = relaxation_rate(params)
    relaxation_speed = rate * state.x2 if rate is not None else 0.0  # -dx2/dt at t = 0
    if relaxation_speed == 0.0:
        return [t for t in ([-state.v / a] if a != 0.0 else []) if 0.0 < t < t_end]
    splits = [0.0]
    # exp(-rate t) at the zero of gap'', written so that rate**2 cannot overflow (tiny c: rate ~ 1e200)
    curvature_zero_factor = -(a / rate) / relaxation_speed
    if 0.0 < curvature_zero_factor < 1.0:
        t_flex = -math.log(curvature_zero_factor) / rate
        if t_flex < t_end:
            splits.append(t_flex)
    splits.append(t_end)
    zeros = []
    for lo, hi in zip(splits, splits[1:]):
        f_lo, f_hi = gap_rate(lo), gap_rate(hi)
        if f_lo == 0.0 and lo > 0.0:
            zeros.append(lo)
        elif f_lo * f_hi < 0.0:
            zeros.append(brent_root(gap_rate, lo, hi, ROOT_TIME_TOLERANCE))
    return [t for t in zeros if 0.0 < t < t_end]


def _pieces(t_end: float, interior_extrema: list[float]) -> list[tuple[float, float]]:
    cuts = [0.0, *sorted(interior_extrema), t_end]
    return [(lo, hi) for lo, hi in zip(cuts, cuts[1:]) if hi > lo]


def contact_closes(state: PlantState, Q: float, params: PlantParameters) -> bool:
    """Whether a bumper touching the wall in ``state`` stays on it (the contact mode is consistent).

    It does if the contact force it would carry is positive, or zero and rising (an elastic ``c = 0`` impact),
    or zero, not changing and about to rise (a block at rest on the wall, pushed into it: its second
    derivative).  This is the dual of the gap opening: at a touch, ``gap'' = -Fc'/c``, so a touch that the free
    flight would leave is one the contact mode rejects.
    """
    force = -params.k * state.x2 + params.c * state.v
    if force > params.force_tolerance:
        return True
    acceleration = (params.k * state.x2 - params.c * state.v + Q) / params.m  # of the block, in contact
    force_rate = params.k * state.v + params.c * acceleration
    if force_rate == 0.0:  # at rest on the wall: the force rises if the block is pushed into it (d2Fc/dt2 > 0)
        jerk = (-params.k * state.v - params.c * acceleration) / params.m
        return force >= -params.force_tolerance and params.k * acceleration + params.c * jerk > 0.0
    return force >= -params.force_tolerance and force_rate > 0.0


def _next_contact_onset(state: PlantState, Q: float, t_end: float, params: PlantParameters) -> float | None:
    start_gap = gap(state, params)
    touching_tolerance = _touching_tolerance(params.delta, state.x1, state.x2)
    gap_at, gap_rate = _free_gap_function(state, Q, params, start_gap)
    for lo, hi in _pieces(t_end, _free_gap_extrema(state, Q, params, t_end, gap_rate)):
        gap_lo, gap_hi = gap_at(lo), gap_at(hi)
        if gap_lo <= touching_tolerance and gap_hi < gap_lo:
            t_touch = lo  # on the wall already and moving into it
        elif gap_lo > touching_tolerance and gap_hi <= touching_tolerance:
            # reaching the wall: at the end of the piece if it ends within round-off of it (so that a step
            # ending on the touch says "in contact" whatever the rounding), else where the gap vanishes
            t_touch = hi if gap_hi >= 0.0 else brent_root(gap_at, lo, hi, ROOT_TIME_TOLERANCE)
        else:
            continue
        if contact_closes(free_flight(state, Q, t_touch, params), Q, params):
            return t_touch
    return None


def _next_lift_off(state: PlantState, Q: float, t_end: float, params: PlantParameters) -> tuple[float | None, float]:
    """The next lift-off within ``t_end`` (or None) and the smallest contact force until then.

    Fc(t) = Q + w(t) with w = -k u - c u' a homogeneous solution of the contact mode; so is w', whose zeros
    (the extrema of Fc) are analytic.  Whether a fall of Fc through zero opens the contact depends on how
    deep the whole dip goes (below ``-force_tolerance`` or not), so each monotone piece is followed to its
    true end, past the end of the step if need be: the decision cannot depend on where a step ends.
    """
    oscillator = Oscillator.of(params)
    u0, du0 = state.x2 + Q / params.k, -state.v
    ddu0 = -2.0 * oscillator.sigma * du0 - oscillator.omega_n_squared * u0
    w0 = -params.k * u0 - params.c * du0
    dw0 = -params.k * du0 - params.c * ddu0
    ddw0 = -2.0 * oscillator.sigma * dw0 - oscillator.omega_n_squared * w0

    def force_at(t: float) -> float:
        return Q if t == math.inf else Q + oscillator.solution(w0, dw0, t)[0]

    # extrema up to one half period past the step (underdamped) or all of them (at most one otherwise)
    horizon = t_end + math.pi / math.sqrt(oscillator.omega_d_squared) if oscillator.omega_d_squared > 0 else math.inf
    extrema = [t for t in oscillator.zeros(dw0, ddw0, horizon) if t > 0.0]
    cuts = [0.0, *extrema]
    if cuts[-1] < t_end or oscillator.omega_d_squared <= 0:
        cuts.append(math.inf)  # the last piece runs to the steady state, Fc -> Q
    smallest = math.inf
    for lo, hi in zip(cuts, cuts[1:]):
        if lo >= t_end:
            break
        f_lo, f_hi = force_at(lo), force_at(hi)
        f_end = force_at(min(hi, t_end))
        if f_lo > 0.0 and f_hi < -params.force_tolerance:  # this dip opens the contact
            if f_end > 0.0:
                return None, min(smallest, f_lo, f_end)  # ... after the end of the step
            return brent_root(force_at, lo, min(hi, t_end), ROOT_TIME_TOLERANCE), min(smallest, 0.0)
        smallest = min(smallest, f_lo, f_end)
    return None, smallest


# --- one exact step ---------------------------------------------------------------------------------------


def advance(
    state: PlantState, Q: float, step: float, params: PlantParameters
) -> tuple[PlantState, list[ModeChange]]:
    """Integrate exactly over ``step`` seconds with constant ``Q``; returns the new state and the mode changes
    located inside the step (times from the step's start)."""
    changes: list[ModeChange] = []
    elapsed = 0.0
    while True:
        remaining = step - elapsed
        if state.in_contact:
            t_event, smallest_force = _next_lift_off(state, Q, remaining, params)
            state = replace(state, min_contact_force=min(state.min_contact_force, smallest_force))
        else:
            t_event = _next_contact_onset(state, Q, remaining, params)
        if t_event is None:
            propagate = in_contact if state.in_contact else free_flight
            return propagate(state, Q, remaining, params), changes
        if len(changes) >= MAX_MODE_CHANGES_PER_STEP:
            raise RuntimeError(
                f"more than {MAX_MODE_CHANGES_PER_STEP} mode changes in one step of {step} s (chattering)"
            )
        elapsed += t_event
        if state.in_contact:
            state = in_contact(state, Q, t_event, params)
            x2 = lift_off_deflection(state.v, params)
            state = replace(state, x1=params.delta - x2, x2=x2, in_contact=False, gap=0.0)
            changes.append(ModeChange(elapsed, "lift-off"))
        else:
            state = free_flight(state, Q, t_event, params)
            onset_force = -params.k * state.x2 + params.c * state.v
            state = replace(state, x1=params.delta - state.x2, in_contact=True, impacts=state.impacts + 1,
                            min_contact_force=onset_force, gap=0.0)
            changes.append(ModeChange(elapsed, "contact"))

"""Robust bang-bang design: the fastest approach that stays single-impact under model error and late switching.

The problem.  The controller designs on its model (m, k, c).  The true plant is any (m (1 + e_m), k (1 + e_k),
c (1 + e_c)) with |e_x| <= u_x (relative half-widths), and each change of the force level reaches the plant
between 0 and ``max_delay`` (Lambda) late, each change independently, measured from where the schedule puts
it (the first change at the contact itself).  Wanted: the largest v_a, and switch times measured from the
contact, such that every plant of the box with every delay pattern keeps Fc >= 0 from the contact to rest
(the plant opens the contact only below -force_tolerance, so this is one impact); the last level is Fd, so
a plant that keeps contact settles at Fc = Fd by its damping.

The schedules.  Each strategy keeps the paper's structure and its design condition: on the model, switched
on time, the schedule ends at rest at x2d = -Fd/k at its last switch.  That leaves v_a as the only free
parameter:

* 1 step (0, Fd) and 2 steps (-Qm, Fd): no freedom, v_a is the paper's; the robust design is that schedule
  if it keeps contact in the worst case, else there is none.
* 3 steps (-Qm, +Qm, Fd), v2 <= v_a <= v3: braking continues past x2' = 0 until the +Qm phase that follows
  peaks exactly at x2d (at v3 the braking ends at x2' = 0: the paper's schedule).
* 4 steps (-Qm, +Qm, -Qm, Fd), v3 <= v_a: braking to x2' = 0, +Qm, then -Qm stopping at x2d (the paper's
  structure); v_a is limited by the dip of Fc during the +Qm rebound (the paper's graze) in the worst case.
  Switching the braking off at x2' = 0 gives the rebound its smallest amplitude (the point of the braking
  spiral nearest to the +Qm equilibrium), so the paper's choice of t1 is kept; a larger graze margin comes
  from a smaller v_a.

Switching earlier to centre the delays (designing on the model with every change Lambda/2 late, the switch
times Lambda/2 earlier) was tried and measured: with the paper's values, +-5 % and 3 ms it is slower for
every strategy (4 steps 3.2675 against 3.2698 m/s; 2 and 3 steps lose 1.2 % and 0.5 % although the paper's
schedules keep 2.3 N and 3.1 N of margin); with delays alone (2 ms) it gains 0.02 % for 4 steps.  The
margin is spent at the braking, the first change, which no earlier switch can bring forward.  So the
switch times stay those of the model switched on time: for 1 to 3 steps the paper's whenever they hold.

Max-min.  worst(v_a) = min over plants and delays of min_t Fc is computed on the exact piecewise closed
forms (``propagate_phase``, ``minimum_contact_force``); v_a is the largest root of worst(v_a) = 0 on the
family's range, found by bisection (worst decreases with v_a: a faster approach compresses deeper).

Where the worst case lies.  Every vertex of the box combined with every vertex of the delay cube
({0, Lambda} per change) is evaluated; then, from the two worst of them, a coordinate search over the
interior (each parameter and each delay in turn, on a grid of the whole range and then golden-section
refinement) looks for a worse interior point.  For the paper's values the worst case is a vertex: the dip
deepens with a heavier plant (it brakes deeper), a stiffer one (it turns before the controller's t1, so the
push starts off the amplitude minimum), a less damped one (less decay before the dip) and a later braking,
each monotone over its range.  Not always: where a phase ends near an extremum of Fc, how late its switch
comes matters both ways, and the worst delay lies inside the range (zeta = 0.19, Fd/Qm = 0.055: the last
change of the 3-step design; without the interior search that design bounces, tests/test_robust.py).
The coordinate search and an independent check (tests/test_robust.py: every vertex, and random interior
plants with random delays, on the plant FMU's own physics) are there so that no assumption is needed.
v_a is bisected on the scenarios worst at the ends of the range, then the full search runs at the result;
where the worst case has moved inside the box, the root of the full worst case is bracketed and refined
(Illinois, bisection at kinks) and its feasible end returned.

Standard library only (this module ships inside the controller FMU).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

from bangbang_design import design, minimum_contact_force, propagate_phase

_FORCE_RTOL = 1e-12  # worst-case contact force counted as zero, relative to Qm (round-off of the closed forms)
_VELOCITY_RTOL = 1e-10  # bisection stops at this relative width of v_a
_FULL_SEARCH_VELOCITY_RTOL = 1e-7  # the same where every step is a full worst-case search (an interior one)
_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0
_SEARCH_XTOL = 1e-12  # golden-section search of the worst case stops at this part of a parameter's range


@dataclass(frozen=True)
class Uncertainty:
    """Relative half-widths of the true plant around the model, and the largest late switch [s]."""

    m: float = 0.0
    k: float = 0.0
    c: float = 0.0
    max_delay: float = 0.0

    @property
    def is_zero(self) -> bool:
        return self.m == 0.0 and self.k == 0.0 and self.c == 0.0 and self.max_delay == 0.0


@dataclass(frozen=True)
class Scenario:
    """One true plant and one delay pattern: relative errors of m, k, c and the delay of each change [s]."""

    e_m: float
    e_k: float
    e_c: float
    delays: tuple[float, ...]


@dataclass(frozen=True)
class RobustDesign:
    """A schedule for every plant of the box: ``levels[i]`` from ``switch_times[i-1]`` on (t from contact)."""

    strategy: int
    v_approach: float
    switch_times: tuple[float, ...]
    levels: tuple[float, ...]
    feasible: bool
    reason: str | None
    margin: float  # worst-case minimum contact force over the box and the delays [N]
    worst: Scenario | None  # where that minimum is reached
    uncertainty: Uncertainty

    def _switch(self, index):
        return self.switch_times[index] if index < len(self.switch_times) else None

    @property
    def t1(self):
        return self._switch(0)

    @property
    def t2(self):
        return self._switch(1)

    @property
    def t3(self):
        return self._switch(2)


def validate_uncertainty(uncertainty: Uncertainty) -> None:
    """Raise ValueError naming a bound that is not allowed (half-widths in [0, 1), delay >= 0, finite)."""
    for name in ("m", "k", "c"):
        value = getattr(uncertainty, name)
        if not (isinstance(value, (int, float)) and math.isfinite(value) and 0.0 <= value < 1.0):
            raise ValueError(f"uncertainty of {name} must be a relative half-width in [0, 1), got {value!r}")
    value = uncertainty.max_delay
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0.0):
        raise ValueError(f"max_delay must be a finite time >= 0 s, got {value!r}")


# --- exact contact trajectory under a delay pattern --------------------------------------------------------


def level_changes(levels, switch_times, delays):
    """(instant from contact, new level) of every change as the plant gets it; Q = 0 before contact.

    ``delays`` has one entry per change: the first change is the contact itself (none when the first level
    is 0, as for 1 step), then one per switch.  The plant always has the newest level that has reached it:
    a change overtaken by a later one (a short phase and a long delay) is never applied, as in a host whose
    step passes over two switches."""
    instants = (0.0, *switch_times)
    arrivals = []
    for number, (start, level) in enumerate(zip(instants, levels)):
        if number == 0 and level == 0.0:
            continue
        arrivals.append((start + delays[len(arrivals)], level))
    changes, overtaken_from = [], math.inf
    for instant, level in reversed(arrivals):
        if instant < overtaken_from:
            changes.append((instant, level))
            overtaken_from = instant
    return changes[::-1]


def change_count(levels) -> int:
    return len(levels) - (1 if levels[0] == 0.0 else 0)


def minimum_force(levels, switch_times, v_approach, m, k, c, delays):
    """Exact (min Fc, t at the minimum) of the contact trajectory from contact to rest, the bumper held on
    the wall (a negative value is where the plant would lift off)."""
    x, v, t, Q = 0.0, -v_approach, 0.0, 0.0
    lowest, at = math.inf, 0.0
    for instant, level in level_changes(levels, switch_times, delays):
        duration = instant - t
        if duration > 0.0:
            force, tau = minimum_contact_force(x, v, Q, duration, m, k, c)
            if force < lowest:
                lowest, at = force, t + tau
            x, v = propagate_phase(x, v, Q, duration, m, k, c)
        t, Q = instant, level
    force, tau = minimum_contact_force(x, v, Q, math.inf, m, k, c)
    if force < lowest:
        lowest, at = force, t + tau
    return lowest, at


def scenario_force(schedule, v_approach, model, scenario):
    m, k, c = model
    plant = (m * (1.0 + scenario.e_m), k * (1.0 + scenario.e_k), c * (1.0 + scenario.e_c))
    return minimum_force(schedule[0], schedule[1], v_approach, *plant, scenario.delays)[0]


# --- one-dimensional helpers ---------------------------------------------------------------------------------


def _bracket(f, lo, hi, f_lo=None, f_hi=None, xtol=0.0):
    """Shrink [lo, hi], f(lo) and f(hi) of opposite signs, onto a root of f (Illinois; bisection where it
    stalls, as at a kink); returns the final (lo, f_lo, hi, f_hi)."""
    f_lo = f(lo) if f_lo is None else f_lo
    f_hi = f(hi) if f_hi is None else f_hi
    if f_lo == 0.0 or f_hi == 0.0:
        return lo, f_lo, hi, f_hi
    if (f_lo > 0.0) == (f_hi > 0.0):
        raise ValueError(f"no sign change on [{lo!r}, {hi!r}]: f = {f_lo!r}, {f_hi!r}")
    side, weight_lo, weight_hi = 0, f_lo, f_hi
    for _ in range(200):
        if hi - lo <= max(xtol, 4.0 * 2.2e-16 * max(abs(lo), abs(hi))):
            break
        x = (lo * weight_hi - hi * weight_lo) / (weight_hi - weight_lo)
        if not lo < x < hi or side * side > 4:
            x, side = 0.5 * (lo + hi), 0
        fx = f(x)
        if fx == 0.0:
            return (x, fx, hi, f_hi) if (f_lo > 0.0) == (fx >= 0.0) else (lo, f_lo, x, fx)
        if (fx > 0.0) == (f_lo > 0.0):
            lo, f_lo, weight_lo = x, fx, fx
            weight_hi = weight_hi * 0.5 if side == -1 else weight_hi
            side = -1 if side >= 0 else side - 1
        else:
            hi, f_hi, weight_hi = x, fx, fx
            weight_lo = weight_lo * 0.5 if side == 1 else weight_lo
            side = 1 if side <= 0 else side + 1
    return lo, f_lo, hi, f_hi


def _root(f, lo, hi, f_lo=None, f_hi=None, xtol=0.0):
    """A root of f in [lo, hi] with f(lo), f(hi) of opposite signs."""
    lo, f_lo, hi, f_hi = _bracket(f, lo, hi, f_lo, f_hi, xtol)
    return lo if abs(f_lo) < abs(f_hi) else hi


def _damped(m, k, c):
    sigma = c / (2.0 * m)
    return sigma, math.sqrt(k / m - sigma * sigma)


def _time_to_turn(x, v, Q, m, k, c):
    """Time > 0 to the next x2' = 0 at constant Q (the next extremum of x2)."""
    sigma, wd = _damped(m, k, c)
    y = x + Q / k
    # x2' = e^(-sigma t) (v cos(wd t) - (sigma v + wn^2 y) / wd sin(wd t))
    b = (sigma * v + (k / m) * y) / wd
    theta = math.atan2(v, b) % math.pi
    return (theta if theta > 1e-15 else math.pi) / wd


# --- the schedule families ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Model:
    m: float
    k: float
    c: float
    Fd: float
    Qm: float

    @property
    def x2d(self):
        return -self.Fd / self.k

    @property
    def half_period(self):
        return math.pi / _damped(self.m, self.k, self.c)[1]

    def propagate(self, x, v, Q, tau):
        return propagate_phase(x, v, Q, tau, self.m, self.k, self.c)

    def turn(self, v_a):
        """(t, x2) of the end of braking at x2' = 0, t from contact."""
        tau = _time_to_turn(0.0, -v_a, -self.Qm, self.m, self.k, self.c)
        return tau, self.propagate(0.0, -v_a, -self.Qm, tau)[0]

    def braked(self, v_a, t):
        return self.propagate(0.0, -v_a, -self.Qm, t)

    def peak_after_push(self, x, v):
        """(time to, x2 at) the next maximum of x2 under +Qm from (x, v)."""
        if v >= 0.0 and abs(v) <= 1e-15 * max(1.0, abs(x)) * math.sqrt(self.k / self.m) and x > -self.Qm / self.k:
            return 0.0, x
        tau = _time_to_turn(x, v, self.Qm, self.m, self.k, self.c)
        xt, _ = self.propagate(x, v, self.Qm, tau)
        if xt < -self.Qm / self.k:  # that turn is a minimum; the maximum is half a period later
            tau += self.half_period
            xt, _ = self.propagate(x, v, self.Qm, tau)
        return tau, xt


def _two_step_velocity(model: _Model) -> float:
    def depth_error(v_a):
        return model.turn(v_a)[1] - model.x2d

    upper = 1.0
    while depth_error(upper) > 0.0:
        upper *= 2.0
    return _root(depth_error, 0.0, upper, f_lo=-model.x2d)


def _three_step_top(model: _Model, v2: float) -> float:
    """v3 of the model: braking to x2' = 0, then the +Qm half period peaks exactly at x2d."""

    def peak_error(v_a):
        _, depth = model.turn(v_a)
        return model.peak_after_push(depth, 0.0)[1] - model.x2d

    upper = 2.0 * v2
    while peak_error(upper) < 0.0:
        upper *= 1.5
        if upper > 1e6 * v2:
            raise ValueError("the +Qm rebound never reaches x2d")
    return _root(peak_error, v2 * (1.0 + 1e-9), upper)


def _three_step_schedule(model: _Model, v_a: float):
    """(t1, t2) model instants for v2 <= v_a <= v3: braking past the turn until the +Qm peak is at x2d."""
    t_turn, depth = model.turn(v_a)
    tiny = 1e-12 * abs(model.x2d)
    if depth >= model.x2d - tiny:  # v_a <= v2: braking alone stops at x2d, a +Qm phase of zero length
        return t_turn, t_turn

    def peak_error(t1):
        x, v = model.braked(v_a, t1)
        return model.peak_after_push(x, v)[1] - model.x2d

    at_turn = peak_error(t_turn)
    if at_turn >= -tiny:  # v_a = v3 (to round-off): the paper's t1 at x2' = 0
        return t_turn, t_turn + model.peak_after_push(depth, 0.0)[0]
    t_cross = _root(lambda t: model.braked(v_a, t)[0] - model.x2d, t_turn, t_turn + model.half_period)
    t1 = _root(peak_error, t_turn, t_cross, f_lo=at_turn)
    return t1, t1 + model.peak_after_push(*model.braked(v_a, t1))[0]


def _four_step_schedule(model: _Model, v_a: float):
    """(t1, t2, t3) model instants for v_a >= v3: braking to x2' = 0, +Qm, then -Qm stopping at x2d;
    None below v3 (the +Qm rebound does not reach x2d)."""
    t1, depth = model.turn(v_a)
    half = model.half_period
    m, k, c, Qm = model.m, model.k, model.c, model.Qm

    def stop(tau):
        x, v = model.propagate(depth, 0.0, Qm, tau)
        if v >= -1e-12 * math.sqrt(k / m) * abs(x - Qm / k):  # at the bottom of the rebound (to round-off)
            return 0.0, x
        braking = _time_to_turn(x, v, -Qm, m, k, c)
        return braking, model.propagate(x, v, -Qm, braking)[0]

    def stop_error(tau):
        return stop(tau)[1] - model.x2d

    at_peak = model.propagate(depth, 0.0, Qm, half)[0] - model.x2d
    if at_peak < 0.0:
        return None
    tau2 = _root(stop_error, half, 2.0 * half, f_lo=at_peak)
    return t1, t1 + tau2, t1 + tau2 + stop(tau2)[0]


class _Family:
    """The schedules of 3 or 4 steps on the model, v_a being the only free parameter (module docstring)."""

    def __init__(self, strategy, model: _Model):
        self.strategy, self.model = strategy, model
        self._v2 = self._v3 = None

    @property
    def v2(self):
        if self._v2 is None:
            self._v2 = _two_step_velocity(self.model)
        return self._v2

    @property
    def v3(self):
        if self._v3 is None:
            self._v3 = _three_step_top(self.model, self.v2)
        return self._v3

    def schedule(self, v_a):
        """Switch times from contact for approach ``v_a``; None where the strategy has no such schedule."""
        model = self.model
        if self.strategy == 3:
            if not self.v2 <= v_a <= self.v3:
                return None
            return _three_step_schedule(model, v_a)
        if v_a < self.v3 * (1.0 - 1e-9):
            return None
        times = _four_step_schedule(model, v_a)
        if times is None:  # at v3 the -Qm phase has zero length (round-off)
            t1, t2 = _three_step_schedule(model, v_a)
            times = (t1, t2, t2)
        return times


def family_schedule(strategy, v_a, m, k, c, Fd, Qm):
    """The switch times (from contact) ``robust_design`` would give the 3- or 4-step ``strategy`` for approach
    ``v_a``: on the model it ends at rest at x2d.  None outside the family's range (3 steps: v2 to v3;
    4 steps: from v3 up).  1 and 2 steps have no such family: only the paper's velocity ends at rest."""
    if strategy not in (3, 4):
        raise ValueError(f"only the 3- and 4-step schedules have a free approach velocity, got strategy={strategy!r}")
    return _Family(strategy, _Model(*map(float, (m, k, c, Fd, Qm)))).schedule(v_a)


# --- the worst case ------------------------------------------------------------------------------------------


def vertex_scenarios(uncertainty: Uncertainty, changes: int) -> list[Scenario]:
    def ends(half_width):
        return (-half_width, half_width) if half_width > 0.0 else (0.0,)

    delays = (0.0, uncertainty.max_delay) if uncertainty.max_delay > 0.0 else (0.0,)
    return [Scenario(e_m, e_k, e_c, pattern)
            for e_m in ends(uncertainty.m) for e_k in ends(uncertainty.k) for e_c in ends(uncertainty.c)
            for pattern in itertools.product(delays, repeat=changes)]


def _coordinates(scenario: Scenario):
    return [scenario.e_m, scenario.e_k, scenario.e_c, *scenario.delays]


def _scenario(values) -> Scenario:
    return Scenario(values[0], values[1], values[2], tuple(values[3:]))


def _interior_search(evaluate, start: Scenario, start_force: float, uncertainty: Uncertainty):
    """Coordinate search from ``start`` for a scenario with a smaller contact force (see module docstring)."""
    bounds = [(-uncertainty.m, uncertainty.m), (-uncertainty.k, uncertainty.k), (-uncertainty.c, uncertainty.c)]
    bounds += [(0.0, uncertainty.max_delay)] * len(start.delays)
    point, best = _coordinates(start), start_force
    for index, (lo, hi) in enumerate(bounds):
        if hi <= lo:
            continue

        def along(value, index=index):
            trial = list(point)
            trial[index] = value
            return evaluate(_scenario(trial))

        grid = [lo + (hi - lo) * i / 6.0 for i in range(6)] + [hi]  # lo + (hi - lo) can exceed hi by an ulp
        forces = [along(value) for value in grid]
        i = min(range(7), key=forces.__getitem__)
        a, b = grid[max(i - 1, 0)], grid[min(i + 1, 6)]
        x1, x2 = b - _GOLDEN * (b - a), a + _GOLDEN * (b - a)
        f1, f2 = along(x1), along(x2)
        while b - a > _SEARCH_XTOL * (hi - lo):  # to the end: at a kink of Fc a coarse bracket misses the dip
            if f1 < f2:
                b, x2, f2 = x2, x1, f1
                x1 = b - _GOLDEN * (b - a)
                f1 = along(x1)
            else:
                a, x1, f1 = x1, x2, f2
                x2 = a + _GOLDEN * (b - a)
                f2 = along(x2)
        for value, force in ((grid[i], forces[i]), (x1, f1), (x2, f2)):
            if force < best:
                best, point[index] = force, value
    return _scenario(point), best


def worst_case(schedule, v_approach, model_mkc, uncertainty: Uncertainty, interior: bool = True):
    """(worst minimum contact force, its scenario, the scenarios ranked) over the box and the delays."""

    def evaluate(scenario):
        return scenario_force(schedule, v_approach, model_mkc, scenario)

    ranked = sorted(((evaluate(s), s) for s in vertex_scenarios(uncertainty, change_count(schedule[0]))),
                    key=lambda item: item[0])
    force, scenario = ranked[0]
    if interior:
        for start_force, start in ranked[:2]:
            found, found_force = _interior_search(evaluate, start, start_force, uncertainty)
            if found_force < force:
                force, scenario = found_force, found
        ranked.insert(0, (force, scenario))
    return force, scenario, ranked


# --- the design ------------------------------------------------------------------------------------------------


def robust_design(strategy: int, m: float, k: float, c: float, Fd: float, Qm: float,
                  uncertainty: Uncertainty = Uncertainty()) -> RobustDesign:
    """The fastest ``strategy``-step schedule that keeps contact for every plant and delay of ``uncertainty``.

    All bounds 0: exactly the paper's design (``bangbang_design.design``).  Invalid arguments raise
    ValueError; a strategy without a robust schedule comes back with feasible=False and the reason.
    """
    validate_uncertainty(uncertainty)
    paper = design(strategy, m, k, c, Fd, Qm)
    strategy, (m, k, c, Fd, Qm) = int(strategy), map(float, (m, k, c, Fd, Qm))
    levels = paper.levels

    def result(v_a, schedule, feasible, reason, margin=math.nan, worst=None):
        return RobustDesign(strategy, v_a, schedule, levels, feasible, reason, margin, worst, uncertainty)

    if uncertainty.is_zero:  # the box is the model: its minimum contact force, with no change late
        if not paper.feasible:
            return result(paper.v_approach, paper.switch_times, False, paper.reason)
        model_scenario = Scenario(0.0, 0.0, 0.0, (0.0,) * change_count(levels))
        force = scenario_force((levels, paper.switch_times), paper.v_approach, (m, k, c), model_scenario)
        return result(paper.v_approach, paper.switch_times, True, None, force, model_scenario)
    zeta_worst = c * (1 + uncertainty.c) / (2.0 * math.sqrt(k * (1 - uncertainty.k) * m * (1 - uncertainty.m)))
    if zeta_worst >= 1.0:
        return result(math.nan, (), False,
                      f"the box reaches plants that are not underdamped (zeta up to {zeta_worst:.6g} >= 1), "
                      "outside the scope of these designs (0 <= zeta < 1)")
    if not paper.feasible and strategy != 3:  # 3 steps can lift off at v3 and keep contact slower
        return result(math.nan, (), False, paper.reason)
    model = _Model(m, k, c, Fd, Qm)
    mkc = (m, k, c)

    family = _Family(strategy, model)
    schedule_at = family.schedule

    def check(v_a, full=True, active=None, interior=True):
        times = schedule_at(v_a)
        if times and times[0] < 0.0:
            return -math.inf, None, [], times  # the first switch would come before the contact
        schedule = (levels, times)
        if active is not None and not full:
            ranked = sorted(((scenario_force(schedule, v_a, mkc, s), s) for s in active), key=lambda item: item[0])
            return ranked[0][0], ranked[0][1], ranked, times
        force, scenario, ranked = worst_case(schedule, v_a, mkc, uncertainty, interior)
        return force, scenario, ranked, times

    zero = -_FORCE_RTOL * Qm
    if paper.feasible:  # the paper's design, wherever it holds across the bounds
        force, scenario, _ = worst_case((levels, paper.switch_times), paper.v_approach, mkc, uncertainty)
        if force >= zero:
            return result(paper.v_approach, paper.switch_times, True, None, force, scenario)
        if strategy in (1, 2):  # no other schedule of theirs ends at rest at x2d
            return result(paper.v_approach, paper.switch_times, False,
                          _lift_off_reason(strategy, paper.v_approach, force, scenario), force, scenario)

    v2, v3 = family.v2, family.v3
    if strategy == 3:
        lo, hi = v2, v3
    else:
        lo = v3
        hi = max(paper.v_approach, v3) if paper.feasible else 2.0 * v3
    lo_start = lo
    force_lo, scenario_lo, ranked_lo, times_lo = check(lo, interior=False)
    if force_lo < zero:
        return result(math.nan, (), False,
                      f"even the slowest schedule of the family (v_a = {lo:.6g} m/s) loses contact: "
                      + _lift_off_reason(strategy, lo, force_lo, scenario_lo), force_lo, scenario_lo)
    force_hi, scenario_hi, ranked_hi, times_hi = check(hi, interior=False)
    if force_hi >= zero:
        return result(hi, times_hi, True, None, force_hi, scenario_hi)
    active = [s for _, s in ranked_hi[:4]] + [s for _, s in ranked_lo[:2]]
    while hi - lo > _VELOCITY_RTOL * hi:  # on the scenarios worst at the ends
        middle = 0.5 * (lo + hi)
        if check(middle, full=False, active=active)[0] >= zero:
            lo = middle
        else:
            hi = middle
    force, scenario, _, times = check(lo)
    if force >= zero:
        return result(lo, times, True, None, force, scenario)
    # The worst case moved inside the box as v_a changed (an interior delay, say): bracket the root of the
    # full worst case below, then regula falsi (Illinois) on it, returning the feasible end.
    family_low = lo_start
    probe = lo * (1.0 - 1e-4)
    derivative = (check(lo, full=False, active=active)[0] - check(probe, full=False, active=active)[0]) / (lo - probe)
    hi, f_hi = lo, force
    step = 2.0 * force / derivative if derivative < 0.0 else 1e-3 * lo  # twice the linear estimate
    while True:
        lo = max(hi - step, family_low)
        f_lo, scenario_lo, _, times_lo = check(lo)
        if f_lo >= zero:
            break
        if lo == family_low:
            return result(math.nan, (), False, "even the slowest schedule of the family loses contact: "
                          + _lift_off_reason(strategy, lo, f_lo, scenario_lo), f_lo, scenario_lo)
        hi, f_hi, step = lo, f_lo, 4.0 * step
    lo, f_lo, hi, f_hi = _bracket(lambda v: check(v)[0] - zero, lo, hi, f_lo - zero, f_hi - zero,
                                  xtol=_FULL_SEARCH_VELOCITY_RTOL * hi)
    force, scenario, _, times = check(lo)
    return result(lo, times, True, None, force, scenario)


def _lift_off_reason(strategy, v_a, force, scenario):
    if scenario is None:
        return f"at v_a = {v_a:.6g} m/s the {strategy}-step schedule would switch before the contact"
    delays = ", ".join(f"{d:.4g}" for d in scenario.delays)
    return (f"at v_a = {v_a:.6g} m/s the {strategy}-step schedule lifts off (Fc down to {force:.6g} N) for the "
            f"plant m, k, c x ({1 + scenario.e_m:.4g}, {1 + scenario.e_k:.4g}, {1 + scenario.e_c:.4g}) with the "
            f"force changes late by ({delays}) s")

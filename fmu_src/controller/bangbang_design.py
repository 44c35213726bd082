"""Offline design of the paper's four bang-bang contact strategies, verified on the exact trajectory.

Contact phase, t measured from contact: m x2'' + c x2' + k x2 = -Q with Q piecewise constant,
x2(0) = 0, x2'(0) = -v_a; contact force Fc = -k x2 - c x2' (contact holds while Fc >= 0).
The desired rest is x2d = -Fd/k; f0 = Qm/k.  Braking Q = -Qm pulls x2 towards +f0, pushing
Q = +Qm towards -f0.  Only underdamped contact 0 <= zeta < 1 is handled (zeta = c / (2 m wn)).

Every design reduces to the depth p = x2(t1) < 0 at which the braking phase has stopped the
approach (x2'(t1) = 0): 2 steps p = x2d; 3 steps p follows from the half-period decay of the +Qm
rebound; 4 steps p follows from the grazing condition in closed form.  v_a and t1 then follow by
running the braking phase backwards from (p, 0) to x2 = 0 (one bracketed Brent root).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from bangbang_roots import brent_root

_ROOT_RTOL = 1e-14  # relative tolerance of the roots (the floor is 4 eps)
_CHECK_RTOL = 1e-9  # verification tolerance relative to the force / length / velocity scale


@dataclass(frozen=True)
class Design:
    """One designed schedule: Q = levels[i] on [switch_times[i-1], switch_times[i]) (t from contact)."""

    strategy: int
    v_approach: float
    switch_times: tuple[float, ...]
    levels: tuple[float, ...]
    t_graze: float | None
    feasible: bool
    reason: str | None

    @property
    def t1(self) -> float | None:
        return self._switch(0)

    @property
    def t2(self) -> float | None:
        return self._switch(1)

    @property
    def t3(self) -> float | None:
        return self._switch(2)

    def _switch(self, index: int) -> float | None:
        return self.switch_times[index] if index < len(self.switch_times) else None


@dataclass(frozen=True)
class _Contact:
    """Constants of the contact oscillator."""

    m: float
    k: float
    c: float

    @property
    def wn(self) -> float:
        return math.sqrt(self.k / self.m)

    @property
    def zeta(self) -> float:
        return self.c / (2.0 * math.sqrt(self.k * self.m))

    @property
    def sigma(self) -> float:
        return self.c / (2.0 * self.m)

    @property
    def wd(self) -> float:
        return self.wn * math.sqrt(1.0 - self.zeta**2)


def propagate_phase(x0, v0, Q, tau, m, k, c):
    """Exact state (x2, x2') after time ``tau`` (may be negative) at constant Q: two floats, or two lists
    when ``tau`` is a sequence of times.

    Closed form of m x'' + c x' + k x = -Q for 0 <= zeta < 1, starting from (x0, v0) at tau = 0.
    """
    if _is_sequence(tau):
        states = [propagate_phase(x0, v0, Q, t, m, k, c) for t in tau]
        return [x for x, _ in states], [v for _, v in states]
    osc = _Contact(m, k, c)
    sigma, wd, wn = osc.sigma, osc.wd, osc.wn
    x_eq = -Q / k
    y0 = x0 - x_eq
    tau = float(tau)
    decay, cos, sin = math.exp(-sigma * tau), math.cos(wd * tau), math.sin(wd * tau)
    x = x_eq + decay * (y0 * cos + (v0 + sigma * y0) / wd * sin)
    v = decay * (v0 * cos - (sigma * v0 + wn**2 * y0) / wd * sin)
    return x, v


def _is_sequence(value) -> bool:
    try:
        iter(value)
    except TypeError:
        return False
    return True


def _phases(levels, switch_times):
    """(Q, start, end) of every phase; the last one ends at infinity."""
    starts = (0.0, *switch_times)
    ends = (*switch_times, math.inf)
    return list(zip(levels, starts, ends))


def simulate_contact(levels, switch_times, v_approach, m, k, c, t):
    """Exact contact trajectory (x2, x2', Fc) of a schedule at the times ``t`` (from contact, >= 0), as
    three lists.

    ``levels`` are the force levels Q in order, ``switch_times`` the instants between them
    (len(levels) == len(switch_times) + 1); the last level holds forever.  The bumper is assumed to
    stay on the wall (Fc is reported even where it is negative, i.e. where the plant would lift off).
    """
    if len(levels) != len(switch_times) + 1:
        raise ValueError(
            f"need one more level than switch times, got {len(levels)} levels and {len(switch_times)} times"
        )
    t = [float(time) for time in t]
    if any(time < 0 for time in t):
        raise ValueError(f"times must be >= 0 (measured from contact), got min(t)={min(t)!r}")
    x2, x2dot = [math.nan] * len(t), [math.nan] * len(t)
    x0, v0 = 0.0, -float(v_approach)
    for Q, start, end in _phases(levels, switch_times):
        for i, time in enumerate(t):
            if start <= time < end:
                x2[i], x2dot[i] = propagate_phase(x0, v0, Q, time - start, m, k, c)
        if math.isfinite(end):
            x0, v0 = propagate_phase(x0, v0, Q, end - start, m, k, c)
    return x2, x2dot, [-k * x - c * v for x, v in zip(x2, x2dot)]


def _first_zero(P: float, S: float) -> float:
    """Smallest theta in (0, pi] with P cos(theta) + S sin(theta) = 0 (inf if identically zero)."""
    if P == 0.0 and S == 0.0:
        return math.inf
    theta = math.atan2(-P, S) % math.pi
    return theta if theta > 0.0 else math.pi


def minimum_contact_force(x0, v0, Q, duration, m, k, c):
    """Exact minimum of Fc over one phase [0, duration] (duration may be inf) -> (Fc_min, tau_at_min).

    Fc - Q = -k y - c y' (y = x2 - x_eq) solves the same free oscillator, so it is a damped sinusoid
    e^(-sigma tau) (G0 cos + G1 sin); its extrema are evenly spaced by pi / wd from the first zero of
    its derivative.  The envelope never grows, so on an infinite phase the first two extrema suffice.
    """
    osc = _Contact(m, k, c)
    sigma, wd, wn = osc.sigma, osc.wd, osc.wn
    y0 = x0 + Q / k
    G0 = -k * y0 - c * v0
    G1 = (-k * (v0 + sigma * y0) + c * (sigma * v0 + wn**2 * y0)) / wd
    theta = _first_zero(-sigma * G0 + wd * G1, -sigma * G1 - wd * G0)
    candidates = [0.0] + ([duration] if math.isfinite(duration) else [])
    if math.isfinite(theta):
        n_extrema = 2 if not math.isfinite(duration) else int((duration * wd - theta) // math.pi) + 1
        candidates += [tau for n in range(max(n_extrema, 0)) if (tau := (theta + n * math.pi) / wd) < duration]
    x, v = propagate_phase(x0, v0, Q, candidates, m, k, c)
    forces = [-k * xi - c * vi for xi, vi in zip(x, v)]
    best = min(range(len(forces)), key=forces.__getitem__)
    return forces[best], candidates[best]


def verify_schedule(levels, switch_times, v_approach, m, k, c, Fd):
    """Why the schedule is not valid on the exact trajectory, or None if it is.

    Valid: switch times non-decreasing from 0, Fc >= 0 (to round-off) through every phase up to
    rest, and the state at the last switch is x2 = -Fd/k, x2' = 0.
    """
    x2d = -Fd / k
    times = (0.0, *switch_times)
    if any(b < a for a, b in zip(times, times[1:])):
        return f"switch times {tuple(round(s, 6) for s in switch_times)} are not increasing from 0"
    length_scale = max(abs(x2d), max(abs(q) for q in levels) / k)
    velocity_scale = max(abs(v_approach), math.sqrt(k / m) * length_scale)
    force_scale = max(max(abs(q) for q in levels), c * abs(v_approach), k * length_scale)
    x, v = 0.0, -float(v_approach)
    for number, (Q, start, end) in enumerate(_phases(levels, switch_times), start=1):
        if not math.isfinite(end):
            if abs(x - x2d) > _CHECK_RTOL * length_scale or abs(v) > _CHECK_RTOL * velocity_scale:
                return (
                    f"the state at the last switch t = {start:.6g} s is x2 = {x:.6g} m, x2' = {v:.6g} m/s, "
                    f"not the rest x2d = {x2d:.6g} m, x2' = 0"
                )
        force, tau = minimum_contact_force(x, v, Q, end - start, m, k, c)
        if force < -_CHECK_RTOL * force_scale:
            return (
                f"lift-off: the contact force falls to Fc = {force:.6g} N at t = {start + tau:.6g} s "
                f"in phase {number} (Q = {Q:g} N from t = {start:.6g} s), so the bumper leaves the wall"
            )
        if math.isfinite(end):
            x, v = propagate_phase(x, v, Q, end - start, m, k, c)
    return None


def _validate(strategy, m, k, c, Fd, Qm):
    if strategy not in (1, 2, 3, 4) or isinstance(strategy, bool):
        raise ValueError(f"strategy must be one of 1, 2, 3, 4; got strategy={strategy!r}")
    for name, value, lower, strict in (
        ("m", m, 0.0, True),
        ("k", k, 0.0, True),
        ("c", c, 0.0, False),
        ("Fd", Fd, 0.0, True),
    ):
        try:
            value = float(value)
        except (TypeError, ValueError):
            raise ValueError(f"{name} must be a finite number, got {name}={value!r}") from None
        if not math.isfinite(value) or (value <= lower if strict else value < lower):
            bound = "> 0" if strict else ">= 0"
            raise ValueError(f"{name} must be finite and {bound}, got {name}={value!r}")
    try:
        Qm_value = float(Qm)
    except (TypeError, ValueError):
        raise ValueError(f"Qm must be a finite number, got Qm={Qm!r}") from None
    if not math.isfinite(Qm_value) or Qm_value <= float(Fd):
        raise ValueError(f"Qm must be finite and > Fd (= {float(Fd)!r}), got Qm={Qm!r}")


def _approach_for_braking_depth(depth, osc, Qm):
    """(v_a, t1) such that braking with -Qm from (0, -v_a) stops (x2' = 0) at x2 = depth < 0.

    Running the braking phase backwards from the turning point (depth, 0), x2 rises monotonically and
    crosses 0 before the previous turning point (half a damped period back, where x2 > f0 > 0).
    """
    m, k, c = osc.m, osc.k, osc.c

    def height(back):
        return propagate_phase(depth, 0.0, -Qm, -back, m, k, c)[0]

    # Widen the bracket gradually: near zeta = 1 the half period is long and e^(sigma s) overflows.
    half, upper = math.pi / osc.wd, min(math.pi / osc.wd, 1.0 / osc.wn)
    while height(upper) < 0.0 and upper < half:
        upper = min(2.0 * upper, half)
    t1 = brent_root(height, 0.0, upper, xtol=1e-300, rtol=_ROOT_RTOL)
    return -propagate_phase(depth, 0.0, -Qm, -t1, m, k, c)[1], t1


def _design_four_steps(osc, Fd, Qm):
    """(v_a, t1, tc, t2, t3) or a reason string when the schedule does not exist.

    During +Qm from the turning point (p, 0), with amplitude a = -(p + f0) and tau = t - t1,
    Fc = Qm + a k e^(-sigma tau) (cos(wd tau) - sigma/wd sin(wd tau)), whose minimum is at
    wd tau = 2 acos(zeta) with value Qm - a k e^(-sigma tau_c); grazing gives a = f0 e^(sigma tau_c).
    """
    m, k, c = osc.m, osc.k, osc.c
    f0, x2d = Qm / k, -Fd / k
    tau_graze = 2.0 * math.acos(osc.zeta) / osc.wd
    depth = -f0 * (1.0 + math.exp(osc.sigma * tau_graze))
    v_a, t1 = _approach_for_braking_depth(depth, osc, Qm)
    half = math.pi / osc.wd
    x_top = propagate_phase(depth, 0.0, Qm, half, m, k, c)[0]
    if x_top < x2d:
        return (
            f"the 4-step design does not exist: after grazing, the +Qm rebound peaks at x2 = {x_top:.6g} m, "
            f"below x2d = {x2d:.6g} m, so no -Qm braking phase can end at rest at x2d "
            f"(this happens when 1 - Fd/Qm > exp(-zeta (pi - 2 acos zeta) / sqrt(1 - zeta^2)), "
            f"here zeta = {osc.zeta:.6g}, Fd/Qm = {Fd / Qm:.6g})"
        )
    theta_minimum = math.pi - math.atan2(osc.sigma, osc.wd)  # phase angle of every minimum of x2 under -Qm

    def time_to_stop(tau):
        # Falling under +Qm, then braking with -Qm: time until x2' = 0 again, from the phase angle
        # theta of y = x2 - f0 = R cos(theta), y' + sigma y = -wd R sin(theta).
        x, v = propagate_phase(depth, 0.0, Qm, tau, m, k, c)
        y = x - f0
        theta = math.atan2(-(v + osc.sigma * y) / osc.wd, y)
        return x, v, max(theta_minimum - theta, 0.0) / osc.wd

    def stop_height_error(tau):
        x, v, stop = time_to_stop(tau)
        return propagate_phase(x, v, -Qm, stop, m, k, c)[0] - x2d

    tau2 = brent_root(stop_height_error, half, 2.0 * half, xtol=1e-300, rtol=_ROOT_RTOL)
    t2 = t1 + tau2
    return v_a, t1, t1 + tau_graze, t2, t2 + time_to_stop(tau2)[2]


def design(strategy: int, m: float, k: float, c: float, Fd: float, Qm: float) -> Design:
    """Design the paper's ``strategy``-step schedule (1..4) and verify it on the exact trajectory.

    Returns a feasible Design, or feasible=False with the reason (no such schedule for these values,
    or the designed schedule loses contact / misses the rest).  Invalid arguments raise ValueError.
    """
    _validate(strategy, m, k, c, Fd, Qm)
    strategy, (m, k, c, Fd, Qm) = int(strategy), map(float, (m, k, c, Fd, Qm))
    osc = _Contact(m, k, c)
    levels = {1: (0.0, Fd), 2: (-Qm, Fd), 3: (-Qm, Qm, Fd), 4: (-Qm, Qm, -Qm, Fd)}[strategy]

    def infeasible(reason):
        return Design(strategy, math.nan, (), levels, None, False, reason)

    if osc.zeta >= 1.0:
        return infeasible(
            f"the contact is not underdamped: zeta = c / (2 sqrt(k m)) = {osc.zeta:.6g} >= 1, "
            f"outside the scope of these designs (0 <= zeta < 1)"
        )
    f0, x2d = Qm / k, -Fd / k
    t_graze = None
    if strategy == 1:  # eqs (13)-(15)
        angle = math.atan2(math.sqrt(1.0 - osc.zeta**2), osc.zeta)
        v_a = (Fd / k) * osc.wn * math.exp(osc.zeta / math.sqrt(1.0 - osc.zeta**2) * angle)
        switch_times = (angle / osc.wd,)
    elif strategy == 2:
        v_a, t1 = _approach_for_braking_depth(x2d, osc, Qm)
        switch_times = (t1,)
    elif strategy == 3:
        # The half period of +Qm from (p, 0) ends at rest at -f0 - (p + f0) e^(-sigma pi / wd).
        decay_exponent = osc.sigma * math.pi / osc.wd
        if decay_exponent > 700.0:
            return infeasible(
                f"the 3-step design overflows: the +Qm half period shrinks the rebound by "
                f"exp(-{decay_exponent:.6g}) (zeta = {osc.zeta:.12g} is too close to 1), so the braking depth "
                f"and v_a it needs are beyond floating point range"
            )
        v_a, t1 = _approach_for_braking_depth(-f0 - (f0 + x2d) * math.exp(decay_exponent), osc, Qm)
        switch_times = (t1, t1 + math.pi / osc.wd)
    else:
        solution = _design_four_steps(osc, Fd, Qm)
        if isinstance(solution, str):
            return infeasible(solution)
        v_a, t1, t_graze, t2, t3 = solution
        switch_times = (t1, t2, t3)
    reason = verify_schedule(levels, switch_times, v_a, m, k, c, Fd)
    return Design(strategy, v_a, switch_times, levels, t_graze, reason is None, reason)

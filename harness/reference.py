"""Independent reference traces of the approach-and-touch problem, straight from the paper's closed forms.

Nothing here imports ``fmu_src/``, ``harness.design``, ``harness.fmu_sources``, ``harness.cosim.master`` or the
plant physics: the references check that code, so they are written again from the paper
(approach-and-touch paper, eqs. (1)-(22), with the corrections of NOTES.md: zeta = c / (2 m wn),
Qm = 10 N, Fc = -k x2 - c x2', x2 in contact obeys m x2'' + c x2' + k x2 = -Q).

* Free flight (no contact): x1 = x1(0) + v(0) t + Q t^2 / (2 m), v = v(0) + Q t / m and the massless
  bumper relaxes, x2 = x2(0) exp(-k t / c) (c > 0), Fc = 0.
* Contact: x1 + x2 = delta is kept, v = -x2', and x2 is the damped oscillator
  m x2'' + c x2' + k x2 = -Q (general underdamped solution for any x2(0), x2'(0); eqs. (11), (17), (19)
  and (21) are special cases), Fc = -k x2 - c x2'.
* Contact onset when the gap delta - x1 - x2 reaches 0 (x2' jumps from -(k/c) x2 to -v, Fc jumps from 0
  to c v - k x2); lift-off when Fc reaches 0 from above (x2, x2' and Fc are continuous there).

Every onset and lift-off is located by Brent's method on the closed forms, on brackets in which the
function is monotone (its critical points are found first, analytically or by Brent's method), so no
event can hide between samples.  A local minimum of Fc within ``GRAZE_TOLERANCE`` of zero is a graze
(the 4-step design, Fig. 6), not a lift-off; it is listed in the metadata, not as an event.

The designs of the four strategies (v_a, t1, t2, t3, tc) are solved here from eqs. (13)-(22), again
independently of ``fmu_src/controller/bangbang_design.py``.

Traces are stored in the FMI cross-check layout: ``tests/reference/<scenario>.csv`` (quoted header, time
first, a repeated time row at every event: left limit, then right limit) and ``<scenario>.json``.
"""

from __future__ import annotations

import argparse
import bisect
import json
import math
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path

import numpy as np
from scipy.optimize import brentq

from harness.cosim.outputs import OutputPathError, add_mkdir_option, check_output_folder, write_text

SCENARIOS = ("fig2", "fig3", "fig4", "fig5", "fig6")
COLUMNS = ("time", "x1", "x2", "v", "Fc", "Q")
UNITS = {"time": "s", "x1": "m", "x2": "m", "v": "m/s", "Fc": "N", "Q": "N"}
TRACE_DTYPE = np.dtype([(name, np.float64) for name in COLUMNS])
DEFAULT_FOLDER = Path(__file__).resolve().parent.parent / "tests" / "reference"

PAPER = {"m": 1.0, "k": 100.0, "c": 2.0, "Fd": 5.0, "Qm": 10.0}
OUTPUT_INTERVAL = 1e-3

#: Comparison tolerances stored with every reference (positions 1e-8 m, forces 1e-6 N; the velocity
#: tolerance 1e-7 m/s is this module's choice: c * 1e-7 m/s = 2e-7 N, well inside the force tolerance).
TOLERANCES = {"x1": 1e-8, "x2": 1e-8, "v": 1e-7, "Fc": 1e-6, "Q": 1e-6}
EVENT_MARGIN = 1e-9  # reference samples this close to an event are not compared [s]
EVENT_TIME_TOLERANCE = 1e-9  # located event times must match to this [s]

GRAZE_TOLERANCE = 1e-10  # a local minimum of Fc in [-GRAZE_TOLERANCE, 0] N is a graze, not a lift-off
TIME_SNAP = 1e-12  # an onset or lift-off this close before a switch of Q coincides with it [s]
GAP_SNAP = 1e-14  # a closing gap this small at a switch of Q is a contact at that switch [m]
_MIN_CRITICAL = 1e-12  # critical points closer than this to the start of a phase are round-off [s]
_GRID_GAP = 1e-10  # grid points this close to an event are dropped (the event rows stand for them) [s]
_XTOL, _RTOL = 1e-300, 4.0 * np.finfo(float).eps


def _root(f, a, b):
    return brentq(f, a, b, xtol=_XTOL, rtol=_RTOL, maxiter=400)


# ---- plant: the closed forms -----------------------------------------------------------------------


@dataclass(frozen=True)
class Plant:
    """m [kg], k [N/m], c [N s/m] (0 < zeta < 1 required), delta [m]: the wall is at x1 + x2 = delta."""

    m: float
    k: float
    c: float
    delta: float

    def __post_init__(self):
        if not (self.m > 0 and self.k > 0 and self.c > 0):
            raise ValueError("the reference needs m > 0, k > 0 and c > 0")
        if not 0.0 < self.zeta < 1.0:
            raise ValueError(f"the reference covers the underdamped case only (zeta = {self.zeta:g})")

    @property
    def wn(self) -> float:
        return math.sqrt(self.k / self.m)

    @property
    def zeta(self) -> float:
        return self.c / (2.0 * self.m * self.wn)  # eq. (12), corrected (NOTES.md)

    @property
    def sigma(self) -> float:
        return self.zeta * self.wn

    @property
    def wd(self) -> float:
        return self.wn * math.sqrt(1.0 - self.zeta**2)

    # -- contact: m x2'' + c x2' + k x2 = -Q ----------------------------------------------------------

    def contact(self, x2_0, xd_0, Q, tau):
        """x2(tau), x2'(tau), x2''(tau) from x2(0) = x2_0, x2'(0) = xd_0 under constant Q, in contact."""
        s, wd, wn2 = self.sigma, self.wd, self.wn**2
        y0 = x2_0 + Q / self.k  # deviation from the equilibrium x2 = -Q/k
        b = (xd_0 + s * y0) / wd
        e, cs, sn = np.exp(-s * tau), np.cos(wd * tau), np.sin(wd * tau)
        y = e * (y0 * cs + b * sn)
        yd = e * (xd_0 * cs - (s * xd_0 + wn2 * y0) / wd * sn)
        ydd = -2.0 * s * yd - wn2 * y
        return y - Q / self.k, yd, ydd

    def contact_force(self, x2, xd):
        return -self.k * x2 - self.c * xd  # eq. (4)

    # -- free flight ----------------------------------------------------------------------------------

    def free(self, x1_0, x2_0, v_0, Q, tau):
        """x1, x2, v at tau of free flight under constant Q; the bumper relaxes as x2_0 exp(-k tau / c)."""
        x1 = x1_0 + v_0 * tau + 0.5 * Q / self.m * tau**2
        return x1, x2_0 * np.exp(-self.k / self.c * tau), v_0 + Q / self.m * tau


@dataclass(frozen=True)
class Phase:
    """A stretch of constant Q and constant contact mode from t0 to t1, state (x1, x2, v) at t0."""

    t0: float
    t1: float
    contact: bool
    Q: float
    x1: float
    x2: float
    v: float

    def evaluate(self, plant: Plant, times) -> dict[str, np.ndarray]:
        tau = np.asarray(times, dtype=float) - self.t0
        if self.contact:
            x2, xd, _ = plant.contact(self.x2, -self.v, self.Q, tau)
            x1, v, Fc = self.x1 + (self.x2 - x2), -xd, plant.contact_force(x2, xd)
        else:
            x1, x2, v = plant.free(self.x1, self.x2, self.v, self.Q, tau)
            Fc = np.zeros_like(tau)
        return {"x1": x1, "x2": x2, "v": v, "Fc": Fc, "Q": np.full_like(tau, self.Q)}

    def end_state(self, plant: Plant) -> tuple[float, float, float]:
        values = self.evaluate(plant, self.t1)
        return float(values["x1"]), float(values["x2"]), float(values["v"])


@dataclass(frozen=True)
class Event:
    time: float
    kind: str  # "contact", "lift-off", "switch" or combinations such as "contact+switch"


@dataclass
class Trajectory:
    plant: Plant
    phases: list[Phase]
    events: list[Event]
    grazes: list[tuple[float, float]] = field(default_factory=list)  # (time, Fc) of local minima ~ 0

    def state(self, t: float, side: str = "right") -> dict[str, float]:
        """The state at t; at an event ``side`` picks the left or the right limit."""
        starts = [phase.t0 for phase in self.phases]
        index = bisect.bisect_left(starts, t) - 1 if side == "left" else bisect.bisect_right(starts, t) - 1
        phase = self.phases[min(max(index, 0), len(self.phases) - 1)]
        return {name: float(value) for name, value in phase.evaluate(self.plant, t).items()}

    def sample(self, grid) -> np.ndarray:
        """The trace on ``grid`` plus both limits of every event (repeated time rows), time-ordered."""
        grid = np.asarray(grid, dtype=float)
        boundaries = np.array([phase.t0 for phase in self.phases] + [self.phases[-1].t1])
        blocks = []
        for phase in self.phases:
            inside = grid[(grid > phase.t0) & (grid < phase.t1)]
            near = np.min(np.abs(inside[:, None] - boundaries[None, :]), axis=1) if inside.size else inside
            times = np.concatenate(([phase.t0], inside[near > _GRID_GAP], [phase.t1]))
            values = phase.evaluate(self.plant, times)
            block = np.empty(times.size, dtype=TRACE_DTYPE)
            block["time"] = times
            for name in COLUMNS[1:]:
                block[name] = values[name]
            blocks.append(block)
        # consecutive phases share their boundary time: the first block's end row is the left limit
        # and the next block's start row the right limit; only the very first and last rows are single
        return np.concatenate(blocks)


def _pieces(points, a, b):
    inner = sorted(p for p in points if a < p < b)
    return [a, *inner, b]


def _next_contact(plant: Plant, x1_0, x2_0, v_0, Q, T):
    """First tau in (0, T] where the gap delta - x1 - x2 reaches 0 from above, or None."""
    m, a, delta = plant.m, plant.k / plant.c, plant.delta

    def gap(t):
        x1, x2, _ = plant.free(x1_0, x2_0, v_0, Q, t)
        return delta - x1 - x2

    def dgap(t):
        return -v_0 - Q / m * t + a * x2_0 * math.exp(-a * t)

    # gap'' = -Q/m - a^2 x2_0 e^(-a t) is monotone: at most one zero, found in closed form
    splits = []
    if x2_0 != 0.0:
        ratio = -Q / (m * a * a * x2_0)
        if 0.0 < ratio < 1.0:
            splits.append(-math.log(ratio) / a)
    critical = []
    nodes = _pieces(splits, 0.0, T)
    for p, q in zip(nodes, nodes[1:]):
        dp, dq = dgap(p), dgap(q)
        if dp * dq < 0.0:
            critical.append(_root(dgap, p, q))
    nodes = _pieces([t for t in critical if t > _MIN_CRITICAL], 0.0, T)
    values = [gap(t) for t in nodes]
    for p, q, gp, gq in zip(nodes, nodes[1:], values, values[1:]):
        if gp > 0.0 and gq <= 0.0:
            return q if gq == 0.0 else _root(gap, p, q)
    return None


def _next_lift_off(plant: Plant, x2_0, xd_0, Q, T):
    """First tau in [0, T] where Fc reaches 0 from above (None if it does not), and the grazes seen."""
    s, wd, wn2, k, c = plant.sigma, plant.wd, plant.wn**2, plant.k, plant.c

    def force(t):
        x2, xd, _ = plant.contact(x2_0, xd_0, Q, t)
        return plant.contact_force(x2, xd)

    # Fc = Q - u with u = k y + c y' a damped oscillation: Fc' = 0 at wd t = theta0 + n pi
    y0 = x2_0 + Q / k
    u0 = k * y0 + c * xd_0
    ud0 = k * xd_0 + c * (-2.0 * s * xd_0 - wn2 * y0)
    theta0 = math.atan2(ud0, (s * ud0 + wn2 * u0) / wd) % math.pi
    critical, n = [], 0
    while (theta0 + n * math.pi) / wd < T:
        t = (theta0 + n * math.pi) / wd
        if t > _MIN_CRITICAL:
            critical.append(t)
        n += 1
    nodes = [0.0, *critical, T]
    values = [float(force(t)) for t in nodes]
    grazes = []
    if values[0] < -GRAZE_TOLERANCE:
        return 0.0, grazes
    for j, (p, q, fp, fq) in enumerate(zip(nodes, nodes[1:], values, values[1:])):
        if fq < -GRAZE_TOLERANCE:
            return (p if fp <= 0.0 else _root(force, p, q)), grazes
        if j + 1 < len(nodes) - 1 and fq < fp and fq <= GRAZE_TOLERANCE:
            grazes.append((q, fq))
    return None, grazes


def simulate(
    plant: Plant,
    x1: float,
    x2: float,
    v: float,
    levels,
    switch_times,
    stop_time: float,
    start_time: float = 0.0,
) -> Trajectory:
    """The exact trajectory under the schedule Q = levels[i] on [switch_times[i-1], switch_times[i])."""
    levels, switch_times = list(levels), list(switch_times)
    if len(levels) != len(switch_times) + 1 or switch_times != sorted(switch_times):
        raise ValueError("need len(levels) == len(switch_times) + 1 and sorted switch times")
    t = start_time
    index = bisect.bisect_right(switch_times, t)
    contact = plant.delta - x1 - x2 <= 0.0
    state = (x1, x2, v)
    phases: list[Phase] = []
    events: list[Event] = []
    grazes: list[tuple[float, float]] = []
    for _ in range(100_000):
        if t >= stop_time:
            break
        t_switch = switch_times[index] if index < len(switch_times) else math.inf
        t_end = min(t_switch, stop_time)
        Q = levels[index]
        x1, x2, v = state
        if contact:
            tau, seen = _next_lift_off(plant, x2, -v, Q, t_end - t)
            grazes.extend((t + g, f) for g, f in seen if tau is None or g < tau)
        else:
            tau = _next_contact(plant, x1, x2, v, Q, t_end - t)
            if tau is None and t_switch <= stop_time:
                x1e, x2e, ve = plant.free(x1, x2, v, Q, t_end - t)
                if plant.delta - x1e - x2e <= GAP_SNAP and ve > plant.k / plant.c * x2e:
                    tau = t_end - t
        changes = tau is not None
        t_next = t + tau if changes else t_end
        if changes and t_switch <= stop_time and t_switch - t_next <= TIME_SNAP:
            t_next = t_switch
        phase = Phase(t, t_next, contact, Q, *state)
        if t_next > t:
            phases.append(phase)
            state = phase.end_state(plant)
        kinds = []
        if changes:
            kinds.append("lift-off" if contact else "contact")
            contact = not contact
        while index < len(switch_times) and switch_times[index] <= t_next:
            kinds.append("switch")
            index += 1
        if kinds and t_next < stop_time:
            if events and events[-1].time == t_next:
                kinds = events.pop().kind.split("+") + kinds
            events.append(Event(t_next, "+".join(dict.fromkeys(kinds))))
        t = t_next
    else:
        raise RuntimeError("too many events: chattering contact?")
    return Trajectory(plant, phases, events, grazes)


# ---- the designs of the four strategies, eqs. (13)-(22) ---------------------------------------------


@dataclass(frozen=True)
class StrategyDesign:
    """Times measured from contact; ``levels`` are the forces after contact, the last one is Fd."""

    strategy: int
    v_approach: float
    t1: float
    t2: float | None = None
    t3: float | None = None
    t_graze: float | None = None
    levels: tuple[float, ...] = ()

    @property
    def switch_times(self) -> tuple[float, ...]:
        return tuple(t for t in (self.t1, self.t2, self.t3) if t is not None)


def _increasing_bracket(f, lower, sign_at_lower):
    """An upper end above ``lower`` where f has the other sign (doubling)."""
    upper = 2.0 * lower
    for _ in range(200):
        if np.sign(f(upper)) == -sign_at_lower:
            return upper
        lower, upper = upper, 2.0 * upper
    raise ValueError("no sign change found")


def design_strategy(strategy: int, m=1.0, k=100.0, c=2.0, Fd=5.0, Qm=10.0) -> StrategyDesign:
    """The paper's strategy 1..4 (Sec. 3.1-3.4) solved from eqs. (13)-(22) with Brent's method."""
    wn = math.sqrt(k / m)
    zeta = c / (2.0 * m * wn)  # corrected eq. (12)
    if not 0.0 < zeta < 1.0:
        raise ValueError("the designs need 0 < zeta < 1")
    wd, s = wn * math.sqrt(1.0 - zeta**2), zeta * wn
    x2d, f0 = -Fd / k, Qm / k

    if strategy == 1:  # eqs. (13) and (14): the peak of eq. (11) at x2d
        t1 = math.atan(math.sqrt(1.0 - zeta**2) / zeta) / wd
        v_a = -x2d * wn * math.exp(zeta / math.sqrt(1.0 - zeta**2) * math.atan(math.sqrt(1.0 - zeta**2) / zeta))
        return StrategyDesign(1, v_a, t1, levels=(0.0, Fd))

    def t1_of(v_a):  # eq. (18)
        return math.atan2(wd * v_a, wd**2 * f0 + s * (s * f0 + v_a)) / wd

    def x2_17(t, v_a):  # eq. (17): braking with -Qm from contact, x2(0) = 0, x2'(0) = -v_a
        return f0 - math.exp(-s * t) * ((v_a + s * f0) / wd * math.sin(wd * t) + f0 * math.cos(wd * t))

    def x2_t1(v_a):
        return x2_17(t1_of(v_a), v_a)

    def x2_19(tau, x2_1):  # eq. (19): +Qm from rest at x2_1; and its first two derivatives
        y1, e, cs, sn = x2_1 + f0, math.exp(-s * tau), math.cos(wd * tau), math.sin(wd * tau)
        x = -f0 + y1 * e * (s / wd * sn + cs)
        xd = -y1 * wn**2 / wd * e * sn
        xdd = -y1 * wn**2 / wd * e * (wd * cs - s * sn)
        return x, xd, xdd

    # eq. (17) at (18) falls monotonically with v_a, from 0 at v_a -> 0
    def residual_2(v_a):
        return x2_t1(v_a) - x2d

    lower = -x2d * wn * 1e-3
    v2 = _root(residual_2, lower, _increasing_bracket(residual_2, lower, 1.0))
    if strategy == 2:
        return StrategyDesign(2, v2, t1_of(v2), levels=(-Qm, Fd))

    half = math.pi / wd  # eq. (19) over half a damped period: x2(t2) = -f0 - (x2(t1) + f0) e^(-s pi / wd)

    def residual_3(v_a):
        return -f0 - (x2_t1(v_a) + f0) * math.exp(-s * half) - x2d

    if residual_3(v2) >= 0.0:
        raise ValueError("no 3-step design: the half period under +Qm overshoots x2d already at v_2")
    v3 = _root(residual_3, v2, _increasing_bracket(residual_3, v2, -1.0))
    t1 = t1_of(v3)
    if strategy == 3:
        return StrategyDesign(3, v3, t1, t1 + half, levels=(-Qm, Qm, Fd))
    if strategy != 4:
        raise ValueError(f"strategy must be 1, 2, 3 or 4, not {strategy!r}")

    # eq. (20): Fc = 0 and Fc' = 0 at tc.  In the +Qm phase eq. (19) is linear in y1 = x2(t1) + f0:
    # Fc(tau) = Qm + y1 h(tau), so tc - t1 is the first minimum of Fc (a zero of h', the same for every
    # v_a) and Fc(tc) = 0 fixes y1 = -Qm / h(tc - t1); then v_a follows from eq. (17) at eq. (18).
    def h(tau):
        x, xd, _ = x2_19(tau, 1.0 - f0)  # y1 = 1
        return -k * (x + f0) - c * xd

    def dh(tau):
        _, xd, xdd = x2_19(tau, 1.0 - f0)
        return -k * xd - c * xdd

    grid = np.linspace(0.0, 2.0 * half, 801)[1:]
    slopes = [dh(t) for t in grid]
    index = next(i for i in range(len(grid) - 1) if slopes[i] > 0.0 >= slopes[i + 1])  # h max = Fc min (y1<0)
    tau_c = _root(dh, grid[index], grid[index + 1])
    y1 = -Qm / h(tau_c)

    def residual_4(v_a):
        return x2_t1(v_a) + f0 - y1

    if residual_4(v3) <= 0.0:
        raise ValueError("no 4-step design: the 3-step design already loses contact")
    v4 = _root(residual_4, v3, _increasing_bracket(residual_4, v3, 1.0))
    t1 = t1_of(v4)
    x2_1 = x2_t1(v4)

    # eqs. (21), (22): from t2 brake with -Qm until x2' = 0 at t3 (the first turning point); t2 makes
    # x2(t3) = x2d.  t2 lies past the maximum of x2 under +Qm (t1 + pi/wd), before its minimum.
    def braked(t2):
        x, xd, _ = x2_19(t2 - t1, x2_1)
        z0 = x - f0
        theta = math.atan2(xd, (s * xd + wn**2 * z0) / wd) % math.pi
        tau = (theta if theta > 0.0 else math.pi) / wd
        e, cs, sn = math.exp(-s * tau), math.cos(wd * tau), math.sin(wd * tau)
        return tau, f0 + e * (z0 * cs + (z0 * s + xd) / wd * sn)

    def residual_22(t2):
        return braked(t2)[1] - x2d

    eps = 1e-9 * half
    t2 = _root(residual_22, t1 + half + eps, t1 + 2.0 * half - eps)
    t3 = t2 + braked(t2)[0]
    tc = t1 + tau_c
    if not t1 < tc < t2:
        raise ValueError("4-step design: the graze does not fall into the +Qm phase")
    return StrategyDesign(4, v4, t1, t2, t3, tc, levels=(-Qm, Qm, -Qm, Fd))


# ---- scenarios --------------------------------------------------------------------------------------


def _scenario(name: str) -> tuple[Trajectory, dict]:
    if name not in SCENARIOS:
        raise ValueError(f"unknown scenario {name!r}; known: {', '.join(SCENARIOS)}")
    m, k, c, Fd, Qm = (PAPER[key] for key in ("m", "k", "c", "Fd", "Qm"))
    if name == "fig2":
        delta, stop = 0.2, 3.0
        plant = Plant(m, k, c, delta)
        trajectory = simulate(plant, 0.0, 0.0, 0.0, [Fd], [], stop)
        meta = {
            "scenario": name,
            "description": "Fig. 2: uncontrolled, constant Q = Fd from rest; several impacts",
            "parameters": {"m": m, "k": k, "c": c, "delta": delta, "Fd": Fd},
            "initial": {"x1": 0.0, "x2": 0.0, "v": 0.0},
            "schedule": {"levels": [Fd], "switch_times": []},
        }
    else:
        strategy = SCENARIOS.index(name)
        delta, stop = 0.1, 1.5
        plant = Plant(m, k, c, delta)
        plan = design_strategy(strategy, m, k, c, Fd, Qm)
        t_contact = delta / plan.v_approach
        if strategy == 1:
            levels, switches = [0.0, Fd], [t_contact + plan.t1]
        else:
            levels = [0.0, *plan.levels]
            switches = [t_contact, *(t_contact + t for t in plan.switch_times)]
        trajectory = simulate(plant, 0.0, 0.0, plan.v_approach, levels, switches, stop)
        design_entry = {
            "strategy": strategy,
            "v_approach": plan.v_approach,
            "t1": plan.t1,
            "t2": plan.t2,
            "t3": plan.t3,
            "t_graze": plan.t_graze,
            "levels": list(plan.levels),
            "times_from": "contact",
        }
        meta = {
            "scenario": name,
            "description": f"Fig. {strategy + 2}: the {strategy}-step strategy (paper Sec. 3), approach at "
            "v_a with Q = 0 from x1 = 0, then the schedule from the contact instant delta / v_a",
            "parameters": {"m": m, "k": k, "c": c, "delta": delta, "Fd": Fd, "Qm": Qm},
            "initial": {"x1": 0.0, "x2": 0.0, "v": plan.v_approach},
            "design": design_entry,
            "v_approach": plan.v_approach,
            "t_contact": t_contact,
            "schedule": {"levels": levels, "switch_times": switches},
        }
    meta.update(
        {
            "start_time": 0.0,
            "stop_time": stop,
            "output_interval": OUTPUT_INTERVAL,
            "columns": list(COLUMNS),
            "units": UNITS,
            "events": [{"time": event.time, "kind": event.kind} for event in trajectory.events],
            "grazes": [{"time": t, "Fc": f} for t, f in trajectory.grazes],
            "tolerances": dict(TOLERANCES),
            "event_margin": EVENT_MARGIN,
            "event_time_tolerance": EVENT_TIME_TOLERANCE,
            "generator": "harness.reference (closed forms of the paper, independent of fmu_src)",
        }
    )
    return trajectory, meta


@cache
def _cached(name: str) -> tuple[Trajectory, dict, np.ndarray]:
    trajectory, meta = _scenario(name)
    steps = round((meta["stop_time"] - meta["start_time"]) / OUTPUT_INTERVAL)
    grid = meta["start_time"] + np.arange(steps + 1) / round(1.0 / OUTPUT_INTERVAL)
    trace = trajectory.sample(grid)
    trace.flags.writeable = False
    return trajectory, meta, trace


def scenario_trajectory(name: str) -> Trajectory:
    """The exact piecewise trajectory of a scenario (phases, events, grazes), for evaluation anywhere."""
    return _cached(name)[0]


def scenario_trace(name: str) -> np.ndarray:
    """The reference trace: structured array time, x1, x2, v, Fc, Q; repeated time rows at events."""
    return _cached(name)[2].astype(np.dtype(TRACE_DTYPE.descr))  # a copy with a dtype of its own


def scenario_metadata(name: str) -> dict:
    return json.loads(json.dumps(_cached(name)[1]))  # a deep copy


def trace_csv_text(trace: np.ndarray) -> str:
    """FMI cross-check CSV: quoted header, one row a line, shortest round-trip (repr) floats."""
    lines = [",".join(f'"{name}"' for name in trace.dtype.names)]
    lines += [",".join(repr(float(value) + 0.0) for value in row) for row in trace.tolist()]  # no "-0.0"
    return "\n".join(lines) + "\n"


def metadata_json_text(meta: dict) -> str:
    return json.dumps(meta, indent=2, allow_nan=False) + "\n"


def write_references(folder=DEFAULT_FOLDER) -> list[Path]:
    """Write ``<scenario>.csv`` and ``<scenario>.json`` of every scenario into ``folder``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for name in SCENARIOS:
        for suffix, text in ((".csv", trace_csv_text(scenario_trace(name))),
                             (".json", metadata_json_text(scenario_metadata(name)))):
            path = folder / f"{name}{suffix}"
            write_text(path, text)
            written.append(path)
    return written


# ---- command line -----------------------------------------------------------------------------------


def register_cli(subparsers) -> None:
    parser = subparsers.add_parser(
        "references",
        help="regenerate the independent reference traces (tests/reference/*.csv, *.json)",
        description="Write the reference traces of Figs. 2-6 from the paper's closed forms in the FMI "
        "cross-check layout (CSV with repeated time rows at events, JSON metadata).",
    )
    parser.add_argument(
        "--outdir",
        type=Path,
        default=DEFAULT_FOLDER,
        help=f"output folder (default: the repository's tests/reference, {DEFAULT_FOLDER})",
    )
    add_mkdir_option(parser)
    parser.set_defaults(func=run_references_cli)


def run_references_cli(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    try:
        check_output_folder(args.outdir, "--outdir", mkdir=args.mkdir or args.outdir == DEFAULT_FOLDER)
        paths = write_references(args.outdir)
    except (OSError, OutputPathError) as error:
        parser.error(f"cannot write the references: {error}")
    for path in paths:
        print(f"{path}  ({path.stat().st_size} bytes)")
    return 0

"""Zero-crossing detection and bracketed event location, as small pure functions.

An event indicator is a scalar signal.  For a Real one the event is a change of its sign, where the sign has
three values (-1, 0, +1): a signal that is positive while apart and clamped at exactly 0 in contact (a gap)
has its event where it reaches 0.  For an Integer or Boolean indicator any change of value is the event.
``direction`` restricts the events to rising (+1) or falling (-1) ones, as in scipy's ``solve_ivp``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field


def sign(value: float) -> int:
    return (value > 0) - (value < 0)


def crossed(previous: float, current: float, direction: int = 0, is_real: bool = True) -> int:
    """The direction (+1 rising, -1 falling) of the event between two samples, or 0 if there is none."""
    if is_real:
        step = sign(current) - sign(previous)
    else:
        step = (current > previous) - (current < previous)
    rising_or_falling = (step > 0) - (step < 0)
    if rising_or_falling == 0 or (direction and rising_or_falling != direction):
        return 0
    return rising_or_falling


@dataclass
class Bracket:
    """Step sizes known to end before (``lo``) and after (``hi``) the earliest event, with the indicator's
    value there (``None`` where the indicator is not Real)."""

    lo: float
    f_lo: float | None
    hi: float
    f_hi: float | None
    before: list[tuple[float, float]] = field(default_factory=list)  # (s, f) samples before the event
    retained: int = 0  # which end the last update kept: -1 lo, +1 hi (for Illinois)
    exact_zero: bool = False  # the last trial, inside opposite strict signs, found the indicator at exactly 0
    shrink_ratios: list[float] = field(default_factory=list)

    def __post_init__(self):
        if self.f_lo is not None:
            self.before.append((self.lo, self.f_lo))

    def update(self, trial: float, happened: bool, value: float | None) -> None:
        width = self.hi - self.lo
        opposite = self.f_lo is not None and self.f_hi is not None and value is not None
        self.exact_zero = happened and opposite and value == 0.0 and sign(self.f_lo) * sign(self.f_hi) < 0
        if not happened and value is not None:
            self.before = [*self.before[-2:], (trial, value)]
        if happened:
            self.hi, self.f_hi = trial, value
            if self.retained == -1 and opposite and sign(self.f_lo) * sign(value) < 0:
                self.f_lo *= 0.5  # Illinois: lo kept twice in a row
            self.retained = -1
        else:
            self.lo, self.f_lo = trial, value
            if self.retained == +1 and opposite and sign(self.f_hi) * sign(value) < 0:
                self.f_hi *= 0.5
            self.retained = +1
        self.shrink_ratios.append((self.hi - self.lo) / width)


def next_trial(bracket: Bracket, tolerance: float = 0.0) -> float:
    """The next step size to try inside ``(lo, hi)``.

    * Opposite strict signs at the two ends: Illinois (regula falsi that halves the value of an end kept
      twice in a row).
    * The "after" end sits at exactly zero (a clamped signal such as a gap): the latest "before" samples
      extrapolated to zero (``_extrapolated_zero``), aimed a hair short so that trials keep adding "before"
      samples, and halfway after an overshoot; once the estimate has converged the trial lands just after
      the event and closes the bracket (just before it where the estimate is the "after" end itself);
      bisection until there are two samples.
    * No usable values (Integer/Boolean indicators), a secant that leaves the bracket, or two Illinois updates
      in a row that did not halve the bracket: bisection.
    * A trial inside opposite strict signs that found exactly 0 (the root of a straight line, hit exactly):
      half the tolerance before it, which closes the bracket unless the indicator was already 0 there.
    The result is kept a little inside the bracket so that every trial shrinks it.
    """
    lo, hi = bracket.lo, bracket.hi
    if bracket.exact_zero and lo < hi - 0.5 * tolerance < hi:
        return hi - 0.5 * tolerance
    width = hi - lo
    guess = None
    slow = len(bracket.shrink_ratios) >= 2 and min(bracket.shrink_ratios[-2:]) > 0.5
    if bracket.f_lo is not None and bracket.f_hi is not None and bracket.f_lo != 0.0:
        f_lo, f_hi = bracket.f_lo, bracket.f_hi
        if sign(f_lo) * sign(f_hi) < 0 and not slow:
            guess = lo + width * f_lo / (f_lo - f_hi)
        elif f_hi == 0.0 and len(bracket.before) >= 2:
            estimate = _extrapolated_zero(bracket.before)
            distance = estimate - lo
            if abs(hi - estimate) <= 0.5 * tolerance and lo < hi - 0.5 * tolerance:
                return hi - 0.5 * tolerance  # the zero is at the after end itself: close the bracket there
            if distance <= 0.5 * tolerance:
                # converged: step just past the estimate to close the bracket, typically far inside the tolerance
                guess = lo + distance + 0.05 * tolerance
            else:
                guess = lo + distance * (0.5 if bracket.retained == -1 else 0.999)  # after an overshoot: halve
    if guess is None or not math.isfinite(guess) or not lo < guess < hi:
        guess = lo + 0.5 * width
    margin = 1e-3 * width if width > 4 * tolerance else 0.0
    return min(max(guess, lo + margin), hi - margin) if margin else min(max(guess, lo), hi)


def _extrapolated_zero(samples: list[tuple[float, float]]) -> float:
    """Where the signal through the latest "before" samples reaches zero: inverse quadratic interpolation
    through three samples (it follows the curvature that makes a secant overshoot), a secant through two."""
    if len(samples) >= 3:
        (s0, f0), (s1, f1), (s2, f2) = samples[-3:]
        if len({f0, f1, f2}) == 3:
            return (s0 * f1 * f2 / ((f0 - f1) * (f0 - f2)) + s1 * f0 * f2 / ((f1 - f0) * (f1 - f2))
                    + s2 * f0 * f1 / ((f2 - f0) * (f2 - f1)))
    (s0, f0), (s1, f1) = samples[-2:]
    return s1 - f1 * (s1 - s0) / (f1 - f0) if f1 != f0 else math.nan


def locate(
    event_at: Callable[[float], tuple[bool, float | None]],
    lo: float,
    f_lo: float | None,
    hi: float,
    f_hi: float | None,
    tolerance: float,
    max_iterations: int = 200,
    guess: float | None = None,
) -> tuple[float, float, int]:
    """Shrink ``[lo, hi]`` around the earliest event until ``hi - lo <= tolerance``.

    ``event_at(s)`` says whether an event has happened within a step of size ``s`` and gives the indicator's
    value there (``None`` if it has none).  ``guess``, where the event is thought to be (an instant an FMU
    located itself), is tried first: just after it, then just before it, which closes the bracket in two
    trials when it is right and costs at most two when it is not.  Returns ``(lo, hi, evaluations)``."""
    bracket = Bracket(lo, f_lo, hi, f_hi)
    evaluations = 0
    if guess is not None and math.isfinite(guess):
        for trial in (guess + 0.05 * tolerance, guess - 0.45 * tolerance):
            if bracket.lo < trial < bracket.hi:
                happened, value = event_at(trial)
                evaluations += 1
                bracket.update(trial, happened, value)
    while bracket.hi - bracket.lo > tolerance:
        if evaluations >= max_iterations:
            raise RuntimeError(f"event location did not converge in {max_iterations} trials: "
                               f"bracket [{bracket.lo!r}, {bracket.hi!r}]")
        trial = next_trial(bracket, tolerance)
        happened, value = event_at(trial)
        evaluations += 1
        bracket.update(trial, happened, value)
    return bracket.lo, bracket.hi, evaluations

"""Bracketed root finding with the standard library only: Brent's method (inverse quadratic interpolation,
secant steps and bisection), in the formulation of SciPy's ``brentq``, so that it locates the same roots.

The controller FMU ships the same code as ``bangbang_roots`` (``tests/test_fmu_imports.py`` keeps the two
identical): every module shipped inside an FMU has a name unique to that FMU.
"""

from __future__ import annotations

import math
import sys

MINIMUM_RELATIVE_TOLERANCE = 4.0 * sys.float_info.epsilon
MAX_ITERATIONS = 100


def _quotient(numerator: float, denominator: float) -> float:
    """``numerator / denominator`` as C computes it (IEEE 754: inf or nan where the denominator is 0, which
    then fails the step test and bisects), where Python would raise ZeroDivisionError."""
    if denominator != 0.0:
        return numerator / denominator
    return math.nan if numerator == 0.0 or math.isnan(numerator) else math.copysign(math.inf, numerator)


def brent_root(f, a: float, b: float, xtol: float, rtol: float = MINIMUM_RELATIVE_TOLERANCE,
               max_iterations: int = MAX_ITERATIONS) -> float:
    """A zero of ``f`` in ``[a, b]``, where ``f(a)`` and ``f(b)`` differ in sign, to within
    ``xtol + rtol * |x|``.  Raises ValueError for a bracket without a sign change, a NaN value or a
    tolerance out of range, and RuntimeError if ``max_iterations`` do not converge."""
    if not xtol > 0.0:
        raise ValueError(f"xtol = {xtol!r} must be > 0")
    if not rtol >= MINIMUM_RELATIVE_TOLERANCE:
        raise ValueError(f"rtol = {rtol!r} must be >= {MINIMUM_RELATIVE_TOLERANCE!r} (4 machine epsilons)")

    def value(x: float) -> float:
        fx = float(f(x))
        if math.isnan(fx):
            raise ValueError(f"the function is NaN at x = {x!r}")
        return fx

    x_previous, x_current = float(a), float(b)
    f_previous, f_current = value(x_previous), value(x_current)
    if f_previous == 0.0:
        return x_previous
    if f_current == 0.0:
        return x_current
    if math.copysign(1.0, f_previous) == math.copysign(1.0, f_current):
        raise ValueError(f"f(a) = {f_previous!r} and f(b) = {f_current!r} must differ in sign (a = {a!r}, b = {b!r})")
    x_block = f_block = 0.0  # the other end of the bracket around x_current
    step_previous = step_current = 0.0
    for _ in range(max_iterations):
        if f_previous != 0.0 and f_current != 0.0 and (
            math.copysign(1.0, f_previous) != math.copysign(1.0, f_current)
        ):
            x_block, f_block = x_previous, f_previous
            step_previous = step_current = x_current - x_previous
        if abs(f_block) < abs(f_current):  # keep the best estimate in x_current
            x_previous, x_current, x_block = x_current, x_block, x_current
            f_previous, f_current, f_block = f_current, f_block, f_current
        delta = (xtol + rtol * abs(x_current)) / 2.0
        half_bracket = (x_block - x_current) / 2.0
        if f_current == 0.0 or abs(half_bracket) < delta:
            return x_current
        if abs(step_previous) > delta and abs(f_current) < abs(f_previous):
            if x_previous == x_block:  # secant
                trial = _quotient(-f_current * (x_current - x_previous), f_current - f_previous)
            else:  # inverse quadratic interpolation
                slope_previous = _quotient(f_previous - f_current, x_previous - x_current)
                slope_block = _quotient(f_block - f_current, x_block - x_current)
                trial = _quotient(-f_current * (f_block * slope_block - f_previous * slope_previous),
                                  slope_block * slope_previous * (f_block - f_previous))
            if 2.0 * abs(trial) < min(abs(step_previous), 3.0 * abs(half_bracket) - delta):
                step_previous, step_current = step_current, trial
            else:
                step_previous = step_current = half_bracket
        else:
            step_previous = step_current = half_bracket
        x_previous, f_previous = x_current, f_current
        if abs(step_current) > delta:
            x_current += step_current
        else:
            x_current += delta if half_bracket > 0.0 else -delta
        f_current = value(x_current)
    raise RuntimeError(f"no convergence in {max_iterations} iterations; last estimate x = {x_current!r}")

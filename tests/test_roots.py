"""Brent's method of the FMUs (contact_plant_roots in the plant, bangbang_roots in the controller) against
SciPy's ``brentq``, whose iteration it follows: the same root to the last bit, the same number of iterations,
on random damped oscillations and on literal functions that reach its edges (a linear function, a step that
forces bisection, values so small or so large that the interpolation divides by zero or overflows, a root
at an end of the bracket, a reversed bracket); and the inputs it refuses, each with its message."""

from __future__ import annotations

import math
import random
import sys

import pytest
from scipy.optimize import brentq

from harness.fmu_sources import model_module

EPS = sys.float_info.epsilon
ROOTS = {name: model_module(name) for name in ("contact_plant_roots", "bangbang_roots")}


@pytest.fixture(params=ROOTS, ids=str)
def roots(request):
    return ROOTS[request.param]


def scipy_root(f, a, b, xtol, rtol=4 * EPS, maxiter=100):
    root, result = brentq(f, a, b, xtol=xtol, rtol=rtol, maxiter=maxiter, full_output=True, disp=False)
    return root, result.iterations, result.converged


def test_the_roots_scipy_finds_on_damped_oscillations(roots):
    rng = random.Random(7)
    compared = 0
    while compared < 2000:
        decay, frequency, phase, offset = (rng.uniform(*bounds) for bounds in ((0, 3), (0.1, 20), (-1, 1), (-0.3, 0.3)))

        def f(t, decay=decay, frequency=frequency, phase=phase, offset=offset):
            return math.exp(-decay * t) * math.cos(frequency * t + phase) + offset

        a, b = rng.uniform(0, 1), rng.uniform(1, 3)
        if f(a) * f(b) >= 0:
            continue
        for xtol, rtol in ((1e-14, roots.MINIMUM_RELATIVE_TOLERANCE), (1e-300, 1e-14), (1e-3, 4 * EPS)):
            assert roots.brent_root(f, a, b, xtol, rtol) == brentq(f, a, b, xtol=xtol, rtol=rtol), (a, b, xtol)
        compared += 1


LITERAL = {  # name: (f, a, b, xtol, rtol)
    "linear": (lambda x: 2.0 * x - 1.0, 0.0, 3.0, 1e-300, 4 * EPS),
    "cubic": (lambda x: x**3 - 2.0 * x - 5.0, 2.0, 3.0, 1e-300, 4 * EPS),
    "cubic, loose": (lambda x: x**3 - 2.0 * x - 5.0, 2.0, 3.0, 1e-2, 4 * EPS),
    "cubic, relative": (lambda x: x**3 - 2.0 * x - 5.0, 2.0, 3.0, 1e-300, 1e-6),
    "reversed bracket": (lambda x: x**3 - 2.0 * x - 5.0, 3.0, 2.0, 1e-300, 4 * EPS),
    "step": (lambda x: math.copysign(1.0, x - 0.3), 0.0, 1.0, 1e-300, 4 * EPS),
    "flat near the root": (lambda x: (x - 0.7) ** 9, 0.0, 1.0, 1e-300, 4 * EPS),
    "steep far off": (lambda x: math.expm1(30.0 * (x - 0.2)), -1.0, 1.0, 1e-300, 4 * EPS),
    "exp minus a constant": (lambda x: math.exp(x) - 2.0, -3.0, 5.0, 1e-12, 4 * EPS),
    "tiny values": (lambda x: 1e-200 * (x - 0.3) ** 3, -1.0, 1.0, 1e-300, 4 * EPS),
    "tiny and steep": (lambda x: 1e-300 * math.expm1(40.0 * (x - 0.1)), -1.0, 1.0, 1e-300, 4 * EPS),
    "huge values": (lambda x: 1e300 * (x - 0.3) ** 3, -1.0, 1.0, 1e-300, 4 * EPS),
    "huge and steep": (lambda x: 1e305 * math.expm1(5.0 * (x - 0.4)), -1.0, 2.0, 1e-300, 4 * EPS),
    "root near zero": (lambda x: math.copysign(1.0, x - 1e-200), -1.0, 1.0, 1e-300, 4 * EPS),
    "root at zero, absolute": (lambda x: x * abs(x), -1.0, 2.0, 1e-9, 4 * EPS),
    "tanh": (lambda x: math.tanh(50.0 * (x - 0.123)), -2.0, 3.0, 1e-300, 4 * EPS),
}


@pytest.mark.parametrize("case", LITERAL)
def test_literal_functions_give_scipys_root_in_as_many_iterations(roots, case):
    f, a, b, xtol, rtol = LITERAL[case]
    root, iterations, converged = scipy_root(f, a, b, xtol, rtol, maxiter=1000)
    assert converged
    assert roots.brent_root(f, a, b, xtol, rtol, max_iterations=1000) == root
    assert roots.brent_root(f, a, b, xtol, rtol, max_iterations=iterations) == root
    with pytest.raises(RuntimeError, match=f"no convergence in {iterations - 1} iterations"):
        roots.brent_root(f, a, b, xtol, rtol, max_iterations=iterations - 1)


@pytest.mark.parametrize(("f", "a", "b", "exact"), [
    (lambda x: 2.0 * x - 1.0, 0.0, 3.0, 0.5),  # the first secant step lands on the root
    (lambda x: x**3 - 8.0, 0.0, 3.0, 2.0),
    (lambda x: (x - 0.7) ** 9, 0.0, 1.0, 0.7),
    (lambda x: math.tanh(50.0 * (x - 0.123)), -2.0, 3.0, 0.123),
])
def test_the_root_lies_within_the_tolerance(roots, f, a, b, exact):
    for xtol, rtol in ((1e-300, 4 * EPS), (1e-6, 4 * EPS), (1e-300, 1e-8), (0.05, 4 * EPS)):
        root = roots.brent_root(f, a, b, xtol, rtol, max_iterations=1000)
        assert abs(root - exact) <= xtol + rtol * abs(exact) + 2 * EPS * abs(exact), (xtol, rtol, root)


def test_a_zero_at_an_end_of_the_bracket_is_that_end(roots):
    assert roots.brent_root(lambda x: x - 1.0, 1.0, 2.0, 1e-12) == 1.0
    assert roots.brent_root(lambda x: x - 2.0, 1.0, 2.0, 1e-12) == 2.0
    assert roots.brent_root(lambda x: x - 2.0, 2.0, 2.0, 1e-12) == 2.0  # a bracket of zero width on the root
    assert roots.brent_root(lambda x: -0.0 if x == 1.0 else 1.0, 1.0, 2.0, 1e-12) == 1.0  # -0.0 is a zero
    assert roots.brent_root(lambda x: x * x, 0.0, 2.0, 1e-12) == 0.0  # no sign change needed when f(a) = 0


def test_the_default_iteration_limit_is_scipys_100(roots):
    def f(x):
        return math.copysign(1.0, x - 1e-200)

    _, iterations, converged = scipy_root(f, -1.0, 1.0, 1e-300)
    assert (iterations, converged) == (100, False)
    with pytest.raises(RuntimeError, match=r"no convergence in 100 iterations; last estimate x = "):
        roots.brent_root(f, -1.0, 1.0, 1e-300)


def test_the_default_relative_tolerance_is_four_epsilons(roots):
    f = LITERAL["cubic"][0]
    assert roots.MINIMUM_RELATIVE_TOLERANCE == 4 * EPS
    assert roots.brent_root(f, 2.0, 3.0, 1e-300) == brentq(f, 2.0, 3.0, xtol=1e-300, rtol=4 * EPS)
    assert roots.brent_root(f, 2.0, 3.0, 1e-300, rtol=4 * EPS) == brentq(f, 2.0, 3.0, xtol=1e-300, rtol=4 * EPS)


@pytest.mark.parametrize(("arguments", "error", "message"), [
    ((lambda x: x * x, 1.0, 2.0, 1e-14), ValueError, r"f\(a\) = 1.0 and f\(b\) = 4.0 must differ in sign "
                                                     r"\(a = 1.0, b = 2.0\)"),
    ((lambda x: -x * x, -1.0, -2.0, 1e-14), ValueError, r"f\(a\) = -1.0 and f\(b\) = -4.0 must differ"),
    ((lambda x: -1.0 if x < 1.5 else math.nan, 1.0, 2.0, 1e-14), ValueError, "the function is NaN at x = 2.0"),
    ((lambda x: math.nan, 1.0, 2.0, 1e-14), ValueError, "the function is NaN at x = 1.0"),
    ((lambda x: math.nan if 0.1 < x < 0.9 else x - 0.5, 0.0, 1.0, 1e-14), ValueError, "NaN at x = 0.5"),
    ((lambda x: x, -1.0, 1.0, 0.0), ValueError, "xtol = 0.0 must be > 0"),
    ((lambda x: x, -1.0, 1.0, -1e-9), ValueError, "xtol = -1e-09 must be > 0"),
    ((lambda x: x, -1.0, 1.0, math.nan), ValueError, "xtol = nan must be > 0"),
    ((lambda x: x, -1.0, 1.0, 1e-14, 1e-17), ValueError,
     r"rtol = 1e-17 must be >= 8.881784197001252e-16 \(4 machine epsilons\)"),
    ((lambda x: x, -1.0, 1.0, 1e-14, math.nextafter(4 * EPS, 0.0)), ValueError, "rtol = 8.881784197001251e-16 must"),
    ((lambda x: x, -1.0, 1.0, 1e-14, math.nan), ValueError, "rtol = nan must be >="),
    ((lambda x: math.copysign(1.0, x - 0.3), 0.0, 1.0, 1e-300, 4 * EPS, 3), RuntimeError,
     "no convergence in 3 iterations"),
])
def test_what_it_cannot_solve_is_refused_with_the_reason(roots, arguments, error, message):
    with pytest.raises(error, match=message):
        roots.brent_root(*arguments)


def test_the_first_evaluations_are_the_ends_and_every_value_is_a_float(roots):
    seen = []

    def f(x):
        seen.append(x)
        return int(x > 0.25) * 2 - 1  # an int: brent_root converts every value with float()

    root = roots.brent_root(f, 0.0, 1.0, 1e-300)
    assert seen[:2] == [0.0, 1.0]
    assert root == brentq(lambda x: float(f(x)), 0.0, 1.0, xtol=1e-300)

"""Shared fixtures: the FMUs built from fmu_src/ into a temporary folder, once per test session."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

# One fixed profile everywhere (CI and developers alike): reproducible examples, no timing deadline.  Which
# examples a derandomized run draws depends on the Hypothesis version, which pyproject.toml therefore pins.
settings.register_profile("fixed", max_examples=200, deadline=None, derandomize=True, database=None,
                          suppress_health_check=[HealthCheck.too_slow])
# The deep run before a release: `pytest tests/test_properties_plant.py --hypothesis-profile=deep
# --hypothesis-seed=N` for several N (see the README's Reliability section).
settings.register_profile("deep", max_examples=10_000, deadline=None, derandomize=False, database=None,
                          suppress_health_check=list(HealthCheck))
settings.load_profile("fixed")

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import worker_exit  # noqa: E402 - a worker that crashes at exit fails the run
from worker_exit import pytest_testnodeready  # noqa: E402, F401

import build_fmu  # noqa: E402


@pytest.fixture(scope="session")
def built_fmus(tmp_path_factory) -> dict[str, Path]:
    """Every model of build_fmu.MODELS built from the current sources (not dist/)."""
    dest = tmp_path_factory.mktemp("fmus")
    return {model.name: build_fmu.build(model, dest) for model in build_fmu.MODELS}


@pytest.fixture(scope="session")
def built_fmi3_fmus(built_fmus) -> dict[str, Path]:
    """The FMI 3.0 editions (build_fmu.FMI3_MODELS) built from the current sources, in ``fmi3/`` beside the
    FMI 2.0 ones of ``built_fmus`` (the layout of dist/)."""
    dest = next(iter(built_fmus.values())).parent
    return {model.name: build_fmu.build(model, dest) for model in build_fmu.FMI3_MODELS}


def _need_a_compiler() -> None:
    """Skip without a C compiler (a failure in CI)."""
    import os

    from c_fmus import compiler

    if compiler() is None:
        reason = "no C compiler: install gcc to build the C test FMUs"
        if os.environ.get("CI"):
            pytest.fail(f"{reason} (CI is set: a missing tool is a failure, not a skip)")
        pytest.skip(reason)


@pytest.fixture(scope="session")
def c_fmus(tmp_path_factory) -> dict[str, Path]:
    """The C test FMUs of tests/cfmus/ (tests/c_fmus.py), built with the system compiler; skipped without one,
    a failure in CI."""
    from c_fmus import MODELS, build

    _need_a_compiler()
    dest = tmp_path_factory.mktemp("c-fmus")
    fmus = {name: build(name, dest) for name in MODELS}
    fmus["BouncingBallNoRollback"] = build("BouncingBall", dest, can_roll_back=False)
    return fmus


@pytest.fixture(scope="session")
def c_fmus3(tmp_path_factory) -> dict[str, Path]:
    """The FMI 3.0 C test FMUs (tests/c_fmus3.py): every model of c_fmus3.MODELS, BouncingBall3NoEarlyReturn
    (never returns early) and NoState3 (the ball without state access), compiled two at a time."""
    from concurrent.futures import ThreadPoolExecutor

    from c_fmus3 import MODELS, build

    _need_a_compiler()
    dest = tmp_path_factory.mktemp("c-fmus3")
    variants = {name: (name, {}) for name in MODELS}
    variants["BouncingBall3NoEarlyReturn"] = ("BouncingBall3", {"early_return": False})
    variants["NoState3"] = ("BouncingBall3", {"identifier": "NoState3", "can_get_and_set_state": False})
    with ThreadPoolExecutor(max_workers=2) as pool:
        futures = {key: pool.submit(build, name, dest, **options) for key, (name, options) in variants.items()}
        return {key: future.result() for key, future in futures.items()}


@pytest.fixture(scope="session")
def crash_fmu(c_fmus, tmp_path_factory) -> Path:
    """A C FMU whose doStep segfaults when its parameter k is negative (tests/sweep_crash.py)."""
    from sweep_crash import build_crash_fmu

    return build_crash_fmu(tmp_path_factory.mktemp("crash-fmu"))


def null_device_problem(path: str = "/dev/null") -> str | None:
    """What is wrong with ``path`` if it is not a character device any more (a test that replaced it), else None."""
    import os
    import stat

    try:
        mode = os.lstat(path).st_mode
    except OSError as error:
        return f"{path} is gone ({error.strerror})"
    return None if stat.S_ISCHR(mode) else f"{path} is no longer a character device (mode {stat.filemode(mode)})"


@pytest.hookimpl(trylast=True)
def pytest_sessionfinish(session):
    """After every test: the system's /dev/null must still be a character device (issue 24: outputs pointed at it
    used to replace it with a regular file, as root), and every xdist worker must have exited 0
    (tests/worker_exit.py)."""
    problem = null_device_problem()
    if problem is not None:
        print(f"\nERROR: after the tests, {problem}: a test or the code under test replaced it", file=sys.stderr)
        session.exitstatus = pytest.ExitCode.TESTS_FAILED
    worker_exit.pytest_sessionfinish(session)

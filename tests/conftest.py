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

from worker_exit import pytest_sessionfinish, pytest_testnodeready  # noqa: E402, F401 - a worker that crashes at exit fails the run

import build_fmu  # noqa: E402


@pytest.fixture(scope="session")
def built_fmus(tmp_path_factory) -> dict[str, Path]:
    """Every model of build_fmu.MODELS built from the current sources (not dist/)."""
    dest = tmp_path_factory.mktemp("fmus")
    return {model.name: build_fmu.build(model, dest) for model in build_fmu.MODELS}


@pytest.fixture(scope="session")
def c_fmus(tmp_path_factory) -> dict[str, Path]:
    """The C test FMUs of tests/cfmus/ (tests/c_fmus.py), built with the system compiler; skipped without one,
    a failure in CI."""
    import os

    from c_fmus import MODELS, build, compiler

    if compiler() is None:
        reason = "no C compiler: install gcc to build the C test FMUs"
        if os.environ.get("CI"):
            pytest.fail(f"{reason} (CI is set: a missing tool is a failure, not a skip)")
        pytest.skip(reason)
    dest = tmp_path_factory.mktemp("c-fmus")
    fmus = {name: build(name, dest) for name in MODELS}
    fmus["BouncingBallNoRollback"] = build("BouncingBall", dest, can_roll_back=False)
    return fmus

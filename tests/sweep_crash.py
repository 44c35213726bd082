"""A C FMU that segfaults for some parameter values, the sweep over it, and its measure: for the tests of
``tests/cosim/test_sweep_crash.py`` and ``test_sweep_dask.py`` (importable by every worker, local or Dask, as
``sweep_crash``)."""

from __future__ import annotations

import collections
from pathlib import Path

import pytest
from c_fmus import Var, build

from harness.cosim.master import Instance, System
from harness.cosim.sweep import SystemSource

# y = k t; a doStep with k < 0 writes through a null pointer (SIGSEGV), as a broken FMU would
CRASH_C = """
#define N_REAL 3
#define N_INTEGER 0
#define N_BOOLEAN 0
#define N_STRING 0
#define CAN_ROLL_BACK 1
#include "fmu_frame.c"

static void model_start(Model *m) { m->v.r[2] = 1.0; }

static void model_outputs(Model *m) { m->v.r[1] = m->v.r[2] * m->v.time; }

static fmi2Status model_step(Model *m, double t, double h) {
    (void)t; (void)h;
    if (m->v.r[2] < 0) *(volatile int *)0 = 1;
    return fmi2OK;
}
"""
CRASH_VARIABLES = [Var("u", "Real", "input", 0, 0.0), Var("y", "Real", "output", 1),
                   Var("k", "Real", "parameter", 2, 1.0)]
CRASHERS = (37, 150)  # the scenarios whose k is negative
STOP_TIME = 0.05


def build_crash_fmu(dest: Path) -> Path:
    return build("Crash", dest, code=CRASH_C, variables=CRASH_VARIABLES)


def final_y(result) -> dict:
    """The measure: the final value of ``g.y``."""
    return {"y": float(result.values["g.y"][-1])}


final_y.columns = {"y": float}


def crash_source(fmu) -> SystemSource:
    return SystemSource(System(instances=[Instance("g", str(fmu))]))


def crash_values(count: int = 200) -> list[dict]:
    return [{"g.k": -1.0 if i in CRASHERS else float(i)} for i in range(count)]


def check_only_the_crashers_failed(result, count: int = 200) -> None:
    statuses = collections.Counter(row["status"] for row in result.rows)
    assert statuses == {"ok": count - len(CRASHERS), "failed": len(CRASHERS)}, statuses
    assert [row["scenario"] for row in result.rows if row["status"] == "failed"] == list(CRASHERS)
    for row in result.rows:
        if row["status"] == "ok":
            assert row["y"] == pytest.approx(row["g.k"] * STOP_TIME)
        else:
            assert "died" in row["message"] and "SIGSEGV" in row["message"], row["message"]

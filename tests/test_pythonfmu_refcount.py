"""PythonFMU 0.7.0's fmi2Instantiate takes one reference too many from its slave module's ``__dict__``: the
master gives it back (``fmu_cache.compensate_pythonfmu_dict_release``), or the dict is freed while in use and the
garbage collector crashes later (segfaults seen in test sessions, wherever the collection happened to run)."""

from __future__ import annotations

import gc
import sys

from harness.cosim.master import Instance, Master, System


def _deficit(module_dict) -> int:
    """How far the dict's reference count is below the references the collector can see (0 when right;
    sys.getrefcount counts its own argument)."""
    gc.collect()
    return len(gc.get_referrers(module_dict)) - (sys.getrefcount(module_dict) - 1)


def test_instantiating_a_pythonfmu_fmu_leaves_its_module_dict_counted_right(built_fmus):
    def run(name):
        Master(System([Instance(name, built_fmus["BangBangController"])]), step=0.1).simulate(0.0, 0.2)

    run("warm-up")  # loads this content and imports its module
    module_dict = vars(sys.modules["BangBangController"])
    before = _deficit(module_dict)  # other hosts in this process (FMPy, libcosim) may have taken some already
    for i in range(4):  # distinct instance names: each is a new fmi2Instantiate, not a reset of a pooled one
        run(f"controller{i}")
    assert vars(sys.modules["BangBangController"]) is module_dict
    assert _deficit(module_dict) <= before

"""PythonFMU 0.7.0's fmi2Instantiate takes one reference too many from its slave module's ``__dict__``: the
master gives it back (``fmu_cache.compensate_pythonfmu_dict_release``), or the dict is freed while in use and the
garbage collector crashes later (segfaults seen in test sessions, wherever the collection happened to run)."""

from __future__ import annotations

import gc
import sys

from harness.master import Instance, Master, System


def test_instantiating_a_pythonfmu_fmu_leaves_its_module_dict_counted_right(built_fmus):
    # distinct instance names: every one is a new fmi2Instantiate, not a reset of a pooled instance
    for i in range(4):
        Master(System([Instance(f"controller{i}", built_fmus["BangBangController"])]), step=0.1).simulate(0.0, 0.2)
    gc.collect()
    module_dict = vars(sys.modules["BangBangController"])
    # sys.getrefcount counts its own argument; every other reference is a referrer the collector knows
    assert sys.getrefcount(module_dict) - 1 >= len(gc.get_referrers(module_dict))

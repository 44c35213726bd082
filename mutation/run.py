"""Mutation testing of one module with cosmic-ray (pinned in pyproject.toml's ``mutation`` extra).

    .venv/bin/python mutation/run.py fmu_src/plant/contact_plant_physics.py

The project's tracked files are copied into a scratch folder, where cosmic-ray changes the module one
mutation at a time and runs the module's tests (``TESTS`` below: a fast set for every mutant, all of them for
those that survive it; one process, ``-x``, no xdist).  A mutant is killed when the tests fail or exceed the
time limit (4 times the unmutated run, at least 15 s).  The
working tree is never touched.  Printed: every surviving mutant (line, operator, the line before and after)
that ``mutation/equivalent.toml`` does not list as equivalent, and one summary line with the score:
killed / (mutants - listed equivalents).  Exit status 0 when nothing unexplained survived, 1 otherwise.

Operators: one mutant per place and kind, where slips hide from numeric tests: a number + 1 (tolerances,
bounds, counts); + and - swapped; comparisons moved across their boundary (< and <=, > and >=) or negated
(== and !=, is and is not, in and not in); ``not`` added to a condition or removed; True and False, ``and``
and ``or``, ``break`` and ``continue`` swapped; a for loop made to run zero times; an exception type
replaced.  Not used: * and / swapped, ** and unary minus changed (in a first run on the plant physics 20 of
25 such mutants died at the first test, and they were a third of all mutants: machine time for little), the
bitwise, shift, modulo and floor-division replacements (on floats they only raise TypeError), decorator
removal.  ``--fast`` runs the first test set only (a quick look: some of its survivors die in the others).
"""

from __future__ import annotations

import argparse
import fnmatch
import json
import os
import re
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

try:
    import tomllib
except ImportError:  # Python 3.10
    import toml as tomllib  # installed with cosmic-ray

ROOT = Path(__file__).resolve().parent.parent
EQUIVALENTS = ROOT / "mutation" / "equivalent.toml"

# The behavioural tests of each module (first match wins), in two sets: every mutant meets the first (fast)
# set, a mutant that survives it meets the second (more of them; none: the first is all).  Not included:
# tests that compare sources with stored copies (tests/test_dist.py, the identical-copies test of
# tests/test_fmu_imports.py), which any change of an FMU source fails for reasons of its own, and the
# command-line tests of the design (they run the same functions, 20 s more per mutant).  Missing files are
# left out (a module's tests may not exist yet).
PLANT = ["tests/test_plant_physics.py", "tests/test_properties_plant.py", "tests/test_plant_fmu.py"]
HANGS = [f"tests/test_hardening.py::{name}" for name in (  # the API's stops, timeouts and hangs (seconds each)
    "test_a_slow_run_stops_at_the_timeout_with_what_it_recorded",
    "test_a_doStep_looping_in_python_is_interrupted_and_named",
    "test_on_hang_is_called_when_a_native_call_cannot_be_interrupted",
    "test_a_terminate_looping_in_python_is_interrupted_and_the_complete_result_kept",
    "test_a_parameter_read_after_initialization_that_hangs_is_interrupted_and_named")]
MASTER_FAST = ["tests/cosim/test_master_edges.py", "tests/cosim/test_c_fmus.py", "tests/cosim/test_master_fmi3_me.py",
               "tests/cosim/test_model_exchange_edges.py", "-k", "not cli and not usage_errors"]  # the C FMUs only
MASTER = [*MASTER_FAST[:4], "tests/cosim/test_c_fmus3.py", "tests/cosim/test_master_events.py",
          "tests/test_cosimulation.py", "tests/test_forms.py", "tests/cosim/test_messages.py",
          "tests/cosim/test_experiment.py", "tests/cosim/test_connections.py", "tests/test_reliability.py",
          "tests/cosim/test_pythonfmu_refcount.py", "tests/cosim/test_progress.py",
          *HANGS]
ME_FAST = ["tests/cosim/test_model_exchange_edges.py", "tests/cosim/test_master_fmi3_me.py",
           "tests/cosim/test_master_edges.py", "-k", "not cli and not usage_errors"]
ME = [*ME_FAST[:3], "tests/test_forms.py", "tests/cosim/test_messages.py", "tests/cosim/test_c_fmus.py"]
FMI3_FAST = ["tests/cosim/test_master_fmi3_me.py", "tests/cosim/test_model_exchange_edges.py",
             "tests/cosim/test_master_edges.py", "tests/cosim/test_c_fmus3.py", "-k", "not cli and not usage_errors"]
FMI3 = [*FMI3_FAST[:4], "tests/test_forms.py", "tests/cosim/test_messages.py"]
SWEEP_API = ["tests/cosim/test_sweep_specs.py", "tests/cosim/test_sweep.py"]
SWEEP_MORE = ["tests/cosim/test_sweep_generic.py", "tests/cosim/test_sweep_crash.py", "tests/test_sweep_cli.py"]
TESTS = {
    "fmu_src/plant/contact_plant_physics.py": (["tests/test_plant_physics.py"], PLANT),
    "fmu_src/plant/contact_plant_roots.py": (["tests/test_roots.py"], ["tests/test_roots.py", *PLANT]),
    "fmu_src/plant/ContactPlant.py": (["tests/test_plant_fmu.py"], PLANT),
    # the FMI 3.0 plant's Model Exchange modes and the controller's contact latch, as plain functions
    "fmu_src/plant/contact_plant_me.py": (["tests/test_plant_me.py"],  # then FMPy on the FMU built from it
                                          ["tests/test_plant_me.py", "tests/test_fmi3_fmus.py", "-k",
                                           "plant_me or model_exchange_follows or model_exchange_locates"]),
    "fmu_src/controller/bangbang_contact.py": (["tests/test_plant_me.py"], []),
    "fmu_src/controller/bangbang_design.py": (["tests/test_design.py", "-k", "not cli and not fmu"],
                                              ["tests/test_design.py"]),
    "fmu_src/controller/bangbang_robust.py": (["tests/test_robust.py", "-k",
                                               "not cli and not fmu and not other_plants"],
                                              ["tests/test_robust.py", "-k", "not cli"]),
    "fmu_src/controller/bangbang_schedule.py": (["tests/test_schedule.py"],
                                                ["tests/test_schedule.py", "tests/test_controller_fmu.py"]),
    "fmu_src/controller/bangbang_roots.py": (["tests/test_roots.py"], ["tests/test_roots.py", "tests/test_design.py"]),
    "fmu_src/controller/BangBangController.py": (["tests/test_controller_fmu.py"], []),
    # the FMI 3.0 slaves: their FMUs built from the sources and run in FMPy and ecos
    "fmu_src/*/*Fmi3.py": (["tests/test_fmi3_fmus.py"], []),
    "fmu_src/*_pythonfmu.py": (["tests/test_exit.py"], []),
    "harness/reference.py": (["tests/test_reference.py"],
                             ["tests/test_reference.py", "tests/test_against_reference.py"]),
    "harness/outcomes.py": (["tests/test_sweep_outcomes.py", "-k", "hand_made or between_samples or never"],
                            ["tests/test_sweep_outcomes.py"]),
    "harness/design.py": (["tests/test_design.py"], []),
    "harness/scenario*.py": (["tests/test_cosimulation.py"], ["tests/test_cosimulation.py", "tests/test_ssp.py"]),
    "harness/sweep_*.py": (["tests/test_sweep_outcomes.py"],
                           ["tests/test_sweep_outcomes.py", "tests/cosim/test_sweep.py"]),
    "harness/cosim/archive.py": (["tests/cosim/test_archive.py"],
                                 ["tests/cosim/test_archive.py", "tests/test_hardening.py"]),
    # the SSP reader and writer: their own tests, then every test that names an SSP (the command lines too)
    "harness/cosim/ssp.py": (["tests/test_ssp.py"],
                             ["tests/test_ssp.py", "tests/test_hardening.py", "tests/cosim/test_experiment.py",
                              "tests/cosim/test_cli_generic.py", "tests/cosim/test_sweep_specs.py",
                              "tests/cosim/test_sweep_generic.py", "tests/cosim/test_messages.py", "-k",
                              "ssp or component_name or xml or annotation_attribute or level_and_direction or "
                              "experiment_and_parameter or expands_1000_fold or long_names"]),
    "harness/cosim/fmu_cache.py": (["tests/cosim/test_reuse.py", "tests/cosim/test_pythonfmu_refcount.py", "-k",
                                    "not 2000_scenarios"],  # 38 s of the 45
                                   ["tests/cosim/test_reuse.py", "tests/cosim/test_pythonfmu_refcount.py",
                                    "tests/cosim/test_archive.py", "tests/cosim/test_master_edges.py",
                                    "tests/cosim/test_c_fmus.py", "tests/test_cosimulation.py"]),
    # the sweeps: the Python API with one worker first (the command-line runs and the pools of two second)
    "harness/cosim/sweep.py": ([*SWEEP_API, "-k", "not cli and not bench and not two_dimensional and not killing"],
                               [*SWEEP_API, *SWEEP_MORE]),
    "harness/cosim/sweep_workers.py": (["tests/cosim/test_sweep_workers.py", "tests/cosim/test_sweep.py",
                                        "tests/cosim/test_sweep_crash.py"],
                                       ["tests/cosim/test_sweep_workers.py", "tests/cosim/test_sweep.py",
                                        "tests/cosim/test_sweep_crash.py",
                                        "tests/test_sweep_cli.py", "tests/cosim/test_sweep_dask.py"]),
    "harness/cosim/sweep_map.py": (["tests/cosim/test_sweep_map.py", "tests/test_sweep_report.py"],
                                   ["tests/cosim/test_sweep_map.py", "tests/test_sweep_report.py",
                                    "tests/cosim/test_sweep_generic.py"]),
    "harness/cosim/sweep_outcomes.py": (["tests/cosim/test_sweep_generic.py", "-k",
                                         "hand_made or types_follow or without_events"],
                                        ["tests/cosim/test_sweep_generic.py"]),
    # the files of a run: their own tests, then the runs that write every FMI type and the engine's command
    "harness/cosim/results_io.py": (["tests/cosim/test_results_io.py"],
                                    ["tests/cosim/test_results_io.py", *(f"tests/cosim/{name}" for name in (
                                        "test_master_fmi3_me.py::test_every_fmi3_type_is_set_connected_recorded_"
                                        "and_written",
                                        "test_master_fmi3_me.py::test_the_cli_runs_a_model_exchange_fmu_beside_a_"
                                        "co_simulation_one",
                                        "test_c_fmus.py::test_every_fmi_type_is_set_connected_recorded_and_"
                                        "written",
                                        "test_cli_generic.py::test_the_engines_own_command_runs_any_system_and_"
                                        "has_none_built_in"))]),
    # the tube and event-time comparison: its own tests (beside the references'), then the FMUs against them
    "harness/cosim/compare.py": (["tests/cosim/test_compare.py", "tests/test_reference.py"],
                                 ["tests/cosim/test_compare.py", "tests/test_reference.py",
                                  "tests/test_against_reference.py"]),
    # the generic figure: its own tests, then the command that draws it
    "harness/cosim/plots.py": (["tests/cosim/test_plots.py", "tests/cosim/test_messages.py", "-k", "figure"],
                               ["tests/cosim/test_plots.py", "tests/cosim/test_messages.py",
                                "tests/cosim/test_cli_generic.py::test_output_variables_select_the_columns_of_the_"
                                "csv_and_the_figure"]),
    "harness/cosim/events.py": (["tests/cosim/test_master_events.py"],
                                ["tests/cosim/test_master_events.py", "tests/cosim/test_c_fmus.py"]),
    "harness/cosim/variables.py": (["tests/cosim/test_variables.py"],
                                   ["tests/cosim/test_variables.py",
                                    "tests/test_hardening.py::test_start_values_are_converted_to_their_type_or_refused",
                                    "tests/cosim/test_c_fmus.py"]),
    "harness/cosim/connections.py": (["tests/cosim/test_connections.py", "-k", "not master and not command_line"],
                                     ["tests/cosim/test_connections.py"]),
    # The master and its instance kinds: the small C FMUs first (seconds), then the project's FMUs.
    "harness/cosim/master.py": (MASTER_FAST, MASTER),
    # what a run returns and what a system is made of: their own tests, then every run of the master
    "harness/cosim/result.py": (["tests/cosim/test_result.py"], ["tests/cosim/test_result.py", *MASTER_FAST]),
    "harness/cosim/system.py": (["tests/cosim/test_system.py"], ["tests/cosim/test_system.py", *MASTER_FAST]),
    "harness/cosim/experiment.py": (["tests/cosim/test_experiment.py", "-k",  # the command-line runs second
                                     "not first_run and not told and not names_where and not ssp"],
                                    ["tests/cosim/test_experiment.py"]),
    "harness/cosim/fmi_log.py": (["tests/cosim/test_messages.py"],
                                 ["tests/cosim/test_messages.py", "tests/cosim/test_master_edges.py",
                                  "tests/cosim/test_c_fmus.py", "tests/cosim/test_c_fmus3.py",
                                  "tests/test_plant_fmu.py"]),
    "harness/cosim/delay.py": (["tests/cosim/test_delay.py"],
                               ["tests/cosim/test_delay.py", "tests/test_sweep_outcomes.py", "-k", "latency"]),
    "harness/cosim/outputs.py": (["tests/cosim/test_output_files.py"],
                                 ["tests/cosim/test_output_files.py", "tests/test_outputs.py"]),
    "harness/cosim/progress.py": (["tests/cosim/test_progress.py", "-k", "not terminal_only"],
                                  ["tests/cosim/test_progress.py"]),
    "harness/cosim/exit_guard.py": (["tests/test_exit.py"], []),
    "harness/cosim/watchdog.py": ([*HANGS, *(f"tests/cosim/test_master_edges.py::{name}" for name in (
        "test_a_stop_requested_during_a_run_stops_it_between_fmu_calls_with_the_rows_so_far",
        "test_a_stop_requested_between_runs_stops_the_next_run_at_once",
        "test_the_timeout_of_a_finished_run_does_not_stop_the_next_one"))],
        ["tests/test_hardening.py", "tests/cosim/test_progress.py"]),
    "harness/cosim/instances/model_exchange.py": (ME_FAST, ME),
    "harness/cosim/instances/integrators.py": (ME_FAST, ME),
    "harness/cosim/instances/fmi2_access.py": (MASTER_FAST, MASTER),  # every FMI 2.0 read and write
    "harness/cosim/instances/fmi3_access.py": (FMI3_FAST, FMI3),
    "harness/cosim/instances/fmi3_*.py": (FMI3_FAST, FMI3),
    # the command lines: in-process tests of the parsing first, then usage errors as a user meets them
    "harness/cosim/cli_util.py": (["tests/cosim/test_cli_util.py", "tests/test_help_texts.py",
                                   "tests/test_hardening.py::test_boolean_start_values_are_words_or_0_and_1_on_the_"
                                   "command_line"],
                                  ["tests/cosim/test_cli_util.py", "tests/test_cli.py", "tests/test_vocabulary.py"]),
    "harness/cosim/system_cli.py": (["tests/cosim/test_system_cli.py"],
                                    ["tests/cosim/test_system_cli.py", "tests/cosim/test_cli_generic.py",
                                     "tests/cosim/test_connections.py", "tests/test_vocabulary.py"]),
    "harness/cosim/simulate_cli.py": (["tests/cosim/test_simulate_cli.py", "tests/cosim/test_messages.py"],
                                      ["tests/cosim/test_simulate_cli.py", "tests/cosim/test_cli_generic.py",
                                       "tests/cosim/test_messages.py", "tests/cosim/test_experiment.py",
                                       "tests/test_cli.py"]),
    "harness/cosim/sweep_cli.py": (["tests/cosim/test_sweep_cli_generic.py", "tests/cosim/test_sweep_generic.py"],
                                   ["tests/cosim/test_sweep_cli_generic.py", "tests/cosim/test_sweep_generic.py",
                                    "tests/test_sweep_cli.py", "tests/test_vocabulary.py"]),
    "harness/cosim/__main__.py": (["tests/cosim/test_cli_generic.py", "-k", "engines_own or version"],
                                  ["tests/cosim/test_cli_generic.py", "tests/test_vocabulary.py"]),
    # what an instance does when it is closed decides whether the next run can reuse it
    "harness/cosim/instances/base.py": (MASTER_FAST, [*MASTER, *(f"tests/cosim/test_reuse.py::{name}" for name in (
        "test_a_reset_that_reproduces_a_fresh_instance_is_checked_once_and_reused",
        "test_an_instance_that_failed_is_not_handed_out_in_its_failed_state"))]),
    "harness/cosim/instances/*.py": (MASTER_FAST, MASTER),
    "harness/cosim/*.py": (["tests/cosim/test_master_events.py"],
                           ["tests/cosim/test_master_events.py", "tests/cosim/test_c_fmus.py",
                            "tests/cosim/test_cli_generic.py", "tests/test_reliability.py"]),
}

OPERATORS = [  # regular expressions matching the whole operator name
    r"core/NumberReplacer",
    r"core/ReplaceBinaryOperator_(Add_Sub|Sub_Add)",
    r"core/ReplaceComparisonOperator_(Lt_LtE|LtE_Lt|Gt_GtE|GtE_Gt|Eq_NotEq|NotEq_Eq|Is_IsNot|IsNot_Is|In_NotIn|NotIn_In)",
    r"core/AddNot",
    r"core/ReplaceUnaryOperator_Delete_Not",
    r"core/(ReplaceTrueWithFalse|ReplaceFalseWithTrue|ReplaceAndWithOr|ReplaceOrWithAnd)",
    r"core/(ReplaceBreakWithContinue|ReplaceContinueWithBreak|ZeroIterationForLoop|ExceptionReplacer)",
]


def tests_for(module: str) -> tuple[list[str], list[str]]:
    """The first and the second test arguments for ``module`` (files that do not exist left out)."""
    for pattern, (first, second) in TESTS.items():
        if fnmatch.fnmatch(module, pattern):
            return _existing(first), _existing(second)
    raise SystemExit(f"mutation/run.py: no tests are configured for {module!r}; add it to TESTS")


def _existing(arguments: list[str]) -> list[str]:
    kept, skip_value = [], False
    for argument in arguments:
        if skip_value or argument.startswith("-") or (ROOT / argument.partition("::")[0]).exists():
            kept.append(argument)  # a file, or a test of one (tests/x.py::test_y)
        skip_value = argument == "-k"
    return kept if any((ROOT / argument.partition("::")[0]).is_file() for argument in kept) else []


def copy_project(destination: Path) -> None:
    tracked = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, check=True, capture_output=True).stdout
    for name in filter(None, tracked.decode().split("\0")):
        source = ROOT / name
        if source.is_file():
            target = destination / name
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, target)


def load_equivalents() -> dict[tuple[str, str, str], str]:
    if not EQUIVALENTS.exists():
        return {}
    entries = tomllib.loads(EQUIVALENTS.read_text())["equivalent"]
    return {(e["module"], _normal(e["line"]), _normal(e["mutant"])): e["reason"] for e in entries}


def _normal(line: str) -> str:
    return " ".join(line.split())


def changed_line(diff: str) -> tuple[int, str, str]:
    """(line number, original, mutant) of a one-line change in cosmic-ray's unified diff."""
    number, before, after = 0, "", ""
    for line in diff.splitlines():
        hunk = re.match(r"@@ -(\d+)", line)
        if hunk:
            number = int(hunk.group(1)) - 1
        elif line.startswith(("---", "+++")):
            continue
        elif line.startswith("-"):
            number, before = number + 1, line[1:]
        elif line.startswith("+"):
            after = line[1:]
        elif line.startswith(" ") and not before:
            number += 1
    return number, before, after


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("module", help="path of the module to mutate, relative to the project root")
    parser.add_argument("--keep", action="store_true", help="keep the scratch folder (printed)")
    parser.add_argument("--fast", action="store_true", help="the first test set only")
    parser.add_argument("--sample", type=int, default=1, metavar="N",
                        help="every N-th mutant only, in the order of the source (default 1: all)")
    parser.add_argument("--recheck", metavar="FOLDER", type=Path,
                        help="the scratch folder of an earlier --keep run of this module: test only its survivors "
                             "again, with the tests as they are now (the module itself must be unchanged)")
    args = parser.parse_args(argv)
    module = Path(args.module).as_posix()
    if not (ROOT / module).is_file():
        parser.error(f"{module!r} is not a file of this project")
    first, second = tests_for(module)
    if not first:
        first, second = second, []
    if args.recheck:
        return recheck(module, first, second if not args.fast else [], args.recheck)
    scratch = Path(tempfile.mkdtemp(prefix="mutation-"))
    try:
        return run(module, first, second if not args.fast else [], scratch, args.sample)
    finally:
        if args.keep:
            print(f"scratch folder: {scratch}")
        else:
            shutil.rmtree(scratch, ignore_errors=True)


def run(module: str, first: list[str], both: list[str], scratch: Path, sample: int = 1) -> int:
    from cosmic_ray.work_db import WorkDB, use_db
    from cosmic_ray.work_item import WorkerOutcome, WorkResult

    started = time.perf_counter()
    project = scratch / "project"
    copy_project(project)
    (scratch / "module.sha256").write_text(_sha256(ROOT / module))  # what --recheck must still find
    environment = _environment(project)
    session = scratch / "session.sqlite"
    config = _configure(module, first, scratch / "first.toml")
    subprocess.run([*COSMIC_RAY, "init", str(config), str(session)], cwd=project, env=environment, check=True)
    wanted = re.compile("|".join(f"(?:{pattern})$" for pattern in OPERATORS))
    with use_db(str(session), WorkDB.Mode.open) as db:
        unused = [item.job_id for item in db.pending_work_items
                  if not wanted.match(item.mutations[0].operator_name)
                  # a number + 1 only (cosmic-ray also makes - 1 at every odd occurrence)
                  or (item.mutations[0].operator_name == "core/NumberReplacer" and item.mutations[0].occurrence % 2)]
        db.set_multiple_results(unused, WorkResult(output="operator not used", worker_outcome=WorkerOutcome.SKIPPED))
        if sample > 1:
            ordered = sorted(db.pending_work_items, key=lambda item: (item.mutations[0].start_pos,
                                                                      item.mutations[0].operator_name))
            db.set_multiple_results([item.job_id for i, item in enumerate(ordered) if i % sample],
                                    WorkResult(output="not sampled", worker_outcome=WorkerOutcome.SKIPPED))
        count = len(list(db.pending_work_items))
    print(f"{module}: {count} mutants" + (f" (every {sample}th)" if sample > 1 else ""), flush=True)
    _exec_in_two_phases(module, first, both, scratch)
    return report(module, session, started)


def recheck(module: str, first: list[str], both: list[str], scratch: Path) -> int:
    """The survivors of an earlier run (kept in ``scratch``) against the tests of the working tree now."""
    started = time.perf_counter()
    project = scratch / "project"
    if (scratch / "module.sha256").read_text() != _sha256(ROOT / module):
        raise SystemExit(f"{module} has changed since the run kept in {scratch}: run it anew")
    shutil.rmtree(project)
    copy_project(project)
    left = _forget_survivors(module, scratch / "session.sqlite")
    print(f"{module}: {left} survivors of {scratch} tested again", flush=True)
    _exec_in_two_phases(module, first, both, scratch)
    return report(module, scratch / "session.sqlite", started)


def _forget_survivors(module: str, session: Path) -> int:
    """Make the survivors not listed as equivalent pending again; returns how many."""
    import sqlite3

    from cosmic_ray.work_db import WorkDB, use_db
    from cosmic_ray.work_item import TestOutcome

    equivalents = load_equivalents()
    with use_db(str(session), WorkDB.Mode.open) as db:
        again = [item.job_id for item, result in db.completed_work_items
                 if result.test_outcome == TestOutcome.SURVIVED
                 and (module, *map(_normal, changed_line(result.diff or "")[1:])) not in equivalents]
    with sqlite3.connect(session) as connection:
        connection.executemany("DELETE FROM work_results WHERE job_id = ?", [(job,) for job in again])
    return len(again)


def _exec_in_two_phases(module: str, first: list[str], both: list[str], scratch: Path) -> None:
    """Every pending mutant against the first tests, then those that survive them against all (``both``)."""
    project, session = scratch / "project", scratch / "session.sqlite"
    config = _configure(module, first, scratch / "first.toml")
    subprocess.run([*COSMIC_RAY, "exec", str(config), str(session)], cwd=project, env=_environment(project),
                   check=True)
    if both:
        left = _forget_survivors(module, session)
        print(f"{left} survived the first tests (not counting listed equivalents)", flush=True)
        if left:
            config = _configure(module, both, scratch / "both.toml")
            subprocess.run([*COSMIC_RAY, "exec", str(config), str(session)], cwd=project,
                           env=_environment(project), check=True)


def _sha256(path: Path) -> str:
    import hashlib

    return hashlib.sha256(path.read_bytes()).hexdigest()


COSMIC_RAY = [sys.executable, "-m", "cosmic_ray.cli"]  # its console script, run by this interpreter


def _environment(project: Path) -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(project), "PYTHONDONTWRITEBYTECODE": "1"}


def _configure(module: str, tests: list[str], config: Path) -> Path:
    """A cosmic-ray configuration that runs ``tests`` in the copy beside ``config`` (checked to pass unmutated)."""
    project = config.parent / "project"
    command = [sys.executable, "-m", "pytest", "-x", "-q", "-n", "0", "-p", "no:cacheprovider", *tests]
    begun = time.perf_counter()
    baseline = subprocess.run(command, cwd=project, env=_environment(project), capture_output=True, text=True)
    seconds = time.perf_counter() - begun
    if baseline.returncode != 0:
        print(baseline.stdout[-3000:] + baseline.stderr[-3000:])
        raise SystemExit(f"the tests fail without a mutation: {' '.join(tests)}")
    config.write_text(
        "[cosmic-ray]\n"
        f"module-path = {json.dumps(module)}\n"
        f"timeout = {max(15.0, 4 * seconds):.0f}\n"
        "excluded-modules = []\n"
        f"test-command = {json.dumps(shlex.join(command))}\n"
        "[cosmic-ray.distributor]\n"
        'name = "local"\n')
    print(f"tests: {' '.join(tests)} ({seconds:.1f} s unmutated)", flush=True)
    return config


def report(module: str, session: Path, started: float) -> int:
    from cosmic_ray.work_db import WorkDB, use_db
    from cosmic_ray.work_item import TestOutcome, WorkerOutcome

    equivalents = load_equivalents()
    killed = survived = equivalent = 0
    with use_db(str(session), WorkDB.Mode.open) as db:
        for item, result in sorted(db.completed_work_items, key=lambda pair: pair[0].mutations[0].start_pos):
            if result.worker_outcome == WorkerOutcome.SKIPPED:
                continue
            if result.test_outcome == TestOutcome.SURVIVED:
                number, before, after = changed_line(result.diff or "")
                if (module, _normal(before), _normal(after)) in equivalents:
                    equivalent += 1
                    continue
                survived += 1
                operator = item.mutations[0].operator_name.removeprefix("core/")
                print(f"SURVIVED {module}:{number} {operator}\n  - {before.strip()}\n  + {after.strip()}")
            else:
                killed += 1
    considered = killed + survived
    score = 100.0 * killed / considered if considered else 100.0
    print(f"{module}: {killed} of {considered} killed ({score:.1f} %), {survived} survived, {equivalent} "
          f"equivalent (mutation/equivalent.toml), {time.perf_counter() - started:.0f} s")
    return 0 if survived == 0 else 1


if __name__ == "__main__":
    sys.exit(main())

"""``python -m harness exitcheck [--runs N]``: do processes that load the FMUs exit cleanly?

Each check starts fresh processes that load the FMUs, do their work and end on their own, and counts the
exit statuses (README, Known limits):

* ``fmpy simulate`` of each FMU with the README's commands (100 runs each), and of each FMI 3.0 edition
  (``dist/fmi3/``) through each of its interfaces, Model Exchange and Co-Simulation (100 runs each);
* a plain Python script that co-simulates both FMUs through ``harness.cosim.master`` and returns normally (100);
* worker processes started with the ``spawn`` method, two at a time, each co-simulating the system once and
  sending its result back (50 worker lifetimes);
* ecos's native command-line program on the SSP, with libpython preloaded as the README says (20).

A run counts as clean when it exits with status 0 *and* its work is there (the output file, the result).
``--runs N`` runs every check N times.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent
DIST = REPO_ROOT / "dist"
DEFAULT_RUNS = {"fmpy-plant": 100, "fmpy-controller": 100,
                "fmpy-plant-fmi3-me": 100, "fmpy-plant-fmi3-cs": 100,
                "fmpy-controller-fmi3-me": 100, "fmpy-controller-fmi3-cs": 100,
                "script": 100, "spawn-workers": 50, "ecos-native": 20}
FMI3_FOLDER = "fmi3"  # the FMI 3.0 editions, under the dist folder (build_fmu.FMI3_FOLDER)
FMPY_CHECKS = {  # check: (FMU under the dist folder, --interface-type or None)
    "fmpy-plant": ("ContactPlant.fmu", None),
    "fmpy-controller": ("BangBangController.fmu", None),
    "fmpy-plant-fmi3-me": (f"{FMI3_FOLDER}/ContactPlant.fmu", "ModelExchange"),
    "fmpy-plant-fmi3-cs": (f"{FMI3_FOLDER}/ContactPlant.fmu", "CoSimulation"),
    "fmpy-controller-fmi3-me": (f"{FMI3_FOLDER}/BangBangController.fmu", "ModelExchange"),
    "fmpy-controller-fmi3-cs": (f"{FMI3_FOLDER}/BangBangController.fmu", "CoSimulation"),
}
TITLES = {
    "fmpy-plant": "fmpy simulate ContactPlant.fmu",
    "fmpy-controller": "fmpy simulate BangBangController.fmu",
    "fmpy-plant-fmi3-me": "fmpy simulate fmi3/ContactPlant.fmu, Model Exchange",
    "fmpy-plant-fmi3-cs": "fmpy simulate fmi3/ContactPlant.fmu, Co-Simulation",
    "fmpy-controller-fmi3-me": "fmpy simulate fmi3/BangBangController.fmu, Model Exchange",
    "fmpy-controller-fmi3-cs": "fmpy simulate fmi3/BangBangController.fmu, Co-Simulation",
    "script": "plain script, both FMUs through harness.cosim.master",
    "spawn-workers": "spawn-mode workers, 2 at a time (worker lifetimes)",
    "ecos-native": "native ecos program, SSP (LD_PRELOAD libpython)",
}
CONTROLLER_INPUT = '"time","Fc"\n0,0\n0.2,0\n0.2,2\n1.5,2\n'  # the README's fc.csv
SCRIPT = """
import sys
sys.path.insert(0, {root!r})
from harness.cosim.master import Master
from harness.scenario import approach_and_touch_system

system = approach_and_touch_system(strategy=4, plant_fmu={plant!r}, controller_fmu={controller!r})
result = Master(system, step=1e-2, tolerance=1e-10).simulate(0.0, 1.0)
print("impacts", int(result.values["plant.impacts"][-1]))
"""


@dataclass
class Count:
    check: str
    runs: int = 0
    statuses: Counter = field(default_factory=Counter)  # exit status (negative: signal) -> runs
    work_done: int = 0
    seconds: float = 0.0
    first_failure: str = ""  # the end of the first unclean run's output
    skipped: str | None = None

    @property
    def clean(self) -> int:
        return self.statuses.get("clean", 0)

    def add(self, status: int, done: bool, output: str = "") -> None:
        self.runs += 1
        self.work_done += done
        key = "clean" if status == 0 and done else status
        self.statuses[key] += 1
        if key != "clean" and not self.first_failure:
            self.first_failure = f"exit status {status}, work done: {done}\n" + output[-2000:]

    def row(self) -> str:
        if self.skipped:
            return f"| {TITLES[self.check]} | - | - | skipped: {self.skipped} | - |"
        others = ", ".join(f"{status}: {n}" for status, n in sorted(self.statuses.items(), key=str)
                           if status != "clean") or "none"
        per_run = self.seconds / max(self.runs, 1)
        return f"| {TITLES[self.check]} | {self.runs} | {self.clean} | {others} | {per_run:.1f} |"


def native_host_environment() -> dict[str, str]:
    """What the native ecos program needs to start these FMUs (README): libpython preloaded, and the home of
    the Python it belongs to.  The FMUs need no packages of that Python (they ship pythonfmu)."""
    libpython = Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("INSTSONAME")
    return {"LD_PRELOAD": str(libpython), "PYTHONHOME": sys.base_prefix}


def _run(count: Count, command: list[str], cwd: Path, output: Path | None, env=None, expect: str = "") -> None:
    if output is not None and output.exists():
        output.unlink()
    started = time.perf_counter()
    done = subprocess.run(command, cwd=cwd, env=env, capture_output=True, text=True, timeout=600)
    count.seconds += time.perf_counter() - started
    work = (output is None or (output.is_file() and output.stat().st_size > 0)) and expect in done.stdout
    count.add(done.returncode, work, done.stdout + done.stderr)


def check_fmpy(count: Count, fmu: Path, runs: int, folder: Path, interface: str | None = None) -> None:
    """The README's ``fmpy simulate`` command for ``fmu`` (the plant's Fig. 2 run, or the controller fed
    from fc.csv), through the ``interface`` named (``--interface-type``; Model Exchange at a relative
    tolerance of 1e-10, as the README runs it)."""
    fmpy = [sys.executable, "-m", "fmpy.cli", "simulate", str(fmu)]
    if interface is not None:
        fmpy += ["--interface-type", interface]
        if interface == "ModelExchange":
            fmpy += ["--relative-tolerance", "1e-10"]
    if fmu.stem == "ContactPlant":
        arguments = ["--start-values", "Q", "5", "delta", "0.2", "--stop-time", "10", "--output-interval", "0.01"]
        output = folder / "out.csv"
    else:
        (folder / "fc.csv").write_text(CONTROLLER_INPUT)
        arguments = ["--input-file", "fc.csv", "--stop-time", "1.5", "--output-interval", "0.001"]
        output = folder / "controller.csv"
    for _ in range(runs):
        _run(count, [*fmpy, *arguments, "--output-file", output.name], folder, output)


def check_script(count: Count, dist: Path, runs: int, folder: Path) -> None:
    script = SCRIPT.format(root=str(REPO_ROOT), plant=str(dist / "ContactPlant.fmu"),
                           controller=str(dist / "BangBangController.fmu"))
    for _ in range(runs):
        _run(count, [sys.executable, "-c", script], folder, None, expect="impacts 1")


def _worker(connection, plant: str, controller: str) -> None:
    from harness.cosim.master import Master
    from harness.scenario import approach_and_touch_system

    system = approach_and_touch_system(strategy=4, plant_fmu=plant, controller_fmu=controller)
    result = Master(system, step=1e-2, tolerance=1e-10).simulate(0.0, 1.0)
    connection.send(int(result.values["plant.impacts"][-1]))
    connection.close()


def check_spawn_workers(count: Count, dist: Path, lifetimes: int, parallel: int = 2) -> None:
    """``lifetimes`` worker processes started with ``spawn``, at most ``parallel`` alive at once; each
    co-simulates the system once, sends the number of impacts and returns."""
    context = multiprocessing.get_context("spawn")
    started = time.perf_counter()
    pending, running = lifetimes, []
    while pending or running:
        while pending and len(running) < parallel:
            receiver, sender = context.Pipe(duplex=False)
            process = context.Process(target=_worker, args=(sender, str(dist / "ContactPlant.fmu"),
                                                            str(dist / "BangBangController.fmu")))
            process.start()
            sender.close()
            running.append((process, receiver))
            pending -= 1
        process, receiver = running.pop(0)
        impacts = receiver.recv() if receiver.poll(600) else None
        process.join(600)
        count.add(process.exitcode if process.exitcode is not None else -999, impacts == 1,
                  f"worker sent {impacts!r}")
    count.seconds += time.perf_counter() - started


def ecos_program() -> Path | None:
    try:
        import ecospy
    except ImportError:
        return None
    program = Path(ecospy.__file__).parent / "binaries" / "ecos"
    return program if program.is_file() else None


def check_ecos(count: Count, ssp: Path, runs: int, folder: Path) -> None:
    """ecos's own program (a C++ host, not a Python process) on the SSP, 4-step parameter set."""
    program = ecos_program()
    if program is None or not sys.platform.startswith("linux"):
        count.skipped = "needs ecospy's Linux ecos program"
        return
    local = folder / "ecos"
    shutil.copy(program, local)  # the wheel ships it without its execute bit
    local.chmod(0o755)
    environment = {key: value for key, value in os.environ.items() if key not in ("PYTHONPATH", "PYTHONHOME")}
    environment.update(native_host_environment(), TMPDIR=str(folder))  # ecos extracts the FMUs there
    command = [str(local), "simulate", "--path", str(ssp), "--stepSize", "1e-4", "--stopTime", "1",
               "--parameterSet", "strategy4"]
    for _ in range(runs):
        _run(count, command, folder, folder / f"{ssp.stem}.csv", env=environment)


def run_checks(dist: Path = DIST, runs: int | None = None, checks=tuple(DEFAULT_RUNS)) -> list[Count]:
    """Run each check ``runs`` times (default: ``DEFAULT_RUNS``) on the FMUs and SSP in ``dist``."""
    counts = []
    with tempfile.TemporaryDirectory(prefix="exitcheck-") as scratch:
        for check in checks:
            n = DEFAULT_RUNS[check] if runs is None else runs
            count = Count(check)
            folder = Path(scratch) / check
            folder.mkdir()
            if check in FMPY_CHECKS:
                fmu, interface = FMPY_CHECKS[check]
                check_fmpy(count, dist / fmu, n, folder, interface)
            elif check == "script":
                check_script(count, dist, n, folder)
            elif check == "spawn-workers":
                check_spawn_workers(count, dist, n)
            else:
                check_ecos(count, dist / "ApproachAndTouch.ssp", n, folder)
            counts.append(count)
    return counts


def table(counts: list[Count]) -> str:
    lines = ["| host | runs | exit 0, work done | other outcomes (exit status: runs) | s per run |",
             "|---|---|---|---|---|"]
    return "\n".join(lines + [count.row() for count in counts])


def register_cli(subparsers) -> None:
    parser = subparsers.add_parser("exitcheck", help="count clean process exits of hosts that load the FMUs",
                                   description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, help="runs of every check (default: "
                        f"{', '.join(str(n) for n in DEFAULT_RUNS.values())})")
    parser.add_argument("--dist", type=Path, default=DIST, help="folder with the FMUs and the SSP (dist/)")
    parser.add_argument("--check", action="append", choices=tuple(DEFAULT_RUNS),
                        help="only this check (repeatable)")
    parser.set_defaults(func=run_exitcheck_cli)


def run_exitcheck_cli(args, parser) -> int:
    if args.runs is not None and args.runs < 1:
        parser.error(f"--runs must be >= 1, got {args.runs}")
    for name in ("ContactPlant.fmu", "BangBangController.fmu", "ApproachAndTouch.ssp",
                 f"{FMI3_FOLDER}/ContactPlant.fmu", f"{FMI3_FOLDER}/BangBangController.fmu"):
        if not (args.dist / name).is_file():
            parser.error(f"--dist {args.dist}: {name} is missing (run python build_fmu.py)")
    counts = run_checks(args.dist, args.runs, tuple(args.check or DEFAULT_RUNS))
    print(table(counts))
    for count in counts:
        if count.first_failure:
            print(f"\nfirst unclean run of {TITLES[count.check]}:\n{count.first_failure}")
    return 0 if all(count.skipped or count.clean == count.runs for count in counts) else 1

"""Parameter sweeps on the master: what varies, the scenarios, running them (process pool or Dask), the table.

A sweep is the product of its axes (grids, lists, relative changes around the nominal, and one block of
random or low-discrepancy samples over a box or distributions).  A scenario is one value per axis; its
names are ``instance.variable`` (a start value of that instance) or one of the master options in
``MASTER_OPTIONS``.  Every scenario is one ``Master(...).simulate()``; what is measured comes from a
``measure`` function (``harness.outcomes.contact_outcomes`` for the approach-and-touch system) and each
scenario's system from a *source* (``SystemSource`` here; ``harness.scenario_sweep`` for that system), so
this module knows nothing of contact.

Scenarios run in chunks, on a local process pool (``forkserver`` where available: its workers end with
``os._exit``, so an abort in interpreter finalization cannot touch them) or on a Dask cluster.  Each finished
chunk is appended to the CSV table at once; ``resume=True`` reads it back and runs only what is missing.
"""

from __future__ import annotations

import csv
import difflib
import hashlib
import itertools
import json
import math
import multiprocessing
import os
import re
import signal
import time
import warnings
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from harness.cosim.master import Master, MasterError, System

# name: (type, meaning)
MASTER_OPTIONS: dict[str, tuple[type, str]] = {
    "strategy": (int, "handed to the system source, which gives it its meaning (harness.scenario_sweep: the "
                      "controller's strategy, plant.v_start following the design unless set)"),
    "step": (float, "communication step h [s]"),
    "tolerance": (float, "event-time tolerance [s]"),
    "event_location": (bool, "on: locate events; off: a plain fixed-step master"),
    "latency": (float, "detection latency [s]: the connection into the latency input (Settings.latency_input, "
                       "or the source's default) delivers its value that much later"),
}
ENGINE_COLUMNS = {"do_steps": int, "wall_time": float, "status": str, "message": str}
SAMPLERS = ("sobol", "lhs", "halton", "random")


class SweepSpecError(ValueError):
    """A bad description of what varies; the message names the bad text and what is allowed."""


# --- what varies ------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Axis:
    """One varied name with its values; ``relative``: the changes around the nominal, when given so."""

    name: str
    values: tuple
    relative: tuple | None = None

    def points(self) -> list[dict]:
        if self.relative is None:
            return [{self.name: v} for v in self.values]
        return [{self.name: v, f"{self.name} (rel)": r} for v, r in zip(self.values, self.relative)]


@dataclass(frozen=True)
class Samples:
    """``count`` joint samples of ``names`` from ``distributions`` (("uniform", lo, hi) or ("normal", mean,
    sd)), drawn by ``method`` (scipy.stats.qmc Sobol, LHS or Halton, or plain random) with ``seed``."""

    names: tuple[str, ...]
    distributions: tuple[tuple, ...]
    count: int
    method: str = "sobol"
    seed: int = 0

    def points(self) -> list[dict]:
        from scipy.stats import norm, qmc

        d = len(self.names)
        if self.method == "sobol":
            with warnings.catch_warnings():  # a count that is not a power of 2 is allowed, just less balanced
                warnings.simplefilter("ignore")
                unit = qmc.Sobol(d, scramble=True, seed=self.seed).random(self.count)
        elif self.method == "lhs":
            unit = qmc.LatinHypercube(d, seed=self.seed).random(self.count)
        elif self.method == "halton":
            unit = qmc.Halton(d, scramble=True, seed=self.seed).random(self.count)
        else:
            unit = np.random.default_rng(self.seed).random((self.count, d))
        columns = []
        for j, (kind, a, b) in enumerate(self.distributions):
            columns.append(a + (b - a) * unit[:, j] if kind == "uniform" else norm.ppf(unit[:, j], loc=a, scale=b))
        return [{name: float(col[i]) for name, col in zip(self.names, columns)} for i in range(self.count)]




def _number(text: str, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise SweepSpecError(f"{what}: {text!r} is not a number") from None
    if not math.isfinite(value):
        raise SweepSpecError(f"{what}: {text!r} must be finite")
    return value


def _count(text: str, what: str) -> int:
    if not re.fullmatch(r"\d+", text.strip()) or int(text) < 1:
        raise SweepSpecError(f"{what}: the count {text!r} must be a whole number >= 1")
    return int(text)


GRID_HELP = "FROM:TO:COUNT (e.g. 90:110:41) or a comma-separated list (e.g. 99.9,100,100.1)"


def _typed(name: str, value, what: str):
    kind = MASTER_OPTIONS[name][0] if name in MASTER_OPTIONS else float
    if kind is bool:
        return value
    if kind is int:
        if float(value) != int(float(value)):
            raise SweepSpecError(f"{what}: {name} takes whole numbers, not {value!r}")
        return int(float(value))
    if name in ("step", "tolerance") and not value > 0:
        raise SweepSpecError(f"{what}: {name} = {value!r}; allowed: > 0 s")
    if name == "latency" and value < 0:
        raise SweepSpecError(f"{what}: latency = {value!r}; allowed: >= 0 s")
    return float(value)


def parse_vary(name: str, text: str) -> Axis:
    """``--vary NAME SPEC``: a grid FROM:TO:COUNT (both ends included) or a comma-separated list."""
    _check_name(name)
    what = f"--vary {name} {text}"
    if name == "event_location":
        words = [w.strip().lower() for w in text.split(",")]
        truth = {"on": True, "true": True, "1": True, "off": False, "false": False, "0": False}
        bad = [w for w in words if w not in truth]
        if bad:
            raise SweepSpecError(f"{what}: {bad[0]!r}; allowed: a comma-separated list of on, off")
        return Axis(name, tuple(truth[w] for w in words))
    if ":" in text:
        values = _grid(text, lambda end: _number(end, what), what, f"a grid is FROM:TO:COUNT; allowed: {GRID_HELP}")
        return Axis(name, tuple(_typed(name, float(v), what) for v in values))
    items = [t for t in text.split(",")]
    if not text.strip() or any(not t.strip() for t in items):
        raise SweepSpecError(f"{what}: empty value; allowed: {GRID_HELP}")
    return Axis(name, tuple(_typed(name, _number(t, what), what) for t in items))


def _grid(text: str, end_value, what: str, allowed: str) -> np.ndarray:
    """``FROM:TO:COUNT`` as COUNT evenly spaced values (``end_value`` reads FROM and TO); one value: FROM."""
    parts = text.split(":")
    if len(parts) != 3:
        raise SweepSpecError(f"{what}: {allowed}")
    lo, hi, n = end_value(parts[0]), end_value(parts[1]), _count(parts[2], what)
    return np.linspace(lo, hi, n) if n > 1 else np.array([lo])


def _fraction(text: str, what: str) -> float:
    """A relative change: a percentage (``-5%``) or a fraction (``-0.05``), as everywhere (``parse_relative``)."""
    from argparse import ArgumentTypeError

    from harness.cosim.cli_util import parse_relative

    try:
        return parse_relative(text, what)
    except ArgumentTypeError as error:
        raise SweepSpecError(str(error)) from None


def parse_vary_rel(names: str, text: str, nominal: Callable[[str], float]) -> list[Axis]:
    """``--vary-rel NAME[,NAME...] SPEC``: SPEC ``-5%:+5%:11`` (or in fractions ``-0.05:0.05:11``) or a list
    ``-1%,0%,+1%``; one axis per name, each over ``nominal(name) * (1 + change)``."""
    what = f"--vary-rel {names} {text}"
    if ":" in text:
        changes = _grid(text, lambda end: _fraction(end, what), what,
                        "allowed: FROM:TO:COUNT in % or fractions (e.g. -5%:+5%:11 or -0.05:0.05:11) or a list like "
                        "-1%,0%,+1%")
    else:
        changes = np.array([_fraction(t, what) for t in text.split(",")])
    axes = []
    for name in [n.strip() for n in names.split(",")]:
        _check_name(name)
        if name in MASTER_OPTIONS and MASTER_OPTIONS[name][0] is not float:
            raise SweepSpecError(f"{what}: {name} cannot change by a percentage")
        base = nominal(name)
        axes.append(Axis(name, tuple(float(base * (1.0 + c)) for c in changes), tuple(float(c) for c in changes)))
    return axes


def parse_sample(name: str, text: str) -> tuple[str, tuple]:
    """``--sample NAME LO:HI`` (uniform) or ``--sample NAME normal:MEAN:SD``."""
    _check_name(name)
    what = f"--sample {name} {text}"
    parts = text.split(":")
    allowed = "allowed: LO:HI (uniform, e.g. 90:110) or normal:MEAN:SD (e.g. normal:100:2)"
    if len(parts) == 2:
        lo, hi = _number(parts[0], what), _number(parts[1], what)
        if not hi > lo:
            raise SweepSpecError(f"{what}: HI must be greater than LO; {allowed}")
        return name, ("uniform", lo, hi)
    if len(parts) == 3 and parts[0].strip().lower() == "normal":
        mean, sd = _number(parts[1], what), _number(parts[2], what)
        if not sd > 0:
            raise SweepSpecError(f"{what}: SD must be > 0; {allowed}")
        return name, ("normal", mean, sd)
    raise SweepSpecError(f"{what}: {allowed}")


def _check_name(name: str) -> None:
    if name in MASTER_OPTIONS:
        return
    instance, dot, variable = name.partition(".")
    if not (dot and instance and variable):
        raise SweepSpecError(f"cannot vary {name!r}: allowed: instance.variable (e.g. plant.k) or one of "
                             f"{', '.join(MASTER_OPTIONS)}")


def scenario_values(axes: Iterable[Axis], samples: Samples | None = None) -> list[dict]:
    """The full product of the axes (the last varies fastest), times the sample block if any."""
    blocks = [axis.points() for axis in axes]
    if samples is not None:
        blocks.append(samples.points())
    names = [k for block in blocks for k in (block[0] if block else {})]
    duplicated = sorted({n for n in names if names.count(n) > 1})
    if duplicated:
        raise SweepSpecError(f"{', '.join(duplicated)} varied twice; each name may vary in one spec only")
    return [{k: v for point in combination for k, v in point.items()} for combination in itertools.product(*blocks)]


# --- the system each scenario runs ----------------------------------------------------------------------

@dataclass(frozen=True)
class SystemSource:
    """A loaded system (e.g. from an SSP file, its FMUs extracted where every worker can read them) with
    ``start_values`` under every scenario's own.  A source's ``system(start_values, strategy)`` gives the
    system of one scenario; ``strategy`` is the value of the ``strategy`` axis, which only an application's
    source gives a meaning (``harness.scenario_sweep``): this one refuses it."""

    base: System
    start_values: dict = field(default_factory=dict)
    label: str = ""
    default_latency_input: str | None = None  # the input ``latency`` delays unless Settings names one

    def system(self, start_values: dict, strategy: int | None) -> System:
        from harness.cosim.ssp import with_start_values

        if strategy is not None:
            raise SweepSpecError(f"strategy = {strategy!r}: this system has no strategy option; allowed: "
                                 "instance.variable names and the master options step, tolerance, "
                                 "event_location, latency")
        return with_start_values(self.base, {**self.start_values, **start_values})

    def describe(self) -> dict:
        return {"kind": "system", "label": self.label, "start_values": self.start_values}


@dataclass(frozen=True)
class Settings:
    start_time: float = 0.0
    stop_time: float = 1.0
    step: float = 1e-2
    tolerance: float = 1e-10
    event_location: bool = True
    latency: float = 0.0
    latency_input: str | None = None  # None: the source's default_latency_input


def latency_input_of(source, settings: Settings) -> str | None:
    """The input whose connection ``latency`` delays: the settings', else the source's default."""
    return settings.latency_input or getattr(source, "default_latency_input", None)


def simulate_scenario(source, settings: Settings, values: dict):
    """The master and result of one scenario (what a single ``Master.simulate`` run of it gives)."""
    from harness.cosim.delay import DelayedInputMaster

    start_values = {k: v for k, v in values.items() if "." in k and not k.endswith(" (rel)")}
    option = {name: values.get(name, getattr(settings, name)) for name in MASTER_OPTIONS if name != "strategy"}
    system = source.system(start_values, values.get("strategy"))
    kwargs = {"step": option["step"], "tolerance": option["tolerance"], "fixed_step": not option["event_location"]}
    if option["latency"] > 0:
        latency_input = latency_input_of(source, settings)
        if latency_input is None:
            raise SweepSpecError(f"latency = {option['latency']!r} s but no latency input: name the input whose "
                                 "connection it delays (Settings.latency_input, --latency-input)")
        master = DelayedInputMaster(system, delays={latency_input: option["latency"]}, **kwargs)
    else:
        master = Master(system, **kwargs)
    return master.simulate(settings.start_time, settings.stop_time)


def run_scenario(source, settings: Settings, index: int, values: dict, measure) -> dict:
    """One row of the table; a failure is recorded (status "failed", the master's message) and returned."""
    started = time.perf_counter()
    row = {"scenario": index, **values}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            result = simulate_scenario(source, settings, values)
        row.update(measure(result))
        row["do_steps"] = int(sum(result.statistics.do_step_calls.values()))
        row["status"], row["message"] = "ok", ""
    except Exception as error:  # noqa: BLE001 - whatever stops one scenario is recorded; the sweep goes on
        row.update({name: None for name in measure.columns})
        row["do_steps"] = None
        told = str(error) if isinstance(error, MasterError | ValueError) else f"{type(error).__name__}: {error}"
        row["status"], row["message"] = "failed", told
    row["wall_time"] = time.perf_counter() - started
    return row


# --- chunks, workers --------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Chunk:
    number: int
    scenarios: tuple  # ((index, values), ...)
    source: object
    settings: Settings
    measure: Callable


@dataclass
class ChunkResult:
    number: int
    rows: list
    pid: int
    rss_bytes: int  # the worker's resident memory after the chunk
    cpu_seconds: float = 0.0  # CPU time of the worker process over the chunk


def _resident_bytes() -> int:
    try:
        with open("/proc/self/statm") as statm:
            return int(statm.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError):
        import resource

        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def run_chunk(chunk: Chunk) -> ChunkResult:
    """Run a chunk's scenarios one after another in this process (a pool or Dask worker)."""
    cpu = time.process_time()
    rows = [run_scenario(chunk.source, chunk.settings, index, values, chunk.measure)
            for index, values in chunk.scenarios]
    return ChunkResult(chunk.number, rows, os.getpid(), _resident_bytes(), time.process_time() - cpu)


def _ignore_interrupts() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C stops the parent; it keeps the table


def default_context() -> str:
    return "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn"


def _failed_rows(chunk: Chunk, message: str) -> list[dict]:
    return [{"scenario": index, **values, **{name: None for name in chunk.measure.columns}, "do_steps": None,
             "status": "failed", "message": message, "wall_time": None} for index, values in chunk.scenarios]


def run_local(chunks: list[Chunk], workers: int, on_result, context: str | None = None,
              on_start=None) -> None:
    """Run the chunks on a process pool; when a worker dies the pool is rebuilt and the unfinished chunks
    run again (a chunk that was running twice when a pool broke runs scenario by scenario, and a scenario
    that was running three times is recorded as failed)."""
    ctx = multiprocessing.get_context(context or default_context())
    pending = {c.number: c for c in chunks}
    attempts: dict[int, int] = {}
    next_number = max(pending, default=0) + 1
    while pending:
        pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_ignore_interrupts)
        try:
            futures = {pool.submit(run_chunk, c): c for c in pending.values()}
            if on_start is not None:
                on_start(pool)
            for future in as_completed(futures):
                result = future.result()
                del pending[futures[future].number]
                on_result(result)
        except BrokenProcessPool:
            for future, c in futures.items():  # results that arrived before the break
                if c.number in pending and future.done() and not future.cancelled() and future.exception() is None:
                    del pending[c.number]
                    on_result(future.result())
            for number in list(pending):
                c = pending[number]
                attempts[number] = attempts.get(number, 0) + 1
                if attempts[number] < 2:
                    continue
                del pending[number]
                if len(c.scenarios) > 1:
                    for scenario in c.scenarios:
                        pending[next_number] = Chunk(next_number, (scenario,), c.source, c.settings, c.measure)
                        attempts[next_number] = 1
                        next_number += 1
                elif attempts[number] >= 3:
                    on_result(ChunkResult(number, _failed_rows(c, "the worker process died running it"), 0, 0))
                else:
                    pending[number] = c
        finally:
            pool.shutdown(wait=True, cancel_futures=True)


def run_dask(chunks: list[Chunk], scheduler: str, on_result, key_prefix: str = "sweep") -> None:
    """Run the chunks on a Dask distributed cluster.  The scheduler re-runs the tasks of a worker that dies
    (up to ``distributed.scheduler.allowed-failures`` times); a chunk that still cannot finish is recorded
    as failed.  Workers need this project importable and the FMU files at the same paths."""
    from distributed import Client
    from distributed import as_completed as dask_completed

    with Client(scheduler, timeout="30s") as client:
        futures = {client.submit(run_chunk, c, key=f"{key_prefix}-{c.number}", pure=False): c for c in chunks}
        for future in dask_completed(list(futures)):
            chunk = futures[future]
            try:
                result = future.result()
            except Exception as error:  # noqa: BLE001 - KilledWorker and the like: recorded, the sweep goes on
                result = ChunkResult(chunk.number, _failed_rows(chunk, f"{type(error).__name__}: {error}"), 0, 0)
            on_result(result)
            future.release()


def make_chunks(scenarios: list[tuple[int, dict]], size: int, source, settings, measure) -> list[Chunk]:
    return [Chunk(n, tuple(scenarios[i:i + size]), source, settings, measure)
            for n, i in enumerate(range(0, len(scenarios), size))]


def default_chunk_size(count: int, workers: int) -> int:
    """About 8 chunks per worker (so the last ones balance out), at most 50 scenarios each."""
    return max(1, min(50, math.ceil(count / (8 * max(1, workers)))))


# --- the table --------------------------------------------------------------------------------------------

def _format(value) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return "" if math.isnan(value) else repr(value)
    return str(value)


def _parse(text: str, kind: type):
    if text == "":
        return None if kind is not str else ""
    if kind is bool:
        return text == "True"
    if kind is int:
        return int(text)
    if kind is float:
        return float(text)
    return text


class Table:
    """The outcome table as a CSV file, appended to as chunks finish; a JSON file beside it names the sweep
    (``fingerprint``) so that ``resume`` refuses a table written by another sweep."""

    def __init__(self, path: Path, columns: dict[str, type], fingerprint: str, resume: bool):
        self.path = Path(path)
        self.columns = columns
        self.meta_path = self.path.with_name(self.path.name + ".sweep.json")
        self.rows: dict[int, dict] = {}
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if resume and self.path.exists():
            self._read_existing(fingerprint)
        else:
            self.meta_path.write_text(json.dumps({"fingerprint": fingerprint, "columns": list(columns)}, indent=1))
            with open(self.path, "w", newline="") as out:
                csv.writer(out).writerow(list(columns))
        self._file = open(self.path, "a", newline="")
        self._writer = csv.writer(self._file)

    def _read_existing(self, fingerprint: str) -> None:
        try:
            meta = json.loads(self.meta_path.read_text())
        except (OSError, ValueError):
            raise SweepSpecError(f"--resume: {self.meta_path} is missing or unreadable, so {self.path} cannot be "
                                 "matched to this sweep; drop --resume to start again") from None
        if meta.get("fingerprint") != fingerprint:
            raise SweepSpecError(f"--resume: {self.path} was written by a different sweep (other values, "
                                 "settings or system); drop --resume or choose another --output")
        raw = self.path.read_bytes()
        complete = raw[:raw.rfind(b"\n") + 1]  # a row cut off by an interruption is run again
        if len(complete) != len(raw):
            with open(self.path, "r+b") as out:
                out.truncate(len(complete))
        lines = list(csv.reader(complete.decode().splitlines(keepends=True)))
        if not lines or lines[0] != list(self.columns):
            raise SweepSpecError(f"--resume: the columns of {self.path} are not this sweep's")
        for fields in lines[1:]:
            if len(fields) == len(self.columns):
                row = {name: _parse(text, kind) for (name, kind), text in zip(self.columns.items(), fields)}
                self.rows[row["scenario"]] = row

    def add(self, rows: list[dict]) -> None:
        for row in rows:
            self.rows[row["scenario"]] = row
            self._writer.writerow([_format(row.get(name)) for name in self.columns])
        self._file.flush()

    def finish(self) -> None:
        """Rewrite the table in scenario order (atomically) and close it."""
        self._file.close()
        partial = self.path.with_name(self.path.name + ".tmp")
        with open(partial, "w", newline="") as out:
            writer = csv.writer(out)
            writer.writerow(list(self.columns))
            for index in sorted(self.rows):
                writer.writerow([_format(self.rows[index].get(name)) for name in self.columns])
        os.replace(partial, self.path)

    def close(self) -> None:
        if not self._file.closed:
            self._file.close()


@dataclass
class SweepResult:
    columns: dict[str, type]
    rows: list[dict]  # in scenario order
    varied: list[str]  # the varied names, as given
    ran: int  # scenarios run by this call (the others were in the table already)
    seconds: float
    # pid: (scenarios the worker has run, its resident bytes) after each of its chunks
    worker_memory: dict[int, list[tuple[int, int]]] = field(default_factory=dict)
    cpu_seconds: float = 0.0  # CPU time of the workers over the chunks run now

    def column(self, name: str) -> np.ndarray:
        kind = self.columns[name]
        values = [row.get(name) for row in self.rows]
        if kind in (float, int):
            return np.array([math.nan if v is None else v for v in values], dtype=float)
        return np.array(values, dtype=object)


def write_parquet(result: SweepResult, path: Path) -> bool:
    """The table as Parquet, if pyarrow is installed; returns whether it was written."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return False
    pq.write_table(pa.table({name: [row.get(name) for row in result.rows] for name in result.columns}), str(path))
    return True


# --- checking names against the FMUs ---------------------------------------------------------------------

def check_names(source, names: Iterable[str], latency_input: str | None) -> None:
    """Every ``instance.variable`` must be a parameter or input of that instance's FMU, and the latency input
    (if any) the target of a connection."""
    from fmpy import read_model_description

    system = source.system({}, None)
    instances = {i.name: i for i in system.instances}
    variables = {}
    for name in [*names, *([latency_input] if latency_input else [])]:
        if name in MASTER_OPTIONS:
            continue
        instance, _, variable = name.partition(".")
        if instance not in instances:
            raise SweepSpecError(f"cannot vary {name!r}: no instance {instance!r}; instances: "
                                 f"{', '.join(instances)}; or a master option: {', '.join(MASTER_OPTIONS)}")
        if instance not in variables:
            variables[instance] = {v.name: v for v in
                                   read_model_description(str(instances[instance].fmu)).modelVariables}
        known = variables[instance]
        if variable not in known or known[variable].causality not in ("parameter", "input"):
            settable = [n for n, v in known.items() if v.causality in ("parameter", "input")]
            close = difflib.get_close_matches(variable, settable, n=3, cutoff=0.5)
            hint = f" (close: {', '.join(f'{instance}.{c}' for c in close)})" if close else ""
            raise SweepSpecError(f"cannot vary {name!r}: {instance} has no parameter or input {variable!r}{hint}; "
                                 f"allowed: {', '.join(f'{instance}.{n}' for n in settable)}")
    if latency_input is not None and latency_input not in {c.target for c in system.connections}:
        raise SweepSpecError(f"latency input {latency_input!r} is not the target of a connection; allowed: "
                             f"{', '.join(sorted(c.target for c in system.connections))}")


def nominal_value(source, settings: Settings, name: str) -> float:
    """The value a scenario has when ``name`` does not vary: the system's start value, else the FMU's."""
    if name in MASTER_OPTIONS:
        return float(getattr(settings, name))
    from fmpy import read_model_description

    _check_name(name)
    instance, _, variable = name.partition(".")
    system = source.system({}, None)
    for spec in system.instances:
        if spec.name == instance:
            if variable in spec.start_values:
                return float(spec.start_values[variable])
            for v in read_model_description(str(spec.fmu)).modelVariables:
                if v.name == variable and v.start is not None:
                    return float(v.start)
            raise SweepSpecError(f"--vary-rel {name}: it has no start value to change by a percentage")
    raise SweepSpecError(f"--vary-rel {name}: no instance {instance!r}")


# --- the sweep --------------------------------------------------------------------------------------------

def fingerprint(source, settings: Settings, values: list[dict], measure) -> str:
    """What identifies a sweep's table (``resume`` refuses a table of another): the latency input resolved, so
    that naming the source's default or leaving it to the source is the same sweep."""
    settings = replace(settings, latency_input=latency_input_of(source, settings))
    text = json.dumps({"source": source.describe(), "settings": asdict(settings), "values": values,
                       "measure": f"{measure.__module__}.{measure.__qualname__}"}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def sweep(source, values: list[dict], measure, settings: Settings = Settings(), output: Path | str | None = None,
          workers: int = 1, scheduler: str | None = None, resume: bool = False, chunk_size: int | None = None,
          progress: bool = False, context: str | None = None, on_pool=None, on_chunk=None) -> SweepResult:
    """Run every scenario of ``values`` (one dict per scenario) and return the table.

    ``output``: the CSV, written as chunks finish (without it a temporary file is used); ``resume``: keep
    the rows already in ``output`` and run only the missing scenarios.  ``scheduler``: a Dask scheduler's
    address instead of the local pool of ``workers`` processes.  ``on_chunk(result)`` is called after each
    finished chunk is written; ``on_pool(pool)`` when a local pool starts.
    """
    import tempfile

    started = time.perf_counter()
    varied = list(dict.fromkeys(k for v in values for k in v))
    check_names(source, [n for n in varied if not n.endswith(" (rel)")], latency_input_of(source, settings))
    kinds = {}
    for name in varied:
        base = name[:-6] if name.endswith(" (rel)") else name
        kinds[name] = MASTER_OPTIONS[base][0] if (base in MASTER_OPTIONS and base == name) else float
    columns = {"scenario": int, **kinds, **measure.columns, **ENGINE_COLUMNS}
    scratch = None
    if output is None:
        scratch = tempfile.TemporaryDirectory(prefix="sweep-")
        output = Path(scratch.name) / "sweep.csv"
    mark = fingerprint(source, settings, values, measure)
    table = Table(Path(output), columns, mark, resume)
    todo = [(i, v) for i, v in enumerate(values) if i not in table.rows]
    size = chunk_size or default_chunk_size(len(todo), workers)
    chunks = make_chunks(todo, size, source, settings, measure)
    memory: dict[int, list[tuple[int, int]]] = {}
    cpu = [0.0]
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(values), initial=len(values) - len(todo), unit="scenario", smoothing=0.1,
                   dynamic_ncols=True, disable=None)  # None: a bar on a terminal only, not in a log

    def on_result(result: ChunkResult) -> None:
        table.add(result.rows)
        if result.pid:
            done = memory[result.pid][-1][0] if result.pid in memory else 0
            memory.setdefault(result.pid, []).append((done + len(result.rows), result.rss_bytes))
            cpu[0] += result.cpu_seconds
        if bar is not None:
            bar.update(len(result.rows))
        if on_chunk is not None:
            on_chunk(result)

    try:
        if not chunks:
            pass
        elif scheduler:
            run_dask(chunks, scheduler, on_result, key_prefix=f"sweep-{mark[:12]}-{time.time_ns()}")
        else:
            run_local(chunks, workers, on_result, context, on_start=on_pool)
        table.finish()
    finally:
        table.close()
        if bar is not None:
            bar.close()
    rows = [table.rows[i] for i in sorted(table.rows)]
    result = SweepResult(columns, rows, varied, len(todo), time.perf_counter() - started, memory, cpu[0])
    if scratch is not None:
        scratch.cleanup()
    return result

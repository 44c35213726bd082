"""Parameter sweeps on the master: what varies, the scenarios, running them (process pool or Dask), the table.

A sweep is the product of its axes (grids, lists, relative changes around the nominal, and one block of
random or low-discrepancy samples over a box or distributions).  A scenario is one value per axis; its
names are ``instance.variable`` (a start value of that instance) or one of the master options in
``MASTER_OPTIONS``.  Every scenario is one ``Master(...).simulate()``; what is measured comes from a
``measure`` function (``harness.outcomes.contact_outcomes`` for the approach-and-touch system) and each
scenario's system from a *source* (``SystemSource`` here; ``harness.scenario_sweep`` for that system), so
this module knows nothing of contact.

Scenarios run in chunks on worker processes (``harness.cosim.sweep_workers``: a local pool, or a child of
each Dask worker), a crash charged to the scenario that caused it.  Each finished chunk is appended at once to
``NAME.incomplete.csv``, renamed onto the table when the sweep is done (``Table``); ``resume=True`` reads it
back, checks every row against the sweep, and runs only what is missing.
"""

from __future__ import annotations

import csv
import difflib
import functools
import hashlib
import itertools
import json
import math
import re
import time
import warnings
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from harness.cosim.master import Master, MasterError, System
from harness.cosim.outputs import atomic_path, write_text
from harness.cosim.sweep_workers import Chunk, ChunkResult, run_in_child, run_local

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
# Scenarios in one sweep: each takes about 330 bytes before anything runs, and is a row of the table
MAX_SCENARIOS = 1_000_000
SAMPLERS = ("sobol", "lhs", "halton", "random")


class SweepSpecError(ValueError):
    """A bad description of what varies; the message names the bad text and what is allowed."""


class SweepRunError(RuntimeError):
    """A sweep that cannot run where it was sent (an unreachable Dask scheduler); one line."""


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
    if int(text) > MAX_SCENARIOS:
        raise SweepSpecError(f"{what}: the count {text!r}; allowed: at most {MAX_SCENARIOS} (scenarios in one sweep)")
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


def scenario_values(axes: Iterable[Axis], samples: Samples | None = None, limit: int = MAX_SCENARIOS) -> list[dict]:
    """The full product of the axes (the last varies fastest), times the sample block if any; at most ``limit``
    scenarios (counted before any is made)."""
    axes = list(axes)
    count = math.prod(len(axis.values) for axis in axes) * (samples.count if samples is not None else 1)
    if count > limit:
        raise SweepSpecError(f"{count} scenarios; allowed: at most {limit} in one sweep (split it into several "
                             "sweeps, each with its own --output)")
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
        """What identifies the source besides its system's content (``system_identity``): no paths."""
        return {"kind": "system", "start_values": self.start_values}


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

def scenario_row(source, settings: Settings, measure, item: tuple[int, dict]) -> dict:
    """``run_scenario`` of one ``(index, values)`` item: the ``work`` of a chunk."""
    index, values = item
    return run_scenario(source, settings, index, values, measure)


def failed_row(measure_columns: dict, item: tuple[int, dict], message: str) -> dict:
    """The row of a scenario that could not run (its worker process died on it twice)."""
    index, values = item
    return {"scenario": index, **values, **{name: None for name in measure_columns}, "do_steps": None,
            "status": "failed", "message": message, "wall_time": None}


def make_chunks(scenarios: list[tuple[int, dict]], size: int, source, settings, measure) -> list[Chunk]:
    work = functools.partial(scenario_row, source, settings, measure)
    failed = functools.partial(failed_row, dict(measure.columns))
    return [Chunk(n, tuple(scenarios[i:i + size]), work, failed) for n, i in enumerate(range(0, len(scenarios), size))]


def default_chunk_size(count: int, workers: int) -> int:
    """About 8 chunks per worker (so the last ones balance out), at most 50 scenarios each."""
    return max(1, min(50, math.ceil(count / (8 * max(1, workers)))))


def check_scheduler_address(scheduler: str) -> None:
    """``SweepSpecError`` for an address Dask cannot connect to whatever runs there (no port, unknown scheme)."""
    try:
        from distributed.comm import get_address_host_port, parse_address
        from distributed.comm.registry import get_backend
    except ImportError:
        raise SweepRunError("--scheduler needs Dask: pip install -e '.[dask]'") from None
    try:
        get_backend(parse_address(scheduler)[0])
        get_address_host_port(scheduler)
    except (ValueError, TypeError) as error:
        raise SweepSpecError(f"--scheduler {scheduler!r}: {error}; allowed: an address such as "
                             "tcp://127.0.0.1:8786") from None


def connect(scheduler: str):
    """A Dask ``Client`` of ``scheduler`` (its connect timeout: Dask's ``distributed.comm.timeouts.connect``,
    30 s unless configured); a bad address is a ``SweepSpecError``, an unreachable one a ``SweepRunError``."""
    try:
        from distributed import Client
    except ImportError:
        raise SweepRunError("--scheduler needs Dask: pip install -e '.[dask]'") from None
    try:
        return Client(scheduler)
    except ValueError as error:
        raise SweepSpecError(f"--scheduler {scheduler!r}: {error}; allowed: an address such as "
                             "tcp://127.0.0.1:8786") from None
    except (OSError, TimeoutError) as error:
        raise SweepRunError(f"cannot reach the Dask scheduler {scheduler}: {error}") from None


def run_dask(chunks: list[Chunk], client, on_result, key_prefix: str = "sweep") -> None:
    """Run the chunks on a Dask cluster (``client``).  Each task runs its chunk in a child process of the Dask
    worker (``sweep_workers.run_in_child``), so a scenario that crashes its process fails alone and the Dask
    worker lives on.  The scheduler re-runs the tasks of a Dask worker that dies (up to
    ``distributed.scheduler.allowed-failures`` times); a chunk that still cannot finish is recorded as failed.
    Workers need this project importable and the FMU files at the same paths."""
    from distributed import as_completed as dask_completed

    futures = {client.submit(run_in_child, c, key=f"{key_prefix}-{c.number}", pure=False): c for c in chunks}
    for future in dask_completed(list(futures)):
        chunk = futures[future]
        try:
            result = future.result()
        except Exception as error:  # noqa: BLE001 - KilledWorker and the like: recorded, the sweep goes on
            rows = [chunk.failed(item, f"{type(error).__name__}: {error}") for item in chunk.items]
            result = ChunkResult(chunk.number, rows, 0, 0)
        on_result(result)
        future.release()


# --- the table --------------------------------------------------------------------------------------------

def _format(value) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return "" if math.isnan(value) else repr(value)
    return str(value)


def _parse(text: str, kind: type):
    """A field as written by ``_format``; ``ValueError`` for anything else."""
    if text == "":
        return None if kind is not str else ""
    if kind is bool:
        if text not in ("True", "False"):
            raise ValueError(f"{text!r} is not True or False")
        return text == "True"
    if kind is int:
        if not re.fullmatch(r"[-+]?\d+", text):
            raise ValueError(f"{text!r} is not a whole number")
        return int(text)
    if kind is float:
        try:
            return float(text)
        except ValueError:
            raise ValueError(f"{text!r} is not a number") from None
    return text


def incomplete_path(path: Path) -> Path:
    """Where a sweep writes its table until it is done: ``NAME.incomplete.csv`` beside ``NAME.csv``."""
    path = Path(path)
    return path.with_name(path.stem + ".incomplete.csv")


def meta_path(path: Path) -> Path:
    """The file beside a table that names its sweep: ``NAME.csv.sweep.json``."""
    path = Path(path)
    return path.with_name(path.name + ".sweep.json")


class Table:
    """The outcome table, written as chunks finish to ``NAME.incomplete.csv`` beside ``path``; ``finish``
    renames it (in scenario order) onto ``path``.  Until then ``path`` keeps what it held: a sweep that fails
    or is stopped loses no earlier table.  A JSON file beside each table names its sweep (``fingerprint``);
    ``resume`` continues from the incomplete table if there is one, else from ``path``, and refuses a table
    of another sweep or rows that are not this sweep's (``values``: the scenarios)."""

    def __init__(self, path: Path, columns: dict[str, type], fingerprint: str, resume: bool,
                 values: list[dict] | None = None):
        self.path = Path(path)
        self.columns = columns
        self.fingerprint = fingerprint
        self.partial = incomplete_path(self.path)
        self.rows: dict[int, dict] = {}
        if resume:
            for candidate in (self.partial, self.path):
                if candidate.exists():
                    self._read_existing(candidate, values)
                    break
        meta = {"fingerprint": fingerprint, "columns": list(columns)}
        self.path.parent.mkdir(parents=True, exist_ok=True)
        write_text(meta_path(self.partial), json.dumps(meta, indent=1))
        with atomic_path(self.partial) as temporary:  # the rows kept, in a new incomplete table
            with open(temporary, "w", newline="", encoding="utf-8") as out:
                self._write_rows(out)
        self._file = open(self.partial, "a", newline="", encoding="utf-8")
        self._writer = csv.writer(self._file)

    def _write_rows(self, out) -> None:
        writer = csv.writer(out)
        writer.writerow(list(self.columns))
        for index in sorted(self.rows):
            writer.writerow([_format(self.rows[index].get(name)) for name in self.columns])

    @staticmethod
    def _refuse(where: str, text: str) -> SweepSpecError:
        return SweepSpecError(f"--resume: {where} {text}; drop --resume to start again, or choose another --output")

    def _read_existing(self, path: Path, values: list[dict] | None) -> None:
        try:
            meta = json.loads(meta_path(path).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            raise SweepSpecError(f"--resume: {meta_path(path)} is missing or unreadable, so {path} cannot be "
                                 "matched to this sweep; drop --resume to start again") from None
        if not isinstance(meta, dict) or meta.get("fingerprint") != self.fingerprint:
            raise self._refuse(str(path), "was written by a different sweep (other values, settings, FMU "
                                          "contents or system)")
        raw = path.read_bytes()
        complete = raw[:raw.rfind(b"\n") + 1]  # a row cut off by an interruption is run again
        try:
            text = complete.decode("utf-8")
        except UnicodeDecodeError as error:
            raise self._refuse(str(path), f"is not UTF-8 text (byte 0x{complete[error.start]:02x} at offset "
                                          f"{error.start}): the table is damaged") from None
        try:
            lines = list(csv.reader(text.splitlines(keepends=True)))
        except csv.Error as error:
            raise self._refuse(str(path), f"is not a readable CSV table ({error})") from None
        if not lines or lines[0] != list(self.columns):
            raise self._refuse(str(path), "has other columns than this sweep's")
        varied = [name for name in self.columns if values and name in values[0]]
        for number, fields in enumerate(lines[1:], start=2):
            where = f"{path}, line {number}:"
            if len(fields) != len(self.columns):
                raise self._refuse(where, f"{len(fields)} fields, not {len(self.columns)}: the table is damaged")
            row = {}
            for (name, kind), field_text in zip(self.columns.items(), fields):
                try:
                    row[name] = _parse(field_text, kind)
                except ValueError as error:
                    raise self._refuse(where, f"column {name!r}: {error}: the table is damaged") from None
            index = row["scenario"]
            if values is not None:
                if index is None or not 0 <= index < len(values):
                    raise self._refuse(where, f"scenario {index!r} is not one of this sweep's (0 to "
                                              f"{len(values) - 1})")
                for name in varied:
                    if row[name] != values[index][name]:
                        raise self._refuse(where, f"scenario {index} has {name} = {row[name]!r}, but this sweep's "
                                                  f"scenario {index} has {name} = {values[index][name]!r}")
            self.rows[index] = row

    def add(self, rows: list[dict]) -> None:
        for row in rows:
            self.rows[row["scenario"]] = row
            self._writer.writerow([_format(row.get(name)) for name in self.columns])
        self._file.flush()

    def finish(self) -> None:
        """The table in scenario order onto ``path`` (atomically), its JSON beside it; the incomplete one
        removed."""
        self._file.close()
        with atomic_path(self.path) as temporary:
            with open(temporary, "w", newline="", encoding="utf-8") as out:
                self._write_rows(out)
        write_text(meta_path(self.path), json.dumps({"fingerprint": self.fingerprint,
                                                     "columns": list(self.columns)}, indent=1))
        self.partial.unlink(missing_ok=True)
        meta_path(self.partial).unlink(missing_ok=True)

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
    table = pa.table({name: [row.get(name) for row in result.rows] for name in result.columns})
    with atomic_path(path) as temporary:
        pq.write_table(table, str(temporary))
    return True


# --- checking names against the FMUs ---------------------------------------------------------------------

def _description(instance):
    """The model description of an instance's FMU, read within the archive limits (``SweepSpecError``)."""
    from harness.cosim.archive import ArchiveError, read_model_description

    try:
        return read_model_description(instance.fmu)
    except ArchiveError as error:
        raise SweepSpecError(f"instance {instance.name!r}: {error}") from None


def check_names(source, names: Iterable[str], latency_input: str | None) -> None:
    """Every ``instance.variable`` must be a parameter or input of that instance's FMU, and the latency input
    (if any) the target of a connection."""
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
            variables[instance] = {v.name: v for v in _description(instances[instance]).modelVariables}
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
    _check_name(name)
    instance, _, variable = name.partition(".")
    system = source.system({}, None)
    for spec in system.instances:
        if spec.name == instance:
            if variable in spec.start_values:
                return float(spec.start_values[variable])
            for v in _description(spec).modelVariables:
                if v.name == variable and v.start is not None:
                    return float(v.start)
            raise SweepSpecError(f"--vary-rel {name}: it has no start value to change by a percentage")
    raise SweepSpecError(f"--vary-rel {name}: no instance {instance!r}")


# --- the sweep --------------------------------------------------------------------------------------------

def file_sha256(path: Path | str) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        while block := handle.read(1 << 20):
            digest.update(block)
    return digest.hexdigest()


def system_identity(system: System) -> dict:
    """What a system is, by content: each instance's FMU by its SHA-256 (not its path), its start values, and
    the connections, events and bindings."""
    return {"instances": [{"name": i.name, "fmu_sha256": file_sha256(i.fmu), "start_values": i.start_values}
                          for i in system.instances],
            "connections": [asdict(c) for c in system.connections],
            "indicators": [asdict(i) for i in system.indicators], "time_events": list(system.time_events),
            "event_hints": list(system.event_hints), "bindings": [asdict(b) for b in system.bindings]}


def fingerprint(source, settings: Settings, values: list[dict], measure) -> str:
    """What identifies a sweep's table (``resume`` refuses a table of another): the source (its system by
    content, ``system_identity``), the settings with the latency input resolved (so that naming the source's
    default or leaving it to the source is the same sweep), the scenarios and the measure."""
    settings = replace(settings, latency_input=latency_input_of(source, settings))
    text = json.dumps({"source": source.describe(), "system": system_identity(source.system({}, None)),
                       "settings": asdict(settings), "values": values,
                       "measure": f"{measure.__module__}.{measure.__qualname__}"}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def sweep(source, values: list[dict], measure, settings: Settings = Settings(), output: Path | str | None = None,
          workers: int = 1, scheduler: str | None = None, resume: bool = False, chunk_size: int | None = None,
          progress: bool = False, context: str | None = None, on_pool=None, on_chunk=None) -> SweepResult:
    """Run every scenario of ``values`` (one dict per scenario) and return the table.

    ``output``: the CSV (without it a temporary file is used), written as chunks finish to
    ``NAME.incomplete.csv`` beside it and renamed onto it at the end (``Table``); ``resume``: keep the rows
    already written and run only the missing scenarios.  ``scheduler``: a Dask scheduler's address instead of
    the local pool of ``workers`` processes (connected to before any file is touched: ``SweepRunError`` if it
    cannot be reached).  ``on_chunk(result)`` is called after each finished chunk is written;
    ``on_pool(pool)`` when the local pool starts.
    """
    import contextlib
    import tempfile

    started = time.perf_counter()
    varied = list(dict.fromkeys(k for v in values for k in v))
    check_names(source, [n for n in varied if not n.endswith(" (rel)")], latency_input_of(source, settings))
    kinds = {}
    for name in varied:
        base = name[:-6] if name.endswith(" (rel)") else name
        kinds[name] = MASTER_OPTIONS[base][0] if (base in MASTER_OPTIONS and base == name) else float
    columns = {"scenario": int, **kinds, **measure.columns, **ENGINE_COLUMNS}
    mark = fingerprint(source, settings, values, measure)
    with contextlib.ExitStack() as stack:
        client = stack.enter_context(connect(scheduler)) if scheduler else None
        if output is None:
            output = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="sweep-"))) / "sweep.csv"
        table = Table(Path(output), columns, mark, resume, values)
        stack.callback(table.close)
        todo = [(i, v) for i, v in enumerate(values) if i not in table.rows]
        size = chunk_size or default_chunk_size(len(todo), workers)
        chunks = make_chunks(todo, size, source, settings, measure)
        memory: dict[int, list[tuple[int, int]]] = {}
        cpu = [0.0]
        if progress:
            from tqdm import tqdm

            bar = stack.enter_context(tqdm(total=len(values), initial=len(values) - len(todo), unit="scenario",
                                           smoothing=0.1, dynamic_ncols=True,
                                           disable=None))  # None: a bar on a terminal only, not in a log
        else:
            bar = None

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

        if client is not None:
            run_dask(chunks, client, on_result, key_prefix=f"sweep-{mark[:12]}-{time.time_ns()}")
        else:
            run_local(chunks, workers, on_result, context, on_start=on_pool)
        table.finish()
        rows = [table.rows[i] for i in sorted(table.rows)]
    return SweepResult(columns, rows, varied, len(todo), time.perf_counter() - started, memory, cpu[0])

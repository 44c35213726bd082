"""One loaded library per FMU file per process, shared by every ``Master`` in the process.

Loading an FMU (extract it, parse its modelDescription.xml, load its shared library) is done once per FMU
*content*: the first ``acquire`` of a file extracts it into a folder of this process (removed at exit),
parses the description and creates an instance; later ones reuse what was loaded.  Libraries are never
unloaded: unloading a PythonFMU library while others stay loaded corrupts the heap now and then.

Instances.  A ``Master`` acquires one instance per FMU instance of its system and gives it back at the end
of its run (after fmi2Terminate).  A given-back instance waits, idle, for the next acquire with the same
FMU content and instance name (FMI fixes the name at fmi2Instantiate), which resets it with fmi2Reset
instead of instantiating anew.  Measured on the two FMUs of this project (PythonFMU 0.7.0): fmi2Reset
takes 0.04 ms; fmi2Instantiate + fmi2FreeInstance take 1.8 ms and leak: PythonFMU's fmi2Instantiate
compiles and runs the slave's module source again each time, and the class copy it makes stays alive
(about 30 objects and one more ``sys.path`` entry per instantiation).  Resetting keeps memory flat.  An
instance that failed with fmi2Fatal is dropped (no FMI call is allowed on it; PythonFMU has released its
slave's objects by then, and a second release corrupts the heap): told by its user, by fmi2Reset, or by
the FMU's own log.  One whose reset fails otherwise is freed and replaced.

Why an instance must keep its own callbacks.  PythonFMU keeps the *pointer* to the fmi2CallbackFunctions
passed to fmi2Instantiate and calls its logger from later calls (the plant logs each contact onset from
doStep).  An instance kept past the Master whose callbacks it was created with logs into freed memory and
crashes in doStep.  So each instance owns a ``LogRelay`` for its whole life, pointed at the log of the
Master that uses it now.

Content identity.  A file is known by its resolved path and (size, mtime, ctime, inode); a new signature
means hashing it (SHA-256), and different content means a different library in a folder of its own.  A
file modified within ``RACY_SECONDS`` of being looked at is hashed again on every acquire until it is
older, so that a rewrite within one timestamp tick with the same size is still seen (what git calls racily
clean).  PythonFMU imports the slave's module by name into this interpreter, where a module of that name
from other content may already be imported: before instantiating, modules of the names this FMU ships
(the ``.py`` files and packages in its resources/, except the ``pythonfmu`` runtime) that were imported
from somewhere else are dropped from ``sys.modules``, so each content runs its own code.

Thread-safe; after ``os.fork`` the child keeps what was loaded and extracts new FMUs into a folder of its
own.  A process that ends without removing its folder (killed, ``os._exit``, a terminated pool worker)
leaves it behind; the next process that creates one removes such folders of ended processes.
"""

from __future__ import annotations

import atexit
import ctypes
import hashlib
import os
import re
import shutil
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from fmpy import read_model_description
from fmpy.fmi2 import FMU2Model, FMU2Slave, fmi2Fatal
from fmpy.fmi3 import FMU3Model, FMU3Slave

from harness.cosim.archive import Limits, extract_archive
from harness.cosim.fmi_log import FmiLog, LogRelay
from harness.cosim.system import CO_SIMULATION, MODEL_EXCHANGE

RACY_SECONDS = 2.0
MAX_IDLE_PER_FMU = 8  # idle instances of one FMU content (all names together); beyond, the oldest is freed
MODEL_IDENTIFIER = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")  # a C name: a plain file name, no folder, no path
MAX_PATHS = 256  # file paths remembered before those that no longer exist are forgotten
RUNTIME_MODULES = frozenset({"pythonfmu", "pythonfmu3"})  # shipped in every PythonFMU(3) FMU; the host's copy is used
FOLDER_PREFIX = "harness-fmus-"
OWNER_FILE = "owner"


class FmuLoadError(RuntimeError):
    """The file is not an FMU this master can load; the message says why (without the instance name)."""


def extract_fmu(path: Path, destination: Path) -> None:
    """The one place where an FMU archive is unpacked: untrusted, with every check of ``harness.cosim.archive``."""
    extract_archive(path, destination, kind="FMU")


@dataclass(eq=False)
class LoadedFmu:
    """One FMU content, extracted and described once per process; its library is loaded by the first
    instance and stays loaded."""

    path: Path  # the file it was first loaded from (resolved)
    sha256: str
    folder: Path
    description: object  # fmpy ModelDescription
    variables: dict
    outputs: list
    feedthrough_inputs: frozenset
    modules: frozenset  # Python modules the FMU ships in resources/
    idle: dict = field(default_factory=dict)  # (interface, instance name) -> [PooledInstance]
    idle_order: list = field(default_factory=list)  # the idle instances, oldest first
    # interface -> whether fmiXReset gives an instance that initializes like a fresh one (None: not checked yet)
    reset_reproduces: dict = field(default_factory=dict)

    @property
    def fmi_version(self) -> str:
        return "3.0" if self.description.fmiVersion.startswith("3") else "2.0"

    @property
    def interfaces(self) -> tuple[str, ...]:
        """The interfaces the FMU has: "CoSimulation", "ModelExchange" or both."""
        return tuple(name for name, element in ((CO_SIMULATION, self.description.coSimulation),
                                               (MODEL_EXCHANGE, self.description.modelExchange))
                     if element is not None)

    def interface_element(self, interface: str):
        return self.description.coSimulation if interface == CO_SIMULATION else self.description.modelExchange

    def model_identifier(self, interface: str = CO_SIMULATION) -> str:
        return self.interface_element(interface).modelIdentifier

    def can_roll_back(self, interface: str = CO_SIMULATION) -> bool:
        element = self.interface_element(interface)
        return element is not None and bool(element.canGetAndSetFMUstate)


@dataclass(eq=False)
class PooledInstance:
    fmu: LoadedFmu
    name: str
    slave: object  # FMU2Slave, FMU2Model, FMU3Slave or FMU3Model
    relay: LogRelay
    uses: int = 0
    interface: str = CO_SIMULATION


@dataclass
class Counters:
    loads: int = 0  # FMU contents extracted, described and loaded
    hashes: int = 0
    instantiations: int = 0
    resets: int = 0
    frees: int = 0
    discarded: int = 0  # instances dropped without an FMI call (after fmi2Fatal)
    reset_checks: int = 0  # FMU contents whose reset was compared with a fresh instance (once each)


class _Registry:
    def __init__(self):
        self.lock = threading.RLock()
        self.by_sha: dict[str, LoadedFmu] = {}
        self.by_path: dict[str, tuple[tuple, float, LoadedFmu]] = {}  # path -> (signature, checked at, fmu)
        self.root: Path | None = None
        self.roots: list[tuple[int, Path]] = []  # (creating pid, folder)
        self.counters = Counters()

    # --- files ----------------------------------------------------------------------------------------

    def load(self, path: Path | str) -> LoadedFmu:
        given = Path(path)
        try:
            resolved = given.resolve(strict=True)
            info = resolved.stat()
        except OSError as error:
            raise FmuLoadError(f"FMU file {str(given)!r} does not exist") from error
        if not resolved.is_file():
            raise FmuLoadError(f"FMU file {str(given)!r} is not a file")
        signature = (info.st_size, info.st_mtime_ns, info.st_ctime_ns, info.st_ino, info.st_dev)
        key = str(resolved)
        now = time.time()
        with self.lock:
            known = self.by_path.get(key)
            if known is not None and known[0] == signature and not _racy(info, known[1]):
                return known[2]
            sha = _sha256(resolved)
            self.counters.hashes += 1
            fmu = self.by_sha.get(sha)
            if fmu is None:
                fmu = self._load_new(given, resolved, sha)
                self.by_sha[sha] = fmu
            self.by_path[key] = (signature, now, fmu)
            if known is None and len(self.by_path) > MAX_PATHS:
                self._forget_missing_paths()
            if known is not None and known[2] is not fmu:
                self._forget_content(known[2])
            return fmu

    def _load_new(self, given: Path, resolved: Path, sha: str) -> LoadedFmu:
        folder = self._folder() / f"{resolved.stem}-{sha[:16]}"
        if not folder.is_dir():  # extracted (with size and name checks) before any of it is parsed
            partial = folder.with_name(folder.name + ".partial")
            shutil.rmtree(partial, ignore_errors=True)
            try:
                extract_fmu(resolved, partial)
            except Exception as error:  # noqa: BLE001
                shutil.rmtree(partial, ignore_errors=True)
                raise FmuLoadError(f"{str(given)!r} is not a readable FMU: {error}") from error
            partial.rename(folder)
        try:
            xml = folder / "modelDescription.xml"
            limit = Limits.from_environment().description_bytes
            if xml.stat().st_size > limit:  # FMPy's parser takes some 33 times the text's size in memory
                raise FmuLoadError(f"{str(given)!r}: its modelDescription.xml is {xml.stat().st_size} bytes; allowed: "
                                   f"at most {limit} (HARNESS_ARCHIVE_MAX_DESCRIPTION_BYTES)")
            description = read_model_description(str(xml))
        except FmuLoadError:
            raise
        except Exception as error:  # noqa: BLE001 - anything fmpy cannot read is not an FMU for us
            raise FmuLoadError(f"{str(given)!r} is not a readable FMU: {error}") from error
        if description.coSimulation is None and description.modelExchange is None:
            raise FmuLoadError(f"{str(given)!r} has neither a Co-Simulation nor a Model Exchange interface")
        if not (description.fmiVersion.startswith("2.") or description.fmiVersion.startswith("3.")):
            raise FmuLoadError(f"{str(given)!r} is an FMI {description.fmiVersion} FMU; allowed: FMI 2.0 and 3.0")
        for element in (description.coSimulation, description.modelExchange):
            if element is not None:
                _check_library(given, folder, description.fmiVersion, element.modelIdentifier)
        self.counters.loads += 1
        return LoadedFmu(
            path=resolved,
            sha256=sha,
            folder=folder,
            description=description,
            variables={v.name: v for v in description.modelVariables},
            outputs=[v for v in description.modelVariables if v.causality == "output"],
            feedthrough_inputs=_feedthrough_inputs(description),
            modules=_shipped_modules(folder / "resources"),
        )

    def _folder(self) -> Path:
        if self.root is None or not any(pid == os.getpid() and root == self.root for pid, root in self.roots):
            _remove_folders_of_ended_processes(Path(tempfile.gettempdir()))
            self.root = Path(tempfile.mkdtemp(prefix=f"{FOLDER_PREFIX}{os.getpid()}-"))
            (self.root / OWNER_FILE).write_text(_process_identity(os.getpid()))
            self.roots.append((os.getpid(), self.root))
        return self.root

    def _forget_missing_paths(self) -> None:
        """Files extracted from an SSP into a new temporary folder per run leave a path each: drop those gone."""
        for key in [key for key in self.by_path if not os.path.exists(key)]:
            fmu = self.by_path.pop(key)[2]
            self._forget_content(fmu)

    def _forget_content(self, fmu: LoadedFmu) -> None:
        """A path now holds other content: free the idle instances of the old one if no path names it."""
        if any(entry[2] is fmu for entry in self.by_path.values()):
            return
        for instances in fmu.idle.values():
            for instance in instances:
                self._free(instance)
        fmu.idle.clear()

    # --- instances ------------------------------------------------------------------------------------

    def acquire(self, fmu: LoadedFmu, name: str, log: FmiLog, interface: str = CO_SIMULATION,
                reuse: bool = True) -> PooledInstance:
        """An instance of ``interface`` in the state "instantiated" (fresh, or an idle one reset), logging into
        ``log``.  ``reuse=False``: always a fresh one.  The first time an FMU content would be reused, its reset is
        checked once against a fresh instance (``_check_reset``); an FMU whose reset does not reproduce a fresh
        instance's initial outputs is never reused."""
        if interface not in fmu.interfaces:
            raise FmuLoadError(f"{str(fmu.path)!r} has no {interface} interface (it has: {', '.join(fmu.interfaces)})")
        while True:
            with self.lock:
                waiting = fmu.idle.get((interface, name)) if reuse else None
                instance = waiting.pop() if waiting else None
                if instance is not None:
                    fmu.idle_order.remove(instance)
            if instance is None:
                return self._instantiate(fmu, name, log, interface)
            if fmu.reset_reproduces.get(interface) is False:
                self._drop(instance)
                continue
            instance.relay.target = log
            try:
                instance.slave.reset()
            except Exception as error:  # noqa: BLE001 - it cannot be reused; a new one is made below
                instance.relay.target = None
                with self.lock:
                    if getattr(error, "status", None) == fmi2Fatal or instance.relay.fatal:
                        self.counters.discarded += 1  # no FMI call after fmi2Fatal, not even fmi2FreeInstance
                    else:
                        self._free(instance)
                continue
            if fmu.reset_reproduces.get(interface) is None:
                instance.relay.target = None
                verdict = self._check_reset(fmu, instance, interface)
                if verdict is not None:
                    fmu.reset_reproduces[interface] = verdict
                if not verdict or instance.relay.fatal:
                    self._drop(instance)
                    continue
                instance.relay.target = log
            instance.uses += 1
            with self.lock:
                self.counters.resets += 1
            return instance

    def _instantiate(self, fmu: LoadedFmu, name: str, log: FmiLog | None, interface: str,
                     counted: bool = True) -> PooledInstance:
        relay = LogRelay(log, instance_name=name)
        kinds = {("2.0", CO_SIMULATION): FMU2Slave, ("2.0", MODEL_EXCHANGE): FMU2Model,
                 ("3.0", CO_SIMULATION): FMU3Slave, ("3.0", MODEL_EXCHANGE): FMU3Model}
        with self.lock:
            _drop_foreign_modules(fmu)
            token = fmu.description.guid if fmu.fmi_version == "2.0" else fmu.description.instantiationToken
            working_folder = os.getcwd()
            try:  # FMPy changes into the binaries folder to load the library, and stays there if that fails
                slave = kinds[fmu.fmi_version, interface](guid=token, unzipDirectory=str(fmu.folder),
                                                          modelIdentifier=fmu.model_identifier(interface),
                                                          instanceName=name)
            finally:
                if os.getcwd() != working_folder:
                    os.chdir(working_folder)
            try:
                if fmu.fmi_version == "2.0":
                    slave.instantiate(loggingOn=True, callbacks=relay.callbacks)
                elif interface == CO_SIMULATION:  # no event mode: the FMU handles its events inside doStep
                    early = bool(fmu.description.coSimulation.mightReturnEarlyFromDoStep)
                    slave.instantiate(loggingOn=True, eventModeUsed=False, earlyReturnAllowed=early,
                                      logMessage=relay.fmi3_logger)
                else:
                    slave.instantiate(loggingOn=True, logMessage=relay.fmi3_logger)
            finally:  # a failed fmi2Instantiate has taken the reference too once the module was imported
                _drop_repeated_path(str(fmu.folder / "resources"))
                if fmu.fmi_version == "2.0":
                    compensate_pythonfmu_dict_release(fmu.folder / "resources")
            if counted:
                self.counters.instantiations += 1
        return PooledInstance(fmu, name, slave, relay, uses=1, interface=interface)

    def give_back(self, instance: PooledInstance, reuse: bool = True) -> None:
        """Return an instance that is terminated (or failed with an error other than fatal); ``reuse=False``, or
        an FMU whose reset is known not to reproduce a fresh instance: it is freed, not kept."""
        instance.relay.target = None
        if instance.relay.fatal:  # whatever the caller saw: PythonFMU has released the slave's objects
            self.discard(instance)
            return
        fmu = instance.fmu
        with self.lock:
            if not reuse or fmu.reset_reproduces.get(instance.interface) is False or not self._still_current(fmu):
                self._free(instance)
                return
            fmu.idle.setdefault((instance.interface, instance.name), []).append(instance)
            fmu.idle_order.append(instance)
            while len(fmu.idle_order) > MAX_IDLE_PER_FMU:  # bounded per FMU, whatever the instance names
                oldest = fmu.idle_order.pop(0)
                fmu.idle[(oldest.interface, oldest.name)].remove(oldest)
                self._free(oldest)

    def _drop(self, instance: PooledInstance) -> None:
        """Free an instance taken from the pool (or discard it, after fmiXFatal)."""
        instance.relay.target = None
        with self.lock:
            if instance.relay.fatal:
                self.counters.discarded += 1
            else:
                self._free(instance)

    def _check_reset(self, fmu: LoadedFmu, idle: PooledInstance, interface: str) -> bool | None:
        """Whether ``idle``, just reset, initializes to the outputs a fresh instance of ``fmu`` initializes to (the
        FMU's own start values, time 0).  Both are reset again afterwards; the fresh one joins the pool.  An FMU
        that cannot be initialized with its own start values cannot be checked: it passes.  None: undecided (the
        reset instance could not be initialized, the fresh one could: this instance is not used)."""
        with self.lock:
            self.counters.reset_checks += 1
        fresh = self._instantiate(fmu, idle.name, None, interface, counted=False)
        usable = {id(idle): True, id(fresh): True}
        try:
            reused = _initial_outputs(idle)
            new = _initial_outputs(fresh)
        finally:
            for instance in (idle, fresh):
                if instance.relay.fatal:
                    usable[id(instance)] = False
                    continue
                try:
                    instance.slave.terminate()
                    instance.slave.reset()
                except Exception:  # noqa: BLE001 - then it cannot be reused
                    usable[id(instance)] = False
            if usable[id(fresh)]:
                self.give_back(fresh)
            else:
                self._drop(fresh)
        if not usable[id(idle)]:
            idle.relay.fatal = True  # (acquire drops it; no FMI call is made on it again)
        if new is None:
            return True
        return None if reused is None else reused == new

    def discard(self, instance: PooledInstance) -> None:
        """Drop an instance on which no FMI call is allowed any more (after fmi2Fatal)."""
        instance.relay.target = None
        with self.lock:
            self.counters.discarded += 1

    def _still_current(self, fmu: LoadedFmu) -> bool:
        return any(entry[2] is fmu for entry in self.by_path.values())

    def _free(self, instance: PooledInstance) -> None:
        try:
            free_instance(instance.slave)
        except Exception:  # noqa: BLE001 - nothing more can be done with it
            pass
        self.counters.frees += 1

    # --- end ------------------------------------------------------------------------------------------

    def clear(self) -> None:
        """Free every idle instance and remove this process's extraction folders (libraries stay loaded).
        Instances still in use keep working only as long as their FMU needs no file from its folder."""
        with self.lock:
            for fmu in self.by_sha.values():
                for instances in fmu.idle.values():
                    for instance in instances:
                        self._free(instance)
                fmu.idle.clear()
            self.by_sha.clear()
            self.by_path.clear()
            mine = [root for pid, root in self.roots if pid == os.getpid()]
            self.roots = [(pid, root) for pid, root in self.roots if pid != os.getpid()]
            self.root = None
        for root in mine:
            shutil.rmtree(root, ignore_errors=True)

    def remove_folders(self) -> None:
        """At exit: remove the folders this process extracted into (no FMI call)."""
        with self.lock:
            mine = [root for pid, root in self.roots if pid == os.getpid()]
        for root in mine:
            shutil.rmtree(root, ignore_errors=True)


_registry = _Registry()
atexit.register(_registry.remove_folders)

load = _registry.load
acquire = _registry.acquire
give_back = _registry.give_back
discard = _registry.discard
clear = _registry.clear
remove_folders = _registry.remove_folders


def counters() -> Counters:
    """What the registry has done in this process so far (a copy)."""
    with _registry.lock:
        return Counters(**vars(_registry.counters))


def idle_instances() -> int:
    with _registry.lock:
        return sum(len(v) for fmu in _registry.by_sha.values() for v in fmu.idle.values())


# --- helpers ------------------------------------------------------------------------------------------


def free_instance(slave) -> None:
    """fmi2FreeInstance or fmi3FreeInstance (FMPy's ``freeInstance`` would also unload the library)."""
    free = getattr(slave, "fmi3FreeInstance", None) or slave.fmi2FreeInstance
    free(slave.component)


def _process_identity(pid: int) -> str:
    """The process, its pid namespace and the boot it runs in, and when it started: what a folder's owner
    must still match to be alive (a pid alone may be reused, or belong to another container's namespace)."""
    try:
        boot = Path("/proc/sys/kernel/random/boot_id").read_text().strip()
        namespace = os.stat("/proc/self/ns/pid").st_ino
        started = Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()[19]
    except (OSError, IndexError):
        return ""
    return f"{boot} {namespace} {pid} {started}"


def _remove_folders_of_ended_processes(temporary: Path) -> None:
    """Extraction folders left by processes of this machine and pid namespace that have ended without
    removing theirs (killed, ended with os._exit, pool workers terminated)."""
    mine = _process_identity(os.getpid()).split()[:2]
    if not mine:
        return
    for folder in temporary.glob(f"{FOLDER_PREFIX}*"):
        try:
            owner = (folder / OWNER_FILE).read_text().split()
        except OSError:
            continue
        if len(owner) != 4 or owner[:2] != mine:
            continue
        if _process_identity(int(owner[2])).split() != owner:
            shutil.rmtree(folder, ignore_errors=True)


def _check_library(given: Path, folder: Path, fmi_version: str, identifier) -> None:
    """The model identifier is a plain name, and names a library inside the FMU's own binaries folder (FMPy would
    join an absolute or ``../`` identifier onto that folder and load whatever it points to)."""
    if not isinstance(identifier, str) or not MODEL_IDENTIFIER.match(identifier):
        raise FmuLoadError(f"{str(given)!r}: modelIdentifier {identifier!r} is not a plain name; allowed: letters, "
                           "digits and _ (a C name), not starting with a digit")
    from fmpy import platform, platform_tuple, sharedLibraryExtension

    binaries = folder / "binaries" / (platform if fmi_version.startswith("2") else platform_tuple)
    library = binaries / f"{identifier}{sharedLibraryExtension}"
    if not library.is_file() or library.is_symlink():
        raise FmuLoadError(f"{str(given)!r} has no binary for this platform: {library.relative_to(folder)} is not in "
                           "the FMU")


def _racy(info: os.stat_result, checked_at: float) -> bool:
    return info.st_mtime_ns / 1e9 >= checked_at - RACY_SECONDS


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as file:
        for block in iter(lambda: file.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _feedthrough_inputs(description) -> frozenset:
    inputs = [v for v in description.modelVariables if v.causality == "input"]
    return frozenset(
        dep.name for unknown in description.outputs
        for dep in (unknown.dependencies if unknown.dependencies is not None else inputs)
        if dep.causality == "input"
    )


def _shipped_modules(resources: Path) -> frozenset:
    if not resources.is_dir():
        return frozenset()
    names = {entry.stem for entry in resources.glob("*.py")}
    names |= {entry.name for entry in resources.iterdir() if (entry / "__init__.py").is_file()}
    return frozenset(names - RUNTIME_MODULES)


def _drop_foreign_modules(fmu: LoadedFmu) -> None:
    """Forget modules of the names ``fmu`` ships that were imported from elsewhere (other FMU content, a build
    folder), so that it runs its own code.  The host's own modules stay whatever an FMU ships under their names
    (a data file ``numpy.py`` in its resources/ had dropped numpy, which cannot be imported twice): those of the
    Python installation and its environment, built-in ones, and compiled extensions anywhere."""
    if not fmu.modules:
        return
    own = str(fmu.folder / "resources") + os.sep
    for name in list(sys.modules):
        top = name.partition(".")[0]
        if top in fmu.modules:
            origin = getattr(sys.modules[name], "__file__", None) or ""
            if origin and not origin.startswith(own) and not _is_host_module(origin):
                del sys.modules[name]


def _host_library_folders() -> tuple[str, ...]:
    import sysconfig

    folders = {sys.prefix, sys.base_prefix, sys.exec_prefix, *sysconfig.get_paths().values()}
    return tuple(os.path.join(os.path.realpath(folder), "") for folder in folders if folder)


def _is_host_module(origin: str) -> bool:
    if not origin.endswith((".py", ".pyc")):  # an extension module, or a package of them
        return True
    return os.path.realpath(origin).startswith(_host_library_folders())


def _initial_outputs(instance: PooledInstance) -> tuple | None:
    """The scalar outputs of ``instance`` (instantiated) after an initialization with the FMU's own start values
    at time 0 (None where that fails: an FMU that needs values set)."""
    slave, fmu = instance.slave, instance.fmu
    outputs = [v for v in fmu.outputs if not v.dimensions and v.type not in ("Binary", "Clock")]
    try:
        if fmu.fmi_version == "2.0":
            slave.setupExperiment(startTime=0.0)
            slave.enterInitializationMode()
        else:
            slave.enterInitializationMode(startTime=0.0)
        slave.exitInitializationMode()
        read = []
        for v in outputs:
            kind = {"Real": "Real", "Enumeration": "Integer"}.get(v.type, v.type)
            if fmu.fmi_version != "2.0":
                kind = {"Enumeration": "Int64"}.get(v.type, v.type)
            read.append(getattr(slave, f"get{kind}")([v.valueReference])[0])
        return tuple(read)
    except Exception:  # noqa: BLE001 - cannot be initialized as it is
        return None


def compensate_pythonfmu_dict_release(resources: Path) -> None:
    """Give back the reference PythonFMU 0.7.0 takes from its slave module's ``__dict__`` at every
    fmi2Instantiate (its ``findClass`` ``Py_DECREF``s the borrowed dict; README, Known limits).

    Uncompensated, the dict's count falls below its referrers, one per instantiation, until the dict is
    freed while still in use and the garbage collector crashes on it later (seen: segfaults inside
    collections in test sessions, in different places depending on the order of the tests).  A binary
    without that bug keeps one dict alive a little longer, which is harmless."""
    marker = Path(resources) / "slavemodule.txt"
    if marker.is_file():  # else not a PythonFMU FMU
        give_back_module_dict_reference(marker.read_text().strip())


def give_back_module_dict_reference(module_name: str) -> None:
    """One reference to the ``__dict__`` of the module ``module_name`` (if imported), for one fmi2Instantiate
    of a PythonFMU FMU whose slave module it is (``compensate_pythonfmu_dict_release``)."""
    module = sys.modules.get(module_name)
    if module is not None:
        ctypes.pythonapi.Py_IncRef(ctypes.py_object(vars(module)))


def _drop_repeated_path(entry: str) -> None:
    """PythonFMU puts the resources folder in front of ``sys.path`` at every fmi2Instantiate, where a file of it
    named like a host module (a ``numpy.py``) would shadow that module for every later import of the process and
    of the processes it spawns (multiprocessing hands them its ``sys.path``): once the slave's module is imported,
    the folder goes to the end of ``sys.path``, once."""
    if entry in sys.path:
        sys.path[:] = [p for p in sys.path if p != entry] + [entry]

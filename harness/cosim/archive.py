"""Reading and extracting untrusted zip archives (SSP and FMU files).

Every archive a user hands to the harness is untrusted.  ``SafeArchive`` checks the whole member list when
it opens a file, before anything is read or written:

* names: no absolute path (``/x``, ``\\x``), no drive letter (``C:x``), no backslash, no NUL, no ``..``
  component; ``.`` components and repeated slashes are normalised away; no two members with the same
  normalised name (compared case-folded, so that a case-insensitive file system cannot merge them); no
  symbolic links; no encrypted members;
* sizes, from the headers: at most ``Limits.members`` members, each at most ``Limits.member_bytes``
  uncompressed, all together at most ``Limits.total_bytes``, no member that expands more than
  ``Limits.ratio`` times (for members above ``Limits.ratio_from_bytes``; a zip bomb expands about 1000 times),
  and, small members too, not more than ``Limits.ratio`` times the archive's own size in all (beyond the first
  ``Limits.ratio_from_bytes``).

Members are then read in chunks of 1 MiB and the bytes actually produced are counted against the same
limits, so a header that lies about a size cannot exhaust memory or disk.  Within ``run_budget()`` (each
command's run) the members and bytes of every archive opened, nested ones included (the FMUs inside an SSP,
then their own members), count against one ``Budget``: nesting cannot multiply the limits.  Every target
path is resolved and must lie inside the destination folder.  Any violation raises ``ArchiveError`` with one
line naming the archive, the member and the limit.

The default limits (200 MiB per member, 1 GiB in total, 10 000 members, ratio 200) are far above the
FMUs of this project (about 0.3 MB) and generous for real FMUs with large binaries or resources.  Raise
them with the ``limits`` argument or, for every archive opened with the default limits (the CLI's SSP
files, and FMUs extracted with ``extract_archive``), with the environment variables
``HARNESS_ARCHIVE_MAX_MEMBER_BYTES``, ``HARNESS_ARCHIVE_MAX_TOTAL_BYTES``, ``HARNESS_ARCHIVE_MAX_MEMBERS``
and ``HARNESS_ARCHIVE_MAX_RATIO``.  A model description (``read_model_description``) is read through the same
checks and is at most ``Limits.description_bytes`` (64 MiB; ``HARNESS_ARCHIVE_MAX_DESCRIPTION_BYTES``) before
it is parsed: FMPy's parser takes about 33 times the text's size in memory.
"""

from __future__ import annotations

import io
import os
import re
import shutil
import stat
import tempfile
import threading
import zipfile
from contextlib import contextmanager
from dataclasses import dataclass, field, fields
from pathlib import Path, PurePosixPath

CHUNK = 1 << 20
MiB = 1 << 20

ENVIRONMENT = {
    "member_bytes": "HARNESS_ARCHIVE_MAX_MEMBER_BYTES",
    "total_bytes": "HARNESS_ARCHIVE_MAX_TOTAL_BYTES",
    "members": "HARNESS_ARCHIVE_MAX_MEMBERS",
    "ratio": "HARNESS_ARCHIVE_MAX_RATIO",
    "description_bytes": "HARNESS_ARCHIVE_MAX_DESCRIPTION_BYTES",
}
DESCRIPTION = "modelDescription.xml"
# An FMU file's name: the folder the master extracts it to is the name's stem and 17 characters more (its content's
# hash), and a file system takes at most 255 bytes per name.
FMU_NAME_BYTES = 200


class ArchiveError(ValueError):
    """An archive that is not read: unreadable, a bad member name, or above a limit (one-line message)."""


@dataclass(frozen=True)
class Limits:
    member_bytes: int = 200 * MiB  # uncompressed size of one member
    total_bytes: int = 1024 * MiB  # uncompressed size of all members read from one archive
    members: int = 10_000  # number of members
    ratio: float = 200.0  # uncompressed / compressed size of one member ...
    ratio_from_bytes: int = 1 * MiB  # ... checked for members larger than this (and all of an archive beyond it)
    description_bytes: int = 64 * MiB  # a modelDescription.xml, before it is parsed

    @classmethod
    def from_environment(cls, environ=None) -> Limits:
        """The defaults, with every ``HARNESS_ARCHIVE_MAX_*`` variable that is set applied."""
        environ = os.environ if environ is None else environ
        values = {}
        for name, variable in ENVIRONMENT.items():
            text = environ.get(variable)
            if text is None or not text.strip():
                continue
            kind = float if name == "ratio" else int
            try:
                value = kind(text)
            except ValueError:
                value = None
            if value is None or not value > 0 or value != value:
                allowed = "number" if kind is float else "integer"
                raise ArchiveError(f"{variable}={text!r}; allowed: a positive {allowed}")
            values[name] = value
        return cls(**values)

    def hint(self, name: str) -> str:
        variable = ENVIRONMENT.get(name)
        return f" (raise it with {variable})" if variable else ""


def _fields_positive(limits: Limits) -> None:
    for f in fields(limits):
        value = getattr(limits, f.name)
        if not (isinstance(value, (int, float)) and value > 0):
            raise ValueError(f"Limits.{f.name} = {value!r}; allowed: a number > 0")


@dataclass
class Budget:
    """The members and uncompressed bytes the archives of one run may give together (``run_budget``)."""

    limits: Limits
    members: int = 0
    bytes_read: int = 0
    lock: threading.Lock = field(default_factory=threading.Lock, repr=False)


_budgets: list[Budget] = []  # the runs in progress in this process (the innermost last)


@contextmanager
def run_budget(limits: Limits | None = None):
    """Every archive opened inside the block (in any thread) counts against one ``Budget`` of ``limits``
    (default ``Limits.from_environment()``): an SSP and the FMUs inside it, and their members, together."""
    budget = Budget(Limits.from_environment() if limits is None else limits)
    _budgets.append(budget)
    try:
        yield budget
    finally:
        _budgets.remove(budget)


_DRIVE = re.compile(r"^[A-Za-z]:")


def normalised_name(name: str) -> str | None:
    """The member name with ``.`` and empty components removed, or None if it is not a safe relative path
    (absolute, a drive letter, a backslash, a NUL or a ``..`` component).  A trailing ``/`` is kept."""
    if not name or "\x00" in name or "\\" in name or name.startswith("/") or _DRIVE.match(name):
        return None
    parts = [part for part in name.split("/") if part not in ("", ".")]
    if not parts or ".." in parts:
        return None
    return "/".join(parts) + ("/" if name.endswith("/") else "")


def _is_symlink(info: zipfile.ZipInfo) -> bool:
    return info.create_system == 3 and stat.S_ISLNK(info.external_attr >> 16)


class SafeArchive:
    """A zip archive opened for reading with every member name and size checked (see the module docstring).

    ``names`` are the normalised member names (directories end with ``/``).  ``read`` and ``copy_to`` count
    the bytes they produce against ``limits.total_bytes`` for the life of the object.
    """

    def __init__(self, path: Path | str, limits: Limits | None = None, kind: str = "archive",
                 budget: Budget | None = None):
        self.path = Path(path)
        self.limits = Limits.from_environment() if limits is None else limits
        _fields_positive(self.limits)
        # the run's budget if there is one, else one of this archive's own
        self.budget = budget or (_budgets[-1] if _budgets else Budget(self.limits))
        self.label = str(self.path)
        if not self.path.is_file():
            raise ArchiveError(f"{kind} {self.label!r} does not exist or is not a file")
        self.read_bytes = 0
        try:
            self.file_bytes = self.path.stat().st_size
            self._zip = zipfile.ZipFile(self.path)
        except (zipfile.BadZipFile, zipfile.LargeZipFile, OSError, ValueError, EOFError) as error:
            raise ArchiveError(f"{self.label!r} is not a readable {kind} (not a zip archive: {error})") from None
        try:
            self._members = self._check_members()
        except BaseException:
            self._zip.close()
            raise

    def _fail(self, member: str | None, text: str) -> ArchiveError:
        where = f"{self.label}: member {member!r}" if member is not None else self.label
        return ArchiveError(f"{where}: {text}")

    def _check_members(self) -> dict[str, zipfile.ZipInfo]:
        infos = self._zip.infolist()
        limits = self.limits
        if len(infos) > limits.members:
            raise self._fail(None, f"{len(infos)} members, above the limit of {limits.members}"
                                   f"{limits.hint('members')}")
        budget = self.budget
        with budget.lock:
            budget.members += len(infos)
            counted = budget.members
        if counted > budget.limits.members:
            raise self._fail(None, f"{len(infos)} members bring the run's archives (nested ones included) to "
                                   f"{counted}, above the limit of {budget.limits.members}"
                                   f"{budget.limits.hint('members')}")
        members: dict[str, zipfile.ZipInfo] = {}
        folded: dict[str, str] = {}
        total = 0
        for info in infos:
            name = normalised_name(info.filename)
            if name is None:
                raise self._fail(info.filename, "unsafe name (allowed: a relative path with '/' separators, "
                                                "no '..', no drive letter, no backslash)")
            key = name.rstrip("/").casefold()
            if key in folded:
                raise self._fail(info.filename, f"duplicate name (same as {folded[key]!r})")
            folded[key] = info.filename
            if _is_symlink(info):
                raise self._fail(info.filename, "is a symbolic link; links are not extracted")
            if info.flag_bits & 0x1:
                raise self._fail(info.filename, "is encrypted")
            self._check_size(info.filename, info.file_size, info.compress_size)
            total += info.file_size
            if total > limits.total_bytes:
                raise self._fail(info.filename, f"the members add up to more than the limit of "
                                                f"{limits.total_bytes} bytes in total{limits.hint('total_bytes')}")
            self._check_expansion(info.filename, total)
            members[name] = info
        # a directory entry must not collide with a file of the same name ("a" and "a/b")
        files = {name for name in members if not name.endswith("/")}
        for name in files:
            parent = PurePosixPath(name).parent
            while str(parent) != ".":
                if str(parent) in files:
                    raise self._fail(name, f"lies under {str(parent)!r}, which is a file")
                parent = parent.parent
        return members

    def _check_size(self, member: str, size: int, compressed: int) -> None:
        limits = self.limits
        if size > limits.member_bytes:
            raise self._fail(member, f"{size} bytes uncompressed, above the limit of {limits.member_bytes} "
                                     f"bytes per member{limits.hint('member_bytes')}")
        if size > limits.ratio_from_bytes and size > limits.ratio * max(compressed, 1):
            raise self._fail(member, f"expands {size / max(compressed, 1):.0f} times ({compressed} -> {size} "
                                     f"bytes), above the compression-ratio limit of {limits.ratio:g}"
                                     f"{limits.hint('ratio')}")

    def _check_expansion(self, member: str, total: int) -> None:
        """All members together (small ones too) expand at most ``ratio`` times the archive's size, beyond the
        first ``ratio_from_bytes``."""
        limits = self.limits
        allowed = max(limits.ratio_from_bytes, limits.ratio * self.file_bytes)
        if total > allowed:
            raise self._fail(member, f"the members read so far expand to {total} bytes, {total / self.file_bytes:.0f} "
                                     f"times the archive's {self.file_bytes} bytes, above the compression-ratio "
                                     f"limit of {limits.ratio:g}{limits.hint('ratio')}")

    # --- access ------------------------------------------------------------------------------------------

    @property
    def names(self) -> list[str]:
        return list(self._members)

    def __contains__(self, name: str) -> bool:
        return normalised_name(name) in self._members

    def info(self, name: str) -> zipfile.ZipInfo:
        normal = normalised_name(name)
        if normal is None or normal not in self._members:
            raise KeyError(name)
        return self._members[normal]

    def _chunks(self, name: str):
        """The member's bytes in chunks, every chunk counted against the limits."""
        info = self.info(name)
        produced = 0
        try:
            with self._zip.open(info) as stream:
                while chunk := stream.read(CHUNK):
                    produced += len(chunk)
                    self.read_bytes += len(chunk)
                    with self.budget.lock:
                        self.budget.bytes_read += len(chunk)
                        run_total = self.budget.bytes_read
                    self._check_size(info.filename, produced, info.compress_size)
                    if self.read_bytes > self.limits.total_bytes:
                        raise self._fail(info.filename, f"reading it passes the limit of "
                                                        f"{self.limits.total_bytes} bytes in total"
                                                        f"{self.limits.hint('total_bytes')}")
                    if run_total > self.budget.limits.total_bytes:
                        raise self._fail(info.filename, f"reading it takes the run's archives (nested ones "
                                                        f"included) past the limit of "
                                                        f"{self.budget.limits.total_bytes} bytes in total"
                                                        f"{self.budget.limits.hint('total_bytes')}")
                    self._check_expansion(info.filename, self.read_bytes)
                    yield chunk
        except (zipfile.BadZipFile, EOFError, OSError, ValueError, NotImplementedError, RuntimeError) as error:
            if isinstance(error, ArchiveError):
                raise
            raise self._fail(info.filename, f"cannot be read: {error}") from None

    def read(self, name: str) -> bytes:
        """A member's bytes (KeyError if there is no such member)."""
        return b"".join(self._chunks(name))

    def copy_to(self, name: str, target: Path | str, inside: Path | str) -> Path:
        """Write member ``name`` to ``target``, which must resolve to a path inside the folder ``inside``."""
        target = Path(target)
        self._inside(target, Path(inside), name)
        target.parent.mkdir(parents=True, exist_ok=True)
        self._inside(target, Path(inside), name)  # again, now that the parents exist
        flags = os.O_WRONLY | os.O_CREAT | os.O_TRUNC | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_BINARY", 0)
        descriptor = os.open(target, flags, 0o644)
        try:
            with os.fdopen(descriptor, "wb") as out:
                for chunk in self._chunks(name):
                    out.write(chunk)
        except BaseException:
            target.unlink(missing_ok=True)
            raise
        return target

    def _inside(self, target: Path, folder: Path, member: str) -> None:
        root = folder.resolve()
        resolved = target.resolve()
        if resolved == root or not resolved.is_relative_to(root):
            raise self._fail(member, f"would be written to {str(target)!r}, outside {str(folder)!r}")

    def extract(self, dest: Path | str) -> Path:
        """Extract every member into the folder ``dest`` (created if missing); returns ``dest``."""
        dest = Path(dest)
        dest.mkdir(parents=True, exist_ok=True)
        for name in self._members:
            target = dest.joinpath(*name.rstrip("/").split("/"))
            if name.endswith("/"):
                self._inside(target, dest, name)
                target.mkdir(parents=True, exist_ok=True)
            else:
                self.copy_to(name, target, dest)
        return dest

    def close(self) -> None:
        self._zip.close()

    def __enter__(self) -> SafeArchive:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def extract_archive(path: Path | str, dest: Path | str | None, limits: Limits | None = None,
                    kind: str = "archive") -> Path:
    """Extract the untrusted zip archive ``path`` into the folder ``dest`` with every check of this module;
    ``limits`` defaults to ``Limits.from_environment()``.  Returns ``dest``.  With ``dest=None`` a new
    temporary folder is made (the caller removes it), and removed again if the extraction fails; a ``dest``
    given keeps what was written before a failure: give a fresh folder and remove it then."""
    created = dest is None
    if created:
        dest = tempfile.mkdtemp(prefix="fmu-" if kind == "FMU" else "archive-")
    try:
        with SafeArchive(path, limits, kind) as archive:
            return archive.extract(dest)
    except BaseException:
        if created:
            shutil.rmtree(dest, ignore_errors=True)
        raise


def check_fmu_file_name(name: str, where: str) -> None:
    """``ArchiveError`` for an FMU file name longer than ``FMU_NAME_BYTES`` (UTF-8)."""
    size = len(os.fsencode(name))
    if size > FMU_NAME_BYTES:
        shown = name if len(name) <= 40 else f"{name[:20]}...{name[-16:]}"
        raise ArchiveError(f"{where}: the FMU file name {shown!r} is {size} bytes long; allowed: at most "
                           f"{FMU_NAME_BYTES} bytes")


def read_description_xml(path: Path | str, limits: Limits | None = None) -> bytes:
    """The modelDescription.xml of the FMU file (or extracted FMU folder) ``path``, read through every check
    of this module, and at most ``Limits.description_bytes`` (checked from the header before it is read)."""
    path = Path(path)
    limits = Limits.from_environment() if limits is None else limits
    if path.is_dir():
        xml = path / DESCRIPTION
        if not xml.is_file():
            raise ArchiveError(f"{str(path)!r} has no {DESCRIPTION}: not an FMU")
        size = xml.stat().st_size
        if size > limits.description_bytes:
            raise ArchiveError(f"{path}: {DESCRIPTION} is {size} bytes, above the limit of {limits.description_bytes}"
                               f" bytes{limits.hint('description_bytes')}")
        return xml.read_bytes()
    with SafeArchive(path, limits, kind="FMU") as archive:
        if DESCRIPTION not in archive:
            raise ArchiveError(f"{str(path)!r} has no {DESCRIPTION}: not an FMU")
        size = archive.info(DESCRIPTION).file_size
        if size > limits.description_bytes:
            raise archive._fail(DESCRIPTION, f"{size} bytes uncompressed, above the limit of "
                                             f"{limits.description_bytes} bytes for a model description"
                                             f"{limits.hint('description_bytes')}")
        xml = archive.read(DESCRIPTION)
        if len(xml) > limits.description_bytes:  # a header that lied
            raise archive._fail(DESCRIPTION, f"more than the limit of {limits.description_bytes} bytes for a "
                                             f"model description{limits.hint('description_bytes')}")
        return xml


def read_model_description(path: Path | str, limits: Limits | None = None):
    """FMPy's ``ModelDescription`` of the FMU ``path``, its XML read with ``read_description_xml`` (FMPy is
    handed only those bytes, never the archive); any problem is an ``ArchiveError`` of one line."""
    import fmpy

    xml = read_description_xml(path, limits)
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as single:
        single.writestr(DESCRIPTION, xml)
    buffer.seek(0)
    try:
        return fmpy.read_model_description(buffer)
    except Exception as error:  # noqa: BLE001 - lxml and FMPy's validation raise many kinds
        text = " ".join(str(error).split())
        raise ArchiveError(f"{path}: {DESCRIPTION} is not a readable model description: {text}") from None

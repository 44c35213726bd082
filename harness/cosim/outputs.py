"""Output files written atomically, and output paths checked before a run.

``atomic_path(target)`` yields a temporary file beside ``target`` (same folder, so the same file system);
when the block ends normally the file is renamed onto ``target`` (``os.replace``, atomic on POSIX and
Windows), otherwise it is removed.  A failure half-way (full disk, an exception, a signal) therefore leaves
either the previous file or none under the target name, never a fragment.

Only regular files are outputs.  A target that exists and is anything else (a character or block device such
as ``/dev/null``, a FIFO, a socket, a link to a process's file descriptor such as ``/dev/stdout``) is refused
with an ``OutputPathError``, never replaced: a rename onto it would turn the node into a regular file (as root,
``/dev/null`` itself), and a derived file (``run.units.json`` beside ``run.csv``) would land beside the node.
A symbolic link to a regular file is followed: the file it points to is replaced, the link stays.  The
temporary name is short (``.part-XXXXXXXX`` and the target's suffix), so that any target name the file
system takes can be written.
"""

from __future__ import annotations

import json
import os
import stat
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

FIGURE_SUFFIXES = (".png", ".pdf", ".svg")
_KEPT_SUFFIX = 10  # a target suffix up to this long is kept on the temporary name (matplotlib reads it)


class OutputPathError(ValueError):
    """An output path that cannot be written (a folder, a device or FIFO, under a file, in a folder that does
    not exist or is not writable, a name too long)."""


def _node_kind(mode: int) -> str:
    for test, kind in ((stat.S_ISDIR, "a folder"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
                       (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return kind
    return "not a regular file"


def _through_proc(path: Path) -> bool:
    """Whether following ``path``'s symbolic links passes through /proc (``/dev/stdout``, ``/proc/self/fd/1``:
    links to an open file descriptor, not to a file of their own)."""
    current = Path(os.path.abspath(path))
    for _ in range(40):
        if current.parts[1:2] == ("proc",):
            return True
        if not current.is_symlink():
            return False
        current = Path(os.path.abspath(current.parent / os.readlink(current)))
    return False


def output_target(path: Path | str, option: str = "output") -> Path:
    """The regular file that writing ``path`` replaces: ``path`` itself, or the file a symbolic link points to.
    ``OutputPathError`` if it exists and is not a regular file, or is a link through /proc."""
    path = Path(path)
    if path.is_symlink():
        if _through_proc(path):
            raise OutputPathError(f"{option} {str(path)!r} is a link to an open file descriptor "
                                  f"({os.path.realpath(path)}), not a regular file; allowed: a regular file")
        path = Path(os.path.realpath(path))
    try:
        mode = path.stat().st_mode
    except FileNotFoundError:
        return path
    except OSError as error:
        raise OutputPathError(f"{option} {str(path)!r} cannot be checked: {error.strerror}") from None
    if not stat.S_ISREG(mode):
        kind = _node_kind(mode)
        if kind == "a folder":
            raise OutputPathError(f"{option} {str(path)!r} is a folder; give a file name")
        raise OutputPathError(f"{option} {str(path)!r} is {kind}, not a regular file; outputs are written beside "
                              "their target and renamed onto it, so only a regular file (or a new one) is allowed")
    return path


@contextmanager
def atomic_path(target: Path | str) -> Iterator[Path]:
    """A temporary path beside ``target`` to write to; renamed onto ``target`` when the block succeeds.
    A target that is not a regular file is refused (``OutputPathError``), before and again at the rename."""
    target = output_target(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    suffix = target.suffix if len(target.suffix) <= _KEPT_SUFFIX else ""
    descriptor, name = tempfile.mkstemp(dir=target.parent, prefix=".part-", suffix=suffix)
    os.close(descriptor)
    temporary = Path(name)
    try:
        yield temporary
        if output_target(target).exists():  # keep the permissions an existing file had
            os.chmod(temporary, target.stat().st_mode & 0o7777)
        else:
            os.chmod(temporary, 0o666 & ~_umask())
        os.replace(temporary, target)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_text(target: Path | str, text: str) -> Path:
    with atomic_path(target) as temporary:
        with open(temporary, "w", encoding="utf-8", newline="\n") as handle:
            handle.write(text)
    return Path(target)


def write_json(target: Path | str, data, **options) -> Path:
    return write_text(target, json.dumps(data, **{"indent": 2, **options}))


def write_csv(target: Path | str, values) -> Path:
    """A structured array as CSV (FMPy's ``write_csv`` layout)."""
    from fmpy.util import write_csv as fmpy_write_csv

    with atomic_path(target) as temporary:
        fmpy_write_csv(str(temporary), values)
    return Path(target)


def save_figure(figure, target: Path | str, **options) -> Path:
    """``figure.savefig`` to ``target``, atomically; the format follows the target's suffix."""
    target = Path(target)
    with atomic_path(target) as temporary:
        figure.savefig(temporary, format=target.suffix.lstrip(".").lower() or None, **options)
    return target


def _name_max(folder: Path) -> int:
    try:
        return os.pathconf(folder, "PC_NAME_MAX")
    except (OSError, ValueError, AttributeError):
        return 255


def check_output_path(path: Path | str, option: str, suffixes: tuple[str, ...] | None = None,
                      mkdir: bool = False) -> Path:
    """``path`` if a file can be written there; otherwise an ``OutputPathError`` naming ``option``.

    Refused: an existing folder, device, FIFO or socket (``output_target``), a name longer than the file
    system takes, a path whose nearest existing parent is not a folder or not writable, a folder that does
    not exist unless ``mkdir`` (then it is created when the file is written), and (with ``suffixes``) a
    suffix not in ``suffixes``."""
    path = Path(path)
    existing = path.absolute().parent
    while not os.path.lexists(existing):
        existing = existing.parent
    longest = _name_max(existing if existing.is_dir() else existing.parent)
    for part in path.absolute().parts[1:]:
        size = len(os.fsencode(part))
        if size > longest:
            shown = part if len(part) <= 40 else f"{part[:20]}...{part[-16:]}"
            raise OutputPathError(f"{option} {str(shown)!r}: the name is {size} bytes long; allowed: at most "
                                  f"{longest} bytes per name on this file system")
    target = output_target(path, option)
    if suffixes is not None and path.suffix.lower() not in suffixes:
        got = f"suffix {path.suffix!r}" if path.suffix else "no suffix"
        raise OutputPathError(f"{option} {str(path)!r} has {got}; allowed: {', '.join(suffixes)}")
    parent = target.absolute().parent
    existing = parent
    while not existing.exists():
        if existing.is_symlink():  # a dangling link
            raise OutputPathError(f"{option} {str(path)!r}: {str(existing)!r} is a broken link")
        existing = existing.parent
    if not existing.is_dir():
        raise OutputPathError(f"{option} {str(path)!r}: {str(existing)!r} is a file, not a folder")
    if existing != parent and not mkdir:
        missing = parent
        while missing.parent != existing:
            missing = missing.parent
        raise OutputPathError(f"{option} {str(path)!r}: the folder {str(missing)!r} does not exist; create it, or "
                              "give --mkdir")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise OutputPathError(f"{option} {str(path)!r}: the folder {str(existing)!r} is not writable")
    return path


def check_output_folder(path: Path | str, option: str, mkdir: bool = False) -> Path:
    """``path`` if files can be written into it: an existing folder, or (with ``mkdir``) one that can be made;
    otherwise an ``OutputPathError`` naming ``option``."""
    path = Path(path)
    if path.is_dir():
        if not os.access(path, os.W_OK | os.X_OK):
            raise OutputPathError(f"{option} {str(path)!r}: the folder is not writable")
        return path
    if os.path.lexists(path):
        raise OutputPathError(f"{option} {str(path)!r} is not a folder")
    if not mkdir:
        raise OutputPathError(f"{option} {str(path)!r}: the folder does not exist; create it, or give --mkdir")
    check_output_path(path / "file", option, mkdir=True)  # where it would be made
    return path


def add_mkdir_option(parser) -> None:
    """``--mkdir``, the same for every command that writes files."""
    parser.add_argument("--mkdir", action="store_true",
                        help="create the folders of the outputs that do not exist (default: an error, except for "
                             "the default output's folder)")


def _file_keys(path: Path) -> set:
    keys = {("path", os.path.realpath(path))}
    try:
        info = path.stat()
        keys.add(("inode", info.st_dev, info.st_ino))
    except OSError:
        pass
    return keys


def check_distinct(outputs: list[tuple[Path | str, str]], inputs: list[tuple[Path | str, str]] = ()) -> None:
    """``OutputPathError`` if an output is the same file as another output or as an input (each path given
    with the option that names it): the same name, or links or hard links to one file.  Inputs may coincide
    (two instances of one FMU)."""
    seen: dict = {}
    for (path, option), is_input in [*((i, True) for i in inputs), *((o, False) for o in outputs)]:
        path = Path(path)
        for key in _file_keys(path):
            if key in seen and not (is_input and seen[key][2]):
                first, named, _ = seen[key]
                same = "" if str(path) == str(first) else f" ({str(first)!r} and {str(path)!r})"
                raise OutputPathError(f"{option} and {named} are the same file{same or f' {str(path)!r}'}; "
                                      "give each output a file of its own")
            seen.setdefault(key, (path, option, is_input))

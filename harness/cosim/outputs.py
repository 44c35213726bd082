"""Output files written atomically, and output paths checked before a run.

``atomic_path(target)`` yields a temporary file beside ``target`` (same folder, so the same file system);
when the block ends normally the file is renamed onto ``target`` (``os.replace``, atomic on POSIX and
Windows), otherwise it is removed.  A failure half-way (full disk, an exception, a signal) therefore leaves
either the previous file or none under the target name, never a fragment.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

FIGURE_SUFFIXES = (".png", ".pdf", ".svg")


class OutputPathError(ValueError):
    """An output path that cannot be written (a folder, under a file, in a folder that is not writable)."""


@contextmanager
def atomic_path(target: Path | str) -> Iterator[Path]:
    """A temporary path beside ``target`` to write to; renamed onto ``target`` when the block succeeds."""
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    descriptor, name = tempfile.mkstemp(dir=target.parent, prefix=f".{target.stem}.", suffix=f".part{target.suffix}")
    os.close(descriptor)
    temporary = Path(name)
    try:
        yield temporary
        if target.exists():  # keep the permissions an existing file had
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


def check_output_path(path: Path | str, option: str, suffixes: tuple[str, ...] | None = None) -> Path:
    """``path`` if a file can be written there; otherwise an ``OutputPathError`` naming ``option``.

    Refused: an existing folder, a path whose nearest existing parent is not a folder or not writable, and
    (with ``suffixes``) a suffix not in ``suffixes``.  Missing parent folders are fine (they are created).
    """
    path = Path(path)
    if path.is_dir():
        raise OutputPathError(f"{option} {str(path)!r} is a folder; give a file name")
    if suffixes is not None and path.suffix.lower() not in suffixes:
        got = f"suffix {path.suffix!r}" if path.suffix else "no suffix"
        raise OutputPathError(f"{option} {str(path)!r} has {got}; allowed: {', '.join(suffixes)}")
    parent = path.absolute().parent
    while not parent.exists():
        if parent.is_symlink():  # a dangling link
            raise OutputPathError(f"{option} {str(path)!r}: {str(parent)!r} is a broken link")
        parent = parent.parent
    if not parent.is_dir():
        raise OutputPathError(f"{option} {str(path)!r}: {str(parent)!r} is a file, not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputPathError(f"{option} {str(path)!r}: the folder {str(parent)!r} is not writable")
    if path.exists() and not os.access(path, os.W_OK) and not os.access(parent, os.W_OK):
        raise OutputPathError(f"{option} {str(path)!r} is not writable")
    return path

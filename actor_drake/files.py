"""User paths: checks made before any work starts, and atomic writes.

Every command checks the paths it will write before it simulates or computes anything,
so a bad ``--out`` fails at once with a one-line :class:`~actor_drake.errors.PathError`
instead of after minutes of work. Every file is written through a temporary file in the
target's folder that is renamed over the target when complete, so a failed or interrupted
write leaves the previous file or none, never half of one.
"""

from __future__ import annotations

import os
import tempfile
from contextlib import ExitStack, contextmanager
from pathlib import Path
from typing import Iterator

from actor_drake.errors import PathError

TEMPORARY_SUFFIX = ".tmp"


def _label(path: Path, what: str) -> str:
    return f"{what} {path}" if what else str(path)


def _existing_ancestor(path: Path, what: str, target: Path) -> Path:
    """The nearest existing folder at or above ``path``; a file there is an error."""
    current = path
    while not current.exists():
        if current.parent == current:
            break
        current = current.parent
    if not current.is_dir():
        raise PathError(f"{_label(target, what)}: {current} is a file, not a folder")
    return current


def _probe_writable(folder: Path, what: str, target: Path) -> None:
    """Create and remove a file in ``folder`` (permissions, read-only file systems)."""
    try:
        descriptor, probe = tempfile.mkstemp(dir=folder, prefix=".actor-drake-probe-")
    except OSError as error:
        raise PathError(f"{_label(target, what)}: cannot write in {folder} ({error.strerror or error})") from None
    os.close(descriptor)
    os.unlink(probe)


def check_input_file(path, what: str = "") -> Path:
    """``path`` as a Path if it is a readable regular file; else a PathError naming why."""
    path = Path(path)
    if not path.exists():
        raise PathError(f"{_label(path, what)}: no such file")
    if path.is_dir():
        raise PathError(f"{_label(path, what)} is a folder, not a file")
    if not os.access(path, os.R_OK):
        raise PathError(f"{_label(path, what)}: permission denied")
    return path


def read_bytes(path, what: str = "") -> bytes:
    """The contents of a user's input file (PathError for every OS-level problem)."""
    path = check_input_file(path, what)
    try:
        return path.read_bytes()
    except OSError as error:
        raise PathError(f"{_label(path, what)}: cannot read ({error.strerror or error})") from None


def read_text(path, what: str = "") -> str:
    """A user's input file decoded as UTF-8; a binary file is a PathError, not a traceback."""
    data = read_bytes(path, what)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as error:
        raise PathError(f"{_label(Path(path), what)} is not a text file (byte {error.start} is not UTF-8)") from None


def check_output_file(path, what: str = "") -> Path:
    """Check, before any work, that a file can be written at ``path`` (missing parent
    folders are created when it is written). Returns it as a Path."""
    path = Path(path)
    if path.is_dir():
        raise PathError(f"{_label(path, what)} is a folder; a file name is expected")
    if path.exists() and not path.is_file():
        raise PathError(f"{_label(path, what)} is not a regular file")
    _probe_writable(_existing_ancestor(path.parent, what, path), what, path)
    return path


def check_output_dir(path, what: str = "") -> Path:
    """Check, before any work, that ``path`` is (or can be created as) a writable folder."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise PathError(f"{_label(path, what)} is a file; a folder is expected")
    _probe_writable(_existing_ancestor(path, what, path), what, path)
    return path


def make_dir(path, what: str = "") -> Path:
    """Create a folder (and its parents); an OS error is a PathError."""
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise PathError(f"{_label(path, what)}: cannot create the folder ({error.strerror or error})") from None
    return path


def temporary_path(path) -> Path:
    """Where :func:`atomic_path` writes ``path`` before renaming it (hidden, per process)."""
    path = Path(path)
    return path.with_name(f".{path.name}.{os.getpid()}{TEMPORARY_SUFFIX}")


def stale_temporaries(path) -> list[Path]:
    """Temporary files of ``path`` left by a process killed while writing it."""
    path = Path(path)
    return sorted(path.parent.glob(f".{path.name}.*{TEMPORARY_SUFFIX}"))


@contextmanager
def atomic_path(path) -> Iterator[Path]:
    """Yield a temporary path to write ``path``'s contents to; on success it is renamed
    over ``path`` (atomic on one file system), on any exception it is removed."""
    path = Path(path)
    if path.is_dir():
        raise PathError(f"{path} is a folder; a file name is expected")
    make_dir(path.parent)
    temporary = temporary_path(path)
    try:
        yield temporary
        os.replace(temporary, path)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise


@contextmanager
def atomic_paths(*paths) -> Iterator[list[Path]]:
    """:func:`atomic_path` for several files written together (a cloud and its surface):
    none is renamed into place unless every one was written."""
    with ExitStack() as stack:
        yield [stack.enter_context(atomic_path(path)) for path in paths]


def write_bytes(path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_path`)."""
    with atomic_path(path) as temporary:
        temporary.write_bytes(data)
    return Path(path)


def write_text(path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically (see :func:`atomic_path`)."""
    return write_bytes(path, text.encode("utf-8"))


__all__ = ["atomic_path", "atomic_paths", "check_input_file", "check_output_dir", "check_output_file", "make_dir", "read_bytes",
           "read_text", "stale_temporaries", "temporary_path", "write_bytes", "write_text"]

"""Files the command line writes appear whole or not at all.

Each output goes to a temporary file in the target's directory (so the final rename stays
on one file system and is atomic), is flushed and fsynced, and only then replaces the
target with ``os.replace``. On any error, a full disk or an interrupt included, the
temporary file is removed and a previous file of that name is left byte for byte as it was.
"""

from __future__ import annotations

import os
import stat
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from typing import IO, Any


class OutputError(OSError):
    """An output that cannot be written; the message names the file."""


def _mode_for(target: str) -> int:
    # mkstemp creates 0600; a result should get the permissions a plain open() would give
    # it (or keep those of the file it replaces).
    try:
        return stat.S_IMODE(os.stat(target).st_mode)
    except FileNotFoundError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask


def check_output(path: str) -> str:
    """The real path ``path`` will be written at; an ``OutputError`` now, before any work,
    if it is a directory or its directory does not exist."""
    target = os.path.realpath(path)  # write through a symlink, do not replace it
    if os.path.isdir(target):
        raise OutputError(f"cannot write {path}: it is a directory")
    parent = os.path.dirname(target)
    if not os.path.isdir(parent):
        raise OutputError(f"cannot write {path}: directory {os.path.dirname(path)} does not exist")
    return target


def _is_special(target: str) -> bool:
    """A device or FIFO (/dev/null, /dev/stdout, a named pipe) cannot be replaced: it is
    written in place."""
    try:
        return not stat.S_ISREG(os.stat(target).st_mode)
    except FileNotFoundError:
        return False


def _fsync_dir(parent: str) -> None:
    # Makes the rename itself durable; not every file system allows it, and the file is
    # already complete either way.
    with suppress(OSError):
        fd = os.open(parent, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


@contextmanager
def atomic_path(path: str, default_suffix: str = "") -> Iterator[str]:
    """A temporary path in ``path``'s directory for writers that take a file name; it
    ends in ``path``'s suffix (``default_suffix`` when it has none), so that writers that
    pick their format from the name (matplotlib) pick the same one. It replaces ``path``
    when the block succeeds."""
    target = check_output(path)
    if _is_special(target):
        yield target
        return
    parent, name = os.path.split(target)
    suffix = os.path.splitext(name)[1] or default_suffix
    try:
        fd, tmp = tempfile.mkstemp(dir=parent, prefix=f".{name}.", suffix=f".tmp{suffix}")
    except OSError as e:
        raise OutputError(f"cannot write {path}: {e.strerror or e}") from e
    os.close(fd)
    try:
        try:
            yield tmp
            fd = os.open(tmp, os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
            os.chmod(tmp, _mode_for(target))
            os.replace(tmp, target)
        except OutputError:
            raise
        except OSError as e:
            raise OutputError(f"cannot write {path}: {e.strerror or e}") from e
    except BaseException:
        with suppress(OSError):
            os.unlink(tmp)
        raise
    _fsync_dir(parent)


@contextmanager
def atomic_write(
    path: str, mode: str = "w", *, encoding: str | None = "utf-8", newline: str | None = None
) -> Iterator[IO[Any]]:
    """An open temporary file (``mode`` "w" or "wb") that replaces ``path`` when the block
    succeeds; write errors are an ``OutputError`` naming ``path``."""
    if "b" in mode:
        encoding = None
    with atomic_path(path) as tmp:
        try:
            with open(tmp, mode, encoding=encoding, newline=newline) as f:
                yield f
                f.flush()
        except OSError as e:
            raise OutputError(f"cannot write {path}: {e.strerror or e}") from e

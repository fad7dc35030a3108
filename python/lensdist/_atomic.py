"""Files the command line writes appear whole or not at all.

Each output goes to a temporary file in the target's directory (so the final rename stays
on one file system and is atomic), is flushed and fsynced, and only then replaces the
target with ``os.replace``. On any error, a full disk or an interrupt included, the
temporary file is removed and a previous file of that name is left byte for byte as it was.

A process killed in the middle (SIGKILL, a power cut) cannot remove its temporary file,
``.NAME.XXXXXXXX.tmpSUFFIX`` beside the target (``tempfile.mkstemp``'s eight random
characters): the next write of the same target removes it. Only names of exactly that
pattern for that target, regular files, are candidates, and only those no live writer
holds: a writer keeps its temporary file open under an exclusive ``flock`` until the
rename, and a candidate whose lock cannot be taken is left alone, so two processes writing
one target never remove each other's file. (Without ``fcntl``, on Windows, a file another
process has open cannot be removed anyway; the removal is tried and a refusal ignored. On
a file system without ``flock``, nothing is removed.)
"""

from __future__ import annotations

import os
import re
import stat
import tempfile
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from typing import IO, Any

try:
    import fcntl
except ImportError:  # Windows
    fcntl = None  # type: ignore[assignment]

#: tempfile.mkstemp's random part: eight characters of this alphabet
#: (``tempfile._RandomNameSequence``).
RANDOM_PART = "[a-z0-9_]{8}"
#: A folder's temporary-looking names are listed once per this many seconds per process,
#: not once per file written: a batch writing thousands of files into one folder would
#: otherwise list it thousands of times. A killed run's leftovers predate the listing.
LISTING_SECONDS = 10.0
#: How often a new temporary file is made when a cleaner in another process removed the
#: previous one between its creation and its lock (a window of microseconds).
CREATE_TRIES = 5

_listings: dict[str, tuple[float, list[str]]] = {}
_listings_lock = threading.Lock()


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


def temporary_name_pattern(name: str, suffix: str) -> re.Pattern[str]:
    """The names :func:`atomic_path` gives its temporary files for a target called
    ``name`` (in the same folder) with ``suffix``."""
    return re.compile(rf"\.{re.escape(name)}\.{RANDOM_PART}\.tmp{re.escape(suffix)}")


def _temporary_looking(parent: str) -> list[str]:
    """The names in ``parent`` that could be temporary files (cached, see
    :data:`LISTING_SECONDS`)."""
    now = time.monotonic()
    with _listings_lock:
        got = _listings.get(parent)
    if got is not None and now - got[0] < LISTING_SECONDS:
        return got[1]
    try:
        with os.scandir(parent) as it:
            names = [e.name for e in it if e.name.startswith(".") and ".tmp" in e.name]
    except OSError:
        names = []
    with _listings_lock:
        _listings[parent] = (now, names)
    return names


def _remove_if_abandoned(path: str) -> bool:
    """Removes the regular file ``path`` unless a live writer holds it (its lock)."""
    try:
        if not stat.S_ISREG(os.lstat(path).st_mode):
            return False  # a link, a folder, a pipe: never ours
        if fcntl is None:
            os.unlink(path)  # refused while another process has it open
            return True
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | os.O_NONBLOCK)
    except OSError:
        return False
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            return False  # a live writer's (or no flock here: then nothing is removed)
        st = os.fstat(fd)
        try:
            now = os.lstat(path)
        except OSError:
            return False
        if (now.st_dev, now.st_ino) != (st.st_dev, st.st_ino):
            return False  # replaced meanwhile
        os.unlink(path)
        return True
    except OSError:
        return False
    finally:
        os.close(fd)


def remove_stale_temporaries(parent: str, name: str, suffix: str) -> list[str]:
    """Removes the temporary files that killed writes of ``parent/name`` left (the
    module docstring says which); returns their paths."""
    pattern = temporary_name_pattern(name, suffix)
    removed = []
    for n in _temporary_looking(parent):
        if pattern.fullmatch(n):
            p = os.path.join(parent, n)
            if _remove_if_abandoned(p):
                removed.append(p)
    return removed


def _new_temporary(path: str, parent: str, name: str, suffix: str) -> tuple[int, str]:
    """A new temporary file for ``path``, open and locked (see the module docstring)."""
    for _ in range(CREATE_TRIES):
        try:
            fd, tmp = tempfile.mkstemp(dir=parent, prefix=f".{name}.", suffix=f".tmp{suffix}")
        except OSError as e:
            raise OutputError(f"cannot write {path}: {e.strerror or e}") from e
        if fcntl is None:
            os.close(fd)
            return -1, tmp
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)  # a cleaner took it before this lock and removes it: make another
            continue
        except OSError:
            return fd, tmp  # a file system without flock: written unguarded, never removed
        if os.fstat(fd).st_nlink > 0:
            return fd, tmp
        os.close(fd)  # removed by a cleaner before this lock: make another
    raise OutputError(f"cannot write {path}: its temporary files keep disappearing")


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
    remove_stale_temporaries(parent, name, suffix)
    lock, tmp = _new_temporary(path, parent, name, suffix)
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
    finally:
        if lock >= 0:
            os.close(lock)  # after the rename: the lock guards the file until then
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

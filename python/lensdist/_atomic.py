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

**Which file is written.** The output path itself: a symbolic link there is replaced by
the new file, its target left byte for byte as it was (writing through a link could
overwrite a file anywhere, an input included). Only what cannot be replaced is written in
place: a device, a FIFO or a socket (``/dev/null``, a named pipe), and the links to a
process's open files (``/dev/stdout``, ``/dev/fd/N``, ``/proc/self/fd/N``: their target
is whatever the shell connected, a terminal, a pipe or a file). :func:`refuse_same_file`
is the one check every command that writes makes before it reads anything: an output
that is the same file as an input (``os.path.samefile``: through links, ``./``, absolute
paths) or as another output is refused.
"""

from __future__ import annotations

import os
import re
import stat
import tempfile
import threading
import time
from collections.abc import Iterable, Iterator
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
#: The folders of a process's open files (``/proc/PID/fd``, ``/proc/PID/task/TID/fd``,
#: as ``/proc/self`` and ``/dev/fd`` resolve): a link there names a descriptor, which is
#: written in place, not replaced.
_FD_FOLDER = re.compile(r"/proc/[^/]+(/task/[^/]+)?/fd")
#: Links followed at most when deciding whether a path leads to such a descriptor (the
#: kernel's own limit, MAXSYMLINKS, is 40).
MAX_LINKS = 40

_listings: dict[str, tuple[float, list[str]]] = {}
_listings_lock = threading.Lock()


class OutputError(OSError):
    """An output that cannot be written; the message names the file."""


class SameFileError(OutputError, ValueError):
    """An output that is an input (or another output) of the same command: a ValueError
    too, as the library's other refusals of its arguments."""


def _mode_for(target: str) -> int:
    # mkstemp creates 0600; a result should get the permissions a plain open() would give
    # it (or keep those of the file it replaces; a link replaced is not its target).
    try:
        st = os.lstat(target)
        if not stat.S_ISLNK(st.st_mode):
            return stat.S_IMODE(st.st_mode)
    except FileNotFoundError:
        pass
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def check_output(
    path: str | os.PathLike[str], inputs: Iterable[str | os.PathLike[str] | None] = ()
) -> str:
    """The path the output is written at (``path`` itself: a link there is replaced, see
    the module docstring); an ``OutputError`` now, before any work, if it is a directory,
    its directory does not exist, or it is the same file as one of ``inputs``
    (:func:`refuse_same_file`)."""
    path = os.fspath(path)
    if os.path.isdir(path):
        raise OutputError(f"cannot write {path}: it is a directory")
    parent = os.path.dirname(path) or "."
    if not os.path.isdir(parent):
        raise OutputError(f"cannot write {path}: directory {parent} does not exist")
    refuse_same_file([path], inputs)
    return path


def _identity(path: str) -> tuple[int, int] | None:
    """(device, inode) of the regular file ``path`` leads to; None for none or another
    kind (a terminal is both standard input and output, and no file is lost there)."""
    try:
        st = os.stat(path)
    except (OSError, ValueError):
        return None
    return (st.st_dev, st.st_ino) if stat.S_ISREG(st.st_mode) else None


def _location(path: str) -> str:
    """Where a write of ``path`` lands: its real folder and its own name (the name is not
    resolved: a link there is replaced)."""
    parent, name = os.path.split(os.path.abspath(path))
    return os.path.normcase(os.path.join(os.path.realpath(parent), name))


def refuse_same_file(
    outputs: Iterable[str | os.PathLike[str] | None],
    inputs: Iterable[str | os.PathLike[str] | None] = (),
) -> None:
    """A :class:`SameFileError` naming both paths if an output is the same file as an
    input (``os.path.samefile``'s test: through links, ``./``, absolute paths) or two
    outputs would be written at the same place. ``None`` and "-" (standard input or
    output) are left out; call it before anything is read or written."""
    outs = [os.fspath(o) for o in outputs if o is not None and os.fspath(o) != "-"]
    ins = [os.fspath(i) for i in inputs if i is not None and os.fspath(i) != "-"]
    known: dict[tuple[int, int], str] = {}
    for i in ins:
        key = _identity(i)
        if key is not None:
            known.setdefault(key, i)
    placed: dict[str, str] = {}
    for o in outs:
        key = _identity(o)
        if key is not None and key in known:
            raise SameFileError(
                f"cannot write {o}: it is its own input ({known[key]}, the same file); "
                "give another output"
            )
        where = _location(o)
        if where in placed and not writes_in_place(o):
            raise SameFileError(
                f"cannot write {o}: it is also the output {placed[where]}; give another name"
            )
        placed[where] = o


def _to_descriptor(path: str) -> bool:
    """Whether ``path`` is, or leads by links to, a process's open file (``/dev/stdout``
    → ``/proc/self/fd/1``)."""
    p = os.path.abspath(path)
    for _ in range(MAX_LINKS):
        if _FD_FOLDER.fullmatch(os.path.realpath(os.path.dirname(p))):
            return True
        try:
            link = os.readlink(p)
        except OSError:
            return False  # not a link (any more): an ordinary path
        p = os.path.normpath(os.path.join(os.path.dirname(p), link))
    return False


def writes_in_place(path: str) -> bool:
    """Whether ``path`` is written in place rather than replaced: a device, FIFO or
    socket (``/dev/null``, a named pipe), or a link to a process's open file
    (``/dev/stdout``, whatever it is connected to)."""
    try:
        st = os.stat(path)
    except (OSError, ValueError):
        return False  # nothing there yet (or a dangling link): a new file
    return not stat.S_ISREG(st.st_mode) or _to_descriptor(path)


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
    if writes_in_place(target):
        yield target
        return
    parent, name = os.path.split(os.path.abspath(target))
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
    if writes_in_place(path):
        # Appended, not truncated: /dev/stdout led to a file (``>> log``) is written
        # after what is there, as a shell's own redirection would; for a device or a pipe
        # the two are the same.
        mode = mode.replace("w", "a")
    with atomic_path(path) as tmp:
        try:
            with open(tmp, mode, encoding=encoding, newline=newline) as f:
                yield f
                f.flush()
        except OSError as e:
            raise OutputError(f"cannot write {path}: {e.strerror or e}") from e

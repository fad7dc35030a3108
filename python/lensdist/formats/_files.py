"""Reading a camera file: its bytes (a regular file, at most ``max_file_bytes()``, told
before anything is read), its text, and the one boundary where every failure of a reader
becomes a :class:`FormatError` naming the file — a leaf below the formats' modules, which
read the files beside the one named (COLMAP's image list, Pix4D's sibling, Lensfun's
database) through it, and below ``_io``, which detects a file's format and reads it
(issue #22: the format modules imported ``_io``, which imports them, inside functions).
"""

from __future__ import annotations

import os
import stat
import sys
from pathlib import Path
from xml.etree import ElementTree as ET

import yaml

from .._camera_checks import CameraError
from ..camera import Camera
from ._base import Format, FormatError

#: Camera files are small (Metashape's 94-sensor project: 300 kB; Lensfun's largest
#: database file: 500 kB; a COLMAP cameras.txt of 700k cameras: 32 MB): anything larger
#: is refused before it is read, so that no file (nor /dev/zero) takes more memory than
#: this and the parse of it. ``LENSDIST_MAX_FILE_BYTES`` (read at every read) sets another
#: limit — docs/formats.md, "Limits".
MAX_FILE_BYTES = 64 * 1024 * 1024


#: The environment variable that overrides ``MAX_FILE_BYTES``: a whole number of bytes.
MAX_FILE_BYTES_ENV = "LENSDIST_MAX_FILE_BYTES"


def _text(path: Path) -> str:
    return _decode(_bytes(path))


def _decode(data: bytes) -> str:
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError:
        return data.decode("latin-1")


def max_file_bytes() -> int:
    """The largest camera file read: ``LENSDIST_MAX_FILE_BYTES`` when set, else
    ``MAX_FILE_BYTES``."""
    raw = os.environ.get(MAX_FILE_BYTES_ENV, "").strip()
    if not raw:
        return MAX_FILE_BYTES
    try:
        n = int(raw.replace("_", ""))
    except ValueError:
        n = 0
    if n < 1:
        raise ValueError(
            f"{MAX_FILE_BYTES_ENV}={raw!r}: expected a whole number of bytes, at least 1 "
            f"(the default is {MAX_FILE_BYTES})"
        )
    return n


def _bytes(path: Path) -> bytes:
    """The file's bytes: a regular file of at most :func:`max_file_bytes`, told before
    anything is read (a FIFO, a device or a folder is refused by its kind, never read)."""
    return file_bytes(path, max_file_bytes())


def file_bytes(path: Path, limit: int | None) -> bytes:
    """The bytes of the regular file ``path``, at most ``limit`` of them (``None``: any
    size — a COLMAP model's image list holds every 2-D point and can be far larger than
    a camera file, but it is still never a FIFO or a device, read without end)."""
    unbounded = limit is None
    if limit is None:
        limit = sys.maxsize
    try:
        st = path.stat()
        if stat.S_ISDIR(st.st_mode):
            raise FormatError(path, "is a directory, not a camera file")
        if not stat.S_ISREG(st.st_mode):
            raise FormatError(path, f"is {_kind(st.st_mode)}, not a regular camera file")
        if st.st_size > limit:
            raise FormatError(path, _too_large(st.st_size, limit))
        # Non-blocking, and checked again once open: a path swapped for a FIFO after the
        # stat neither blocks the open nor gets read.
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0))
        with os.fdopen(fd, "rb") as fh:
            mode = os.fstat(fh.fileno()).st_mode
            if not stat.S_ISREG(mode):
                raise FormatError(path, f"is {_kind(mode)}, not a regular camera file")
            # One byte past the limit: a file that grew since the stat is still bounded.
            data = fh.read() if unbounded else fh.read(limit + 1)
    except FormatError:
        raise
    except IsADirectoryError:
        raise FormatError(path, "is a directory, not a camera file") from None
    except OSError as e:
        raise FormatError(path, e.strerror or str(e)) from None
    if len(data) > limit:
        raise FormatError(path, _too_large(len(data), limit, grew=True))
    return data


def _kind(mode: int) -> str:
    for test, what in (
        (stat.S_ISFIFO, "a FIFO (named pipe)"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISSOCK, "a socket"),
    ):
        if test(mode):
            return what
    return "not a regular file"


def _too_large(size: int, limit: int, grew: bool = False) -> str:
    if grew:
        return (
            f"grew past {limit} bytes while being read, more than a camera file's limit "
            f"({MAX_FILE_BYTES_ENV} sets another)"
        )
    return (
        f"{size} bytes is more than a camera file's {limit} bytes ({MAX_FILE_BYTES_ENV} sets "
        "another limit)"
    )


def _run_reader(
    f: Format, text: str, path: Path, size: tuple[int, int] | None
) -> dict[str, Camera]:
    """``f``'s cameras of ``text``: the one boundary where every failure of a reader — a
    camera ``ld.Camera`` refuses, a parser's own exception (PyYAML's ``ReaderError`` on a
    NUL, ``ET.ParseError``, ``UnicodeError``), a ``RecursionError`` from deep nesting, a
    reader's own slip on odd input (``KeyError``, ``TypeError``, ``OverflowError`` …) —
    becomes a :class:`FormatError` naming the file (and the line and field where known)."""
    try:
        if size is not None and f.sized_read is not None:
            return f.sized_read(text, path, size)
        assert f.read is not None
        return f.read(text, path)
    except FormatError:
        raise
    except CameraError as e:
        # The constructor's words after the file's name: "cam.yml: Camera.fx: …".
        raise FormatError(path, e.reason, field=f"Camera.{e.field}") from None
    except RecursionError:
        # Raised deep in a recursive parser; here the stack has unwound.
        raise FormatError(
            path, f"nested too deeply to read as {f.tool} (past Python's recursion limit)"
        ) from None
    except yaml.reader.ReaderError as e:
        # Its position counts in the text the reader gave PyYAML (maybe less a header):
        # the line is where that character first is in the file.
        c = e.character if isinstance(e.character, int) else None
        at = text.find(chr(c)) if c is not None else -1
        raise FormatError(
            path,
            f"not valid YAML: character #x{c or 0:04x} (NUL or another control character) "
            "is not allowed in YAML",
            line=text.count("\n", 0, at) + 1 if at >= 0 else None,
        ) from None
    except (MemoryError, Warning):
        raise  # not the file's fault; a warning turned error by the caller's filter
    except Exception as e:
        # A reader's unexpected failure still names the file.
        raise FormatError(
            path, f"malformed {f.tool} file ({type(e).__name__}: {e})", line=_line(e, text)
        ) from None


def _line(e: Exception, text: str) -> int | None:
    """The 1-based line a parser's exception points at, when it says."""
    mark = getattr(e, "problem_mark", None) or getattr(e, "context_mark", None)
    if mark is not None and isinstance(getattr(mark, "line", None), int):
        return int(mark.line) + 1  # PyYAML's marks count from 0
    if isinstance(e, ET.ParseError) and isinstance(getattr(e, "position", None), tuple):
        return int(e.position[0])
    lineno = getattr(e, "lineno", None)  # json.JSONDecodeError
    return lineno if isinstance(lineno, int) and lineno > 0 else None


def read_file(f: Format, path: Path, size: tuple[int, int] | None = None) -> dict[str, Camera]:
    """Every camera of ``path`` read as format ``f`` (no detection): its bytes, its text
    (one character per byte for a binary format), the reader's boundary and the refusal
    of a file with no camera — what ``ld.read_all`` does once it knows the format."""
    data = file_bytes(path, max_file_bytes())
    text = data.decode("latin-1") if f.binary else _decode(data)
    # The reader has the text: the bytes (up to the 64 MiB a file may hold) go now, not
    # after it has made its cameras.
    del data
    cams = _run_reader(f, text, path, size)
    if not cams:
        raise FormatError(path, f"no camera in this {f.tool} file")
    return cams

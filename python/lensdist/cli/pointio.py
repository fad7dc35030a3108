"""Reading and writing point files for the CLI: CSV, .npy and JSON, with errors that name
the file and line."""

from __future__ import annotations

import csv
import io
import json
import os
import stat
import sys
from pathlib import Path
from typing import IO, Any, TextIO

import numpy as np

from .._atomic import OutputError, atomic_write
from ..model.info import PointInfo, Status

FORMATS = ("csv", "npy", "json")

#: CSV column pairs recognised as the point coordinates, in order of preference.
COORD_NAMES = (("x", "y"), ("u", "v"))


class PointFileError(ValueError):
    """A point file that cannot be read; the message names the file and line."""


def _is_number(field: str) -> bool:
    try:
        float(field)
    except ValueError:
        return False
    return True


def _split_rows(text: str, name: str) -> list[tuple[int, list[str]]]:
    """(line number, fields) of each line that carries data. Blank lines and ``#``
    comments carry none. Fields are split on commas if the first data line has one, else
    on tabs, else on runs of spaces."""
    lines = [
        (lineno, line)
        for lineno, line in enumerate(text.splitlines(), start=1)
        if line.strip() and not line.lstrip().startswith("#")
    ]
    if not lines:
        return []
    first = lines[0][1]
    delimiter = "," if "," in first else "\t" if "\t" in first else None
    if delimiter is None:
        return [(lineno, line.split()) for lineno, line in lines]
    # One string per line, so the reader's line count indexes ``lines``.
    reader = csv.reader((line for _, line in lines), delimiter=delimiter)
    rows = []
    try:
        for lineno, row in zip((n for n, _ in lines), reader, strict=False):
            rows.append((lineno, row))
    except csv.Error as e:
        lineno = lines[min(reader.line_num, len(lines)) - 1][0]
        raise PointFileError(f"{name}:{lineno}: {e}") from None
    return rows


def _parse_csv(text: str, name: str) -> np.ndarray:
    rows = _split_rows(text.removeprefix("\ufeff"), name)
    cols = (0, 1)
    # A header has no number in it: a first row with one is data, and a typo in it (2.O)
    # is an error on line 1, not a header silently dropped.
    if rows and not any(_is_number(c) for c in rows[0][1]):
        head = [c.strip().lower() for c in rows[0][1]]
        rows = rows[1:]
        for a, b in COORD_NAMES:
            if a in head and b in head:
                cols = (head.index(a), head.index(b))
                break
    pts = []
    for lineno, row in rows:
        if len(row) <= max(cols):
            raise PointFileError(f"{name}:{lineno}: expected at least {max(cols) + 1} columns")
        try:
            pts.append((float(row[cols[0]]), float(row[cols[1]])))
        except ValueError:
            raise PointFileError(
                f"{name}:{lineno}: not a number in {row[cols[0]]!r}, {row[cols[1]]!r}"
            ) from None
    # No rows is zero points, as an empty (0, 2) .npy is: the output is the header alone
    # (and "0 of 0 points" on stderr), as the API maps an empty array to an empty one.
    return np.array(pts, np.float64).reshape(-1, 2)


def _npy_points(arr: np.ndarray, path: str) -> np.ndarray:
    """The (N, 2) float64 points of a loaded .npy. Integers and other floats are converted
    when float64 holds their values exactly (widening loses nothing, unlike the narrowing
    the API refuses to do silently); a dtype that is not a real number (complex, bool,
    strings, objects, dates) is refused, as the API refuses it."""
    names = arr.dtype.names or ()
    for a, b in COORD_NAMES:
        if a in names and b in names:
            arr = np.column_stack([arr[a], arr[b]])
            break
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise PointFileError(f"{path}: expected an array of shape (N, 2), got {arr.shape}")
    if arr.dtype.kind not in "iuf":
        raise PointFileError(
            f"{path}: expected real numbers (float64, or integers or floats float64 holds "
            f"exactly), got {arr.dtype}"
        )
    out = np.ascontiguousarray(arr, dtype=np.float64)
    if arr.dtype != np.float64:
        with np.errstate(invalid="ignore"):
            exact = np.array_equal(out.astype(arr.dtype), arr, equal_nan=arr.dtype.kind == "f")
        if not exact:
            raise PointFileError(
                f"{path}: {arr.dtype} values that float64 cannot hold exactly; "
                "convert them to float64 first"
            )
    return out


#: The first bytes of every NumPy .npy file: points are read as .npy by these, whatever the
#: name (a pipe, ``/dev/fd/63`` from ``<(…)`` or ``-`` has no ending to go by).
NPY_MAGIC = b"\x93NUMPY"


def _read_stdin() -> bytes:
    if sys.stdin is None:
        raise PointFileError("<stdin>: standard input is closed")
    try:
        buffer = getattr(sys.stdin, "buffer", None)
        if buffer is None:  # a text stream put in its place (io.StringIO)
            return sys.stdin.read().encode("utf-8")
        return bytes(buffer.read())
    except OSError as e:
        raise PointFileError(f"<stdin>: cannot read standard input: {e.strerror or e}") from None


def _is_devnull(st: os.stat_result) -> bool:
    try:
        null = os.stat(os.devnull)
    except OSError:
        return False
    return stat.S_ISCHR(st.st_mode) and st.st_rdev == null.st_rdev


def _read_path(path: str) -> bytes:
    """The whole of ``path``, read once: a regular file, or a pipe, socket or terminal
    (``/dev/stdin``, ``<(…)``), which cannot be read twice or sized before reading, or
    ``/dev/null`` (zero points). Other devices are refused: ``/dev/zero`` would be read
    until memory runs out."""
    try:
        with open(path, "rb") as f:
            st = os.fstat(f.fileno())
            mode = st.st_mode
            stream = stat.S_ISREG(mode) or stat.S_ISFIFO(mode) or stat.S_ISSOCK(mode)
            if not (stream or f.isatty() or _is_devnull(st)):
                raise PointFileError(
                    f"{path}: not a regular file or a pipe (a device): expected a point file"
                )
            return f.read()
    except IsADirectoryError:
        raise PointFileError(f"{path}: is a directory") from None
    except FileNotFoundError:
        raise PointFileError(f"{path}: no such file") from None
    except OSError as e:
        raise PointFileError(f"{path}: cannot read: {e.strerror or e}") from None


def read_points(path: str) -> np.ndarray:
    """An ``(N, 2)`` float64 array from a CSV file or a .npy file, at a path, a pipe
    (``/dev/stdin``, ``<(…)``) or ``-`` (standard input). The input is read once into
    memory, so that a stream works as a file does; a .npy is told by its first bytes
    (:data:`NPY_MAGIC`) or its ending. No data rows is zero points, not an error."""
    name = "<stdin>" if path == "-" else path
    data = _read_stdin() if path == "-" else _read_path(path)
    if data.startswith(NPY_MAGIC) or (path != "-" and Path(path).suffix.lower() == ".npy"):
        try:
            arr = np.load(io.BytesIO(data), allow_pickle=False)
        except (ValueError, EOFError) as e:
            raise PointFileError(f"{name}: not a NumPy .npy file: {e}") from None
        if not isinstance(arr, np.ndarray):
            raise PointFileError(f"{name}: not a NumPy .npy file")
        return _npy_points(arr, name)
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise PointFileError(f"{name}: not UTF-8 text (CSV)") from None
    return _parse_csv(text, name)


def output_format(path: str | None, fmt: str | None) -> str:
    if fmt:
        return fmt
    if path and path != "-":
        ext = Path(path).suffix.lower().lstrip(".")
        if ext in FORMATS:
            return ext
    return "csv"


def _stdout() -> TextIO:
    if sys.stdout is None:
        raise OutputError("cannot write the result: standard output is closed")
    return sys.stdout


def _records(pts: np.ndarray, info: PointInfo) -> np.ndarray:
    rec = np.zeros(
        len(pts),
        dtype=[
            ("x", "f8"),
            ("y", "f8"),
            ("status", "u1"),
            ("converged", "?"),
            ("iterations", "u4"),
            ("residual", "f8"),
        ],
    )
    rec["x"], rec["y"] = pts[:, 0], pts[:, 1]
    rec["status"], rec["converged"] = info.status, info.converged
    rec["iterations"], rec["residual"] = info.iterations, info.residual
    return rec


def _json_text(pts: np.ndarray, info: PointInfo, meta: dict[str, Any]) -> str:
    doc = {
        **meta,
        "summary": {
            "points": len(pts),
            "converged": int(info.converged.sum()),
            "non_finite": info.n_non_finite,
            "outside_domain": info.n_outside_domain,
            "not_converged": info.n_not_converged,
        },
        "status_codes": {s.name.lower(): int(s) for s in Status},
        "points": [[_num(a), _num(b)] for a, b in pts],
        "status": info.status.astype(int).tolist(),
        "converged": info.converged.tolist(),
        "iterations": info.iterations.astype(int).tolist(),
        "residual": [_num(r) for r in info.residual],
    }
    return json.dumps(doc, indent=1) + "\n"


def _csv_row(a: float, b: float, s: int, c: bool, it: int, r: float) -> list[object]:
    return [repr(float(a)), repr(float(b)), int(s), int(c), int(it), repr(float(r))]


def _write_csv(f: IO[str], pts: np.ndarray, info: PointInfo, columns: tuple[str, str]) -> None:
    w = csv.writer(f, lineterminator="\n")
    w.writerow([*columns, "status", "converged", "iterations", "residual"])
    for row in zip(
        pts[:, 0],
        pts[:, 1],
        info.status,
        info.converged,
        info.iterations,
        info.residual,
        strict=True,
    ):
        w.writerow(_csv_row(*row))


def write_points(
    path: str | None,
    fmt: str,
    pts: np.ndarray,
    info: PointInfo,
    meta: dict[str, Any],
    columns: tuple[str, str] = ("x", "y"),
) -> None:
    """Writes points with their per-point flags (status, converged, iterations, residual),
    to ``path`` atomically or to stdout (``None`` or ``-``). ``columns`` heads the CSV's
    coordinates: ``u, v`` for pixels, ``x, y`` for normalized coordinates."""
    to_stdout = not path or path == "-"
    if fmt == "npy":
        if to_stdout:
            raise PointFileError("--format npy needs an output file (-o FILE.npy)")
        assert path is not None
        # Through a file object: np.save appends .npy to a name that lacks it.
        with atomic_write(path, "wb") as fb:
            np.save(fb, _records(pts, info))
        return
    if to_stdout:
        out = _stdout()
        if fmt == "json":
            out.write(_json_text(pts, info, meta))
        else:
            _write_csv(out, pts, info, columns)
        return
    assert path is not None
    with atomic_write(path, "w", newline="") as f:
        if fmt == "json":
            f.write(_json_text(pts, info, meta))
        else:
            _write_csv(f, pts, info, columns)


def _num(v: float) -> float | None:
    """JSON has no NaN: a point without a result is null."""
    v = float(v)
    return v if np.isfinite(v) else None

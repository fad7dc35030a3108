"""Reading and writing point files for the CLI: CSV, .npy and JSON, with errors that name
the file and line."""

from __future__ import annotations

import csv
import io
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from .info import PointInfo, Status

FORMATS = ("csv", "npy", "json")

#: CSV column pairs recognised as the point coordinates, in order of preference.
COORD_NAMES = (("x", "y"), ("u", "v"))


class PointFileError(ValueError):
    """A point file that cannot be read; the message names the file and line."""


def _parse_csv(text: str, name: str) -> np.ndarray:
    # Keep each row's line number; blank rows and '#' comments carry no points.
    rows = [
        (lineno, row)
        for lineno, row in enumerate(csv.reader(io.StringIO(text)), start=1)
        if row and any(c.strip() for c in row) and not row[0].lstrip().startswith("#")
    ]
    cols = (0, 1)
    if rows:
        head = [c.strip().lower() for c in rows[0][1]]
        try:
            [float(c) for c in head[:2]]
        except ValueError:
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
    if not pts:
        raise PointFileError(f"{name}: no points")
    return np.array(pts, np.float64)


def read_points(path: str) -> np.ndarray:
    """An ``(N, 2)`` float64 array from a CSV file, a .npy file or ``-`` (CSV on stdin)."""
    if path == "-":
        return _parse_csv(sys.stdin.read(), "<stdin>")
    p = Path(path)
    if not p.is_file():
        raise PointFileError(f"{path}: no such file")
    if p.suffix.lower() == ".npy":
        try:
            arr = np.load(p, allow_pickle=False)
        except ValueError as e:
            raise PointFileError(f"{path}: not a NumPy .npy file: {e}") from None
        if arr.dtype.names and {"x", "y"} <= set(arr.dtype.names):
            arr = np.column_stack([arr["x"], arr["y"]])
        if arr.ndim != 2 or arr.shape[1] != 2:
            raise PointFileError(f"{path}: expected an array of shape (N, 2), got {arr.shape}")
        return np.ascontiguousarray(arr, dtype=np.float64)
    try:
        text = p.read_text()
    except UnicodeDecodeError:
        raise PointFileError(f"{path}: not a text (CSV) file") from None
    return _parse_csv(text, path)


def output_format(path: str | None, fmt: str | None) -> str:
    if fmt:
        return fmt
    if path and path != "-":
        ext = Path(path).suffix.lower().lstrip(".")
        if ext in FORMATS:
            return ext
    return "csv"


def write_points(
    path: str | None, fmt: str, pts: np.ndarray, info: PointInfo, meta: dict[str, Any]
) -> None:
    """Writes points with their per-point flags (status, converged, iterations, residual)."""
    status = info.status.astype(int)
    if fmt == "npy":
        if not path or path == "-":
            raise PointFileError("--format npy needs an output file (-o FILE.npy)")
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
        np.save(path, rec)
        return
    if fmt == "json":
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
            "status": status.tolist(),
            "iterations": info.iterations.astype(int).tolist(),
            "residual": [_num(r) for r in info.residual],
        }
        text = json.dumps(doc, indent=1) + "\n"
    else:
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(["x", "y", "status", "converged", "iterations", "residual"])
        for (a, b), s, c, it, r in zip(
            pts, status, info.converged, info.iterations, info.residual, strict=True
        ):
            w.writerow([repr(float(a)), repr(float(b)), s, int(c), int(it), repr(float(r))])
        text = buf.getvalue()
    if not path or path == "-":
        sys.stdout.write(text)
    else:
        Path(path).write_text(text)


def _num(v: float) -> float | None:
    """JSON has no NaN: a point without a result is null."""
    v = float(v)
    return v if np.isfinite(v) else None

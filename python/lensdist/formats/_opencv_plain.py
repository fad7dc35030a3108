"""OpenCV FileStorage YAML as ``cv::FileStorage`` writes it, read without a YAML parser: the
fast path of ``opencv.load_yaml`` for large files (issue #21: a 60 MB file of 202,471
indexed cameras took 50 s and 3.7 GB through libyaml's events, ~20 events a camera).

A text is read here only when it is *plain*: after OpenCV's ``%YAML:1.0`` header (blanked
by the caller) and an optional ``---``, nothing but top-level entries, each starting at the
first column of its line, and blank or comment lines between them. An entry is

* ``key: !!opencv-matrix`` followed by its ``rows``, ``cols``, ``dt`` and ``data: [ … ]``
  lines, equally indented, the data decimal numbers separated by commas (over as many
  lines as OpenCV wraps them), or
* ``key: value`` with a plain scalar — a decimal number or a word of letters, digits and
  ``_ . - /`` starting with a letter or ``_`` — or a double-quoted string without escapes,

the key a plain name. For such a text YAML's own reading is plain: every scalar is its
text, a repeated key's last value wins in its first place, and there is no nesting but a
matrix's. Anything else (flow or block collections, tags other than the matrix's, anchors,
quotes with escapes, comments after a value, tabs, a second document) is :data:`None`, and
the caller parses the text with libyaml, which reads it or names its error.

The tree is the caller's (``Map`` / ``Seq`` / ``Str`` with their lines), with one
difference: a matrix's data are floats, already checked as decimal numbers (each a
``Str`` with its line took 200 bytes and 1 µs to read again), where the parser's tree holds
their text; a value parsed from either is the same float. ``tests/test_opencv_plain.py``
reads fixtures and mutated texts both ways and compares the trees and the cameras.
"""

from __future__ import annotations

import functools
import itertools
import re
from collections.abc import Callable
from math import isfinite
from operator import itemgetter
from typing import Any

import numpy as np

from .._camera_checks import _terms, frames_pass
from ..camera import Camera, _made_like
from ..model.brown import OPENCV_LENGTHS, Brown, _browns_like
from ._base import FormatError
from ._fields import DECIMAL

#: A number's syntax: the one every FileStorage value is read with (``_fields.DECIMAL``).
_NUMBER = DECIMAL.pattern
_ENTRY = re.compile(
    r"""
    (?P<key>[A-Za-z_][A-Za-z0-9_]*):[ ]+
    (?:
        !!opencv-matrix[ ]*\n
        (?P<ind>[ ]+)rows:[ ]+(?P<rows>\d+)[ ]*\n
        (?P=ind)cols:[ ]+(?P<cols>\d+)[ ]*\n
        (?P=ind)dt:[ ]+(?P<dt>[a-z])[ ]*\n
        (?P=ind)data:[ ]+\[(?P<data>[-+0-9.eE, \n]*)\]
    |
        "(?P<quoted>[^"\\\n]*)"
    |
        (?P<plain>"""
    + _NUMBER
    + r"""|[A-Za-z_][A-Za-z0-9_./-]*)
    )
    [ ]*(?:\n|\Z)
    """,
    re.X,
)
#: Blank and comment lines (a comment only at the first column: YAML's rule that a "#"
#: after a value starts a comment only after a space is the parser's to apply).
_SKIP = re.compile(r"(?:[ ]*\n|#[^\n]*(?:\n|\Z))*")
#: A matrix's data: numbers separated by commas, blanks and line breaks around them (an
#: empty matrix has none).
_DATA = re.compile(rf"[ \n]*(?:{_NUMBER}[ \n]*(?:,[ \n]*{_NUMBER}[ \n]*)*)?")
_START = re.compile(r"(?:[ ]*\n|#[^\n]*\n)*---[ ]*\n")


#: One top-level entry: ("matrix", key, line, rows, cols, dt, data) with the data as
#: floats, or ("scalar", key, line, text).
Entry = tuple[Any, ...]


def entries(text: str) -> list[Entry] | None:
    """The top-level entries of a plain text (see the module's docstring), in order;
    ``None`` for any other text."""
    if "\t" in text or "\r" in text:
        return None
    pos = 0
    line = 1
    start = _START.match(text)
    if start is not None:
        pos = start.end()
        line += text.count("\n", 0, pos)
    out: list[Entry] = []
    match, skip, data_ok = _ENTRY.match, _SKIP.match, _DATA.fullmatch
    count = text.count
    end = len(text)
    while True:
        s = skip(text, pos)
        assert s is not None  # (it matches the empty string)
        if s.end() > pos:
            line += count("\n", pos, s.end())
            pos = s.end()
        if pos >= end:
            break
        m = match(text, pos)
        if m is None:
            return None
        key, rows, cols, dt, data, quoted, plain = m.group(
            "key", "rows", "cols", "dt", "data", "quoted", "plain"
        )
        if rows is not None:
            if not data_ok(data):
                return None
            values = list(map(float, data.split(","))) if data.strip() else []
            # 1e400 is a decimal number and inf: the parser's tree words its error.
            if not all(map(isfinite, values)):
                return None
            out.append(("matrix", key, line, rows, cols, dt, values))
        else:
            out.append(("scalar", key, line, plain if quoted is None else quoted))
        line += count("\n", pos, m.end())
        pos = m.end()
    return out or None  # no entry: the parser says what the file is


def tree(
    items: list[Entry],
    new_map: Callable[[], Any],
    new_seq: Callable[[], Any],
    new_str: Callable[[str, int | None], Any],
) -> Any:
    """The document of :func:`entries`, built with the caller's node types."""
    root = new_map()
    root.tag = "map"  # YAML's untagged mapping, as the parser's tree names it
    root.line = items[0][2]
    for e in items:
        key, line = e[1], e[2]
        root[key] = (
            _matrix(e, new_map, new_seq, new_str) if e[0] == "matrix" else new_str(e[3], line)
        )
        root.key_lines[key] = line
    return root


def _matrix(
    e: Entry,
    new_map: Callable[[], Any],
    new_seq: Callable[[], Any],
    new_str: Callable[[str, int | None], Any],
) -> Any:
    _, _, line, rows, cols, dt, values = e
    mat = new_map()
    mat.line = line
    mat.tag = "opencv-matrix"
    for k, v, at in (("rows", rows, line + 1), ("cols", cols, line + 2), ("dt", dt, line + 3)):
        mat[k] = new_str(v, at)
        mat.key_lines[k] = at
    seq = new_seq()
    seq.line = line + 4
    seq.extend(values)
    mat["data"] = seq
    mat.key_lines["data"] = line + 4
    return mat


# --- indexed cameras, in arrays ---------------------------------------------------------

_INDEXED_KEY = re.compile(r"(?:([MK])|(D)|image_(width|height))(\d+)")
_SIZE_TEXT = re.compile(r"\d{1,7}")


@functools.cache
def _opencv_columns(n: int) -> tuple[tuple[int, ...], ...]:
    """Brown's groups (k, d, p, s, tilt) as columns of OpenCV's distortion vector of ``n``
    values: ``Brown.from_opencv`` itself, taking apart the vector 0, 1, …, n − 1 (the
    order of the groups is the core's, k, d, p, s, tilt)."""
    b = Brown.from_opencv([float(i) for i in range(n)])
    return tuple(tuple(int(v) for v in g) for g in (b.k, b.denominator, b.p, b.s, b.tilt))


#: make(items, key, n): the reader's own camera of matrix ``key`` (index ``n``) from a tree
#: of ``items``, the entries of that camera alone.
MakeCamera = Callable[[list[Entry], str, str], Camera]


def indexed_cameras(items: list[Entry], make: MakeCamera) -> dict[str, Camera] | None:
    """The cameras of a file of indexed cameras only — ``K1``/``M1`` (3×3, double), an
    optional ``D1`` (double, 4, 5, 8, 12 or 14 values), ``image_width1`` and
    ``image_height1``, for each index, and no other key — made in arrays: each layout's first
    camera and any the array checks do not pass by ``make`` (the reader's own code on a tree
    of that camera's entries, which for such a file are all the reader looks at), the
    others like it. ``None`` for any other file, or when ``make`` refuses a camera: the
    reader then reads the whole tree and names its first fault."""
    matrices: dict[str, Entry] = {}
    sizes: dict[str, dict[str, Entry]] = {}
    order: list[tuple[str, str]] = []
    for e in items:
        m = _INDEXED_KEY.fullmatch(e[1])
        if m is None:
            return None  # another key: a style, a size for all, a model name, an extra
        mk, _, wh, n = m.groups()
        if e[1] in matrices or wh in sizes.get(n, {}):
            return None  # a key given twice
        if wh is not None:
            if e[0] != "scalar" or not _SIZE_TEXT.fullmatch(e[3]):
                return None
            sizes.setdefault(n, {})[wh] = e
            continue
        if e[0] != "matrix" or e[5] != "d":
            return None
        matrices[e[1]] = e
        if mk is not None:
            order.append((e[1], n))
    if any(len(s) != 2 for s in sizes.values()):
        return None  # a width without its height
    if len({n for _, n in order}) != len(order) or not order:
        return None  # K1 and M1 both: two cameras of one index
    indices = {n for _, n in order}
    cameras = {k for k, _ in order}
    if any(k not in cameras and k[1:] not in indices for k in matrices) or set(sizes) != indices:
        return None  # a D without its K, a size without its camera, a camera without size
    # Per camera: K's values, D's (or none), size.
    rows: list[tuple[str, str, list[float], list[float] | None, tuple[int, int]]] = []
    for key, n in order:
        k = matrices[key]
        if int(k[3]) * int(k[4]) != len(k[6]) or len(k[6]) != 9:
            return None
        dm = matrices.get("D" + n)
        if dm is not None and int(dm[3]) * int(dm[4]) != len(dm[6]):
            return None
        size = (int(sizes[n]["width"][3]), int(sizes[n]["height"][3]))
        rows.append((key, n, k[6], None if dm is None else dm[6], size))

    def made(i: int) -> Camera:
        key, n = rows[i][0], rows[i][1]
        own = [matrices[key], *([matrices["D" + n]] if "D" + n in matrices else [])]
        return make(own + list(sizes[n].values()), key, n)

    try:
        return dict(zip((r[0] for r in rows), _cameras(rows, made), strict=True))
    except (ValueError, FormatError):
        return None


def _cameras(
    rows: list[tuple[str, str, list[float], list[float] | None, tuple[int, int]]],
    made: Callable[[int], Camera],
) -> list[Camera]:
    out: list[Camera | None] = [None] * len(rows)
    layouts: dict[int, list[int]] = {}
    for i, r in enumerate(rows):
        d = r[3]
        k = r[2]
        # A K that is not [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] (skew, or a fault the
        # reader words) is the reader's to make.
        plain_k = k[1] == 0.0 and k[3] == 0.0 and k[6] == 0.0 and k[7] == 0.0 and k[8] == 1.0
        n = -1 if d is None else len(d)
        if not plain_k or (d is not None and n not in OPENCV_LENGTHS):
            out[i] = made(i)
        else:
            layouts.setdefault(n, []).append(i)
    for n, idx in layouts.items():
        proto = made(idx[0])
        out[idx[0]] = proto
        rest = idx[1:]
        if not rest:
            continue
        m = proto.model
        K = np.array([rows[i][2] for i in rest])
        w = np.array([rows[i][4][0] for i in rest])
        h = np.array([rows[i][4][1] for i in rest])
        if m is None:
            terms, params, cols = None, np.empty((len(rest), 0)), None
        else:
            if not isinstance(m, Brown):
                raise ValueError("not a Brown model")
            cols = _opencv_columns(n)
            D = np.array([rows[i][3] for i in rest])
            params = D[:, [c for g in cols for c in g]]
            top, by_power = _terms(m)
            terms = top, tuple(p for p, _ in by_power)
        ok = frames_pass((w, h), K[:, 0], K[:, 4], K[:, 2], K[:, 5], terms, params)
        good = [i for i, passed in zip(rest, ok.tolist(), strict=True) if passed]
        for i, passed in zip(rest, ok.tolist(), strict=True):
            if not passed:
                out[i] = made(i)
        if cols is None:
            models: Any = itertools.repeat(None)
        else:
            assert isinstance(m, Brown)
            ds = [rows[i][3] or [] for i in good]  # (every one has a D: its layout's)
            models = _browns_like(m, zip(*(_groups(ds, c) for c in cols), strict=True))
        source = proto.source
        cams = _made_like(
            proto,
            (
                (
                    rows[i][4],
                    rows[i][2][0],
                    rows[i][2][4],
                    rows[i][2][2],
                    rows[i][2][5],
                    mi,
                    rows[i][0],
                    source,
                )
                for i, mi in zip(good, models, strict=False)
            ),
        )
        for i, c in zip(good, cams, strict=True):
            out[i] = c
    return out  # type: ignore[return-value]


def _groups(ds: list[list[float]], cols: tuple[int, ...]) -> Any:
    if not cols:
        return itertools.repeat((), len(ds))
    if len(cols) == 1:
        return ((d[cols[0]],) for d in ds)
    return map(itemgetter(*cols), ds)

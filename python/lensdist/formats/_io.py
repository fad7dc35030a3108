"""``ld.read``, ``ld.read_all``, ``ld.write``, ``ld.formats`` and ``ld.convert``: the
format table put to use."""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .._atomic import atomic_write
from .._camera_checks import (
    MAX_PRINCIPAL_OFFSET_PX,
    MAX_SIZE_PX,
    MAX_TERM,
)
from ..camera import Camera, Fidelity, fidelity
from ..fitting.minimax import check_criterion
from . import get, table
from ._base import Format, FormatError, NotRepresentable
from ._extras import dropped_fields
from ._files import (  # the file guards, here before issue #22 (and re-exported)
    MAX_FILE_BYTES,
    MAX_FILE_BYTES_ENV,
    _bytes,
    _decode,
    _run_reader,
    _text,
)
from ._files import file_bytes as file_bytes
from ._files import max_file_bytes as max_file_bytes
from ._files import read_file as read_file
from ._represent import FITTED, fit_criterion, shared_fits

#: How much of a file detection looks at.
SNIFF_BYTES = 65_536

#: docs/formats.md's last section (``python -m lensdist.formats.docs`` appends it), made
#: from the bounds themselves so that the page cannot drift from them.
LIMITS_DOC = f"""## Limits

What no file and no camera may be, so that reading never hangs or takes the machine and
never hands on a camera that no model can be evaluated on. `ld.Camera(...)`, every reader,
`ld.convert` and every command refuse the same cameras with the same words: the constructor
raises `ValueError` ("Camera.FIELD: …"), a reader a `FormatError` (a `ValueError`) that
names the file, the line where it is known and the field, and `lensdist info` exits 2 with
that one line. The bounds are named constants of `lensdist/_camera_checks.py` and
`lensdist/formats/_io.py`.

**Files.** Only a regular file is read: a folder, a FIFO, a device (`/dev/zero`) or a
socket is refused by its kind before it is opened (opening a FIFO waits for a writer;
reading `/dev/zero` never ends). A file larger than {MAX_FILE_BYTES:,} bytes (64 MiB) is
refused before it is read, and no more than that plus one byte is ever read, so a file that
grows meanwhile is refused too: camera files are small (Metashape's 94-sensor project is
300 kB, Lensfun's largest database file 500 kB, a COLMAP `cameras.txt` of 700,000 cameras
32 MB), and the limit bounds the memory any file can take. To read a larger file, set the
environment variable `{MAX_FILE_BYTES_ENV}` to a whole number of bytes (it is read at every
read), e.g. `{MAX_FILE_BYTES_ENV}=268435456 lensdist info cameras.txt`; a value that is not
a positive whole number is an error naming the variable. The files a reader reads beside
the one named (Pix4D's image list, a Lensfun search's database files) are held to the same
rules; a COLMAP model's `images.txt`/`images.bin` must be a regular file too but has no
size limit: it holds every 2-D point of the model, far more than its cameras. Camera files
are read from files only, not from standard input or a pipe (`<(…)`): each is a FIFO.

**Parsers.** Every failure inside a reader is a `FormatError` naming the file: a parser's
own exception (PyYAML's on a NUL or another control character, with the line it is on;
XML's and JSON's, with their line), nesting past Python's recursion limit (1,000 levels of
YAML flow or block collections, or of JSON) as "nested too deeply", and any slip of a
reader on odd input (a `KeyError`, `TypeError`, `OverflowError` …) as "malformed … file".
YAML nested more than 64 levels deep is no camera file; `[`/`{{` nested past 1,000 levels
are refused before a YAML parser sees them, as libyaml's time grows with the square of the
depth (200,000 levels, 400 kB, took 168 s).

**Cameras.** R is the distance of the frame's farthest outer corner (pixel edges, −0.5 …
W − 0.5) from the centre of distortion, in the model's units (`Camera.units`); a parameter
in L⁻ⁿ (docs/models.md gives each parameter's unit) has the term |k|·Rⁿ there, a
dimensionless one (an angle, Kannala–Brandt's kᵢ) the term |k|.

* `size`: whole pixels, 1 … {MAX_SIZE_PX:,} (2²⁰) a side — over 70 times the width of
  a 150 MP medium-format back, and it keeps W·H below 2⁴⁰, so pixel counts and grids of
  any frame are exact in float64. 1e20 × 480, 2⁶³ × 2⁶³ or a width written as a 309-digit
  integer are refused.
* `fx`, `fy`, `cx`, `cy`, `skew`: finite; `fx`, `fy` > 0 — a focal length ≤ 0 collapses
  or mirrors the image. A tool whose axis points the other way (PhotoModeler's y up) is
  mapped by its reader, so no camera here needs a negative one.
* The principal point: within {MAX_PRINCIPAL_OFFSET_PX:,.0f} px (2³⁰) of the frame's centre.
  A tile of a large sensor or a shifted lens puts it outside the frame, but past 2³⁰ px
  u − cx rounds pixel coordinates by more than 2.4e-7 px (cx = ±1e308 is refused).
* R: its square a finite, normal float (1.5e-154 ≤ R ≤ 1.3e154) — every model and every
  conversion computes r². fx = fy = 1e308 on a 4000 px frame puts the corner at 2.5e-305
  (r² underflows to 0), fx = 1e-300 at 2e303 (r² overflows), fy = 5e-324 at infinity.
* Rᵐ, for the highest power m of the radius the model takes: a finite, normal float (a
  degree-40 polynomial in pixels, 2²⁹ px off centre, computes x⁴⁰ = inf over its frame).
* Each term: at most {str(MAX_TERM).replace("e+", "e")}. Real lenses' terms there are of
  order 1 (at most 2.3 over the 303 cameras of tests/data); past the bound the model's
  value, its derivatives and their products near the corner (the inverse's residual norms
  and Jacobian determinants) come near overflow. k1 = 1e300 on a normalized frame is
  refused.

The check is float arithmetic on the frame's four corners and the model's parameters (no
evaluation of the model): a few µs a camera.
"""


@dataclass(frozen=True)
class FormatInfo:
    """A row of ``ld.formats()``."""

    name: str
    tool: str
    extensions: tuple[str, ...]
    read: bool
    write: bool
    multi: bool
    summary: str


def formats() -> list[FormatInfo]:
    """What can be read and written, one row per format."""
    return [
        FormatInfo(f.name, f.tool, f.extensions, f.readable, f.writable, f.multi, f.summary)
        for f in table().values()
    ]


def detect(path: str | Path, text: str | None = None) -> Format:
    """The format of ``path``: the one whose detector accepts its content (extensions
    alone are ambiguous: .yml is OpenCV, ROS or Kalibr; .xml OpenCV, Metashape or Lensfun);
    where several do, the first whose reader reads it. Where none does, the error says
    whether naming a format would help (a reader that takes the file) or not."""
    p = Path(path)
    full = _text(p) if text is None else text
    head = full[:SNIFF_BYTES]
    hits = [f for f in table().values() if f.readable and f.detect(head, p)]
    if len(hits) > 1 and not any(f.binary for f in hits):
        # Several claim it: a SLAM settings file is OpenCV FileStorage YAML whose extrinsics
        # are opencv-matrix entries. The first whose reader reads it is the file's format;
        # if none does, the last's reader says what is wrong — the table lists the generic
        # formats (OpenCV FileStorage) before the tools' files built on them.
        reads = set(_formats_that_read(full, p, hits))
        return next((f for f in hits if f.name in reads), hits[-1])
    if hits:
        return hits[0]
    readers = _formats_that_read(full, p)
    if readers:
        # Naming the format helps only here: a reader takes what no detector claimed.
        names = ", ".join(repr(n) for n in readers)
        raise FormatError(
            p,
            f"not recognised as any format's file, but {names} reads it: name it with format=",
        )
    raise FormatError(
        p,
        f"not a camera file lensdist knows: no format reads it (the formats are {sorted(table())})",
    )


def _formats_that_read(text: str, path: Path, among: list[Format] | None = None) -> list[str]:
    """The text formats (of ``among``; default all) whose reader returns a camera from
    ``text``: the only case in which telling the user to name a format is true."""
    out = []
    for f in table().values() if among is None else among:
        if f.read is None or f.binary:
            continue  # the binary formats are told by their file names
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # a trial read: its notes are not the user's
                cams = _run_reader(f, text, path, None)
        except FormatError:
            # What the reader boundary turns every failure into: a trial read only decides
            # a message, so any failure means "this reader does not take it".
            continue
        if cams:
            out.append(f.name)
    return out


def read_all(
    path: str | Path, format: str | None = None, *, image_size: Any = None
) -> dict[str, Camera]:
    """Every camera of the file, by name. ``image_size`` = (W, H) pixels is for files that
    do not state it (PhotoModeler's report); formats that do ignore it."""
    return read_all_as(path, format, image_size=image_size)[1]


def read_all_as(
    path: str | Path, format: str | None = None, *, image_size: Any = None
) -> tuple[Format, dict[str, Camera]]:
    """:func:`read_all` and the format it read (detected when ``format`` is None), from
    one read of the file."""
    p = Path(path)
    data = _bytes(p)
    text = _decode(data)
    f = get(format) if format is not None else detect(p, text)
    if f.read is None:
        raise ValueError(f"format {f.name!r} cannot be read")
    if f.binary:
        text = data.decode("latin-1")  # one character per byte
    # The reader has the text: the bytes (up to the 64 MiB a file may hold) go now, not
    # after it has made its cameras.
    del data
    size = None if image_size is None else _image_size(image_size)
    cams = _run_reader(f, text, p, size)
    if not cams:
        raise FormatError(p, f"no camera in this {f.tool} file")
    return f, cams


def _image_size(v: Any) -> tuple[int, int]:
    try:
        w, h = (int(x) for x in v)
        ok = w > 0 and h > 0 and (w, h) == tuple(float(x) for x in v)
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ValueError(f"image_size: expected (width, height) in whole pixels, got {v!r}")
    return (w, h)


def read(
    path: str | Path,
    format: str | None = None,
    name: str | None = None,
    *,
    image_size: Any = None,
) -> Camera:
    """The file's camera; with several, the one called ``name`` (``path#name`` works too).
    Raises, listing them, when the file holds several and none is named."""
    p = str(path)
    if name is None and "#" in p and not Path(p).exists():
        p, name = p.rsplit("#", 1)
    cams = read_all(p, format, image_size=image_size)
    if name is not None:
        if name not in cams:
            raise FormatError(p, f"no camera named {name!r}; the file has {list(cams)}")
        return cams[name]
    if len(cams) > 1:
        raise FormatError(
            p,
            f"holds {len(cams)} cameras {list(cams)[:20]}: name one (ld.read(path, name=...) "
            "or FILE#NAME), or use ld.read_all",
        )
    return next(iter(cams.values()))


def format_for_path(path: str | Path) -> Format:
    """The writable format a file name asks for (its ending)."""
    name = str(path).lower()
    hits = [
        f for f in table().values() if f.writable and any(name.endswith(e) for e in f.extensions)
    ]
    if not hits:
        raise ValueError(f"{path}: no writable format ends like this; give format=")
    # The longest matching ending wins (cameras.txt over .txt); ties go to table order.
    return max(hits, key=lambda f: max(len(e) for e in f.extensions if name.endswith(e)))


def dumps(cameras: Camera | Mapping[str, Camera], format: str) -> str:
    """The text of ``format``'s file holding ``cameras``."""
    f = get(format)
    if f.write is None:
        raise ValueError(f"format {f.name!r} cannot be written")
    cams = _as_dict(cameras)
    if len(cams) > 1 and not f.multi:
        raise ValueError(f"format {f.name!r} holds one camera; got {len(cams)}")
    return f.write(cams)


def write(
    cameras: Camera | Mapping[str, Camera], path: str | Path, format: str | None = None
) -> None:
    """Writes ``cameras`` (one or a dict name → camera) to ``path`` in ``format`` (from
    the file name when omitted), atomically. A camera the format cannot hold exactly is
    refused (``NotRepresentable``): ``ld.convert`` makes one it can and says how well."""
    f = get(format) if format is not None else format_for_path(path)
    text = dumps(cameras, f.name)
    if f.binary:
        with atomic_write(str(path), "wb") as bout:
            bout.write(text.encode("latin-1"))
        return
    with atomic_write(str(path)) as out:
        out.write(text)


@dataclass(frozen=True)
class CameraConversion:
    """``ld.convert``'s result: the camera in the target format's terms, whether it is an
    exact re-expression, and its :class:`Fidelity` to the source over the whole frame.
    ``criterion`` is what a fitted camera was fitted by; ``lsq`` is the least-squares
    fit's fidelity when that was "minimax" and the camera was fitted (``None``
    otherwise), so that the gain of fitting the max error shows beside ``fidelity``."""

    camera: Camera
    exact: bool
    fidelity: Fidelity
    format: str
    criterion: str = "minimax"
    lsq: Fidelity | None = None
    dropped: tuple[str, ...] = ()
    """The fields of the source's file that the target format has no place for (a rig's
    extrinsics, a calibration's board and per-view errors), in the file's order: what
    ``lensdist convert`` lists as "dropped"."""


def convert(
    camera: Camera, format: str, max_points: int = 250_000, criterion: str = "minimax"
) -> CameraConversion:
    """``camera`` as ``format`` can write it: exact where the format's model family holds
    it (units, origin and term order changed, nothing fitted), otherwise fitted over the
    image frame; either way measured against the source in pixels, on a grid of about
    ``max_points`` pixels over the whole frame.

    A conversion is judged by its largest error, so by default (``criterion="minimax"``)
    a fit starts from least squares and makes that error smallest; the least-squares fit
    is measured too (``.lsq``), and is returned instead where its max error is not larger.
    ``criterion="lsq"`` keeps the least-squares fit (smaller mean, larger max)."""
    f = get(format)
    crit = check_criterion(criterion, "convert")
    if f.write is None or f.represent is None:
        raise ValueError(f"format {f.name!r} cannot be written")
    with shared_fits():  # the least-squares baseline below reuses the minimax fit's start
        with fit_criterion(crit):
            target = f.represent(camera)
        exact = not (target.source or {}).get(FITTED, False)
        fid = fidelity(camera, target, max_points)
        lsq = None
        if not exact and crit == "minimax":
            with fit_criterion("lsq"):
                base = f.represent(camera)
            lsq = fidelity(camera, base, max_points)
            if lsq.max_px < fid.max_px:
                # The refinement ran on a coarser grid than this one, linearized a nonlinear
                # model, or fitted what a format re-derives (Lensfun's sensor): by what is
                # judged it is never returned worse than the least-squares fit.
                target, fid = base, lsq
    dropped = tuple(dropped_fields(camera, target))
    return CameraConversion(target, exact, fid, f.name, crit, lsq, dropped)


def _as_dict(cameras: Any) -> dict[str, Camera]:
    if isinstance(cameras, Camera):
        return {cameras.name or "camera": cameras}
    if isinstance(cameras, Mapping):
        out = {}
        for k, v in cameras.items():
            if not isinstance(v, Camera):
                raise TypeError(f"write: camera {k!r} is a {type(v).__name__}, not an ld.Camera")
            out[str(k)] = v
        return out
    raise TypeError(f"write: expected an ld.Camera or a dict of them, got {type(cameras).__name__}")


__all__ = [
    "CameraConversion",
    "FormatError",
    "FormatInfo",
    "NotRepresentable",
    "convert",
    "detect",
    "dumps",
    "format_for_path",
    "formats",
    "read",
    "read_all",
    "write",
]

"""``ld.read``, ``ld.read_all``, ``ld.write``, ``ld.formats`` and ``ld.convert``: the
format table put to use."""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from xml.etree import ElementTree as ET

import yaml

from .._atomic import atomic_write
from ..camera import Camera, Fidelity, fidelity
from ..fit import check_criterion
from . import get, table
from ._base import Format, FormatError, NotRepresentable
from ._represent import FITTED, fit_criterion, shared_fits

#: How much of a file detection looks at.
SNIFF_BYTES = 65_536
#: Camera files are small (Metashape's 94-sensor project: 300 kB; Lensfun's largest
#: database file: 500 kB): anything larger is refused before it is parsed.
MAX_FILE_BYTES = 64 * 1024 * 1024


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


def _text(path: Path) -> str:
    return _decode(_bytes(path))


def _decode(data: bytes) -> str:
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError:
        return data.decode("latin-1")


def _bytes(path: Path) -> bytes:
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise FormatError(path, f"{size} bytes is too large for a camera file")
        return path.read_bytes()
    except FormatError:
        raise
    except IsADirectoryError:
        raise FormatError(path, "is a directory, not a camera file") from None
    except OSError as e:
        raise FormatError(path, e.strerror or str(e)) from None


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


#: What a reader raises on a file that is not its own (read_all_as names the same), plus
#: the parsers' own errors (a PNG given as a camera file fails in PyYAML's reader with a
#: ``yaml.ReaderError``, which is no ValueError): a trial read only decides a message, so
#: every such failure means "this reader does not take it".
_NOT_MINE: tuple[type[BaseException], ...] = (
    ValueError, KeyError, TypeError, IndexError, AttributeError, RecursionError,
    yaml.YAMLError, UnicodeError, ET.ParseError,
)  # fmt: skip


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
                cams = f.read(text, path)
        except _NOT_MINE:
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
    size = None if image_size is None else _image_size(image_size)
    try:
        if size is not None and f.sized_read is not None:
            cams = f.sized_read(text, p, size)
        else:
            cams = f.read(text, p)
    except FormatError:
        raise
    except (ValueError, KeyError, TypeError, IndexError, AttributeError) as e:
        # A reader's unexpected failure still names the file.
        raise FormatError(p, f"malformed {f.tool} file ({type(e).__name__}: {e})") from None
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
    return CameraConversion(target, exact, fid, f.name, crit, lsq)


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

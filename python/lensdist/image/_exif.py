"""EXIF between JPEG/PNG (a byte block, ``b"Exif\\0\\0"`` + a small TIFF) and TIFF files
(tags of the image's own first IFD, with the Exif and GPS sub-IFDs it points to).

Pillow reads and writes the byte block whole, so JPEG and PNG carry it untouched. tifffile
writes neither the Exif (34665) nor the GPS (34853) pointer, so a TIFF gets them here: the
writer leaves two placeholder tags, the sub-IFDs are appended to the finished file and the
placeholders are patched into the real pointers (:func:`append_sub_ifds`). Tag types are
kept as the source file had them (Pillow's IFD reader and writer do the encoding).
"""

from __future__ import annotations

import io
import struct
import warnings
from dataclasses import dataclass, field
from typing import IO, Any

from PIL import TiffImagePlugin

EXIF_HEADER = b"Exif\x00\x00"
EXIF_IFD = 0x8769
GPS_IFD = 0x8825
INTEROP_IFD = 0xA005
LONG = 4

#: The first-IFD tags a TIFF keeps from (and gives to) EXIF: they describe the picture,
#: not the pixel layout (which the writer sets itself): ImageDescription, Make, Model,
#: Orientation, Software, DateTime, Artist, HostComputer, Copyright.
KEEP_IFD0 = (270, 271, 272, 274, 305, 306, 315, 316, 33432)
ORIENTATION = 274

#: tifffile refuses to write the Exif and GPS pointers itself: the writer puts these
#: unassigned codes in their place, each one below the real code so that the IFD's
#: ascending order survives the patch.
PLACEHOLDER = {EXIF_IFD: EXIF_IFD - 1, GPS_IFD: GPS_IFD - 1}


@dataclass(frozen=True)
class Ifd:
    """One IFD's tags as (type, value), value as Pillow decodes it."""

    tags: dict[int, tuple[int, Any]] = field(default_factory=dict)
    #: the Interoperability sub-IFD of the Exif IFD, by tag (types left to Pillow).
    interop: dict[int, Any] | None = None


@dataclass(frozen=True)
class Exif:
    """What EXIF holds that survives a change of file: the descriptive first-IFD tags and
    the Exif and GPS sub-IFDs."""

    ifd0: Ifd
    exif: Ifd | None
    gps: Ifd | None

    @property
    def empty(self) -> bool:
        return not self.ifd0.tags and self.exif is None and self.gps is None


def _load(fp: IO[bytes], head: bytes, offset: int, group: int | None) -> Ifd:
    ifd = TiffImagePlugin.ImageFileDirectory_v2(head, group=group)
    fp.seek(offset)
    ifd.load(fp)
    return Ifd({tag: (ifd.tagtype[tag], ifd[tag]) for tag in ifd})


def _read(fp: IO[bytes], head: bytes, ifd0_offset: int, keep: tuple[int, ...] | None) -> Exif:
    with warnings.catch_warnings():
        # A damaged tag is left out; Pillow would warn about each one on stderr.
        warnings.simplefilter("ignore")
        first = _load(fp, head, ifd0_offset, None)
        subs: dict[int, Ifd | None] = {EXIF_IFD: None, GPS_IFD: None}
        for tag in subs:
            if tag in first.tags and isinstance(first.tags[tag][1], int):
                sub = _load(fp, head, first.tags[tag][1], tag)
                interop = None
                if tag == EXIF_IFD and INTEROP_IFD in sub.tags:
                    off = sub.tags.pop(INTEROP_IFD)[1]
                    if isinstance(off, int):
                        got = _load(fp, head, off, INTEROP_IFD)
                        interop = {t: v for t, (_, v) in got.tags.items()}
                subs[tag] = Ifd(sub.tags, interop)
    tags = {
        t: tv
        for t, tv in first.tags.items()
        if t not in (EXIF_IFD, GPS_IFD) and (keep is None or t in keep)
    }
    return Exif(Ifd(tags), subs[EXIF_IFD], subs[GPS_IFD])


def parse(block: bytes) -> Exif:
    """An EXIF byte block (with or without its ``Exif\\0\\0`` header)."""
    data = block[len(EXIF_HEADER) :] if block.startswith(EXIF_HEADER) else block
    fp = io.BytesIO(data)
    head = data[:8]
    try:
        ifd = TiffImagePlugin.ImageFileDirectory_v2(head)
        return _read(fp, head, ifd.next, None)
    except (SyntaxError, struct.error, ValueError, OSError, KeyError, TypeError) as e:
        raise ValueError(f"unreadable EXIF block ({e})") from None


def from_tiff(fp: IO[bytes], ifd0_offset: int) -> Exif:
    """The EXIF of a TIFF file: :data:`KEEP_IFD0` of its IFD at ``ifd0_offset`` and the
    sub-IFDs it points to."""
    fp.seek(0)
    head = fp.read(16)
    if head[2:4] not in (b"\x2b\x00", b"\x00\x2b"):  # BigTIFF's header is 16 bytes
        head = head[:8]
    try:
        return _read(fp, head, ifd0_offset, KEEP_IFD0)
    except (SyntaxError, struct.error, ValueError, OSError, KeyError, TypeError):
        # Damaged tags are not worth losing the image over: the pixels read fine.
        return Exif(Ifd(), None, None)


def _directory(head: bytes, group: int | None, ifd: Ifd) -> TiffImagePlugin.ImageFileDirectory_v2:
    out = TiffImagePlugin.ImageFileDirectory_v2(head, group=group)
    for tag, (typ, value) in sorted(ifd.tags.items()):
        out.tagtype[tag] = typ
        out[tag] = value
    if ifd.interop:
        out.tagtype[INTEROP_IFD] = LONG
        out[INTEROP_IFD] = dict(ifd.interop)  # Pillow writes a dict as a nested IFD
    return out


def _pad(n: int) -> int:
    return (n + 1) // 2 * 2  # TIFF data starts on a word boundary


def to_block(exif: Exif) -> bytes:
    """``exif`` as the byte block JPEG's APP1 and PNG's eXIf hold (little-endian)."""
    head = b"II\x2a\x00\x08\x00\x00\x00"
    subs = [(t, s) for t, s in ((EXIF_IFD, exif.exif), (GPS_IFD, exif.gps)) if s is not None]
    first = Ifd(dict(exif.ifd0.tags))
    for tag, _ in subs:
        first.tags[tag] = (LONG, 0)
    # The pointers are inline LONGs: the first IFD's length does not depend on them.
    offset = _pad(8 + len(_directory(head, None, first).tobytes(8)))
    blobs = []
    for tag, sub in subs:
        blob = _directory(head, tag, sub).tobytes(offset)
        first.tags[tag] = (LONG, offset)
        blobs.append(blob.ljust(_pad(len(blob)), b"\0"))
        offset += len(blobs[-1])
    ifd0 = _directory(head, None, first).tobytes(8)
    return EXIF_HEADER + head + ifd0.ljust(_pad(len(ifd0)), b"\0") + b"".join(blobs)


def ifd0_extratags(exif: Exif) -> list[tuple[int, int, int, Any, bool]]:
    """tifffile ``extratags`` for the kept first-IFD tags and the sub-IFD placeholders."""
    out: list[tuple[int, int, int, Any, bool]] = []
    for tag, (typ, value) in sorted(exif.ifd0.tags.items()):
        if tag not in KEEP_IFD0:
            continue
        values = value if isinstance(value, tuple) else (value,)
        if typ == 2:  # ASCII: tifffile counts and terminates it
            out.append((tag, typ, 0, str(value), True))
        elif typ in (3, 4) and all(isinstance(v, int) for v in values):
            out.append((tag, typ, len(values), value, True))
    for tag, sub in ((EXIF_IFD, exif.exif), (GPS_IFD, exif.gps)):
        if sub is not None:
            out.append((PLACEHOLDER[tag], LONG, 1, 0, True))
    return out


def append_sub_ifds(path: str, exif: Exif) -> None:
    """Appends ``exif``'s Exif and GPS IFDs to the classic TIFF at ``path`` (written with
    :func:`ifd0_extratags`) and turns the placeholders into pointers to them."""
    subs = {t: s for t, s in ((EXIF_IFD, exif.exif), (GPS_IFD, exif.gps)) if s is not None}
    if not subs:
        return
    with open(path, "r+b") as f:
        head = f.read(8)
        endian = "<" if head[:2] == b"II" else ">"
        (first,) = struct.unpack(endian + "I", head[4:8])
        f.seek(first)
        (n,) = struct.unpack(endian + "H", f.read(2))
        entries = f.read(12 * n)
        where = {}
        for i in range(n):
            tag = struct.unpack_from(endian + "H", entries, 12 * i)[0]
            for real, placeholder in PLACEHOLDER.items():
                if tag == placeholder and real in subs:
                    where[real] = first + 2 + 12 * i
        if set(where) != set(subs):
            raise ValueError("the TIFF writer dropped the EXIF placeholders")
        for tag, sub in subs.items():
            end = f.seek(0, io.SEEK_END)
            offset = _pad(end)
            blob = _directory(head, tag, sub).tobytes(offset)
            f.write(b"\0" * (offset - end) + blob)
            f.seek(where[tag])
            f.write(struct.pack(endian + "HHII", tag, LONG, 1, offset))


def orientation(block: bytes | None) -> int | None:
    """The EXIF Orientation (1–8) of a byte block, if it has one."""
    if not block:
        return None
    try:
        tv = parse(block).ifd0.tags.get(ORIENTATION)
    except ValueError:
        return None
    return tv[1] if tv is not None and isinstance(tv[1], int) else None


# --- the lens of a photo ---------------------------------------------------------------

#: The tags a per-photo lens lookup reads (EXIF 2.32, Tables 4 and 7): Make and Model in
#: the first IFD; FocalLength, FocalLengthIn35mmFilm, LensMake and LensModel in the Exif
#: IFD.
MAKE, MODEL = 271, 272
FOCAL_LENGTH, FOCAL_LENGTH_35MM, LENS_MAKE, LENS_MODEL = 37386, 41989, 42035, 42036


def _text(value: Any) -> str | None:
    """An ASCII tag as text: NUL padding and spaces stripped, empty → None."""
    if isinstance(value, bytes):
        value = value.decode("utf-8", "replace")
    if not isinstance(value, str):
        return None
    text = value.replace("\0", " ").strip()
    return text or None


def _positive(value: Any) -> float | None:
    """A RATIONAL or SHORT tag as a positive float; 0 (EXIF's "unknown"), 0/0 and
    anything else → None."""
    if isinstance(value, tuple):
        value = value[0] if len(value) == 1 else None
    try:
        v = float(value)
    except (TypeError, ValueError, ZeroDivisionError):
        return None
    return v if v > 0 and v == v and v != float("inf") else None


def lens_tags(block: bytes | None) -> dict[str, Any]:
    """The lens tags of an EXIF byte block: ``make``, ``model``, ``lens_make``,
    ``lens_model`` (text or None) and ``focal_length``, ``focal_length_35mm`` (mm, or
    None where absent or 0). An unreadable block raises ``ValueError``."""
    out: dict[str, Any] = dict.fromkeys(
        ("make", "model", "lens_make", "lens_model", "focal_length", "focal_length_35mm")
    )
    if not block:
        return out
    ex = parse(block)
    ifd0 = ex.ifd0.tags
    sub = ex.exif.tags if ex.exif is not None else {}
    out["make"] = _text(ifd0.get(MAKE, (0, None))[1])
    out["model"] = _text(ifd0.get(MODEL, (0, None))[1])
    out["lens_make"] = _text(sub.get(LENS_MAKE, (0, None))[1])
    out["lens_model"] = _text(sub.get(LENS_MODEL, (0, None))[1])
    out["focal_length"] = _positive(sub.get(FOCAL_LENGTH, (0, None))[1])
    out["focal_length_35mm"] = _positive(sub.get(FOCAL_LENGTH_35MM, (0, None))[1])
    return out

"""Image files: ``ld.read_image`` and ``ld.write_image`` for JPEG, PNG and TIFF, with the
metadata a photograph carries (EXIF, ICC profile, XMP, resolution) kept through a round
trip. docs/images.md ("Image files and batches") lists what each format keeps.

* JPEG and PNG go through Pillow; TIFF through tifffile (uint8, uint16 and float32, 1 to 4
  channels), which decodes LZW (OpenCV's default) and JPEG with ``imagecodecs`` (a
  dependency; none, Deflate, LZMA and PackBits it decodes itself). Without it, reading
  falls back to Pillow (whose TIFF reader applies the Orientation tag on load: undone
  here, see :func:`_stored`) or OpenCV (only for Orientation 1: OpenCV 5.1's reader
  turns 2-4 and fails on 5-8).
* CMYK JPEG and TIFF files read as their four ink channels (``ImageMeta.cmyk``) and are
  written back as CMYK: resampling is per channel, so undistortion needs no colour
  conversion.
* Pillow reads a 16-bit colour PNG as 8 bits without a word. Such files are refused
  unless OpenCV is installed (which reads them exactly), and written by a small encoder
  here (PNG's format is plain zlib), so 16-bit colour is never truncated silently.
* The pixels are the stored ones, whatever the decoder: EXIF Orientation is kept as a
  tag, not applied, since a calibration describes the sensor's pixel grid and viewers
  rotate the result alike.
* A large image is copied out of Pillow a band of rows at a time, so that reading holds
  the decoded image once in Pillow and once in NumPy, not a third time in between
  (``np.array(image)`` goes through a whole ``bytes`` copy).
* Writes are atomic (a temporary file beside the target, fsynced, then renamed); the
  next write of a target removes what a killed write of it left (``lensdist._atomic``).
* The size is read from the header and checked against :func:`max_image_pixels` before
  anything is decoded (a PNG of a few bytes can claim gigapixels). Pillow's own check
  (``Image.MAX_IMAGE_PIXELS``, a warning past 89 MP and an error past 179 MP, too low for
  medium-format cameras) is not used: files are opened through the format's Pillow class,
  which does not run it, so that Pillow's process-wide setting is neither hit nor changed.
"""

from __future__ import annotations

import os
import struct
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._atomic import atomic_path

#: File endings → format. Output files take their format from their ending; input files
#: are recognized by their first bytes, whatever their name.
IMAGE_EXTENSIONS = {
    ".jpg": "jpeg",
    ".jpeg": "jpeg",
    ".png": "png",
    ".tif": "tiff",
    ".tiff": "tiff",
}
DTYPES = (np.uint8, np.uint16, np.float32)
#: JPEG quality of an image that does not come from a JPEG (or when ``quality`` is not
#: "keep"): high enough that the re-encoding costs less than the resampling.
DEFAULT_JPEG_QUALITY = 95
#: The TIFF compressions written as the input had them; any other (LZW, JPEG, PackBits…)
#: is written Deflate, which tifffile encodes without ``imagecodecs`` and every reader
#: decodes.
TIFF_COMPRESSIONS = ("none", "zlib", "lzma")
DEFAULT_TIFF_COMPRESSION = "zlib"
#: PNG text keys Pillow shows as text but that are XMP, written back as XMP.
XMP_KEY = "XML:com.adobe.xmp"
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
#: PNG colour types by channel count (grey, grey + alpha, RGB, RGBA).
PNG_COLOUR = {1: 0, 2: 4, 3: 2, 4: 6}
ZLIB_LEVEL = 6
INCH_CM = 2.54
ORIENTATION_TAG = 274
#: Bytes per band of rows copied out of Pillow (see the module docstring).
BAND_BYTES = 1 << 20
#: The most pixels (width × height) an image may have to be read, checked on its header
#: before decoding. 2²⁹ (537 MP) admits every image a camera makes — 150 MP medium format
#: (Phase One IQ4: 14204 × 10652), 240 MP pixel shift (Sony α7R V) and 400 MP multi-shot
#: (Fujifilm GFX100 II: 23296 × 17472 = 407 MP; Hasselblad H6D-400c) with 30 % to
#: spare — and refuses what only a crafted header or a stitched panorama claims: an
#: image at the limit is 1.5 GiB as 8-bit RGB, 6 GiB as float32, and its output as much
#: again. :data:`MAX_PIXELS_ENV` sets another limit.
MAX_IMAGE_PIXELS = 2**29
#: The environment variable that sets the pixel limit (a whole number of pixels).
MAX_PIXELS_ENV = "LENSDIST_MAX_IMAGE_PIXELS"


class ImageFileError(ValueError):
    """An image file that cannot be read or written as asked; the message names it."""

    def __init__(self, path: str | os.PathLike[str], message: str) -> None:
        super().__init__(f"{os.fspath(path)}: {message}")
        self.path = os.fspath(path)


@dataclass(frozen=True)
class JpegEncoding:
    """How a JPEG was encoded, to encode its successor alike: the quantization tables
    (``quality="keep"``), Pillow's chroma subsampling code (0 = 4:4:4, 1 = 4:2:2,
    2 = 4:2:0, -1 = none or unknown) and whether it was progressive."""

    qtables: tuple[tuple[int, ...], ...]
    subsampling: int
    progressive: bool


@dataclass(frozen=True)
class ImageMeta:
    """What an image file holds besides its pixels, as :func:`read_image` found it and
    :func:`write_image` writes it back (into a file of any of the three formats).

    ``exif`` is the EXIF block as JPEG's APP1 holds it (``b"Exif\\0\\0"`` and a small
    TIFF); ``icc_profile`` and ``xmp`` the raw bytes; ``dpi`` the resolution; ``text``
    PNG's text chunks and ``comment`` JPEG's COM segment; ``jpeg`` the encoding of a JPEG
    input; ``compression`` a TIFF input's compression ("none", "zlib", "lzma", or the
    name of another tifffile compression); ``cmyk`` that the four channels are cyan,
    magenta, yellow and black (a CMYK JPEG or TIFF, written back as CMYK to JPEG and
    TIFF; PNG has no such colour type)."""

    format: str
    exif: bytes | None = None
    icc_profile: bytes | None = None
    xmp: bytes | None = None
    dpi: tuple[float, float] | None = None
    text: tuple[tuple[str, str], ...] = ()
    comment: bytes | None = None
    jpeg: JpegEncoding | None = None
    compression: str | None = None
    cmyk: bool = False

    @property
    def orientation(self) -> int | None:
        """The EXIF Orientation tag (1–8), not applied to the pixels."""
        from . import _exif

        return _exif.orientation(self.exif)


# --- reading ------------------------------------------------------------------------


def max_image_pixels() -> int:
    """The pixel limit of :func:`read_image`: :data:`MAX_PIXELS_ENV` if set (read at each
    call, so that a program can set it in ``os.environ``), else :data:`MAX_IMAGE_PIXELS`."""
    raw = os.environ.get(MAX_PIXELS_ENV, "").strip()
    if not raw:
        return MAX_IMAGE_PIXELS
    try:
        limit = int(raw)
    except ValueError:
        limit = 0
    if limit < 1:
        raise ValueError(f"{MAX_PIXELS_ENV}={raw!r}: expected a positive whole number of pixels")
    return limit


def check_pixels(path: str | os.PathLike[str], width: int, height: int) -> None:
    """Refuses an image of ``width`` × ``height`` (from its header) past the pixel limit,
    before it is decoded."""
    limit = max_image_pixels()
    n = int(width) * int(height)
    if n > limit:
        raise ImageFileError(
            path,
            f"{width} × {height} = {n:,} pixels, past the limit of {limit:,} pixels per image "
            f"(its header says so; nothing was decoded): set {MAX_PIXELS_ENV} to a larger "
            "number of pixels to read it",
        )


#: Start-of-frame markers of Huffman-coded JPEG (baseline, extended, progressive): each
#: codes every 8 × 8 block's DC term with a Huffman code of at least one bit, so such a
#: file holds at least one bit per block of its finest component. (Arithmetic coding,
#: SOF9-SOF15, can spend less: no bound is claimed for it.)
JPEG_HUFFMAN_SOF = (0xC0, 0xC1, 0xC2)
#: The markers that carry no length (standalone): TEM, RST0-7, SOI, EOI.
JPEG_STANDALONE = frozenset((0x01, *range(0xD0, 0xDA)))


def _jpeg_frame(path: str | os.PathLike[str]) -> tuple[int, list[tuple[int, int]]] | None:
    """The start-of-frame marker of a JPEG and its components' sampling factors (H, V),
    from its segments up to the frame header; None where they cannot be walked (Pillow
    then says what is wrong)."""
    with open(path, "rb") as f:
        if f.read(2) != b"\xff\xd8":
            return None
        while True:
            b = f.read(1)
            while b == b"\xff":  # fill bytes before a marker
                b = f.read(1)
            if not b:
                return None
            marker = b[0]
            if marker in JPEG_STANDALONE:
                continue
            head = f.read(2)
            if len(head) < 2:
                return None
            (length,) = struct.unpack(">H", head)
            if 0xC0 <= marker <= 0xCF and marker not in (0xC4, 0xC8, 0xCC):
                body = f.read(length - 2)
                if len(body) < 6 or len(body) < 6 + 3 * body[5]:
                    return None
                comps = [(c >> 4, c & 15) for c in body[7 : 6 + 3 * body[5] : 3]]
                return marker, comps
            if marker == 0xDA or length < 2:
                return None  # a scan before any frame header
            f.seek(length - 2, os.SEEK_CUR)


def check_jpeg_length(path: str | os.PathLike[str], width: int, height: int) -> None:
    """Refuses a Huffman-coded JPEG too short for the size its header claims: libjpeg
    fills what a scan ended early on a marker leaves out and says nothing, so a few hundred
    bytes would decode to a 144 MP grey image. The bound is one bit per 8 × 8 block of the
    finest component (:data:`JPEG_HUFFMAN_SOF`); real files spend at least twice that."""
    frame = _jpeg_frame(path)
    if frame is None or frame[0] not in JPEG_HUFFMAN_SOF or not frame[1]:
        return
    hmax = max(h for h, _ in frame[1]) or 1
    vmax = max(v for _, v in frame[1]) or 1

    def up(a: int, b: int) -> int:
        return -(-a // b)

    # A component sampled h of hmax is ceil(width h / hmax) samples wide (T.81, A.1.1).
    blocks = max(up(up(width * h, hmax), 8) * up(up(height * v, vmax), 8) for h, v in frame[1])
    need = blocks // 8
    size = os.path.getsize(path)
    if size < need:
        raise ImageFileError(
            path,
            f"its header claims {width} × {height} pixels, which takes at least {need:,} bytes "
            f"of JPEG data, but the file holds {size:,}: truncated or damaged",
        )


def open_pillow(path: str | os.PathLike[str], fmt: str) -> Any:
    """A JPEG or PNG (``fmt`` from :func:`sniff`) opened through its Pillow class: its
    header read, nothing decoded, and Pillow's decompression-bomb check (which
    ``Image.open`` runs against the process-wide ``Image.MAX_IMAGE_PIXELS``) not run:
    :func:`check_pixels` is the check."""
    from PIL import JpegImagePlugin, PngImagePlugin

    cls = JpegImagePlugin.JpegImageFile if fmt == "jpeg" else PngImagePlugin.PngImageFile
    return cls(os.fspath(path))


def sniff(path: str | os.PathLike[str]) -> str:
    """ "jpeg", "png" or "tiff" from the file's first bytes."""
    try:
        with open(path, "rb") as f:
            head = f.read(8)
    except IsADirectoryError:
        raise ImageFileError(path, "is a directory, not an image") from None
    except OSError as e:
        raise ImageFileError(path, f"cannot read: {e.strerror or e}") from None
    if head.startswith(b"\xff\xd8\xff"):
        return "jpeg"
    if head.startswith(PNG_SIGNATURE):
        return "png"
    if head[:4] in (b"II*\0", b"MM\0*", b"II+\0", b"MM\0+"):
        return "tiff"
    if not head:
        raise ImageFileError(path, "is empty")
    raise ImageFileError(path, "not a JPEG, PNG or TIFF file")


def image_size(path: str | os.PathLike[str]) -> tuple[int, int]:
    """(width, height) of a JPEG, PNG or TIFF file (its first page) from its header alone,
    nothing decoded: what :func:`read_image` would give, known before it decodes (a batch
    can refuse an image of the wrong size so). Errors are :class:`ImageFileError`."""
    fmt = sniff(path)
    try:
        if fmt == "tiff":
            import tifffile

            with tifffile.TiffFile(path) as tif:
                page = tif.pages[0]
                return int(page.imagewidth), int(page.imagelength)
        with open_pillow(path, fmt) as im:
            return int(im.size[0]), int(im.size[1])
    except ImageFileError:
        raise
    except Exception as e:  # each reader's own (tifffile's, Pillow's SyntaxError)
        raise ImageFileError(path, f"cannot read its header ({e})") from None


def read_image(path: str | os.PathLike[str]) -> tuple[NDArray[Any], ImageMeta]:
    """The pixels of a JPEG, PNG or TIFF file — (H, W) or (H, W, C), uint8, uint16 or
    float32, as stored (EXIF Orientation not applied) — and its :class:`ImageMeta`.
    Errors (missing, truncated, unsupported) are :class:`ImageFileError` naming the file."""
    fmt = sniff(path)
    if fmt == "tiff":
        return _read_tiff(path)
    return _read_pillow(path, fmt)


def _read_pillow(path: str | os.PathLike[str], fmt: str) -> tuple[NDArray[Any], ImageMeta]:
    from PIL import Image, JpegImagePlugin

    try:
        with open_pillow(path, fmt) as im:
            check_pixels(path, *im.size)
            if fmt == "jpeg":
                check_jpeg_length(path, *im.size)
            info = dict(im.info)
            wide = fmt == "png" and _png_wide_colour(path)
            if wide:
                arr = _read_png16_cv2(path)
            else:
                im.load()
                arr = _pillow_array(im, path)
            cmyk = im.mode == "CMYK"
            jpeg = None
            if fmt == "jpeg":
                q = getattr(im, "quantization", None) or {}
                jpeg = JpegEncoding(
                    qtables=tuple(tuple(int(v) for v in q[k]) for k in sorted(q)),
                    subsampling=int(JpegImagePlugin.get_sampling(im)) if im.mode != "L" else -1,
                    progressive=bool(info.get("progressive") or info.get("progression")),
                )
            text = tuple(
                (str(k), str(v))
                for k, v in (getattr(im, "text", None) or {}).items()
                if k != XMP_KEY
            )
    except ImageFileError:
        raise
    except (OSError, ValueError, SyntaxError, Image.DecompressionBombError) as e:
        raise ImageFileError(path, f"cannot decode this {fmt.upper()} file ({e})") from None
    xmp = info.get("xmp") or info.get(XMP_KEY)  # PNG's iTXt, as Pillow before 11 showed it
    if isinstance(xmp, str):
        xmp = xmp.encode("utf-8")
    comment = info.get("comment")
    if isinstance(comment, str):
        comment = comment.encode("utf-8")
    meta = ImageMeta(
        format=fmt,
        exif=info.get("exif") or None,
        icc_profile=info.get("icc_profile") or None,
        xmp=xmp or None,
        dpi=_dpi(info.get("dpi")),
        text=text,
        comment=comment or None,
        jpeg=jpeg,
        cmyk=cmyk,
    )
    return arr, meta


def _dpi(v: Any) -> tuple[float, float] | None:
    try:
        x, y = (float(d) for d in v)
    except (TypeError, ValueError):
        return None
    return (x, y) if x > 0 and y > 0 else None


#: Pillow modes read as they are: (channels, dtype).
PILLOW_MODES: dict[str, tuple[int, type]] = {
    "L": (1, np.uint8),
    "LA": (2, np.uint8),
    "RGB": (3, np.uint8),
    "RGBA": (4, np.uint8),
    "CMYK": (4, np.uint8),
    "I;16": (1, np.uint16),
    "I;16L": (1, np.uint16),
    "I;16B": (1, np.uint16),
    "I;16N": (1, np.uint16),
    "I": (1, np.uint16),  # checked to fit in 16 bits
    "F": (1, np.float32),
}


def _pillow_array(im: Any, path: str | os.PathLike[str]) -> NDArray[Any]:
    """A loaded Pillow image's samples as a new array, copied a band of rows at a time."""
    mode = im.mode
    convert = None
    if mode == "1":
        convert = "L"
    elif mode in ("P", "PA"):
        # A palette is not an intensity: resampling needs the colours it stands for.
        convert = "RGBA" if mode == "PA" or "transparency" in im.info else "RGB"
    elif mode not in PILLOW_MODES:
        raise ImageFileError(
            path,
            f"Pillow mode {mode!r} is not supported (grey, RGB or CMYK, with or without alpha)",
        )
    channels, dtype = PILLOW_MODES[convert or mode]
    w, h = im.size
    out = np.empty((h, w, channels) if channels > 1 else (h, w), dtype)
    rows = max(1, BAND_BYTES // max(1, out[:1].nbytes))
    for y0 in range(0, h, rows):
        band = im.crop((0, y0, w, min(h, y0 + rows)))
        if convert:
            band = band.convert(convert)
        a = np.asarray(band)
        if mode == "I" and a.size and (a.min() < 0 or a.max() > np.iinfo(np.uint16).max):
            raise ImageFileError(path, "32-bit integer samples: lensdist reads up to 16 bits")
        out[y0 : y0 + rows] = a
        del band, a  # before the next band: Pillow's tobytes holds two copies of one
    return out


def _png_wide_colour(path: str | os.PathLike[str]) -> bool:
    """Whether a PNG is 16-bit colour (or grey + alpha), which Pillow truncates to 8 bits."""
    with open(path, "rb") as f:
        head = f.read(33)
    if len(head) < 33 or head[12:16] != b"IHDR":
        return False
    depth, colour = head[24], head[25]
    return depth == 16 and colour in (2, 4, 6)


def _cv2() -> Any:
    try:
        import cv2
    except ImportError:
        return None
    return cv2


def _read_png16_cv2(path: str | os.PathLike[str]) -> NDArray[Any]:
    cv2 = _cv2()
    if cv2 is None:
        raise ImageFileError(
            path,
            "a 16-bit colour PNG, which Pillow reads only as 8 bits: install OpenCV "
            "(pip install opencv-python-headless) to read it exactly, or use TIFF",
        )
    with open(path, "rb") as f:
        head = f.read(33)
    colour = head[25]
    a = cv2.imread(os.fspath(path), cv2.IMREAD_UNCHANGED)
    if a is None or a.dtype != np.uint16:
        raise ImageFileError(path, "cannot decode this 16-bit PNG")
    if a.ndim == 2:
        return a
    if colour == 4:  # OpenCV expands grey + alpha to BGRA
        return np.ascontiguousarray(a[..., [0, 3]])
    return np.ascontiguousarray(a[..., [2, 1, 0, 3][: a.shape[2]]])


def _read_tiff(path: str | os.PathLike[str]) -> tuple[NDArray[Any], ImageMeta]:
    import tifffile

    from . import _exif

    try:
        with tifffile.TiffFile(path) as tif:
            page = tif.pages[0]
            check_pixels(path, page.imagewidth, page.imagelength)
            photometric = getattr(page.photometric, "name", str(page.photometric))
            tags = page.tags
            cmyk = photometric == "SEPARATED"
            if cmyk and (page.samplesperpixel != 4 or tags.valueof(332, 1) != 1):
                raise ImageFileError(
                    path,
                    f"a separated TIFF of {page.samplesperpixel} inks: lensdist reads CMYK "
                    "(4 samples, InkSet 1)",
                )
            # JPEG-in-TIFF is YCbCr as JPEG files are; its decoders give RGB.
            ycbcr_jpeg = photometric == "YCBCR" and page.compression.name == "JPEG"
            if photometric not in ("MINISBLACK", "RGB") and not (cmyk or ycbcr_jpeg):
                raise ImageFileError(
                    path, f"photometric {photometric} is not supported (grey, RGB or CMYK TIFF)"
                )
            axes = page.axes
            if axes not in ("YX", "YXS", "SYX"):
                raise ImageFileError(path, f"TIFF axes {axes} (expected a 2-D image)")
            dtype = np.dtype(page.dtype) if page.dtype is not None else None
            if dtype not in [np.dtype(d) for d in DTYPES]:
                raise ImageFileError(
                    path, f"{dtype} samples: lensdist reads uint8, uint16 and float32 images"
                )
            shape = (page.imagelength, page.imagewidth) + (
                (page.samplesperpixel,) if page.samplesperpixel > 1 else ()
            )
            icc = tags.valueof(34675)
            xmp = tags.valueof(700)
            dpi = _tiff_dpi(tags)
            compression = page.compression.name.lower()
            orientation = tags.valueof(ORIENTATION_TAG)
            with open(path, "rb") as fp:
                ex = _exif.from_tiff(fp, page.offset)
            try:
                arr = page.asarray()
            except ValueError as e:
                if "imagecodecs" not in str(e):
                    raise
                arr = _read_tiff_fallback(path, shape, dtype, compression, orientation, cmyk)
            else:
                if axes == "SYX":
                    arr = np.moveaxis(arr, 0, -1)
                arr = np.ascontiguousarray(arr.reshape(shape))
    except ImageFileError:
        raise
    except (OSError, ValueError, KeyError, IndexError, struct.error, tifffile.TiffFileError) as e:
        raise ImageFileError(path, f"cannot decode this TIFF file ({e})") from None
    if isinstance(xmp, str):
        xmp = xmp.encode("utf-8")
    meta = ImageMeta(
        format="tiff",
        exif=None if ex.empty else _exif.to_block(ex),
        icc_profile=bytes(icc) if icc else None,
        xmp=bytes(xmp) if xmp else None,
        dpi=dpi,
        compression={"adobe_deflate": "zlib", "deflate": "zlib"}.get(compression, compression),
        cmyk=cmyk,
    )
    return arr, meta


def _tiff_dpi(tags: Any) -> tuple[float, float] | None:
    x, y, unit = tags.valueof(282), tags.valueof(283), tags.valueof(296)
    if x is None or y is None:
        return None
    per = {2: 1.0, 3: INCH_CM}.get(int(unit if unit is not None else 2))
    if per is None:
        return None  # no absolute unit
    try:
        fx = x[0] / x[1] if isinstance(x, tuple) else float(x)
        fy = y[0] / y[1] if isinstance(y, tuple) else float(y)
    except ZeroDivisionError:
        return None
    return _dpi((fx * per, fy * per))


def _stored(a: NDArray[Any], orientation: int) -> NDArray[Any]:
    """The stored pixels of ``a``, an image as shown with EXIF ``orientation`` applied
    (as Pillow's ``ImageOps.exif_transpose`` applies it): the inverse transposition."""
    if orientation == 2:  # shown mirrored left to right
        a = a[:, ::-1]
    elif orientation == 3:  # turned by 180°
        a = a[::-1, ::-1]
    elif orientation == 4:  # mirrored top to bottom
        a = a[::-1]
    elif orientation == 5:  # transposed
        a = a.swapaxes(0, 1)
    elif orientation == 6:  # turned 90° clockwise to show
        a = np.rot90(a, 1)
    elif orientation == 7:  # transversed
        a = a[::-1, ::-1].swapaxes(0, 1)
    elif orientation == 8:  # turned 90° anticlockwise to show
        a = np.rot90(a, -1)
    return np.ascontiguousarray(a)


def _read_tiff_fallback(
    path: str | os.PathLike[str],
    shape: tuple[int, ...],
    dtype: np.dtype[Any],
    compression: str,
    orientation: Any,
    cmyk: bool,
) -> NDArray[Any]:
    """A TIFF whose compression tifffile decodes only with ``imagecodecs``: Pillow's
    libtiff where it keeps the samples as they are, else OpenCV; each result is checked
    against the file's own shape and sample type, so nothing is truncated silently.

    Pillow's TIFF reader applies the Orientation tag when it loads (and then drops the
    tag): that is undone, so that the pixels are the stored ones as with tifffile. OpenCV
    applies it too (5.1 turns 2-4 and fails on 5-8) and says nothing either way, so it is
    used only for Orientation 1.

    The size was checked (:func:`check_pixels`); Pillow's TIFF class checks it again on
    load against its own limit (a warning past 89 MP, an error past 179 MP): such a file
    needs imagecodecs here."""
    from PIL import Image, TiffImagePlugin

    turned = orientation if orientation in range(2, 9) else None
    try:
        with TiffImagePlugin.TiffImageFile(os.fspath(path)) as im:
            told = im.tag_v2.get(ORIENTATION_TAG)
            im.load()
            arr = _pillow_array(im, path)
            if told in range(2, 9) and ORIENTATION_TAG not in im.tag_v2:
                arr = _stored(arr, told)  # Pillow applied it and dropped the tag
            pillow_cmyk = im.mode == "CMYK"
        if arr.shape == shape and arr.dtype == dtype and pillow_cmyk == cmyk:
            return arr
    except (OSError, ValueError, SyntaxError, ImageFileError, Image.DecompressionBombError):
        pass
    cv2 = _cv2()
    if cv2 is not None and turned is None and not cmyk:
        a = cv2.imread(os.fspath(path), cv2.IMREAD_UNCHANGED)
        if a is not None and a.ndim == 3:
            a = a[..., [2, 1, 0, 3][: a.shape[2]]]
        if a is not None and a.shape == shape and a.dtype == dtype:
            return np.ascontiguousarray(a)
    why = f" and Orientation {turned}" if turned else ""
    raise ImageFileError(
        path,
        f"{compression.upper()}-compressed {dtype} TIFF{why}: reading its stored pixels "
        "needs imagecodecs (pip install imagecodecs)" + ("" if turned else " or OpenCV"),
    )


# --- writing ------------------------------------------------------------------------


def image_format(path: str | os.PathLike[str]) -> str:
    """The format a file name asks for, from its ending."""
    ext = Path(path).suffix.lower()
    if ext not in IMAGE_EXTENSIONS:
        raise ImageFileError(
            path,
            f"cannot tell the image format from {ext or 'no ending'!r}: expected "
            f"{', '.join(IMAGE_EXTENSIONS)}",
        )
    return IMAGE_EXTENSIONS[ext]


def write_image(
    path: str | os.PathLike[str],
    array: Any,
    meta: ImageMeta | None = None,
    *,
    quality: int | str | None = None,
) -> None:
    """Writes ``array`` ((H, W) or (H, W, C) with C = 1…4; uint8, uint16 or float32) to
    ``path`` in the format its ending names, atomically, with ``meta``'s EXIF, ICC
    profile, XMP and resolution.

    JPEG: uint8 grey or RGB, or CMYK when ``meta.cmyk``. ``quality`` None means "keep"
    when ``meta`` comes from a JPEG (its quantization tables and subsampling, as Pillow's
    ``quality="keep"``) and :data:`DEFAULT_JPEG_QUALITY` otherwise; an int 1–100 sets
    it. PNG: uint8, or uint16
    (16-bit colour written by lensdist's own encoder). TIFF: any of the three types (CMYK
    when ``meta.cmyk``); the input's compression where it is one of
    :data:`TIFF_COMPRESSIONS`, else Deflate."""
    fmt = image_format(path)
    a = _checked(path, array, fmt, meta is not None and meta.cmyk)
    with atomic_path(os.fspath(path)) as tmp:
        try:
            if fmt == "jpeg":
                _write_jpeg(tmp, a, meta, quality)
            elif fmt == "png":
                _write_png(tmp, a, meta)
            else:
                _write_tiff(tmp, a, meta)
        except (ValueError, TypeError, struct.error) as e:
            raise ImageFileError(path, f"cannot write this {fmt.upper()} file ({e})") from None


def _checked(path: str | os.PathLike[str], array: Any, fmt: str, cmyk: bool) -> NDArray[Any]:
    a = np.asarray(array)
    if a.ndim == 3 and a.shape[2] == 1:
        a = a[..., 0]
    if a.ndim not in (2, 3) or (a.ndim == 3 and not 1 <= a.shape[2] <= 4) or 0 in a.shape:
        raise ImageFileError(path, f"expected an (H, W) or (H, W, 1…4) image, got {a.shape}")
    if a.dtype not in [np.dtype(d) for d in DTYPES]:
        raise ImageFileError(path, f"{a.dtype} samples: expected uint8, uint16 or float32")
    channels = 1 if a.ndim == 2 else a.shape[2]
    if cmyk:
        if channels != 4:
            raise ImageFileError(
                path, f"the metadata says CMYK (4 channels), the image has {channels}"
            )
        if fmt == "png":
            raise ImageFileError(path, "PNG holds no CMYK: write JPEG or TIFF")
        if fmt == "jpeg" and a.dtype != np.uint8:
            raise ImageFileError(path, f"JPEG holds 8-bit CMYK, not {a.dtype}: write TIFF")
        return np.ascontiguousarray(a)
    if fmt == "jpeg" and (a.dtype != np.uint8 or channels not in (1, 3)):
        raise ImageFileError(
            path,
            f"JPEG holds 8-bit grey or RGB, not {channels} channel(s) of {a.dtype}: "
            "write PNG or TIFF",
        )
    if fmt == "png" and a.dtype == np.float32:
        raise ImageFileError(path, "PNG holds integers, not float32: write TIFF")
    return np.ascontiguousarray(a)


def _write_jpeg(tmp: str, a: NDArray[Any], meta: ImageMeta | None, quality: Any) -> None:
    from PIL import Image

    kw: dict[str, Any] = {}
    keep = meta is not None and meta.jpeg is not None and meta.jpeg.qtables
    if quality is None:
        quality = "keep" if keep else DEFAULT_JPEG_QUALITY
    if quality == "keep":
        if not keep:
            raise ValueError("quality='keep' needs the ImageMeta of a JPEG input")
        assert meta is not None and meta.jpeg is not None
        # Pillow's own "keep" works only on the JpegImageFile it read; these are the two
        # settings it takes from it.
        kw["qtables"] = [list(t) for t in meta.jpeg.qtables]
        if meta.jpeg.subsampling >= 0 and a.ndim == 3 and a.shape[2] == 3:
            kw["subsampling"] = meta.jpeg.subsampling
    elif isinstance(quality, int) and not isinstance(quality, bool) and 1 <= quality <= 100:
        kw["quality"] = quality
    else:
        raise ValueError(f"quality: expected 1 to 100, 'keep' or None, got {quality!r}")
    if meta is not None:
        if meta.jpeg is not None and meta.jpeg.progressive:
            kw["progressive"] = True
        _common_meta(kw, meta)
        if meta.comment:
            kw["comment"] = meta.comment
    if a.ndim == 3 and a.shape[2] == 4:  # CMYK (checked): Pillow writes Adobe's inverted form
        h, w = a.shape[:2]
        im = Image.frombuffer("CMYK", (w, h), a, "raw", "CMYK", 0, 1)
    else:
        im = Image.fromarray(a)
    im.save(tmp, format="JPEG", **kw)


def _common_meta(kw: dict[str, Any], meta: ImageMeta) -> None:
    if meta.exif:
        kw["exif"] = meta.exif
    if meta.icc_profile:
        kw["icc_profile"] = meta.icc_profile
    if meta.xmp:
        kw["xmp"] = meta.xmp
    if meta.dpi:
        kw["dpi"] = meta.dpi


def _write_png(tmp: str, a: NDArray[Any], meta: ImageMeta | None) -> None:
    if a.dtype == np.uint16 and a.ndim == 3:
        _write_png16(tmp, a, meta)
        return
    from PIL import Image, PngImagePlugin

    kw: dict[str, Any] = {}
    info = PngImagePlugin.PngInfo()
    if meta is not None:
        _common_meta(kw, meta)
        xmp = kw.pop("xmp", None)  # Pillow's PNG writer takes XMP as an iTXt chunk
        for k, v in meta.text:
            if v.isascii():
                info.add_text(k, v)
            else:
                info.add_itxt(k, v)
        if xmp:
            info.add_itxt(XMP_KEY, xmp.decode("utf-8", "replace"), zip=False)
    Image.fromarray(a).save(tmp, format="PNG", pnginfo=info, **kw)


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def _write_png16(tmp: str, a: NDArray[np.uint16], meta: ImageMeta | None) -> None:
    """A 16-bit colour PNG (Pillow has no such mode): rows with the Sub filter, which
    NumPy computes whole, zlib-compressed; metadata chunks as Pillow writes them."""
    from . import _exif

    h, w, c = a.shape
    raw = a.astype(">u2").view(np.uint8).reshape(h, w * c * 2)
    bpp = 2 * c
    filtered = np.empty((h, 1 + raw.shape[1]), np.uint8)
    filtered[:, 0] = 1  # Sub: each byte minus the byte one pixel to its left
    filtered[:, 1 : 1 + bpp] = raw[:, :bpp]
    np.subtract(raw[:, bpp:], raw[:, :-bpp], out=filtered[:, 1 + bpp :])
    chunks = [_chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 16, PNG_COLOUR[c], 0, 0, 0))]
    if meta is not None:
        if meta.icc_profile:
            chunks.append(_chunk(b"iCCP", b"ICC Profile\0\0" + zlib.compress(meta.icc_profile)))
        if meta.dpi:
            ppm = [round(d / INCH_CM * 100) for d in meta.dpi]
            chunks.append(_chunk(b"pHYs", struct.pack(">IIB", ppm[0], ppm[1], 1)))
        if meta.exif:
            block = meta.exif.removeprefix(_exif.EXIF_HEADER)
            chunks.append(_chunk(b"eXIf", block))
        for k, v in meta.text:
            chunks.append(_chunk(b"iTXt", k.encode("latin-1") + b"\0\0\0\0\0" + v.encode("utf-8")))
        if meta.xmp:
            chunks.append(_chunk(b"iTXt", XMP_KEY.encode() + b"\0\0\0\0\0" + meta.xmp))
    chunks.append(_chunk(b"IDAT", zlib.compress(filtered.tobytes(), ZLIB_LEVEL)))
    chunks.append(_chunk(b"IEND", b""))
    with open(tmp, "wb") as f:
        f.write(PNG_SIGNATURE + b"".join(chunks))


#: Past this many bytes tifffile writes BigTIFF, whose 8-byte IFDs the EXIF appender does
#: not write: such files keep ICC, XMP and the first-IFD tags but not the EXIF sub-IFDs.
CLASSIC_TIFF_BYTES = 2**32 - 2**25


def _write_tiff(tmp: str, a: NDArray[Any], meta: ImageMeta | None) -> None:
    import tifffile

    from . import _exif

    compression = DEFAULT_TIFF_COMPRESSION
    if meta is not None and meta.format == "tiff" and meta.compression is not None:
        compression = meta.compression if meta.compression in TIFF_COMPRESSIONS else "zlib"
    channels = 1 if a.ndim == 2 else a.shape[2]
    cmyk = meta is not None and meta.cmyk
    kw: dict[str, Any] = {
        "photometric": "separated" if cmyk else "rgb" if channels >= 3 else "minisblack",
        "planarconfig": "contig" if channels > 1 else None,
        "compression": None if compression == "none" else compression,
        # The horizontal predictor halves 16-bit files; float32's needs imagecodecs.
        "predictor": compression != "none" and a.dtype != np.float32,
        "metadata": None,  # no tifffile JSON in ImageDescription
        "software": False,
    }
    if channels in (2, 4) and not cmyk:
        kw["extrasamples"] = ["unassalpha"]
    big = a.nbytes > CLASSIC_TIFF_BYTES
    ex = None
    extratags: list[Any] = []
    if meta is not None:
        if meta.icc_profile:
            kw["iccprofile"] = meta.icc_profile
        if meta.xmp:
            extratags.append((700, 1, len(meta.xmp), meta.xmp, True))
        if meta.dpi:
            kw["resolution"] = meta.dpi
            kw["resolutionunit"] = "INCH"
        if meta.exif:
            ex = _exif.parse(meta.exif)
            if big:
                ex = _exif.Exif(ex.ifd0, None, None)
            extratags.extend(_exif.ifd0_extratags(ex))
    kw["extratags"] = extratags
    with tifffile.TiffWriter(tmp, bigtiff=big) as tw:
        tw.write(a, **kw)
    if ex is not None:
        _exif.append_sub_ifds(tmp, ex)


__all__ = [
    "IMAGE_EXTENSIONS",
    "MAX_IMAGE_PIXELS",
    "MAX_PIXELS_ENV",
    "ImageFileError",
    "ImageMeta",
    "JpegEncoding",
    "check_pixels",
    "image_format",
    "image_size",
    "max_image_pixels",
    "read_image",
    "sniff",
    "write_image",
]

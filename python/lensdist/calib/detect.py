"""Calibration-target detection through OpenCV, the optional extra ``lensdist[opencv]``
(issue #12; docs/plumb_lines.md#detection).

``detect_chessboard`` is OpenCV's classic pipeline — ``cv2.findChessboardCorners`` with
adaptive thresholding and histogram normalization, then ``cv2.cornerSubPix`` — so its
corners are those of OpenCV's own calibration samples; ``detect_circles`` is
``cv2.findCirclesGrid``. ``target_points`` gives the object points of a pattern in the
order the detections list their image points.

**No fallback to ``cv2.findChessboardCornersSB``** when the classic detector fails:
measured on OpenCV's 13 ``left*.jpg`` images, the classic one finds all 13 boards and SB
only 11 (not left04, left05), and on the 11 SB lists the corners from the opposite end of
the board. A silent switch would hand a caller points in another order, refined another
way, under the same call; a caller who wants SB calls it.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["Detection", "detect_chessboard", "detect_circles", "target_points"]

#: cornerSubPix stops after this many iterations or when a corner moves by less than
#: ``SUBPIX_EPS`` px: OpenCV's sample values, the ones that produced
#: tests/data/left01_corners.csv.
SUBPIX_MAX_ITER = 30
SUBPIX_EPS = 0.001
#: OpenCV's sample window: winSize (11, 11) is the half-side, so a 23 × 23 search window.
DEFAULT_WINDOW = (11, 11)
KINDS = ("chessboard", "circles", "asymmetric_circles")
INSTALL_HINT = 'pip install "lensdist[opencv]"'


def _cv2() -> Any:
    """OpenCV, imported on first use so that lensdist itself does not need it."""
    try:
        import cv2
    except ImportError as e:
        raise ImportError(
            f"target detection needs OpenCV (the optional extra): {INSTALL_HINT} ({e})"
        ) from None
    return cv2


@dataclass(frozen=True, eq=False)
class Detection:
    """A detected target: ``found``, the image ``points`` ((N, 2) float64 pixels in
    OpenCV's convention — the centre of the top-left pixel is (0, 0) — in the order of
    :func:`target_points`; an empty (0, 2) array when not found), the ``pattern``
    (points per row, rows), the ``image_size`` (width, height), the ``kind``
    ("chessboard" or "circles") and the ``source`` path ("" for an array)."""

    found: bool
    points: NDArray[np.float64] = field(repr=False)
    pattern: tuple[int, int]
    image_size: tuple[int, int]
    kind: str
    source: str = ""

    def __post_init__(self) -> None:
        pts = np.array(self.points, dtype=np.float64).reshape(-1, 2)
        pts.setflags(write=False)  # frozen means frozen: no edits through the array
        object.__setattr__(self, "points", pts)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Detection):
            return NotImplemented
        return (
            (self.found, self.pattern, self.image_size, self.kind, self.source)
            == (other.found, other.pattern, other.image_size, other.kind, other.source)
        ) and np.array_equal(self.points, other.points)

    __hash__ = None  # type: ignore[assignment]  # equal by value, mutable-free but array-backed


def detect_chessboard(
    image: Any,
    pattern: tuple[int, int] = (9, 6),
    *,
    subpix: bool = True,
    window: tuple[int, int] = DEFAULT_WINDOW,
    flags: int | None = None,
) -> Detection:
    """The inner corners of a chessboard with ``pattern`` = (corners per row, rows).

    ``image``: an array as :func:`lensdist.read_image` returns it ((H, W) gray or
    (H, W, 3|4) RGB(A); uint8, uint16 or float) or a path, read with it.
    ``cv2.findChessboardCorners`` runs on the 8-bit gray image with ``flags`` (default
    adaptive threshold + normalize image); then, unless ``subpix=False``,
    ``cv2.cornerSubPix`` refines each corner in a window of half-side ``window``
    (OpenCV's winSize) on the full-precision gray image, for at most 30 iterations or
    until a step is below 0.001 px.
    """
    cv2 = _cv2()
    pat = _pattern(pattern, "pattern")
    win = _pair(window, "window", minimum=1)
    gray8, gray, size, source = _gray(image, "detect_chessboard")
    if flags is None:
        flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    found, corners = cv2.findChessboardCorners(gray8, pat, flags=int(flags))
    if not found or corners is None:
        return _missing(pat, size, "chessboard", source)
    if subpix:
        criteria = (
            cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER,
            SUBPIX_MAX_ITER,
            SUBPIX_EPS,
        )
        corners = cv2.cornerSubPix(gray, corners, win, (-1, -1), criteria)
    return Detection(True, corners.reshape(-1, 2), pat, size, "chessboard", source)


def detect_circles(
    image: Any, pattern: tuple[int, int] = (4, 11), *, symmetric: bool = False
) -> Detection:
    """The centres of a grid of dark circles on a light background with ``pattern`` =
    (circles per row, rows): OpenCV's asymmetric grid (its ``acircles_pattern.png`` is
    (4, 11)) unless ``symmetric=True``. ``cv2.findCirclesGrid`` with its default blob
    detector: each centre is the mean of the blob's centroids over a series of
    thresholds, blobs of 25 to 5000 px² (radius ≈ 3 to 40 px)."""
    cv2 = _cv2()
    pat = _pattern(pattern, "pattern")
    gray8, _, size, source = _gray(image, "detect_circles")
    grid = cv2.CALIB_CB_SYMMETRIC_GRID if symmetric else cv2.CALIB_CB_ASYMMETRIC_GRID
    found, centres = cv2.findCirclesGrid(gray8, pat, flags=grid)
    if not found or centres is None:
        return _missing(pat, size, "circles", source)
    return Detection(True, centres.reshape(-1, 2), pat, size, "circles", source)


def target_points(
    pattern: tuple[int, int], spacing: float, kind: str = "chessboard"
) -> NDArray[np.float64]:
    """The (N, 3) object points (Z = 0) of a target, in the order the detections list
    their image points: row by row, ``pattern[0]`` points per row.

    ``"chessboard"`` and ``"circles"`` (symmetric): (j·s, i·s, 0) for row i and column j,
    ``s`` = ``spacing`` (the square side, or the distance between circle centres).
    ``"asymmetric_circles"``: ((2j + i mod 2)·s, i·s, 0), OpenCV's layout, where ``s`` is
    the distance between rows — half the distance between neighbours in a row.
    """
    cols, rows = _pattern(pattern, "pattern")
    if isinstance(spacing, bool) or not isinstance(spacing, int | float | np.floating):
        raise ValueError(f"target_points: spacing must be a number, got {spacing!r}")
    s = float(spacing)
    if not (np.isfinite(s) and s > 0):
        raise ValueError(f"target_points: spacing must be positive and finite, got {spacing!r}")
    if kind not in KINDS:
        raise ValueError(f"target_points: kind must be one of {KINDS}, got {kind!r}")
    i, j = np.divmod(np.arange(rows * cols), cols)
    x = (2 * j + i % 2) if kind == "asymmetric_circles" else j
    return np.column_stack([x * s, i * s, np.zeros(rows * cols)]).astype(np.float64)


# --- inputs ---------------------------------------------------------------------------


def _pattern(pattern: Any, what: str) -> tuple[int, int]:
    # OpenCV's detectors need at least 3 points each way to tell rows from columns; fewer
    # is refused there with an assertion that does not name the argument.
    return _pair(pattern, what, minimum=3)


def _pair(value: Any, what: str, minimum: int) -> tuple[int, int]:
    try:
        a, b = value
    except (TypeError, ValueError):
        raise ValueError(f"{what}: expected two integers, got {value!r}") from None
    out = []
    for v in (a, b):
        if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < minimum:
            raise ValueError(f"{what}: expected two integers ≥ {minimum}, got {value!r}")
        out.append(int(v))
    return out[0], out[1]


def _gray(image: Any, what: str) -> tuple[NDArray[np.uint8], NDArray[Any], tuple[int, int], str]:
    """(8-bit gray for the detectors, full-precision gray for the refinement, (w, h),
    source path)."""
    cv2 = _cv2()
    source = ""
    if isinstance(image, str | os.PathLike):
        source = os.fspath(image)
        image = read_target_image(source)
    if not isinstance(image, np.ndarray):
        raise ValueError(f"{what}: expected an image array or a path, got {type(image).__name__}")
    if image.dtype not in (np.uint8, np.uint16, np.float32, np.float64):
        raise ValueError(
            f"{what}: expected a uint8, uint16 or float image, got {image.dtype} "
            f"with shape {image.shape}"
        )
    if image.ndim == 3 and image.shape[2] == 1:
        image = image[:, :, 0]
    if not (image.ndim == 2 or (image.ndim == 3 and image.shape[2] in (3, 4))):
        raise ValueError(
            f"{what}: expected an (H, W) gray or (H, W, 3|4) RGB(A) image, got shape {image.shape}"
        )
    h, w = image.shape[:2]
    if h < 2 or w < 2:
        raise ValueError(f"{what}: the image of shape {image.shape} has no room for a target")
    if image.dtype == np.float64:
        image = image.astype(np.float32)  # cvtColor and cornerSubPix take float32
    if image.dtype == np.float32 and not np.isfinite(image).all():
        raise ValueError(f"{what}: the image has NaN or inf pixels")
    if image.ndim == 3:
        # lensdist reads images as RGB(A), as Pillow does (OpenCV's imread gives BGR).
        code = cv2.COLOR_RGB2GRAY if image.shape[2] == 3 else cv2.COLOR_RGBA2GRAY
        image = cv2.cvtColor(np.ascontiguousarray(image), code)
    gray = np.ascontiguousarray(image)
    if gray.dtype == np.uint8:
        return gray, gray, (w, h), source
    # uint16 and float: OpenCV's detectors take 8 bits. A linear stretch of the image's
    # own range keeps a 12-bit sensor in a uint16 (max 4095) or a [0, 1] float from
    # becoming a black image; the refinement keeps the full precision.
    lo, hi = float(gray.min()), float(gray.max())
    scale = 255.0 / (hi - lo) if hi > lo else 0.0
    gray8 = np.clip(np.rint((gray.astype(np.float32) - lo) * scale), 0, 255).astype(np.uint8)
    return gray8, gray.astype(np.float32), (w, h), source


#: The first bytes of the formats read for detection only (Zhang's own calibration images
#: are GIFs; BMP is what many capture tools save): read through Pillow, as 8-bit gray or
#: RGB. lensdist's image I/O (``read_image``) is JPEG, PNG and TIFF, which it also writes.
EXTRA_FORMATS = {b"GIF87a": "GIF", b"GIF89a": "GIF", b"BM": "BMP"}
#: File endings of those formats, for folders given to ``lensdist calibrate``.
EXTRA_EXTENSIONS = (".gif", ".bmp")


def read_target_image(path: str) -> NDArray[Any]:
    """The pixels of an image file for detection: JPEG, PNG, TIFF through
    :func:`lensdist.read_image`; GIF (its only frame) and BMP through Pillow. Anything else
    is an ``ImageFileError`` naming the file."""
    from ..image.files import ImageFileError, read_image

    try:
        with open(path, "rb") as f:
            head = f.read(6)
    except OSError:
        head = b""  # read_image names the file and the reason
    fmt = next((v for k, v in EXTRA_FORMATS.items() if head.startswith(k)), None)
    if fmt is None:
        try:
            return read_image(path)[0]
        except ImageFileError as e:
            if "not a JPEG, PNG or TIFF file" in str(e):
                raise ImageFileError(path, "not a JPEG, PNG, TIFF, GIF or BMP file") from None
            raise
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as im:
            frames = getattr(im, "n_frames", 1)
            if frames != 1:
                raise ImageFileError(path, f"an animated {fmt} of {frames} frames, not one image")
            im.load()
            grey = im.mode in ("1", "L", "LA") or (im.mode in ("P", "PA") and _grey_palette(im))
            out = np.asarray(im.convert("L" if grey else "RGB"))
    except ImageFileError:
        raise
    except (OSError, UnidentifiedImageError, ValueError) as e:
        raise ImageFileError(path, f"cannot read this {fmt} file: {e}") from None
    return np.ascontiguousarray(out)


def _grey_palette(im: Any) -> bool:
    """Whether a palette image's colours are all grey (Zhang's GIFs: an 8-bit grey ramp)."""
    if im.palette is None:
        return False
    pal = np.frombuffer(im.palette.tobytes(), np.uint8)
    if len(pal) % 3:
        return False
    pal = pal.reshape(-1, 3)
    return bool(np.all(pal[:, 0] == pal[:, 1]) and np.all(pal[:, 1] == pal[:, 2]))


def _missing(pattern: tuple[int, int], size: tuple[int, int], kind: str, source: str) -> Detection:
    return Detection(False, np.empty((0, 2)), pattern, size, kind, source)

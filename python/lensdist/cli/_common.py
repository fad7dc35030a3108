"""What the commands share: the one-line error type, argument parsers for threads, camera
matrices and camera files, and writing to stdout."""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import re
import sys
from collections.abc import Sequence

import numpy as np

from ..camera import Camera


class CliError(Exception):
    pass


#: Most threads a command accepts: more than any machine's cores; a count past it is a
#: typo, and the core builds every thread asked for.
MAX_THREADS = 1024


def say(line: str) -> None:
    """One line on stderr, if there is a stderr to write to."""
    if sys.stderr is not None:
        with contextlib.suppress(OSError, ValueError):
            print(line.replace("\n", " "), file=sys.stderr, flush=True)


#: The library's messages name its keywords (``overwrite=True``, ``format=``); on the
#: command line they are flags. Each keyword's flag, per command where they differ (a
#: command without an entry keeps the keyword: it has no such flag).
KEYWORD_FLAGS: dict[str, dict[str, str]] = {
    "overwrite=True": {"undistort-images": "--overwrite", "distort-images": "--overwrite"},
    "camera_format=": {"undistort-images": "--camera-format", "distort-images": "--camera-format"},
    "fill=": {"undistort-images": "--fill", "distort-images": "--fill"},
    "format=": {
        "info": "--format",
        "undistort-points": "--camera-format",
        "distort-points": "--camera-format",
        "invert": "--camera-format",
        "convert": "--from",
        "calibrate": "--format",
    },
    "image_size=(W, H)": dict.fromkeys(
        ("info", "convert", "undistort-points", "distort-points", "invert"), "--image-size W H"
    ),
    "image_size=": dict.fromkeys(
        ("info", "convert", "undistort-points", "distort-points", "invert"), "--image-size"
    ),
    "crop_factor=": dict.fromkeys(
        ("info", "convert", "undistort-images", "distort-images"), "--crop"
    ),
    "maker=": dict.fromkeys(("info", "convert"), "--maker"),
    # No flag gives calibrate a starting camera: say where the keyword is.
    "or give init=": {"calibrate": "or start from a camera in Python (ld.calibrate, init=)"},
}
#: A Python call that a message suggests for a keyword: on the command line, its flag.
_CALL = re.compile(r"read it with lensdist[\w.]*\(path, (image_size=\(W, H\))\)")
_KEYWORDS = re.compile(
    r"(?<![\w.-])("
    + "|".join(re.escape(k) for k in sorted(KEYWORD_FLAGS, key=len)[::-1])
    # A message that names both ("format= in Python; --format on the command line").
    + r")(?! in Python)"
)


def cli_words(command: str, text: str) -> str:
    """``text`` with the library's keywords replaced by ``command``'s flags
    (``KEYWORD_FLAGS``): "use overwrite=True" → "use --overwrite"."""
    if command in KEYWORD_FLAGS["image_size=(W, H)"]:
        text = _CALL.sub(r"give \1", text)
    return _KEYWORDS.sub(lambda m: KEYWORD_FLAGS[m.group(1)].get(command, m.group(1)), text)


def flush_stdout() -> None:
    # A closed pipe shows up on the flush: let it, here, where main catches it.
    if sys.stdout is not None:
        sys.stdout.flush()


def threads_arg(text: str) -> int:
    """``--threads``: a whole number from 1 to ``MAX_THREADS``."""
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a whole number of threads from 1 to {MAX_THREADS}, got {text!r}"
        ) from None
    if not 1 <= n <= MAX_THREADS:
        raise argparse.ArgumentTypeError(
            f"expected a whole number of threads from 1 to {MAX_THREADS}, got {text}"
        )
    return n


def camera_matrix(values: Sequence[float] | None, flag: str) -> np.ndarray | None:
    if values is None:
        return None
    v = list(values)
    if len(v) == 4:
        fx, fy, cx, cy = v
        K = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
    elif len(v) == 9:
        K = np.array(v, np.float64).reshape(3, 3)
    else:
        raise CliError(f"{flag} takes 4 values (fx fy cx cy) or 9 (row-major 3×3), got {len(v)}")
    # Normalizing divides by fx, fy and fx·fy: a camera whose quotients overflow or vanish
    # maps every point to inf or 0, so refuse it here with the values that do it.
    fx, fy, s, cx, cy = (float(K[i, j]) for i, j in ((0, 0), (1, 1), (0, 1), (0, 2), (1, 2)))
    ok = fx * fy != 0 and all(
        math.isfinite(v) for v in (fx, fy, 1 / fx, 1 / fy, fx * fy, s / (fx * fy), cx / fx, cy / fy)
    )
    if not ok:
        raise CliError(
            f"{flag}: degenerate camera matrix (fx = {fx:g}, fy = {fy:g}, cx = {cx:g}, "
            f"cy = {cy:g}): normalizing through it overflows"
        )
    return K


def input_files(spec: str | None) -> list[str]:
    """The files a command reads for the input ``spec`` (``FILE[#NAME]``, or a folder:
    its files, as a COLMAP model or a Lensfun database), for the same-file guard
    (``lensdist._atomic.refuse_same_file``); nothing is opened."""
    if spec is None or spec == "-":
        return []
    path = spec
    if "#" in spec and not os.path.exists(spec):
        path = spec.rsplit("#", 1)[0]
    if os.path.isdir(path):
        with contextlib.suppress(OSError):
            return [e.path for e in os.scandir(path) if e.is_file()]
        return []
    return [path]


def read_camera(
    spec: str, format: str | None = None, image_size: Sequence[int] | None = None
) -> Camera:
    """``FILE`` or ``FILE#NAME`` (a camera of a file holding several) in any readable format."""
    from ..formats._io import read

    return read(spec, format=format, image_size=image_size)


def add_image_size_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--image-size",
        nargs=2,
        type=int,
        metavar=("W", "H"),
        help="the image size in pixels, for camera files that do not state it "
        "(PhotoModeler's calibration report)",
    )


def add_camera_arg(p: argparse.ArgumentParser, required: bool = False) -> None:
    p.add_argument(
        "--camera",
        metavar="FILE[#NAME]",
        required=required,
        help="a camera file of any readable format (see `lensdist formats`); FILE#NAME picks "
        "one camera of a file that holds several",
    )
    p.add_argument(
        "--camera-format",
        metavar="FORMAT",
        help="the camera file's format, when detection should not decide",
    )
    add_image_size_arg(p)

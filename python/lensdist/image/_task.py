"""One image of a batch, as a task: :class:`ImageTask` (picklable: everything a worker
needs), :func:`process_image` (read, resample through its camera, write atomically; never
raises) and :class:`ImageOutcome`.

Its own module so that the batch (``lensdist.image.batch``, which makes the tasks) and
the Dask runner (``lensdist.image.cluster``, which ships them to workers) both import it
and neither imports the other.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..camera import Camera
from .files import ImageFileError, check_pixels, image_format, image_size, read_image, write_image
from .remap import distort_image, undistort_image

# --- one image ------------------------------------------------------------------------


@dataclass(frozen=True)
class ImageTask:
    """One image of a batch: everything :func:`process_image` needs, picklable."""

    source: str
    output: str
    camera: Camera
    new_camera: Camera
    undistort: bool
    interpolation: str = "bilinear"
    border: str = "constant"
    fill: float = 0.0
    threads: int | None = None
    overwrite: bool = False


@dataclass(frozen=True)
class ImageOutcome:
    """What became of one :class:`ImageTask`: "written", "skipped" (its output exists)
    or "failed" with a one-line ``error`` naming the file."""

    source: str
    output: str
    status: str
    error: str = ""
    seconds: float = 0.0


def one_line(e: BaseException, path: str) -> str:
    """An exception as one line that names ``path``."""
    text = " ".join(str(e).split()) or type(e).__name__
    if isinstance(e, OSError) and e.strerror and not isinstance(e, ImageFileError):
        text = e.strerror
    if path not in text:
        text = f"{path}: {text}"
    return text


def _check_size(task: ImageTask, size: tuple[int, int], meta: Any = None) -> None:
    """Refuses an image whose (width, height) ``size`` is not the camera's; ``meta`` (its
    EXIF orientation) only words the hint for a frame turned by 90°."""
    expected = task.camera.size if task.undistort else task.new_camera.size
    w, h = size
    if (w, h) == expected:
        return
    what = "camera" if task.undistort else "camera of the undistorted images (new_camera)"
    hint = ""
    if (h, w) == expected:
        o = None if meta is None else meta.orientation
        hint = (
            " — the frame turned by 90°: lensdist works on the stored pixels and does not "
            f"apply EXIF orientation{f' ({o})' if o else ''}"
        )
    raise ImageFileError(
        task.source,
        f"the image is {w} × {h} pixels but the {what} is {expected[0]} × {expected[1]}{hint}",
    )


def process_image(task: ImageTask) -> ImageOutcome:
    """Runs one task; never raises an ``Exception`` (a failure is an outcome)."""
    start = time.perf_counter()
    try:
        if not task.overwrite and os.path.lexists(task.output):
            return ImageOutcome(task.source, task.output, "skipped")
        image_format(task.output)  # an unwritable ending fails before any work
        # The header's size first: a 144 MP file given to a 12 MP camera is refused
        # before it is decoded (a turned frame is decoded for its EXIF orientation hint).
        w, h = image_size(task.source)
        check_pixels(task.source, w, h)  # the limit's message first, as read_image gives it
        if (h, w) != (task.camera.size if task.undistort else task.new_camera.size):
            _check_size(task, (w, h))
        image, meta = read_image(task.source)
        # A project's image names may hold folders (COLMAP: left/0001.png): so do outputs.
        os.makedirs(os.path.dirname(task.output) or ".", exist_ok=True)
        _check_size(task, (np.shape(image)[1], np.shape(image)[0]), meta)
        kw: dict[str, Any] = dict(
            interpolation=task.interpolation,
            border=task.border,
            fill=task.fill,
            threads=task.threads,
        )
        if task.undistort:
            out = undistort_image(image, task.camera, task.new_camera, **kw)
        else:
            out = distort_image(image, task.camera, task.new_camera, **kw)
        del image  # not held while the encoder copies the output (docs/images.md, memory)
        write_image(task.output, out, meta)
    except Exception as e:
        return ImageOutcome(
            task.source,
            task.output,
            "failed",
            one_line(e, task.source),
            time.perf_counter() - start,
        )
    return ImageOutcome(task.source, task.output, "written", "", time.perf_counter() - start)


__all__ = ["ImageOutcome", "ImageTask", "one_line", "process_image"]

"""Points in pixels: through a pinhole camera matrix K = [[fx, s, cx], [0, fy, cy], [0, 0, 1]]
to the normalized coordinates models work in, and back (OpenCV's convention: pixel centres
at integer coordinates)."""

from __future__ import annotations

import math
from typing import Any

from .model.arrays import Points, as_camera_matrix
from .model.base import Affine, Model
from .model.info import PointInfo

#: K as ``(fx, s, cx, fy, cy)``: what ``as_camera_matrix`` returns.
Intrinsics = tuple[float, float, float, float, float]


def _to_normalized(k: Intrinsics) -> Affine:
    # K is upper triangular, so its inverse is written out rather than sent to LAPACK
    # (whose thread pool would otherwise start up for a 3×3 matrix).
    fx, s, cx, fy, cy = k
    a = (1 / fx, -s / fx / fy, (s * cy / fy - cx) / fx, 0.0, 1 / fy, -cy / fy)
    if not (math.isfinite(a[1]) and math.isfinite(a[2]) and math.isfinite(a[5])):
        raise ValueError(f"K: its inverse overflows (fx = {fx}, fy = {fy}): not a camera")
    return a


def _to_pixels(k: Intrinsics) -> Affine:
    fx, s, cx, fy, cy = k
    return (fx, s, cx, 0.0, fy, cy)


def undistort_pixels(
    uv: Any,
    K: Any,
    model: Model,
    new_K: Any = None,
    *,
    return_info: bool = False,
    threads: int | None = None,
) -> Points | tuple[Points, PointInfo]:
    """Distorted pixels → ideal pixels: normalize through ``K``, undistort, project
    through ``new_K`` (``K`` when omitted). Like ``cv2.undistortPoints(uv, K, D, P=new_K)``,
    but exact, with NaN and a flag where there is no ideal point."""
    k = as_camera_matrix(K, "K")
    p = k if new_K is None else as_camera_matrix(new_K, "new_K")
    return model._map(
        uv,
        inverse=model.direction == "distortion",
        return_info=return_info,
        threads=threads,
        pre=_to_normalized(k),
        post=_to_pixels(p),
        what="uv",
    )


def distort_pixels(
    uv: Any,
    K: Any,
    model: Model,
    new_K: Any = None,
    *,
    return_info: bool = False,
    threads: int | None = None,
) -> Points | tuple[Points, PointInfo]:
    """Ideal pixels (of ``new_K``, ``K`` when omitted) → distorted pixels of ``K``: the
    inverse of :func:`undistort_pixels`."""
    k = as_camera_matrix(K, "K")
    p = k if new_K is None else as_camera_matrix(new_K, "new_K")
    return model._map(
        uv,
        inverse=model.direction == "correction",
        return_info=return_info,
        threads=threads,
        pre=_to_normalized(p),
        post=_to_pixels(k),
        what="uv",
    )

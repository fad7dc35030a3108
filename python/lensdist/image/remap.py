"""Resampling an image through a map: ``ld.remap``, ``ld.undistort_image``, ``ld.distort_image``.

TEMPORARY: the NumPy/SciPy body below stands in until the Rust kernel lands; the
signatures are the contract.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..camera import Camera
from .maps import MapInfo, distort_map, undistort_map

INTERPOLATIONS = ("nearest", "bilinear", "bicubic", "lanczos3")
BORDERS = ("constant", "replicate", "reflect")


def remap(
    image: Any,
    map: Any,
    interpolation: str = "bilinear",
    border: str = "constant",
    fill: float = 0,
    *,
    threads: int | None = None,
) -> NDArray[Any]:
    """``out[v, u] = image(map[v, u])``: (H, W) or (H, W, C) uint8/uint16/float32 in,
    same dtype and channels out with the map's (H, W)."""
    from scipy import ndimage

    img = np.asarray(image)
    m = np.asarray(map, dtype=np.float32)
    order = {"nearest": 0, "bilinear": 1, "bicubic": 3, "lanczos3": 3}[interpolation]
    planes = img[..., None] if img.ndim == 2 else img
    out = np.empty((*m.shape[:2], planes.shape[2]), img.dtype)
    bad = ~np.isfinite(m).all(axis=-1)
    coords = np.nan_to_num(m[..., ::-1]).transpose(2, 0, 1).astype(np.float64)
    mode = {"constant": "constant", "replicate": "nearest", "reflect": "mirror"}[border]
    for c in range(planes.shape[2]):
        v = ndimage.map_coordinates(planes[..., c].astype(np.float64), coords, order=order,
                                    mode=mode, cval=fill)
        v[bad] = fill
        if img.dtype != np.float32:
            info = np.iinfo(img.dtype)
            v = np.clip(np.rint(v), info.min, info.max)
        out[..., c] = v
    return out[..., 0] if img.ndim == 2 else out


def undistort_image(
    image: Any,
    camera: Camera,
    new_camera: Camera | str | None = None,
    *,
    interpolation: str = "bilinear",
    border: str = "constant",
    fill: float = 0,
    threads: int | None = None,
    return_info: bool = False,
) -> Any:
    """The undistorted image of ``camera``'s ``image`` in the pinhole ``new_camera``
    (an ``ld.Camera``, or "same" / "crop" / "full" for ``ld.new_camera(camera, fit=...)``;
    None = "same")."""
    m, info = undistort_map(camera, _new(camera, new_camera), return_info=True, threads=threads)
    out = remap(image, m, interpolation, border, fill, threads=threads)
    return (out, info) if return_info else out


def distort_image(
    image: Any,
    camera: Camera,
    new_camera: Camera | None = None,
    *,
    interpolation: str = "bilinear",
    border: str = "constant",
    fill: float = 0,
    threads: int | None = None,
    return_info: bool = False,
) -> Any:
    """``camera``'s distorted image of the undistorted ``image`` taken by the pinhole
    ``new_camera`` (None = ``camera.pinhole()``)."""
    m, info = distort_map(camera, new_camera, return_info=True, threads=threads)
    out = remap(image, m, interpolation, border, fill, threads=threads)
    return (out, info) if return_info else out


def _new(camera: Camera, new_camera: Camera | str | None) -> Camera | None:
    if new_camera is None or isinstance(new_camera, Camera):
        return new_camera
    if new_camera == "same":
        return camera.pinhole()
    raise ValueError(f"new_camera: expected an ld.Camera, None or 'same', got {new_camera!r}")


__all__ = ["BORDERS", "INTERPOLATIONS", "MapInfo", "distort_image", "remap", "undistort_image"]

"""Exact undistortion and distortion maps for ``cv2.remap``-style resampling.

A map is an (H, W, 2) float32 array: entry ``[v, u]`` is the (x, y) position, in OpenCV's
pixel convention (the centre of the top-left pixel is (0, 0)), that output pixel (u, v)
takes its value from. ``cv2.remap(img, m[..., 0], m[..., 1], cv2.INTER_LINEAR)`` applies it.

* :func:`undistort_map`: output = the undistorted image of a pinhole ``new_camera``; each
  entry is that ideal pixel's position in the distorted image
  (``camera.distort_pixels([[u, v]], new_camera)``).
* :func:`distort_map`: output = the distorted image of ``camera``; each entry is that
  pixel's position in the undistorted image of ``new_camera``
  (``camera.undistort_pixels([[u, v]], new_camera)``).

Each runs the model's own formula where its direction allows and the exact inverse where it
does not, exactly as the point API does, in the Rust core with threads (row by row: no
float64 grid of the image is built). An entry with no value — past the fold or the domain
of the inverse, past where the model's formula ends — is NaN in both coordinates, and
counted in :class:`MapInfo`. The direct formula is evaluated wherever it is defined (like
``distort_pixels``), even past the fold.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, overload

import numpy as np
from numpy.typing import NDArray

from ..camera import Camera
from ..model.base import Affine
from ..model.registry import describe

Map = NDArray[np.float32]


@dataclass(frozen=True)
class MapInfo:
    """What a map holds: ``n_invalid`` NaN entries (pixels with no source) of
    ``n_pixels``, and whether the model's exact ``inverse`` built it (else its formula)."""

    n_invalid: int
    n_pixels: int
    inverse: bool

    @property
    def valid_fraction(self) -> float:
        return 1.0 - self.n_invalid / self.n_pixels if self.n_pixels else 1.0


@overload
def undistort_map(
    camera: Camera,
    new_camera: Camera | None = ...,
    *,
    return_info: Literal[False] = ...,
    threads: int | None = ...,
) -> Map: ...
@overload
def undistort_map(
    camera: Camera,
    new_camera: Camera | None = ...,
    *,
    return_info: Literal[True],
    threads: int | None = ...,
) -> tuple[Map, MapInfo]: ...
def undistort_map(
    camera: Camera,
    new_camera: Camera | None = None,
    *,
    return_info: bool = False,
    threads: int | None = None,
) -> Map | tuple[Map, MapInfo]:
    """For every pixel of the undistorted image of the pinhole ``new_camera`` (default
    ``camera.pinhole()``; its size gives the map's), its source position in ``camera``'s
    distorted image: an (H, W, 2) float32 array, NaN where there is none. With
    ``return_info``, also a :class:`MapInfo`. ``threads``: None = all cores."""
    target = _target(camera, new_camera, "undistort_map")
    inverse, pre, post = camera._distort_transform(new_camera)
    return _build(camera, target.size, inverse, pre, post, return_info, threads)


@overload
def distort_map(
    camera: Camera,
    new_camera: Camera | None = ...,
    *,
    return_info: Literal[False] = ...,
    threads: int | None = ...,
) -> Map: ...
@overload
def distort_map(
    camera: Camera,
    new_camera: Camera | None = ...,
    *,
    return_info: Literal[True],
    threads: int | None = ...,
) -> tuple[Map, MapInfo]: ...
def distort_map(
    camera: Camera,
    new_camera: Camera | None = None,
    *,
    return_info: bool = False,
    threads: int | None = None,
) -> Map | tuple[Map, MapInfo]:
    """For every pixel of ``camera``'s distorted image (its size gives the map's), its
    position in the undistorted image of the pinhole ``new_camera`` (default
    ``camera.pinhole()``): an (H, W, 2) float32 array, NaN where there is none. With
    ``return_info``, also a :class:`MapInfo`."""
    _target(camera, new_camera, "distort_map")
    inverse, pre, post = camera._undistort_transform(new_camera)
    return _build(camera, camera.size, inverse, pre, post, return_info, threads)


def _target(camera: Camera, new_camera: Camera | None, what: str) -> Camera:
    if not isinstance(camera, Camera):
        raise ValueError(f"{what}: expected an ld.Camera, got {describe(camera)}")
    if new_camera is None:
        return camera.pinhole()
    if not isinstance(new_camera, Camera):
        raise ValueError(f"{what}: new_camera must be an ld.Camera or None, got {new_camera!r}")
    if new_camera.model is not None:
        raise ValueError(
            f"{what}: new_camera must be a pinhole camera (no distortion model); "
            "use new_camera.pinhole()"
        )
    return new_camera


def _build(
    camera: Camera,
    size: tuple[int, int],
    inverse: bool,
    pre: Affine,
    post: Affine,
    return_info: bool,
    threads: int | None,
) -> Map | tuple[Map, MapInfo]:
    w, h = size
    if camera.model is None:
        m = _affine_map(w, h, _compose(post, pre))
        n_invalid = 0
    else:
        m, n_invalid = camera.model._map_image(
            w, h, inverse=inverse, threads=threads, pre=pre, post=post
        )
    if not return_info:
        return m
    return m, MapInfo(n_invalid=n_invalid, n_pixels=w * h, inverse=inverse)


def _compose(outer: Affine, inner: Affine) -> Affine:
    a, b = outer, inner
    return (
        a[0] * b[0] + a[1] * b[3],
        a[0] * b[1] + a[1] * b[4],
        a[0] * b[2] + a[1] * b[5] + a[2],
        a[3] * b[0] + a[4] * b[3],
        a[3] * b[1] + a[4] * b[4],
        a[3] * b[2] + a[4] * b[5] + a[5],
    )


def _affine_map(w: int, h: int, a: Affine) -> Map:
    """A pinhole camera's map: one affine map of every pixel, in float64 then rounded."""
    u = np.arange(w, dtype=np.float64)[None, :]
    v = np.arange(h, dtype=np.float64)[:, None]
    out = np.empty((h, w, 2), np.float32)
    out[..., 0] = a[0] * u + a[1] * v + a[2]
    out[..., 1] = a[3] * u + a[4] * v + a[5]
    return out

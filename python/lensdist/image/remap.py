"""Resampling an image through a map: ``ld.remap``, ``ld.undistort_image``, ``ld.distort_image``.

The kernels are in the Rust core (``crates/lensdist-core/src/remap/``): positions are
used at the float32 precision of the map (OpenCV's fixed-point CV_16SC2 maps, which
``cv2.undistort`` uses, round them to 1/32 px; its float maps do not — measured in
docs/images.md), the GIL is released, threads share the output rows, and the result
does not depend on the thread count. ``undistort_image`` / ``distort_image`` do not
build the (H, W, 2) map: the core computes each chunk's positions right before resampling
it (the "fused" path), which is faster than map + remap and needs no 24 MP map in memory
(see BENCHMARKS.md).
"""

from __future__ import annotations

from typing import Any, Literal, overload

import numpy as np
from numpy.typing import NDArray

from .. import _core
from ..camera import Camera
from ..model.arrays import resolve_threads
from .maps import MapInfo, _affine_map, _compose, _target

INTERPOLATIONS = ("nearest", "bilinear", "bicubic", "lanczos3")
BORDERS = ("constant", "replicate", "reflect")
DTYPES = (np.uint8, np.uint16, np.float32)

#: Keys' cubic convolution parameter: −0.5 is third-order accurate on smooth images (and
#: exact on quadratics); OpenCV's INTER_CUBIC uses −0.75 (``cubic_a=-0.75`` to match it).
KEYS_A = -0.5

Image = NDArray[Any]


def remap(
    image: Any,
    map: Any,
    interpolation: str = "bilinear",
    border: str = "constant",
    fill: float = 0,
    *,
    threads: int | None = None,
    cubic_a: float = KEYS_A,
) -> Image:
    """``out[v, u] = image(map[v, u])`` for every entry of ``map`` ((H, W, 2) (x, y)
    positions in OpenCV's pixel convention, as :func:`ld.undistort_map` gives).

    ``image``: (h, w) or (h, w, C) uint8, uint16 or float32, any strides. The result has
    ``map``'s (H, W), the image's channels and dtype (integers rounded half up and
    saturated). ``interpolation``: "nearest" | "bilinear" | "bicubic" (Keys, ``cubic_a``)
    | "lanczos3"; ``border``: "constant" (``fill``) | "replicate" | "reflect" (OpenCV's
    BORDER_REFLECT, ``fedcba|abcdef``); a NaN position gives ``fill``."""
    img, squeeze = _image(image, "remap")
    m = np.asarray(map)
    if m.ndim != 3 or m.shape[2] != 2:
        raise ValueError(f"remap: map must have shape (H, W, 2), got {m.shape}")
    m = np.ascontiguousarray(m, dtype=np.float32)
    out, _ = _core.remap_image(
        img, m, *_resample(interpolation, cubic_a, border, fill), resolve_threads(threads)
    )
    return out[..., 0] if squeeze else out


@overload
def undistort_image(
    image: Any,
    camera: Camera,
    new_camera: Camera | str | None = ...,
    *,
    interpolation: str = ...,
    border: str = ...,
    fill: float = ...,
    threads: int | None = ...,
    cubic_a: float = ...,
    return_info: Literal[False] = ...,
) -> Image: ...
@overload
def undistort_image(
    image: Any,
    camera: Camera,
    new_camera: Camera | str | None = ...,
    *,
    interpolation: str = ...,
    border: str = ...,
    fill: float = ...,
    threads: int | None = ...,
    cubic_a: float = ...,
    return_info: Literal[True],
) -> tuple[Image, MapInfo]: ...
def undistort_image(
    image: Any,
    camera: Camera,
    new_camera: Camera | str | None = None,
    *,
    interpolation: str = "bilinear",
    border: str = "constant",
    fill: float = 0,
    threads: int | None = None,
    cubic_a: float = KEYS_A,
    return_info: bool = False,
) -> Image | tuple[Image, MapInfo]:
    """The undistorted image of ``image`` (taken by ``camera``, its size) in the pinhole
    ``new_camera``: an ``ld.Camera``, or "same" / "crop" / "full" for
    ``ld.new_camera(camera, fit=..., interpolation=interpolation)``: a crop's every tap
    lies inside the frame, so no pixel mixes in ``fill``); None = "same"
    (``camera.pinhole()``). Equal to
    ``ld.remap(image, ld.undistort_map(camera, new_camera), ...)`` without building the
    map. With ``return_info``, also the :class:`MapInfo` of the positions."""
    target = resolve_new_camera(camera, new_camera, "undistort_image", interpolation)
    img, squeeze = _image(image, "undistort_image", camera)
    inverse, pre, post = camera._distort_transform(target)
    out, n_invalid = _run(
        camera,
        img,
        target.size,
        inverse,
        pre,
        post,
        threads,
        _resample(interpolation, cubic_a, border, fill),
    )
    return _result(out, squeeze, n_invalid, target.size, inverse, return_info)


@overload
def distort_image(
    image: Any,
    camera: Camera,
    new_camera: Camera | str | None = ...,
    *,
    interpolation: str = ...,
    border: str = ...,
    fill: float = ...,
    threads: int | None = ...,
    cubic_a: float = ...,
    return_info: Literal[False] = ...,
) -> Image: ...
@overload
def distort_image(
    image: Any,
    camera: Camera,
    new_camera: Camera | str | None = ...,
    *,
    interpolation: str = ...,
    border: str = ...,
    fill: float = ...,
    threads: int | None = ...,
    cubic_a: float = ...,
    return_info: Literal[True],
) -> tuple[Image, MapInfo]: ...
def distort_image(
    image: Any,
    camera: Camera,
    new_camera: Camera | str | None = None,
    *,
    interpolation: str = "bilinear",
    border: str = "constant",
    fill: float = 0,
    threads: int | None = None,
    cubic_a: float = KEYS_A,
    return_info: bool = False,
) -> Image | tuple[Image, MapInfo]:
    """``camera``'s distorted image (its size) of ``image``, the undistorted image taken
    by the pinhole ``new_camera``: an ``ld.Camera``, or "same" / "crop" / "full" as for
    :func:`undistort_image` (the camera those images were undistorted into; "crop" is
    the crop of ``interpolation``, so give the one they were made with); None = "same".
    The image has its size. Equal to ``ld.remap(image, ld.distort_map(camera, source),
    ...)`` without building the map; pixels with no ideal point (past the fold or the
    domain) get ``fill``."""
    source = resolve_new_camera(camera, new_camera, "distort_image", interpolation)
    img, squeeze = _image(image, "distort_image", source)
    same = new_camera is None or (isinstance(new_camera, str) and new_camera == "same")
    inverse, pre, post = camera._undistort_transform(None if same else source)
    out, n_invalid = _run(
        camera,
        img,
        camera.size,
        inverse,
        pre,
        post,
        threads,
        _resample(interpolation, cubic_a, border, fill),
    )
    return _result(out, squeeze, n_invalid, camera.size, inverse, return_info)


def _run(
    camera: Camera,
    img: Image,
    size: tuple[int, int],
    inverse: bool,
    pre: Any,
    post: Any,
    threads: int | None,
    resample: tuple[str, float, str, float],
) -> tuple[Image, int]:
    w, h = size
    if camera.model is None:
        m = _affine_map(w, h, _compose(post, pre))
        return _core.remap_image(img, m, *resample, resolve_threads(threads))
    return camera.model._remap_image(
        img, w, h, inverse=inverse, threads=threads, pre=pre, post=post, resample=resample
    )


def _result(
    out: Image,
    squeeze: bool,
    n_invalid: int,
    size: tuple[int, int],
    inverse: bool,
    return_info: bool,
) -> Image | tuple[Image, MapInfo]:
    if squeeze:
        out = out[..., 0]
    if not return_info:
        return out
    return out, MapInfo(n_invalid=n_invalid, n_pixels=size[0] * size[1], inverse=inverse)


def _resample(
    interpolation: str, cubic_a: float, border: str, fill: float
) -> tuple[str, float, str, float]:
    if interpolation not in INTERPOLATIONS:
        raise ValueError(
            f"interpolation must be one of {', '.join(INTERPOLATIONS)}, got {interpolation!r}"
        )
    if border not in BORDERS:
        raise ValueError(f"border must be one of {', '.join(BORDERS)}, got {border!r}")
    try:
        f, a = float(fill), float(cubic_a)
    except (TypeError, ValueError):
        raise ValueError(f"fill and cubic_a must be numbers, got {fill!r}, {cubic_a!r}") from None
    if not (np.isfinite(f) and np.isfinite(a)):
        raise ValueError(f"fill and cubic_a must be finite, got {fill!r}, {cubic_a!r}")
    return interpolation, a, border, f


def _image(image: Any, what: str, camera: Camera | None = None) -> tuple[Image, bool]:
    """``image`` as an (h, w, C) view (no copy) and whether it was (h, w)."""
    if not isinstance(image, np.ndarray):
        image = np.asarray(image)
    if image.dtype not in DTYPES:
        raise ValueError(f"{what}: image dtype must be uint8, uint16 or float32, got {image.dtype}")
    if image.ndim not in (2, 3) or 0 in image.shape:
        raise ValueError(f"{what}: image must have shape (H, W) or (H, W, C), got {image.shape}")
    if camera is not None and image.shape[:2] != (camera.height, camera.width):
        raise ValueError(
            f"{what}: image of shape {image.shape} does not match the camera's "
            f"{camera.width} × {camera.height} frame (expected ({camera.height}, "
            f"{camera.width}, ...))"
        )
    if image.ndim == 2:
        return image[:, :, None], True
    return image, False


def resolve_new_camera(
    camera: Camera,
    new_camera: Camera | str | None,
    what: str,
    interpolation: str = "bilinear",
) -> Camera:
    """The pinhole camera of ``camera``'s undistorted images that ``new_camera`` names:
    None or "same" → ``camera.pinhole()``; "crop" / "full" → ``ld.new_camera`` (the crop
    for ``interpolation``'s taps); a pinhole ``ld.Camera`` as is. The one place the batch
    and the one-call API resolve it."""
    if isinstance(new_camera, Camera):
        return _target(camera, new_camera, what)
    if new_camera is None or new_camera == "same":
        return camera.pinhole()
    if new_camera in ("crop", "full"):
        from .new_camera import new_camera as fit_camera

        if interpolation not in INTERPOLATIONS:
            raise ValueError(
                f"interpolation must be one of {', '.join(INTERPOLATIONS)}, got {interpolation!r}"
            )
        return fit_camera(camera, fit=new_camera, interpolation=interpolation)
    raise ValueError(
        f"{what}: new_camera must be an ld.Camera, None, 'same', 'crop' or 'full', "
        f"got {new_camera!r}"
    )


__all__ = ["BORDERS", "INTERPOLATIONS", "KEYS_A", "distort_image", "remap", "undistort_image"]

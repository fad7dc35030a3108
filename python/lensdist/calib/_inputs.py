"""The observations ``calibrate`` takes, checked and put in one layout: per view the
target points (N, 3) with Z = 0 and the image points (N, 2), float64. Every error names
the view (and row) it is about."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

#: A homography has 8 unknowns, two equations per point.
MIN_POINTS = 4

#: A target point's |Z| above this fraction of the target's extent is not on the plane
#: Z = 0 (float64 coordinates written by any tool are exact to ~1e-16 of it).
PLANAR_TOL = 1e-9

#: Points whose second singular value (centred, relative to the first) is below this lie on
#: a line: a view of them determines no homography.
COLLINEAR_TOL = 1e-9


def _array(a: Any, what: str, dims: tuple[int, ...]) -> Array:
    try:
        arr = np.asarray(a)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{what}: expected an array of numbers: {e}") from None
    if arr.dtype.kind not in "fiu":
        raise ValueError(f"{what}: expected numbers, got dtype {arr.dtype}")
    # OpenCV hands points out as (N, 1, 2): accept that column layout too.
    if arr.ndim == 3 and arr.shape[1] == 1:
        arr = arr[:, 0, :]
    if arr.ndim != 2 or arr.shape[1] not in dims:
        want = " or ".join(f"(N, {d})" for d in dims)
        raise ValueError(f"{what}: expected shape {want}, got {arr.shape}")
    # Upcasting float32 detections (OpenCV's) to float64 is exact.
    return np.ascontiguousarray(arr, dtype=np.float64)


def _per_view(points: Any, what: str) -> list[Any] | None:
    """The views of ``points`` as a list, or ``None`` when it is one array for all views."""
    if isinstance(points, np.ndarray):
        return list(points) if points.ndim == 3 and points.shape[1] != 1 else None
    if isinstance(points, list | tuple):
        if not points:
            raise ValueError(f"{what}: no views")
        first = np.asarray(points[0], dtype=object)
        return list(points) if first.ndim >= 2 else None
    raise ValueError(f"{what}: expected a list of (N, 2) arrays, one per view, got {points!r}")


def _finite(arr: Array, what: str) -> None:
    bad = np.flatnonzero(~np.all(np.isfinite(arr), axis=1))
    if bad.size:
        i = int(bad[0])
        raise ValueError(
            f"{what} row {i} is {arr[i].tolist()}: not finite "
            f"({bad.size} such rows; remove them, with their target points)"
        )


def _rank2(p: Array) -> float:
    c = p - p.mean(axis=0)
    s = np.linalg.svd(c, compute_uv=False)
    return float(s[1] / s[0]) if s[0] > 0 else 0.0


def views(object_points: Any, image_points: Any) -> tuple[list[Array], list[Array]]:
    """(target points (N_v, 3), image points (N_v, 2)) per view, checked."""
    imgs_in = _per_view(image_points, "image_points")
    if imgs_in is None:
        imgs_in = [image_points]  # a single view given as one array
    imgs = [_array(p, f"image_points[{v}]", (2,)) for v, p in enumerate(imgs_in)]
    objs_in = _per_view(object_points, "object_points")
    if objs_in is None:
        shared = _array(object_points, "object_points", (2, 3))
        objs = [shared] * len(imgs)
        names = ["object_points"] * len(imgs)
    else:
        if len(objs_in) != len(imgs):
            raise ValueError(
                f"object_points has {len(objs_in)} views but image_points has {len(imgs)}"
            )
        objs = [_array(p, f"object_points[{v}]", (2, 3)) for v, p in enumerate(objs_in)]
        names = [f"object_points[{v}]" for v in range(len(objs))]
    out_obj: list[Array] = []
    for v, (o, i, name) in enumerate(zip(objs, imgs, names, strict=True)):
        if len(o) != len(i):
            raise ValueError(
                f"view {v}: {name} has {len(o)} points but image_points[{v}] has {len(i)}"
            )
        if len(i) < MIN_POINTS:
            raise ValueError(
                f"view {v}: {len(i)} points; a view needs at least {MIN_POINTS} "
                "(its homography has 8 unknowns)"
            )
        _finite(o, name if name == "object_points" else f"view {v}: {name}")
        _finite(i, f"view {v}: image_points[{v}]")
        if o.shape[1] == 2:
            o = np.column_stack([o, np.zeros(len(o))])
        extent = float(np.ptp(o[:, :2], axis=0).max())
        off = np.flatnonzero(np.abs(o[:, 2]) > PLANAR_TOL * max(extent, 1e-300))
        if off.size:
            r = int(off[0])
            raise ValueError(
                f"view {v}: {name} row {r} has Z = {float(o[r, 2])!r}; the target must be planar "
                "with Z = 0 (Zhang's start needs a plane)"
            )
        # One target seen in every view is checked once (an SVD per view adds up).
        seen = bool(out_obj) and o.shape == out_obj[-1].shape and np.array_equal(o, out_obj[-1])
        if not seen and _rank2(o[:, :2]) < COLLINEAR_TOL:
            raise ValueError(
                f"view {v}: the points of {name} are collinear; a planar "
                "target needs points spanning the plane"
            )
        if _rank2(i) < COLLINEAR_TOL:
            raise ValueError(
                f"view {v}: the points of image_points[{v}] are collinear "
                "(the target seen edge-on?)"
            )
        # The same array again for the same target: later steps judge its views at once.
        out_obj.append(out_obj[-1] if seen else o)
    return out_obj, imgs


def image_size(size: Any) -> tuple[int, int]:
    try:
        w, h = size
    except (TypeError, ValueError):
        raise ValueError(f"image_size: expected (width, height), got {size!r}") from None
    ok = all(isinstance(v, int | np.integer) and not isinstance(v, bool) and v > 0 for v in (w, h))
    if not ok:
        raise ValueError(
            f"image_size: expected two positive integers (width, height), got {size!r}"
        )
    return int(w), int(h)


#: Image points this far (px) outside the frame's edges (−0.5 and W − 0.5) are outside it:
#: a detector's corners are inside; a sub-pixel refinement may move an edge corner a
#: fraction of a pixel.
OUTSIDE_PX = 1.0


def outside_image(imgs: list[Array], size: tuple[int, int]) -> list[str]:
    """A warning when image points lie outside the ``size`` (width, height) frame —
    typically W and H swapped, or points of another image size — naming the views."""
    w, h = size
    lo, hi = -0.5 - OUTSIDE_PX, np.array([w, h]) - 0.5 + OUTSIDE_PX
    counts = [int(np.sum(np.any((i < lo) | (i > hi), axis=1))) for i in imgs]
    bad = [(v, n) for v, n in enumerate(counts) if n]
    if not bad:
        return []
    pts = np.concatenate(imgs)
    bottom, top = pts.min(axis=0), pts.max(axis=0)
    swapped = bool(np.all(bottom >= lo) and np.all(top <= np.array([h, w]) - 0.5 + OUTSIDE_PX))
    shown = ", ".join(f"{v} ({n} of {len(imgs[v])})" for v, n in bad[:8])
    return [
        f"image points outside the {w} × {h} image (image_size is (width, height)) in views "
        f"{shown}{', …' if len(bad) > 8 else ''}: u spans {bottom[0]:.1f} to {top[0]:.1f}, "
        f"v {bottom[1]:.1f} to {top[1]:.1f}"
        + (
            f"; image_size ({h}, {w}) would hold them — are width and height swapped?"
            if swapped
            else ""
        )
    ]

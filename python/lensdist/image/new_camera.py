"""``ld.new_camera``: the pinhole camera of an undistorted image — OpenCV's
``getOptimalNewCameraMatrix`` with alpha = 0 ("crop") and alpha = 1 ("full"), computed from
the exact image of the distorted frame's border rather than from a 9 × 9 grid.

The region of ideal points that have a source in the frame is the image of the frame
through the undistortion restricted to where it exists. Its boundary is found by a dense
walk along the frame's pixel-corner border (−0.5 … W − 0.5, every half pixel) through the
exact inverse, each sample checked by a round trip. Where the border lies past the fold (no
ideal position inside the invertible domain), the region is bounded by the fold's circle
instead: the walk's valid runs are joined by arcs of that circle, with each valid/invalid
transition placed by bisection. Where it lies past 90° off the axis (a fisheye), the region
has no bound and is clipped at ``CLIP_HALF_ANGLE_DEG``. Either way ``ValidRegion.warnings``
says so.

Then "crop" is the largest rectangle of the output's pixel centres inside the region of the
frame shrunk by the interpolation's taps (every pixel of ``ld.undistort_map(camera, new)``
has a source whose every tap lies inside the frame, ``TAP_INSET_PX``: a crop never mixes
in the border, so it depends on the kernel), "full" the smallest whose pixel area holds
all of it (every source pixel lands inside the image). The new camera keeps ``camera``'s
fx/fy ratio, has no skew, and each result is verified with the exact point maps along its
border before it is returned.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal, overload

import numpy as np
from numpy.typing import NDArray

from ..camera import Camera
from ..model.info import PointInfo
from ..model.registry import describe

FITS = ("crop", "full", "same")
_TAU = 2 * math.pi

#: The border walk's step along each edge of the distorted frame, in source pixels: two
#: samples a pixel, the four corners and every pixel-centre coordinate among them.
BORDER_STEP_PX = 0.5
#: A "full" camera is verified on the border walked four times more densely than for the
#: fit, so that a bulge of the border between fitting samples is caught.
VERIFY_SUBDIVISIONS = 4
#: Spacing of the samples along the new image's border that verify a crop (new pixels).
VERIFY_STEP_PX = 0.25
#: A point is valid when its ideal point maps back onto it this closely (pixels): the exact
#: inverse agrees to ~1e-11 px, while a correction formula evaluated past its fold lands on
#: another sheet, whose preimage is pixels away.
ROUNDTRIP_TOL_PX = 1e-6
#: Bisection steps that place a valid/invalid transition on the border: 2^-40 of a step.
TRANSITION_BISECTIONS = 40
#: Spacing of the samples along a fold or clip circle, in pixels of the circle's radius.
ARC_STEP_PX = 0.5
#: The samples run this much (relative) inside their circle, where the inverse still exists.
ARC_INSET = 1e-9
#: At most this many samples on one arc (a clip circle of a wide fisheye is long).
MAX_ARC_SAMPLES = 200_000
#: An undistorted image with no bound — border points whose direction lies 90° or more off
#: the axis, which no pinhole image holds — is clipped at this angle off the axis (normalized
#: radius tan 80° = 5.67: a pinhole image stretches the scene radially 1/cos² = 33× there).
CLIP_HALF_ANGLE_DEG = 80.0
#: "crop" fits the frame shrunk by this margin (source pixels), plus ``FLOAT32_ROUNDING``
#: of the largest coordinate four times over, and verifies it at half that: the map is
#: float32, so a source exactly on the frame's edge could round out of it.
CROP_MARGIN_PX = 1e-3
#: How far inside the frame's pixel-corner border (source pixels) a crop's sources stay so
#: that every tap of the interpolation lies in the frame: the N-tap kernels read the pixels
#: ⌊x⌋ − (N/2 − 1) … ⌊x⌋ + N/2 (``crates/lensdist-core/src/remap/taps.rs``), all inside for
#: x ∈ [N/2 − 1, W − N/2), i.e. [0, W − 1) for bilinear (N = 2), [1, W − 2) for bicubic
#: (4), [2, W − 3) for Lanczos-3 (6); "nearest" rounds, so x > −0.5 reads pixel 0. With
#: less, the edge pixels of a crop mix in the border (half fill at x = −0.5, bilinear).
TAP_INSET_PX = {"nearest": 0.0, "bilinear": 0.5, "bicubic": 1.5, "lanczos3": 2.5}
#: Half an ulp of a float32, relative: how far rounding moves a map entry.
FLOAT32_ROUNDING = 2.0**-24
#: "full" fits the region inside the new image shrunk by this margin (new pixels) and
#: verifies it at half that, so border bulges between fitting samples stay inside.
FULL_MARGIN_PX = 1e-3
#: Points of the coarse grid on which the free principal point's crop search starts.
SEARCH_GRID = 25
#: The coarse grid runs on at most this many polygon vertices (every k-th).
SEARCH_COARSE_VERTICES = 1000
#: The pattern search stops when its step is this small relative to the region.
SEARCH_REL_TOL = 1e-8
#: The ROI from the polygon's row spans may grow by this many pixels a side where the
#: exact maps find the next row or column valid: the chords cut inside a curved boundary
#: by far less than a pixel.
ROI_GROW_PX = 2
#: Verification retries of a crop or full camera, each 2× the previous shrink, from 1e-9.
VERIFY_RETRIES = 48


@dataclass(frozen=True)
class ValidRegion:
    """Where the undistorted image of :func:`new_camera`'s result has content, in the new
    camera's pixels.

    - ``polygon``: (N, 2) float64, read-only, the closed boundary (last vertex not repeated)
      of the ideal points that have a source inside the distorted frame: the image of the
      frame's pixel-corner border sampled every half pixel, and, where border points have
      no ideal position, the arc of the fold's circle (or the clip circle) bounding it.
    - ``roi``: (x, y, w, h), the largest axis-aligned block of whole pixels whose centres all
      have a valid source in the frame (OpenCV's ``validPixROI``); (0, 0, W, H) for a crop
      (at ``scale`` ≥ 1).
    - ``n_border``: border samples walked; ``n_invalid_border``: those with no ideal position
      (past the fold, past 90° off the axis, past a pole).
    - ``warnings``: what bounds the region other than the frame, in words.
    """

    polygon: NDArray[np.float64]
    roi: tuple[int, int, int, int]
    n_border: int
    n_invalid_border: int
    warnings: tuple[str, ...]


@overload
def new_camera(
    camera: Camera,
    fit: str = ...,
    scale: float | None = ...,
    size: tuple[int, int] | None = ...,
    center_principal_point: bool = ...,
    *,
    interpolation: str = ...,
    return_region: Literal[False] = ...,
) -> Camera: ...
@overload
def new_camera(
    camera: Camera,
    fit: str = ...,
    scale: float | None = ...,
    size: tuple[int, int] | None = ...,
    center_principal_point: bool = ...,
    *,
    interpolation: str = ...,
    return_region: Literal[True],
) -> tuple[Camera, ValidRegion]: ...
def new_camera(
    camera: Camera,
    fit: str = "crop",
    scale: float | None = None,
    size: tuple[int, int] | None = None,
    center_principal_point: bool = False,
    *,
    interpolation: str = "bilinear",
    return_region: bool = False,
) -> Camera | tuple[Camera, ValidRegion]:
    """The pinhole camera (an ``ld.Camera`` without a model) of ``camera``'s undistorted
    image.

    - ``fit="crop"``: the largest image with only valid pixels: every pixel of
      ``ld.undistort_map(camera, new)`` has a source inside the distorted frame, and every
      tap that ``interpolation`` reads there lies inside it too, so that no output pixel
      mixes in the border (``TAP_INSET_PX``; OpenCV's alpha = 0);
    - ``fit="full"``: every source pixel kept: each point of the distorted frame that has an
      ideal position lands inside the new image (alpha = 1);
    - ``fit="same"``: ``camera``'s own K (``camera.pinhole()``), rescaled to ``size``.

    ``scale`` multiplies the focal length so chosen (a zoom about the image centre: > 1
    narrower, < 1 wider; None = 1); ``size`` = (W, H) of the new image (``camera.size`` by
    default); ``center_principal_point=True`` puts the principal point at the image centre
    ((W − 1)/2, (H − 1)/2) and fits the image symmetrically about it, else the principal
    point is free (placed where the fit is largest, or smallest for "full"). The new camera
    keeps ``camera``'s fx/fy ratio and has no skew ("same" keeps K as it is).
    ``interpolation``: the kernel the crop is for ("nearest" | "bilinear" | "bicubic" |
    "lanczos3", default "bilinear", as ``ld.undistort_image``); "full" and "same" do not
    depend on it. ``return_region=True`` also returns the :class:`ValidRegion`.
    """
    if not isinstance(camera, Camera):
        raise ValueError(f"new_camera: expected an ld.Camera, got {describe(camera)}")
    if fit not in FITS:
        raise ValueError(f"new_camera: fit must be one of {FITS}, got {fit!r}")
    zoom = 1.0 if scale is None else _positive(scale, "scale")
    out_size = camera.size if size is None else _size(size)
    if not isinstance(center_principal_point, bool):
        raise ValueError(
            f"new_camera: center_principal_point must be True or False, got "
            f"{center_principal_point!r}"
        )
    if interpolation not in TAP_INSET_PX:
        raise ValueError(
            f"new_camera: interpolation must be one of {tuple(TAP_INSET_PX)}, got {interpolation!r}"
        )
    taps = TAP_INSET_PX[interpolation]
    big_w, big_h = out_size
    if fit == "crop" and min(out_size) < 2:
        raise ValueError(
            f"new_camera: a crop needs an image of at least 2 × 2 pixels, got {out_size}"
        )
    if fit == "crop" and min(camera.size) <= 2 * _crop_inset(camera, taps):
        raise ValueError(
            f"new_camera: a {interpolation} crop reads {taps:g} px inside each edge; the "
            f"{camera.width} × {camera.height} frame leaves no pixel for it"
        )
    # The region's exact boundary, from the frame's own border: what "full" holds and what
    # the region describes.
    exact = _boundary(camera, 0.0) if fit == "full" or return_region else None
    if fit == "same":
        new = _same(camera, out_size, zoom, center_principal_point)
    else:
        # The new camera keeps the fx/fy ratio (and the axes' signs) of the old one.
        ratio = abs(camera.fx / camera.fy)
        signs = (math.copysign(1.0, camera.fx), math.copysign(1.0, camera.fy))
        check: Callable[[Camera], bool]
        if fit == "crop":
            # The crop fits the frame shrunk by the margin (see _crop_ok).
            poly = _boundary(camera, _crop_inset(camera, taps)).poly
            # Half-sizes of the new image's pixel-centre rectangle in normalized units for
            # fy = 1: a rectangle of half-size s·half has fy = 1/s, fx = ratio/s.
            half = ((big_w - 1) / (2 * ratio), (big_h - 1) / 2)
            centre, s = _crop_rect(poly, half, center_principal_point)

            def check(new: Camera) -> bool:
                return _crop_ok(camera, new, taps)

        else:
            assert exact is not None
            # The same for the pixel area, less the margin, that must hold the region.
            m = FULL_MARGIN_PX
            half = ((big_w - 2 * m) / (2 * ratio), (big_h - 2 * m) / 2)
            centre, s = _full_rect(exact.poly, half, center_principal_point)
            dense = _dense(camera, exact)

            def check(new: Camera) -> bool:
                inside = _in_frame(new.from_normalized(dense), new.size, FULL_MARGIN_PX / 2)
                return bool(inside.all())

        make = _maker(camera, out_size, ratio, signs, centre, center_principal_point)
        for k in range(VERIFY_RETRIES + 1):
            # A crop is shrunk (f up), a full image widened (f down), about its centre.
            grow = 0.0 if k == 0 else 1e-9 * 2.0 ** (k - 1)
            f = (1 + grow) / s if fit == "crop" else 1 / (s * (1 + grow))
            if check(make(f)):
                break
        else:  # pragma: no cover - the fit is built to pass; failing it is a bug
            raise RuntimeError(f"new_camera: could not verify the {fit} camera of {camera.name!r}")
        new = make(f * zoom)
    if not return_region:
        return new
    assert exact is not None
    return new, _region(camera, new, exact)


# --- the region's boundary ---------------------------------------------------------------


@dataclass(frozen=True)
class _Boundary:
    """The region's boundary in normalized ideal coordinates (K⁻¹ of ``camera``)."""

    poly: NDArray[np.float64]
    n_border: int
    n_invalid: int
    warnings: tuple[str, ...]
    #: The walk's samples (distorted pixels), which are valid, and the clip radius if any.
    walk: NDArray[np.float64]
    valid: NDArray[np.bool_]
    clip: float | None


def _walk(w: int, h: int, inset: float, step: float) -> NDArray[np.float64]:
    """The frame's border shrunk by ``inset``, one closed loop (corners once): top left to
    right, right edge down, bottom right to left, left edge up — increasing angle about any
    inner point in pixel coordinates (y down)."""
    x0, x1, y0, y1 = -0.5 + inset, w - 0.5 - inset, -0.5 + inset, h - 0.5 - inset
    nx = max(1, math.ceil((x1 - x0) / step))
    ny = max(1, math.ceil((y1 - y0) / step))
    xs = np.linspace(x0, x1, nx + 1)
    ys = np.linspace(y0, y1, ny + 1)
    return np.concatenate(
        [
            np.column_stack([xs[:-1], np.full(nx, y0)]),
            np.column_stack([np.full(ny, x1), ys[:-1]]),
            np.column_stack([xs[:0:-1], np.full(nx, y1)]),
            np.column_stack([np.full(ny, x0), ys[:0:-1]]),
        ]
    )


def _with_info(res: Any) -> tuple[NDArray[np.float64], PointInfo]:
    assert isinstance(res, tuple)
    return res[0], res[1]


def _ideal(
    camera: Camera, q: NDArray[np.float64], clip: float | None
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Distorted pixels → (normalized ideal points, valid): the exact undistortion, valid
    where it converged and maps back onto the point, and inside the clip radius if any."""
    if len(q) == 0:
        return np.empty((0, 2)), np.zeros(0, bool)
    p, info = _with_info(camera.undistort_pixels(q, return_info=True))
    ok = info.converged & np.isfinite(p).all(axis=-1)
    p = np.where(ok[:, None], p, 0.0)
    if camera.model is not None:
        back = np.asarray(camera.distort_pixels(p))
        ok &= np.hypot(*(back - q).T) <= ROUNDTRIP_TOL_PX
    n = camera.to_normalized(p)
    if clip is not None:
        ok &= np.hypot(*n.T) < clip
    n[~ok] = np.nan
    return n, ok


def _in_frame(q: NDArray[np.float64], size: tuple[int, int], inset: float) -> NDArray[np.bool_]:
    w, h = size
    lo = -0.5 + inset
    with np.errstate(invalid="ignore"):
        return (
            (q[:, 0] >= lo)
            & (q[:, 0] <= w - 0.5 - inset)
            & (q[:, 1] >= lo)
            & (q[:, 1] <= h - 0.5 - inset)
        )


@dataclass(frozen=True)
class _Circle:
    """The circle that bounds the region where the border has no ideal position: the
    fold's (``"fold"``, in the model's coordinates: ideal ones for a distortion model,
    distorted ones for a correction model) or the clip circle (``"clip"``, normalized)."""

    kind: str
    radius: float
    points: Callable[[NDArray[np.float64]], tuple[NDArray[np.float64], NDArray[np.bool_]]]
    angle: Callable[[NDArray[np.float64], NDArray[np.float64]], NDArray[np.float64]]
    #: +1 when the border walk turns the circle's angle up, −1 when down.
    sign: float
    #: The radius in source pixels (for the arcs' sampling).
    radius_px: float
    #: The circle's centre in source pixels, about which the walk's turning is measured.
    centre_px: tuple[float, float]


def _circle(camera: Camera, inset: float) -> _Circle | None:
    m = camera.model
    if m is None:
        return None
    R = m.invertible_radius
    c = np.zeros(2) if m.center is None else np.asarray(m.center, float)
    a = camera._model_affine()
    # The walk turns its angle up in pixels; the pixel → model map keeps or flips that.
    model_sign = math.copysign(1.0, a[0] * a[4] - a[1] * a[3])
    model_px = R / min(camera.model_scale())
    cpx = camera.from_model(c[None])[0]
    model_centre = (float(cpx[0]), float(cpx[1]))

    def ring(theta: NDArray[np.float64], r: float) -> NDArray[np.float64]:
        return np.column_stack([np.cos(theta), np.sin(theta)]) * (r * (1 - ARC_INSET))

    if math.isfinite(R) and m.direction == "distortion":
        # Past the fold of a distortion model the inverse has no preimage: its domain is
        # the disk of radius R in ideal model coordinates, so the region ends on its circle.
        def points(theta: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
            p = camera.from_model(c + ring(theta, R))
            q = np.asarray(camera.distort_pixels(p))
            ok = np.isfinite(q).all(axis=-1) & _in_frame(q, camera.size, inset)
            return camera.to_normalized(p), ok

        def angle(q: NDArray[np.float64], n: NDArray[np.float64]) -> NDArray[np.float64]:
            d = camera.to_model(camera.from_normalized(n)) - c
            return np.arctan2(d[:, 1], d[:, 0])

        return _Circle("fold", R, points, angle, model_sign, model_px, model_centre)
    if math.isfinite(R):
        # A correction model's formula folds in the distorted image: the points of the frame
        # past radius R there have no ideal position on the sheet its inverse comes back to.
        def points(theta: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
            q = camera.from_model(c + ring(theta, R))
            p = np.asarray(camera.undistort_pixels(q))
            ok = np.isfinite(p).all(axis=-1) & _in_frame(q, camera.size, inset)
            return camera.to_normalized(np.where(ok[:, None], p, 0.0)), ok

        def angle(q: NDArray[np.float64], n: NDArray[np.float64]) -> NDArray[np.float64]:
            d = camera.to_model(q) - c
            return np.arctan2(d[:, 1], d[:, 0])

        return _Circle("fold", R, points, angle, model_sign, model_px, model_centre)
    if m.direction == "distortion":
        # No fold, yet points without an ideal position: the formula saturates (a fisheye's
        # 90°), so the region has no bound. It is clipped at a fixed angle off the axis.
        rho = math.tan(math.radians(CLIP_HALF_ANGLE_DEG))

        def points(theta: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
            n = ring(theta, rho)
            q = np.asarray(camera.distort_pixels(camera.from_normalized(n)))
            ok = np.isfinite(q).all(axis=-1) & _in_frame(q, camera.size, inset)
            return n, ok

        def angle(q: NDArray[np.float64], n: NDArray[np.float64]) -> NDArray[np.float64]:
            return np.arctan2(n[:, 1], n[:, 0])

        k_sign = math.copysign(1.0, camera.fx * camera.fy)
        rho_px = rho * max(abs(camera.fx), abs(camera.fy))
        return _Circle("clip", rho, points, angle, k_sign, rho_px, (camera.cx, camera.cy))
    return None


def _boundary(camera: Camera, inset: float) -> _Boundary:
    """The boundary of the region of ideal points with a source in the frame shrunk by
    ``inset`` (normalized coordinates), from the border walk and, where the walk has no
    ideal position, arcs of the bounding circle."""
    q = _walk(*camera.size, inset, BORDER_STEP_PX)
    n, ok = _ideal(camera, q, None)
    n_invalid = int((~ok).sum())
    warnings: list[str] = []
    circle = _circle(camera, inset) if n_invalid else None
    clip = None
    if n_invalid:
        share = f"{n_invalid} of {len(q)} samples of the frame's border"
        if circle is None:
            warnings.append(
                f"{share} have no ideal position (the model's formula ends there); the "
                "region's boundary bridges them with straight segments"
            )
        elif circle.kind == "fold":
            assert camera.model is not None
            where = "ideal" if camera.model.direction == "distortion" else "distorted"
            warnings.append(
                f"{share} lie past the fold (invertible radius {circle.radius:.6g} in "
                f"{where} {camera.units} coordinates): the region is bounded there by the "
                "fold's circle, and those source pixels have no place in any undistorted image"
            )
        else:
            clip = circle.radius
            n, ok = _ideal(camera, q, clip)
            warnings.append(
                f"{share} have no ideal position (90° or more off the axis, where a pinhole "
                f"image ends): the region has no bound and is clipped at "
                f"{CLIP_HALF_ANGLE_DEG:g}° off the axis (normalized radius {clip:.6g})"
            )
    if ok.all():
        return _Boundary(n, len(q), n_invalid, tuple(warnings), q, ok, clip)
    if not ok.any():
        if circle is None:
            raise ValueError(
                f"new_camera: no point of the border of {camera.name or 'the camera'!r}'s "
                "frame has an ideal position"
            )
        # The whole border lies outside: the region is the disk, as far as the frame holds it.
        arc = _arc(circle, 0.0, 2 * math.pi, interior=False)
        if len(arc) < 3:
            raise ValueError(f"new_camera: {camera.name or 'the camera'!r} has no valid region")
        return _Boundary(arc, len(q), n_invalid, tuple(warnings), q, ok, clip)

    # Rotate the loop so that it starts a valid run; then runs alternate valid, invalid,
    # and the last sample is invalid.
    first = int(np.flatnonzero(ok & ~np.roll(ok, 1))[0])
    q, n, ok = np.roll(q, -first, axis=0), np.roll(n, -first, axis=0), np.roll(ok, -first)
    change = np.flatnonzero(ok != np.roll(ok, -1))  # the last index of each run
    ends = change[0::2]
    starts = np.concatenate([[0], change[1::2][:-1] + 1])
    # Each transition between a valid and an invalid sample, placed by bisection.
    exit_q, exit_n = _bisect(camera, q[ends], q[ends + 1], clip)
    entry_q, entry_n = _bisect(camera, q[starts], q[starts - 1], clip)
    if circle is not None:
        # How far the walk turns about the circle's centre from each sample to the next:
        # an arc's angle is only known modulo a turn, and an invalid run's own turning
        # says which (a short run gets a short arc, not the rest of the circle).
        d = np.arctan2(q[:, 1] - circle.centre_px[1], q[:, 0] - circle.centre_px[0])
        turn = np.concatenate([[0.0], np.cumsum((np.diff(d, append=d[:1]) + np.pi) % _TAU - np.pi)])
    pieces = []
    for i, (a, b) in enumerate(zip(starts, ends, strict=True)):
        pieces += [entry_n[i : i + 1], n[a : b + 1], exit_n[i : i + 1]]
        if circle is not None:
            j = (i + 1) % len(ends)
            t0 = float(circle.angle(exit_q[i : i + 1], exit_n[i : i + 1])[0])
            t1 = float(circle.angle(entry_q[j : j + 1], entry_n[j : j + 1])[0])
            run = turn[starts[j] if j else len(q)] - turn[b]
            raw = circle.sign * (t1 - t0)
            span = max(0.0, run + (raw - run + np.pi) % _TAU - np.pi)
            pieces.append(_arc(circle, t0, span, interior=True))
    return _Boundary(np.concatenate(pieces), len(q), n_invalid, tuple(warnings), q, ok, clip)


def _bisect(
    camera: Camera, good: NDArray[np.float64], bad: NDArray[np.float64], clip: float | None
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """For each pair of a valid and an invalid border point, the valid point nearest the
    transition on the segment between them: (distorted pixels, normalized ideal point)."""
    good, bad = good.copy(), bad.copy()
    for _ in range(TRANSITION_BISECTIONS):
        mid = 0.5 * (good + bad)
        _, ok = _ideal(camera, mid, clip)
        good[ok] = mid[ok]
        bad[~ok] = mid[~ok]
    n, ok = _ideal(camera, good, clip)
    assert ok.all()
    return good, n


def _arc(circle: _Circle, t0: float, span: float, interior: bool) -> NDArray[np.float64]:
    """Normalized points of the circle from angle ``t0`` over ``span`` in the walk's sense,
    where the frame holds their source: without the ends (``interior``), or from t0 on."""
    k = min(MAX_ARC_SAMPLES, max(2, math.ceil(span * circle.radius_px / ARC_STEP_PX)))
    t = np.arange(1, k) / k if interior else np.arange(k) / k
    n, ok = circle.points(t0 + circle.sign * span * t)
    return n[ok]


# --- fitting the rectangle ---------------------------------------------------------------


def _linf(
    A: NDArray[np.float64], D: NDArray[np.float64], C: NDArray[np.float64]
) -> NDArray[np.float64]:
    """For each centre of ``C`` (K, 2), the L∞ distance to the nearest of the segments
    A + t·D, t ∈ [0, 1] ((M, 2) each): the half-size of the largest square about the centre
    that none of them enters."""
    out = np.full(len(C), np.inf)
    if len(A) == 0:
        return out
    chunk = max(1, 2_000_000 // len(A))
    dx, dy = D[None, :, 0], D[None, :, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        for i in range(0, len(C), chunk):
            c = C[i : i + chunk]
            ax = A[None, :, 0] - c[:, None, 0]
            ay = A[None, :, 1] - c[:, None, 1]
            # max(|ax + t dx|, |ay + t dy|) is convex in t: its minimum on [0, 1] lies at an
            # end, where either term vanishes, or where the two are equal.
            best = np.maximum(np.abs(ax), np.abs(ay))
            # (A 0/0 candidate is NaN, which fmin passes over.)
            for t in (-ax / dx, -ay / dy, -(ax - ay) / (dx - dy), -(ax + ay) / (dx + dy)):
                tt = np.clip(t, 0.0, 1.0)
                np.fmin(best, np.maximum(np.abs(ax + tt * dx), np.abs(ay + tt * dy)), out=best)
            np.fmin(best, np.maximum(np.abs(ax + dx), np.abs(ay + dy)), out=best)
            out[i : i + chunk] = best.min(axis=1)
    return out


def _segments(P: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    return P, np.roll(P, -1, axis=0) - P


def _inside(P: NDArray[np.float64], C: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Even-odd point-in-polygon for each centre of ``C``."""
    x0, y0 = P[:, 0], P[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    out = np.empty(len(C), bool)
    chunk = max(1, 2_000_000 // max(1, len(P)))
    with np.errstate(divide="ignore", invalid="ignore"):
        for i in range(0, len(C), chunk):
            cx, cy = C[i : i + chunk, 0:1], C[i : i + chunk, 1:2]
            crosses = (y0 > cy) != (y1 > cy)
            xi = x0 + (cy - y0) * (x1 - x0) / (y1 - y0)
            out[i : i + chunk] = (crosses & (cx < xi)).sum(axis=1) % 2 == 1
    return out


def _crop_rect(
    poly: NDArray[np.float64], half: tuple[float, float], centred: bool
) -> tuple[NDArray[np.float64], float]:
    """(centre, s) of the largest rectangle of half-size s·``half`` about ``centre`` inside
    the polygon (normalized coordinates); the centre is the origin when ``centred``."""
    scale = np.asarray(half)
    P = poly / scale  # the rectangle becomes a square of half-size s
    A, D = _segments(P)
    if centred:
        c = np.zeros((1, 2))
        if not _inside(P, c)[0]:
            raise ValueError(
                "new_camera: the principal point has no source in the frame, so no crop "
                "is centred on it (use center_principal_point=False)"
            )
        return c[0], float(_linf(A, D, c)[0])
    # The largest square's centre: the best of a coarse grid over the region, then a
    # pattern search, first on the distances to the vertices (cheap, and within a
    # segment's length of the true ones) and, once its step is that small, to the segments.
    lo, hi = P.min(axis=0), P.max(axis=0)
    extent = float(max(hi - lo))
    seg_len = float(np.abs(D).max())
    thin = P[:: max(1, len(P) // SEARCH_COARSE_VERTICES)]
    g = (np.arange(SEARCH_GRID) + 0.5) / SEARCH_GRID
    grid = np.stack(np.meshgrid(lo[0] + g * (hi[0] - lo[0]), lo[1] + g * (hi[1] - lo[1])), -1)
    grid = grid.reshape(-1, 2)
    grid = grid[_inside(thin, grid)]
    if len(grid) == 0:
        grid = P.mean(axis=0, keepdims=True)
    c = grid[int(np.argmax(_vertex_linf(thin, grid)))]
    dirs = np.array([[1, 0], [-1, 0], [0, 1], [0, -1], [1, 1], [1, -1], [-1, 1], [-1, -1]], float)
    x0, x1 = np.minimum(A[:, 0], A[:, 0] + D[:, 0]), np.maximum(A[:, 0], A[:, 0] + D[:, 0])
    y0, y1 = np.minimum(A[:, 1], A[:, 1] + D[:, 1]), np.maximum(A[:, 1], A[:, 1] + D[:, 1])

    def within(c: NDArray[np.float64], idx: NDArray[np.intp], r: float) -> NDArray[np.intp]:
        """The segments of ``idx`` whose bounding box lies within L∞ distance r of c."""
        gx = np.maximum(x0[idx] - c[0], c[0] - x1[idx])
        gy = np.maximum(y0[idx] - c[1], c[1] - y1[idx])
        return idx[(gx <= r) & (gy <= r)]

    step = extent / SEARCH_GRID
    every = np.arange(len(A))
    ref_c, ref_t, pool = c, -1.0, every
    for exact in (False, True):
        best = float(_linf(A, D, c[None])[0] if exact else _vertex_linf(A, c[None])[0])
        stop = SEARCH_REL_TOL * extent if exact else seg_len
        if exact:
            step = min(step, 2 * seg_len)
        streak = 0
        while step > stop:
            # A candidate within `step` of c is at most best + step from the boundary, so
            # only the segments whose bounding box lies within best + 2·step can be nearest.
            # They are picked from a pool kept while c stays near where it was drawn.
            need = best + 2 * step
            drift = float(np.abs(c - ref_c).max())
            if need + drift > ref_t or ref_t > 4 * need:
                ref_c, ref_t = c, need + 4 * step
                pool = within(c, every, ref_t)
            near = within(c, pool, need)
            cand = c + step * dirs
            dc = _linf(A[near], D[near], cand) if exact else _vertex_linf(A[near], cand)
            if step >= best:  # a move this long could leave the region
                dc = np.where(_inside(P, cand), dc, -np.inf)
            k = int(np.argmax(dc))
            if dc[k] > best * (1 + 1e-12):
                c, best = cand[k], float(dc[k])
                # Along a ridge the moves repeat: a second success in a row doubles the step.
                streak += 1
                if streak >= 2:
                    step = min(2 * step, extent / SEARCH_GRID)
            else:
                streak = 0
                step /= 2
    # Where the optimum is a plateau (a rectangle held by two opposite sides only may slide
    # along them), the middle of the plateau: the crop of a symmetric lens is symmetric.
    for axis in (0, 1):
        c = _middle(A, D, c, best, axis)
    best = min(best, float(_linf(A, D, c[None])[0]))
    return c * scale, best


def _vertex_linf(P: NDArray[np.float64], C: NDArray[np.float64]) -> NDArray[np.float64]:
    """For each centre of ``C``, the L∞ distance to the nearest vertex of ``P``."""
    out = np.full(len(C), np.inf)
    chunk = max(1, 4_000_000 // max(1, len(P)))
    for i in range(0, len(C) if len(P) else 0, chunk):
        c = C[i : i + chunk]
        dx = np.abs(P[None, :, 0] - c[:, None, 0])
        dy = np.abs(P[None, :, 1] - c[:, None, 1])
        out[i : i + chunk] = np.maximum(dx, dy, out=dx).min(axis=1)
    return out


def _middle(
    A: NDArray[np.float64], D: NDArray[np.float64], c: NDArray[np.float64], best: float, axis: int
) -> NDArray[np.float64]:
    """``c`` moved along ``axis`` to the middle of the stretch over which the square of
    half-size ``best`` slides without meeting a segment A + t·D."""
    other = 1 - axis
    # Each segment's piece level with the square (the touching sides themselves excluded).
    b = best * (1 - 1e-9)
    a0, d0 = A[:, other] - c[other], D[:, other]
    with np.errstate(divide="ignore", invalid="ignore"):
        ta, tb = (-b - a0) / d0, (b - a0) / d0
    level = np.abs(a0) < b
    t0 = np.where(d0 != 0, np.minimum(ta, tb), np.where(level, 0.0, np.inf))
    t1 = np.where(d0 != 0, np.maximum(ta, tb), np.where(level, 1.0, -np.inf))
    t0, t1 = np.maximum(t0, 0.0), np.minimum(t1, 1.0)
    keep = t0 < t1
    x0 = A[keep, axis] + t0[keep] * D[keep, axis] - c[axis]
    x1 = A[keep, axis] + t1[keep] * D[keep, axis] - c[axis]
    lo, hi = np.minimum(x0, x1), np.maximum(x0, x1)
    if ((lo <= 0) & (hi >= 0)).any():  # already touching level with its centre: stay
        return c
    ahead = float(lo[lo > 0].min(initial=np.inf)) - best
    behind = float((-hi[hi < 0]).min(initial=np.inf)) - best
    if not (math.isfinite(ahead) and math.isfinite(behind)):
        return c
    e = np.zeros(2)
    e[axis] = 0.5 * (max(ahead, 0.0) - max(behind, 0.0))
    return c + e


def _full_rect(
    poly: NDArray[np.float64], half: tuple[float, float], centred: bool
) -> tuple[NDArray[np.float64], float]:
    """(centre, s) of the smallest rectangle of half-size (s·half) holding the polygon."""
    lo, hi = poly.min(axis=0), poly.max(axis=0)
    if centred:
        c = np.zeros(2)
        ext = np.maximum(np.abs(lo), np.abs(hi))
    else:
        c = (lo + hi) / 2
        ext = (hi - lo) / 2
    return c, float(max(ext[0] / half[0], ext[1] / half[1]))


def _maker(
    camera: Camera,
    size: tuple[int, int],
    ratio: float,
    signs: tuple[float, float],
    centre: NDArray[np.float64],
    centred: bool,
) -> Callable[[float], Camera]:
    """f ↦ the camera with fy = f (fx = ratio·f, the axes' signs kept) whose image centre
    shows the normalized point ``centre``."""
    w, h = size

    def make(f: float) -> Camera:
        fx, fy = signs[0] * ratio * f, signs[1] * f
        if centred:
            cx, cy = (w - 1) / 2, (h - 1) / 2
        else:
            cx, cy = (w - 1) / 2 - fx * centre[0], (h - 1) / 2 - fy * centre[1]
        return Camera(size, fx, fy, cx, cy, name=camera.name)

    return make


def _same(camera: Camera, size: tuple[int, int], zoom: float, centred: bool) -> Camera:
    if size == camera.size and zoom == 1.0 and not centred:
        return camera.pinhole()
    w, h = size
    sx, sy = w / camera.width, h / camera.height
    # Resizing scales about the pixel-corner origin (−0.5, −0.5), where the frames meet.
    fx, fy, skew = camera.fx * sx, camera.fy * sy, camera.skew * sx
    cx, cy = (camera.cx + 0.5) * sx - 0.5, (camera.cy + 0.5) * sy - 0.5
    mx, my = (w - 1) / 2, (h - 1) / 2
    if centred:
        cx, cy = mx, my
    cx, cy = mx + (cx - mx) * zoom, my + (cy - my) * zoom
    return Camera(size, fx * zoom, fy * zoom, cx, cy, skew * zoom, name=camera.name)


# --- verification ------------------------------------------------------------------------


def _rect_border(x0: float, y0: float, x1: float, y1: float, step: float) -> NDArray[np.float64]:
    """Points along the border of [x0, x1] × [y0, y1], every ``step`` at most, corners and
    every integer coordinate included (a pixel-centre rectangle's pixels)."""

    def line(a: float, b: float) -> NDArray[np.float64]:
        k = max(1, math.ceil((b - a) / step))
        return np.unique(np.concatenate([np.linspace(a, b, k + 1), np.arange(math.ceil(a), b)]))

    xs, ys = line(x0, x1), line(y0, y1)
    return np.concatenate(
        [
            np.column_stack([xs, np.full(len(xs), y0)]),
            np.column_stack([xs, np.full(len(xs), y1)]),
            np.column_stack([np.full(len(ys), x0), ys]),
            np.column_stack([np.full(len(ys), x1), ys]),
        ]
    )


def _sources_ok(
    camera: Camera, new: Camera, p: NDArray[np.float64], inset: float
) -> NDArray[np.bool_]:
    """Whether each ideal pixel ``p`` of ``new`` has a source in the frame (shrunk by
    ``inset``) on the sheet the undistortion comes back from."""
    q, info = _with_info(camera.distort_pixels(p, new, return_info=True))
    ok = info.converged & np.isfinite(q).all(axis=-1) & _in_frame(q, camera.size, inset)
    if camera.model is not None and ok.any():
        # Past the fold a distortion formula lands back in the frame: such a ghost point's
        # undistortion is another point, so the round trip tells it apart.
        back = np.asarray(camera.undistort_pixels(np.where(ok[:, None], q, 0.0), new))
        ok &= np.hypot(*(back - p).T) <= ROUNDTRIP_TOL_PX * max(1.0, abs(new.fx) / abs(camera.fx))
    return ok


def _crop_inset(camera: Camera, taps: float) -> float:
    """How far inside the pixel-corner border the crop is fitted: the kernel's taps
    (``TAP_INSET_PX``) plus the margin for float32 rounding."""
    return taps + _crop_margin(camera)


def _crop_margin(camera: Camera) -> float:
    return CROP_MARGIN_PX + 4 * FLOAT32_ROUNDING * max(camera.size)


def _crop_ok(camera: Camera, new: Camera, taps: float) -> bool:
    # The map's rectangle of pixel centres lies in the (simply connected) region when its
    # border does; sampled every quarter pixel, it must keep half the fitting margin.
    w, h = new.size
    border = _rect_border(0, 0, w - 1, h - 1, VERIFY_STEP_PX)
    return bool(_sources_ok(camera, new, border, taps + _crop_margin(camera) / 2).all())


def _dense(camera: Camera, b: _Boundary) -> NDArray[np.float64]:
    """The boundary's vertices and, between each two valid walk samples, the points at
    1/k … (k − 1)/k of the way (k = ``VERIFY_SUBDIVISIONS``): what a "full" image must hold
    (normalized)."""
    q, ok = b.walk, b.valid
    both = ok & np.roll(ok, -1)
    a, c = q[both], np.roll(q, -1, axis=0)[both]
    t = np.arange(1, VERIFY_SUBDIVISIONS) / VERIFY_SUBDIVISIONS
    mids = (a[None] + t[:, None, None] * (c - a)[None]).reshape(-1, 2)
    n, valid = _ideal(camera, mids, b.clip)
    return np.concatenate([b.poly, n[valid]])


# --- the region ---------------------------------------------------------------------------


def _region(camera: Camera, new: Camera, b: _Boundary) -> ValidRegion:
    poly = new.from_normalized(b.poly)
    poly.setflags(write=False)
    return ValidRegion(
        polygon=poly,
        roi=_roi(camera, new, poly),
        n_border=b.n_border,
        n_invalid_border=b.n_invalid,
        warnings=b.warnings,
    )


def _row_spans(
    poly: NDArray[np.float64], h: int
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """For each pixel row v = 0 … h − 1, the widest span [left, right] of the polygon on
    the line y = v (even-odd rule; left > right where it has none)."""
    left = np.full(h, np.inf)
    right = np.full(h, -np.inf)
    a, b = poly, np.roll(poly, -1, axis=0)
    lo, hi = np.minimum(a[:, 1], b[:, 1]), np.maximum(a[:, 1], b[:, 1])
    # Rows with lo ≤ v < hi: each crossing counted once, horizontal segments never.
    k0 = np.clip(np.ceil(lo), 0, h).astype(np.int64)
    k1 = np.clip(np.ceil(hi), 0, h).astype(np.int64)
    count = np.maximum(k1 - k0, 0)
    if count.sum() == 0:
        return left, right
    seg = np.repeat(np.arange(len(poly)), count)
    first = np.repeat(np.cumsum(count) - count, count)
    rows = k0[seg] + (np.arange(len(seg)) - first)
    t = (rows - a[seg, 1]) / (b[seg, 1] - a[seg, 1])
    x = a[seg, 0] + t * (b[seg, 0] - a[seg, 0])
    order = np.lexsort((x, rows))
    rows, x = rows[order], x[order]
    start = np.searchsorted(rows, rows, side="left")
    pos = np.arange(len(rows)) - start
    pair = np.flatnonzero((pos % 2 == 0) & (np.arange(len(rows)) + 1 < len(rows)))
    pair = pair[rows[np.minimum(pair + 1, len(rows) - 1)] == rows[pair]]
    r, xl, xr = rows[pair], x[pair], x[pair + 1]
    # The widest span of each row: sort by width so the widest is written last.
    by = np.argsort(xr - xl, kind="stable")
    left[r[by]] = xl[by]
    right[r[by]] = xr[by]
    return left, right


def _roi(camera: Camera, new: Camera, poly: NDArray[np.float64]) -> tuple[int, int, int, int]:
    """The largest axis-aligned block of whole pixels of ``new`` whose centres all have a
    source in the frame: from the polygon's row spans, then verified with the exact maps
    (each side that fails moves in by a pixel)."""
    w, h = new.size
    left, right = _row_spans(poly, h)
    with np.errstate(invalid="ignore"):
        lo = np.clip(np.ceil(left), 0, w).astype(np.int64)
        hi = np.clip(np.floor(right), -1, w - 1).astype(np.int64)
    lo[~np.isfinite(left)] = w
    hi[~np.isfinite(right)] = -1
    best = (0, 0, 0, 0)
    best_area = 0
    widest = int(max(0, (hi - lo + 1).max(initial=0)))
    for top in range(h):
        if (h - top) * widest <= best_area:
            break
        if lo[top] > hi[top]:
            continue
        lmax = np.maximum.accumulate(lo[top:])
        rmin = np.minimum.accumulate(hi[top:])
        width = rmin - lmax + 1
        area = np.where(width > 0, width * np.arange(1, h - top + 1), 0)
        k = int(np.argmax(area))
        if area[k] > best_area:
            best_area = int(area[k])
            best = (int(lmax[k]), top, int(width[k]), k + 1)
    x, y, bw, bh = best
    inset = 4 * FLOAT32_ROUNDING * max(camera.size)
    while bw > 0 and bh > 0:
        x1, y1 = x + bw - 1, y + bh - 1
        pts = _rect_border(x, y, x1, y1, 1.0)
        ok = _sources_ok(camera, new, pts, inset)
        if ok.all():
            break
        bad = pts[~ok]
        dx0, dx1 = bool((bad[:, 0] == x).any()), bool((bad[:, 0] == x1).any())
        dy0, dy1 = bool((bad[:, 1] == y).any()), bool((bad[:, 1] == y1).any())
        x, bw = x + dx0, bw - dx0 - dx1
        y, bh = y + dy0, bh - dy0 - dy1
    if bw <= 0 or bh <= 0:
        return (0, 0, 0, 0)
    # The polygon's chords cut slightly inside a curved boundary: a side moves out while
    # its new row or column of pixels is valid too.
    for _ in range(ROI_GROW_PX):
        for side in range(4):
            x1, y1 = x + bw - 1, y + bh - 1
            if side == 0 and x > 0:
                line = np.column_stack([np.full(bh, x - 1.0), np.arange(y, y1 + 1.0)])
            elif side == 1 and x1 < w - 1:
                line = np.column_stack([np.full(bh, x1 + 1.0), np.arange(y, y1 + 1.0)])
            elif side == 2 and y > 0:
                line = np.column_stack([np.arange(x, x1 + 1.0), np.full(bw, y - 1.0)])
            elif side == 3 and y1 < h - 1:
                line = np.column_stack([np.arange(x, x1 + 1.0), np.full(bw, y1 + 1.0)])
            else:
                continue
            if _sources_ok(camera, new, line, inset).all():
                x, bw = (x - 1, bw + 1) if side == 0 else (x, bw + (side == 1))
                y, bh = (y - 1, bh + 1) if side == 2 else (y, bh + (side == 3))
    return (x, y, bw, bh)


# --- arguments -----------------------------------------------------------------------------


def _positive(v: Any, what: str) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float | np.integer | np.floating):
        raise ValueError(f"new_camera: {what} must be a positive number, got {v!r}")
    f = float(v)
    if not (math.isfinite(f) and f > 0):
        raise ValueError(f"new_camera: {what} must be a positive finite number, got {v!r}")
    return f


def _size(size: Any) -> tuple[int, int]:
    try:
        w, h = size
    except (TypeError, ValueError):
        raise ValueError(f"new_camera: size must be (width, height), got {size!r}") from None
    for v in (w, h):
        if isinstance(v, bool) or not isinstance(v, int | np.integer) or v <= 0:
            raise ValueError(f"new_camera: size must be two positive integers, got {size!r}")
    return (int(w), int(h))

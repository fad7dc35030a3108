"""The one validation every ``ld.Camera`` passes, whoever made it (a reader, ``ld.convert``,
a caller): what no camera can be is refused in ``Camera.__post_init__``, so that a file's
reader, the constructor and every command refuse the same cameras with the same words.

The rules (docs/formats.md, "Limits", says them for users):

* the image is 1 … ``MAX_SIZE_PX`` pixels a side, in whole pixels;
* fx, fy, cx, cy and skew are finite, fx and fy positive;
* the principal point lies within ``MAX_PRINCIPAL_OFFSET_PX`` of the frame's centre;
* the frame's farthest corner from the centre of distortion, in the model's units, is a
  radius R whose powers the model computes (r² for every camera, up to the model's
  highest power) are finite, normal floats;
* each parameter of the model, as its term's size at that corner (a parameter in L⁻ⁿ
  times Rⁿ; a dimensionless one as it is), is at most ``MAX_TERM``.

All of it is a few float operations on the frame's corners and the model's parameters
(no evaluation of the model), so it costs a few microseconds per camera.
"""

from __future__ import annotations

import math
import re
import sys
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from .camera import Camera
    from .model.base import Model

#: The largest image side: 2²⁰ = 1,048,576 px is over 70 times the width of a 150 MP
#: medium-format back (14,204 px) and keeps W·H below 2⁴⁰, so pixel counts, grids and
#: maps of any allowed frame are exact in float64 and fit int64 sums.
MAX_SIZE_PX = 2**20

#: How far the principal point may lie from the frame's centre, in pixels (2³⁰, 1024
#: times the largest frame): a tile cut from a huge sensor, or a shifted lens, puts it
#: outside the frame, but past this u − cx rounds pixel coordinates by more than
#: ulp(2³⁰) ≈ 2.4e-7 px — every point of the frame shares its leading digits with cx
#: and the model sees the frame only through its rounding.
MAX_PRINCIPAL_OFFSET_PX = float(2**30)

#: The largest size a model's term may have at the frame's farthest corner (|k| Rⁿ for a
#: parameter in L⁻ⁿ, |k| for a dimensionless one). Real lenses' terms there are of order 1
#: (the largest among the 303 cameras of tests/data's fixtures is 2.3, mrcal's OpenCV8);
#: 1e100 is no lens, yet it keeps the model's value and derivatives near the corner (sums
#: of such terms times R) and their squares and products — the inverse's residual norms
#: and Jacobian determinants — some 1e100 below overflow.
MAX_TERM = 1e100

_LOG_DBL_MAX = math.log(sys.float_info.max)
#: The smallest normal float: below it a power of R has lost digits (or is 0), and the
#: model's radial terms with it.
_LOG_DBL_MIN = math.log(sys.float_info.min)
#: The frame radii whose square is a finite, normal float.
_MIN_R = math.sqrt(sys.float_info.min)
_MAX_R = math.sqrt(sys.float_info.max)

_UNIT = re.compile(r"L\^(-?\d+)")
#: A model's (name, unit) of each parameter → (its highest power of length, at least 2;
#: each parameter's power of length p, unit L^p, 0 for one that does not scale with
#: length: an angle, a dimensionless term); computed once per model layout.
_POWERS: dict[tuple[tuple[str, str], ...], tuple[int, tuple[int, ...]]] = {}


class CameraError(ValueError):
    """A camera no camera can be: ``ValueError`` naming the ``field`` at fault (what a
    reader turns into a ``FormatError`` naming the file and that field)."""

    def __init__(self, field: str, message: str, *, full: bool = True) -> None:
        # ``full=False`` keeps "Camera: …" for a message about two fields at once.
        super().__init__(f"Camera.{field}: {message}" if full else f"Camera: {message}")
        self.field = field
        self.reason = message


def check_size(size: object) -> tuple[int, int]:
    """``size`` as (width, height), whole pixels from 1 to ``MAX_SIZE_PX``."""
    if type(size) is tuple and len(size) == 2:
        w, h = size
        if type(w) is int and type(h) is int and 0 < w <= MAX_SIZE_PX and 0 < h <= MAX_SIZE_PX:
            return size  # the common case, without the conversions below
    s = tuple(size) if isinstance(size, tuple | list | np.ndarray) else ()
    if len(s) == 2:
        a, b = _whole(s[0]), _whole(s[1])
        if a is not None and b is not None and 0 < a <= MAX_SIZE_PX and 0 < b <= MAX_SIZE_PX:
            return (a, b)
    raise CameraError(
        "size",
        f"expected (width, height) in whole pixels from 1 to {MAX_SIZE_PX}, got {_short(size)}",
    )


def _whole(v: object) -> int | None:
    """``v`` as an int when it is a whole number (an int, or a float with no fraction)."""
    if isinstance(v, bool):
        return None
    if isinstance(v, int | np.integer):
        return int(v)
    if isinstance(v, float | np.floating):
        f = float(v)
        return int(f) if math.isfinite(f) and f.is_integer() else None
    return None


def check_frame(cam: Camera) -> None:
    """The principal point, the frame's corners in the model's units and the model's
    terms there (see the module's docstring); ``CameraError`` naming the field at fault."""
    w, h = cam.size
    cx, cy, fx, fy, s = cam.cx, cam.cy, cam.fx, cam.fy, cam.skew
    if abs(cx - (w - 1) / 2) > MAX_PRINCIPAL_OFFSET_PX:
        _far_principal_point("cx", cam)
    if abs(cy - (h - 1) / 2) > MAX_PRINCIPAL_OFFSET_PX:
        _far_principal_point("cy", cam)
    m = cam.model
    c0, c1 = (0.0, 0.0) if m is None or m.center is None else m.center
    # The frame's outer corners (pixel edges, −0.5 … W − 0.5) in the model's coordinates,
    # about the centre of distortion: x0, x1 at the top, x2, x3 at the bottom.
    du0, du1, dv0, dv1 = -0.5 - cx, w - 0.5 - cx, -0.5 - cy, h - 0.5 - cy
    units = cam.units
    if units == "normalized":
        y0, y1 = dv0 / fy, dv1 / fy
        # K⁻¹ with skew, x = (u − cx − s·y)/fx, never forming fx·fy (which may overflow).
        x0, x1 = (du0 - s * y0) / fx, (du1 - s * y0) / fx
        x2, x3 = (du0 - s * y1) / fx, (du1 - s * y1) / fx
    else:
        if units == "mm":
            assert cam.pixel_pitch_mm is not None
            sx, sy = cam.pixel_pitch_mm
        elif units == "scaled":
            assert cam.unit_px is not None
            sx = sy = 1.0 / cam.unit_px
        else:
            sx = sy = 1.0
        y0, y1 = dv0 * sy, dv1 * sy
        x0 = x2 = du0 * sx
        x1 = x3 = du1 * sx
    rx = max(abs(x0 - c0), abs(x1 - c0), abs(x2 - c0), abs(x3 - c0))
    ry = max(abs(y0 - c1), abs(y1 - c1))
    r = math.hypot(rx, ry)
    if not (_MIN_R <= r <= _MAX_R):
        _bad_frame(cam, r, rx, ry, (x0, x1, x2, x3), (y0, y1))
    if m is None:
        return
    terms = m.__dict__.get("_camera_terms")
    if terms is None:
        # Kept on the (frozen) model, outside its fields, like its built kernel.
        terms = m.__dict__["_camera_terms"] = _terms(m)
    top, by_power = terms
    log_r = math.log(r)
    if not (_LOG_DBL_MIN <= top * log_r <= _LOG_DBL_MAX):
        raise CameraError(
            "model",
            f"the frame's farthest corner is {r:.3g} model units ({units}) from the centre: "
            f"r^{top}, the highest power this {m.registry_name} model takes, "
            f"{'overflows' if log_r > 0 else 'underflows'} there",
        )
    for p, v in by_power:
        # The term's size at the corner, |v|·R^(−p) for a parameter in L^p: R^top is a
        # normal float and |p| < top, so the power neither raises nor loses digits.
        if v * r**-p > MAX_TERM:
            _big_term(m, r, p)


def _terms(m: Model) -> tuple[int, tuple[tuple[int, float], ...]]:
    """(the highest power of length the model takes, at least 2; (p, |v|) for each
    parameter v in L^p, p = 0 for one that does not scale with length), kept on the
    model: a model is immutable, and a file's cameras often share one."""
    specs = _specs(m)
    hit = _POWERS.get(specs)
    if hit is None:
        got = [_UNIT.fullmatch(unit) for _, unit in specs]
        powers = tuple(0 if g is None else int(g.group(1)) for g in got)
        hit = (max([2, *(1 - p for p in powers)]), powers)
        _POWERS[specs] = hit
    top, powers = hit
    return top, tuple(zip(powers, map(abs, m.params.tolist()), strict=True))


def _specs(m: Model) -> tuple[tuple[str, str], ...]:
    """The model's (name, unit) of each parameter, as the core gave them."""
    specs = m.__dict__.get("_param_specs")
    if isinstance(specs, tuple):
        return specs
    return tuple(zip(m.param_names, m.param_units, strict=True))


def _far_principal_point(field: str, cam: Camera) -> None:
    raise CameraError(
        field,
        f"the principal point ({cam.cx:.6g}, {cam.cy:.6g}) is more than 2^30 px from the "
        f"centre of the {cam.size[0]} × {cam.size[1]} frame: pixel coordinates lose their "
        "digits there",
    )


def _bad_frame(
    cam: Camera, r: float, rx: float, ry: float, xs: tuple[float, ...], ys: tuple[float, ...]
) -> None:
    big = not r < _MIN_R
    m = cam.model
    if m is not None and m.center is not None and big and _inside(xs, ys):
        field = "model"  # the frame is fine; the centre of distortion is far out
    elif cam.units == "normalized":
        # Too far: the axis that is; too near: the larger focal length.
        field = ("fx" if rx >= ry else "fy") if big else ("fx" if cam.fx >= cam.fy else "fy")
    else:
        field = {"mm": "pixel_pitch_mm", "scaled": "unit_px"}.get(cam.units, "model")
    w, h = cam.size
    raise CameraError(
        field,
        f"the {w} × {h} frame's farthest corner is {r:.3g} model units ({cam.units}) from "
        f"the centre (fx = {cam.fx:.6g}, fy = {cam.fy:.6g}, cx = {cam.cx:.6g}, "
        f"cy = {cam.cy:.6g}): its r² {'overflows' if big else 'underflows'}, so no model "
        "can be evaluated over the frame",
    )


def _inside(xs: tuple[float, ...], ys: tuple[float, ...]) -> bool:
    """Whether the frame's corners alone (about the origin) give a radius with a finite,
    normal square."""
    r = math.hypot(max(abs(x) for x in xs), max(abs(y) for y in ys))
    return _MIN_R <= r <= _MAX_R


def _big_term(m: Model, r: float, p: int) -> None:
    _, powers = _POWERS[_specs(m)]
    name, v = max(
        (
            (n, v)
            for n, q, v in zip(m.param_names, powers, m.params.tolist(), strict=True)
            if q == p
        ),
        key=lambda nv: abs(nv[1]),
    )
    term = f"{name}" if p == 0 else f"{name}·R^{-p} = {abs(v) * r**-p:.3g}"
    raise CameraError(
        "model",
        f"{m.registry_name} {name} = {v:.6g}: its term at the frame's farthest corner "
        f"(R = {r:.3g} model units), |{term}|, is past {MAX_TERM:g} — no lens's; the model "
        "cannot be evaluated over the frame",
    )


def _short(v: object) -> str:
    """A value for a message, cut short (a 309-digit width is not worth printing)."""
    t = repr(v)
    return t if len(t) <= 80 else t[:60] + f"… ({len(t)} characters)"


#: How far inside each bound :func:`frames_pass` stays: NumPy's ``hypot`` and ``log`` may
#: round differently from ``math``'s by an ulp, so a row within this (relative) margin of a
#: bound is left to :func:`check_frame` itself rather than judged by the array version.
_ARRAY_MARGIN = 1e-9


def frames_pass(
    size: tuple[Any, Any],
    fx: Any,
    fy: Any,
    cx: Any,
    cy: Any,
    terms: tuple[int, tuple[int, ...]] | None,
    params: Any,
) -> Any:
    """The rows of many cameras that certainly pass ``Camera.__post_init__``'s checks, as a
    boolean array: a reader of a file of many cameras (COLMAP's 700,000) checks them in
    arrays instead of one camera at a time.

    Every camera is normalized, unskewed, with no centre of distortion, of one model
    layout: ``terms`` is the layout's (top power, power of each parameter) as
    :func:`_terms` finds it (``None``: no model), ``params`` an (N, n) array of its
    parameters. It is the same arithmetic as :func:`check_size` and :func:`check_frame`,
    kept ``_ARRAY_MARGIN`` inside every bound, so a row it passes passes them; a row it
    does not is for the reader to make with ``ld.Camera``, which refuses it with the one
    wording (or, at a bound, accepts it)."""
    w = np.asarray(size[0], np.float64)
    h = np.asarray(size[1], np.float64)
    fx, fy, cx, cy = (np.asarray(v, np.float64) for v in (fx, fy, cx, cy))
    params = np.asarray(params, np.float64)
    ok = (w >= 1) & (w <= MAX_SIZE_PX) & (h >= 1) & (h <= MAX_SIZE_PX)
    with np.errstate(all="ignore"):
        ok &= np.isfinite(fx) & np.isfinite(fy) & np.isfinite(cx) & np.isfinite(cy)
        ok &= (fx > 0) & (fy > 0)
        if params.size:
            ok &= np.isfinite(params).all(axis=1)
        far = MAX_PRINCIPAL_OFFSET_PX * (1 - _ARRAY_MARGIN)
        ok &= (np.abs(cx - (w - 1) / 2) <= far) & (np.abs(cy - (h - 1) / 2) <= far)
        # check_frame's corners, unskewed: x = du / fx, y = dv / fy.
        rx = np.maximum(np.abs(-0.5 - cx), np.abs(w - 0.5 - cx)) / fx
        ry = np.maximum(np.abs(-0.5 - cy), np.abs(h - 0.5 - cy)) / fy
        r = np.hypot(rx, ry)
        ok &= (r >= _MIN_R * (1 + _ARRAY_MARGIN)) & (r <= _MAX_R * (1 - _ARRAY_MARGIN))
        if terms is not None:
            top, powers = terms
            log_r = np.log(r) * top
            slack = _ARRAY_MARGIN * abs(_LOG_DBL_MIN)
            ok &= (log_r >= _LOG_DBL_MIN + slack) & (log_r <= _LOG_DBL_MAX - slack)
            for j, p in enumerate(powers):
                size_at_corner = np.abs(params[:, j]) * r ** float(-p)
                ok &= size_at_corner <= MAX_TERM * (1 - _ARRAY_MARGIN)
    return ok  # (a NaN r fails the range test above)

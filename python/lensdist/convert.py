"""Conversion between any two models over a frame (``ld.convert_model``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ._model import Model, check_direction
from .fit import FitResult, fit
from .frame import Frame


@dataclass(frozen=True)
class Conversion:
    """The converted model and how far it is from the source over the frame: D̄ (RMS),
    D∞ and the 99th percentile of the per-point error, in pixels (in model units when the
    frame has no pixel size). Maps points like the model itself."""

    model: Model
    mean_px: float
    max_px: float
    p99_px: float
    n_points: int
    fit: FitResult

    def distort(self, xy: Any, **kw: Any) -> Any:
        return self.model.distort(xy, **kw)

    def undistort(self, xy: Any, **kw: Any) -> Any:
        return self.model.undistort(xy, **kw)


def convert_model(
    model: Model,
    family: str,
    frame: Frame,
    order: int | None = None,
    direction: str | None = None,
    center: Any = None,
) -> Conversion:
    """Fits ``family`` to ``model`` over ``frame``.

    The frame's grid gives image points P; their ideal positions Q come from the source's
    ``undistort`` (its exact inverse when it is a distortion model). The target, of
    ``direction`` (default: the source's), is fitted so that its own formula maps Q → P
    (distortion) or P → Q (correction). The errors are measured on the target's output:
    image points for a distortion target, ideal points for a correction one, divided by the
    frame's pixel size. ``center`` is passed to ``ld.fit``.
    """
    if not isinstance(model, Model):
        raise TypeError(f"convert_model: expected an lensdist model, got {type(model).__name__}")
    if not isinstance(frame, Frame):
        raise TypeError(f"convert_model: frame: expected an ld.Frame, got {type(frame).__name__}")
    d = check_direction(direction or model.direction)
    p = frame.grid().reshape(-1, 2)
    q = model.undistort(p)
    ok = np.isfinite(q).all(axis=1)
    if not ok.all():
        raise ValueError(
            f"convert_model: {int((~ok).sum())} of {len(p)} frame points have no ideal position "
            "(the frame reaches past the source model's fold); use a smaller frame"
        )
    src, dst = (q, p) if d == "distortion" else (p, q)
    res = fit(family, src, dst, order=order, direction=d, center=center)
    e = res.residuals / frame.pixel
    return Conversion(
        model=res.model,
        mean_px=float(np.sqrt(np.mean(e**2))),
        max_px=float(e.max()),
        p99_px=float(np.percentile(e, 99)),
        n_points=len(p),
        fit=res,
    )

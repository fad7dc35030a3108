"""Conversion between any two models over a frame (``ld.convert_model``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..frame import Frame
from ..model.base import Model, check_direction
from ..model.family import family_of
from .fitter import FitResult, fit
from .minimax import check_criterion, refine_max

#: A max error below this many pixels is the round-off of the maps (a family that holds
#: the source fits it to ~1e-11 px): the minimax criterion leaves such a fit as it is.
ROUND_OFF_PX = 1e-9
#: Grid points the minimax refinement runs on (the result is measured on the full grid):
#: as ``ld.convert``'s fits, dense enough that the fit cannot bend between samples; each
#: of Lawson's passes is a least-squares solve over them, so the full 250,000 would cost
#: seconds per pass.
MINIMAX_POINTS = 20_000


@dataclass(frozen=True)
class Conversion:
    """The converted model and how far it is from the source over the frame: D̄ (RMS),
    D∞ and the 99th percentile of the per-point error, in pixels (in model units when the
    frame has no pixel size). ``fit`` is the fit of ``model``; with the "minimax"
    criterion ``lsq_mean_px`` and ``lsq_max_px`` are the least-squares fit's D̄ and D∞
    it was refined from (``None`` under "lsq"). Maps points like the model itself."""

    model: Model
    mean_px: float
    max_px: float
    p99_px: float
    n_points: int
    fit: FitResult
    criterion: str = "lsq"
    lsq_mean_px: float | None = None
    lsq_max_px: float | None = None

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
    criterion: str = "lsq",
) -> Conversion:
    """Fits ``family`` to ``model`` over ``frame``.

    The frame's grid gives image points P; their ideal positions Q come from the source's
    ``undistort`` (its exact inverse when it is a distortion model). The target, of
    ``direction`` (default: the source's), is fitted so that its own formula maps Q → P
    (distortion) or P → Q (correction). The errors are measured on the target's output:
    image points for a distortion target, ideal points for a correction one, divided by the
    frame's pixel size. ``center`` is passed to ``ld.fit``.

    ``criterion="lsq"`` (the default: D̄, what the self-consistency studies compare)
    keeps ``ld.fit``'s least-squares fit; ``"minimax"`` refines it to the smallest D∞
    (its parameters only: a fitted centre stays where least squares put it) and reports
    the least-squares D̄ and D∞ beside it (the least-squares fit is kept where the
    refinement, run on a subgrid, does not lower D∞ on the full grid). ``ld.convert``,
    whose result is judged by its max error, fits by "minimax" by default.
    """
    crit = check_criterion(criterion, "convert_model")
    if not isinstance(model, Model):
        raise TypeError(f"convert_model: expected a lensdist model, got {type(model).__name__}")
    if not isinstance(frame, Frame):
        raise TypeError(f"convert_model: frame: expected an ld.Frame, got {type(frame).__name__}")
    family_of(family, "convert_model")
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
    lsq_mean = lsq_max = None
    if crit == "minimax":
        lsq_mean, lsq_max = res.mean_error / frame.pixel, res.max_error / frame.pixel
        if res.homography is None:
            p_fit = frame.grid(max_points=MINIMAX_POINTS).reshape(-1, 2)
            q_fit = model.undistort(p_fit)
            s_fit, d_fit = (q_fit, p_fit) if d == "distortion" else (p_fit, q_fit)
            refined = refine_max(res.model, s_fit, d_fit, floor=ROUND_OFF_PX * frame.pixel)
            got = _fit_result(refined, src, dst)
            # Refined on a subgrid, measured on the full one: where it is not better there
            # (or maps a point to NaN), the least-squares fit is kept, as ``ld.convert`` does.
            if got.max_error < res.max_error:
                res = got
    e = res.residuals / frame.pixel
    return Conversion(
        model=res.model,
        mean_px=float(np.sqrt(np.mean(e**2))),
        max_px=float(e.max()),
        p99_px=float(np.percentile(e, 99)),
        n_points=len(p),
        fit=res,
        criterion=crit,
        lsq_mean_px=lsq_mean,
        lsq_max_px=lsq_max,
    )


def _fit_result(model: Model, src: Any, dst: Any) -> FitResult:
    """``model``'s residuals on the pairs, as ``ld.fit`` reports them."""
    res = np.hypot(*(np.asarray(model.direct(src)) - dst).T)
    return FitResult(
        model=model,
        mean_error=float(np.sqrt(np.mean(res**2))),
        max_error=float(res.max()),
        residuals=res,
    )

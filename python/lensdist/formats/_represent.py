"""Making a camera a format can write: exactly when the format's model family holds the
camera's model (same family and direction, a layout that fits, units one scale apart),
otherwise by a fit over the whole image frame (``ld.convert`` reports how faithful it is).

The fit is by the criterion a conversion is judged by: its largest error over the frame
("minimax": the least-squares fit, then its max error lowered by ``ld.fit``'s
``refine_max``), or least squares ("lsq"). The formats' ``represent`` functions take the
camera only, so the criterion travels in a context (:func:`fit_criterion`) that
``ld.convert`` sets around them; outside one it is "minimax"."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

from ..camera import Camera, fidelity
from ..fitting.linear import one_blas_thread
from ..fitting.minimax import check_criterion, refine_max
from ..model.base import Model
from ..model.brown import Brown
from ..model.registry import model as build_model
from ._base import NotRepresentable

#: Grid points a representation is fitted on: dense enough that the fit cannot bend
#: between samples (a 10th-order radial term has ≤ 5 extrema per half-frame), small enough
#: to take well under a second.
FIT_POINTS = 20_000

#: The key of ``Camera.source`` that marks a fitted (not exact) representation.
FITTED = "fitted"
#: A fitted candidate is taken at once when its largest error over the frame is below this
#: (``ld.convert``'s default --max-error); otherwise the next candidate is tried.
FIT_ACCEPT_PX = 0.01
#: Grid points the candidate fits are compared on (``ld.convert`` measures the final one on
#: its full grid).
FIT_COMPARE_POINTS = 20_000
#: A fit whose max error over its grid is below this is exact to the round-off of the
#: maps (a family that holds the source fits it to ~1e-11 px): the minimax criterion
#: leaves it as least squares found it (a step would only move the rounding).
ROUND_OFF_PX = 1e-9

#: The criterion of the fits made in this context (:func:`fit_criterion`).
_CRITERION: ContextVar[str] = ContextVar("lensdist_fit_criterion", default="minimax")


#: The least-squares fits made in a :func:`shared_fits` context, by their source camera
#: (held, so that its id stays its own) and arguments; None outside one.
_FITS: ContextVar[dict[tuple[Any, ...], tuple[Camera, _Fit]] | None] = ContextVar(
    "lensdist_shared_fits", default=None
)


@contextmanager
def shared_fits() -> Iterator[None]:
    """A context in which each least-squares fit of a camera is made once: ``ld.convert``
    represents a camera by minimax and then by least squares, and both start from the
    same least-squares fit."""
    token = _FITS.set({})
    try:
        yield
    finally:
        _FITS.reset(token)


def shared_fit(camera: Camera, key: tuple[Any, ...], make: Callable[[], _Fit]) -> _Fit:
    """``make()``, the least-squares fit of ``camera`` that ``key`` names, made once in a
    :func:`shared_fits` context (every time outside one)."""
    fits = _FITS.get()
    if fits is None:
        return make()
    k = (id(camera), *key)
    hit = fits.get(k)
    if hit is not None and hit[0] is camera:
        return hit[1]
    fit = make()
    fits[k] = (camera, fit)
    return fit


@contextmanager
def fit_criterion(criterion: str) -> Iterator[None]:
    """A context in which the formats' fitted representations use ``criterion``
    ("minimax" or "lsq")."""
    token = _CRITERION.set(check_criterion(criterion, "convert"))
    try:
        yield
    finally:
        _CRITERION.reset(token)


def fits_layout(have: Mapping[str, int], allowed: Mapping[str, int]) -> bool:
    """Whether every group of ``have`` has at most ``allowed``'s count (absent: 0)."""
    return all(n == 0 or n <= allowed.get(g, 0) for g, n in have.items())


def exactly(
    camera: Camera,
    family: str | tuple[str, ...],
    direction: str,
    units: str,
    layout: Mapping[str, int],
    unit_px: float | None = None,
) -> Camera | None:
    """``camera`` re-expressed in ``units`` when its model is of ``family`` (one name or
    several), in ``direction``, with a layout within ``layout`` and no centre of
    distortion; ``None`` when it is not (a pinhole camera always is)."""
    families = (family,) if isinstance(family, str) else family
    m = camera.model
    if m is not None:
        if m.registry_name not in families or m.direction != direction or m.center is not None:
            return None
        if not fits_layout(m.layout(), layout):
            return None
    try:
        return camera.with_units(units, unit_px)
    except ValueError:
        return None


def represent(
    camera: Camera,
    family: str,
    direction: str,
    units: str,
    layout: Mapping[str, int],
    unit_px: float | None = None,
    skew: bool = True,
) -> Camera:
    """``camera`` as a model of ``family`` with exactly ``layout``'s groups, in
    ``direction`` and ``units``: the exact re-expression when there is one, else a fit.
    ``skew=False`` for a format without a skew term: a skewed camera is then fitted with
    K's skew set to 0 (the fit absorbs what it can of the shear)."""
    if skew or camera.skew == 0.0:
        exact = exactly(camera, family, direction, units, layout, unit_px)
        if exact is not None:
            return exact
    return fit_camera(
        camera, family, direction, units, layout, unit_px, new_skew=None if skew else 0.0
    )


def fit_camera(
    camera: Camera,
    family: str,
    direction: str,
    units: str,
    layout: Mapping[str, int],
    unit_px: float | None = None,
    max_points: int = FIT_POINTS,
    new_skew: float | None = None,
    criterion: str | None = None,
) -> Camera:
    """A fit of ``family`` at ``layout`` to ``camera`` over its whole frame, keeping K (but
    for its skew when ``new_skew`` is given): each grid pixel's distorted position and the
    exact ideal position of its ray, in the target's units; a distortion model maps ideal
    → distorted, a correction model the reverse. Residuals are in pixels (each coordinate
    divided by its model scale). ``criterion`` (default: the context's,
    :func:`fit_criterion`) is "lsq", least squares, or "minimax": from the least-squares
    fit, the largest error made smallest — the error ``ld.fidelity`` reports, which for a
    correction model is in the image: its ideal-plane residual is carried there by the
    inverse of the model's point Jacobian."""
    crit = _CRITERION.get() if criterion is None else check_criterion(criterion, "fit_camera")
    fit = _Fit.least_squares(
        camera, family, direction, units, layout, unit_px, max_points, new_skew
    )
    return fit.refined() if crit == "minimax" else fit.camera(fit.lsq)


@dataclass(frozen=True)
class _Fit:
    """A least-squares fit and the point pairs it was made on, kept so that the minimax
    refinement starts from it without fitting again."""

    target: Camera
    src: NDArray[np.float64]
    dst: NDArray[np.float64]
    scale: NDArray[np.float64]
    direction: str
    lsq: Model

    @staticmethod
    def least_squares(
        camera: Camera,
        family: str,
        direction: str,
        units: str,
        layout: Mapping[str, int],
        unit_px: float | None,
        max_points: int,
        new_skew: float | None,
    ) -> _Fit:
        key = ("fit", family, direction, units, tuple(sorted(layout.items())), unit_px)
        return shared_fit(
            camera,
            (*key, max_points, new_skew),
            lambda: _Fit._least_squares(
                camera, family, direction, units, layout, unit_px, max_points, new_skew
            ),
        )

    @staticmethod
    def _least_squares(
        camera: Camera,
        family: str,
        direction: str,
        units: str,
        layout: Mapping[str, int],
        unit_px: float | None,
        max_points: int,
        new_skew: float | None,
    ) -> _Fit:
        target = replace(camera, model=None, units=units, unit_px=unit_px, source=None)
        if new_skew is not None:
            target = replace(target, skew=new_skew)
        p = camera.frame_grid(max_points).reshape(-1, 2)
        # The ideal ray of each pixel, as an ideal pixel of the target's own K.
        ideal_px = np.asarray(camera.undistort_pixels(p, target.pinhole()))
        ok = np.isfinite(ideal_px).all(axis=1)
        if ok.sum() < 10:
            raise ValueError(
                f"Camera {camera.name!r}: too few pixels of the frame have an ideal position "
                f"to fit a {family} model"
            )
        d = np.asarray(target.to_model(p[ok]))
        i = np.asarray(target.to_model(ideal_px[ok]))
        src, dst = (i, d) if direction == "distortion" else (d, i)
        scale = np.array(target.model_scale())
        start = _start(family, layout, direction)
        return _Fit(target, src, dst, scale, direction, _lsq(start, src, dst, scale))

    def camera(self, model: Model) -> Camera:
        return replace(self.target, model=model, source={FITTED: True})

    def refined(self) -> Camera:
        """The camera of the minimax refinement of the least-squares fit."""
        judged = (
            None if self.direction == "distortion" else _to_image(self.lsq, self.src, self.scale)
        )
        return self.camera(
            refine_max(self.lsq, self.src, self.dst, self.scale, judged, floor=ROUND_OFF_PX)
        )


def _to_image(
    model: Model, src: NDArray[np.float64], scale: NDArray[np.float64]
) -> NDArray[np.float64] | None:
    """Per point, the inverse of a correction model's point Jacobian in pixels: it carries
    an ideal-plane error to the image, where ``ld.fidelity`` measures it (the image point
    moves by J⁻¹ e when the model's output is off by e). ``None`` where a point's Jacobian
    is singular or not finite: then the ideal-plane error is minimized as it is."""
    j = np.asarray(model.jacobian(src, wrt="point"))  # ∂out_i/∂in_j, model units
    jp = j * scale[None, None, :] / scale[None, :, None]  # in pixels
    det = jp[:, 0, 0] * jp[:, 1, 1] - jp[:, 0, 1] * jp[:, 1, 0]
    if not (np.all(np.isfinite(det)) and np.all(np.abs(det) > 0)):
        return None
    inv = np.empty_like(jp)
    inv[:, 0, 0], inv[:, 1, 1] = jp[:, 1, 1] / det, jp[:, 0, 0] / det
    inv[:, 0, 1], inv[:, 1, 0] = -jp[:, 0, 1] / det, -jp[:, 1, 0] / det
    return inv


def fit_best(
    camera: Camera,
    candidates: Sequence[tuple[str, Mapping[str, int]]],
    finish: Callable[[Camera, dict[str, Any]], Camera],
    tool: str,
) -> Camera:
    """The best of ``candidates`` (family, layout) fitted to ``camera`` (distortion
    direction, normalized units, K's skew 0 — for formats without skew), each made a
    format's camera by ``finish(fitted, source)``.

    The candidates are tried by least squares, in order: the first within
    ``FIT_ACCEPT_PX`` is the one (the simplest that holds the camera), else all are in the
    running. Under the "minimax" criterion those are then refined and the smallest max
    error wins. So the choice of family is the same under both criteria, and the minimax
    camera is never worse than the least-squares one: a criterion that let more
    candidates pass the bar would take a simple one at 0.008 px where least squares goes
    on to one that holds the camera exactly."""
    crit = _CRITERION.get()
    running: list[tuple[float, Camera, _Fit]] = []
    for family, layout in candidates:
        try:
            fit = _Fit.least_squares(
                camera, family, "distortion", "normalized", layout, None, FIT_POINTS, 0.0
            )
            cam = finish(fit.camera(fit.lsq), {FITTED: True})
            err = fidelity(camera, cam, FIT_COMPARE_POINTS).max_px
        except ValueError:
            continue
        if not math.isfinite(err):
            continue
        if err <= FIT_ACCEPT_PX:
            running = [(err, cam, fit)]
            break
        running.append((err, cam, fit))
    if not running:
        raise NotRepresentable(f"camera {camera.name!r}: no {tool} model could be fitted")
    if crit == "minimax":
        refined = []
        for err, cam, fit in running:
            try:
                better = finish(fit.refined(), {FITTED: True})
                got = fidelity(camera, better, FIT_COMPARE_POINTS).max_px
            except ValueError:
                better, got = cam, math.inf
            # Refined on the fit's grid and compared on another: keep whichever is better.
            refined.append((got, better) if got < err else (err, cam))
        return min(refined, key=lambda t: t[0])[1]
    return min(running, key=lambda t: t[0])[1]


def _start(family: str, layout: Mapping[str, int], direction: str) -> Model:
    """The identity map of ``family`` at ``layout`` (where it has one): zero terms, and the
    leading coefficient 1 for families written r·(k0 + …)."""
    counts = dict(layout)
    n = sum(counts.values())
    values = np.zeros(n)
    if family in ("radial", "fov") and counts.get("k", 0) > 0:
        values[0] = 1.0
    if family == "division" and counts.get("d", 0) > 0:
        values[0] = 1.0
    if family == "brown":
        return Brown.from_params(values.tolist(), counts, direction=direction)
    return build_model(family, values.tolist(), direction, None, counts)


def _lsq(
    start: Model, src: NDArray[np.float64], dst: NDArray[np.float64], scale: NDArray[np.float64]
) -> Model:
    name, direction, layout = start.registry_name, start.direction, start.layout()

    def make(theta: NDArray[np.float64]) -> Model:
        if name == "brown":
            return Brown.from_params(theta.tolist(), layout, direction=direction)
        return build_model(name, theta.tolist(), direction, None, layout)

    def residual(theta: NDArray[np.float64]) -> NDArray[np.float64]:
        f = np.asarray(make(theta).direct(src))
        r = (f - dst) / scale
        return np.where(np.isfinite(r), r, 1e6).ravel()

    def jac(theta: NDArray[np.float64]) -> NDArray[np.float64]:
        j = np.asarray(make(theta).jacobian(src, wrt="params"))  # (N, 2, P)
        j = j / scale[None, :, None]
        return np.where(np.isfinite(j), j, 0.0).reshape(-1, j.shape[-1])

    theta0 = start.params
    if len(theta0) == 0:
        return start
    with one_blas_thread():
        sol = least_squares(residual, theta0, jac=jac, method="lm", xtol=1e-15, ftol=1e-15)
    return make(sol.x)

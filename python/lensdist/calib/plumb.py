"""Plumb lines: the straightness of point sets that should be straight, and a distortion
model estimated from such lines alone (issue #12; docs/plumb_lines.md).

``straightness`` measures what Grompone von Gioi et al. measure in their plumb-line
validation (Sec. 5, Table 6): the distance of each point of a corrected line to that
line's regression line — here the total-least-squares line, the one minimizing the sum of
squared orthogonal distances, whose residual is the smallest eigenvalue of the points'
scatter matrix. ``fit_plumb_line`` finds the model whose correction minimizes the sum of
those squared distances over all lines, each line's angle and offset eliminated
(variable projection), by Levenberg–Marquardt in conditioned coordinates.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

from ..camera import Camera
from ..fitting.fitter import FitResult
from ..fitting.fitter import identity as _identity
from ..fitting.fitter import pad as _pad
from ..fitting.linear import one_blas_thread
from ..fitting.linear import threads as _threads
from ..fitting.lm import LM_EVALS_PER_PARAM, LM_TOL
from ..model.base import Model, check_direction
from ..model.registry import model as build_model
from ..model.registry import registry, unknown_model
from . import _plumb_families as fam
from ._plumb_lines import MIN_POINTS, Lines, as_lines, fit_lines, scaled, scaled_jacobian

__all__ = ["PlumbLineWarning", "Straightness", "fit_plumb_line", "straightness"]

#: A residual that stands for "the model cannot correct this point" inside LM: large
#: enough that any step leading there is rejected, small enough that its square is finite.
UNCORRECTABLE = 1e30
#: A parameter whose column of the distance Jacobian has an RMS below this (in the fit's
#: conditioned units, where coordinates are O(1)) does not move any point off its line:
#: the lines do not see it at all.
UNSEEN_COLUMN = 1e-10
#: Smallest singular value of the column-equilibrated Jacobian over its largest: below
#: ``SINGULAR`` a combination of parameters is not determined at all (rounding level of
#: the distances); below ``ILL_CONDITIONED`` it is determined a million times less well than
#: the best one, which the result's numbers will not show, hence a warning.
SINGULAR = 1e-9
ILL_CONDITIONED = 1e-6


class PlumbLineWarning(UserWarning):
    """The lines determine a fitted model only poorly (see the message)."""


@dataclass(frozen=True, eq=False)
class Straightness:
    """Distances of points to their lines' total-least-squares fits, pixels.

    ``rms_px`` = √(Σ d² / n_points) over all measured points, ``max_px`` = max |d|,
    ``per_line`` (L,) the RMS of each line (NaN for a line left with fewer than 3 finite
    points), ``distances`` one (N_i,) array of signed distances per line (NaN where a
    point was not measured), ``n_points`` the points measured and ``n_invalid`` those
    excluded: NaN or inf given, NaN from the model (no ideal position), and the finite
    rest of a line left with fewer than 3.
    """

    rms_px: float
    max_px: float
    per_line: NDArray[np.float64] = field(repr=False)
    distances: tuple[NDArray[np.float64], ...] = field(repr=False)
    n_points: int
    n_invalid: int


def straightness(lines: Any, model: Any = None) -> Straightness:
    """How straight ``lines`` are: a list of (N_i, 2) float64 arrays of pixels (N_i ≥ 3),
    first undistorted by ``model`` when given — an ``ld.Camera`` (its exact
    ``undistort_pixels``, into pixels of the same pinhole), a ``Model`` working in pixels
    (its ``undistort``) or a ``FitResult`` (its model)."""
    ls = as_lines(lines, "lines")
    q = _corrector(model)(ls.points)
    return _measure(q, ls)


def _corrector(model: Any) -> Callable[[NDArray[np.float64]], NDArray[np.float64]]:
    if model is None:
        return lambda p: p
    if isinstance(model, FitResult):
        model = model.model
    if isinstance(model, Camera):
        cam = model
        return lambda p: np.asarray(cam.undistort_pixels(p))
    if isinstance(model, Model):
        m = model
        return lambda p: np.asarray(m.undistort(p))
    raise ValueError(
        f"straightness: model must be an ld.Camera, a Model in pixels, a FitResult or None, "
        f"got {type(model).__name__}"
    )


def _measure(q: NDArray[np.float64], ls: Lines) -> Straightness:
    finite = np.isfinite(q).all(axis=1)
    per_count = np.add.reduceat(finite.astype(np.intp), ls.starts)
    measured = finite & (per_count >= MIN_POINTS)[ls.index]
    distances = np.full(len(q), np.nan)
    per_line = np.full(ls.n_lines, np.nan)
    keep = np.flatnonzero(per_count >= MIN_POINTS)
    if keep.size:
        sub_counts = per_count[keep]
        sub = Lines(
            q[measured],
            np.concatenate([[0], np.cumsum(sub_counts)[:-1]]).astype(np.intp),
            sub_counts,
            np.repeat(np.arange(keep.size, dtype=np.intp), sub_counts),
        )
        d = fit_lines(sub.points, sub).distance
        distances[measured] = d
        per_line[keep] = np.sqrt(np.add.reduceat(d * d, sub.starts) / sub_counts)
    n = int(measured.sum())
    d_all = distances[measured]
    return Straightness(
        rms_px=float(math.sqrt(np.mean(d_all**2))) if n else math.nan,
        max_px=float(np.max(np.abs(d_all))) if n else math.nan,
        per_line=per_line,
        distances=ls.split(distances),
        n_points=n,
        n_invalid=len(q) - n,
    )


# --- the fit ----------------------------------------------------------------------------


def fit_plumb_line(
    lines: Any,
    family: str,
    order: int | None = None,
    center: str | Sequence[float] | None = None,
    *,
    direction: str = "correction",
    init: Model | Sequence[float] | None = None,
) -> FitResult:
    """A distortion model in pixels from ``lines`` alone (a list of (N_i, 2) float64
    arrays, pixels, of points that are straight in the world), at least 2 of them.

    ``family``/``order`` as in ``ld.fit``; ``direction="correction"`` fits a formula
    mapping distorted → ideal, ``"distortion"`` one mapping ideal → distorted (inverted
    exactly at each step). ``center``: ``None`` puts the centre of distortion at the
    centroid of all points, ``(cx, cy)`` fixes it, ``"fit"`` estimates it (from ``init``'s
    centre when it has one). ``init``: a start (a model of ``family`` in pixels, or its
    parameter vector) at the target order, instead of the identity.

    Lines do not fix a homography after the correction: the parameters that only express
    one (radial k0, division d0, the polynomial's affine and the rational's projective
    terms, FOV's k0) are fixed (docs/plumb_lines.md#identifiability), and a combination
    the lines still do not determine raises ``ValueError`` (or ``PlumbLineWarning`` when
    only poorly). The result's ``mean_error`` (RMS), ``max_error`` and ``residuals`` are
    the straightness distances of the corrected points, in pixels.
    """
    with one_blas_thread():
        return _fit(lines, family, order, center, direction, init)


def _fit(
    lines: Any,
    family: str,
    order: int | None,
    center: str | Sequence[float] | None,
    direction: str,
    init: Model | Sequence[float] | None,
) -> FitResult:
    if registry().get(family) is None:
        raise unknown_model(family, "fit_plumb_line")
    check_direction(direction)
    ls = as_lines(lines, "lines")
    if ls.n_lines < 2:
        raise ValueError(
            f"fit_plumb_line: got {ls.n_lines} line; a fit needs at least 2 (one line "
            "cannot tell a distortion from its own curvature's place in the frame)"
        )
    bad = np.flatnonzero(~np.isfinite(ls.points).all(axis=1))
    if bad.size:
        i = int(bad[0])
        line = int(ls.index[i])
        raise ValueError(
            f"fit_plumb_line: lines[{line}][{i - int(ls.starts[line])}] is not finite "
            f"({bad.size} such points in all); remove them first"
        )
    steps = fam.orders(family, order)
    target = fam.gauge(family, steps[-1])
    identity = _identity(family, max(steps[-1], 1), 1.0)
    fam.check_family(family, steps[-1], fam.build(family, identity, direction, (0.0, 0.0)))
    fit_center = _center_mode(center, family)

    # Conditioning: coordinates about the points' centroid in units of half the diagonal
    # of their bounding box, so every monomial is O(1) (FOV is not covariant under a change
    # of unit, docs/models.md#fov: it stays in pixels).
    p = ls.points
    origin = p.mean(axis=0)
    span = p.max(axis=0) - p.min(axis=0)
    scale = 1.0 if family in fam.NOT_RESCALABLE else float(np.hypot(*span)) / 2.0
    if not scale > 0:
        raise ValueError("fit_plumb_line: all points are the same point")
    u = (p - origin) / scale
    c_px = _initial_center(center, init, origin)
    c_u = (c_px - origin) / scale

    n_unknowns = len(target.free) + (2 if fit_center else 0)
    n_equations = len(p) - 2 * ls.n_lines  # each line's angle and offset are eliminated
    if n_equations < n_unknowns:
        raise ValueError(
            f"fit_plumb_line: {family} has {n_unknowns} unknowns but the {len(p)} points on "
            f"{ls.n_lines} lines give {n_equations} equations (N − 2 per line); give more points"
        )

    problem = _Problem(ls, u, family, direction, c_u)
    evaluations = 0
    if init is not None:
        theta = _init_params(init, family, target, direction, scale)
    else:
        # The orders one after the other with the centre held at its start: a low order
        # cannot fit the lines, and a free centre (with Brown's p1, p2) then wanders off
        # to absorb what it cannot fit — 230 px on the synthetic Brown test, in a minimum
        # LM never leaves. The centre is released at the target order only.
        theta = np.array([])
        radius = float(np.mean(np.hypot(*(u - c_u).T))) or 1.0
        for o in steps:
            g = fam.gauge(family, o)
            theta, c_u, ne = problem.solve(g, _start(family, o, theta, radius), c_u, False)
            evaluations += ne
    if fit_center or init is not None:
        theta, c_u, ne = problem.solve(target, theta, c_u, fit_center)
        evaluations += ne
    problem.check_identifiable(target, theta, c_u, fit_center)
    if fit_center and not (np.all(c_u >= u.min(axis=0)) and np.all(c_u <= u.max(axis=0))):
        cx, cy = origin + scale * c_u
        warnings.warn(
            f"fit_plumb_line: the fitted centre ({cx:.6g}, {cy:.6g}) lies outside the points' "
            "bounding box: the lines hardly fix it (fix it, or give lines across the frame)",
            PlumbLineWarning,
            stacklevel=3,
        )

    m_px = _to_pixels(fam.build(family, theta, direction, (c_u[0], c_u[1])), scale, origin)
    s = straightness(
        [ls.points[a : a + n] for a, n in zip(ls.starts, ls.counts, strict=True)], m_px
    )
    if s.n_invalid:
        warnings.warn(
            f"fit_plumb_line: the fitted model cannot correct {s.n_invalid} of the points",
            PlumbLineWarning,
            stacklevel=3,
        )
    res = np.abs(np.concatenate(s.distances))
    res = res[np.isfinite(res)]
    return FitResult(
        model=m_px,
        mean_error=s.rms_px,
        max_error=s.max_px,
        residuals=res,
        homography=None,
        evaluations=evaluations,
    )


def _center_mode(center: Any, family: str) -> bool:
    if isinstance(center, str):
        if center != "fit":
            raise ValueError(
                f'fit_plumb_line: center must be None, (cx, cy) or "fit", got {center!r}'
            )
        if family in fam.TRANSLATION_INVARIANT:
            raise ValueError(
                f"fit_plumb_line: the centre of a {family} model is not identifiable (a shift "
                'only changes its coefficients); give None or (cx, cy), not "fit"'
            )
        return True
    return False


def _initial_center(
    center: Any, init: Model | Sequence[float] | None, origin: NDArray[np.float64]
) -> NDArray[np.float64]:
    if center is None or (isinstance(center, str) and init is None):
        return origin.copy()
    if isinstance(center, str):
        c = getattr(init, "center", None)
        return origin.copy() if c is None else np.asarray(c, dtype=np.float64)
    try:
        c = np.asarray(center, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"fit_plumb_line: center must be (cx, cy), got {center!r}") from None
    if c.shape != (2,) or not np.isfinite(c).all():
        raise ValueError(f"fit_plumb_line: center must be two finite numbers, got {center!r}")
    return c


def _start(
    family: str, order: int, previous: NDArray[np.float64], radius: float
) -> NDArray[np.float64]:
    """The identity at the lowest order, else the order below's solution with its new
    terms zero (ld.fit's incremental start)."""
    if previous.size == 0:
        return _identity(family, max(order, 1), radius)
    return _pad(family, previous, order)


def _init_params(
    init: Model | Sequence[float],
    family: str,
    g: fam.Gauge,
    direction: str,
    scale: float,
) -> NDArray[np.float64]:
    if isinstance(init, Model):
        if init.registry_name != family or init.direction != direction:
            raise ValueError(
                f"fit_plumb_line: init is a {init.registry_name} {init.direction} model, not "
                f"a {family} {direction} one"
            )
        params = np.asarray(init.params, dtype=np.float64)
        expected = fam.build(family, _identity(family, max(g.order, 1), 1.0), direction, None)
        if init.layout() != expected.layout():
            raise ValueError(
                f"fit_plumb_line: init has the layout {init.layout()}, but {family} at order "
                f"{g.order} has {expected.layout()}"
            )
    else:
        params = np.asarray(init, dtype=np.float64)
    if params.shape != (g.n,) or not np.isfinite(params).all():
        raise ValueError(
            f"fit_plumb_line: init must have the {g.n} finite parameters of {family} at order "
            f"{g.order}, got shape {params.shape}"
        )
    for i, v in zip(g.fixed, g.values, strict=True):
        if params[i] != v:
            raise ValueError(
                f"fit_plumb_line: init's parameter {i} is {params[i]!r}, but lines fix it at "
                f"{v!r} ({g.why})"
            )
    if scale == 1.0:
        return params
    unit = fam.build(family, params, direction, None)
    return np.asarray(unit.rescaled(1.0 / scale).params, dtype=np.float64)


def _to_pixels(m: Model, scale: float, origin: NDArray[np.float64]) -> Model:
    """The model fitted on (p − origin) / scale as a model of pixels: its parameters
    rescaled by their powers of length, its centre moved back."""
    assert m.center is not None
    px = m if scale == 1.0 else m.rescaled(scale)
    cx, cy = m.center
    c = (float(origin[0] + scale * cx), float(origin[1] + scale * cy))
    return build_model(px.registry_name, px.params.tolist(), px.direction, c, px.layout())


class _Problem:
    """The distances of the corrected lines and their Jacobian, for LM; ``fit_center``
    says whether the centre is among the unknowns (after the free parameters)."""

    def __init__(
        self,
        ls: Lines,
        u: NDArray[np.float64],
        family: str,
        direction: str,
        center: NDArray[np.float64],
    ) -> None:
        self.ls, self.u, self.family, self.direction = ls, u, family, direction
        self.center = center
        self.threads = _threads(len(u))
        # Each line's length as measured: the residual is expressed at this scale.
        self.extent0 = fit_lines(u, ls).extent

    def corrected(
        self,
        g: fam.Gauge,
        theta: NDArray[np.float64],
        c: NDArray[np.float64],
        fit_center: bool,
        jac: bool,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64] | None] | None:
        """The corrected points and, with ``jac``, their derivative (M, 2, Z) with respect
        to the free parameters (and the centre); ``None`` where the model cannot be built."""
        try:
            m = fam.build(self.family, theta, self.direction, (float(c[0]), float(c[1])))
        except ValueError:
            return None
        nt = self.threads
        if self.direction == "correction":
            q = np.asarray(m.direct(self.u, threads=nt))
            if not jac:
                return q, None
            blocks = [m.jacobian(self.u, wrt="params", threads=nt)[:, :, g.free]]
            if fit_center:
                # q = c + g(u − c): ∂q/∂c = I − J_g
                blocks.append(np.eye(2)[None] - m.jacobian(self.u, wrt="point", threads=nt))
            return q, np.concatenate(blocks, axis=2)
        q = np.asarray(m.inverse(self.u, threads=nt))
        if not jac or not np.isfinite(q).all():
            return q, None
        # u = c + g(q − c) held fixed: ∂q/∂θ = −J_g⁻¹ ∂g/∂θ, ∂q/∂c = I − J_g⁻¹.
        inv = _inv2(m.jacobian(q, wrt="point", threads=nt))
        jt = m.jacobian(q, wrt="params", threads=nt)[:, :, g.free]
        blocks = [-np.einsum("mij,mjk->mik", inv, jt)]
        if fit_center:
            blocks.append(np.eye(2)[None] - inv)
        return q, np.concatenate(blocks, axis=2)

    def solve(
        self,
        g: fam.Gauge,
        theta0: NDArray[np.float64],
        c0: NDArray[np.float64],
        fit_center: bool,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], int]:
        """LM from (theta0, c0); returns the solution and the evaluations spent."""
        nf = len(g.free)
        z0 = np.concatenate([theta0[g.free], c0 if fit_center else []])
        if z0.size == 0:
            return theta0, c0, 0

        def unpack(z: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
            return g.full(z[:nf]), (z[nf:] if fit_center else c0)

        bad = np.full(len(self.u), UNCORRECTABLE)

        def residual(z: NDArray[np.float64]) -> NDArray[np.float64]:
            out = self.corrected(g, *unpack(z), fit_center, False)
            if out is None or not np.isfinite(out[0]).all():
                return bad
            return scaled(fit_lines(out[0], self.ls), self.ls, self.extent0)

        def jacobian(z: NDArray[np.float64]) -> NDArray[np.float64]:
            out = self.corrected(g, *unpack(z), fit_center, True)
            if out is None or out[1] is None:
                return np.zeros((len(self.u), len(z)))
            j = scaled_jacobian(fit_lines(out[0], self.ls), out[1], self.ls, self.extent0)
            return np.where(np.isfinite(j), j, 0.0)

        res = least_squares(
            residual,
            z0,
            jac=jacobian,
            method="lm",
            x_scale="jac",
            ftol=LM_TOL,
            xtol=LM_TOL,
            gtol=LM_TOL,
            max_nfev=LM_EVALS_PER_PARAM * len(z0),
        )
        theta, c = unpack(res.x)
        return theta, np.array(c, dtype=np.float64), int(res.nfev)

    def check_identifiable(
        self,
        g: fam.Gauge,
        theta: NDArray[np.float64],
        c: NDArray[np.float64],
        fit_center: bool,
    ) -> None:
        """Refuses (or warns about) a solution the lines do not determine: a parameter no
        point's distance depends on, or a combination the Jacobian cannot resolve."""
        out = self.corrected(g, theta, c, fit_center, True)
        if out is None or out[1] is None:
            raise ValueError(
                f"fit_plumb_line: the {self.family} fit ended where it cannot correct the points"
            )
        names = self._names(g, fit_center)
        j = scaled_jacobian(fit_lines(out[0], self.ls), out[1], self.ls, self.extent0)
        norms = np.sqrt(np.mean(j * j, axis=0))
        unseen = [names[i] for i in np.flatnonzero(~(norms > UNSEEN_COLUMN))]
        if unseen:
            raise ValueError(
                f"fit_plumb_line: the lines do not determine {', '.join(unseen)} of "
                f"{self.family}: no point moves off its line when they change (a radial "
                "model moves the points of a line through its centre along that line; give "
                "lines that pass away from the centre)"
            )
        _, sv, vt = np.linalg.svd(j / norms, full_matrices=False)
        ratio = float(sv[-1] / sv[0])
        self.ratio = ratio
        if ratio >= ILL_CONDITIONED:
            return
        weights = np.abs(vt[-1])
        worst = [names[i] for i in np.argsort(weights)[::-1][:3] if weights[i] > 0.1]
        how = "not at all" if ratio < SINGULAR else "poorly"
        msg = (
            f"fit_plumb_line: the lines determine the {self.family} model {how}: the "
            f"combination of {', '.join(worst)} is {1 / ratio:.3g} times less determined "
            "than the best one (condition of the column-equilibrated Jacobian)"
        )
        if ratio < SINGULAR:
            raise ValueError(msg + "; fix the centre or give lines of more directions")
        warnings.warn(msg, PlumbLineWarning, stacklevel=4)

    def _names(self, g: fam.Gauge, fit_center: bool) -> list[str]:
        identity = _identity(g.family, max(g.order, 1), 1.0)
        m = fam.build(self.family, identity, self.direction, (0.0, 0.0))
        return [m.param_names[i] for i in g.free] + (["cx", "cy"] if fit_center else [])


def _inv2(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """Inverses of (M, 2, 2) matrices in closed form."""
    det = a[:, 0, 0] * a[:, 1, 1] - a[:, 0, 1] * a[:, 1, 0]
    out = np.empty_like(a)
    out[:, 0, 0] = a[:, 1, 1] / det
    out[:, 0, 1] = -a[:, 0, 1] / det
    out[:, 1, 0] = -a[:, 1, 0] / det
    out[:, 1, 1] = a[:, 0, 0] / det
    return out

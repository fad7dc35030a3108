"""Fitting any registered model to point pairs (Grompone von Gioi et al., Secs. 3–4).

``ld.fit(family, src, dst, order=…)`` finds the parameters whose direct map takes ``src``
to ``dst``: with ``direction="distortion"`` src are ideal points and dst distorted ones, so
the model's ``distort`` maps src to dst; with ``"correction"`` src are distorted and dst
ideal, and its ``undistort`` does. The residuals are D_i = |model(src_i) − dst_i| with
D̄ = √(Σ D_i² / M) and D∞ = max D_i (eqs. 15–16), in the units of the points.

How (docs/fitting.md): a family linear in its parameters is one linear least-squares
solve (``linear``); the others, and any family with an unknown centre or homography, run
Levenberg–Marquardt (``lm``), raising the order one at a time from the previous solution;
the rational model starts from the lifted linear solution (Sec. 3.1). What each family
needs (its count at an order, its starts, the families it contains, its flags) comes from
the family table (``lensdist.model.family``); nothing here knows a family by name.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..model.arrays import as_points
from ..model.base import Model, RegistryModel, check_direction
from ..model.family import Containment, Family, family_of
from .linear import algebraic_start, lifted_rational, linear_fit, one_blas_thread, solve, threads
from .lm import homography_apply, lm, rational_normalized

__all__ = ["FitResult", "fit", "n_params"]


@dataclass(frozen=True)
class FitResult:
    """A fitted model with its residuals; maps points like the model itself."""

    model: Model
    mean_error: float
    max_error: float
    residuals: NDArray[np.float64] = field(repr=False)
    homography: NDArray[np.float64] | None = field(default=None, repr=False)
    evaluations: int = 0

    @property
    def d_mean(self) -> float:
        """D̄ (eq. 15)."""
        return self.mean_error

    @property
    def d_inf(self) -> float:
        """D∞ (eq. 16)."""
        return self.max_error

    @property
    def p99_error(self) -> float:
        return float(np.percentile(self.residuals, 99))

    def distort(self, xy: Any, **kw: Any) -> Any:
        return self.model.distort(xy, **kw)

    def undistort(self, xy: Any, **kw: Any) -> Any:
        return self.model.undistort(xy, **kw)

    def direct(self, xy: Any, **kw: Any) -> Any:
        return self.model.direct(xy, **kw)


# --- the family table, by name ----------------------------------------------------------


def n_params(family: str, order: int) -> int:
    """Length of the parameter vector of ``family`` at ``order``."""
    return family_of(family).count(order)


def orders(family: str, order: int | None) -> list[int]:
    """The orders the incremental fit visits, lowest first."""
    return family_of(family).orders(order, "fit")


def build(
    family: str, theta: NDArray[np.float64], direction: str, center: tuple[float, float] | None
) -> Model:
    """``family``'s model at ``ld.fit``'s parameter vector (Brown: k…, p1, p2)."""
    fam = family_of(family)
    if fam.make is not None and center is None:
        m: Model = fam.make(theta, direction)
        return m
    # A named class without a centre field (Brown) carries its centre on a registry model.
    return RegistryModel(fam.model, fam.layout_for(len(theta)), theta.tolist(), direction, center)


def identity(family: str, order: int, scale: float) -> NDArray[np.float64]:
    """Parameters of (close to) the identity map: where LM starts at the lowest order."""
    fam = family_of(family)
    return fam.identity(fam.count(order), scale)


def pad(family: str, prev: NDArray[np.float64], order: int) -> NDArray[np.float64]:
    """The previous order's solution as a start for the next one (new terms zero)."""
    return family_of(family).pad(prev, order)


def contained(family: str, order: int) -> list[Containment]:
    """The fits a fit of ``family`` at ``order`` must never lose to: the families whose
    formula is a special case of its own, each with the map of their parameters into its
    own (order 0 for a family with a fixed set). Only the direct containments are listed;
    the rest follow, since each contained fit enforces its own (docs/fitting.md#nesting).
    """
    return family_of(family).contained(order)


# --- ld.fit -----------------------------------------------------------------------------


def fit(
    family: str,
    src: Any,
    dst: Any,
    order: int | None = None,
    direction: str = "distortion",
    center: str | Sequence[float] | None = None,
    homography: bool = False,
    center_init: Sequence[float] | None = None,
) -> FitResult:
    """Fits ``family`` so that its direct map takes ``src`` to ``dst``.

    ``center``: ``None`` puts the centre of distortion at the origin of the coordinates, a
    pair fixes it there, ``"fit"`` estimates it (starting from ``center_init``, default
    the centroid of ``src``). ``homography=True`` adds an unknown homography after the
    model (dst ≈ H(model(src)), Sec. 4). ``order`` is the model's order: the highest power
    of r for radial/division/FOV (n + 1 coefficients), the degree of the polynomial and
    rational models, the number of radial k's for Brown (plus p1, p2) and Kannala–Brandt;
    families with a fixed set of parameters (Ma, Mallon, Fitzgibbon) take none.
    """
    # The fit's matrices are small (≤ 10⁴ × 200): one BLAS thread is fastest, and on few
    # cores NumPy's and SciPy's separate OpenBLAS pools otherwise contend (50× slower
    # Cholesky steps measured on 2 cores).
    with one_blas_thread():
        return _fit(family, src, dst, order, direction, center, homography, center_init)


def _fit(
    family: str,
    src: Any,
    dst: Any,
    order: int | None,
    direction: str,
    center: str | Sequence[float] | None,
    homography: bool,
    center_init: Sequence[float] | None,
) -> FitResult:
    fam = family_of(family, "fit")
    check_direction(direction)
    s, shape_s = as_points(src, "src")
    d, shape_d = as_points(dst, "dst")
    if shape_s != shape_d:
        raise ValueError(f"fit: src has shape {shape_s} and dst {shape_d}; they must match")
    ok = np.isfinite(s).all(axis=1) & np.isfinite(d).all(axis=1)
    if not ok.all():
        raise ValueError(f"fit: {int((~ok).sum())} point pairs have NaN or inf; remove them first")
    climb = fam.orders(order, "fit")
    fit_center = isinstance(center, str)
    if fit_center and center != "fit":
        raise ValueError(f'fit: center must be None, (cx, cy) or "fit", got {center!r}')
    if fit_center:
        c0 = tuple(float(v) for v in (center_init if center_init is not None else s.mean(axis=0)))
    elif center is not None:
        c0 = tuple(float(v) for v in center)  # type: ignore[union-attr]
    else:
        c0 = None
    if c0 is not None and len(c0) != 2:
        raise ValueError(f"fit: center must have two values, got {c0}")
    center_t: tuple[float, float] | None = None if c0 is None else (c0[0], c0[1])
    prob = _Problem(s, d, direction, center_t, fit_center, homography)
    _check_determined(prob, fam, climb[-1])
    sol = _solve_family(prob, family, climb[-1])
    m = build(family, sol.theta, direction, sol.center)
    y = m.direct(s, threads=threads(len(s)))
    if sol.h is not None:
        y = homography_apply(sol.h, y)
    res = np.hypot(*(y - d).T)
    hm = None if sol.h is None else np.append(sol.h, 1.0).reshape(3, 3)
    return FitResult(
        model=m,
        mean_error=float(math.sqrt(np.mean(res**2))),
        max_error=float(res.max()),
        residuals=res,
        homography=hm,
        evaluations=prob.evaluations,
    )


@dataclass
class _Problem:
    """What a fit and the fits of the families it contains share: the points, the
    direction, the centre (fixed, or where its estimate starts) and the homography
    option; ``memo`` holds each (family, order) solved once."""

    s: NDArray[np.float64]
    d: NDArray[np.float64]
    direction: str
    center0: tuple[float, float] | None
    fit_center: bool
    homography: bool
    memo: dict[tuple[str, int], _Solution] = field(default_factory=dict)
    evaluations: int = 0

    def centre_fitted(self, fam: Family) -> bool:
        # A shift of the centre only changes a translation-invariant model's coefficients:
        # the centre is not identifiable, so it stays where it starts (Sec. 3.2).
        return self.fit_center and not fam.translation_invariant

    def exact(self, fam: Family) -> bool:
        """Whether ``fam``'s fit is one linear least-squares solve, hence the global
        minimum: nothing it contains can fit better."""
        return fam.linear and not self.homography and not self.centre_fitted(fam)

    @property
    def offset(self) -> NDArray[np.float64]:
        return np.zeros(2) if self.center0 is None else np.asarray(self.center0)

    def lm(
        self,
        fam: Family,
        theta0: NDArray[np.float64],
        center0: tuple[float, float] | None,
        fit_center: bool,
        h0: NDArray[np.float64] | None,
    ) -> tuple[NDArray[np.float64], tuple[float, float] | None, NDArray[np.float64] | None]:
        """``lm`` of ``fam`` on the problem's points, its evaluations counted."""
        # The normalized denominator's constant (the rational model's C) stays at 1.
        fixed = [len(theta0) - 1] if fam.normalized_denominator else []
        theta, c, h, ne = lm(
            lambda t, cc: build(fam.name, t, self.direction, cc),
            theta0,
            self.s,
            self.d,
            center0,
            fit_center,
            h0,
            fixed,
        )
        self.evaluations += ne
        return theta, c, h


@dataclass(frozen=True)
class _Solution:
    theta: NDArray[np.float64]
    center: tuple[float, float] | None
    h: NDArray[np.float64] | None
    #: Σ D_i² (eq. 9), inf where the model cannot be built or maps a point to NaN.
    cost: float


def _solution(
    prob: _Problem,
    family: str,
    theta: NDArray[np.float64],
    center: tuple[float, float] | None,
    h: NDArray[np.float64] | None,
) -> _Solution:
    try:
        m = build(family, theta, prob.direction, center)
    except ValueError:
        return _Solution(theta, center, h, math.inf)
    y = m.direct(prob.s, threads=threads(len(prob.s)))
    if h is not None:
        y = homography_apply(h, y)
    cost = float(np.sum((y - prob.d) ** 2))
    return _Solution(theta, center, h, cost if math.isfinite(cost) else math.inf)


def _check_determined(prob: _Problem, fam: Family, order: int) -> None:
    """A fit with fewer equations than unknowns has infinitely many exact solutions: any
    one returned would look perfect (D̄ ≈ 1e-17) and mean nothing."""
    # The normalized denominator's constant is no unknown.
    n_theta = fam.count(order) - (1 if fam.normalized_denominator else 0)
    parts = [f"{n_theta} parameters"]
    unknowns = n_theta
    if prob.centre_fitted(fam):
        parts.append("2 for the centre")
        unknowns += 2
    if prob.homography:
        parts.append("8 for the homography")
        unknowns += 8
    what = f"{fam.name} of order {order}" if fam.has_order else fam.name
    counted = f"{unknowns} unknowns" + (f" ({' + '.join(parts)})" if len(parts) > 1 else "")
    distinct = _distinct(prob.s, max(2, math.ceil(unknowns / 2)))
    m = len(prob.s)
    if distinct == 1:
        x, y = prob.s[0]
        raise ValueError(
            f"fit: all {m} src points are the same point ({x:.6g}, {y:.6g}): they give 2 "
            f"equations for the {counted} of {what}, and a fit needs points that differ"
        )
    if 2 * distinct < unknowns:
        raise ValueError(
            f"fit: {what} has {counted} but the {m} point pairs give {2 * distinct} "
            f"equations (2 per distinct src point, {distinct} distinct); give at least "
            f"{math.ceil(unknowns / 2)} distinct points"
        )


def _distinct(s: NDArray[np.float64], enough: int) -> int:
    """The number of distinct points in ``s``, or any count ≥ ``enough`` once that many
    are found: the first few points usually settle it, and a sort of all of them costs
    as much as a small fit."""
    head = s[: 4 * enough]
    # As complex numbers the points sort in one pass and compare by value (−0.0 == 0.0).
    n = len(np.unique(head[:, 0] + 1j * head[:, 1]))
    if n >= enough or len(head) == len(s):
        return n
    return len(np.unique(s[:, 0] + 1j * s[:, 1]))


def _solve_family(prob: _Problem, family: str, order: int) -> _Solution:
    """The fit of ``family`` at ``order``: its own, then from each family it contains
    whenever that one fits better, keeping the best (a nested family never fits worse
    than one it contains)."""
    key = (family, order)
    if key in prob.memo:
        return prob.memo[key]
    fam = family_of(family)
    best = _own(prob, fam, order)
    if not prob.exact(fam):
        for inner, inner_order, embed in fam.contained(order):
            sub = _solve_family(prob, inner, inner_order)
            if not sub.cost < best.cost:
                continue
            embedded = _solution(prob, family, embed(sub.theta), sub.center, sub.h)
            refined = _refine(prob, fam, order, embedded)
            best = min((best, embedded, refined), key=lambda x: x.cost)
    prob.memo[key] = best
    return best


def _own(prob: _Problem, fam: Family, order: int) -> _Solution:
    """The family's own fit, from its own start."""
    s, d, off = prob.s, prob.d, prob.offset
    family = fam.name
    fit_c = prob.centre_fitted(fam)
    h0 = np.array([1.0, 0, 0, 0, 1.0, 0, 0, 0]) if prob.homography else None
    if fam.linear and not prob.homography:
        zero = build(family, np.zeros(fam.count(order)), prob.direction, None)
        theta = linear_fit(fam, zero, order, s - off, d - off)
        c = prob.center0
        if fit_c:
            theta, c, _ = prob.lm(fam, theta, c, True, None)
        return _solution(prob, family, theta, c, None)
    if fam.normalized_denominator:
        # Its lifted linear solution at the target order (Sec. 3.1).
        if not prob.homography:
            theta, ne = rational_normalized(s - off, d - off, order)
            prob.evaluations += ne
            return _solution(prob, family, theta, prob.center0, None)
        start = lifted_rational(order, s - off, d - off)
        theta, c, h = prob.lm(fam, start, prob.center0, False, h0)
        return _solution(prob, family, theta, c, h)
    if fam.incremental and order > 1:
        # Incremental LM: the order below's solution with its new terms zero.
        prev = _solve_family(prob, family, order - 1)
        start, c, h = fam.pad(prev.theta, order), prev.center, prev.h
        if fam.nonlinear and h is None:
            start = _partial_linear_start(prob, fam, start, c)
    else:
        # From the identity and, where the family has one, from its algebraic start: the
        # algebraic error's minimum is not the geometric one's, and on noisy Mallon data
        # LM from either ends in the better minimum at some levels and not at others.
        scale = float(np.mean(np.hypot(*(s - off).T))) or 1.0
        alg = algebraic_start(fam, order, s - off, d - off)
        starts = [fam.identity(fam.count(order), scale)] + ([] if alg is None else [alg])
        best: _Solution | None = None
        for start in starts:
            theta, c, h = prob.lm(fam, start, prob.center0, fit_c, h0)
            sol = _solution(prob, family, theta, c, h)
            best = sol if best is None or sol.cost < best.cost else best
        assert best is not None
        return best
    theta, c, h = prob.lm(fam, start, c, fit_c, h)
    return _solution(prob, family, theta, c, h)


def _partial_linear_start(
    prob: _Problem, fam: Family, theta: NDArray[np.float64], center: tuple[float, float] | None
) -> NDArray[np.float64]:
    """A family linear in every parameter but ``fam.nonlinear`` (FOV: all but ω): at the
    order below's values of those, the exact least-squares values of the others. From the
    padded solution alone LM can stall: near ω = 0, where the FOV model is even in ω and
    its ω column of J nearly vanishes, MINPACK's column scaling makes every ω step huge,
    each one is rejected, and which order-n fit comes out depends on the last bits of the
    input."""
    off = np.zeros(2) if center is None else np.asarray(center)
    src, dst = prob.s - off, prob.d - off
    base = np.zeros_like(theta)
    base[list(fam.nonlinear)] = theta[list(fam.nonlinear)]
    try:
        m = build(fam.name, base, prob.direction, None)
    except ValueError:
        return theta
    nt = threads(len(src))
    a = m.jacobian(src, wrt="params", threads=nt)
    b = m.direct(src, threads=nt)
    cols = [i for i in range(len(theta)) if i not in fam.nonlinear]
    rows = np.concatenate([a[:, 0, cols], a[:, 1, cols]])
    rhs = np.concatenate([dst[:, 0] - b[:, 0], dst[:, 1] - b[:, 1]])
    if not (np.all(np.isfinite(rows)) and np.all(np.isfinite(rhs))):
        return theta
    out = base.copy()
    out[cols] = solve(rows, rhs)
    return out


def _refine(prob: _Problem, fam: Family, order: int, start: _Solution) -> _Solution:
    """LM of ``fam`` from ``start`` (an embedded contained fit)."""
    s, d, off = prob.s, prob.d, prob.offset
    if fam.normalized_denominator and not prob.homography:
        theta, ne = rational_normalized(s - off, d - off, order, start.theta)
        prob.evaluations += ne
        return _solution(prob, fam.name, theta, prob.center0, None)
    theta, c, h = prob.lm(fam, start.theta, start.center, prob.centre_fitted(fam), start.h)
    return _solution(prob, fam.name, theta, c, h)

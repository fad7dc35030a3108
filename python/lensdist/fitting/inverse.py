"""Inverses of a Brown model in Brown's own form: the Drap–Lefèvre series and the
frame-optimal fit, each with its round-trip residual over the frame in pixels.

The residual is measured where users see it, on image points covering the frame: for a
correction model m (image → ideal) a frame point P goes through m and back through the
inverse; for a distortion model m (ideal → image) through the inverse and back through m.
Either way the model's own formula is exact and the inverse's own formula is the
approximation under test (docs/inversion.md#frame-optimal).
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from ..frame import Frame
from ..model.brown import Brown
from ..model.registry import describe
from .linear import lawson, one_blas_thread
from .linear import solve as _solve  # by this name: the tests watch this module's solves
from .series import inverse_series, series_convergence_radius

__all__ = ["InverseReport", "fit_inverse", "inverse_report", "series_inverse"]

#: Radii sampled for the radial minimax fit; Chebyshev-spaced so the ends, where the error
#: peaks, are dense.
MINIMAX_RADII = 4000


@dataclass(frozen=True)
class InverseReport:
    """Round-trip residual of an inverse over a frame, in pixels (model units when the
    frame has no pixel size). Shares are fractions in [0, 1] (Drap & Lefèvre, Table 3).
    ``warnings`` name what makes the residual untrustworthy or the inverse impossible:
    a frame past the model's fold, points that could not be mapped, and, when the inverse
    is the Drap–Lefèvre series, its use past the series' radius of convergence."""

    mean_px: float
    p99_px: float
    max_px: float
    share_below_0_2px: float
    share_below_1px: float
    n_points: int
    n_failed: int
    worst_point: tuple[float, float]
    frame_corner_radius: float
    inverse_input_radius: float
    convergence_radius: float
    invertible_radius: float
    warnings: tuple[str, ...] = field(default=())

    @property
    def past_convergence(self) -> bool:
        """Whether the inverse is used past the series' radius of convergence: there a
        Drap–Lefèvre series diverges and more terms cannot make it exact (a fitted
        inverse is not a series and may still be fine)."""
        return self.inverse_input_radius >= self.convergence_radius

    def series_warning(self) -> str | None:
        if not self.past_convergence:
            return None
        return (
            f"the inverse is used up to radius {self.inverse_input_radius:.6g}, past the "
            f"series' radius of convergence {self.convergence_radius:.6g}: the series "
            "diverges there and more terms cannot make it exact"
        )

    def as_dict(self) -> dict[str, object]:
        return {
            "mean_px": self.mean_px,
            "p99_px": self.p99_px,
            "max_px": self.max_px,
            "share_below_0_2px": self.share_below_0_2px,
            "share_below_1px": self.share_below_1px,
            "n_points": self.n_points,
            "n_failed": self.n_failed,
            "worst_point": list(self.worst_point),
            "frame_corner_radius": self.frame_corner_radius,
            "inverse_input_radius": self.inverse_input_radius,
            "convergence_radius": self.convergence_radius,
            "invertible_radius": self.invertible_radius,
            "past_convergence": self.past_convergence,
            "warnings": list(self.warnings),
        }


def _opposite(direction: str) -> str:
    return "correction" if direction == "distortion" else "distortion"


def _check_model(model: object, what: str) -> Brown:
    if not isinstance(model, Brown):
        raise TypeError(f"{what}: expected an ld.Brown model, got {describe(model)}")
    return model


def series_inverse(model: Brown, order: int) -> Brown:
    """The Drap–Lefèvre inverse of a radial ``ld.Brown``: the same form with
    b1..b_order and the opposite direction."""
    m = _check_model(model, "series_inverse")
    if any(m.p) or any(m.s) or any(m.tilt) or m.denominator:
        raise ValueError(
            "series_inverse: the series inverts a radial polynomial 1 + k1 r² + …; this "
            "model also has decentering, prism, tilt or denominator terms — use "
            "ld.fit_inverse for those"
        )
    return Brown(k=inverse_series(m.k, order).tolist(), direction=_opposite(m.direction))


def _image_to_ideal_pairs(
    model: Brown, pts: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(input, target) of the inverse's own formula for image points ``pts``."""
    ideal = model.undistort(pts)
    if model.direction == "correction":
        return ideal, pts  # the inverse distorts: ideal → image
    return pts, ideal  # the inverse corrects: image → ideal


def _round_trip(model: Brown, inverse: Brown, pts: NDArray[np.float64]) -> NDArray[np.float64]:
    """Image points back through the model's own formula and the inverse's own formula."""
    if model.direction == "correction":
        back = inverse.distort(model.undistort(pts))
    else:
        back = model.distort(inverse.undistort(pts))
    err: NDArray[np.float64] = np.hypot(*(back - pts).reshape(-1, 2).T)
    return err


def _radial_image(model: Brown, r: NDArray[np.float64]) -> NDArray[np.float64]:
    """|undistort| of image points at radii r on the x axis (a radial model's ideal radii)."""
    pts = np.column_stack([r, np.zeros_like(r)])
    out: NDArray[np.float64] = np.hypot(*model.undistort(pts).T)
    return out


def _domain(model: Brown, frame: Frame) -> tuple[float, float, list[str]]:
    """The radius the inverse's input reaches over the frame, the series' convergence
    radius, and warnings about the fold."""
    warnings = []
    corner = frame.corner_radius
    rr = np.linspace(0.0, corner, 2049)
    if model.direction == "correction":
        # The inverse's inputs are ideal points: the model's image of the frame.
        if model.invertible_radius < corner:
            warnings.append(
                f"the frame (corner radius {corner:.6g}) extends past the fold of the "
                f"model at radius {model.invertible_radius:.6g}: no inverse exists there"
            )
        reach = float(np.nanmax(_radial_image(model, rr)))
    else:
        reach = corner
        fold = model.invertible_radius
        if math.isfinite(fold):
            top = float(np.hypot(*model.direct([[fold, 0.0]])[0]))
            if top < corner:
                warnings.append(
                    f"the frame (corner radius {corner:.6g}) extends past the image of the "
                    f"fold ({top:.6g}): its outer points have no ideal position"
                )
    # The series is defined for a polynomial; a rational model has no such radius.
    conv = math.nan if model.denominator else series_convergence_radius(model.k)
    return reach, conv, warnings


#: Relative agreement of an inverse's b1, b2 with the series' that makes it a (truncated)
#: Drap–Lefèvre series. A series computed elsewhere agrees to round-off; a fitted inverse
#: used past the series' convergence moves them by far more (the D700's 9-coefficient lsq
#: fit: b1 by 1.5e-6, b2 by 9e-5 relative), and where it comes closer the series converges
#: and there is nothing to warn about.
SERIES_REL = 1e-9


def _is_series(model: Brown, inverse: Brown) -> bool:
    """Whether ``inverse`` is the Drap–Lefèvre series of ``model`` (of any order): its
    leading coefficients are the series' b1 = −k1, b2 = 3 k1² − k2. Only the leading two
    are compared, so a table with a misprinted later coefficient (the paper's b7) still
    counts as the series it was meant to be."""
    if inverse.p or inverse.s or inverse.tilt or inverse.denominator or not inverse.k:
        return False
    if model.p or model.s or model.tilt or model.denominator:
        return False
    n = min(2, len(inverse.k))
    try:
        want = inverse_series(model.k, n)
    except ValueError:
        return False  # b1 or b2 is past the largest double: no double inverse is it
    got = np.asarray(inverse.k[:n], dtype=np.float64)
    return bool(np.all(np.abs(got - want) <= SERIES_REL * np.abs(want)))


def inverse_report(
    model: Brown, inverse: Brown, frame: Frame, grid: NDArray[np.float64] | None = None
) -> InverseReport:
    """Round-trip residual of ``inverse`` against ``model`` over ``frame`` (its
    :meth:`Frame.grid` unless ``grid`` gives the points)."""
    m = _check_model(model, "inverse_report")
    _check_model(inverse, "inverse_report: inverse")
    if inverse.direction == m.direction:
        raise ValueError(
            f"inverse_report: the inverse must have the opposite direction of the model; "
            f"both are {m.direction!r}"
        )
    pts = (frame.grid() if grid is None else np.asarray(grid, np.float64)).reshape(-1, 2)
    err = _round_trip(m, inverse, pts) / frame.pixel
    ok = np.isfinite(err)
    e = err[ok]
    reach, conv, warnings = _domain(m, frame)
    n_failed = int((~ok).sum())
    if n_failed:
        warnings.append(f"{n_failed} of {len(err)} frame points could not be mapped (NaN)")
    worst = pts[np.flatnonzero(ok)[np.argmax(e)]] if e.size else np.array([np.nan, np.nan])
    report = InverseReport(
        mean_px=float(e.mean()) if e.size else math.nan,
        p99_px=float(np.percentile(e, 99)) if e.size else math.nan,
        max_px=float(e.max()) if e.size else math.nan,
        share_below_0_2px=float((err < 0.2).mean()),
        share_below_1px=float((err < 1.0).mean()),
        n_points=len(err),
        n_failed=n_failed,
        worst_point=(float(worst[0]), float(worst[1])),
        frame_corner_radius=frame.corner_radius,
        inverse_input_radius=reach,
        convergence_radius=conv,
        invertible_radius=m.invertible_radius,
        warnings=tuple(warnings),
    )
    # Past its radius of convergence a series diverges: more terms cannot make it exact,
    # which the report's reader must hear without asking (a fitted inverse is no series).
    series = report.series_warning() if _is_series(m, inverse) else None
    if series is None:
        return report
    return replace(report, warnings=(*report.warnings, series))


def _design(x: NDArray[np.float64], n_k: int, n_p: int, rho: float) -> NDArray[np.float64]:
    """Columns of the inverse's own formula minus the identity, for scaled coefficients
    c_i = b_i ρ^(2i) and ρ p: rows are x components then y components."""
    u = x / rho
    s = (u * u).sum(axis=1)
    n = len(x)
    a = np.empty((2 * n, n_k + n_p), order="F")
    # Each power of s is the one below times s: one product per column instead of a
    # power, written in place into contiguous (Fortran-order) columns: 250,000-point
    # frames, up to 20 columns.
    power = s.copy()
    for i in range(n_k):
        np.multiply(x[:, 0], power, out=a[:n, i])
        np.multiply(x[:, 1], power, out=a[n:, i])
        if i + 1 < n_k:
            power *= s
    if n_p:
        ux, uy = u[:, 0], u[:, 1]
        # OpenCV: dx = 2 p1 x y + p2 (r² + 2x²), dy = p1 (r² + 2y²) + 2 p2 x y
        a[:n, n_k] = rho * 2 * ux * uy
        a[n:, n_k] = rho * (s + 2 * uy * uy)
        a[:n, n_k + 1] = rho * (s + 2 * ux * ux)
        a[n:, n_k + 1] = rho * 2 * ux * uy
    return a


def _to_image(
    jac: NDArray[np.float64], a: NDArray[np.float64], y: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Rows [x…; y…] mapped through each point's 2×2 Jacobian."""
    n = len(jac)
    j00, j01 = jac[:, 0, 0, None], jac[:, 0, 1, None]
    j10, j11 = jac[:, 1, 0, None], jac[:, 1, 1, None]
    ax, ay = a[:n], a[n:]
    a2 = np.concatenate([j00 * ax + j01 * ay, j10 * ax + j11 * ay])
    yx, yy = y[:n, None], y[n:, None]
    y2 = np.concatenate([j00 * yx + j01 * yy, j10 * yx + j11 * yy])[:, 0]
    return a2, y2


def _unscale(
    c: NDArray[np.float64], n_k: int, n_p: int, rho: float
) -> tuple[list[float], list[float]]:
    """b_i = c_i / ρ^(2i) and p = c / ρ, refused (naming the coefficient) where the
    result is not a normal double.

    ρ = m 2^x with m in [0.5, 1): ρ^(2i) = m^(2i) 2^(2ix), so dividing by m^(2i) (≥ 2^-40
    for 20 coefficients) and then scaling by 2^(-2ix) exactly never overflows on the way
    (ρ^(2i) alone does past ρ ≈ 5e7 with 20 coefficients). A b_i past the largest double
    cannot be held; one below the smallest normal one has lost its bits, and the inverse's
    own formula evaluates b_i r'^(2i) by Horner's rule, through b_i r'² first, which is
    then wrong by far more than round-off (its term is c_i at the frame's edge)."""
    m, x = math.frexp(rho)

    def back(v: float, power: int, name: str) -> float:
        try:
            out = math.ldexp(float(v) / m**power, -power * x)
        except OverflowError:
            out = math.inf
        if v != 0 and not sys.float_info.min <= abs(out) < math.inf:
            # log10 |v / ρ^power|, for the message only.
            size = math.log10(abs(v)) - power * math.log10(rho)
            mant = math.copysign(10 ** (size % 1), v)
            raise ValueError(
                f"fit_inverse: {name} = c / ρ^{power} ≈ {mant:.3g}e{math.floor(size)} is "
                f"outside float64's normal range "
                f"({sys.float_info.min:.3g} … {sys.float_info.max:.4g}): the inverse's input "
                f"reaches radius ρ = {rho:.6g} over the frame, and {name} scales as "
                f"ρ^-{power}; express the model in a unit where the frame's radius is near 1 "
                f"(e.g. focal-normalized) or fit fewer coefficients"
            )
        return out

    k = [back(c[i], 2 * (i + 1), f"k{i + 1}") for i in range(n_k)]
    # The decentering columns are 2xy/ρ, (r² + 2x²)/ρ, …: their unknowns are ρ p.
    p = [back(v, 1, f"p{j + 1}") for j, v in enumerate(c[n_k : n_k + n_p])]
    return k, p


def fit_inverse(
    model: Brown,
    frame: Frame,
    n_coeffs: int,
    criterion: Literal["lsq", "minimax"] = "lsq",
    grid: NDArray[np.float64] | None = None,
) -> tuple[Brown, InverseReport]:
    """The best inverse of ``model`` over ``frame`` in Brown's form, and its report.

    The inverse has ``n_coeffs`` radial coefficients, plus p1, p2 when the model has
    decentering, and the opposite direction. Its formula is linear in those, so ``"lsq"``
    is one linear least-squares solve over the frame's grid (coordinates scaled by the
    largest input radius ρ, columns equilibrated: stable to order 20). ``"minimax"`` makes
    the largest error smallest: for a radial model the frame's error depends on the radius
    only, so it is a linear program over radii from the centre to the farthest corner; with
    decentering, Lawson's reweighted least squares over the grid.
    """
    # As in ld.fit: the matrices are tall and thin (2 × 250,000 × ≤ 20), where one BLAS
    # thread is fastest and NumPy's and SciPy's OpenBLAS pools otherwise contend on few
    # cores.
    with one_blas_thread():
        return _fit_inverse(model, frame, n_coeffs, criterion, grid)


def _fit_inverse(
    model: Brown,
    frame: Frame,
    n_coeffs: int,
    criterion: Literal["lsq", "minimax"],
    grid: NDArray[np.float64] | None,
) -> tuple[Brown, InverseReport]:
    m = _check_model(model, "fit_inverse")
    if not isinstance(frame, Frame):
        raise TypeError(f"fit_inverse: frame: expected an ld.Frame, got {type(frame).__name__}")
    if isinstance(n_coeffs, bool) or not isinstance(n_coeffs, int) or n_coeffs < 1:
        raise ValueError(f"fit_inverse: n_coeffs: expected a positive integer, got {n_coeffs!r}")
    if criterion not in ("lsq", "minimax"):
        raise ValueError(f'fit_inverse: criterion must be "lsq" or "minimax", got {criterion!r}')
    pts = (frame.grid() if grid is None else np.asarray(grid, np.float64)).reshape(-1, 2)
    x_in, target = _image_to_ideal_pairs(m, pts)
    bad = ~np.isfinite(x_in).all(axis=1) | ~np.isfinite(target).all(axis=1)
    if bad.any():
        raise ValueError(
            f"fit_inverse: {int(bad.sum())} of {len(pts)} frame points have no ideal "
            f"position (the frame extends past the model's fold at radius "
            f"{m.invertible_radius:.6g}); use a smaller frame"
        )
    n_p = 2 if any(m.p) else 0
    radial = n_p == 0 and not any(m.s) and not any(m.tilt)
    rho = float(np.max(np.hypot(*x_in.T)))
    a = _design(x_in, n_coeffs, n_p, rho)
    y = np.concatenate([target[:, 0] - x_in[:, 0], target[:, 1] - x_in[:, 1]])
    if m.direction == "distortion":
        # The inverse's errors are in the ideal plane; the model's Jacobian J carries
        # them into the image, where the report measures them: fit J·(error).
        a, y = _to_image(m.jacobian(target), a, y)
    c = _solve(a, y)
    if criterion == "minimax":
        c = _minimax_radial(m, frame, n_coeffs, rho) if radial else lawson(a, y, c, len(pts))
    k, p = _unscale(c, n_coeffs, n_p, rho)
    inverse = Brown(k=k, p=p, direction=_opposite(m.direction))
    return inverse, inverse_report(m, inverse, frame, grid)


def _frame_radii(frame: Frame) -> tuple[float, float]:
    """Smallest and largest distance from the centre of distortion to a frame point."""
    cx, cy = frame.origin
    dx = max(0.0, -cx, cx - frame.width)
    dy = max(0.0, -cy, cy - frame.height)
    return math.hypot(dx, dy), frame.corner_radius


def _minimax_radial(m: Brown, frame: Frame, n_k: int, rho: float) -> NDArray[np.float64]:
    """Chebyshev fit of the radial inverse: min t with |w (A c − y)| ≤ t at every radius,
    errors weighted into image pixels (HiGHS's LP)."""
    from scipy.optimize import linprog

    lo, hi = _frame_radii(frame)
    j = np.arange(MINIMAX_RADII)
    r_img = lo + (hi - lo) * (1 - np.cos(np.pi * j / (MINIMAX_RADII - 1))) / 2
    pts = np.column_stack([r_img, np.zeros_like(r_img)])
    x_in, target = _image_to_ideal_pairs(m, pts)
    xi, ti = x_in[:, 0], target[:, 0]
    if m.direction == "correction":
        w = np.ones_like(xi)  # the inverse's output is already an image point
    else:
        # An ideal-plane error e becomes F'(r) e in the image.
        w = np.abs(m.jacobian(np.column_stack([ti, np.zeros_like(ti)]))[:, 0, 0])
    s = (xi / rho) ** 2
    a = np.column_stack([xi * s**i for i in range(1, n_k + 1)]) * w[:, None]
    y = (ti - xi) * w
    norms = np.linalg.norm(a, axis=0) / math.sqrt(len(a))
    norms[norms == 0] = 1.0
    an = a / norms
    # The LP solves for a correction to the least-squares solution, with its residual
    # scaled to O(1): HiGHS's 1e-7 tolerances then apply to the error, not to the
    # distortion, and sub-micro-pixel errors come out right.
    c0 = np.linalg.lstsq(an, y, rcond=None)[0]
    r0 = y - an @ c0
    scale = float(np.max(np.abs(r0))) or 1.0
    yr = r0 / scale
    # Variables (δ, t): minimize t subject to an δ − t ≤ yr and −an δ − t ≤ −yr.
    ones = np.ones((len(a), 1))
    a_ub = np.block([[an, -ones], [-an, -ones]])
    b_ub = np.concatenate([yr, -yr])
    cost = np.zeros(n_k + 1)
    cost[-1] = 1.0
    bounds = [(None, None)] * n_k + [(0, None)]
    res = linprog(cost, A_ub=a_ub, b_ub=b_ub, bounds=bounds, method="highs")
    if not res.success:  # pragma: no cover - HiGHS solves these small dense LPs
        raise RuntimeError(f"fit_inverse: minimax linear program failed: {res.message}")
    out: NDArray[np.float64] = (c0 + scale * res.x[:n_k]) / norms
    return out

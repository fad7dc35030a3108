"""Fitting any registered model to point pairs (Grompone von Gioi et al., Secs. 3–4).

``ld.fit(family, src, dst, order=…)`` finds the parameters whose direct map takes ``src``
to ``dst``: with ``direction="distortion"`` src are ideal points and dst distorted ones, so
the model's ``distort`` maps src to dst; with ``"correction"`` src are distorted and dst
ideal, and its ``undistort`` does. The residuals are D_i = |model(src_i) − dst_i| with
D̄ = √(Σ D_i² / M) and D∞ = max D_i (eqs. 15–16), in the units of the points.

How (docs/fitting.md):
- Families linear in their parameters (radial with a known centre, polynomial, Brown,
  Kannala–Brandt, Ma #0–#3, Mallon eq. 2) are one linear least-squares solve. The design
  matrix's columns are equilibrated (each scaled to unit norm: eq. 11's T₁, which for
  monomials is the same as normalizing the coordinates, eq. 14) and solved by QR, never by
  the normal equations, which square the condition number: stable to order 20.
- The others, and any family with an unknown centre or homography, run Levenberg–Marquardt
  (SciPy's MINPACK) on the geometric residual with the engine's analytic Jacobians (dual
  numbers), raising the order one at a time from the previous solution; the rational model
  starts from the lifted linear solution (Sec. 3.1).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg
from numpy.typing import NDArray
from scipy.optimize import least_squares
from threadpoolctl import ThreadpoolController

from . import _core
from ._arrays import as_points
from ._model import Model, RegistryModel, check_direction
from .brown import Brown
from .zoo import model as build_model
from .zoo import registry

__all__ = ["FitResult", "fit", "n_params"]

#: Families whose direct map is linear in the parameters (for given source points).
LINEAR = frozenset(
    {"radial", "polynomial", "brown", "kannala_brandt", "ma0", "ma1", "ma2", "ma3", "mallon2"}
)
#: Families a shift of the centre maps into themselves (Sec. 3.2).
TRANSLATION_INVARIANT = frozenset({"polynomial", "rational"})
#: Default order when none is given.
DEFAULT_ORDER = {
    "radial": 4,
    "division": 4,
    "fov": 3,
    "polynomial": 3,
    "rational": 2,
    "brown": 3,
    "kannala_brandt": 4,
}
#: The most parameters a fixed-size family is searched for (COLMAP's
#: RAD_TAN_THIN_PRISM_FISHEYE has 12).
MAX_FIXED_PARAMS = 32
#: Levenberg–Marquardt stops when the cost changes by less than this fraction (far below
#: the 1e-8 px the studies resolve on kilopixel coordinates).
LM_TOL = 1e-15
#: Evaluations per LM run, times the number of parameters.
LM_EVALS_PER_PARAM = 200
#: Iterations allowed to the rational model's LM: enough to settle from the lifted start
#: (Grompone von Gioi et al. note that it often stalls in a local minimum anyway).
RATIONAL_MAX_ITERATIONS = 300
#: Below this many points the engine runs on one thread: its workers' spin-wait would
#: otherwise compete with BLAS's for the same cores between the many small calls of a fit.
SINGLE_THREAD_BELOW = 50_000


def _threads(n: int) -> int | None:
    return 1 if n < SINGLE_THREAD_BELOW else None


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


def n_params(family: str, order: int) -> int:
    """Length of the parameter vector of ``family`` at ``order``."""
    if family in ("radial", "division"):
        return order + 1
    if family == "fov":
        return order + 1
    if family == "polynomial":
        return (order + 1) * (order + 2)
    if family == "rational":
        return 3 * (order + 1) * (order + 2) // 2
    if family == "brown":
        return order + 2
    if family == "kannala_brandt":
        return order
    # Fixed-size families: the registry knows the only layout.
    for n in range(1, MAX_FIXED_PARAMS + 1):
        try:
            _core.layout_for(family, n)
            return n
        except ValueError:
            continue
    raise ValueError(f"{family}: no parameter count found")


def _orders(family: str, order: int | None) -> list[int]:
    """The orders the incremental fit visits, lowest first."""
    if family in DEFAULT_ORDER:
        o = DEFAULT_ORDER[family] if order is None else order
        if isinstance(o, bool) or not isinstance(o, int) or o < 1:
            raise ValueError(f"fit: order must be a positive integer for {family}, got {o!r}")
        return list(range(1, o + 1))
    if order is not None:
        raise ValueError(f"fit: {family} has a fixed set of parameters; do not give order")
    return [0]


def _build(
    family: str, theta: NDArray[np.float64], direction: str, center: tuple[float, float] | None
) -> Model:
    if family == "brown":
        k, p = theta[:-2], theta[-2:]
        m: Model = Brown(k=k.tolist(), p=p.tolist(), direction=direction)
        if center is not None:
            # Brown's dataclass has no centre: carry it on a registry model.
            return RegistryModel("brown", m.layout(), m.params.tolist(), direction, center)
        return m
    layout = _core.layout_for(family, len(theta))
    return RegistryModel(family, layout, theta.tolist(), direction, center)


def _identity(family: str, order: int, scale: float) -> NDArray[np.float64]:
    """Parameters of (close to) the identity map: where LM starts at the lowest order."""
    n = n_params(family, order)
    t = np.zeros(n)
    if family in ("radial", "division"):
        t[0] = 1.0
    elif family == "fov":
        t[1] = 0.1 / scale  # ω: a small field of view, so tan(ω r)/(2 r tan(ω/2)) ≈ 1
    elif family == "polynomial":
        terms = n // 2
        t[terms - 3] = 1.0  # a·x
        t[2 * terms - 2] = 1.0  # b·y
    elif family == "rational":
        terms = n // 3
        t[terms - 3] = 1.0
        t[2 * terms - 2] = 1.0
        t[3 * terms - 1] = 1.0
    return t


def _pad(family: str, prev: NDArray[np.float64], order: int) -> NDArray[np.float64]:
    """The previous order's solution as a start for the next one (new terms zero)."""
    n = n_params(family, order)
    if family == "brown":
        return np.concatenate([prev[:-2], np.zeros(n - len(prev)), prev[-2:]])
    if family in ("polynomial", "rational"):
        return _lift_poly(prev, order, 2 if family == "polynomial" else 3)
    return np.concatenate([prev, np.zeros(n - len(prev))])


def _exponents(order: int) -> list[tuple[int, int]]:
    return [(i, d - i) for d in range(order, -1, -1) for i in range(d, -1, -1)]


def _lift_poly(prev: NDArray[np.float64], order: int, groups: int) -> NDArray[np.float64]:
    old = _exponents(order - 1)
    new = _exponents(order)
    index = {e: i for i, e in enumerate(new)}
    out = np.zeros(groups * len(new))
    for g in range(groups):
        for i, e in enumerate(old):
            out[g * len(new) + index[e]] = prev[g * len(old) + i]
    return out


def _vandermonde(x: NDArray[np.float64], order: int) -> NDArray[np.float64]:
    """Monomials x^i y^j in eq. 4's order, one column each (column-major: each monomial is
    one product of a lower one by x or y, on contiguous memory)."""
    ex = _exponents(order)
    index = {e: t for t, e in enumerate(ex)}
    out = np.empty((len(x), len(ex)), order="F")
    xs, ys = np.ascontiguousarray(x[:, 0]), np.ascontiguousarray(x[:, 1])
    # Lowest degree first, so every factor is already there.
    for t in range(len(ex) - 1, -1, -1):
        i, j = ex[t]
        if i == 0 and j == 0:
            out[:, t] = 1.0
        elif i > 0:
            np.multiply(out[:, index[(i - 1, j)]], xs, out=out[:, t])
        else:
            np.multiply(out[:, index[(0, j - 1)]], ys, out=out[:, t])
    return out


#: Corrected semi-normal equations are accepted when their last refinement step moved the
#: solution by less than this (relative); otherwise QR decides.
CSNE_ACCEPT = 1e-10
#: Each refinement step multiplies the error by about cond(A)²·eps: 4e-4 for the D700's
#: 9-coefficient inverse (cond 1.4e6), which needs three steps where two were allowed, and
#: 0.02 at cond 1e7, which needs six. Beyond this many QR is cheaper.
CSNE_MAX_STEPS = 8
#: A step that shrinks the previous one by less than this factor will not settle within
#: CSNE_MAX_STEPS: QR takes over at once instead of after the remaining steps.
CSNE_MIN_CONTRACTION = 0.05


def _solve(a: NDArray[np.float64], y: NDArray[np.float64]) -> NDArray[np.float64]:
    """Least squares min |A x − y| with A's columns equilibrated (eq. 11's T₁).

    Corrected semi-normal equations (Björck): the Cholesky factor R of the equilibrated
    AᵀA, then refinement steps x += R⁻¹R⁻ᵀ Aᵀ(y − A x) until a step is below
    ``CSNE_ACCEPT`` of x. Each step multiplies the error by about cond(A)²·eps, so for
    cond(A) up to ~1e7 (order-20 monomials on an image) the result is as accurate as QR's,
    at a fraction of the cost (AᵀA is one BLAS-3 call, a step two passes over A). When
    Cholesky fails or the steps stop contracting, QR with column pivoting (LAPACK gelsy)
    solves it instead.
    """
    g = a.T @ a
    norms = np.sqrt(np.diag(g)).copy()
    norms[norms == 0] = 1.0
    gs = g / np.outer(norms, norms)
    an = a / norms
    settled = False
    try:
        c = scipy.linalg.cho_factor(gs, check_finite=False)
        x = scipy.linalg.cho_solve(c, an.T @ y, check_finite=False)
        previous = float(np.linalg.norm(x))
        for _ in range(CSNE_MAX_STEPS):
            step = scipy.linalg.cho_solve(c, an.T @ (y - an @ x), check_finite=False)
            x = x + step
            size = float(np.linalg.norm(step))
            if not np.isfinite(size):
                break
            if size <= CSNE_ACCEPT * max(float(np.linalg.norm(x)), 1e-300):
                settled = True
                break
            if size > CSNE_MIN_CONTRACTION * previous:
                break
            previous = size
    except np.linalg.LinAlgError:
        pass
    if not settled:
        x, *_ = scipy.linalg.lstsq(an, y, lapack_driver="gelsy", check_finite=False)
    out: NDArray[np.float64] = (x.T / norms).T
    return out


def _linear(
    family: str, order: int, src: NDArray[np.float64], dst: NDArray[np.float64], direction: str
) -> NDArray[np.float64]:
    """The exact least-squares solution of a family linear in its parameters."""
    if family == "polynomial":
        v = _vandermonde(src, order)
        coef = _solve(v, dst)  # both components share the design matrix
        return np.concatenate([coef[:, 0], coef[:, 1]])
    # Otherwise the engine's parameter Jacobian is the design matrix: direct = A θ + b.
    zero = np.zeros(n_params(family, order))
    m = _build(family, zero, direction, None)
    a = m.jacobian(src, wrt="params", threads=_threads(len(src)))  # (M, 2, P)
    b = m.direct(src, threads=_threads(len(src)))
    rows = np.concatenate([a[:, 0, :], a[:, 1, :]])
    rhs = np.concatenate([dst[:, 0] - b[:, 0], dst[:, 1] - b[:, 1]])
    return _solve(rows, rhs)


def _lifted_rational(
    order: int, src: NDArray[np.float64], dst: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Sec. 3.1's lifted linear solution: A − x′ C = 0, B − y′ C = 0 with C's constant 1."""
    v = _vandermonde(src, order)
    t = v.shape[1]
    m = len(src)
    zeros = np.zeros((m, t))
    vc = v[:, :-1]  # C without its constant term
    rows = np.block([[v, zeros, -dst[:, 0:1] * vc], [zeros, v, -dst[:, 1:2] * vc]])
    rhs = np.concatenate([dst[:, 0], dst[:, 1]])
    sol = _solve(rows, rhs)
    return np.concatenate([sol, [1.0]])


def _algebraic_start(
    family: str, order: int, src: NDArray[np.float64], dst: NDArray[np.float64]
) -> NDArray[np.float64] | None:
    """A linear start for models that are linear once their denominator is multiplied
    out: division, dst · D(r) = src; Mallon eq. 5, (dst − src)(1 + 4a5 r² + 6a6 r⁴) =
    −src (a1 r² + … + a4 r⁸), the "numerator form". It minimizes an algebraic error, so LM
    refines it."""
    r = np.hypot(*src.T)
    if family == "division":
        # src ≈ dst · Σ d_i r^i: linear in d
        a = np.concatenate(
            [
                dst[:, 0:1] * r[:, None] ** np.arange(order + 1),
                dst[:, 1:2] * r[:, None] ** np.arange(order + 1),
            ]
        )
        return _solve(a, np.concatenate([src[:, 0], src[:, 1]]))
    if family == "mallon5":
        s2 = r * r
        cols = []
        for comp in (0, 1):
            p, q = src[:, comp], dst[:, comp] - src[:, comp]
            cols.append(
                np.column_stack(
                    [p * s2, p * s2**2, p * s2**3, p * s2**4, 4 * q * s2, 6 * q * s2**2]
                )
            )
        a = np.concatenate(cols)
        rhs = -np.concatenate([dst[:, 0] - src[:, 0], dst[:, 1] - src[:, 1]])
        return _solve(a, rhs)
    return None


def _homography_apply(h: NDArray[np.float64], y: NDArray[np.float64]) -> NDArray[np.float64]:
    w = h[6] * y[:, 0] + h[7] * y[:, 1] + 1.0
    return np.column_stack(
        [
            (h[0] * y[:, 0] + h[1] * y[:, 1] + h[2]) / w,
            (h[3] * y[:, 0] + h[4] * y[:, 1] + h[5]) / w,
        ]
    )


def _homography_jacobians(
    h: NDArray[np.float64], y: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """∂H(y)/∂y (M, 2, 2) and ∂H(y)/∂h (M, 2, 8) for h = (h11..h32), h33 = 1."""
    x0, x1 = y[:, 0], y[:, 1]
    w = h[6] * x0 + h[7] * x1 + 1.0
    u = (h[0] * x0 + h[1] * x1 + h[2]) / w
    v = (h[3] * x0 + h[4] * x1 + h[5]) / w
    jy = np.empty((len(y), 2, 2))
    jy[:, 0, 0] = (h[0] - u * h[6]) / w
    jy[:, 0, 1] = (h[1] - u * h[7]) / w
    jy[:, 1, 0] = (h[3] - v * h[6]) / w
    jy[:, 1, 1] = (h[4] - v * h[7]) / w
    jh = np.zeros((len(y), 2, 8))
    jh[:, 0, 0], jh[:, 0, 1], jh[:, 0, 2] = x0 / w, x1 / w, 1 / w
    jh[:, 1, 3], jh[:, 1, 4], jh[:, 1, 5] = x0 / w, x1 / w, 1 / w
    jh[:, 0, 6], jh[:, 0, 7] = -u * x0 / w, -u * x1 / w
    jh[:, 1, 6], jh[:, 1, 7] = -v * x0 / w, -v * x1 / w
    return jy, jh


def _lm(
    family: str,
    theta0: NDArray[np.float64],
    src: NDArray[np.float64],
    dst: NDArray[np.float64],
    direction: str,
    center0: tuple[float, float] | None,
    fit_center: bool,
    homography0: NDArray[np.float64] | None,
    fixed: Sequence[int] = (),
) -> tuple[NDArray[np.float64], tuple[float, float] | None, NDArray[np.float64] | None, int]:
    """Levenberg–Marquardt over the free parameters, the centre and the homography."""
    n = len(theta0)
    nt = _threads(len(src))
    free = np.array([i for i in range(n) if i not in set(fixed)], dtype=int)
    n_free = len(free)
    n_c = 2 if fit_center else 0
    n_h = 8 if homography0 is not None else 0
    z0 = np.concatenate(
        [
            theta0[free],
            np.asarray(center0 if fit_center else [], float),
            [] if homography0 is None else homography0,
        ]
    )

    def unpack(z: NDArray[np.float64]) -> tuple[NDArray[np.float64], Any, Any]:
        theta = theta0.copy()
        theta[free] = z[:n_free]
        c = tuple(z[n_free : n_free + n_c]) if fit_center else center0
        h = z[n_free + n_c :] if n_h else None
        return theta, c, h

    def model_at(z: NDArray[np.float64]) -> tuple[Model | None, Any, Any]:
        theta, c, h = unpack(z)
        try:
            return _build(family, theta, direction, c), c, h
        except ValueError:
            return None, c, h  # a degenerate step (e.g. d0 = 0): reported as a huge residual

    def residual(z: NDArray[np.float64]) -> NDArray[np.float64]:
        m, _, h = model_at(z)
        if m is None:
            return np.full(2 * len(src), 1e30)
        y = m.direct(src, threads=nt)
        if h is not None:
            y = _homography_apply(h, y)
        r = (y - dst).ravel()
        return np.where(np.isfinite(r), r, 1e30)

    def jacobian(z: NDArray[np.float64]) -> NDArray[np.float64]:
        m, _, h = model_at(z)
        if m is None:
            return np.zeros((2 * len(src), len(z)))
        jp = m.jacobian(src, wrt="params", threads=nt)[:, :, free]
        blocks = [jp]
        if fit_center:
            # direct(x) = c + g(x − c): ∂/∂c = I − J_g(x − c)
            jpt = m.jacobian(src, wrt="point", threads=nt)
            blocks.append(np.eye(2)[None, :, :] - jpt)
        j = np.concatenate(blocks, axis=2)
        if h is not None:
            jy, jh = _homography_jacobians(h, m.direct(src, threads=nt))
            j = np.einsum("mij,mjk->mik", jy, j)
            j = np.concatenate([j, jh], axis=2)
        out = j.reshape(2 * len(src), -1)
        return np.where(np.isfinite(out), out, 0.0)

    res = least_squares(
        residual,
        z0,
        jac=jacobian,
        method="lm",
        x_scale="jac",
        ftol=LM_TOL,
        xtol=LM_TOL,
        gtol=LM_TOL,
        max_nfev=LM_EVALS_PER_PARAM * max(1, len(z0)),
    )
    theta, c, h = unpack(res.x)
    return theta, c, h, int(res.nfev)


def _marquardt(
    residual: Any, normal: Any, z0: NDArray[np.float64], max_iterations: int
) -> tuple[NDArray[np.float64], int]:
    """Levenberg–Marquardt with Marquardt's diagonal scaling: each damped step solves
    (JᵀJ + λ diag JᵀJ) δ = −Jᵀr by Cholesky, with ``normal(z)`` giving (JᵀJ, Jᵀr) directly.
    For the rational model those come from three small products of the Vandermonde
    matrix, so a step costs a few milliseconds where MINPACK's unblocked QR of the full J
    takes a tenth of a second. The damping keeps the squared conditioning harmless: a step
    only has to lower the residual, which is always evaluated exactly."""
    z = z0.copy()
    r = residual(z)
    cost = float(r @ r)
    lam = 1e-3
    evals = 1
    for _ in range(max_iterations):
        h, g = normal(z)
        d = np.diag(h).copy()
        d[d == 0] = 1.0
        improved, rel = False, 0.0
        while lam < 1e16:
            try:
                c = scipy.linalg.cho_factor(h + lam * np.diag(d), check_finite=False)
            except np.linalg.LinAlgError:
                lam *= 10
                continue
            zn = z - scipy.linalg.cho_solve(c, g, check_finite=False)
            rn = residual(zn)
            evals += 1
            cn = float(rn @ rn)
            if cn < cost:
                improved, rel = True, (cost - cn) / max(cost, 1e-300)
                z, cost = zn, cn
                lam = max(lam / 3, 1e-12)
                break
            lam *= 4
        if not improved or rel < LM_TOL * 1e3:
            break
    return z, evals


def _lm_rational(
    theta0: NDArray[np.float64], src: NDArray[np.float64], dst: NDArray[np.float64], order: int
) -> tuple[NDArray[np.float64], int]:
    """LM for the rational model with a known centre, C's constant fixed to 1. With V the
    Vandermonde matrix of the source points, x' = Va / Vc and y' = Vb / Vc, so
    J = [[V/Vc, 0, −x′V′/Vc], [0, V/Vc, −y′V′/Vc]] (V′ without the constant column) and
    JᵀJ, Jᵀr are assembled block by block without forming J."""
    v = _vandermonde(src, order)
    t = v.shape[1]

    def parts(z: NDArray[np.float64]) -> tuple[Any, Any, Any]:
        a, b, c = z[:t], z[t : 2 * t], np.append(z[2 * t :], 1.0)
        den = v @ c
        return v @ a / den, v @ b / den, den

    def residual(z: NDArray[np.float64]) -> NDArray[np.float64]:
        xp, yp, _ = parts(z)
        r = np.concatenate([xp - dst[:, 0], yp - dst[:, 1]])
        return np.where(np.isfinite(r), r, 1e30)

    def normal(z: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        xp, yp, den = parts(z)
        rx, ry = xp - dst[:, 0], yp - dst[:, 1]
        vd = v / den[:, None]
        vc = vd[:, :-1]
        aa = vd.T @ vd
        ac = -(vd.T @ (xp[:, None] * vc))
        bc = -(vd.T @ (yp[:, None] * vc))
        cc = vc.T @ ((xp * xp + yp * yp)[:, None] * vc)
        zero = np.zeros((t, t))
        h = np.block([[aa, zero, ac], [zero, aa, bc], [ac.T, bc.T, cc]])
        g = np.concatenate([vd.T @ rx, vd.T @ ry, -(vc.T @ (xp * rx + yp * ry))])
        return h, g

    z, evals = _marquardt(residual, normal, theta0[:-1], RATIONAL_MAX_ITERATIONS)
    return np.append(z, 1.0), evals


def _rational_normalized(
    src: NDArray[np.float64],
    dst: NDArray[np.float64],
    order: int,
    start: NDArray[np.float64] | None = None,
) -> tuple[NDArray[np.float64], int]:
    """The rational fit in coordinates scaled to a mean radius of 1 (the paper's second
    normalization, Sec. 3.1): in pixels its high-order terms would span 10^±300 and the
    normal matrix would underflow. The model is homogeneous, so the result converts back
    exactly: a coefficient of degree d is multiplied by α^(1−d) in A and B, α^(−d) in C.
    ``start`` (in the caller's units, C's constant 1) replaces the lifted linear start."""
    alpha = float(np.mean(np.hypot(*src.T))) or 1.0
    u, w = src / alpha, dst / alpha
    deg = np.array([i + j for i, j in _exponents(order)], dtype=float)
    scale = np.concatenate([alpha ** (1 - deg), alpha ** (1 - deg), alpha ** (-deg)])
    theta0 = _lifted_rational(order, u, w) if start is None else start / scale
    theta, evals = _lm_rational(theta0, u, w, order)
    return theta * scale, evals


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


_BLAS: ThreadpoolController | None = None
#: ``len(sys.modules)`` when ``_BLAS`` looked for the libraries.
_BLAS_MODULES = -1


def one_blas_thread() -> Any:
    """A context limiting BLAS to one thread. The libraries are looked for again only
    after a module was imported (a fresh ``threadpool_limits`` scans the process's loaded
    libraries every time: 2.4 ms, as long as a whole radial fit of 5104 points); a BLAS
    is loaded only by an import (SciPy's own OpenBLAS, an extension's), which a
    controller made before it would leave on all its threads."""
    global _BLAS, _BLAS_MODULES
    if _BLAS is None or _BLAS_MODULES != len(sys.modules):
        _BLAS = ThreadpoolController()
        _BLAS_MODULES = len(sys.modules)
    return _BLAS.limit(limits=1, user_api="blas")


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
    info = registry().get(family)
    if info is None:
        raise ValueError(
            f"fit: unknown family {family!r}; the registered models are {list(registry())}"
        )
    check_direction(direction)
    s, shape_s = as_points(src, "src")
    d, shape_d = as_points(dst, "dst")
    if shape_s != shape_d:
        raise ValueError(f"fit: src has shape {shape_s} and dst {shape_d}; they must match")
    ok = np.isfinite(s).all(axis=1) & np.isfinite(d).all(axis=1)
    if not ok.all():
        raise ValueError(f"fit: {int((~ok).sum())} point pairs have NaN or inf; remove them first")
    orders = _orders(family, order)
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
    _check_determined(prob, family, orders[-1])
    sol = _solve_family(prob, family, orders[-1])
    m = _build(family, sol.theta, direction, sol.center)
    y = m.direct(s, threads=_threads(len(s)))
    if sol.h is not None:
        y = _homography_apply(sol.h, y)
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

    def centre_fitted(self, family: str) -> bool:
        # A shift of the centre only changes these models' coefficients: the centre is
        # not identifiable, so it stays where it starts (Sec. 3.2).
        return self.fit_center and family not in TRANSLATION_INVARIANT

    def exact(self, family: str) -> bool:
        """Whether ``family``'s fit is one linear least-squares solve, hence the global
        minimum: nothing it contains can fit better."""
        return family in LINEAR and not self.homography and not self.centre_fitted(family)

    @property
    def offset(self) -> NDArray[np.float64]:
        return np.zeros(2) if self.center0 is None else np.asarray(self.center0)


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
        m = _build(family, theta, prob.direction, center)
    except ValueError:
        return _Solution(theta, center, h, math.inf)
    y = m.direct(prob.s, threads=_threads(len(prob.s)))
    if h is not None:
        y = _homography_apply(h, y)
    cost = float(np.sum((y - prob.d) ** 2))
    return _Solution(theta, center, h, cost if math.isfinite(cost) else math.inf)


def _check_determined(prob: _Problem, family: str, order: int) -> None:
    """A fit with fewer equations than unknowns has infinitely many exact solutions: any
    one returned would look perfect (D̄ ≈ 1e-17) and mean nothing."""
    n_theta = n_params(family, order) - (1 if family == "rational" else 0)  # C's constant
    parts = [f"{n_theta} parameters"]
    unknowns = n_theta
    if prob.centre_fitted(family):
        parts.append("2 for the centre")
        unknowns += 2
    if prob.homography:
        parts.append("8 for the homography")
        unknowns += 8
    what = family if family not in DEFAULT_ORDER else f"{family} of order {order}"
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


Embed = Callable[[NDArray[np.float64]], NDArray[np.float64]]


def _at(n: int, values: dict[int, float]) -> NDArray[np.float64]:
    out = np.zeros(n)
    for i, v in values.items():
        out[i] = v
    return out


def _contained(family: str, order: int) -> list[tuple[str, int, Embed]]:
    """The fits a fit of ``family`` at ``order`` must never lose to: the families whose
    formula is a special case of its own, each with the map of their parameters into its
    own (order 0 for a family with a fixed set). Only the direct containments are listed;
    the rest follow, since each contained fit enforces its own (docs/fitting.md#nesting).
    """
    n = n_params(family, order)
    out: list[tuple[str, int, Embed]] = []
    if family in DEFAULT_ORDER and family != "rational" and order > 1:
        # The same family one order lower, its new terms zero. Not for the rational model:
        # each of its orders is a full nonlinear fit of its own.
        out.append((family, order - 1, lambda t: _pad(family, t, order)))
    if family == "rational":
        # C = 1 (its constant is the last monomial).
        t = len(_exponents(order))
        out.append(("polynomial", order, lambda a: np.concatenate([a, _at(t, {t - 1: 1.0})])))
    elif family == "radial":
        # Ma et al.'s polynomials in r: 1 + k r, 1 + k1 r + k2 r², 1 + k1 r² + k2 r⁴.
        if order == 1:
            out.append(("ma1", 0, lambda k: _at(n, {0: 1.0, 1: k[0]})))
        if order == 2:
            out.append(("ma3", 0, lambda k: _at(n, {0: 1.0, 1: k[0], 2: k[1]})))
        if order == 4:
            out.append(("ma0", 0, lambda k: _at(n, {0: 1.0, 2: k[0], 4: k[1]})))
    elif family == "division":
        # r / (1 + k r) and r / (1 + k1 r + k2 r²); Fitzgibbon's and ma5 through ma7.
        if order == 1:
            out.append(("ma4", 0, lambda k: _at(n, {0: 1.0, 1: k[0]})))
        if order == 2:
            out.append(("ma7", 0, lambda k: _at(n, {0: 1.0, 1: k[0], 2: k[1]})))
    elif family == "brown":
        # Brown's θ is k…, p1, p2: Ma's 1 + k r² and 1 + k1 r² + k2 r⁴ without decentering.
        if order == 1:
            out.append(("ma2", 0, lambda k: _at(n, {0: k[0]})))
        if order == 2:
            out.append(("ma0", 0, lambda k: _at(n, {0: k[0], 1: k[1]})))
    else:
        out += _FIXED_CONTAINED.get(family, [])
    return out


#: Direct containments among the fixed families (Ma et al.'s Table II; Mallon & Whelan's
#: eqs. 2–5, where δ = (a1 s + a2 s² + a3 s³ + a4 s⁴) / (1 + 4 a5 s + 6 a6 s²), s = r²).
_FIXED_CONTAINED: dict[str, list[tuple[str, int, Embed]]] = {
    "ma0": [("ma2", 0, lambda k: np.array([k[0], 0.0]))],
    "ma3": [
        ("ma1", 0, lambda k: np.array([k[0], 0.0])),
        ("ma2", 0, lambda k: np.array([0.0, k[0]])),
    ],
    # (1 + k1 r) / (1 + k2 r²)
    "ma6": [
        ("ma1", 0, lambda k: np.array([k[0], 0.0])),
        ("ma5", 0, lambda k: np.array([0.0, k[0]])),
    ],
    # 1 / (1 + k1 r + k2 r²); Fitzgibbon's 1 / (1 + λ r²) is ma5's formula.
    "ma7": [
        ("ma4", 0, lambda k: np.array([k[0], 0.0])),
        ("ma5", 0, lambda k: np.array([0.0, k[0]])),
        ("fitzgibbon", 0, lambda k: np.array([0.0, k[0]])),
    ],
    # (1 + k1 r) / (1 + k2 r + k3 r²)
    "ma8": [
        ("ma6", 0, lambda k: np.array([k[0], 0.0, k[1]])),
        ("ma7", 0, lambda k: np.array([0.0, k[0], k[1]])),
    ],
    # (1 + k1 r²) / (1 + k2 r + k3 r²)
    "ma9": [
        ("ma2", 0, lambda k: np.array([k[0], 0.0, 0.0])),
        ("ma7", 0, lambda k: np.array([0.0, k[0], k[1]])),
    ],
    "mallon5": [
        # eq. 4: δ = (k1 s + k2 s²) / (1 + 4 k1 s + 6 k2 s²)
        ("mallon4", 0, lambda k: np.array([k[0], k[1], 0.0, 0.0, k[0], k[1]])),
        # eq. 3: numerator k1 s + (k2 + k1²) s² + 2 k1 k2 s³ + k2² s⁴, eq. 4's denominator
        (
            "mallon3",
            0,
            lambda k: np.array([k[0], k[1] + k[0] ** 2, 2 * k[0] * k[1], k[1] ** 2, k[0], k[1]]),
        ),
        # eq. 2: δ = k1 s + k2 s², denominator 1
        ("mallon2", 0, lambda k: np.array([k[0], k[1], 0.0, 0.0, 0.0, 0.0])),
        # Fitzgibbon: p / (1 + λ s) = p (1 − λ s / (1 + λ s))
        ("fitzgibbon", 0, lambda k: np.array([k[0], 0.0, 0.0, 0.0, k[0] / 4, 0.0])),
    ],
}


def _solve_family(prob: _Problem, family: str, order: int) -> _Solution:
    """The fit of ``family`` at ``order``: its own, then from each family it contains
    whenever that one fits better, keeping the best (a nested family never fits worse
    than one it contains)."""
    key = (family, order)
    if key in prob.memo:
        return prob.memo[key]
    best = _own(prob, family, order)
    if not prob.exact(family):
        for inner, inner_order, embed in _contained(family, order):
            sub = _solve_family(prob, inner, inner_order)
            if not sub.cost < best.cost:
                continue
            embedded = _solution(prob, family, embed(sub.theta), sub.center, sub.h)
            refined = _refine(prob, family, order, embedded)
            best = min((best, embedded, refined), key=lambda x: x.cost)
    prob.memo[key] = best
    return best


def _own(prob: _Problem, family: str, order: int) -> _Solution:
    """The family's own fit, from its own start."""
    s, d, off = prob.s, prob.d, prob.offset
    fit_c = prob.centre_fitted(family)
    h0 = np.array([1.0, 0, 0, 0, 1.0, 0, 0, 0]) if prob.homography else None
    if family in LINEAR and not prob.homography:
        theta = _linear(family, order, s - off, d - off, prob.direction)
        c = prob.center0
        if fit_c:
            theta, c, _, ne = _lm(family, theta, s, d, prob.direction, c, True, None)
            prob.evaluations += ne
        return _solution(prob, family, theta, c, None)
    if family == "rational":
        # Its lifted linear solution at the target order (Sec. 3.1).
        if not prob.homography:
            theta, ne = _rational_normalized(s - off, d - off, order)
            prob.evaluations += ne
            return _solution(prob, family, theta, prob.center0, None)
        start = _lifted_rational(order, s - off, d - off)
        theta, c, h, ne = _lm(
            family, start, s, d, prob.direction, prob.center0, False, h0, [len(start) - 1]
        )
        prob.evaluations += ne
        return _solution(prob, family, theta, c, h)
    if family in DEFAULT_ORDER and order > 1:
        # Incremental LM: the order below's solution with its new terms zero.
        prev = _solve_family(prob, family, order - 1)
        start, c, h = _pad(family, prev.theta, order), prev.center, prev.h
        if family == "fov" and h is None:
            start = _fov_start(prob, start, c)
    else:
        # From the identity and, where the family has one, from its algebraic start: the
        # algebraic error's minimum is not the geometric one's, and on noisy Mallon data
        # LM from either ends in the better minimum at some levels and not at others.
        scale = float(np.mean(np.hypot(*(s - off).T))) or 1.0
        alg = _algebraic_start(family, order, s - off, d - off)
        starts = [_identity(family, order, scale)] + ([] if alg is None else [alg])
        best: _Solution | None = None
        for start in starts:
            theta, c, h, ne = _lm(family, start, s, d, prob.direction, prob.center0, fit_c, h0)
            prob.evaluations += ne
            sol = _solution(prob, family, theta, c, h)
            best = sol if best is None or sol.cost < best.cost else best
        assert best is not None
        return best
    theta, c, h, ne = _lm(family, start, s, d, prob.direction, c, fit_c, h)
    prob.evaluations += ne
    return _solution(prob, family, theta, c, h)


def _fov_start(
    prob: _Problem, theta: NDArray[np.float64], center: tuple[float, float] | None
) -> NDArray[np.float64]:
    """The FOV model is linear in every parameter but ω (k0, k2…kn): at the order
    below's ω, the exact least-squares values of the others. From the padded solution
    alone LM can stall: near ω = 0, where the model is even in ω and its ω column of J
    nearly vanishes, MINPACK's column scaling makes every ω step huge, each one is
    rejected, and which order-n fit comes out depends on the last bits of the input."""
    off = np.zeros(2) if center is None else np.asarray(center)
    src, dst = prob.s - off, prob.d - off
    base = np.zeros_like(theta)
    base[1] = theta[1]
    try:
        m = _build("fov", base, prob.direction, None)
    except ValueError:
        return theta
    nt = _threads(len(src))
    a = m.jacobian(src, wrt="params", threads=nt)
    b = m.direct(src, threads=nt)
    cols = [i for i in range(len(theta)) if i != 1]
    rows = np.concatenate([a[:, 0, cols], a[:, 1, cols]])
    rhs = np.concatenate([dst[:, 0] - b[:, 0], dst[:, 1] - b[:, 1]])
    if not (np.all(np.isfinite(rows)) and np.all(np.isfinite(rhs))):
        return theta
    out = base.copy()
    out[cols] = _solve(rows, rhs)
    return out


def _refine(prob: _Problem, family: str, order: int, start: _Solution) -> _Solution:
    """LM of ``family`` from ``start`` (an embedded contained fit)."""
    s, d, off = prob.s, prob.d, prob.offset
    if family == "rational" and not prob.homography:
        theta, ne = _rational_normalized(s - off, d - off, order, start.theta)
        prob.evaluations += ne
        return _solution(prob, family, theta, prob.center0, None)
    fixed = [len(start.theta) - 1] if family == "rational" else []
    theta, c, h, ne = _lm(
        family,
        start.theta,
        s,
        d,
        prob.direction,
        start.center,
        prob.centre_fitted(family),
        start.h,
        fixed,
    )
    prob.evaluations += ne
    return _solution(prob, family, theta, c, h)


# --- the max-error criterion ------------------------------------------------------------
# Conversions are judged by their largest error over the frame (``ld.convert``'s
# --max-error), and a least-squares fit does not minimize that: it trades a large error at
# a corner for small ones everywhere else. The minimax criterion starts from the
# least-squares fit and lowers its largest error (docs/fitting.md#criterion).

#: What a conversion fit minimizes: "lsq" the RMS error over the frame's grid (D̄, eq. 15),
#: "minimax" its largest error (D∞, eq. 16), refined from the least-squares fit.
CRITERIA = ("lsq", "minimax")
#: Lawson reweighting passes; each costs one weighted least-squares solve, and the max
#: error settles within a few tens (the D300 → Metashape fit: 0.00523 px after 60 passes,
#: 0.00522 px after 1000).
LAWSON_PASSES = 60
#: Linearizations the minimax refinement of a model runs. One is exact for a model linear
#: in its parameters (Brown's distortion, Kannala–Brandt, ptlens); a nonlinear one is
#: linearized again at each accepted step.
MINIMAX_LINEARIZATIONS = 8
#: A linearization whose step lowers the max error by less than this fraction of it ends
#: the refinement: the next would move it by round-off (or, for a nonlinear model, past
#: where the linearization holds).
MINIMAX_MIN_GAIN = 1e-3
#: A step whose errors differ from the linearization's prediction by less than this
#: fraction of the max error shows a map linear in its parameters (the prediction is then
#: exact to round-off): no second linearization is run.
MINIMAX_LINEAR = 1e-6
#: Halvings of a linearized step tried before the refinement gives up on it: a nonlinear
#: model (Brown with a denominator, division, FOV) can overshoot along the full step.
MINIMAX_HALVINGS = 8


def check_criterion(criterion: object, what: str) -> str:
    """``criterion`` when it is one of :data:`CRITERIA`, else a ``ValueError`` naming
    ``what`` (the function or flag)."""
    if not isinstance(criterion, str) or criterion not in CRITERIA:
        raise ValueError(f'{what}: criterion must be "lsq" or "minimax", got {criterion!r}')
    return criterion


def lawson(
    a: NDArray[np.float64],
    y: NDArray[np.float64],
    c0: NDArray[np.float64],
    n: int,
    passes: int = LAWSON_PASSES,
) -> NDArray[np.float64]:
    """Lawson's algorithm for min over c of max_i |(A c − y)_i| with each point i's error
    the length of its (x, y) pair (rows x components then y components, ``n`` points):
    reweight each point by its error so the largest errors dominate, keeping the solution
    with the smallest max error — never worse than the start ``c0``."""
    r0 = a @ c0 - y
    best, best_max = c0, float(np.hypot(r0[:n], r0[n:]).max())
    w = np.full(n, 1.0 / n)
    for _ in range(passes):
        sw = np.sqrt(np.concatenate([w, w]))
        c = _solve(a * sw[:, None], y * sw)
        r = a @ c - y
        e = np.hypot(r[:n], r[n:])
        if e.max() < best_max:
            best, best_max = c, float(e.max())
        w = w * e
        total = w.sum()
        if total == 0 or not np.isfinite(total):
            break
        w /= total
    return best


def refine_max(
    model: Model,
    src: NDArray[np.float64],
    dst: NDArray[np.float64],
    scale: NDArray[np.float64] | None = None,
    judged: NDArray[np.float64] | None = None,
    floor: float = 0.0,
) -> Model:
    """``model`` (a fit of ``dst`` ≈ model.direct(``src``)) with its parameters moved to
    make the largest error smallest: its layout, direction and centre are kept.

    Each point's error is its residual divided by ``scale`` (per coordinate, e.g. the
    model units of one pixel) and, when ``judged`` (N, 2, 2) is given, mapped through that
    point's matrix into where the error is judged (an ideal-plane residual into the image
    by the inverse of the model's point Jacobian). The direct map is linearized in the
    parameters and Lawson's algorithm solves the linear minimax problem; a nonlinear model
    is linearized again at each step that lowers the max error. The result is never worse
    than ``model`` on these points. A max error at or below ``floor`` is left as it is:
    there the errors are the round-off of the maps, which no parameter change lowers (a
    step would trade one rounding pattern for another).
    """
    s = np.ascontiguousarray(src, dtype=np.float64)
    d = np.ascontiguousarray(dst, dtype=np.float64)
    sc = np.ones(2) if scale is None else np.asarray(scale, dtype=np.float64)
    n = len(s)
    if len(model.params) == 0 or n == 0:
        return model

    def errors(m: Model) -> NDArray[np.float64]:
        r = (np.asarray(m.direct(s, threads=_threads(n))) - d) / sc
        if judged is not None:
            r = np.einsum("nij,nj->ni", judged, r)
        return r

    with one_blas_thread():
        best, r = model, errors(model)
        if not np.all(np.isfinite(r)):
            return model  # a point the model cannot map: nothing to linearize there
        best_max = float(np.hypot(*r.T).max())
        for _ in range(MINIMAX_LINEARIZATIONS if best_max > floor else 0):
            j = np.asarray(best.jacobian(s, wrt="params", threads=_threads(n)))
            j = j / sc[None, :, None]
            if judged is not None:
                j = np.einsum("nij,njk->nik", judged, j)
            if not np.all(np.isfinite(j)):
                break
            a = np.concatenate([j[:, 0, :], j[:, 1, :]])
            y = -np.concatenate([r[:, 0], r[:, 1]])
            step = lawson(a, y, np.zeros(a.shape[1]), n)
            # A nonlinear model can overshoot along the linearized step: halve it until
            # the max error drops (a linear one takes the full step).
            for t in 0.5 ** np.arange(MINIMAX_HALVINGS + 1):
                try:
                    cand = build_model(
                        best.registry_name,
                        (best.params + t * step).tolist(),
                        best.direction,
                        best.center,
                        best.layout(),
                    )
                except ValueError:
                    continue  # a step to parameters the model refuses
                rc = errors(cand)
                got = float(np.hypot(*rc.T).max()) if np.all(np.isfinite(rc)) else math.inf
                if got < best_max:
                    break
            else:
                break
            gain = (best_max - got) / best_max
            # Where the full step did what the linearization predicted, the map is linear
            # in its parameters: linearizing again gives the same problem and answer.
            predicted = r + t * (a @ step).reshape(2, -1).T
            linear = t == 1.0 and float(np.abs(rc - predicted).max()) <= MINIMAX_LINEAR * got
            best, best_max, r = cand, got, rc
            if gain < MINIMAX_MIN_GAIN or linear:
                break
    return best

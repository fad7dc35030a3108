"""Levenberg–Marquardt for the fits (Grompone von Gioi et al., Secs. 3–4; docs/fitting.md).

Families not linear in their parameters, and any family with an unknown centre or
homography, run SciPy's MINPACK LM on the geometric residual with the engine's analytic
Jacobians (dual numbers, ``lm``). The rational model with a known centre runs Marquardt's
own on normal equations assembled from the Vandermonde matrix (``rational_normalized``),
in coordinates scaled to a mean radius of 1, from its lifted linear solution (Sec. 3.1).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import scipy.linalg
from numpy.typing import NDArray
from scipy.optimize import least_squares

from ..model.base import Model
from ..model.family import exponents
from .linear import lifted_rational, threads, vandermonde

#: Levenberg–Marquardt stops when the cost changes by less than this fraction (far below
#: the 1e-8 px the studies resolve on kilopixel coordinates).
LM_TOL = 1e-15
#: Evaluations per LM run, times the number of parameters.
LM_EVALS_PER_PARAM = 200
#: Iterations allowed to the rational model's LM: enough to settle from the lifted start
#: (Grompone von Gioi et al. note that it often stalls in a local minimum anyway).
RATIONAL_MAX_ITERATIONS = 300

#: Builds the model at a parameter vector and centre (a ``ValueError`` where it cannot).
Builder = Callable[[NDArray[np.float64], "tuple[float, float] | None"], Model]


def homography_apply(h: NDArray[np.float64], y: NDArray[np.float64]) -> NDArray[np.float64]:
    """H(y) for h = (h11..h32), h33 = 1."""
    w = h[6] * y[:, 0] + h[7] * y[:, 1] + 1.0
    return np.column_stack(
        [
            (h[0] * y[:, 0] + h[1] * y[:, 1] + h[2]) / w,
            (h[3] * y[:, 0] + h[4] * y[:, 1] + h[5]) / w,
        ]
    )


def homography_jacobians(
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


def lm(
    build: Builder,
    theta0: NDArray[np.float64],
    src: NDArray[np.float64],
    dst: NDArray[np.float64],
    center0: tuple[float, float] | None,
    fit_center: bool,
    homography0: NDArray[np.float64] | None,
    fixed: Sequence[int] = (),
) -> tuple[NDArray[np.float64], tuple[float, float] | None, NDArray[np.float64] | None, int]:
    """Levenberg–Marquardt over the free parameters, the centre and the homography;
    ``build(theta, center)`` makes the model at a step."""
    n = len(theta0)
    nt = threads(len(src))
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
            return build(theta, c), c, h
        except ValueError:
            return None, c, h  # a degenerate step (e.g. d0 = 0): reported as a huge residual

    def residual(z: NDArray[np.float64]) -> NDArray[np.float64]:
        m, _, h = model_at(z)
        if m is None:
            return np.full(2 * len(src), 1e30)
        y = m.direct(src, threads=nt)
        if h is not None:
            y = homography_apply(h, y)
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
            jy, jh = homography_jacobians(h, m.direct(src, threads=nt))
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


def marquardt(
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


def lm_rational(
    theta0: NDArray[np.float64], src: NDArray[np.float64], dst: NDArray[np.float64], order: int
) -> tuple[NDArray[np.float64], int]:
    """LM for the rational model with a known centre, C's constant fixed to 1. With V the
    Vandermonde matrix of the source points, x' = Va / Vc and y' = Vb / Vc, so
    J = [[V/Vc, 0, −x′V′/Vc], [0, V/Vc, −y′V′/Vc]] (V′ without the constant column) and
    JᵀJ, Jᵀr are assembled block by block without forming J."""
    v = vandermonde(src, order)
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

    z, evals = marquardt(residual, normal, theta0[:-1], RATIONAL_MAX_ITERATIONS)
    return np.append(z, 1.0), evals


def rational_normalized(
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
    deg = np.array([i + j for i, j in exponents(order)], dtype=float)
    scale = np.concatenate([alpha ** (1 - deg), alpha ** (1 - deg), alpha ** (-deg)])
    theta0 = lifted_rational(order, u, w) if start is None else start / scale
    theta, evals = lm_rational(theta0, u, w, order)
    return theta * scale, evals

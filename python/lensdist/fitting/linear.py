"""Linear least squares for the fits (Grompone von Gioi et al., Secs. 3–4; docs/fitting.md).

Families linear in their parameters (radial with a known centre, polynomial, Brown,
Kannala–Brandt, Ma #0–#3, Mallon eq. 2: ``Family.linear``) are one linear least-squares
solve. The design matrix's columns are equilibrated (each scaled to unit norm: eq. 11's
T₁, which for monomials is the same as normalizing the coordinates, eq. 14) and solved by
corrected semi-normal equations, QR where those do not settle: stable to order 20.
"""

from __future__ import annotations

import sys
from typing import Any

import numpy as np
import scipy.linalg
from numpy.typing import NDArray
from threadpoolctl import ThreadpoolController

from ..model.base import Model
from ..model.family import Family, exponents

#: Below this many points the engine runs on one thread: its workers' spin-wait would
#: otherwise compete with BLAS's for the same cores between the many small calls of a fit.
SINGLE_THREAD_BELOW = 50_000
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
#: Lawson reweighting passes; each costs one weighted least-squares solve, and the max
#: error settles within a few tens (the D300 → Metashape fit: 0.00523 px after 60 passes,
#: 0.00522 px after 1000).
LAWSON_PASSES = 60


def threads(n: int) -> int | None:
    """The engine's thread count for ``n`` points (``None``: all)."""
    return 1 if n < SINGLE_THREAD_BELOW else None


def solve(a: NDArray[np.float64], y: NDArray[np.float64]) -> NDArray[np.float64]:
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


def vandermonde(x: NDArray[np.float64], order: int) -> NDArray[np.float64]:
    """Monomials x^i y^j in eq. 4's order, one column each (column-major: each monomial is
    one product of a lower one by x or y, on contiguous memory)."""
    ex = exponents(order)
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


def linear_fit(
    fam: Family,
    model_at_zero: Model,
    order: int,
    src: NDArray[np.float64],
    dst: NDArray[np.float64],
) -> NDArray[np.float64]:
    """The exact least-squares solution of a family linear in its parameters;
    ``model_at_zero`` is the family at ``order`` with every parameter 0."""
    if fam.monomial_groups:
        v = vandermonde(src, order)
        coef = solve(v, dst)  # both components share the design matrix
        return np.concatenate([coef[:, 0], coef[:, 1]])
    # Otherwise the engine's parameter Jacobian is the design matrix: direct = A θ + b.
    m = model_at_zero
    a = m.jacobian(src, wrt="params", threads=threads(len(src)))  # (M, 2, P)
    b = m.direct(src, threads=threads(len(src)))
    rows = np.concatenate([a[:, 0, :], a[:, 1, :]])
    rhs = np.concatenate([dst[:, 0] - b[:, 0], dst[:, 1] - b[:, 1]])
    return solve(rows, rhs)


def lifted_rational(
    order: int, src: NDArray[np.float64], dst: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Sec. 3.1's lifted linear solution: A − x′ C = 0, B − y′ C = 0 with C's constant 1."""
    v = vandermonde(src, order)
    t = v.shape[1]
    m = len(src)
    zeros = np.zeros((m, t))
    vc = v[:, :-1]  # C without its constant term
    rows = np.block([[v, zeros, -dst[:, 0:1] * vc], [zeros, v, -dst[:, 1:2] * vc]])
    rhs = np.concatenate([dst[:, 0], dst[:, 1]])
    sol = solve(rows, rhs)
    return np.concatenate([sol, [1.0]])


def algebraic_start(
    fam: Family, order: int, src: NDArray[np.float64], dst: NDArray[np.float64]
) -> NDArray[np.float64] | None:
    """A linear start for models that are linear once their denominator is multiplied
    out (``Family.algebraic``: division, dst · D(r) = src; Mallon eq. 5's "numerator
    form"). It minimizes an algebraic error, so LM refines it."""
    if fam.algebraic is None:
        return None
    a, rhs = fam.algebraic(order, src, dst)
    return solve(a, rhs)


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
        c = solve(a * sw[:, None], y * sw)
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

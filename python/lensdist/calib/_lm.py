"""Levenberg–Marquardt over shared parameters a (intrinsics and distortion) and one 6-dof
pose per view, solved through the Schur complement over the poses.

The normal equations are block-arrow shaped: [[U, W], [Wᵀ, V]] with V block-diagonal
(6×6 per view), so each step costs a few per-view 6×6 solves and one na×na solve
instead of a dense (na + 6·views)² system. Damping is Marquardt's (λ times the diagonal
of JᵀJ, the largest seen so far, as MINPACK keeps it) with Nielsen's update of λ.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ._rotation import exp_so3

Array = NDArray[np.float64]
Index = NDArray[np.intp]
Mask = NDArray[np.bool_]

#: Converged when a step moves the projections by less than this RMS (pixels): well below
#: any detector's precision, and small enough that a noiseless scene is recovered to
#: ~1e-10 relative.
STEP_PX = 1e-10

#: ... or when an accepted step lowers the cost by less than this fraction of it, both
#: actually and as predicted (MINPACK's ftol; the cost's round-off is ~1e-16 of it; a
#: step that gains 1e-12 moves the parameters by ~1e-4 of their standard deviation).
FTOL = 1e-12

#: Marquardt's initial λ (relative to the diagonal of JᵀJ) and the largest before giving
#: up: past it steps are ~1e-16 of the gradient step and change nothing in float64.
LAMBDA_START = 1e-3
LAMBDA_MAX = 1e16


@dataclass
class State:
    a: Array  # (na,) all shared parameters, fixed ones included
    rs: Array  # (V, 3, 3)
    ts: Array  # (V, 3)


@dataclass(frozen=True)
class Normal:
    """JᵀJ and Jᵀe in blocks: U (nf, nf), W (V, nf, 6), Vb (V, 6, 6), ga (nf,), gp (V, 6)."""

    U: Array
    W: Array
    Vb: Array
    ga: Array
    gp: Array


def normal_equations(j: Array, e: Array, cols: Index, starts: Index) -> Normal:
    """The blocks from the Jacobian j (na + 6, M, 2) — its rows ``cols`` are the free
    shared parameters, its last six each point's pose — and residuals e (M, 2); ``starts``
    are the first point of each view."""
    n = len(cols)
    m = len(e)
    # [free rows | pose | e] per view, padded with zero columns to the largest view
    # (zeros add nothing), so that one batched product gives every view's U_v, W_v, V_v,
    # ga_v and gp_v.
    counts = np.diff([*starts.tolist(), m])
    nv, top = len(starts), int(counts.max())
    if np.all(counts == top):
        # Equal views: each row of j is already its views' blocks; copy them straight
        # into view-major order (one strided copy per row, no intermediate array).
        blocks = np.empty((nv, n + 7, 2 * top))
        jr = j.reshape(len(j), nv, 2 * top)
        for i, c in enumerate([*cols.tolist(), *range(len(j) - 6, len(j))]):
            blocks[:, i] = jr[c]
        blocks[:, n + 6] = e.reshape(nv, 2 * top)
    else:
        full = np.empty((n + 7, m, 2))
        full[:n] = j[cols]
        full[n : n + 6] = j[-6:]
        full[n + 6] = e
        padded = np.zeros((n + 7, nv, top, 2))
        within = np.arange(m) - np.repeat(starts, counts)
        padded[:, np.repeat(np.arange(nv), counts), within] = full
        blocks = np.ascontiguousarray(padded.reshape(n + 7, nv, 2 * top).transpose(1, 0, 2))
    g = np.matmul(blocks, blocks.transpose(0, 2, 1))  # (V, n + 7, n + 7)
    return Normal(
        U=g[:, :n, :n].sum(axis=0),
        W=g[:, :n, n : n + 6],
        Vb=g[:, n : n + 6, n : n + 6],
        ga=g[:, :n, n + 6].sum(axis=0),
        gp=g[:, n : n + 6, n + 6],
    )


def schur(nrm: Normal, da: Array, dp: Array) -> tuple[Array, Array, Array]:
    """The reduced matrix S = U + Da − W (V + Dp)⁻¹ Wᵀ, its right-hand side for −Jᵀe,
    and (V + Dp)⁻¹; Da (nf,), Dp (V, 6) are added to the diagonals."""
    vd = nrm.Vb + dp[:, :, None] * np.eye(6)
    vinv: Array = np.asarray(np.linalg.inv(vd), np.float64)
    wv = nrm.W @ vinv  # (V, nf, 6)
    s: Array = nrm.U + np.diag(da) - np.einsum("vij,vkj->ik", wv, nrm.W)
    rhs: Array = -nrm.ga + np.einsum("vij,vj->i", wv, nrm.gp)
    return s, rhs, vinv


@dataclass(frozen=True)
class Result:
    """The solution; ``normal``: the undamped blocks of the last Jacobian, taken at the
    state before the last step (a converged last step moves the projections by < 1e-10 px,
    so they are the solution's to ~1e-10: what its covariance needs, without one more
    Jacobian)."""

    state: State
    cost: float  # ½ Σ e²
    iterations: int
    converged: bool
    reason: str
    normal: Normal | None = None
    residuals: Array | None = None  # e at ``state``


Evaluate = Callable[[State], tuple[Array, object]]
Jacobian = Callable[[State, object], Array]


def solve(
    evaluate: Evaluate,
    jacobian: Jacobian,
    state: State,
    free: Mask,
    starts: Index,
    max_iterations: int,
) -> Result:
    """Minimize ½‖e‖² from ``state``; ``evaluate`` gives e (M, 2) (NaN where a point has
    no projection) and a cache for ``jacobian``, which gives ∂e/∂(a, δω, δt) (na + 6, M, 2),
    the last six for each point's own pose. Only the ``free`` (boolean, (na,)) entries of
    a move."""
    cols = np.flatnonzero(free)
    e, cache = evaluate(state)
    cost = _cost(e)
    if not np.isfinite(cost):
        return Result(state, cost, 0, False, "the start has points with no projection", None)
    m = len(e)
    lam, nu = LAMBDA_START, 2.0
    diag_a: Array | None = None
    diag_p: Array | None = None
    it = 0
    need_jac = True
    nrm: Normal | None = None
    while it < max_iterations:
        if need_jac:
            nrm = normal_equations(jacobian(state, cache), e, cols, starts)
            it += 1
            da_now = np.diag(nrm.U).copy()
            dp_now = np.einsum("vii->vi", nrm.Vb).copy()
            diag_a = da_now if diag_a is None else np.maximum(diag_a, da_now)
            diag_p = dp_now if diag_p is None else np.maximum(diag_p, dp_now)
            need_jac = False
        assert nrm is not None and diag_a is not None and diag_p is not None
        s, rhs, vinv = schur(nrm, lam * diag_a, lam * diag_p)
        try:
            step_a = np.asarray(np.linalg.solve(s, rhs), np.float64)
        except np.linalg.LinAlgError:
            step_a = np.full_like(rhs, np.nan)
        step_p = np.einsum("vij,vj->vi", vinv, -nrm.gp - np.einsum("vij,i->vj", nrm.W, step_a))
        # Predicted decrease of ½‖e‖² and the step's own size in pixels, ‖J δ‖².
        g_dot = float(step_a @ nrm.ga + np.sum(step_p * nrm.gp))
        damp = float(lam * (step_a @ (diag_a * step_a) + np.sum(diag_p * step_p * step_p)))
        pred = 0.5 * (damp - g_dot)
        jd2 = -g_dot - damp
        if not (np.all(np.isfinite(step_a)) and np.all(np.isfinite(step_p))):
            pred = -1.0
        trial = _apply(state, free, step_a, step_p) if pred > 0 else state
        e_new, cache_new = evaluate(trial) if pred > 0 else (e, cache)
        cost_new = _cost(e_new) if pred > 0 else np.inf
        rho = (cost - cost_new) / pred if pred > 0 else -1.0
        if rho > 0:
            small_step = jd2 <= STEP_PX**2 * m
            small_gain = (cost - cost_new) <= FTOL * cost and pred <= FTOL * cost
            state, e, cache, cost = trial, e_new, cache_new, cost_new
            lam *= max(1 / 3, 1 - (2 * rho - 1) ** 3)
            nu = 2.0
            need_jac = True
            if small_step or small_gain or cost == 0.0:
                return Result(state, cost, it, True, "converged", nrm, e)
        else:
            if pred > 0 and np.isfinite(cost_new) and jd2 <= STEP_PX**2 * m:
                # The step is below what float64 resolves in the cost: at the minimum. (A
                # step refused outright — a pole, a point behind the camera — tells
                # nothing of the cost: λ grows instead.)
                return Result(state, cost, it, True, "converged", nrm, e)
            lam *= nu
            nu *= 2.0
            if lam > LAMBDA_MAX:
                return Result(state, cost, it, False, "LM stalled (λ grew past 1e16)", nrm, e)
    return Result(state, cost, it, False, f"not converged in {max_iterations} iterations", nrm, e)


def _cost(e: Array) -> float:
    c = 0.5 * float(np.sum(e * e))
    return c if np.isfinite(c) else np.inf


def _apply(state: State, free: Mask, step_a: Array, step_p: Array) -> State:
    a = state.a.copy()
    a[free] += step_a
    rs = exp_so3(step_p[:, :3]) @ state.rs
    return State(a, rs, state.ts + step_p[:, 3:])

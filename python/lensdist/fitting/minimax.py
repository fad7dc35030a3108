"""The max-error criterion of conversions (docs/fitting.md#criterion).

Conversions are judged by their largest error over the frame (``ld.convert``'s
--max-error), and a least-squares fit does not minimize that: it trades a large error at
a corner for small ones everywhere else. ``refine_max`` starts from the least-squares fit
and lowers its largest error by Lawson's algorithm on the linearized map.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ..model.base import Model
from ..model.registry import model as build_model
from .linear import lawson, one_blas_thread, threads

#: What a conversion fit minimizes: "lsq" the RMS error over the frame's grid (D̄, eq. 15),
#: "minimax" its largest error (D∞, eq. 16), refined from the least-squares fit.
CRITERIA = ("lsq", "minimax")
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
        r = (np.asarray(m.direct(s, threads=threads(n))) - d) / sc
        if judged is not None:
            r = np.einsum("nij,nj->ni", judged, r)
        return r

    with one_blas_thread():
        best, r = model, errors(model)
        if not np.all(np.isfinite(r)):
            return model  # a point the model cannot map: nothing to linearize there
        best_max = float(np.hypot(*r.T).max())
        for _ in range(MINIMAX_LINEARIZATIONS if best_max > floor else 0):
            j = np.asarray(best.jacobian(s, wrt="params", threads=threads(n)))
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

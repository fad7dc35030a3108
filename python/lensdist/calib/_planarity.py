"""Whether a view's image points are a smooth image of its target points: the check that
catches a detection paired with the wrong target points before it bends the calibration
(issue #20) — a corner list shifted by one against the target, a grid of squares found
as a chessboard (its corners alternate between the squares' side and the gaps, 15–19 px
from any lattice), points in another order.

A lens is smooth, so near each target point the image is close to a low-order polynomial
of the target coordinates, whatever the distortion or perspective; a pattern taken for
another is not (Zhang's squares alternate between side and gap: a period-2 error no smooth
map has). Each point is predicted from its ``NEIGHBOURS`` nearest target points by a
least-squares cubic (10 terms per coordinate; leave-one-out) and the view's misfit is the
RMS of those predictions' errors. Measured on noiseless views of a 9 × 6 board: 0.007 px
through a k1 = −0.25 lens; up to 0.95 px through a 120° EUCM fisheye, the board at the
frame's edge (where a homography misses by up to 9.6 px RMS: a global homography cannot
be the test); against 7.9–16.7 px on Zhang's images 1, 3, 4, 5 detected as 7 × 7
chessboards (their homography RMS: 5.3–7.5 px, the issue's 6.24), 33 px for a list
shifted by one. Corner noise of σ px per coordinate adds ~2.4 σ (the cubic's weights).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

#: Neighbours predicting each point: a grid's interior point's 3 × 3 and the 4 two
#: spacings away, ≥ 10 for the cubic's terms (8 with a quadratic let the fisheye's edge
#: points miss by 2 px; 24 with a quartic weakened the squares' signal to 4.8 px).
NEIGHBOURS = 12
#: The local polynomial's degree, and the largest noise gain (the norm of a point's
#: weights) it may have before a lower degree predicts that point: ~1.2 at a grid's
#: interior point, up to ~6 at its corners (at 4 a quadratic there missed a 120° lens's
#: curvature by 1.7 px instead of the cubic's 0.95).
DEGREE = 3
MAX_GAIN = 8.0
#: Singular values below this fraction of the largest are the fit's null space, and the
#: constant is determined when its row-space part has norm 1 to this (round-off ~1e-16).
RANK_TOL = 1e-9

#: A view whose leave-one-out RMS is above this (px) is refused: 3× the worst correct
#: noiseless view measured (0.95 px), below Zhang's squares (7.9 px); corners with noise
#: up to σ ≈ 1 px per coordinate pass (2.4 px).
MISFIT_PX = 3.0


def _neighbours(obj: Array) -> NDArray[np.intp]:
    d = np.linalg.norm(obj[:, None, :] - obj[None, :, :], axis=2)
    # Stable: ties (a grid's equal spacings) are broken the same way in every view.
    return np.argsort(d, axis=1, kind="stable")[:, 1 : NEIGHBOURS + 1]


def _weights(q: Array, degree: int) -> tuple[Array, NDArray[np.bool_]]:
    """The constant term's weights of the least-squares polynomial of ``degree`` through
    the neighbours ``q`` (N, K, 2), and where the constant is determined. A rank-deficient
    fit still determines it when no polynomial vanishing on every neighbour has a constant
    term (a corner of a grid: y³ − y vanishes on 3 rows, harmlessly); on a sheared lattice
    (an asymmetric circle grid's corner) one does, and the minimum-norm fit's constant is
    then wrong by ~10² px."""
    x, y = q[..., 0], q[..., 1]
    a = np.stack([x ** (d - i) * y**i for d in range(degree + 1) for i in range(d + 1)], axis=2)
    u, sv, vt = np.linalg.svd(a, full_matrices=False)
    kept = sv > RANK_TOL * sv[:, :1]
    c0 = np.where(kept, vt[:, :, 0], 0.0)  # the constant's row-space components
    determined = np.abs(np.sum(c0 * c0, axis=1) - 1.0) < RANK_TOL
    # pinv(a)[0] = Σ_j V[0, j] / s_j U[:, j] over the kept singular values.
    w = np.einsum("nj,nkj->nk", c0 / np.where(kept, sv, 1.0), u)
    return np.asarray(w, np.float64), determined


def _design(obj: Array, nb: NDArray[np.intp]) -> Array:
    """Each point's least-squares polynomial predictor: (N, NEIGHBOURS) weights w with
    predicted(i) = Σ_k w[i, k] · image[nb[i, k]] (the constant term of the fit): the
    cubic where its neighbours determine the constant and its weights amplify noise by at
    most MAX_GAIN, else the highest degree that does."""
    q = obj[nb] - obj[:, None, :]
    scale = np.median(np.linalg.norm(q[:, 0], axis=1))
    q = q / (scale if scale > 0 else 1.0)
    w, ok = _weights(q, DEGREE)
    for degree in range(DEGREE - 1, 0, -1):
        bad = ~ok | (np.linalg.norm(w, axis=1) > MAX_GAIN)
        if not bad.any():
            break
        w[bad], ok[bad] = _weights(q[bad], degree)
    return w


#: Predictors of the last targets seen, kept across calls: a calibration tool calibrates
#: one target over and over, and the batched pseudo-inverse costs ~1 ms a target.
_KEPT = 8
_PREDICTORS: dict[tuple[tuple[int, ...], bytes], tuple[NDArray[np.intp], Array]] = {}


class Checker:
    """The misfit of views of one or more targets (predictors computed once per target)."""

    def _predictor(self, obj: Array) -> tuple[NDArray[np.intp], Array]:
        key = (obj.shape, np.ascontiguousarray(obj).tobytes())
        got = _PREDICTORS.get(key)
        if got is None:
            nb = _neighbours(obj)
            got = nb, _design(obj, nb)
            if len(_PREDICTORS) >= _KEPT:
                _PREDICTORS.pop(next(iter(_PREDICTORS)))
            _PREDICTORS[key] = got
        return got

    def misfit(self, obj: Array, img: Array) -> tuple[float, int, float]:
        """(RMS px, index of the worst point, its error px) of the leave-one-out
        predictions of ``img`` (N, 2) from the target points ``obj`` (N, 2)."""
        if len(obj) <= NEIGHBOURS:
            return 0.0, 0, 0.0  # too few points to judge: nothing is claimed
        nb, w = self._predictor(obj)
        pred = np.einsum("nk,nkc->nc", w, img[nb])
        e = np.hypot(*(pred - img).T)
        i = int(np.argmax(e))
        return float(np.sqrt(np.mean(e * e))), i, float(e[i])

    def problem(self, obj: Array, img: Array) -> str:
        """What is wrong with the view — ``""`` when it fits — naming a shift by one
        when the list shifted back fits."""
        rms, worst, err = self.misfit(obj, img)
        if rms <= MISFIT_PX:
            return ""
        shifts = (
            (obj[:-1], img[1:], "its image point i + 1 fits target point i"),
            (obj[1:], img[:-1], "its image point i fits target point i + 1"),
        )
        for o, i, how in shifts:
            if self.misfit(o, i)[0] <= MISFIT_PX:
                return (
                    f"its image points are shifted by one against the target points "
                    f"({how}; leave-one-out misfit {rms:.3g} px RMS as given)"
                )
        return (
            f"its image points are not a smooth image of the target points: each is "
            f"{rms:.3g} px (RMS) from where its {NEIGHBOURS} neighbours put it, point "
            f"{worst} {err:.3g} px (above {MISFIT_PX:g} px: points in another order, "
            "another pattern — e.g. a grid of squares found as a chessboard — or corners "
            "far noisier than a detector's)"
        )

    def problems(self, objs: list[Array], imgs: list[Array]) -> list[tuple[int, str]]:
        """(view, what is wrong) for each view that does not fit, in order; the views
        of one target (the same array, as ``_inputs.views`` gives them) judged at once."""
        out = []
        v = 0
        while v < len(objs):
            end = v + 1
            while end < len(objs) and objs[end] is objs[v]:
                end += 1
            o = objs[v][:, :2]
            if len(o) > NEIGHBOURS:
                nb, w = self._predictor(o)
                stack = np.stack(imgs[v:end])  # (V, N, 2)
                pred = np.einsum("nk,vnkc->vnc", w, stack[:, nb])
                rms = np.sqrt(np.mean(np.sum((pred - stack) ** 2, axis=2), axis=1))
                for k in np.flatnonzero(rms > MISFIT_PX):
                    out.append((v + int(k), self.problem(o, imgs[v + int(k)])))
            v = end
        return out

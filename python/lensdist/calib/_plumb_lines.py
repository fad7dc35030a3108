"""Lines of points as one concatenated array, their total-least-squares lines and the
signed distances to them, with the exact derivative of those distances with respect to
the points (what the plumb-line fit's variable projection needs)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..model.arrays import as_points

#: A line needs this many points for its best-fit line to leave a residual at all (two
#: points always lie on a line).
MIN_POINTS = 3


@dataclass(frozen=True)
class Lines:
    """``points`` (M, 2), line after line; ``starts`` (L,) the index of each line's first
    point, ``counts`` (L,) its number of points, ``index`` (M,) the line of each point."""

    points: NDArray[np.float64]
    starts: NDArray[np.intp]
    counts: NDArray[np.intp]
    index: NDArray[np.intp]

    @property
    def n_lines(self) -> int:
        return len(self.counts)

    def split(self, values: NDArray[Any]) -> tuple[NDArray[Any], ...]:
        """``values`` (M, …) cut back into one array per line."""
        return tuple(np.split(values, self.starts[1:]))


def as_lines(lines: Any, what: str = "lines") -> Lines:
    """``lines``: a sequence of (N_i, 2) arrays (or an (L, N, 2) array), N_i ≥ 3; float64
    arrays or lists of numbers, like every point input of lensdist."""
    if isinstance(lines, np.ndarray):
        if lines.ndim != 3 or lines.shape[-1] != 2:
            raise ValueError(
                f"{what}: expected a list of (N, 2) arrays or an (L, N, 2) array, "
                f"got an array of shape {lines.shape}"
            )
        items: Sequence[Any] = list(lines)
    elif isinstance(lines, Sequence) and not isinstance(lines, str | bytes):
        items = lines
    else:
        raise ValueError(
            f"{what}: expected a list of (N, 2) point arrays, got {type(lines).__name__}"
        )
    if len(items) == 0:
        raise ValueError(f"{what}: no lines given")
    arrays = []
    for i, line in enumerate(items):
        if isinstance(line, np.ndarray) and line.ndim != 2:
            raise ValueError(f"{what}[{i}]: expected shape (N, 2), got {line.shape}")
        pts, shape = as_points(line, f"{what}[{i}]")
        if len(shape) != 2:
            raise ValueError(f"{what}[{i}]: expected shape (N, 2), got {shape}")
        if len(pts) < MIN_POINTS:
            raise ValueError(
                f"{what}[{i}]: has {len(pts)} points; a line needs at least {MIN_POINTS} "
                "(two points are always on a line)"
            )
        arrays.append(pts)
    counts = np.array([len(a) for a in arrays], dtype=np.intp)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.intp)
    index = np.repeat(np.arange(len(arrays), dtype=np.intp), counts)
    return Lines(np.concatenate(arrays), starts, counts, index)


@dataclass(frozen=True)
class LineFit:
    """Each line's total-least-squares fit: ``distance`` (M,) signed, n·(q − m);
    ``along`` (M,) t·(q − m); ``normal``, ``tangent`` (L, 2); ``gap`` (L,) the
    difference of the scatter matrix's two eigenvalues; ``extent`` (L,) the RMS of
    ``along``, the line's length scale."""

    distance: NDArray[np.float64]
    along: NDArray[np.float64]
    normal: NDArray[np.float64]
    tangent: NDArray[np.float64]
    gap: NDArray[np.float64]
    extent: NDArray[np.float64]


def fit_lines(q: NDArray[np.float64], lines: Lines) -> LineFit:
    """The total-least-squares line of each line's points ``q`` (M, 2): through their
    centroid m, along the major eigenvector t of their scatter matrix
    S = Σ (q − m)(q − m)ᵀ; the distance of a point is n·(q − m), n = (−t_y, t_x). t points
    from the line's first point towards its last, so the signs are stable from one call
    to the next (a least-squares solver needs a continuous residual)."""
    counts = lines.counts
    m = np.add.reduceat(q, lines.starts, axis=0) / counts[:, None]
    c = q - m[lines.index]
    sxx = np.add.reduceat(c[:, 0] * c[:, 0], lines.starts)
    sxy = np.add.reduceat(c[:, 0] * c[:, 1], lines.starts)
    syy = np.add.reduceat(c[:, 1] * c[:, 1], lines.starts)
    # The 2×2 eigenproblem in closed form: the major axis makes the angle φ with x.
    phi = 0.5 * np.arctan2(2.0 * sxy, sxx - syy)
    t = np.column_stack([np.cos(phi), np.sin(phi)])
    ends = q[lines.starts + counts - 1] - q[lines.starts]
    flip = np.einsum("ij,ij->i", t, ends) < 0
    t[flip] = -t[flip]
    n = np.column_stack([-t[:, 1], t[:, 0]])
    distance = np.einsum("ij,ij->i", c, n[lines.index])
    along = np.einsum("ij,ij->i", c, t[lines.index])
    gap = np.hypot(sxx - syy, 2.0 * sxy)
    extent = np.sqrt(np.add.reduceat(along * along, lines.starts) / counts)
    return LineFit(distance, along, n, t, gap, extent)


def distance_jacobian(
    fit: LineFit, dq: NDArray[np.float64], lines: Lines
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """∂distance/∂z and ∂extent/∂z ((M, Z), (L, Z)) from the points' derivatives ``dq``
    (M, 2, Z), each line re-fitted as its points move (variable projection, exact).

    With e_i = dq_i − mean(dq) over the line (the centroid's move), the line turns by
    dφ = (tᵀ dS n) / (λ_max − λ_min) (first-order perturbation of the 2×2 eigenvectors:
    dt = dφ n, dn = −dφ t), where tᵀ dS n = Σ_j (t·e_j) d_j + a_j (n·e_j) for
    a_j = t·(q_j − m). So dd_i = n·e_i − a_i dφ, da_i = t·e_i + d_i dφ, and the extent
    s = √(Σ a² / N) moves by ds = Σ a_i da_i / (N s)."""
    idx = lines.index
    mean = np.add.reduceat(dq, lines.starts, axis=0) / lines.counts[:, None, None]
    e = dq - mean[idx]
    ne = np.einsum("ij,ijk->ik", fit.normal[idx], e)
    te = np.einsum("ij,ijk->ik", fit.tangent[idx], e)
    turn = np.add.reduceat(te * fit.distance[:, None] + fit.along[:, None] * ne, lines.starts)
    with np.errstate(divide="ignore", invalid="ignore"):
        turn = turn / fit.gap[:, None]
    dd = ne - fit.along[:, None] * turn[idx]
    da = te + fit.distance[:, None] * turn[idx]
    ds = np.add.reduceat(fit.along[:, None] * da, lines.starts)
    with np.errstate(divide="ignore", invalid="ignore"):
        ds = ds / (lines.counts * fit.extent)[:, None]
    return dd, ds


def scaled(fit: LineFit, lines: Lines, extent0: NDArray[np.float64]) -> NDArray[np.float64]:
    """Each line's distances rescaled to the length it has in the image it was measured
    in (``extent0``): d_i · s0 / s. A correction that shrinks (or grows) the image shrinks
    d and s alike, so this is blind to the scale that lines cannot fix."""
    out: NDArray[np.float64] = fit.distance * (extent0 / fit.extent)[lines.index]
    return out


def scaled_jacobian(
    fit: LineFit, dq: NDArray[np.float64], lines: Lines, extent0: NDArray[np.float64]
) -> NDArray[np.float64]:
    """∂/∂z of :func:`scaled`: (s0 / s) (dd − d ds / s)."""
    dd, ds = distance_jacobian(fit, dq, lines)
    ratio = (extent0 / fit.extent)[lines.index][:, None]
    rel = (ds / fit.extent[:, None])[lines.index]
    out: NDArray[np.float64] = ratio * (dd - fit.distance[:, None] * rel)
    return out

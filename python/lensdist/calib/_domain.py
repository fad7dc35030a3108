"""Where a distortion family's formula holds during a calibration: no pole and no fold
inside the observed radii (issue #20).

A least-squares fit only sees the model at the observed points. OpenCV's rational model
(Brown k1..k3 over 1 + d1 r² + d2 r⁴ + d3 r⁶) can put a zero of its denominator between
them, with a zero of its numerator next to it: the two nearly cancel, so no point's
residual shows the pole, yet the map is infinite there and folds past it. Measured on
wide-angle views (12 views of a 9 × 6 board through a 120° lens, 640 × 640):
``cv2.calibrateCamera`` with ``CALIB_RATIONAL_MODEL`` ends with such a pair at r = 2.09
among points out to r = 2.15. Calibration refuses every step that does this, as it
refuses a step that moves a point behind the camera.

The checks, on the ideal normalized points x of a trial state (a distortion family maps
them forward with its own formula, which nothing else guards; a correction family's
projection is its exact inverse, NaN outside its invertible domain, so it needs none):

- Brown with a denominator: D(s) = 1 + d1 s + d2 s² + … has no root s = r² in
  (0, r_max²] (the roots of a polynomial: exact, whatever the numerator does);
- every family: the Jacobian determinant of the map is finite and positive at every
  point and on a polar grid over the disk r ≤ r_max (a fold or a pole changes its sign).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..model.base import Model
from ..model.brown import Brown

Array = NDArray[np.float64]

#: The polar grid of the fold check: directions every 22.5°, radii every 1/32 of r_max
#: (a fold ends a disk, so past it the determinant stays negative over a band the grid
#: cannot miss; 512 points cost ~1/10 of one evaluation of a 12-view problem).
DIRECTIONS = 16
RADII = 32

#: A root of D whose imaginary part is below this (relative to its size) is real.
REAL_ROOT = 1e-9


def _unit_grid() -> Array:
    a = np.arange(DIRECTIONS) * (2 * np.pi / DIRECTIONS)
    r = np.arange(1, RADII + 1) / RADII
    return np.stack([np.outer(r, np.cos(a)).ravel(), np.outer(r, np.sin(a)).ravel()], axis=1)


#: The polar grid on the unit disk, scaled to r_max at each check.
UNIT_GRID = _unit_grid()


def denominator_pole(m: Model, r_max: float) -> float | None:
    """The smallest radius ≤ ``r_max`` at which Brown's denominator vanishes (``None``:
    none, or no denominator)."""
    if not isinstance(m, Brown) or not len(m.denominator):
        return None
    roots = np.roots(np.r_[1.0, np.asarray(m.denominator, np.float64)][::-1])
    s = roots.real[(np.abs(roots.imag) <= REAL_ROOT * np.abs(roots)) & (roots.real > 0)]
    s = s[s <= r_max * r_max]
    return float(np.sqrt(s.min())) if s.size else None


def _breach(m: Model, x: Array, threads: int | None) -> tuple[str, float, float] | None:
    """("pole" | "fold" | "no ideal position", radius where it is, r_max), or None."""
    r = np.hypot(x[:, 0], x[:, 1])
    if not np.all(np.isfinite(r)):
        return "no ideal position", np.nan, np.nan
    r_max = float(r.max())
    if r_max == 0.0:
        return None
    pole = denominator_pole(m, r_max)
    if pole is not None:
        return "pole", pole, r_max
    # The points themselves too: LM drives the outermost ones onto the fold, in their
    # own direction, which the grid's rays need not be.
    g = np.concatenate([UNIT_GRID * r_max, x])
    j = m.jacobian(g, "point", threads)
    det = j[:, 0, 0] * j[:, 1, 1] - j[:, 0, 1] * j[:, 1, 0]
    bad = ~(np.isfinite(det) & (det > 0))
    if bad.any():
        return "fold", float(np.hypot(g[bad, 0], g[bad, 1]).min()), r_max
    return None


def _what(kind: str, at: float) -> str:
    if kind == "pole":
        return f"the denominator 1 + d1 r² + … vanishes at r = {at:.4g}"
    return f"the model folds (its Jacobian determinant is not positive) at r ≈ {at:.4g}"


def violation(m: Model, x: Array, threads: int | None = None) -> str:
    """Why ``m`` cannot map the ideal points ``x`` (M, 2) — a pole or a fold inside their
    largest radius — or ``""`` when it can."""
    b = _breach(m, x, threads)
    if b is None:
        return ""
    kind, at, r_max = b
    if kind == "no ideal position":
        return "a point has no ideal position"
    return f"{_what(kind, at)}, inside the observed radii (up to {r_max:.4g})"


#: The fit "ends at the edge" when the fold or pole is within this fraction of the
#: outermost point's radius beyond it (LM drives the outermost points onto it: 1e-8
#: measured).
EDGE_REL = 1e-3


def at_edge(m: Model, x: Array, threads: int | None = None) -> str:
    """A warning when ``m``'s fold or pole lies at the largest radius of ``x`` (within
    EDGE_REL beyond it): the fit was stopped by the domain, not by the data; ``""``
    otherwise. (The check of :func:`violation` on the points pushed out by EDGE_REL:
    ``Model.invertible_radius`` would cost 27 ms a call on a Brown model with p1, p2.)"""
    b = _breach(m, x * (1 + EDGE_REL), threads)
    if b is None or b[0] == "no ideal position":
        return ""
    kind, at, r_max = b
    return (
        f"the fit ends at the edge of the model's domain: {_what(kind, at)}, where its "
        f"outermost points are (r up to {r_max / (1 + EDGE_REL):.4g}, normalized), so they "
        "are fitted by a map about to fold; a model for a wider field (kannala_brandt, "
        "eucm, double_sphere) may suit the lens"
    )

"""What lines alone can and cannot determine of each family (docs/plumb_lines.md).

Straight lines stay straight under any homography, so a correction is determined by plumb
lines only up to one composed after it. Where the family holds such compositions exactly,
their parameters are fixed here (a *gauge*); what is left is checked numerically at the
solution (``plumb._check_identifiable``):

- radial (k0), division (d0): the overall scale r → s·r is f → s·f; f(0) = 1 fixes it.
- fov: k0 is fixed at 0 (Devernay & Faugeras's FOV term alone): the scale is not in the
  family, but k0 and ω both mostly shift the r² shape, and the lines barely separate them.
- polynomial: an affine map after a polynomial is a polynomial of the same degree, so its
  constant and linear terms are fixed to the identity at the centre (6 parameters).
- rational: a homography after A/C, B/C is rational of the same order, so the constant
  and linear terms of A, B, C are fixed to the identity (8 + the common scale of A, B, C).
- brown, Ma's, Mallon's, Fitzgibbon's, poly5, EUCM: f(0) = 1 already; nothing to fix.

Families whose parameters are not lengths' powers (Kannala–Brandt, the fisheye and omni
models, Lensfun's poly3 and ptlens) work in focal-normalized (or Lensfun's) coordinates,
which lines alone do not give: they are refused.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..fitting.fitter import build as _fit_build
from ..model.base import Model
from ..model.family import families, family_of

#: Families a shift of the centre maps into themselves: their centre is not identifiable
#: (``Family.translation_invariant``).
TRANSLATION_INVARIANT = frozenset(n for n, f in families().items() if f.translation_invariant)
#: Families not covariant under a change of length unit although their parameters'
#: units say they are (FOV's tan(ω/2) normalization): fitted in pixels, not rescaled
#: (``Family.rescalable``).
NOT_RESCALABLE = frozenset(n for n, f in families().items() if not f.rescalable)


@dataclass(frozen=True)
class Gauge:
    """The parameters fixed for ``family`` at ``order``: ``fixed`` indices and their
    ``values``; ``why`` says what the lines cannot see."""

    family: str
    order: int
    n: int
    fixed: tuple[int, ...]
    values: tuple[float, ...]
    why: str

    @property
    def free(self) -> NDArray[np.intp]:
        fixed = set(self.fixed)
        return np.array([i for i in range(self.n) if i not in fixed], dtype=np.intp)

    def full(self, free_values: NDArray[np.float64]) -> NDArray[np.float64]:
        theta = np.empty(self.n)
        theta[list(self.fixed)] = self.values
        theta[self.free] = free_values
        return theta


def gauge(family: str, order: int) -> Gauge:
    """The family table's plumb-line gauge of ``family`` at ``order``
    (``Family.plumb_gauge``)."""
    f = family_of(family, "fit_plumb_line")
    fixed, values, why = f.plumb_gauge(order)
    return Gauge(family, order, f.count(order), fixed, values, why)


def check_family(family: str, order: int, start: Model) -> None:
    """Refuses families lines cannot fit: parameters that are not powers of a length."""
    odd = [
        f"{name} ({unit})"
        for name, unit in zip(start.param_names, start.param_units, strict=True)
        if not unit.startswith("L^")
    ]
    if odd:
        raise ValueError(
            f"fit_plumb_line: {family}'s parameters {', '.join(odd)} are not powers of a "
            "length: its formula works in focal-normalized (or Lensfun's) coordinates, "
            "which lines alone do not give; fit a family in pixels (radial, division, "
            "brown, polynomial, …) and convert it"
        )
    if family_of(family, "fit_plumb_line").monomial_groups and order < 2:
        raise ValueError(
            f"fit_plumb_line: a {family} model of order {order} is all gauge (its constant "
            "and linear terms are what lines cannot see); give order ≥ 2"
        )


def orders(family: str, order: int | None) -> list[int]:
    """The orders the fit climbs, lowest first (as ``ld.fit`` does; a monomial family from
    order 2, its order 1 being all gauge)."""
    f = family_of(family, "fit_plumb_line")
    steps = f.orders(order, "fit_plumb_line", omit="omit order")
    low = 2 if f.monomial_groups else 1
    return [o for o in steps if o >= min(low, steps[-1])]


def build(
    family: str,
    theta: NDArray[np.float64],
    direction: str,
    center: tuple[float, float] | None,
) -> Model:
    """``family`` from ld.fit's parameter vector at an order (Brown: k…, p1, p2)."""
    return _fit_build(family, theta, direction, center)

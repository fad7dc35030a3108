"""Per-point verdicts of a (un)distortion."""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np
from numpy.typing import NDArray


class Status(IntEnum):
    """What happened to one point (the values of ``PointInfo.status``)."""

    CONVERGED = 0
    """Mapped; for an inverse, exact to round-off inside the invertible domain."""
    NON_FINITE = 1
    """The input had a NaN or an infinity."""
    OUTSIDE_DOMAIN = 2
    """No preimage inside the invertible domain: the point lies past the fold."""
    NOT_CONVERGED = 3
    """The iteration ran out of steps or stalled away from a solution."""


@dataclass(frozen=True)
class PointInfo:
    """Per-point flags, each array shaped like the points without their last axis.

    ``iterations`` counts Newton steps (0 for a direct map or a closed form);
    ``residual`` is |f(x) − q| at the returned point in the model's units.
    """

    status: NDArray[np.uint8]
    iterations: NDArray[np.uint32]
    residual: NDArray[np.float64]

    @property
    def converged(self) -> NDArray[np.bool_]:
        return self.status == Status.CONVERGED

    @property
    def n_failed(self) -> int:
        return int(np.count_nonzero(self.status != Status.CONVERGED))

    @property
    def n_non_finite(self) -> int:
        return int(np.count_nonzero(self.status == Status.NON_FINITE))

    @property
    def n_outside_domain(self) -> int:
        return int(np.count_nonzero(self.status == Status.OUTSIDE_DOMAIN))

    @property
    def n_not_converged(self) -> int:
        return int(np.count_nonzero(self.status == Status.NOT_CONVERGED))

    def summary(self) -> str:
        n = self.status.size
        return (
            f"{n - self.n_failed} of {n} points converged; {self.n_non_finite} non-finite, "
            f"{self.n_outside_domain} outside the invertible domain, "
            f"{self.n_not_converged} not converged"
        )

"""What calibration needs to know of each family beyond the registry: the layout it takes
when none is given, the parameters of its neutral start (the identity map, or the family's
own base projection), and the parameters that must stay fixed because the pinhole already
has them (a "gauge": a distortion term that only rescales or shifts the image duplicates
fx, fy, cx, cy, and the homographic terms of the polynomial and rational models duplicate
K and a common rotation of all poses). Each answer is the family table's
(``lensdist.model.family``); this module keeps calibration's names for them.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray

from ..model.family import (
    DOUBLE_SPHERE_WIDE,
    EUCM_ALPHA_START,
    FOV_OMEGA_START,
    UNIFIED_XI_WIDE,
    families,
    family_of,
)
from ..model.registry import registry, unknown_model

__all__ = [
    "DEFAULT_LAYOUTS",
    "DOUBLE_SPHERE_WIDE",
    "EUCM_ALPHA_START",
    "FOV_OMEGA_START",
    "UNIFIED_XI_WIDE",
    "WIDE_STARTS",
    "check_family",
    "converge_all",
    "count",
    "default_layout",
    "gauge",
    "start",
    "wide_starts",
]

#: Layouts for families whose number of terms is free (``Family.default_layout``).
DEFAULT_LAYOUTS: dict[str, dict[str, int]] = {
    n: dict(f.default_layout) for n, f in families().items() if f.default_layout is not None
}
#: Each family's wide-angle start, as its leading parameters (``Family.wide_lead``).
WIDE_STARTS: dict[str, tuple[float, ...]] = {
    n: f.wide_lead for n, f in families().items() if f.wide_lead
}


def wide_starts(name: str, layout: Mapping[str, int]) -> list[NDArray[np.float64]]:
    """Further starts for a lens of wide field, tried after the neutral one (``calibrate``
    keeps the start that fits best after a few steps), for the families that reach a
    wide-angle lens from their neutral start only through a local minimum. Measured on 12
    views through 120° lenses, 640 × 640:

    - unified: ξ = 1, the parabolic mirror, inside the fisheye range (from ξ = 0, three of
      four scenes of a ξ = 0.9 camera stopped, "converged", at ξ ≈ 0 and RMS 2.7–3.7 px).
    - double_sphere: ξ = −0.3, α = 0.5 (``DOUBLE_SPHERE_WIDE``, ``converge_all``).

    (FOV as a correction model needs none: from ω = 0.1 it converges in ~15 steps. Brown
    with a denominator has its own, ``calibrate._eucm_start``.)
    """
    lead = family_of(name, "calibrate").wide_lead
    if not lead:
        return []
    t = start(name, layout)
    t[: len(lead)] = lead  # the family's leading parameters
    return [t]


def converge_all(name: str) -> bool:
    """Whether each of ``name``'s starts runs to convergence, the lowest final cost
    winning, instead of the best after a few steps going on alone: the double sphere's
    minima lie along one valley of (ξ, α, f) — f/(1 + ξ) and the r² term
    α/(1 + ξ)² + ξ/(1 + ξ) fixed, the higher orders alone telling them apart — and fit
    within 0.002–0.004 px of each other, too close for 8 steps to rank (measured on
    7 views of a ξ = −0.2, α = 0.59 camera: from ξ = 0 or 0.5 LM ends, converged, at
    ξ ≈ 0.5–0.6, α ≈ 0.757, fx ≈ 470–500 instead of 250 on seeds 1, 3, 5 and 8 of 16,
    and the start at ξ = 0.5 led after 8 steps on seed 5)."""
    return family_of(name, "calibrate").converge_all


def default_layout(name: str) -> dict[str, int]:
    """The layout ``calibrate`` uses for ``name`` when none is given: the family's default,
    else (a family with a fixed set of parameters: Ma's, Mallon's, EUCM, …) the layout of
    the fewest parameters the core reads from a count."""
    return family_of(name, "calibrate").calib_layout()


def count(name: str, layout: Mapping[str, int]) -> int:
    """The number of parameters of ``name`` with ``layout`` (the unified model's ξ comes
    on top of its k and p groups)."""
    return family_of(name, "calibrate").calib_count(layout)


def start(name: str, layout: Mapping[str, int]) -> NDArray[np.float64]:
    """The neutral start: the identity map (Kannala–Brandt and COLMAP's fisheyes: their
    equidistant base projection, their terms zero; EUCM: α = ``EUCM_ALPHA_START``, β = 1,
    where its Jacobian does not vanish)."""
    return family_of(name, "calibrate").calib_start(layout)


def gauge(name: str, layout: Mapping[str, int]) -> tuple[int, ...]:
    """Indices of ``params`` held at their start value because the pinhole and the poses
    already carry them: radial / division / FOV's k0 (a scale, fx and fy's), the degree ≤ 1
    terms of each monomial group (an affine map and, through C, a homography)."""
    return family_of(name, "calibrate").calib_gauge(layout)


def check_family(name: str) -> str:
    """The registry's default direction of ``name``; a clear error for an unknown name."""
    info = registry().get(name)
    if info is None:
        raise unknown_model(name, "calibrate")
    return info.default_direction

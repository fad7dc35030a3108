"""What calibration needs to know of each family beyond the registry: the layout it takes
when none is given, the parameters of its neutral start (the identity map, or the family's
own base projection), and the parameters that must stay fixed because the pinhole already
has them (a "gauge": a distortion term that only rescales or shifts the image duplicates
fx, fy, cx, cy, and the homographic terms of the polynomial and rational models duplicate
K and a common rotation of all poses)."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray

from .. import _core
from ..zoo import registry

#: Layouts for families whose number of terms is free: OpenCV's 5-coefficient Brown, OpenCV
#: fisheye's 4 Kannala–Brandt terms, order-2 rational (Grompone's lowest useful one),
#: order-3 polynomial, radial / division with terms up to r³ (k0/d0 fixed), FOV with ω
#: alone, Kalibr's omni-radtan (ξ, k1, k2, p1, p2).
DEFAULT_LAYOUTS: dict[str, dict[str, int]] = {
    "brown": {"k": 3, "p": 2},
    "kannala_brandt": {"k": 4},
    "rational": {"a": 6, "b": 6, "c": 6},
    "polynomial": {"a": 10, "b": 10},
    "radial": {"k": 4},
    "division": {"d": 4},
    "fov": {"k": 2},
    "unified": {"k": 2, "p": 2},
}

#: The largest parameter count tried when finding a fixed-size family's only layout.
MAX_FIXED_COUNT = 16

#: FOV's ω starts here, not at 0: the model is even in ω, so at 0 its ω column of the
#: Jacobian vanishes and LM cannot leave it (docs/fitting.md, the same start as ld.fit).
FOV_OMEGA_START = 0.1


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
    lead = WIDE_STARTS.get(name)
    if lead is None:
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
    return name == "double_sphere"


#: EUCM's α starts here (see ``start``).
EUCM_ALPHA_START = 0.5
#: The unified model's wide-angle start (see ``wide_starts``).
UNIFIED_XI_WIDE = 1.0
#: The double sphere's wide-angle start (ξ, α): the side of ξ < 0 where basalt's TUM VI
#: and EuRoC calibrations lie (ξ ≈ −0.2 to −0.3, α ≈ 0.55–0.6). From the neutral
#: (0, 0) LM reaches the valley's other minimum at ξ ≈ 0.5 (``converge_all``) whenever
#: Zhang's fx is above the true f/(1 + ξ); from here it reached the truth on all 48 scenes
#: (seeds 0–15, 5–7 views).
DOUBLE_SPHERE_WIDE = (-0.3, 0.5)
#: Each family's wide-angle start, as its leading parameters (``wide_starts``).
WIDE_STARTS: dict[str, tuple[float, ...]] = {
    "unified": (UNIFIED_XI_WIDE,),
    "double_sphere": DOUBLE_SPHERE_WIDE,
}


def default_layout(name: str) -> dict[str, int]:
    """The layout ``calibrate`` uses for ``name`` when none is given."""
    if name in DEFAULT_LAYOUTS:
        return dict(DEFAULT_LAYOUTS[name])
    # A family with a fixed set of parameters (Ma's, Mallon's, EUCM, …) has exactly one
    # count the core accepts: the smallest.
    for n in range(1, MAX_FIXED_COUNT + 1):
        try:
            return dict(_core.layout_for(name, n))
        except ValueError:
            continue
    raise ValueError(f"calibrate: {name!r} takes no parameter count up to {MAX_FIXED_COUNT}")


def _poly_terms(layout: Mapping[str, int]) -> int:
    return int(layout.get("a", 0))


def count(name: str, layout: Mapping[str, int]) -> int:
    """The number of parameters of ``name`` with ``layout`` (the unified model's ξ comes
    on top of its k and p groups)."""
    return sum(layout.values()) + (1 if name == "unified" else 0)


def start(name: str, layout: Mapping[str, int]) -> NDArray[np.float64]:
    """The neutral start: the identity map (Kannala–Brandt and COLMAP's fisheyes: their
    equidistant base projection, their terms zero)."""
    n = count(name, layout)
    t = np.zeros(n)
    if name in ("radial", "division"):
        t[0] = 1.0
    elif name == "fov":
        t[1] = FOV_OMEGA_START
    elif name == "eucm":
        # α = 0 is the identity for any β, so there β's column of the Jacobian vanishes
        # and LM cannot leave it (measured on a 120° lens: RMS 8.75 px after one step);
        # α = 1/2 is halfway to the unified sphere (β = 0 would zero both columns).
        t[0] = EUCM_ALPHA_START
        t[1] = 1.0
    elif name in ("polynomial", "rational"):
        m = _poly_terms(layout)
        # The monomials run from the highest degree down to 1: x, y, 1 are the last three.
        t[m - 3] = 1.0
        t[2 * m - 2] = 1.0
        if name == "rational":
            t[3 * m - 1] = 1.0
    return t


def gauge(name: str, layout: Mapping[str, int]) -> tuple[int, ...]:
    """Indices of ``params`` held at their start value because the pinhole and the poses
    already carry them."""
    if name in ("radial", "division"):
        return (0,)  # k0 / d0: a scale, fx and fy's
    if name == "fov":
        return (0,)  # k0 adds to the scale at the centre
    if name in ("polynomial", "rational"):
        m = _poly_terms(layout)
        groups = 2 if name == "polynomial" else 3
        # Degree ≤ 1 of each group (x, y, 1): an affine map (K's) and, through C, a
        # homography — a common rotation of every pose.
        return tuple(g * m + i for g in range(groups) for i in range(m - 3, m))
    return ()


def check_family(name: str) -> str:
    """The registry's default direction of ``name``; a clear error for an unknown name."""
    info = registry().get(name)
    if info is None:
        raise ValueError(
            f"calibrate: unknown model {name!r}; the registered models are {list(registry())}"
        )
    return info.default_direction

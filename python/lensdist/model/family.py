"""One record per model family: everything the fitters, calibration and the formats need to
know of a family beyond its formula (docs/fitting.md, docs/calibration.md).

The Rust registry says what a model's parameter count fixes (``_core.model_table()``: a
fixed set's count, the fewest parameters whose layout follows from the count, the
parameters beyond the layout's groups, layouts read from a count by convention such as
Brown's); ``_FACTS`` below adds the few facts that are not in the formula's code (the
meaning of an order, the identity start, which families it contains, the flags). A family
with no entry in ``_FACTS`` gets the defaults, derived from the Rust table alone: a model
added to the registry fits, converts and calibrates with no Python edit (its docs section
in docs/models.md aside); its facts are written here only to make it faster or exact
(a linear solve, an order to climb, containments).

Decided where the issue is silent: every module asks :func:`families` /
:func:`family_of` and never branches on a family's name; the old names (``LINEAR``,
``DEFAULT_ORDER``, ``TRANSLATION_INVARIANT``, ``WIDE``, ``INFERRED_LAYOUTS``, …) stay
where they were, as values computed from this table when their module is imported.
:func:`register` adds a family that is not a registry line of its own — one ``Family``
building another registered model under a second name (``model``), as the tests do to
check that no module knows families by name; :func:`unregister` removes it.
"""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import _core
from .names import unknown_model

#: Maps a contained family's parameters into the containing family's.
Embed = Callable[[NDArray[np.float64]], NDArray[np.float64]]
#: A contained fit: (family, order — 0 for a fixed set —, its parameters' embedding).
Containment = tuple[str, int, Embed]
#: An algebraic linear system A θ = rhs for a start, from (order, src, dst).
Algebraic = Callable[
    [int, NDArray[np.float64], NDArray[np.float64]],
    tuple[NDArray[np.float64], NDArray[np.float64]],
]

#: FOV's ω starts here (divided by the points' mean radius in ``ld.fit``), not at 0: the
#: model is even in ω, so at 0 its ω column of the Jacobian vanishes and LM cannot leave
#: it (docs/fitting.md).
FOV_OMEGA_START = 0.1
#: EUCM's α starts here in calibration: α = 0 is the identity for any β, so there β's
#: column of the Jacobian vanishes and LM cannot leave it (measured on a 120° lens: RMS
#: 8.75 px after one step); α = 1/2 is halfway to the unified sphere (β = 0 would zero
#: both columns).
EUCM_ALPHA_START = 0.5
#: The unified model's wide-angle calibration start ξ (``calib._families.wide_starts``).
UNIFIED_XI_WIDE = 1.0
#: The double sphere's wide-angle calibration start (ξ, α): the side of ξ < 0 where
#: basalt's TUM VI and EuRoC calibrations lie (ξ ≈ −0.2 to −0.3, α ≈ 0.55–0.6). From the
#: neutral (0, 0) LM reaches the valley's other minimum at ξ ≈ 0.5 (``converge_all``)
#: whenever Zhang's fx is above the true f/(1 + ξ); from here it reached the truth on all
#: 48 scenes (seeds 0–15, 5–7 views).
DOUBLE_SPHERE_WIDE = (-0.3, 0.5)


def _none(order: int) -> Sequence[Containment]:
    return ()


@dataclass(frozen=True)
class Family:
    """What the fitters, calibration and formats know of one family.

    From the Rust table: ``fixed_count`` (the only count of a fixed set), ``fewest`` (the
    fewest parameters whose layout follows from the count), ``ungrouped`` (parameters
    beyond the layout's groups: the unified model's ξ) and ``inferred`` (layouts read from
    a count by convention). The rest are the Python facts, each defaulting to what a
    family nobody described gets.
    """

    name: str
    #: The registry model a fit of this family builds (``name`` for every registry line).
    model: str = ""
    fixed_count: int | None = None
    fewest: int | None = None
    ungrouped: int = 0
    inferred: tuple[tuple[int, Mapping[str, int]], ...] = ()
    #: The order ``ld.fit`` climbs to when none is given; ``None``: a fixed set, no order.
    default_order: int | None = None
    #: Parameters beyond the order (radial's k0: order + 1; Brown's p1, p2: order + 2).
    order_offset: int = 0
    #: Groups of monomials in eq. 4's order (polynomial 2: A, B; rational 3: A, B, C);
    #: 0 for a family in r.
    monomial_groups: int = 0
    #: The direct map is linear in the parameters: one least-squares solve fits it.
    linear: bool = False
    #: The last parameter is a scale fixed at 1 (the rational model's C constant): the fit
    #: runs the rational model's own normalized LM (Sec. 3.1).
    normalized_denominator: bool = False
    #: A shift of the centre maps the family into itself (Sec. 3.2): its centre is not
    #: identifiable, so it is never fitted.
    translation_invariant: bool = False
    #: Parameters kept at the end of the vector whatever the order (Brown's p1, p2).
    tail: int = 0
    #: The layout of ``n`` fitted parameters where the core's count rule does not give it
    #: (Brown's k…, p1, p2); ``None``: ``_core.layout_for``.
    fit_layout: Callable[[int], dict[str, int]] | None = None
    #: The named model class a fit without a centre returns, from (θ, direction), where
    #: the family has one (``ld.Brown``); ``None``: a ``RegistryModel``.
    make: Callable[[NDArray[np.float64], str], Any] | None = None
    #: Identity-start values by index, and values divided by the points' mean radius.
    identity_at: Mapping[int, float] = field(default_factory=dict)
    identity_scaled: Mapping[int, float] = field(default_factory=dict)
    #: Parameters the map is not linear in where all others are (FOV's ω): at each order
    #: the others start from their exact least-squares values at these.
    nonlinear: tuple[int, ...] = ()
    #: The family's algebraic linear start (division, Mallon eq. 5), or ``None``.
    algebraic: Algebraic | None = None
    #: The direct containments at an order (besides the same family one order lower).
    contains: Callable[[int], Sequence[Containment]] = _none
    #: A scale the pinhole already has (radial's k0, division's d0, FOV's k0).
    scale_index: int | None = None
    #: Calibration's layout when none is given; ``None``: the fewest parameters'.
    default_layout: Mapping[str, int] | None = None
    #: Calibration's leading start values where they differ from the identity (EUCM).
    calib_lead: tuple[float, ...] = ()
    #: A further wide-angle calibration start, as the leading parameters.
    wide_lead: tuple[float, ...] = ()
    #: Calibration runs each start to convergence (the double sphere's close minima).
    converge_all: bool = False
    #: The layout a model spec of the family's name alone means (``lensdist calibrate
    #: --model brown``: OpenCV's five coefficients); ``None``: ``default_layout`` at the fit.
    spec_layout: Mapping[str, int] | None = None
    #: Calibration also starts a layout with numerator and denominator terms from an
    #: EUCM fit of the views (Brown with OpenCV's rational terms, ``calibrate._eucm_start``).
    rational_eucm_start: bool = False
    #: A field of view a polynomial in r (Brown) does not follow: format conversions fit
    #: a fisheye target where the format has one.
    wide: bool = False
    #: Covariant under a change of length unit (FOV's tan(ω/2) is not): plumb lines fit
    #: it in units of the frame, else in pixels.
    rescalable: bool = True
    #: Plumb lines: the parameters fixed (index → value) and why the lines cannot see them
    #: (the monomial families' affine terms are added by :meth:`plumb_gauge`).
    plumb_fixed: Mapping[int, float] = field(default_factory=dict)
    plumb_why: str = ""

    def __post_init__(self) -> None:
        if not self.model:
            object.__setattr__(self, "model", self.name)

    # --- orders and counts -----------------------------------------------------------

    @property
    def has_order(self) -> bool:
        return self.default_order is not None

    @property
    def incremental(self) -> bool:
        """Whether the fit climbs the orders one at a time, each from the order below (the
        rational model fits each order on its own)."""
        return self.has_order and not self.normalized_denominator

    def count(self, order: int) -> int:
        """Length of the parameter vector at ``order`` (ignored for a fixed set)."""
        if self.monomial_groups:
            return self.monomial_groups * len(exponents(order))
        if self.has_order:
            return order + self.order_offset
        n = self.fixed_count if self.fixed_count is not None else self.fewest
        if n is None:
            raise ValueError(f"{self.name}: no parameter count found")
        return n

    def orders(self, order: int | None, what: str, omit: str = "do not give order") -> list[int]:
        """The orders a fit climbs, lowest first; errors name ``what`` (the caller)."""
        if self.default_order is not None:
            o = self.default_order if order is None else order
            if isinstance(o, bool) or not isinstance(o, int) or o < 1:
                raise ValueError(
                    f"{what}: order must be a positive integer for {self.name}, got {o!r}"
                )
            return list(range(1, o + 1))
        if order is not None:
            raise ValueError(f"{what}: {self.name} has a fixed set of parameters; {omit}")
        return [0]

    def layout_for(self, n: int) -> dict[str, int]:
        """The layout of ``n`` fitted parameters."""
        if self.fit_layout is not None:
            return self.fit_layout(n)
        return _core.layout_for(self.model, n)

    # --- starts ----------------------------------------------------------------------

    def identity(self, n: int, scale: float = 1.0) -> NDArray[np.float64]:
        """``n`` parameters of (close to) the identity map: where LM starts."""
        t = np.zeros(n)
        for i, v in self.identity_at.items():
            t[i] = v
        for i, v in self.identity_scaled.items():
            t[i] = v / scale
        if self.monomial_groups:
            terms = n // self.monomial_groups
            # The monomials run from the highest degree down: x, y, 1 are the last three.
            t[terms - 3] = 1.0  # a·x
            t[2 * terms - 2] = 1.0  # b·y
            if self.monomial_groups == 3:
                t[3 * terms - 1] = 1.0  # C's constant
        return t

    def pad(self, prev: NDArray[np.float64], order: int) -> NDArray[np.float64]:
        """The previous order's solution as a start for ``order`` (new terms zero)."""
        n = self.count(order)
        if self.tail:
            return np.concatenate([prev[: -self.tail], np.zeros(n - len(prev)), prev[-self.tail :]])
        if self.monomial_groups:
            return lift_monomials(prev, order, self.monomial_groups)
        return np.concatenate([prev, np.zeros(n - len(prev))])

    def contained(self, order: int) -> list[Containment]:
        """The fits a fit at ``order`` must never lose to (docs/fitting.md#nesting): the
        same family one order lower, then the direct containments of ``contains``."""
        out: list[Containment] = []
        if self.incremental and order > 1:
            out.append((self.name, order - 1, lambda t: self.pad(t, order)))
        out += self.contains(order)
        return out

    # --- calibration -----------------------------------------------------------------

    def calib_layout(self) -> dict[str, int]:
        """The layout ``calibrate`` uses when none is given."""
        if self.default_layout is not None:
            return dict(self.default_layout)
        n = self.fixed_count if self.fixed_count is not None else self.fewest
        if n is None:
            raise ValueError(f"calibrate: {self.name!r} takes no parameter count on its own")
        return dict(_core.layout_for(self.model, n))

    def calib_count(self, layout: Mapping[str, int]) -> int:
        return int(sum(layout.values())) + self.ungrouped

    def calib_start(self, layout: Mapping[str, int]) -> NDArray[np.float64]:
        t = self.identity(self.calib_count(layout))
        t[: len(self.calib_lead)] = self.calib_lead
        return t

    def calib_gauge(self, layout: Mapping[str, int]) -> tuple[int, ...]:
        if self.scale_index is not None:
            return (self.scale_index,)
        if self.monomial_groups:
            m = int(layout.get("a", 0))
            # Degree ≤ 1 of each group (x, y, 1): an affine map (K's) and, through C, a
            # homography — a common rotation of every pose.
            return tuple(g * m + i for g in range(self.monomial_groups) for i in range(m - 3, m))
        return ()

    # --- plumb lines -----------------------------------------------------------------

    def plumb_gauge(self, order: int) -> tuple[tuple[int, ...], tuple[float, ...], str]:
        """(fixed indices, their values, why) of the plumb-line fit at ``order``."""
        if self.plumb_fixed:
            return tuple(self.plumb_fixed), tuple(self.plumb_fixed.values()), self.plumb_why
        if self.monomial_groups:
            t = len(exponents(order))
            fixed: list[int] = []
            values: list[float] = []
            for g in range(self.monomial_groups):
                # The last three monomials of each group are x, y, 1 (docs/models.md).
                fixed += [g * t + t - 3, g * t + t - 2, g * t + t - 1]
                values += [float(g == 0), float(g == 1), float(g == 2)]
            what = "homography" if self.normalized_denominator else "affine map"
            why = f"constant and linear terms = identity: the lines do not fix an {what} after it"
            return tuple(fixed), tuple(values), why
        return (), (), ""


# --- the monomials ----------------------------------------------------------------------


def exponents(order: int) -> list[tuple[int, int]]:
    """The (i, j) of the monomials x^i y^j up to ``order``, in eq. 4's order (highest
    degree first, the constant last)."""
    return [(i, d - i) for d in range(order, -1, -1) for i in range(d, -1, -1)]


def lift_monomials(prev: NDArray[np.float64], order: int, groups: int) -> NDArray[np.float64]:
    """Coefficients of order ``order − 1`` in ``groups`` groups as order ``order``'s."""
    old = exponents(order - 1)
    new = exponents(order)
    index = {e: i for i, e in enumerate(new)}
    out = np.zeros(groups * len(new))
    for g in range(groups):
        for i, e in enumerate(old):
            out[g * len(new) + index[e]] = prev[g * len(old) + i]
    return out


# --- the facts --------------------------------------------------------------------------


def _at(n: int, values: dict[int, float]) -> NDArray[np.float64]:
    out = np.zeros(n)
    for i, v in values.items():
        out[i] = v
    return out


def _radial_contains(order: int) -> list[Containment]:
    # Ma et al.'s polynomials in r: 1 + k r, 1 + k1 r + k2 r², 1 + k1 r² + k2 r⁴.
    n = order + 1
    if order == 1:
        return [("ma1", 0, lambda k: _at(n, {0: 1.0, 1: k[0]}))]
    if order == 2:
        return [("ma3", 0, lambda k: _at(n, {0: 1.0, 1: k[0], 2: k[1]}))]
    if order == 4:
        return [("ma0", 0, lambda k: _at(n, {0: 1.0, 2: k[0], 4: k[1]}))]
    return []


def _division_contains(order: int) -> list[Containment]:
    # r / (1 + k r) and r / (1 + k1 r + k2 r²); Fitzgibbon's and ma5 through ma7.
    n = order + 1
    if order == 1:
        return [("ma4", 0, lambda k: _at(n, {0: 1.0, 1: k[0]}))]
    if order == 2:
        return [("ma7", 0, lambda k: _at(n, {0: 1.0, 1: k[0], 2: k[1]}))]
    return []


def _brown_contains(order: int) -> list[Containment]:
    # Brown's θ is k…, p1, p2: Ma's 1 + k r² and 1 + k1 r² + k2 r⁴ without decentering.
    n = order + 2
    if order == 1:
        return [("ma2", 0, lambda k: _at(n, {0: k[0]}))]
    if order == 2:
        return [("ma0", 0, lambda k: _at(n, {0: k[0], 1: k[1]}))]
    return []


def _rational_contains(order: int) -> list[Containment]:
    # C = 1 (its constant is the last monomial).
    t = len(exponents(order))
    return [("polynomial", order, lambda a: np.concatenate([a, _at(t, {t - 1: 1.0})]))]


def _brown(theta: NDArray[np.float64], direction: str) -> Any:
    # Not imported at the top: ``lensdist.model.brown`` reads this table for its inferred
    # layouts. An import statement here would cost each LM step ~1 µs; this is a lookup.
    brown = sys.modules["lensdist.model.brown"]  # (imported by lensdist itself)
    return brown.Brown(k=theta[:-2].tolist(), p=theta[-2:].tolist(), direction=direction)


def _fixed(*items: Containment) -> Callable[[int], Sequence[Containment]]:
    return lambda order: items


def _division_system(
    order: int, src: NDArray[np.float64], dst: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    # src ≈ dst · Σ d_i r^i: linear in d
    r = np.hypot(*src.T)
    a = np.concatenate(
        [
            dst[:, 0:1] * r[:, None] ** np.arange(order + 1),
            dst[:, 1:2] * r[:, None] ** np.arange(order + 1),
        ]
    )
    return a, np.concatenate([src[:, 0], src[:, 1]])


def _mallon5_system(
    order: int, src: NDArray[np.float64], dst: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    # Mallon eq. 5, (dst − src)(1 + 4a5 r² + 6a6 r⁴) = −src (a1 r² + … + a4 r⁸).
    s2 = np.hypot(*src.T) ** 2
    cols = []
    for comp in (0, 1):
        p, q = src[:, comp], dst[:, comp] - src[:, comp]
        cols.append(
            np.column_stack([p * s2, p * s2**2, p * s2**3, p * s2**4, 4 * q * s2, 6 * q * s2**2])
        )
    rhs = -np.concatenate([dst[:, 0] - src[:, 0], dst[:, 1] - src[:, 1]])
    return np.concatenate(cols), rhs


#: The facts beyond the Rust table, per family (defaults: :class:`Family`'s). Defaults
#: when ``ld.fit`` gets no order: radial/division up to r⁴, FOV k0..k3, the order-3
#: polynomial, the order-2 rational (Grompone's lowest useful one), Brown k1..k3 and
#: Kannala–Brandt's four terms. Calibration's layouts when none is given: OpenCV's
#: 5-coefficient Brown, OpenCV fisheye's 4 Kannala–Brandt terms, the order-2 rational,
#: the order-3 polynomial, radial / division with terms up to r³ (k0/d0 fixed), FOV with
#: ω alone, Kalibr's omni-radtan (ξ, k1, k2, p1, p2). Containments: Ma et al.'s Table II;
#: Mallon & Whelan's eqs. 2–5, where δ = (a1 s + a2 s² + a3 s³ + a4 s⁴) / (1 + 4 a5 s +
#: 6 a6 s²), s = r² (docs/fitting.md#nesting).
_FACTS: dict[str, dict[str, Any]] = {
    "radial": dict(
        default_order=4,
        order_offset=1,
        linear=True,
        identity_at={0: 1.0},
        contains=_radial_contains,
        scale_index=0,
        default_layout={"k": 4},
        plumb_fixed={0: 1.0},
        plumb_why="k0 = 1: the lines do not fix a scale",
    ),
    "division": dict(
        default_order=4,
        order_offset=1,
        identity_at={0: 1.0},
        algebraic=_division_system,
        contains=_division_contains,
        scale_index=0,
        default_layout={"d": 4},
        plumb_fixed={0: 1.0},
        plumb_why="d0 = 1: the lines do not fix a scale",
    ),
    "fov": dict(
        default_order=3,
        order_offset=1,
        identity_scaled={1: FOV_OMEGA_START},  # tan(ω r)/(2 r tan(ω/2)) ≈ 1
        nonlinear=(1,),
        scale_index=0,  # k0 adds to the scale at the centre
        default_layout={"k": 2},
        wide=True,
        rescalable=False,
        plumb_fixed={0: 0.0},
        plumb_why="k0 = 0: barely separable from ω",
    ),
    "polynomial": dict(
        default_order=3,
        monomial_groups=2,
        linear=True,
        translation_invariant=True,
        default_layout={"a": 10, "b": 10},
    ),
    "rational": dict(
        default_order=2,
        monomial_groups=3,
        normalized_denominator=True,
        translation_invariant=True,
        contains=_rational_contains,
        default_layout={"a": 6, "b": 6, "c": 6},
    ),
    "brown": dict(
        default_order=3,
        order_offset=2,
        linear=True,
        tail=2,
        fit_layout=lambda n: {"k": n - 2, "d": 0, "p": 2, "s": 0, "tilt": 0},
        make=_brown,
        contains=_brown_contains,
        default_layout={"k": 3, "p": 2},
        spec_layout={"k": 3, "p": 2},
        rational_eucm_start=True,
    ),
    "kannala_brandt": dict(default_order=4, linear=True, default_layout={"k": 4}, wide=True),
    "ma0": dict(linear=True, contains=_fixed(("ma2", 0, lambda k: np.array([k[0], 0.0])))),
    "ma1": dict(linear=True),
    "ma2": dict(linear=True),
    "ma3": dict(
        linear=True,
        contains=_fixed(
            ("ma1", 0, lambda k: np.array([k[0], 0.0])),
            ("ma2", 0, lambda k: np.array([0.0, k[0]])),
        ),
    ),
    # (1 + k1 r) / (1 + k2 r²)
    "ma6": dict(
        contains=_fixed(
            ("ma1", 0, lambda k: np.array([k[0], 0.0])),
            ("ma5", 0, lambda k: np.array([0.0, k[0]])),
        )
    ),
    # 1 / (1 + k1 r + k2 r²); Fitzgibbon's 1 / (1 + λ r²) is ma5's formula.
    "ma7": dict(
        contains=_fixed(
            ("ma4", 0, lambda k: np.array([k[0], 0.0])),
            ("ma5", 0, lambda k: np.array([0.0, k[0]])),
            ("fitzgibbon", 0, lambda k: np.array([0.0, k[0]])),
        )
    ),
    # (1 + k1 r) / (1 + k2 r + k3 r²)
    "ma8": dict(
        contains=_fixed(
            ("ma6", 0, lambda k: np.array([k[0], 0.0, k[1]])),
            ("ma7", 0, lambda k: np.array([0.0, k[0], k[1]])),
        )
    ),
    # (1 + k1 r²) / (1 + k2 r + k3 r²)
    "ma9": dict(
        contains=_fixed(
            ("ma2", 0, lambda k: np.array([k[0], 0.0, 0.0])),
            ("ma7", 0, lambda k: np.array([0.0, k[0], k[1]])),
        )
    ),
    "mallon2": dict(linear=True),
    "mallon5": dict(
        algebraic=_mallon5_system,
        contains=_fixed(
            # eq. 4: δ = (k1 s + k2 s²) / (1 + 4 k1 s + 6 k2 s²)
            ("mallon4", 0, lambda k: np.array([k[0], k[1], 0.0, 0.0, k[0], k[1]])),
            # eq. 3: numerator k1 s + (k2 + k1²) s² + 2 k1 k2 s³ + k2² s⁴, eq. 4's
            # denominator
            (
                "mallon3",
                0,
                lambda k: np.array(
                    [k[0], k[1] + k[0] ** 2, 2 * k[0] * k[1], k[1] ** 2, k[0], k[1]]
                ),
            ),
            # eq. 2: δ = k1 s + k2 s², denominator 1
            ("mallon2", 0, lambda k: np.array([k[0], k[1], 0.0, 0.0, 0.0, 0.0])),
            # Fitzgibbon: p / (1 + λ s) = p (1 − λ s / (1 + λ s))
            ("fitzgibbon", 0, lambda k: np.array([k[0], 0.0, 0.0, 0.0, k[0] / 4, 0.0])),
        ),
    ),
    "eucm": dict(calib_lead=(EUCM_ALPHA_START, 1.0), wide=True),
    "double_sphere": dict(wide_lead=DOUBLE_SPHERE_WIDE, converge_all=True, wide=True),
    "unified": dict(wide_lead=(UNIFIED_XI_WIDE,), default_layout={"k": 2, "p": 2}, wide=True),
}


# --- the table --------------------------------------------------------------------------


@functools.cache
def _rows() -> Mapping[str, Family]:
    """The Rust table's families (fixed for the process), each with its Python facts;
    read-only, as every caller shares it."""
    out = {}
    for name, fixed, fewest, ungrouped, inferred in _core.model_table():
        base = Family(
            name,
            fixed_count=fixed,
            fewest=fewest,
            ungrouped=ungrouped,
            inferred=tuple((n, dict(layout)) for n, layout in inferred),
        )
        out[name] = replace(base, **_FACTS.get(name, {}))
    return MappingProxyType(out)


_EXTRA: dict[str, Family] = {}


def families() -> Mapping[str, Family]:
    """Every family by name: the registry's, in its order, then :func:`register`'s."""
    if not _EXTRA:
        return _rows()
    return {**_rows(), **_EXTRA}


def family_of(name: str, what: str = "") -> Family:
    """The family ``name``; an unknown name is a ``ValueError`` (prefixed by ``what``)."""
    fam = families().get(name)
    if fam is None:
        raise unknown_model(name, what)
    return fam


def from_table(model: str, name: str | None = None) -> Family:
    """The family the Rust table alone gives the registry model ``model`` — what a model
    added to the registry gets with no Python facts — named ``name`` (default ``model``)."""
    row = _rows().get(model)
    if row is None:
        raise ValueError(f"unknown model {model!r}; the registered models are {list(_rows())}")
    return Family(
        name or model,
        model=model,
        fixed_count=row.fixed_count,
        fewest=row.fewest,
        ungrouped=row.ungrouped,
        inferred=row.inferred,
    )


def register(family: Family) -> None:
    """Adds ``family`` (building the registry model ``family.model``) under its name."""
    if family.name in _rows():
        raise ValueError(f"register: {family.name!r} is a registry model already")
    if family.model not in _rows():
        raise ValueError(
            f"register: {family.name!r} builds {family.model!r}, which is not a registry model"
        )
    _EXTRA[family.name] = family


def unregister(name: str) -> None:
    """Removes a family :func:`register` added."""
    _EXTRA.pop(name, None)


def names_where(flag: str) -> tuple[str, ...]:
    """The registry families whose ``flag`` field is true, in registry order."""
    return tuple(n for n, f in _rows().items() if getattr(f, flag))

"""The inverse series, its radius of convergence and the fitted inverse at the edges of
float64 (issue #21, point 6): exact, or refused with a ValueError naming the coefficient —
never inf, NaN or an OverflowError.

All three are scale-covariant: lengths in a unit s times larger map k_i to k_i s^(2i), the
inverse's b_n to b_n s^(2n) and the radius R to R / s. The true values here come from that
(a power-of-two scale must give the same bits), from the closed form of the k1-only radius
evaluated in 50-digit decimals, and from Appendix C's integer polynomials evaluated in
exact rationals.
"""

from __future__ import annotations

import math
import sys
from decimal import Decimal, localcontext
from fractions import Fraction

import numpy as np
import pytest
from _fixtures import LEFT_D_TYPED, LEFT_K_TYPED, LEFT_RADIAL_TYPED
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import lensdist as ld
from lensdist.studies import drap

#: The radius is computed by root finding and continuation at unit scale, and scaled back
#: exactly; these digits are what that keeps of the closed form (measured: 2 ulps).
RADIUS_REL = 1e-14
#: A decimal scale rounds each k_i s^(2i) once (1.1e-16 relative); the radius follows its
#: coefficients with a condition number of a few units for these cameras.
RADIUS_DECIMAL_REL = 1e-13
#: The series' coefficients against exact rationals: relative to the sum of the absolute
#: values of b_n's terms (its condition number), as in tests/test_inverse_series.py.
SERIES_REL = 1e-12
#: The smallest positive double: a coefficient below float64's normal range is returned
#: as its nearest subnormal, so its absolute error is up to this.
TINY = 5e-324

#: Cameras whose series radius the suite checks elsewhere (tests/test_inverse_series.py).
CAMERAS = {
    "d700": drap.D700_K,
    "p32": drap.P32_K,
    "opencv-left": list(LEFT_RADIAL_TYPED),
    "positive": [0.1, 0.2, 0.3, 0.4],
    "barrel": [-0.3, 0.1],
}


_MAX = Fraction(sys.float_info.max)
_MIN = Fraction(sys.float_info.min)


def _k1_radius(k1: float) -> float:
    """√(4 / (27 |k1|)), the k1-only radius, in 50-digit decimals from the exact k1."""
    with localcontext() as ctx:
        ctx.prec = 50
        return float((Decimal(4) / (27 * abs(Decimal(k1)))).sqrt())


@pytest.mark.parametrize(
    "k1", [-1e240, 1e240, 1e-300, -1e-300, 5e-324, -1.7976931348623157e308, 2.2e-308, -1.0]
)
def test_k1_radius_at_the_edges(k1):
    # The issue: [-1e240] gave inf (true 3.849e-121), [1e-300] raised LinAlgError.
    got = ld.series_convergence_radius([k1])
    assert got == pytest.approx(_k1_radius(k1), rel=RADIUS_REL)
    if k1 == -1e240:
        assert got == pytest.approx(3.8490017945975050e-121, rel=RADIUS_REL)


@settings(max_examples=60, deadline=None)
@given(st.floats(1.0, 10.0), st.integers(-323, 307), st.booleans())
def test_k1_radius_closed_form_everywhere(mantissa, exponent, negative):
    k1 = (-1.0 if negative else 1.0) * mantissa * 10.0**exponent
    assume(k1 != 0.0 and math.isfinite(k1))
    assert ld.series_convergence_radius([k1]) == pytest.approx(_k1_radius(k1), rel=RADIUS_REL)


def _pow2_scaled(k, a: int) -> list[float]:
    """k_i 2^(2ia): the unit of length 2^a times larger, exactly."""
    return [math.ldexp(v, 2 * i * a) for i, v in enumerate(k, 1)]


@settings(max_examples=40, deadline=None)
@given(st.sampled_from(sorted(CAMERAS)), st.integers(-120, 120))
def test_radius_is_exactly_scale_covariant_for_powers_of_two(name, a):
    k = CAMERAS[name]
    scaled = _pow2_scaled(k, a)
    # Only where every scaled coefficient is still a normal double (else it lost bits).
    assume(all(v == 0 or sys.float_info.min <= abs(v) < math.inf for v in scaled))
    assert ld.series_convergence_radius(scaled) == math.ldexp(ld.series_convergence_radius(k), -a)


@settings(max_examples=40, deadline=None)
@given(st.sampled_from(sorted(CAMERAS)), st.floats(-8.0, 8.0) | st.floats(-60.0, 60.0))
def test_radius_is_scale_covariant(name, log10_s):
    # Scales 1e-8 … 1e8 (a camera in µm or km), and 1e-60 … 1e60 beyond them.
    k = CAMERAS[name]
    s = 10.0**log10_s
    exact = [Fraction(v) * Fraction(s) ** (2 * i) for i, v in enumerate(k, 1)]
    # Only where the scaled coefficients are normal doubles (a subnormal k3 lost bits).
    assume(all(v == 0 or _MIN <= abs(v) <= _MAX for v in exact))
    scaled = [float(v) for v in exact]
    want = ld.series_convergence_radius(k) / s
    assert ld.series_convergence_radius(scaled) == pytest.approx(want, rel=RADIUS_DECIMAL_REL)


# ------------------------------------------------------------------------ the series


def _exact_series(k, order: int) -> list[tuple[Fraction, Fraction]]:
    """(b_n, Σ |terms of b_n|) in exact rationals from Appendix C's integer polynomials."""
    kk = [Fraction(v) for v in k]
    out = []
    for b in ld.inverse_series_symbolic(order, n_coeffs=len(k)):
        terms = [c * math.prod(v**e for v, e in zip(kk, ex, strict=True)) for ex, c in b]
        out.append((sum(terms, Fraction(0)), sum((abs(t) for t in terms), Fraction(0))))
    return out


def _check_against_exact(k, order: int) -> None:
    """inverse_series(k, order) is b_1..b_order to SERIES_REL of their condition, or —
    when one of them is past the largest double — a ValueError naming the first."""
    exact = _exact_series(k, order)
    over = [n for n, (v, _) in enumerate(exact, 1) if abs(v) > _MAX]
    # At the very edge a correctly computed value may round either way.
    assume(all(abs(abs(v) / _MAX - 1) > 1e-9 for v, _ in exact))
    if over:
        with pytest.raises(ValueError, match=rf"b{over[0]} ≈ .* past the largest float64"):
            ld.inverse_series(k, order)
        return
    got = ld.inverse_series(k, order)
    assert np.all(np.isfinite(got))
    for n, (g, (v, mag)) in enumerate(zip(got, exact, strict=True), 1):
        assert abs(Fraction(float(g)) - v) <= Fraction(SERIES_REL) * mag + Fraction(TINY), n


@pytest.mark.parametrize(
    ("k", "order"),
    [
        ([1e200, 1e200], 5),  # the case: b2 = 3e400 − 1e200 is past 1.8e308
        ([1e200, 1e200], 1),  # b1 = −1e200 alone is a double
        ([1e100, 1e200], 3),  # b3 = −12e300 + 8e300: representable, its k1³ term too
        ([1e103, 1.5e206], 3),  # b3 = −12e309 + 12e309 − 0: each term overflows alone
        ([-1e-150, 1e-300], 4),  # b3, b4 below the normal range: nearest subnormal / 0
        ([1e-200], 3),  # b2 = 3e-400 underflows to 0, its nearest double
        ([0.0, 1e300], 6),  # only even b_n: b_odd exactly 0, b4 = 5e600 past the largest
        ([2.0**-1074], 2),  # the smallest subnormal as k1
    ],
)
def test_series_at_the_edges_is_exact_or_refused(k, order):
    _check_against_exact(k, order)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(-0.5, 0.5), min_size=1, max_size=4),
    st.integers(1, 9),
    st.floats(-8.0, 8.0) | st.floats(-160.0, 160.0),
)
def test_series_at_any_scale_is_the_exact_one(k, order, log10_s):
    # Scales 1e-8 … 1e8, and 1e-160 … 1e160 where b_n s^(2n) leaves the range of a double.
    s = Fraction(10.0**log10_s)
    exact = [Fraction(v) * s ** (2 * i) for i, v in enumerate(k, 1)]
    assume(all(abs(v) <= _MAX for v in exact))
    scaled = [float(v) for v in exact]
    _check_against_exact(scaled, order)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(-0.5, 0.5).filter(lambda v: abs(v) > 1e-3), min_size=1, max_size=4),
    st.integers(1, 12),
    st.integers(-200, 200),
)
def test_series_is_exactly_scale_covariant_for_powers_of_two(k, order, a):
    # The inverse's coefficients transform as k's: b_n 2^(2na), the same bits, as long as
    # nothing leaves the normal range.
    assume(
        all(
            _MIN <= abs(Fraction(v) * Fraction(2) ** (2 * i * a)) <= _MAX
            for i, v in enumerate(k, 1)
        )
    )
    unit = ld.inverse_series(k, order)
    exact = [Fraction(float(b)) * Fraction(2) ** (2 * n * a) for n, b in enumerate(unit, 1)]
    assume(all(b == 0 or _MIN <= abs(b) <= _MAX for b in exact))
    got = ld.inverse_series(_pow2_scaled(k, a), order)
    assert [Fraction(float(b)) for b in got] == exact


@pytest.mark.parametrize(
    ("k", "order"), [([1e100, 1e200], 3), ([1e-150, 1e-300, 1e-160], 4), ([2.0**-1074, 1e-300], 3)]
)
def test_symbolic_series_evaluates_exactly_at_the_edges(k, order):
    # Appendix C's polynomials at k whose monomials overflow (k1³ = 1e300 is fine, k1⁴
    # is not) or underflow on the way (they raised OverflowError or lost bits): the exact
    # value to the round-off of its terms.
    series = ld.inverse_series_symbolic(order, n_coeffs=len(k))
    for got, (v, mag) in zip(series(k), _exact_series(k, order), strict=True):
        assert abs(Fraction(float(got)) - v) <= Fraction(SERIES_REL) * mag + Fraction(TINY)


def test_symbolic_series_past_the_largest_double_is_a_value_error():
    # It raised OverflowError from k1 ** 2 = 1e400.
    with pytest.raises(ValueError, match=r"b2: .* past the largest float64"):
        ld.inverse_series_symbolic(3, n_coeffs=2)([1e200, 1e200])


def test_high_orders_are_exact_or_refused():
    # k1 = 0.1: b_n = (−0.1)ⁿ C(3n, n) / (2n + 1) shrinks like 0.675ⁿ; past b_1800 or so it
    # is below the smallest double and comes back as 0, as before.
    b = ld.inverse_series([0.1], 3000)
    n = 1000
    want = float(Fraction(-1, 10) ** n * math.comb(3 * n, n) / (2 * n + 1))
    assert b[n - 1] == pytest.approx(want, rel=SERIES_REL) and b[-1] == 0.0
    # k1 = 1: b_378 = C(1134, 378) / 757 ≈ 9.95e308 is past the largest double.
    assert math.comb(3 * 378, 378) // 757 > int(sys.float_info.max)
    with pytest.raises(ValueError, match=r"b378 ≈ 9\.95e308"):
        ld.inverse_series([1.0], 400)
    # Where Lagrange's powers of P overflow although b_n itself would not, the error says so
    # (this gave inf, −inf, … silently).
    with pytest.raises(ValueError, match=r"b\d+ cannot be computed in float64"):
        ld.inverse_series([0.1], 3400)


# ----------------------------------------------------------------- the fitted inverse


def test_fit_inverse_far_from_the_centre_names_the_coefficient():
    # The call (tests/test_fit_inverse.py's camera, its frame centred at
    # (1e6, 1e6) mm): the inverse's input reaches ρ = 8.2e32 mm there, where b5 = c / ρ^10
    # is below float64's normal range. It raised OverflowError from ρ ** 18.
    frame = ld.Frame(36, 24, center=(1e6, 1e6), pixel_size=0.008459)
    with pytest.raises(ValueError, match=r"k5 = c / ρ\^10 ≈ .*e-33\d is outside float64"):
        ld.fit_inverse(drap.d700(), frame, 9)
    # A unit 1e20 times smaller for a model in a normalized unit: b8 = c / ρ^16 overflows.
    tiny = ld.Frame(2e-20, 2e-20, center=(1e-20, 1e-20), pixel_size=1e-23)
    with pytest.raises(ValueError, match=r"k8 = c / ρ\^16 ≈ .*e31\d is outside float64"):
        ld.fit_inverse(ld.Brown(k=[0.1e40, -0.01e80]), tiny, 9)


#: The fitted inverse at scale s against the one at unit scale: the same fit up to the
#: round-off of the scaled inputs (measured 2e-12 on the least-squares coefficients and
#: on both criteria's residuals).
FIT_REL = 1e-9
#: The minimax coefficients come from HiGHS, whose 1e-7 tolerances apply to the scaled
#: error: with 9 nearly collinear columns the coefficients move by up to 2e-9 between
#: scales (measured) while the residual they give agrees to FIT_REL.
MINIMAX_COEFF_REL = 1e-7


@pytest.mark.parametrize("s", [1e6, 1e-6, 2.0**-30, 1e12], ids=["1e6", "1e-6", "2^-30", "1e12"])
@pytest.mark.parametrize("criterion", ["lsq", "minimax"])
def test_fit_inverse_is_scale_covariant(s, criterion):
    # The unit model on a 2 × 2 frame centred at (1, 1); at s = 1e6 its frame centre is
    # (1e6, 1e6), the case with a model whose inverse is a double there.
    def fitted(scale):
        m = ld.Brown(k=[0.1 / scale**2, -0.01 / scale**4])
        frame = ld.Frame(2 * scale, 2 * scale, center=(scale, scale), pixel_size=1e-3 * scale)
        return ld.fit_inverse(m, frame, 9, criterion=criterion, grid=frame.grid(60, 60))

    unit, unit_rep = fitted(1.0)
    inv, rep = fitted(s)
    got = [b * s ** (2 * i) for i, b in enumerate(inv.k, 1)]
    rel = FIT_REL if criterion == "lsq" else MINIMAX_COEFF_REL
    np.testing.assert_allclose(got, unit.k, rtol=rel)
    assert rep.max_px == pytest.approx(unit_rep.max_px, rel=FIT_REL)
    assert rep.mean_px == pytest.approx(unit_rep.mean_px, rel=FIT_REL)


@pytest.mark.parametrize("s", [4.0, 1e-3, 1e3])
def test_fit_inverse_decentering_is_scale_covariant(s):
    # OpenCV's sample camera (tests/test_fit_inverse.py) in units s times smaller: p scales
    # as 1/s. The fit's decentering unknowns are ρ p; unscaled as ρ² p they came back ρ
    # times too small, and the residual depended on the unit (mean 0.136 px at s = 1,
    # 0.27 px at s = 4; now 0.049 px at both).
    f, _, cx, cy = LEFT_K_TYPED
    m = ld.Brown.from_opencv(LEFT_D_TYPED)

    def fitted(scale):
        ms = ld.Brown(
            k=[k / scale ** (2 * i) for i, k in enumerate(m.k, 1)], p=[p / scale for p in m.p]
        )
        frame = ld.Frame(
            640 * scale / f,
            480 * scale / f,
            center=(cx * scale / f, cy * scale / f),
            pixel_size=scale / f,
        )
        return ld.fit_inverse(ms, frame, 9, grid=frame.grid(80, 60))

    unit, unit_rep = fitted(1.0)
    inv, rep = fitted(s)
    np.testing.assert_allclose(np.array(inv.p) * s, unit.p, rtol=FIT_REL)
    assert rep.mean_px == pytest.approx(unit_rep.mean_px, rel=FIT_REL)
    assert unit_rep.mean_px < 0.06 and unit_rep.max_px < 0.4

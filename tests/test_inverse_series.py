"""The inverse series against Drap & Lefèvre (2016): Appendix C, Tables 1, 2 and 4, and
the radius of convergence the paper leaves open (Sec. 5.2)."""

from __future__ import annotations

import math
import re
from fractions import Fraction

import numpy as np
import pytest
import sympy
from _fixtures import LEFT_RADIAL_TYPED
from hypothesis import given, settings
from hypothesis import strategies as st

import lensdist as ld
from lensdist.studies.drap import (
    D700_K,
    P32_K,
    PRINTED_B7_INDEX,
    TABLE_1_INVERSE,
    TABLE_4_INVERSE,
)

#: Appendix C, b1..b9, transcribed term by term from the paper (its own notation).
APPENDIX_C = [
    "-k1",
    "3k1^2 - k2",
    "-12k1^3 + 8k1k2 - k3",
    "55k1^4 - 55k1^2k2 + 5k2^2 + 10k1k3 - k4",
    "-273k1^5 + 364k1^3k2 - 78k1k2^2 - 78k1^2k3 + 12k2k3 + 12k1k4",
    "1428k1^6 - 2380k1^4k2 + 840k1^2k2^2 - 35k2^3 + 560k1^3k3 - 210k1k2k3 + 7k3^2 - 105k1^2k4"
    " + 14k2k4",
    "-7752k1^7 + 15504k1^5k2 - 7752k1^3k2^2 + 816k1k2^3 - 3876k1^4k3 + 2448k1^2k2k3"
    " - 136k2^2k3 - 136k1k3^2 + 816k1^3k4 - 272k1k2k4 + 16k3k4",
    "43263k1^8 - 100947k1^6k2 + 65835k1^4k2^2 - 11970k1^2k2^3 + 285k2^4 + 26334k1^5k3"
    " - 23940k1^3k2k3 + 3420k1k2^2k3 + 1710k1^2k3^2 - 171k2k3^2 - 5985k1^4k4 + 3420k1^2k2k4"
    " - 171k2^2k4 - 342k1k3k4 + 9k4^2",
    "-246675k1^9 + 657800k1^7k2 - 531300k1^5k2^2 + 141680k1^3k2^3 - 8855k1k2^4 - 177100k1^6k3"
    " + 212520k1^4k2k3 - 53130k1^2k2^2k3 + 1540k2^3k3 - 17710k1^3k3^2 + 4620k1k2k3^2 - 70k3^3"
    " + 42504k1^5k4 - 35420k1^3k2k4 + 4620k1k2^2k4 + 4620k1^2k3k4 - 420k2k3k4 - 210k1k4^2",
]

# The paper's numbers (Tables 1 and 4, their source lines) live with the study.
#: The printed b7 of both tables is not what Appendix C's own b7 gives for these k's
#: (D700: −1.27199e-21 from the formula against −1.15829e-21 printed; P32: −5.54257e-4
#: against −5.54246e-4); we follow the formula, which test_appendix_c checks exactly.
#: The tables print 10 to 17 significant digits; doubles agree to a few ulps beyond that.
TABLE_REL = 1e-12
#: Table 2, "Delta Loop 10,000": the paper's k4 drifts by 1.0098e-24 after 10,000 round
#: trips (its k3 delta, 1.29e-26, is one ulp of k3).
TABLE_2_K4_DELTA_10000 = 1.009842932e-24
#: Our loop may only drift by round-off: 10,000 round trips of O(1)-conditioned sums.
LOOP_REL = 1e-13


def _close(a: float, b: float, rel: float) -> bool:
    """Relative agreement; pytest.approx's absolute 1e-12 floor would pass any of these
    tiny coefficients."""
    return abs(a - b) <= rel * abs(b)


def _parse(expr: str, n_vars: int = 4) -> dict[tuple[int, ...], int]:
    terms: dict[tuple[int, ...], int] = {}
    for sign, coef, mono in re.findall(r"([+-]?)\s*(\d*)((?:k\d(?:\^\d+)?)+)", expr):
        ex = [0] * n_vars
        for var, power in re.findall(r"k(\d)(?:\^(\d+))?", mono):
            ex[int(var) - 1] += int(power or 1)
        terms[tuple(ex)] = (-1 if sign == "-" else 1) * int(coef or 1)
    return terms


def test_appendix_c_exactly():
    series = ld.inverse_series_symbolic(9, n_coeffs=4)
    assert len(series) == 9
    for n, (b, text) in enumerate(zip(series, APPENDIX_C, strict=True), 1):
        assert dict(b.terms) == _parse(text), f"b{n}"


def test_symbolic_order_30_and_fuss_catalan():
    series = ld.inverse_series_symbolic(30, n_coeffs=4)
    for n, b in enumerate(series, 1):
        k1_alone = b.terms[(n, 0, 0, 0)]
        assert k1_alone == (-1) ** n * math.comb(3 * n, n) // (2 * n + 1)
        # Every monomial of b_n has weight n (Appendix B's exponent bound).
        assert all(e1 + 2 * e2 + 3 * e3 + 4 * e4 == n for e1, e2, e3, e4 in b.terms)
    # One term per partition of 30 into parts ≤ 4, none of them cancelling.
    weights = range(31)
    rest = [30 - a - 2 * b - 3 * c for a in weights for b in weights for c in weights]
    count = sum(1 for r in rest if r >= 0 and r % 4 == 0)
    assert len(series[29].terms) == count


def test_symbolic_export():
    series = ld.inverse_series_symbolic(4)
    assert str(series[1]) == "3*k1^2 - k2"
    assert series[2].latex() == "-12 k_{1}^{3} + 8 k_{1} k_{2} - k_{3}"
    assert str(series).splitlines()[0] == "b1 = -k1"
    k1, k2, k3, k4 = sympy.symbols("k1:5")
    assert (
        sympy.expand(
            series[3].to_sympy() - (55 * k1**4 - 55 * k1**2 * k2 + 5 * k2**2 + 10 * k1 * k3 - k4)
        )
        == 0
    )


def test_symbolic_evaluates_exactly():
    # Evaluated in rationals, the symbolic b7 of the D700 is the formula's, not the table's.
    b7 = ld.inverse_series_symbolic(7)[6]
    k = [Fraction(v) for v in (*D700_K, 0.0)]
    exact = sum(c * math.prod(kv**e for kv, e in zip(k, ex, strict=True)) for ex, c in b7)
    assert _close(float(exact), -1.2719930770228203e-21, 1e-12)
    assert not _close(float(exact), TABLE_1_INVERSE[6], 1e-3)


@settings(max_examples=60)
@given(
    st.lists(st.floats(-0.5, 0.5), min_size=1, max_size=5),
    st.integers(1, 14),
)
def test_numeric_equals_symbolic(k, order):
    num = ld.inverse_series(k, order)
    sym = ld.inverse_series_symbolic(order, n_coeffs=len(k))(k)
    scale = (27 * max(max(abs(v) for v in k), 1e-3)) ** np.arange(1, order + 1)
    assert np.all(np.abs(num - sym) <= 1e-12 * scale)


@pytest.mark.parametrize(
    ("k", "table"), [(D700_K, TABLE_1_INVERSE), (P32_K, TABLE_4_INVERSE)], ids=["table1", "table4"]
)
def test_tables_1_and_4(k, table):
    b = ld.inverse_series(k, 9)
    for n, (got, printed) in enumerate(zip(b, table, strict=True)):
        if n == PRINTED_B7_INDEX:
            assert not _close(got, printed, 1e-5), "the printed b7 is not the formula's"
            assert _close(got, ld.inverse_series_symbolic(7)[6](k), TABLE_REL)
        else:
            assert _close(got, printed, TABLE_REL), f"b{n + 1}"


def test_table_2_inverse_loop():
    # Remark 1: the inverse of the inverse is the original. Table 2 runs it 10,000 times
    # with four coefficients; b_n depends on k1..kn only, so truncating to four loses
    # nothing and only round-off may move the coefficients.
    k = np.array([*D700_K, 0.0])
    first = ld.inverse_series(k, 4)
    np.testing.assert_allclose(first, TABLE_1_INVERSE[:4], rtol=TABLE_REL)
    c = k.copy()
    for _ in range(10_000):
        c = ld.inverse_series(ld.inverse_series(c, 4), 4)
    scale = np.maximum(np.abs(k), np.abs(first))
    assert np.all(np.abs(c - k) <= LOOP_REL * scale)
    assert abs(c[3]) < TABLE_2_K4_DELTA_10000 / 1000, "k4 drifts like the paper's"


@settings(max_examples=40)
@given(st.floats(-3, 3).filter(lambda v: abs(v) > 1e-9), st.integers(1, 60))
def test_fuss_catalan_numbers(k1, n):
    b = ld.inverse_series([k1], n)[-1]
    # In exact rationals: (−k1)ⁿ alone can be subnormal (2e-6 ** 55 = 3.6e-314, 1e-10
    # relative precision left) where the coefficient itself is a normal 8.7e-272.
    want = float(Fraction(-k1) ** n * math.comb(3 * n, n) / (2 * n + 1))
    assert _close(b, want, 1e-12)


# ------------------------------------------------------------------ convergence radius


@settings(max_examples=40)
@given(st.floats(-1e3, 1e3).filter(lambda v: abs(v) > 1e-6))
def test_convergence_radius_k1_closed_form(k1):
    # k1 alone: the critical point s = −1/(3 k1) gives |r'|² = 4 / (27 |k1|), the growth
    # rate (27/4)ⁿ of the Fuss–Catalan numbers.
    assert _close(ld.series_convergence_radius([k1]), math.sqrt(4 / (27 * abs(k1))), 1e-12)


def _exact_inverse(k, rp):
    return float(np.hypot(*ld.Brown(k=k).undistort([[rp, 0.0]])[0]))


def _series_error(k, rp, order):
    b = ld.inverse_series(k, order)
    return abs(rp * (1 + np.polyval([*b[::-1], 0.0], rp * rp)) - _exact_inverse(k, rp))


#: Inside the disk the truncation error shrinks geometrically, (|r'|/R)^(2n): at 0.8 R and
#: 60 terms it is below (0.64)^60 ≈ 2e-12 of the radius.
@pytest.mark.parametrize(
    "k",
    [D700_K, P32_K, list(LEFT_RADIAL_TYPED), [0.1, 0.2, 0.3, 0.4], [-0.3, 0.1]],
    ids=["d700", "p32", "opencv-left", "positive", "barrel"],
)
def test_series_converges_inside_and_diverges_outside(k):
    radius = ld.series_convergence_radius(k)
    inside = [_series_error(k, 0.8 * radius, n) for n in (10, 30, 60)]
    assert inside[2] < inside[1] < inside[0]
    assert inside[2] <= 1e-9 * radius
    # Past the radius the terms grow: more of them make the error larger, as soon as the
    # exact inverse exists there at all.
    rp = 1.15 * radius
    if math.isfinite(_exact_inverse(k, rp)):
        outside = [_series_error(k, rp, n) for n in (20, 40, 60)]
        assert outside[2] > outside[1] > outside[0]


def test_d700_series_diverges_in_the_frame_corners():
    # Sec. 5.2's question for the paper's own camera: its correction model maps the frame
    # corner (21.63 mm) to 22.89 mm, past the inverse series' radius of 22.04 mm.
    radius = ld.series_convergence_radius(D700_K)
    assert radius == pytest.approx(22.0366, abs=1e-4)
    m = ld.Brown(k=D700_K, direction="correction")
    corner = math.hypot(18, 12)
    assert np.hypot(*m.undistort([[corner, 0.0]])[0]) > radius > corner


def test_bad_input():
    with pytest.raises(ValueError, match="order"):
        ld.inverse_series([0.1], 0)
    with pytest.raises(ValueError, match=r"k\[1\] is nan"):
        ld.inverse_series([0.1, float("nan")], 3)
    with pytest.raises(ValueError, match="n_coeffs"):
        ld.inverse_series_symbolic(3, n_coeffs=0)
    assert ld.series_convergence_radius([0.0, 0.0]) == math.inf

"""The inverse of a radial polynomial as a power series (Drap & Lefèvre 2016).

r' = r (1 + k1 r² + k2 r⁴ + …) has the inverse r = r' (1 + b1 r'² + b2 r'⁴ + …). Lagrange
inversion gives ``b_n = [sⁿ] P(s)^-(2n+1) / (2n+1)`` (docs/inversion.md#series), which is
the paper's Proposition 1 for any number of coefficients. The numeric series runs in the
Rust core; the exact symbolic one is enumerated here with Python integers; the radius of
convergence, which the paper leaves open (Sec. 5.2), comes from the singularities of the
inverse map.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import _core
from ..model.arrays import as_coeffs

__all__ = [
    "IntPolynomial",
    "SymbolicSeries",
    "inverse_series",
    "inverse_series_symbolic",
    "series_convergence_radius",
]


def inverse_series(k: Sequence[float] | NDArray[np.float64], order: int) -> NDArray[np.float64]:
    """b1..b_order of the inverse of r' = r (1 + k1 r² + k2 r⁴ + …), in the units of ``k``.

    Any number of input coefficients and any order. Applying it twice returns ``k`` (the
    paper's Remark 1): b_n depends only on k1..kn, so truncation loses nothing below the
    order, only round-off.

    The series is computed at unit scale and scaled back (see ``_unit_exponent``), so
    coefficients of any size give the same relative precision. A b_n past float64's
    largest value raises ``ValueError`` naming it; one below its smallest normal value
    comes back as its nearest double (subnormal or 0), which changes its term b_n r'^(2n)
    by less than 2.5e-324 r'^(2n), round-off of the leading 1 wherever r'^(2n) is a double.
    """
    kk = as_coeffs(k, "k")
    n = _order(order)
    e = _unit_exponent(kk)
    unit = _unit_series(kk, e, n)
    if _first_unsafe(unit, e) is not None:
        # At the coefficients' scale the series grows (or decays) like R^(-2n) with R its
        # radius of convergence there; high orders then leave the range of a double
        # before the true coefficients do. Rescale so that the computed growth is ~1.
        shifted = e + _growth_shift(unit)
        try:
            unit, e = _unit_series(kk, shifted, n), shifted
        except OverflowError:
            pass  # a shift that large overflows k itself: the first pass's verdict stands
    bad = _first_unsafe(unit, e)
    if bad is not None:
        raise ValueError(
            f"inverse_series: b{bad + 1} cannot be computed in float64: the Lagrange "
            f"recurrence leaves the range of a double at order {bad + 1} for these k"
            + (f" (order {bad} or lower can be)" if bad else "")
        )
    return _from_unit(unit, e)


# Scale covariance: measuring r in a unit s times larger maps k_i to k_i s^(2i) and b_n to
# b_n s^(2n) (both are coefficients of r^(2i) relative to r). The series and its radius are
# computed where the coefficients are O(1) and scaled back, so that neither 1e240 nor
# 1e-300 reaches the recurrence, numpy.roots or the branch tracking.


def _unit_exponent(k: Sequence[float]) -> int:
    """The e for which k_i 2^(-2ie) are O(1): the integer nearest max_i log2|k_i| / (2i),
    the unit in which the largest coefficient's own radius |k_i|^(-1/(2i)) is ~1.

    Taken from the binary exponents (integers), so that ``k`` scaled by a power of two
    gives ``e`` shifted by exactly that power and the same unit-scale coefficients, bit
    for bit; scaling by a power of two is itself exact."""
    return max(
        ((math.frexp(v)[1] + i) // (2 * i) for i, v in enumerate(k, 1) if v != 0.0), default=0
    )


def _scaled(k: Sequence[float], e: int) -> list[float]:
    """k_i 2^(-2ie). A coefficient that underflows here is at least 2^-1000 of the
    dominant one at the unit scale, below the round-off of every result."""
    return [math.ldexp(v, -2 * i * e) for i, v in enumerate(k, 1)]


def _unit_series(k: Sequence[float], e: int, order: int) -> list[float]:
    return list(_core.inverse_series(_scaled(k, e), order))


def _first_unsafe(unit: Sequence[float], e: int) -> int | None:
    """The index of the first unit-scale coefficient that cannot be scaled back to the
    true b_n, or None. A non-finite one is an overflow inside the recurrence (its
    intermediate powers of P are larger than b_n). A subnormal one has lost bits: scaling
    it down (e ≤ 0) keeps its absolute error below 2.5e-324, harmless; scaling it up
    (e > 0) would make that error a relative one, as would a 0 that underflowed through
    subnormals. Other zeros are exact (k's structure makes them: k = (0, k2) has b_odd = 0)."""
    underflowed = False
    for i, v in enumerate(unit):
        if not math.isfinite(v):
            return i
        tiny = abs(v) < sys.float_info.min
        if e > 0 and tiny and (v != 0.0 or underflowed):
            return i
        underflowed = underflowed or (tiny and v != 0.0)
    return None


def _growth_shift(unit: Sequence[float]) -> int:
    """The shift of the unit exponent that flattens the computed growth |b_n| ~ 2^(g n):
    g from the last finite, normal coefficient (Cauchy–Hadamard's |b_n|^(1/n))."""
    for n in range(len(unit), 0, -1):
        v = abs(unit[n - 1])
        if math.isfinite(v) and v >= sys.float_info.min:
            return round(math.log2(v) / n / 2)
    return 0


def _from_unit(unit: Sequence[float], e: int) -> NDArray[np.float64]:
    """b_n = B_n 2^(2ne); a b_n past the largest double is refused, naming it."""
    out = np.empty(len(unit))
    for i, v in enumerate(unit):
        n = i + 1
        try:
            out[i] = math.ldexp(v, 2 * n * e)
        except OverflowError:
            log10 = math.log10(abs(v)) + 2 * n * e * math.log10(2.0)
            mant = math.copysign(10 ** (log10 - math.floor(log10)), v)
            raise ValueError(
                f"inverse_series: b{n} ≈ {mant:.4g}e{math.floor(log10)} is past the largest "
                f"float64 ({sys.float_info.max:.4g}); b_n scales as s^(2n) when the unit of "
                f"length grows s-fold, so express k in a smaller unit or ask for order "
                f"{n - 1} or lower"
            ) from None
    return out


def _order(order: Any, what: str = "order") -> int:
    if isinstance(order, bool) or not isinstance(order, int | np.integer) or order < 1:
        raise ValueError(f"{what}: expected a positive integer, got {order!r}")
    return int(order)


# --------------------------------------------------------------------------- symbolic


@dataclass(frozen=True)
class IntPolynomial:
    """An exact polynomial with integer coefficients in k1..km.

    ``terms`` maps exponent tuples (e1, …, em) to Python ints: {(2, 0): 3, (0, 1): -1} is
    3·k1² − k2.
    """

    terms: Mapping[tuple[int, ...], int]
    n_vars: int

    def __iter__(self) -> Iterator[tuple[tuple[int, ...], int]]:
        return iter(sorted(self.terms.items(), reverse=True))

    def __call__(self, k: Sequence[float]) -> float:
        """The value at numeric k1..km (missing ones are 0), correctly rounded where a
        monomial leaves the range of a double; a value past the largest double raises
        ``ValueError``."""
        kk = (*as_coeffs(k, "k"), *(0.0,) * self.n_vars)[: self.n_vars]
        try:
            terms = [c * math.prod(v**e for v, e in zip(kk, ex, strict=True)) for ex, c in self]
            if all(_normal_term(t, kk, ex) for t, (ex, _) in zip(terms, self, strict=True)):
                return math.fsum(terms)
        except OverflowError:
            pass
        # A monomial overflowed or lost bits to underflow: the exact value in rationals
        # (k's doubles are exact binary fractions), rounded once.
        fk = [Fraction(v) for v in kk]
        exact = sum(
            (c * math.prod(v**e for v, e in zip(fk, ex, strict=True)) for ex, c in self),
            Fraction(0),
        )
        try:
            return float(exact)
        except OverflowError:
            raise ValueError(
                f"IntPolynomial: the value at k = {list(kk)} is past the largest float64 "
                f"({sys.float_info.max:.4g})"
            ) from None

    def _format(self, var: Any, power: Any, times: str) -> str:
        out = ""
        for ex, c in self:
            mono = times.join(
                var(i + 1) if e == 1 else power(var(i + 1), e) for i, e in enumerate(ex) if e
            )
            mag = abs(c)
            body = mono if mag == 1 and mono else (f"{mag}{times}{mono}" if mono else f"{mag}")
            if not out:
                out = ("-" if c < 0 else "") + body
            else:
                out += (" - " if c < 0 else " + ") + body
        return out or "0"

    def __str__(self) -> str:
        return self._format(lambda i: f"k{i}", lambda v, e: f"{v}^{e}", "*")

    def latex(self) -> str:
        return self._format(lambda i: f"k_{{{i}}}", lambda v, e: f"{v}^{{{e}}}", " ")

    def to_sympy(self) -> Any:
        """A SymPy expression in symbols k1..km (needs SymPy installed)."""
        try:
            import sympy
        except ImportError:  # pragma: no cover - depends on the environment
            raise ImportError("IntPolynomial.to_sympy needs SymPy: pip install sympy") from None
        ks = sympy.symbols(f"k1:{self.n_vars + 1}")
        return sympy.Add(
            *(
                sympy.Integer(c) * sympy.Mul(*(s**e for s, e in zip(ks, ex, strict=True)))
                for ex, c in self
            )
        )


def _normal_term(t: float, k: Sequence[float], ex: tuple[int, ...]) -> bool:
    """Whether a float monomial is what it should be: finite, and either normal or 0
    because one of its variables is 0 (not because the product underflowed)."""
    if not math.isfinite(t):
        return False
    if t == 0.0:
        return any(v == 0.0 for v, e in zip(k, ex, strict=True) if e)
    return abs(t) >= sys.float_info.min


@dataclass(frozen=True)
class SymbolicSeries:
    """b1..bN as exact polynomials in k1..km; ``series[n - 1]`` is b_n."""

    coefficients: tuple[IntPolynomial, ...]
    n_coeffs: int

    def __len__(self) -> int:
        return len(self.coefficients)

    def __getitem__(self, i: int) -> IntPolynomial:
        return self.coefficients[i]

    def __iter__(self) -> Iterator[IntPolynomial]:
        return iter(self.coefficients)

    def __str__(self) -> str:
        return "\n".join(f"b{n} = {b}" for n, b in enumerate(self.coefficients, 1))

    def latex(self) -> str:
        return "\n".join(f"b_{{{n}}} = {b.latex()}" for n, b in enumerate(self.coefficients, 1))

    def __call__(self, k: Sequence[float]) -> NDArray[np.float64]:
        out = []
        for n, b in enumerate(self.coefficients, 1):
            try:
                out.append(b(k))
            except ValueError as e:
                raise ValueError(f"b{n}: {e}") from None
        return np.array(out)


def _partitions(n: int, largest: int) -> Iterator[list[int]]:
    """Partitions of n into parts ≤ largest, as multiplicities [e1, …, e_largest]."""
    if largest == 1:
        yield [n]
        return
    for e in range(n // largest, -1, -1):
        for rest in _partitions(n - e * largest, largest - 1):
            yield [*rest, e]


def inverse_series_symbolic(order: int, n_coeffs: int = 4) -> SymbolicSeries:
    """b1..b_order as exact integer polynomials in k1..k_{n_coeffs}.

    Each monomial k1^e1 … km^em of b_n has Σ i·e_i = n, so the terms of b_n are the
    partitions of n into parts ≤ m, and with j = Σ e_i the Lagrange formula gives the
    coefficient (−1)^j (2n + j)! / ((2n + 1)! Π e_i!) directly — no expansion, which is why
    order 30 takes milliseconds where expanding the composition symbolically takes minutes.
    """
    n_max = _order(order)
    m = _order(n_coeffs, "n_coeffs")
    _check_symbolic_size(n_max, m)
    out = []
    for n in range(1, n_max + 1):
        terms: dict[tuple[int, ...], int] = {}
        base = math.factorial(2 * n + 1)
        for e in _partitions(n, min(m, n)):
            j = sum(e)
            num = math.factorial(2 * n + j)
            den = base * math.prod(math.factorial(x) for x in e)
            c, rem = divmod(num, den)
            assert rem == 0, "Lagrange coefficients are integers"
            terms[tuple(e) + (0,) * (m - len(e))] = -c if j % 2 else c
        out.append(IntPolynomial(terms, m))
    return SymbolicSeries(tuple(out), m)


#: The largest symbolic request: b_n's integers have O(n log n) digits, so past this
#: order even one coefficient takes seconds.
MAX_SYMBOLIC_ORDER = 1000
#: Terms of b1..b_order together (order 100 with k1..k4 has 214,775, about 2 s here).
MAX_SYMBOLIC_TERMS = 500_000


def _check_symbolic_size(order: int, m: int) -> None:
    """Refuses requests that would run for minutes or exhaust memory, before any work."""
    if order > MAX_SYMBOLIC_ORDER:
        raise ValueError(f"order: at most {MAX_SYMBOLIC_ORDER} is supported, got {order}")
    # Terms of b_n = partitions of n into parts ≤ m, counted by the coin-change recurrence.
    ways = [1] + [0] * order
    for part in range(1, min(m, order) + 1):
        for n in range(part, order + 1):
            ways[n] += ways[n - part]
    total = sum(ways[1:])
    if total > MAX_SYMBOLIC_TERMS:
        raise ValueError(
            f"inverse_series_symbolic({order}, n_coeffs={m}) has {total} terms; at most "
            f"{MAX_SYMBOLIC_TERMS} are supported (fewer coefficients or a lower order)"
        )


# --------------------------------------------------------------------- convergence


def _radial_poly(k: Sequence[float]) -> NDArray[np.float64]:
    """P(s) = 1 + k1 s + … as ascending coefficients, trailing zeros removed."""
    c = np.array([1.0, *k])
    nz = np.flatnonzero(c)
    return c[: nz[-1] + 1]


def series_convergence_radius(k: Sequence[float]) -> float:
    """Radius of convergence of the inverse series, in r' and in the units of ``k``.

    The inverse r(r') of F(r) = r P(r²) is singular where F'(r) = P(s) + 2 s P'(s) = 0
    (s = r², complex roots included), at the critical values r'_c = F(r_c). Not every
    critical value is singular for the branch with r(0) = 0 that the series expands, so
    each one, nearest first, is checked by following that branch from 0 along the straight
    path to r'_c: the first one the branch runs into sets the radius. ``inf`` when ``k`` is
    all zeros.

    Computed at unit scale (``_unit_exponent``) and scaled back exactly: for k1 alone it is
    √(4 / (27 |k1|)) from |k1| = 5e-324 to 1.8e308, and every radius is a double (between
    about 1e-155 and 1e162).
    """
    kk = as_coeffs(k, "k")
    e = _unit_exponent(kk)
    # Lengths in the unit 2^-e: k_i 2^(-2ie) there, and the radius 2^e times larger.
    return math.ldexp(_unit_radius(_scaled(kk, e)), -e)


def _unit_radius(k: Sequence[float]) -> float:
    p = _radial_poly(k)
    if len(p) == 1:
        return math.inf
    # F'(r) in s: 1 + 3 k1 s + 5 k2 s² + …; scaled so the roots are O(1) for numpy.roots.
    g = p * (2 * np.arange(len(p)) + 1)
    scale = min(abs(g[i]) ** (-1.0 / i) for i in range(1, len(g)) if g[i] != 0)
    z = np.roots((g * scale ** np.arange(len(g)))[::-1])
    s_c = [_polish(g, complex(zi) * scale) for zi in z]
    cands = []
    for s in s_c:
        r = complex(np.sqrt(s))
        rp = complex(r * np.polyval(p[::-1], s))
        cands.append((abs(rp), r, rp))
    cands.sort(key=lambda c: c[0])
    for mag, r_c, rp_c in cands:
        if _branch_reaches(p, r_c, rp_c):
            return float(mag)
    return math.inf  # pragma: no cover - a polynomial inverse always has a singularity


def _polish(g: NDArray[np.float64], s: complex) -> complex:
    """Newton on a root of the ascending polynomial g, for full precision after scaling."""
    dg = g[1:] * np.arange(1, len(g))
    for _ in range(4):
        d = complex(np.polyval(dg[::-1], s))
        if d == 0:
            break
        s = s - complex(np.polyval(g[::-1], s)) / d
    return s


#: How close to the critical value the branch is followed (fraction of the path left).
_TRACK_GAP = 1e-6


def _branch_reaches(p: NDArray[np.float64], r_c: complex, rp_c: complex) -> bool:
    """Whether the branch r(0) = 0 of F⁻¹, followed from 0 towards r'_c, ends at r_c."""
    asc = np.zeros(2 * len(p))
    asc[1::2] = p  # F(r) = r P(r²) as an ascending polynomial in r
    d_asc = asc[1:] * np.arange(1, len(asc))
    f = np.polynomial.Polynomial(asc)
    df = np.polynomial.Polynomial(d_asc)
    r = 0j
    t, h = 0.0, 1e-3
    end = 1.0 - _TRACK_GAP
    while t < end:
        h = min(h, end - t)
        # Predictor: one Euler step of dr/dt = r'_c / F'(r); corrector: Newton on F(r) = t r'_c.
        pred = r + h * rp_c / df(r)
        guess = pred
        target = (t + h) * rp_c
        ok = False
        for _ in range(8):
            step = (f(guess) - target) / df(guess)
            guess -= step
            if abs(step) <= 1e-11 * abs(guess):
                ok = True
                break
        # Reject steps that may jump sheets: the root must stay near the prediction.
        if not ok or abs(guess - pred) > 0.1 * abs(pred - r):
            h /= 4
            if h < 1e-14:
                break
            continue
        r, t = complex(guess), t + h
        h *= 1.5
    # Near the end the two roots that merge at r_c sit on either side of it; ours must be
    # one of them.
    roots = (f - end * rp_c).roots()
    nearest = sorted(roots, key=lambda z: abs(z - r_c))[:2]
    return any(
        abs(r - z) <= 1e-6 * (abs(r_c) + 1e-300) + 0.01 * abs(nearest[0] - nearest[1])
        for z in nearest
    )

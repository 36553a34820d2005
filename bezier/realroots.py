r"""Exact real algebraic numbers and real-root isolation for univariate rational polynomials.

A :class:`RealAlgebraic` is a rational, or the unique root of an irreducible integer
polynomial in an open rational interval whose end points the polynomial does not vanish at.
Roots are isolated with Sturm sequences, refined by bisection on exact signs, and compared by
refining until the intervals separate (two distinct irreducible polynomials share no root,
and one irreducible polynomial has one root in an interval where it changes sign once).
No floating-point number decides anything; floats are only produced as approximations.

>>> from flint import fmpq_poly
>>> [str(r) for r, _ in real_roots(fmpq_poly([-2, 0, 1]), Fraction(0), Fraction(2))]
['root of t^2 - 2 in (0, 2)']
>>> r = real_roots(fmpq_poly([-2, 0, 1]), Fraction(0), Fraction(2))[0][0]
>>> r > Fraction(7, 5), r < Fraction(3, 2), round(r.approx(), 12)
(True, True, 1.414213562373)
"""

from __future__ import annotations

from fractions import Fraction
from math import comb, gcd
from typing import Sequence, Union

from flint import fmpq, fmpq_mat, fmpq_poly

from cad.approx import approx_float, float_label
from cad.poly import Poly
from cad.rationals import fraction_text

from .errors import InvalidCurveError

Rational = Union[Fraction, int]

__all__ = [
    "RealAlgebraic",
    "real_roots",
    "sturm_sequence",
    "count_roots",
    "polynomial_enclosure",
    "rational_function_enclosure",
    "value_at",
    "to_fmpq_poly",
    "poly_text",
]


# ---------------------------------------------------------------------------- conversions
def _fq(x: Rational) -> fmpq:
    q = Fraction(x)
    return fmpq(q.numerator, q.denominator)


def _fr(x: fmpq) -> Fraction:
    return Fraction(int(x.p), int(x.q))


def _sign(x: fmpq) -> int:
    return (x > 0) - (x < 0)


def to_fmpq_poly(p: fmpq_poly | Poly | Sequence[Rational], variable: str | None = None) -> fmpq_poly:
    """A flint polynomial from itself, a univariate :class:`Poly` or a coefficient list (constant term first)."""
    if isinstance(p, fmpq_poly):
        return p
    if isinstance(p, Poly):
        names = p.variables()
        if len(names) > 1 or (variable is not None and names - {variable}):
            raise InvalidCurveError(f"{p} is not a univariate polynomial in {variable or 'one variable'}", str(p))
        v = variable or (next(iter(names)) if names else "t")
        coeffs = p.coefficients(v)
        top = max(coeffs) if coeffs else 0
        return fmpq_poly([_fq(coeffs[k].constant_value()) if k in coeffs else fmpq(0) for k in range(top + 1)])
    return fmpq_poly([_fq(c) for c in p])


def _primitive(p: fmpq_poly) -> fmpq_poly:
    # integer coefficients with gcd 1 and a positive leading coefficient: a canonical representative
    coeffs = [_fr(c) for c in p.coeffs()]
    den = 1
    for c in coeffs:
        den = den * c.denominator // gcd(den, c.denominator)
    ints = [int(c * den) for c in coeffs]
    g = 0
    for n in ints:
        g = gcd(g, n)
    if ints[-1] < 0:
        g = -g
    return fmpq_poly([n // g for n in ints])


def poly_text(p: fmpq_poly, variable: str = "t") -> str:
    """The polynomial in the formula language, as a primitive integer polynomial in ``variable``."""
    q = _primitive(p) if not p.is_zero() else p
    v = Poly.var(variable)
    total = Poly()
    for k, c in enumerate(q.coeffs()):
        total = total + _fr(c) * v ** k
    return str(total)


# ---------------------------------------------------------------------------- Sturm sequences
def sturm_sequence(p: fmpq_poly) -> list[fmpq_poly]:
    """``p_0 = p, p_1 = p', p_{i+1} = -rem(p_{i-1}, p_i)`` until the remainder vanishes."""
    seq = [p, p.derivative()]
    while not seq[-1].is_zero():
        seq.append(-(seq[-2] % seq[-1]))
    seq.pop()
    return seq


def _variations(signs: Sequence[int]) -> int:
    nz = [s for s in signs if s]
    return sum(1 for a, b in zip(nz, nz[1:], strict=False) if a != b)


def _variations_at(seq: Sequence[fmpq_poly], x: fmpq) -> int:
    return _variations([_sign(q(x)) for q in seq])


def _variations_at_minus_infinity(seq: Sequence[fmpq_poly]) -> int:
    return _variations([_sign(q.leading_coefficient()) * (-1) ** q.degree() for q in seq])


def count_roots(p: fmpq_poly, lo: Rational, hi: Rational) -> int:
    """Number of distinct real roots of p in the half-open interval (lo, hi] (Sturm's theorem)."""
    if p.is_zero():
        raise InvalidCurveError("the zero polynomial has infinitely many roots", "0")
    seq = sturm_sequence(p)
    return _variations_at(seq, _fq(lo)) - _variations_at(seq, _fq(hi))


# ---------------------------------------------------------------------------- algebraic numbers
class RealAlgebraic:
    """A real algebraic number: a rational, or the root of an irreducible ``poly`` in the open interval (lo, hi)."""

    __slots__ = ("poly", "lo", "hi", "_sign_lo")
    __hash__ = None  # type: ignore[assignment]  # refinement mutates the interval

    def __init__(self, poly: fmpq_poly, lo: Rational, hi: Rational):
        self.poly = _primitive(poly)
        self.lo = Fraction(lo)
        self.hi = Fraction(hi)
        if self.poly.degree() == 1:
            c0, c1 = (_fr(c) for c in self.poly.coeffs())
            self.lo = self.hi = -c0 / c1
            self._sign_lo = 0
            return
        s_lo, s_hi = _sign(self.poly(_fq(self.lo))), _sign(self.poly(_fq(self.hi)))
        if self.lo >= self.hi or s_lo == 0 or s_lo == s_hi:
            raise InvalidCurveError(f"({self.lo}, {self.hi}) does not isolate a root of {poly_text(self.poly)}",
                                    (str(self.lo), str(self.hi)))
        self._sign_lo = s_lo

    @staticmethod
    def rational(q: Rational) -> RealAlgebraic:
        """The rational number q."""
        v = Fraction(q)
        return RealAlgebraic(fmpq_poly([_fq(-v), 1]), v, v)

    # -- queries ------------------------------------------------------------
    @property
    def is_rational(self) -> bool:
        return self.poly.degree() == 1

    @property
    def value(self) -> Fraction:
        """The exact value of a rational number (ValueError for an irrational one)."""
        if not self.is_rational:
            raise ValueError(f"{self} is irrational")
        return self.lo

    def index(self) -> int:
        """1-based position of this number among the real roots of its polynomial, in increasing order."""
        if self.is_rational:
            return 1
        seq = sturm_sequence(self.poly)
        return _variations_at_minus_infinity(seq) - _variations_at(seq, _fq(self.lo)) + 1

    # -- refinement ---------------------------------------------------------
    def refine(self) -> RealAlgebraic:
        """Halve the isolating interval (exact sign of the polynomial at the midpoint)."""
        if self.is_rational:
            return self
        mid = (self.lo + self.hi) / 2
        # an irreducible polynomial of degree >= 2 has no rational root: the sign is never 0
        if _sign(self.poly(_fq(mid))) == self._sign_lo:
            self.lo = mid
        else:
            self.hi = mid
        return self

    def refine_to(self, width: Rational) -> RealAlgebraic:
        """Refine until ``hi - lo <= width``."""
        w = Fraction(width)
        while self.hi - self.lo > w:
            self.refine()
        return self

    def approx(self) -> float:
        """A float within an ulp or so (bisection of a copy of the interval to 2^-55 relative width)."""
        if self.is_rational:
            return float_label(self.lo)
        lo, hi = self.lo, self.hi
        for _ in range(4000):
            if hi - lo <= max(abs(lo), abs(hi)) / 2 ** 55:
                break
            mid = (lo + hi) / 2
            if _sign(self.poly(_fq(mid))) == self._sign_lo:
                lo = mid
            else:
                hi = mid
        return float_label((lo + hi) / 2)

    __float__ = approx

    # -- comparison ---------------------------------------------------------
    def compare(self, other: RealAlgebraic | Rational) -> int:
        """-1, 0 or 1 as self <, =, > other, decided exactly."""
        o = other if isinstance(other, RealAlgebraic) else RealAlgebraic.rational(other)
        while True:
            if self.is_rational and o.is_rational:
                return (self.lo > o.lo) - (self.lo < o.lo)
            if self.hi < o.lo or (self.hi == o.lo and not (self.is_rational and o.is_rational)):
                # touching end points: an irrational number lies strictly inside its interval
                return -1
            if o.hi < self.lo or (o.hi == self.lo and not (self.is_rational and o.is_rational)):
                return 1
            if not self.is_rational and not o.is_rational and self.poly == o.poly:
                lo, hi = max(self.lo, o.lo), min(self.hi, o.hi)
                if lo < hi and _sign(self.poly(_fq(lo))) != _sign(self.poly(_fq(hi))):
                    return 0  # both intervals hold the single root lying in their intersection
            self.refine()
            o.refine()

    def __lt__(self, other: RealAlgebraic | Rational) -> bool:
        return self.compare(other) < 0

    def __le__(self, other: RealAlgebraic | Rational) -> bool:
        return self.compare(other) <= 0

    def __gt__(self, other: RealAlgebraic | Rational) -> bool:
        return self.compare(other) > 0

    def __ge__(self, other: RealAlgebraic | Rational) -> bool:
        return self.compare(other) >= 0

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, (RealAlgebraic, int, Fraction)):
            return NotImplemented
        return self.compare(other) == 0

    # -- output -------------------------------------------------------------
    def to_dict(self, variable: str = "t") -> dict[str, object]:
        """``{"exact", "approx"}`` for a rational; ``{"poly", "index", "interval", "approx"}`` otherwise.

        ``poly`` is the minimal polynomial (primitive, in ``variable``), ``index`` the 1-based rank
        of the number among its real roots, ``interval`` an exact isolating interval.
        """
        if self.is_rational:
            return {"exact": fraction_text(self.lo), "approx": approx_float(self.lo)}
        # a readable interval, still tight enough to tell nearby roots apart at a glance
        self.refine_to(max(abs(self.lo), abs(self.hi), Fraction(1)) / 2 ** 30)
        approx = approx_float(self.approx())
        return {
            "poly": poly_text(self.poly, variable),
            "index": self.index(),
            "interval": [fraction_text(self.lo), fraction_text(self.hi)],
            "approx": approx,
        }

    def __str__(self) -> str:
        if self.is_rational:
            return fraction_text(self.lo)
        return f"root of {poly_text(self.poly)} in ({fraction_text(self.lo)}, {fraction_text(self.hi)})"

    def __repr__(self) -> str:
        return f"RealAlgebraic<{self}>"


def _isolate(p: fmpq_poly, lo: Fraction, hi: Fraction) -> list[RealAlgebraic]:
    # p irreducible of degree >= 2, so no end point of any interval met below is a root
    seq = sturm_sequence(p)
    out: list[RealAlgebraic] = []
    stack = [(lo, hi, _variations_at(seq, _fq(lo)), _variations_at(seq, _fq(hi)))]
    while stack:
        a, b, va, vb = stack.pop()
        n = va - vb
        if n == 0:
            continue
        if n == 1:
            out.append(RealAlgebraic(p, a, b))
            continue
        m = (a + b) / 2
        vm = _variations_at(seq, _fq(m))
        stack.append((m, b, vm, vb))
        stack.append((a, m, va, vm))
    return out


def real_roots(p: fmpq_poly | Poly | Sequence[Rational], lo: Rational, hi: Rational) -> list[tuple[RealAlgebraic, int]]:
    """The distinct real roots of p in the closed interval [lo, hi], increasing, with their multiplicities.

    >>> [(str(r), m) for r, m in real_roots([0, 0, -1, 1], 0, 2)]
    [('0', 2), ('1', 1)]
    """
    q = to_fmpq_poly(p)
    if q.is_zero():
        raise InvalidCurveError("the zero polynomial has infinitely many roots", "0")
    a, b = Fraction(lo), Fraction(hi)
    if a > b:
        raise InvalidCurveError(f"empty interval [{a}, {b}]", (str(a), str(b)))
    found: list[tuple[RealAlgebraic, int]] = []
    for factor, mult in q.factor()[1]:
        if factor.degree() == 1:
            r = RealAlgebraic(factor, 0, 0)
            if a <= r.value <= b:
                found.append((r, int(mult)))
        elif a < b:
            found.extend((r, int(mult)) for r in _isolate(_primitive(factor), a, b))
    return _sorted(found)


def _sorted(items: list[tuple[RealAlgebraic, int]]) -> list[tuple[RealAlgebraic, int]]:
    # insertion sort keeps the number of exact comparisons (each may refine) small for short lists
    out: list[tuple[RealAlgebraic, int]] = []
    for item in items:
        k = len(out)
        while k > 0 and item[0] < out[k - 1][0]:
            k -= 1
        out.insert(k, item)
    return out


# ---------------------------------------------------------------------------- enclosures and values
def polynomial_enclosure(p: fmpq_poly, lo: Rational, hi: Rational) -> tuple[Fraction, Fraction]:
    """Exact bounds of p on [lo, hi]: the least and greatest Bernstein coefficient of p on that interval."""
    a, b = Fraction(lo), Fraction(hi)
    if a == b:
        v = _fr(p(_fq(a)))
        return v, v
    shifted = p(fmpq_poly([_fq(a), _fq(b - a)]))
    mono = [_fr(c) for c in shifted.coeffs()] or [Fraction(0)]
    n = len(mono) - 1
    bern = [sum((Fraction(comb(j, k), comb(n, k)) * mono[k] for k in range(j + 1)), Fraction(0))
            for j in range(n + 1)]
    return min(bern), max(bern)


def rational_function_enclosure(num: fmpq_poly, den: fmpq_poly, lo: Rational,
                                hi: Rational) -> tuple[Fraction, Fraction] | None:
    """Exact bounds of num/den on [lo, hi], or None when the bounds of den there contain 0."""
    n0, n1 = polynomial_enclosure(num, lo, hi)
    d0, d1 = polynomial_enclosure(den, lo, hi)
    if d0 <= 0 <= d1:
        return None
    q = [n0 / d0, n0 / d1, n1 / d0, n1 / d1]
    return min(q), max(q)


def value_at(num: fmpq_poly, root: RealAlgebraic, den: fmpq_poly | None = None) -> RealAlgebraic:
    """The exact value ``num(root) / den(root)`` as a real algebraic number.

    Its minimal polynomial is the irreducible factor of the characteristic polynomial of the
    multiplication by num/den in Q[t]/(poly); the root among its real roots is picked by
    exact enclosures of num/den on ever smaller isolating intervals.
    """
    d = den if den is not None else fmpq_poly([1])
    if root.is_rational:
        dv = d(_fq(root.value))
        if dv == 0:
            raise ZeroDivisionError(f"the denominator vanishes at {root}")
        return RealAlgebraic.rational(_fr(num(_fq(root.value)) / dv))
    p = root.poly
    n = p.degree()
    g, inv, _ = d.xgcd(p)
    if g.degree() != 0:
        raise ZeroDivisionError(f"the denominator vanishes at {root}")
    s = (num * inv) % p
    columns = []
    for i in range(n):
        c = (s * fmpq_poly([0] * i + [1])) % p
        coeffs = list(c.coeffs()) + [fmpq(0)] * (n - len(c.coeffs()))
        columns.append(coeffs)
    mat = fmpq_mat(n, n, [columns[j][i] for i in range(n) for j in range(n)])
    minimal = _primitive(mat.charpoly().factor()[1][0][0])
    if minimal.degree() == 1:
        return RealAlgebraic(minimal, 0, 0)
    seq = sturm_sequence(minimal)
    while True:
        box = rational_function_enclosure(num, d, root.lo, root.hi)
        if box is not None and box[0] < box[1]:
            va, vb = _variations_at(seq, _fq(box[0])), _variations_at(seq, _fq(box[1]))
            if va - vb == 1:
                return RealAlgebraic(minimal, box[0], box[1])
        for _ in range(4):
            root.refine()

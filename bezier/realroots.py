r"""Real roots of univariate rational polynomials in an interval, and exact values of rational functions there.

Numbers are the engine's (:data:`cad.algebraic.Coordinate`): a rational is a ``Fraction``, an
irrational real algebraic number a :class:`cad.algebraic.RealAlgebraic` (irreducible integer
polynomial, index among its real roots, isolating interval). Roots are isolated with Sturm
sequences over Q (:mod:`cad.sturm`) on the given interval, refined by bisection on exact
signs and compared exactly (:func:`cad.algebraic.compare`). No floating-point number decides
anything; floats are only produced as approximations.

>>> from flint import fmpq_poly
>>> [str(r) for r, _ in real_roots(fmpq_poly([-2, 0, 1]), Fraction(0), Fraction(2))]
['root(x^2 - 2, 2)']
>>> r = real_roots(fmpq_poly([-2, 0, 1]), Fraction(0), Fraction(2))[0][0]
>>> r > Fraction(7, 5), r < Fraction(3, 2), round(r.approx(), 12)
(True, True, 1.414213562373)
>>> number_dict(r)["interval"], number_dict(Fraction(-3, 2))
(['1518500249/1073741824', '759250125/536870912'], {'exact': '-3/2', 'approx': -1.5})
"""

from __future__ import annotations

from fractions import Fraction
from math import comb
from typing import Sequence, Union

from flint import fmpq, fmpq_mat, fmpq_poly

from cad.algebraic import Coordinate, RealAlgebraic, compare
from cad.algebraic import poly_text as integer_poly_text
from cad.approx import approx_float
from cad.flintbridge import fraction, primitive_integer, to_fmpq
from cad.poly import Poly
from cad.rationals import fraction_text
from cad.sturm import isolate_roots, root_in, sign_variations, sturm_sequence

from .errors import InvalidCurveError

Rational = Union[Fraction, int]

__all__ = [
    "real_roots",
    "polynomial_enclosure",
    "rational_function_enclosure",
    "value_at",
    "number_dict",
    "to_fmpq_poly",
    "poly_text",
]


# ---------------------------------------------------------------------------- conversions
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
        return fmpq_poly([to_fmpq(coeffs[k].constant_value()) if k in coeffs else fmpq(0) for k in range(top + 1)])
    return fmpq_poly([to_fmpq(c) for c in p])


def poly_text(p: fmpq_poly, variable: str = "t") -> str:
    """The polynomial in the formula language, as a primitive integer polynomial in ``variable``."""
    if p.is_zero():
        return "0"
    return integer_poly_text([int(c) for c in primitive_integer(p).coeffs()], variable)


# ---------------------------------------------------------------------------- roots
def real_roots(p: fmpq_poly | Poly | Sequence[Rational], lo: Rational, hi: Rational) -> list[tuple[Coordinate, int]]:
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
    found: list[tuple[Coordinate, int]] = []
    for factor, mult in q.factor()[1]:
        if factor.degree() == 1:
            c0, c1 = (fraction(c) for c in factor.coeffs())
            r = -c0 / c1
            if a <= r <= b:
                found.append((r, int(mult)))
        elif a < b:
            found.extend((r, int(mult)) for r in isolate_roots(factor, a, b))
    return _sorted(found)


def _sorted(items: list[tuple[Coordinate, int]]) -> list[tuple[Coordinate, int]]:
    # insertion sort keeps the number of exact comparisons (each may refine) small for short lists
    out: list[tuple[Coordinate, int]] = []
    for item in items:
        k = len(out)
        while k > 0 and compare(item[0], out[k - 1][0]) < 0:
            k -= 1
        out.insert(k, item)
    return out


# ---------------------------------------------------------------------------- enclosures and values
def polynomial_enclosure(p: fmpq_poly, lo: Rational, hi: Rational) -> tuple[Fraction, Fraction]:
    """Exact bounds of p on [lo, hi]: the least and greatest Bernstein coefficient of p on that interval."""
    a, b = Fraction(lo), Fraction(hi)
    if a == b:
        v = fraction(p(to_fmpq(a)))
        return v, v
    shifted = p(fmpq_poly([to_fmpq(a), to_fmpq(b - a)]))
    mono = [fraction(c) for c in shifted.coeffs()] or [Fraction(0)]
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


def value_at(num: fmpq_poly, root: Coordinate, den: fmpq_poly | None = None) -> Coordinate:
    """The exact value ``num(root) / den(root)`` as a real algebraic number.

    Its minimal polynomial is the irreducible factor of the characteristic polynomial of the
    multiplication by num/den in Q[t]/(poly); the root among its real roots is picked by
    exact enclosures of num/den on ever smaller isolating intervals (refining ``root``).
    """
    d = den if den is not None else fmpq_poly([1])
    if not isinstance(root, RealAlgebraic):
        root = Fraction(root)
        dv = d(to_fmpq(root))
        if dv == 0:
            raise ZeroDivisionError(f"the denominator vanishes at {fraction_text(root)}")
        return fraction(num(to_fmpq(root)) / dv)
    p = fmpq_poly(list(root.coeffs))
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
    minimal = fmpq_poly(primitive_integer(mat.charpoly().factor()[1][0][0]))
    if minimal.degree() == 1:
        c0, c1 = (fraction(c) for c in minimal.coeffs())
        return -c0 / c1
    seq = sturm_sequence(minimal)
    while True:
        box = rational_function_enclosure(num, d, root.lo, root.hi)
        if box is not None and box[0] < box[1]:
            if sign_variations(seq, box[0]) - sign_variations(seq, box[1]) == 1:
                return root_in(minimal, box[0], box[1], seq)
        root.refine(4)


# ---------------------------------------------------------------------------- output
def number_dict(c: Coordinate, variable: str = "t") -> dict[str, object]:
    """``{"exact", "approx"}`` for a rational; ``{"poly", "index", "interval", "approx"}`` otherwise.

    ``poly`` is the minimal polynomial (primitive, in ``variable``), ``index`` the 1-based rank
    of the number among its real roots, ``interval`` an exact isolating interval (refined in place).
    """
    if isinstance(c, Fraction):
        return {"exact": fraction_text(c), "approx": approx_float(c)}
    # a readable interval, still tight enough to tell nearby roots apart at a glance; halving
    # one step at a time stops at the first bisection level that narrow
    width = max(abs(c.lo), abs(c.hi), Fraction(1)) / 2 ** 30
    while c.hi - c.lo > width:
        c.refine()
    return {
        "poly": integer_poly_text(c.coeffs, variable),
        "index": c.index,
        "interval": [fraction_text(c.lo), fraction_text(c.hi)],
        "approx": approx_float(c.approx()),
    }

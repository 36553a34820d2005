"""The one module that talks to python-flint: conversions and the polynomial primitives.

Everything else in :mod:`cad` calls these functions, so it reads as mathematics.
Multivariate polynomials are ``fmpq_mpoly`` in a lexicographic context whose generators
are the CAD variables in order (x_1 < ... < x_n).
"""

from __future__ import annotations

from contextlib import contextmanager
from fractions import Fraction
from typing import Iterator, Sequence

import flint
from flint import arb, fmpq, fmpq_mpoly, fmpq_mpoly_ctx, fmpq_poly, fmpz, fmpz_poly

from .poly import Poly

__all__ = [
    "arb", "fmpq", "fmpq_poly", "fmpz", "fmpz_poly", "fmpq_mpoly",
    "make_context", "to_flint", "from_flint", "coefficients_in", "main_level", "degree_in",
    "resultant", "discriminant", "irreducible_factors", "to_univariate", "univariate_factors",
    "fraction", "to_fmpq", "substitute_rationals", "is_zero", "arb_of_interval", "ball_interval", "ball_grid",
]


def make_context(names: Sequence[str]) -> fmpq_mpoly_ctx:
    """Lexicographic context with generators ``names`` (must be non-empty)."""
    return fmpq_mpoly_ctx.get(tuple(names), "lex")


def to_flint(p: Poly, ctx: fmpq_mpoly_ctx) -> fmpq_mpoly:
    """Convert a :class:`Poly` to ``fmpq_mpoly`` in ``ctx``."""
    names = ctx.names()
    index = {n: i for i, n in enumerate(names)}
    d: dict[tuple[int, ...], fmpq] = {}
    for mono, c in p.terms.items():
        e = [0] * len(names)
        for v, k in mono:
            e[index[v]] = k
        d[tuple(e)] = fmpq(c.numerator, c.denominator)
    return ctx.from_dict(d)


def from_flint(f: fmpq_mpoly) -> Poly:
    """Convert an ``fmpq_mpoly`` back to a :class:`Poly`."""
    names = f.context().names()
    terms = {}
    for e, c in f.to_dict().items():
        mono = tuple((names[i], int(k)) for i, k in enumerate(e) if k)
        terms[tuple(sorted(mono))] = fraction(c)
    return Poly(terms)


def fraction(c: fmpq | fmpz | int) -> Fraction:
    """Python Fraction of a flint rational."""
    if isinstance(c, fmpq):
        return Fraction(int(c.p), int(c.q))
    return Fraction(int(c))


def to_fmpq(c: Fraction | int) -> fmpq:
    """The flint rational of c."""
    if type(c) is not Fraction:  # a Fraction, the common case, needs no normalising copy
        c = Fraction(c)
    return fmpq(c.numerator, c.denominator)


def is_zero(f: fmpq_mpoly) -> bool:
    return f.is_zero()


def degree_in(f: fmpq_mpoly, k: int) -> int:
    """Degree of f in generator k (0-based); -1 for zero."""
    if f.is_zero():
        return -1
    return f.degrees()[k]


def main_level(f: fmpq_mpoly) -> int:
    """1-based index of the largest generator occurring in f; 0 for a constant."""
    if f.is_zero():
        return 0
    degs = f.degrees()
    for i in range(len(degs) - 1, -1, -1):
        if degs[i] > 0:
            return i + 1
    return 0


def coefficients_in(f: fmpq_mpoly, k: int) -> dict[int, fmpq_mpoly]:
    """Coefficients of f as a polynomial in generator k: {e: coefficient of x_k^e}."""
    ctx = f.context()
    groups: dict[int, dict[tuple[int, ...], fmpq]] = {}
    for e, c in f.to_dict().items():
        ee = list(e)
        p = ee[k]
        ee[k] = 0
        groups.setdefault(p, {})[tuple(ee)] = c
    return {p: ctx.from_dict(d) for p, d in groups.items()}


def resultant(f: fmpq_mpoly, g: fmpq_mpoly, k: int) -> fmpq_mpoly:
    """Res_{x_k}(f, g)."""
    name = f.context().names()[k]
    return f.resultant(g, name)


def discriminant(f: fmpq_mpoly, k: int) -> fmpq_mpoly:
    """Discriminant of f in x_k."""
    name = f.context().names()[k]
    return f.discriminant(name)


def irreducible_factors(f: fmpq_mpoly) -> list[fmpq_mpoly]:
    """Distinct non-constant irreducible factors of f, each made monic-primitive canonical."""
    if f.is_zero() or f.is_constant():
        return []
    _, facs = f.factor()
    return [canonical(g) for g, _ in facs if not g.is_constant()]


def canonical(f: fmpq_mpoly) -> fmpq_mpoly:
    """The associate of f with coprime integer coefficients and positive leading term."""
    d = f.to_dict()
    if not d:
        return f
    from math import gcd

    den = 1
    for c in d.values():
        q = int(c.q)
        den = den * q // gcd(den, q)
    nums = [int(c.p) * (den // int(c.q)) for c in d.values()]
    g = 0
    for n in nums:
        g = gcd(g, n)
    lead = d[max(d)]  # lex-leading monomial under the context's order
    scale = fmpq(den, g) if lead > 0 else fmpq(-den, g)
    return f * scale


def signed_factorization(f: fmpq_mpoly) -> tuple[int, list[tuple[fmpq_mpoly, int]]]:
    """(s, [(g_i, e_i)]) with f = s * c * prod g_i^e_i, g_i canonical irreducible, c > 0, s = +-1.

    >>> from flint import fmpq_mpoly_ctx
    >>> x, y = fmpq_mpoly_ctx.get(("x", "y"), "lex").gens()
    >>> signed_factorization(-2 * x**2 * y + 4 * y)
    (-1, [(y, 1), (x^2 - 2, 1)])
    """
    c, facs = f.factor()
    sign = 1 if c > 0 else -1
    out: list[tuple[fmpq_mpoly, int]] = []
    for g, e in facs:
        e = int(e)
        if g.is_constant():
            if g.to_dict() and list(g.to_dict().values())[0] < 0 and e % 2:
                sign = -sign
            continue
        cg = canonical(g)
        # canonical() may flip the sign of g
        if list(g.to_dict().values())[0] / list(cg.to_dict().values())[0] < 0 and e % 2:
            sign = -sign
        out.append((cg, e))
    return sign, out


def substitute_rationals(f: fmpq_mpoly, values: dict[int, fmpq]) -> fmpq_mpoly:
    """Replace generators (0-based index -> rational value) in f."""
    if not values:
        return f
    names = f.context().names()
    return f.subs({names[i]: v for i, v in values.items()})


def to_univariate(f: fmpq_mpoly, k: int) -> fmpq_poly:
    """f as a univariate polynomial in generator k (f must involve only x_k)."""
    coeffs: dict[int, fmpq] = {}
    for e, c in f.to_dict().items():
        if any(x for i, x in enumerate(e) if i != k):
            raise ValueError("polynomial is not univariate in the requested variable")
        coeffs[e[k]] = c
    if not coeffs:
        return fmpq_poly(0)
    n = max(coeffs)
    return fmpq_poly([coeffs.get(i, fmpq(0)) for i in range(n + 1)])


def primitive_integer(p: fmpq_poly) -> fmpz_poly:
    """The primitive integer polynomial with positive leading coefficient associated with p."""
    if p.is_zero():
        return fmpz_poly(0)
    num = p.numer()  # p = num / den
    c = num.content()
    q = fmpz_poly([x // c for x in num.coeffs()])
    if q.leading_coefficient() < 0:
        q = -q
    return q


def univariate_factors(p: fmpq_poly) -> list[fmpz_poly]:
    """Distinct irreducible factors (primitive integer, positive leading coefficient) of p."""
    if p.degree() < 1:
        return []
    z = primitive_integer(p)
    _, facs = z.factor()
    out = []
    for g, _ in facs:
        if g.degree() >= 1:
            out.append(g if g.leading_coefficient() > 0 else -g)
    return out


def univariate_factors_with_multiplicity(p: fmpq_poly) -> tuple[int, list[tuple[fmpz_poly, int]]]:
    """(sign of the leading coefficient, [(irreducible primitive factor, multiplicity)]) of p."""
    if p.is_zero():
        return 0, []
    lc = p.coeffs()[-1]
    sgn = 1 if lc > 0 else -1
    if p.degree() < 1:
        return sgn, []
    z = primitive_integer(p)
    if p.degree() == 1:  # irreducible
        return sgn, [(z, 1)]
    _, facs = z.factor()
    return sgn, [((g if g.leading_coefficient() > 0 else -g), int(e)) for g, e in facs if g.degree() >= 1]


def _ball_ends(b: arb) -> tuple[int, int, int]:
    """(lo, hi, e) with [lo * 2^e, hi * 2^e] = [mid - rad, mid + rad], the exact ends of the ball b."""
    mid, rad = b.mid(), b.rad()
    m, e = mid.man_exp() if not mid.is_zero() else (0, 0)
    r, f = rad.man_exp() if not rad.is_zero() else (0, 0)
    m, e, r, f = int(m), int(e), int(r), int(f)
    low = min(e, f)  # both ends over the common power of two
    m, r = m << (e - low), r << (f - low)
    return m - r, m + r, low


def ball_interval(b: arb) -> tuple[Fraction, Fraction]:
    """The closed rational interval [mid - rad, mid + rad] of the ball b."""
    lo, hi, low = _ball_ends(b)
    if low >= 0:
        return Fraction(lo << low), Fraction(hi << low)
    return Fraction(lo, 1 << -low), Fraction(hi, 1 << -low)


def ball_grid(b: arb, scale: int) -> tuple[int, int]:
    """Integers (lo, hi) with [lo, hi] / 2^scale the smallest interval on that grid containing the ball b."""
    lo, hi, low = _ball_ends(b)
    shift = low + scale
    if shift >= 0:
        return lo << shift, hi << shift
    return lo >> -shift, -((-hi) >> -shift)  # floor and ceiling: rounding outwards keeps b inside


def arb_of_interval(lo: Fraction, hi: Fraction) -> arb:
    """A ball containing the closed interval [lo, hi]."""
    a = arb(to_fmpq(lo))
    if lo == hi:
        return a
    return a.union(arb(to_fmpq(hi)))


@contextmanager
def working_precision(bits: int) -> Iterator[None]:
    """Ball arithmetic at ``bits`` of precision inside the block (never below the current one)."""
    old = flint.ctx.prec
    flint.ctx.prec = max(old, bits)
    try:
        yield
    finally:
        flint.ctx.prec = old


def arb_sign(x: arb) -> int | None:
    """Sign of the ball x if it is certain, else None."""
    if x > 0:
        return 1
    if x < 0:
        return -1
    if x.is_zero() and x.is_exact():
        return 0
    return None



r"""Sturm sequences over Q: counting and isolating the real roots of a rational polynomial in an interval.

The one Sturm sequence of the code base for polynomials with rational coefficients (number
fields have theirs, :func:`cad.algebraic.kpoly_sturm_sequence`). Roots isolated here are of
the engine's one type, :class:`~cad.algebraic.RealAlgebraic`, as those of
:func:`cad.algebraic.real_roots` are; only their first isolating intervals differ (bisections
of the interval searched, on exact signs, instead of arb's balls), so that a root's interval
depends on that interval alone.

>>> from flint import fmpq_poly
>>> count_roots(fmpq_poly([-2, 0, 1]), 0, 2)
1
>>> [str(r) for r in isolate_roots(fmpq_poly([-2, 0, 1]), Fraction(-2), Fraction(2))]
['root(x^2 - 2, 1)', 'root(x^2 - 2, 2)']
"""

from __future__ import annotations

from fractions import Fraction
from typing import Sequence, Union

from flint import fmpq, fmpq_poly, fmpz_poly

from .algebraic import RealAlgebraic, poly_text
from .errors import InvalidInputError
from .flintbridge import primitive_integer, to_fmpq
from .rationals import fraction_text

__all__ = ["sturm_sequence", "sign_variations", "count_roots", "root_in", "isolate_roots"]

Rational = Union[Fraction, int]


def sturm_sequence(p: fmpq_poly) -> list[fmpq_poly]:
    """``p_0 = p, p_1 = p', p_{i+1} = -rem(p_{i-1}, p_i)`` until the remainder vanishes."""
    seq = [p, p.derivative()]
    while not seq[-1].is_zero():
        seq.append(-(seq[-2] % seq[-1]))
    seq.pop()
    return seq


def sign_variations(seq: Sequence[fmpq_poly], x: Rational | None) -> int:
    """Sign changes (zeros skipped) along the sequence evaluated at x, or at minus infinity for None."""
    if x is None:
        signs = [_sign(q.leading_coefficient()) * (-1) ** q.degree() for q in seq]
    else:
        xq = to_fmpq(x)
        signs = [_sign(q(xq)) for q in seq]
    nz = [s for s in signs if s]
    return sum(1 for a, b in zip(nz, nz[1:]) if a != b)


def count_roots(p: fmpq_poly, lo: Rational, hi: Rational) -> int:
    """Number of distinct real roots of p in the half-open interval (lo, hi] (Sturm's theorem)."""
    if p.is_zero():
        raise InvalidInputError("the zero polynomial has infinitely many roots", "0")
    seq = sturm_sequence(p)
    return sign_variations(seq, lo) - sign_variations(seq, hi)


def root_in(h: fmpq_poly | fmpz_poly, lo: Rational, hi: Rational,
            seq: Sequence[fmpq_poly] | None = None) -> RealAlgebraic:
    """The real root of the irreducible h (degree >= 2) in the open interval (lo, hi), where h changes sign once.

    ``seq``, h's Sturm sequence when the caller has it, saves recomputing it for the index.
    """
    z = primitive_integer(fmpq_poly(h) if isinstance(h, fmpz_poly) else h)
    coeffs = tuple(int(c) for c in z.coeffs())
    a, b = Fraction(lo), Fraction(hi)
    q = fmpq_poly(z)
    if z.degree() < 2 or not a < b or _sign(q(to_fmpq(a))) * _sign(q(to_fmpq(b))) >= 0:
        raise InvalidInputError(f"({fraction_text(a)}, {fraction_text(b)}) does not isolate a root of "
                                f"{poly_text(coeffs)} (irreducible, of degree at least 2)", (a, b))
    s = sturm_sequence(q) if seq is None else seq
    # a rational end point is never a root of an irreducible polynomial of degree >= 2
    index = sign_variations(s, None) - sign_variations(s, a) + 1
    return RealAlgebraic(coeffs, index, a, b)


def isolate_roots(h: fmpq_poly | fmpz_poly, lo: Rational, hi: Rational) -> list[RealAlgebraic]:
    """The real roots of the irreducible h (degree >= 2) in (lo, hi), ascending, by Sturm bisection of the interval."""
    q = fmpq_poly(primitive_integer(fmpq_poly(h) if isinstance(h, fmpz_poly) else h))
    seq = sturm_sequence(q)
    a, b = Fraction(lo), Fraction(hi)
    out: list[RealAlgebraic] = []
    stack = [(a, b, sign_variations(seq, a), sign_variations(seq, b))]
    while stack:
        x, y, vx, vy = stack.pop()
        n = vx - vy
        if n == 0:
            continue
        if n == 1:
            out.append(root_in(q, x, y, seq))
            continue
        m = (x + y) / 2
        vm = sign_variations(seq, m)
        stack.append((m, y, vm, vy))
        stack.append((x, m, vx, vm))
    return out


def _sign(x: fmpq) -> int:
    return (x > 0) - (x < 0)

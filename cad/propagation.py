"""Bounds implied by polynomial relations: interval constraint propagation with exact rationals.

A conjunction's linear relations give a bounding box by exact LP (cad.preprocess.linear_bounding_box).
Its nonlinear relations often bound the rest: a Bézier speed bound x'^2 + y'^2 <= v^2 makes each
control point's Bernstein coefficient a positive definite quadratic plus lower-order terms. This module
narrows a box by the relations one variable at a time (the "revise" step of Benhamou et al.'s HC4,
on a polynomial written as a polynomial in that variable), to a fixed point or a round limit:

* p = a1 x + a0 <= 0 with a1 of one sign on the box: x <= sup(-a0 / a1) (or x >= inf when a1 < 0);
* p = a2 x^2 + a1 x + a0 <= 0 with a2 >= l2 > 0, a1 in [l1, h1] and a0 >= l0 on the box: an x >= 0
  satisfies l2 x^2 + l1 x + l0 <= 0, an x <= 0 satisfies l2 x^2 + h1 x + l0 <= 0, so x lies in the
  hull of those quadratics' root intervals on their sides of 0.

The coefficients' ranges come from interval arithmetic over the box (infinite ends allowed); a new
bound is rounded outward to a dyadic rational, so that the numbers stay short. Every bound is implied
by one relation and the bounds before it: a point outside the box falsifies a relation.
"""

from __future__ import annotations

from fractions import Fraction
from functools import lru_cache
from math import isqrt
from typing import Mapping, Sequence

from .formula import Rel
from .poly import Poly

__all__ = ["Bound", "implied_bounds", "poly_range", "propagate_bounds"]

Bound = tuple[Fraction | None, Fraction | None]  # (lo, hi); None: unbounded on that side

ROUNDS = 12  # passes over the relations; each pass that narrows nothing ends the propagation
BITS = 24  # new bounds are rounded outward to multiples of 2^-BITS
GAIN = 64  # another pass follows a pass that narrowed some bound by more than 1/GAIN of its width
_INF = float("inf")


def _mul_end(a: Fraction | float, b: Fraction | float) -> Fraction | float:
    """a * b for interval ends, with 0 * inf = 0 (an end of a bounded factor that is 0 keeps the product 0)."""
    if a == 0 or b == 0:
        return Fraction(0)
    return a * b


def _ends(b: Bound) -> tuple[Fraction | float, Fraction | float]:
    return (-_INF if b[0] is None else b[0], _INF if b[1] is None else b[1])


def _bound(lo: Fraction | float, hi: Fraction | float) -> Bound:
    return (None if lo == -_INF else Fraction(lo), None if hi == _INF else Fraction(hi))


def _times(a: Bound, b: Bound) -> Bound:
    """The range of x y for x in a, y in b."""
    (a0, a1), (b0, b1) = _ends(a), _ends(b)
    products = [_mul_end(p, q) for p in (a0, a1) for q in (b0, b1)]
    return _bound(min(products), max(products))


def _plus(a: Bound, b: Bound) -> Bound:
    (a0, a1), (b0, b1) = _ends(a), _ends(b)
    return _bound(a0 + b0, a1 + b1)


def _power(a: Bound, e: int) -> Bound:
    """The range of x^e for x in a."""
    lo, hi = _ends(a)
    if e % 2 or lo >= 0:
        return _bound(lo ** e if lo != -_INF else -_INF, hi ** e if hi != _INF else _INF)
    if hi <= 0:
        return _bound(hi ** e, lo ** e if lo != -_INF else _INF)
    top = max(-lo, hi)
    return _bound(Fraction(0), top ** e if top != _INF else _INF)


def poly_range(p: Poly, box: Mapping[str, Bound]) -> Bound:
    """An interval containing p(x) for every x in the box (variables not in it are unbounded)."""
    total: Bound = (Fraction(0), Fraction(0))
    for mono, c in p:
        term: Bound = (Fraction(c), Fraction(c))
        for v, e in mono:
            term = _times(term, _power(box.get(v, (None, None)), e))
        total = _plus(total, term)
    return total


def _round_up(x: Fraction) -> Fraction:
    return Fraction(-((-x.numerator << BITS) // x.denominator), 1 << BITS)


def _round_down(x: Fraction) -> Fraction:
    return Fraction((x.numerator << BITS) // x.denominator, 1 << BITS)


def _sqrt_up(x: Fraction) -> Fraction:
    """A rational >= sqrt(x) (x >= 0), within 2^-BITS of it."""
    num = x.numerator << (2 * BITS)
    r = isqrt(num // x.denominator) + 1
    return Fraction(r, 1 << BITS)


def _revise(p: Poly, v: str, box: Mapping[str, Bound]) -> Bound:
    """Bounds on v implied by p <= 0 and the box (each side None where none follows)."""
    coefficients = p.coefficients(v)
    degree = max(coefficients)
    if degree == 1:
        # a1 x + a0 <= 0 with a1 in [l1, h1], a0 in [l0, h0]
        (l1, h1), (l0, _) = _ends(poly_range(coefficients[1], box)), _ends(poly_range(coefficients.get(0, Poly()), box))
        if l0 == -_INF:
            return (None, None)
        if l1 > 0:  # x <= -a0 / a1, whose sup is -l0 / l1 when -l0 >= 0, else -l0 / h1 (0 when h1 is infinite)
            return (None, Fraction(-l0 / l1 if -l0 >= 0 else (-l0 / h1 if h1 != _INF else 0)))
        if h1 < 0:  # x >= a0 / |a1|, |a1| in [-h1, -l1]: inf l0 / -l1 when l0 >= 0 (0 when l1 is
            # infinite), else l0 / -h1
            return (Fraction(l0 / -l1 if l0 >= 0 and l1 != -_INF else (0 if l0 >= 0 else l0 / -h1)), None)
        return (None, None)
    if degree == 2:
        # a2 x^2 + a1 x + a0 <= 0 with a2 >= l2 > 0: for x >= 0 it implies l2 x^2 + l1 x + l0 <= 0, for
        # x <= 0 it implies l2 x^2 + h1 x + l0 <= 0; each side's x lie between those quadratics' roots
        l2 = _ends(poly_range(coefficients[2], box))[0]
        l1, h1 = _ends(poly_range(coefficients.get(1, Poly()), box))
        l0 = _ends(poly_range(coefficients.get(0, Poly()), box))[0]
        if not l2 > 0 or l0 == -_INF:
            return (None, None)
        positive = _roots_hull(Fraction(l2), l1, Fraction(l0))  # of x >= 0 (None: no x >= 0)
        negative = _roots_hull(Fraction(l2), h1, Fraction(l0))
        if positive is not None and positive[1] is not None and positive[1] < 0:
            positive = None
        if negative is not None and negative[0] is not None and negative[0] > 0:
            negative = None
        if positive is None and negative is None:  # nothing satisfies it on this box: the caller keeps it
            return (None, None)
        # the hull of the two sides: without a feasible x >= 0 every x is below 0, and without an x <= 0
        # every x is above 0
        if positive is not None:
            hi = positive[1]
        else:
            assert negative is not None
            hi = Fraction(0) if negative[1] is None else min(Fraction(0), negative[1])
        if negative is not None:
            lo = negative[0]
        else:
            assert positive is not None
            lo = Fraction(0) if positive[0] is None else max(Fraction(0), positive[0])
        return (lo, hi)
    return (None, None)


def _roots_hull(a: Fraction, b: Fraction | float, c: Fraction) -> Bound | None:
    """Rational bounds on the x with a x^2 + b x + c <= 0 (a > 0): its roots, rounded outward (None when
    no x satisfies it; an infinite b leaves the side it opens unbounded)."""
    if b == _INF or b == -_INF:
        return (None, None)
    b = Fraction(b)
    disc = b * b - 4 * a * c
    if disc < 0:
        return None
    root = _sqrt_up(disc)
    return ((-b - root) / (2 * a), (-b + root) / (2 * a))


def _upper_forms(rels: Sequence[Rel]) -> list[Poly]:
    """The relations as p <= 0 (an equation twice, a strict one as its closure; != dropped)."""
    out: list[Poly] = []
    for r in rels:
        if r.op in ("<", "<="):
            out.append(r.poly)
        elif r.op in (">", ">="):
            out.append(-r.poly)
        elif r.op == "=":
            out += [r.poly, -r.poly]
    return out


def implied_bounds(rels: Sequence[Rel]) -> dict[str, Bound]:
    """The box the conjunction of ``rels`` implies: its linear relations' tightest (exact LP), narrowed by all."""
    from .preprocess import linear_bounding_box

    return propagate_bounds(rels, linear_bounding_box([r for r in rels if r.poly.degree() <= 1]))


def propagate_bounds(rels: Sequence[Rel], box: Mapping[str, Bound] | None = None) -> dict[str, Bound]:
    """A box implied by the conjunction of ``rels``, narrowing ``box`` (bounds already implied by them)."""
    return dict(_propagated(tuple(rels), tuple(sorted((box or {}).items()))))


# asked for by every order candidate's projection and by the decomposition, with the same relations
@lru_cache(maxsize=512)
def _propagated(rels: tuple[Rel, ...], box: tuple[tuple[str, Bound], ...]) -> tuple[tuple[str, Bound], ...]:
    out: dict[str, Bound] = dict(box)
    forms = [p for p in _upper_forms(rels) if not p.is_constant()]
    for _ in range(ROUNDS):
        narrowed = False  # by more than a GAIN-th of the width (a pass that only creeps ends the loop)
        for p in forms:
            for v in sorted(p.variables()):
                lo, hi = _revise(p, v, out)
                old_lo, old_hi = out.get(v, (None, None))
                new_lo = old_lo if lo is None else _round_down(lo)
                new_hi = old_hi if hi is None else _round_up(hi)
                width = None if old_lo is None or old_hi is None else old_hi - old_lo
                if new_lo is not None and (old_lo is None or new_lo > old_lo):
                    narrowed = narrowed or width is None or old_lo is None or new_lo - old_lo > width / GAIN
                    old_lo = new_lo
                if new_hi is not None and (old_hi is None or new_hi < old_hi):
                    narrowed = narrowed or width is None or old_hi is None or old_hi - new_hi > width / GAIN
                    old_hi = new_hi
                out[v] = (old_lo, old_hi)
        if not narrowed:
            break
    return tuple((v, b) for v, b in sorted(out.items()) if b != (None, None))

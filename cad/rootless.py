"""Top-level quadratic factors without a real root over a sample, read off the signs its path already
knows: a x^2 + b x + c with b^2 - 4ac < 0 has the sign of a on the whole line (a != 0 there). And,
between constant bounds lo <= x <= hi of a top-level conjunction, the sign a linear or quadratic factor
keeps there: f(lo) and f(hi) of one sign s, and f linear, or convex (a > 0) with s < 0, or concave
(a < 0) with s > 0 (a convex function stays below the larger of its values at the ends).

When every factor of a quadratic's discriminant and leading coefficient is a projection factor of a
lower level, their signs at a cell's sample are in the cell's path, so the quadratic's sign over
the stack costs a product of known signs instead of a root isolation; so do f(lo) and f(hi). Partial
CAD evaluation (cad.evaluation) uses the signs to decide a quantified leaf stack whose truth they
already fix (the signs between the bounds only when they make the matrix false: outside the bounds a
bound is false, so then the matrix is false on the whole line); in the other quantified leaf stacks
the lifting isolates no roots of the rootless quadratics.

Deciding a stack without building it also skips the lifting's checks of the projection's hypotheses
over it (McCallum's: no top-level factor vanishes identically or drops degree; the equational
constraint's: it is not nullified). So the signs are given only where every top-level factor has a
leading coefficient known to be nonzero at the sample: then none is nullified and none drops
degree, and the checks would have passed.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from fractions import Fraction
from typing import Protocol

from flint import fmpq_mpoly

from .flintbridge import coefficients_in, discriminant, signed_factorization, substitute_rationals, to_fmpq
from .projection import ProjectionSet

__all__ = ["RootlessFactors"]

# a polynomial as its constant sign times projection factors: (sign, ((level, id, exponent), ...))
Product = tuple[int, tuple[tuple[int, int, int], ...]]


class _Signed(Protocol):
    signs: list[int]


def _as_product(p: fmpq_mpoly, pset: ProjectionSet, below: int) -> Product | None:
    """p as a product of projection factors of levels below ``below``; None when one is not one."""
    if p.is_zero():
        return None
    sgn, facs = signed_factorization(p)
    items = []
    for g, e in facs:
        at = pset.index.get(str(g))
        if at is None or at[0] >= below:
            return None
        items.append((at[0], at[1], e))
    return sgn, tuple(items)


def _sign(prod: Product, path: Sequence[_Signed]) -> int:
    """The sign of the product at the sample of ``path`` (path[l - 1] is the cell of level l)."""
    s, items = prod
    for lvl, fid, e in items:
        v = path[lvl - 1].signs[fid]
        if v == 0:
            return 0
        if v < 0 and e % 2:
            s = -s
    return s


class RootlessFactors:
    """The top level's quadratic factors whose discriminant and leading coefficient the levels below
    decide, the linear and quadratic ones whose values at the constant ``bounds`` (lo, hi) of the top
    level's variable they decide, and the leading coefficients that show every top-level factor keeps
    its degree (``check`` runs before each factor's discriminant and factorisations: the time budget)."""

    def __init__(self, pset: ProjectionSet, bounds: tuple[Fraction | None, Fraction | None] | None = None,
                 check: Callable[[], None] | None = None):
        n = pset.n
        self.leads: list[Product] = []
        self.rules: list[tuple[int, Product, Product]] = []  # (factor id, discriminant, leading coefficient)
        # (factor id, f(lo), f(hi), x_n^2's coefficient or None for a linear factor)
        self.ends: list[tuple[int, Product, Product, Product | None]] = []
        lo, hi = bounds if bounds is not None else (None, None)
        for fac in pset.levels[n]:
            if check is not None:
                check()
            by_power = coefficients_in(fac.poly, n - 1)
            degree = max(by_power)
            lead = _as_product(by_power[degree], pset, n)
            if lead is None:  # a factor whose degree the signs below cannot vouch for: no stack is decided
                self.leads, self.rules, self.ends = [], [], []
                return
            self.leads.append(lead)
            if degree == 2:
                disc = _as_product(discriminant(fac.poly, n - 1), pset, n)
                if disc is not None:
                    self.rules.append((fac.id, disc, lead))
            if lo is not None and hi is not None and degree <= 2:
                at_lo = _as_product(substitute_rationals(fac.poly, {n - 1: to_fmpq(lo)}), pset, n)
                at_hi = _as_product(substitute_rationals(fac.poly, {n - 1: to_fmpq(hi)}), pset, n)
                if at_lo is not None and at_hi is not None:
                    self.ends.append((fac.id, at_lo, at_hi, lead if degree == 2 else None))

    def signs(self, path: Sequence[_Signed]) -> tuple[dict[int, int], dict[int, int]]:
        """({factor id: sign on the whole line} of the top-level quadratics without a real root over the
        sample of ``path`` (a cell of level n - 1 and its ancestors), the same with the signs that hold
        between the bounds added); both empty when a top-level factor's leading coefficient vanishes there."""
        if not (self.rules or self.ends) or any(_sign(lead, path) == 0 for lead in self.leads):
            return {}, {}
        whole = {}
        for fid, disc, lead in self.rules:
            if _sign(disc, path) < 0:
                whole[fid] = _sign(lead, path)
        between = dict(whole)
        for fid, at_lo, at_hi, square in self.ends:
            if fid in between:
                continue
            s = _sign(at_lo, path)
            if s != 0 and _sign(at_hi, path) == s and (square is None or _sign(square, path) == -s):
                between[fid] = s
        return whole, between

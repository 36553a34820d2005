"""Certified affine cuts of a box: second-order inner and outer parts of a semi-algebraic set.

On a box with local coordinates ``s`` in ``[0, 1]^n`` a polynomial with Bernstein coefficients
``b_I`` (degrees ``m_a``) lies between two parallel affine functions: for any slopes ``g``,
``p(s) - g.s`` has the Bernstein coefficients ``b_I - sum_a g_a I_a / m_a`` (the affine part's
coefficients are its values at the control points ``I / m``), so

    g.s + min_I (b_I - sum_a g_a I_a / m_a) <= p(s) <= g.s + max_I (b_I - sum_a g_a I_a / m_a).

With the mean end-to-end slope of the control net as ``g`` the gap between the two planes shrinks
as the square of the box's width (the remainder is the nonlinear part), where the range of the
coefficients themselves shrinks only linearly: an undecided box that a smooth boundary crosses is
cut by one plane into a part proven inside and a part that may be outside, and a second plane
bounds the part that can be inside.  An affine polynomial's planes coincide (exact).

Volumes are exact: the fraction of the unit cube where ``w.u <= T`` (``w > 0``) is
``sum_S (-1)^|S| (T - w_S)_+^k / (k! prod w)`` over the subsets ``S`` of the axes (the
inclusion-exclusion formula for the distribution of a sum of uniform variables), and a conjunction's
part is bounded below by Bonferroni's inequality ``1 - sum (1 - f_i)``.  Everything is integer
arithmetic on the scaled coefficients; nothing here is a float.
"""

from __future__ import annotations

from fractions import Fraction
from functools import lru_cache
from math import factorial, lcm
from typing import Sequence

__all__ = ["Halfspace", "affine_enclosure", "halfspace_fraction", "halfspace_units", "MAX_CUT_AXES"]

# 2^k terms per volume: beyond this many axes a cut is not worth its cost (and is not made): about
# 17 us a halfspace at 6 axes, 0.12 ms at 9, 1.2 ms at 12 (20,000 boxes would take a minute there)
MAX_CUT_AXES = 8

# (g, c, strict): the set g.s + c > 0 (strict) or >= 0 of the unit cube, g and c integers
Halfspace = tuple[tuple[int, ...], int, bool]


@lru_cache(maxsize=4096)
def _slab_indices(outer: int, m: int, inner: int, i: int) -> tuple[slice, ...]:
    """Slices covering the entries with index ``i`` along an axis of layout (outer, m, inner)."""
    blk = m * inner
    if outer <= inner:
        return tuple(slice(o * blk + i * inner, o * blk + (i + 1) * inner) for o in range(outer))
    return tuple(slice(i * inner + r, None, blk) for r in range(inner))


def affine_enclosure(coefficients: Sequence[int], layouts: Sequence[tuple[int, tuple[int, int, int]]], n: int
                     ) -> tuple[tuple[int, ...], int, int, int]:
    """(g, lo, hi, q) with ``g.s + lo <= q * p(s) <= g.s + hi`` on the unit cube, ``q > 0``.

    ``coefficients`` are a polynomial's Bernstein coefficients on the box (row-major, up to a
    positive factor) and ``layouts`` the (axis, (outer, m, inner)) of each of its axes of positive
    degree, outermost first (row-major order); ``g`` has ``n`` entries, zero on the other axes.
    """
    if any(x[1][0] >= y[1][0] for x, y in zip(layouts, layouts[1:])):
        raise ValueError("the layouts must be in row-major order, outermost axis first")
    size = len(coefficients)
    rises = []  # per axis: the sum over its lines of (last coefficient - first)
    denominators = []
    for _a, (outer, m, inner) in layouts:
        denominators.append(size // m * (m - 1))
        first = sum(sum(coefficients[sl]) for sl in _slab_indices(outer, m, inner, 0))
        last = sum(sum(coefficients[sl]) for sl in _slab_indices(outer, m, inner, m - 1))
        rises.append(last - first)
    q = lcm(*denominators) if denominators else 1
    g = [0] * n
    # the mean slope's control-point values sum_a h_a i_a, row-major: each axis nests inside the ones
    # before it (axes of degree 0 have one index and do not change the positions)
    offsets = [0]
    for (a, (_outer, m, _inner)), rise, den in zip(layouts, rises, denominators, strict=True):
        h = q * rise // den  # exact: den divides q
        g[a] = h * (m - 1)
        steps = [h * i for i in range(m)]
        offsets = [o + step for o in offsets for step in steps]
    residues = [q * b - o for b, o in zip(coefficients, offsets, strict=True)]
    return tuple(g), min(residues), max(residues), q


def _fraction_parts(g: Sequence[int], c: int, strict: bool) -> tuple[int, int]:
    """(num, den): the volume of ``{s in [0, 1]^n : g.s + c > 0}`` (strict) or ``>= 0`` is num / den."""
    # g.s + c >= 0  <=>  sum_a (-g_a) s_a <= c; an axis with -g_a < 0 flips (s_a -> 1 - u_a)
    t = c
    w = []
    for x in g:
        if x < 0:
            w.append(-x)
        elif x > 0:
            t += x
            w.append(x)
    if not w:
        return (1 if (c > 0 or (c == 0 and not strict)) else 0), 1
    if t <= 0:
        return 0, 1  # empty, or one corner
    if t >= sum(w):
        return 1, 1
    k = len(w)
    # inclusion-exclusion over the subsets whose weight stays below t (a superset's only grows)
    sums: list[tuple[int, int]] = [(0, 1)]
    for x in w:
        sums += [(s + x, -sign) for s, sign in sums if s + x < t]
    den = factorial(k)
    for x in w:
        den *= x
    return sum(sign * (t - s) ** k for s, sign in sums), den


def halfspace_fraction(g: Sequence[int], c: int, strict: bool = False) -> Fraction:
    """The volume of ``{s in [0, 1]^n : g.s + c > 0}`` (strict) or ``>= 0``."""
    return Fraction(*_fraction_parts(g, c, strict))


def halfspace_units(g: Sequence[int], c: int, strict: bool, bits: int, down: bool) -> int:
    """That volume in units of 2^-bits, rounded down (a lower bound) or up (an upper bound)."""
    num, den = _fraction_parts(g, c, strict)
    return (num << bits) // den if down else -((-num << bits) // den)

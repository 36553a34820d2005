"""Sturm sequences over Q (cad.sturm): root counts and isolation, against arb and the engine's own isolation."""

from __future__ import annotations

import doctest
import math
from fractions import Fraction

import pytest
from flint import arb, fmpq_poly, fmpz_poly
from hypothesis import given, settings
from hypothesis import strategies as st

import cad.sturm
from cad.algebraic import RealAlgebraic, compare, real_roots
from cad.errors import InvalidInputError
from cad.flintbridge import univariate_factors
from cad.sturm import count_roots, isolate_roots, root_in, sign_variations, sturm_sequence

fast = settings(max_examples=60, deadline=None)
coefficients = st.lists(st.integers(-9, 9), min_size=2, max_size=8).filter(lambda c: c[-1] != 0)


def exact(x: arb) -> Fraction:
    m, e = x.man_exp()
    return Fraction(int(m)) * Fraction(2) ** int(e)


def ball_count(p: fmpq_poly, lo: Fraction, hi: Fraction) -> int | None:
    """Distinct real roots in (lo, hi] from arb's certified complex roots, or None if a ball straddles an end."""
    n = 0
    for z, _ in p.complex_roots():
        if not z.imag.is_zero():
            continue
        a, b = exact(z.real.lower()), exact(z.real.upper())
        if a <= lo <= b or a <= hi <= b:
            return None
        n += lo < a and b <= hi
    return n


def test_square_root_of_two() -> None:
    p = fmpq_poly([-2, 0, 1])
    assert sturm_sequence(p) == [p, fmpq_poly([0, 2]), fmpq_poly([2])]
    assert sign_variations(sturm_sequence(p), None) == 2 and sign_variations(sturm_sequence(p), 0) == 1
    assert count_roots(p, 0, 2) == 1 and count_roots(p, -2, 2) == 2 and count_roots(p, 2, 3) == 0
    neg, pos = isolate_roots(p, Fraction(-2), Fraction(2))
    assert (neg.index, pos.index) == (1, 2) and neg.coeffs == pos.coeffs == (-2, 0, 1)
    assert neg < 0 < pos and pos.lo ** 2 < 2 < pos.hi ** 2


@fast
@given(coefficients, st.integers(-20, 20), st.integers(1, 30))
def test_count_roots_agrees_with_arb(coeffs: list[int], a: int, width: int) -> None:
    p = fmpq_poly(coeffs)
    lo, hi = Fraction(a, 4), Fraction(a + width, 4)
    expected = ball_count(p, lo, hi)
    if expected is not None:
        assert count_roots(p, lo, hi) == expected


@fast
@given(coefficients)
def test_isolated_roots_are_the_engines_numbers(coeffs: list[int]) -> None:
    # the two isolations (Sturm bisection of an interval, arb's balls) give the same numbers: same
    # key, equal, each interval holding one root
    bound = Fraction(1 + sum(abs(c) for c in coeffs))  # Cauchy: every real root lies in (-bound, bound)
    for h in univariate_factors(fmpq_poly(coeffs)):
        if h.degree() < 2:
            continue
        mine = isolate_roots(h, -bound, bound)
        theirs = real_roots(h)
        assert len(mine) == len(theirs)
        for r, s in zip(mine, theirs, strict=True):
            assert isinstance(s, RealAlgebraic)
            assert r.key() == s.key() and r == s and hash(r) == hash(s) and compare(r, s) == 0
            assert count_roots(fmpq_poly(h), r.lo, r.hi) == 1
        assert all(x < y for x, y in zip(mine, mine[1:], strict=False))


def test_roots_in_part_of_the_line() -> None:
    h = fmpz_poly([-1, 0, 0, 0, 0, 1, 0, 0, 1])  # x^8 + x^5 - 1: two real roots
    all_roots = isolate_roots(h, Fraction(-3), Fraction(3))
    right = isolate_roots(h, Fraction(0), Fraction(3))
    assert [r.index for r in all_roots] == [1, 2] and [r.index for r in right] == [2]
    assert right[0] == all_roots[1] and all_roots[0] < 0


def test_root_in_checks_its_interval() -> None:
    p = fmpq_poly([-3, 0, 1])
    a = root_in(p, 1, 2)
    assert a == root_in(p, Fraction(3, 2), 3) and a.index == 2
    assert root_in(p * 5, -2, -1).key() == ((-3, 0, 1), 1)  # a multiple: the same primitive polynomial
    for lo, hi in ((2, 3), (-2, 2), (2, 1)):
        with pytest.raises(InvalidInputError):
            root_in(p, lo, hi)
    with pytest.raises(InvalidInputError):
        root_in(fmpq_poly([-1, 1]), 0, 2)  # a rational root is a Fraction, not a RealAlgebraic
    with pytest.raises(InvalidInputError):
        count_roots(fmpq_poly([0]), 0, 1)


def test_exact_order_with_rationals_and_no_floats() -> None:
    r = root_in(fmpq_poly([-2, 0, 1]), 1, 2)
    assert Fraction(7, 5) < r < Fraction(3, 2) and 1 < r <= 2 and r >= 1 and r > 1
    assert r != Fraction(3, 2) and r != 1 and not (r == 1)
    with pytest.raises(TypeError):
        _ = r < 1.5  # a float never decides an order
    before = (r.lo, r.hi)
    assert abs(r.approx() - 2 ** 0.5) < 1e-15
    assert (r.lo, r.hi) == before  # approx leaves the interval alone
    tiny = root_in(fmpq_poly([-2, 0, 10 ** 40]), 0, 1)  # sqrt(2) * 1e-20
    assert abs(tiny.approx() / (2 ** 0.5 * 1e-20) - 1) < 1e-15


@fast
@given(coefficients, st.integers(0, 40))
def test_approx_is_the_nearest_float_whatever_the_interval(coeffs: list[int], halvings: int) -> None:
    bound = Fraction(1 + sum(abs(c) for c in coeffs))
    for h in univariate_factors(fmpq_poly(coeffs)):
        if h.degree() < 2:
            continue
        for r in isolate_roots(h, -bound, bound):
            a = r.approx()
            r.refine(halvings)
            assert r.approx() == a
            r.refine_to(abs(r.lo) / 2 ** 70 if r.lo else Fraction(1, 2 ** 70))
            # the nearest float: the number lies within half an ulp of a on either side
            below, above = math.nextafter(a, -math.inf), math.nextafter(a, math.inf)
            mid_lo, mid_hi = (Fraction(below) + Fraction(a)) / 2, (Fraction(a) + Fraction(above)) / 2
            assert mid_lo <= r.hi and r.lo <= mid_hi


def test_doctests() -> None:
    assert doctest.testmod(cad.sturm).failed == 0

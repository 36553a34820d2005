"""Exact real roots and algebraic numbers, checked against arb's certified root finder and exact identities."""

from __future__ import annotations

import doctest
from fractions import Fraction

import flint
import pytest
from flint import fmpq_poly
from hypothesis import given, settings
from hypothesis import strategies as st

import bezier.realroots
from bezier import InvalidCurveError, real_roots, value_at
from bezier.realroots import number_dict, polynomial_enclosure, to_fmpq_poly
from cad.algebraic import RealAlgebraic, compare
from cad.formula import parse_polynomial
from cad.sturm import root_in

fast = settings(max_examples=40, deadline=None)


def exact(b: flint.arb) -> tuple[Fraction, Fraction]:
    def q(x: flint.arb) -> Fraction:
        m, e = x.man_exp()
        return Fraction(int(m)) * Fraction(2) ** int(e)
    return q(b.lower()), q(b.upper())


def arb_real_roots(p: fmpq_poly, lo: Fraction, hi: Fraction) -> list[tuple[flint.arb, int]]:
    """Real roots in [lo, hi] from arb's certified complex root finder (independent of Sturm sequences)."""
    out = []
    for z, m in p.complex_roots():
        if not z.imag.is_zero():
            continue
        a, b = exact(z.real)
        if b < lo or a > hi:
            continue
        # the test polynomials keep their roots away from the interval ends
        assert lo < a and b < hi
        out.append((z.real, int(m)))
    return sorted(out, key=lambda r: float(r[0].mid()))


def test_square_root_of_two():
    roots = real_roots(fmpq_poly([-2, 0, 1]), -2, 2)
    assert [m for _, m in roots] == [1, 1]
    neg, pos = (r for r, _ in roots)
    assert isinstance(neg, RealAlgebraic) and isinstance(pos, RealAlgebraic)
    assert neg < 0 < pos and neg < pos
    d = number_dict(pos)
    assert d["poly"] == "t^2 - 2" and pos.index == 2 and neg.index == 1
    assert abs(pos.approx() - 2 ** 0.5) < 1e-15 and d["approx"] == pos.approx()
    lo, hi = (Fraction(x) for x in d["interval"])
    assert lo * lo < 2 < hi * hi and hi - lo <= Fraction(2, 2 ** 30)


def test_printed_intervals_are_bisections_of_the_given_interval():
    # the answer of POST /v1/trajectories/check shows these intervals: they must not depend on how
    # the number was isolated elsewhere, only on the interval searched and the printing width
    (r, _), = real_roots(fmpq_poly([-2, 0, 1]), 0, 2)
    assert number_dict(r)["interval"] == ["189812531/134217728", "759250125/536870912"]
    assert number_dict(r, "x")["poly"] == "x^2 - 2"


@fast
@given(st.lists(st.integers(-6, 6), min_size=2, max_size=7).filter(lambda c: c[-1] != 0),
       st.lists(st.integers(-3, 3), min_size=0, max_size=2))
def test_real_roots_agree_with_arb(coeffs, rational_roots):
    # force some rational and some repeated roots; end points that are roots are skipped
    p = fmpq_poly(coeffs)
    for r in rational_roots:
        p = p * fmpq_poly([-r, 1]) ** 2
    lo, hi = Fraction(-9, 2), Fraction(7, 2)
    if any(p(flint.fmpq(x.numerator, x.denominator)) == 0 for x in (lo, hi)):
        return
    old = flint.ctx.prec
    flint.ctx.prec = 200
    try:
        theirs = arb_real_roots(p, lo, hi)
    finally:
        flint.ctx.prec = old
    mine = real_roots(p, lo, hi)
    assert [m for _, m in mine] == [m for _, m in theirs]
    for (r, _), (ball, _) in zip(mine, theirs, strict=True):
        a, b = exact(ball)
        if isinstance(r, Fraction):
            assert a <= r <= b
            assert abs(float(r) - float(ball.mid())) < 1e-12
        else:
            assert not (r.hi < a or r.lo > b)  # the isolating interval meets the certified ball
            assert abs(r.approx() - float(ball.mid())) < 1e-12
    assert all(compare(x, y) < 0 for (x, _), (y, _) in zip(mine, mine[1:], strict=False))


def test_equal_numbers_from_different_intervals_compare_equal():
    p = fmpq_poly([-3, 0, 1])
    a = root_in(p, 1, 2)
    b = root_in(p, Fraction(3, 2), 3)
    assert a == b and not a < b and a <= b and a >= b and compare(a, b) == 0
    c = root_in(p, -2, -1)
    assert c < a and c != a
    assert Fraction(7, 4) > a
    assert a > Fraction(17, 10)


def test_value_at_an_irrational_root():
    root = root_in(fmpq_poly([-2, 0, 1]), 1, 2)
    v = value_at(fmpq_poly([0, 1, 1]), root)  # t^2 + t at sqrt(2) = 2 + sqrt(2)
    d = number_dict(v, "v")
    assert d["poly"] == "v^2 - 4*v + 2" and d["index"] == 2
    assert abs(d["approx"] - (2 + 2 ** 0.5)) < 1e-14
    q = value_at(fmpq_poly([1, 0, 1]), root, fmpq_poly([0, 1]))  # (t^2 + 1)/t = 3/sqrt(2)
    assert number_dict(q, "v")["poly"] == "2*v^2 - 9"
    # t^2 at sqrt(2) is rational
    assert value_at(fmpq_poly([0, 0, 1]), root) == Fraction(2)
    assert number_dict(value_at(fmpq_poly([0, 0, 1]), root)) == {"exact": "2", "approx": 2.0}
    assert value_at(fmpq_poly([1, 1]), Fraction(1, 2), fmpq_poly([0, 2])) == Fraction(3, 2)
    with pytest.raises(ZeroDivisionError):
        value_at(fmpq_poly([1]), root, fmpq_poly([-2, 0, 1]))


def test_enclosure_and_conversions():
    p = fmpq_poly([0, 0, 1])
    assert polynomial_enclosure(p, -1, 2) == (-2, 4)  # Bernstein coefficients bound t^2 on [-1, 2]
    assert to_fmpq_poly(parse_polynomial("t^2 - 1/2")) == to_fmpq_poly([Fraction(-1, 2), 0, 1])
    assert bezier.realroots.poly_text(to_fmpq_poly([Fraction(-1, 2), 0, Fraction(3, 2)]), "s") == "3*s^2 - 1"


def test_zero_polynomial_and_bad_intervals_are_refused():
    with pytest.raises(InvalidCurveError):
        real_roots([0], 0, 1)
    with pytest.raises(InvalidCurveError):
        real_roots([1, 1], 1, 0)


def test_doctests():
    assert doctest.testmod(bezier.realroots).failed == 0

"""Exact signs in a number field Q(theta), against exact rational arithmetic on theta's definition."""

from __future__ import annotations

from fractions import Fraction

import pytest
from flint import fmpq, fmpq_poly, fmpz_poly
from hypothesis import given, settings
from hypothesis import strategies as st

from cad.algebraic import NumberField, real_roots


def _theta_above(r: Fraction) -> bool:
    """theta = -7 + sqrt(80), the larger root of x^2 + 14*x - 31, exceeds r (exact, no field arithmetic)."""
    return r + 7 < 0 or (r + 7) ** 2 < 80


@pytest.mark.parametrize("bits", [100, 2500])
def test_sign_of_an_element_with_huge_cancelling_coefficients(bits: int):
    # regression: a*theta - b with a = 2^(2 bits) and b = round(a*theta) is at most 1/2 in size, so its
    # sign needs theta to about 2 bits binary digits; a fixed cap of 3264 bits of precision raised
    # CannotDecideError on such elements (found by the random bounds of test_gauss)
    theta = real_roots(fmpz_poly([-31, 14, 1]))[1]
    K = NumberField(theta)
    probe = real_roots(fmpz_poly([-31, 14, 1]))[1]
    probe.refine(2 * bits + 8)
    scale = Fraction(2) ** bits
    for end in (probe.lo, probe.hi):
        b = Fraction(round(end * scale * scale), 1)  # theta * 2^(2 bits), rounded: b / 2^(2 bits) is near theta
        a = scale * scale
        element = fmpq_poly([fmpq(-b.numerator, 1), fmpq(int(a), 1)])  # a*theta - b
        want = 1 if _theta_above(b / a) else -1
        assert K.sign(element) == want


def test_sign_reduces_modulo_the_minimal_polynomial():
    theta = real_roots(fmpz_poly([-31, 14, 1]))[1]
    K = NumberField(theta)
    m = fmpq_poly([-31, 14, 1])
    assert K.sign(m) == 0  # theta^2 + 14*theta - 31 is zero
    assert K.sign(m * fmpq_poly([5, 1]) + fmpq_poly([0, 1])) == 1  # theta > 0
    assert K.sign(m - 1) == -1


@settings(max_examples=60, deadline=None)
@given(st.lists(st.lists(st.integers(-6, 6), min_size=2, max_size=5), min_size=1, max_size=4),
       st.lists(st.fractions(min_value=-4, max_value=4, max_denominator=8), max_size=4))
def test_sort_exactly_is_the_exact_order(polys, rationals):
    """Two ways: the order of the isolating intervals (certified when they separate) and exact comparison,
    on the real roots of random integer polynomials (close and shared roots included) and rationals."""
    from functools import cmp_to_key

    from cad.algebraic import compare, sort_exactly

    values: list = list(rationals)
    for c in polys:
        p = fmpz_poly(c)
        if p.degree() < 1:
            continue
        for h, _ in p.factor()[1]:
            if h.degree() >= 1:
                values.extend(real_roots(h))
    mine = list(values)
    sort_exactly(mine)
    exact = sorted(values, key=cmp_to_key(compare))
    assert all(compare(a, b) == 0 for a, b in zip(mine, exact, strict=True))

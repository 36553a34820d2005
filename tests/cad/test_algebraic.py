"""Exact signs in a number field Q(theta), against exact rational arithmetic on theta's definition."""

from __future__ import annotations

from fractions import Fraction

import pytest
from flint import fmpq, fmpq_poly, fmpz_poly
from hypothesis import given, settings
from hypothesis import strategies as st

from cad.algebraic import NumberField, real_roots
from tests.cad.oracle import random_number_field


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
    # items sorted by the number a key gives them: the same order, labels kept with their numbers
    items = [(v, i) for i, v in enumerate(values)]
    sort_exactly(items, key=lambda item: item[0])
    assert all(compare(a, b) == 0 for (a, _), b in zip(items, exact, strict=True))
    assert sorted(i for _, i in items) == list(range(len(values))) and all(values[i] is v for v, i in items)


def _random_element(rng, K: NumberField) -> fmpq_poly:
    return fmpq_poly([fmpq(rng.randint(-4, 4), rng.choice([1, 1, 2, 3])) for _ in range(K.degree)])


def _kpoly_times(K: NumberField, a: list, b: list) -> list:
    out = [fmpq_poly(0) for _ in range(len(a) + len(b) - 1)]
    for i, x in enumerate(a):
        for j, y in enumerate(b):
            out[i + j] = K.reduce(out[i + j] + K.mul(x, y))
    return out


@pytest.mark.parametrize("seed", range(30))
def test_squarefree_decomposition_two_ways(seed):
    """Two ways: Yun's factors rebuild the polynomial (lc(a) * prod s_i^i = a), are monic, square-free
    and pairwise coprime, and their real roots counted by Sturm's theorem are the polynomial's distinct
    ones; on products of linear and quadratic factors over Q(theta) raised to powers 1 to 3, shared
    factors and rational roots included."""
    import random

    from cad.algebraic import (
        kpoly_derivative,
        kpoly_gcd,
        kpoly_real_root_count,
        kpoly_squarefree_decomposition,
        kpoly_trim,
    )

    rng = random.Random(seed)
    K = random_number_field(rng)
    pool = []
    for _ in range(3):
        if rng.random() < 0.5:  # x - c, c rational in a share of the cases
            c = fmpq_poly([fmpq(rng.randint(-3, 3))]) if rng.random() < 0.3 else _random_element(rng, K)
            pool.append([K.reduce(-c), fmpq_poly([1])])
        else:
            pool.append([_random_element(rng, K), _random_element(rng, K), fmpq_poly([rng.choice([1, -2])])])
    a = [fmpq_poly([rng.choice([1, -3, fmpq(1, 2)])])]
    for f in pool:
        for _ in range(rng.randint(0, 3)):
            a = _kpoly_times(K, a, f)
    a = kpoly_trim(a)
    parts = kpoly_squarefree_decomposition(K, a)
    if len(a) <= 1:
        assert parts == []
        return
    rebuilt = [a[-1]]
    for s, i in parts:
        assert s[-1] == fmpq_poly([1]) and len(s) > 1
        assert len(kpoly_gcd(K, s, kpoly_derivative(K, s))) == 1
        for _ in range(i):
            rebuilt = _kpoly_times(K, rebuilt, s)
    assert kpoly_trim(rebuilt) == a
    for j, (s, _) in enumerate(parts):
        for t, _ in parts[j + 1:]:
            assert len(kpoly_gcd(K, s, t)) == 1
    assert sum(kpoly_real_root_count(K, s) for s, _ in parts) == kpoly_real_root_count(K, a)


@pytest.mark.parametrize("seed", range(12))
def test_extend_field_by_a_root_of_a_linear_relative_two_ways(seed):
    """Two ways: beta in K = Q(theta), the root of a linear relative polynomial, is expressed in K
    itself (used) and in the primitive element field of theta and beta's own polynomial; both
    representations lie in beta's interval, and the old coordinates keep their values."""
    import random

    from cad.algebraic import _identify_root, extend_field, kpoly_norm
    from cad.flintbridge import working_precision

    rng = random.Random(seed)
    K = random_number_field(rng)
    r = _random_element(rng, K)
    if r.degree() <= 0:
        r = r + fmpq_poly([0, 1])  # irrational: a rational coordinate is a Fraction, never extended
    q = Fraction(rng.randint(2, 9), rng.randint(1, 5)) * rng.choice([-1, 1])
    c = fmpq_poly([fmpq(q.numerator, q.denominator)])  # a leading coefficient other than 1
    relative = [K.reduce(-r * c), c]
    beta = _identify_root(kpoly_norm(K, relative), lambda: K.ball(r), K.theta)
    reps = [fmpq_poly([0, 1])]
    K1, reps1 = extend_field(K, reps, beta, relative)
    K2, reps2 = extend_field(K, reps, beta, None)
    assert K1 is K and reps1[0] == reps[0]
    for F, rs in ((K1, reps1), (K2, reps2)):
        with working_precision(200):
            F.theta.refine_to(Fraction(1, 2**150))
            beta.refine_to(Fraction(1, 2**150))
            K.theta.refine_to(Fraction(1, 2**150))
            assert F.ball(rs[1]).overlaps(beta.ball())
            assert F.ball(rs[0]).overlaps(K.theta.ball())


@settings(max_examples=40, deadline=None)
@given(st.lists(st.integers(-6, 6), min_size=3, max_size=5), st.integers(0, 200))
def test_refine_to_bits_two_ways(coeffs, bits):
    """Two ways: refining a real root's interval below 2^-bits (1 + |lo|) on integers (used) against
    the same width as a Fraction; each stops at the first interval that is narrow enough."""
    from cad.algebraic import RealAlgebraic

    h = fmpz_poly(coeffs)
    if h.degree() < 2:
        return
    for g, _ in h.factor()[1]:
        for r in real_roots(g):
            if not isinstance(r, RealAlgebraic):
                continue
            a = RealAlgebraic(r.coeffs, r.index, r.lo, r.hi)
            a.refine_to_bits(bits)
            b = RealAlgebraic(r.coeffs, r.index, r.lo, r.hi)
            while b.hi - b.lo > Fraction(1, 2**bits) * (1 + abs(b.lo)):
                b.refine(4)
            assert (a.lo, a.hi) == (b.lo, b.hi)


# a, b, c biased to square discriminants (double and rational roots), a common content and a < 0
_quadratic_coefficient = st.one_of(st.integers(-6, 6), st.integers(-10**30, 10**30))


@settings(max_examples=300, deadline=None)
@given(st.integers(-4, 4).filter(bool), st.integers(-6, 6), st.integers(-6, 6), st.integers(1, 12),
       _quadratic_coefficient, _quadratic_coefficient, _quadratic_coefficient.filter(bool), st.booleans())
def test_low_degree_real_roots_are_those_of_the_factorisation(p, q, r, content, c, b, a, product):
    """Two ways: the closed form of low_degree_real_roots against flint's factorisation and real_roots, on
    random quadratics and on content * (p x + q) (p x + r), whose roots are rational (double when q = r)."""
    from functools import cmp_to_key

    from cad.algebraic import compare, low_degree_real_roots

    if product:  # content * (p x + q) * (p x + r): a square discriminant, a double root when q == r
        c, b, a = content * q * r, content * p * (q + r), content * p * p
    mine = low_degree_real_roots([c, b, a])
    expected = []
    for h, e in fmpz_poly([c, b, a]).factor()[1]:
        if h.degree() >= 1:
            h = h if h.leading_coefficient() > 0 else -h
            expected += [(x, int(e)) for x in real_roots(h)]
    by_value = cmp_to_key(lambda u, v: compare(u[0], v[0]))
    for (x, e), (y, f) in zip(sorted(mine, key=by_value), sorted(expected, key=by_value), strict=True):
        assert e == f and compare(x, y) == 0
        # the same canonical number: an irrational root keeps the primitive polynomial with a > 0
        assert type(x) is type(y) and (isinstance(x, Fraction) or x.key() == y.key())


def test_sort_exactly_falls_back_to_exact_comparison_where_intervals_overlap():
    """Isolating intervals that do not separate (sqrt 2 and sqrt 3 both in [1, 2], rationals inside it):
    the order of the lower ends is not the order of the numbers, and the exact comparison decides."""
    from cad.algebraic import RealAlgebraic, sort_exactly

    values = [RealAlgebraic((-2, 0, 1), 2, Fraction(1), Fraction(2)), Fraction(5, 4), Fraction(3, 2),
              RealAlgebraic((-3, 0, 1), 2, Fraction(1), Fraction(2))]
    sort_exactly(values)
    assert [str(v) for v in values] == ["5/4", "root(x^2 - 2, 2)", "3/2", "root(x^2 - 3, 2)"]

"""Bézier operations against independent computations in the power basis, exactly."""

from __future__ import annotations

import doctest
from fractions import Fraction
from math import comb

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import bezier.curve
from bezier import (
    BezierCurve,
    BezierError,
    IncompatibleCurvesError,
    InvalidCurveError,
    NotNumericError,
    bernstein,
    de_casteljau,
    elevate_degree,
    end_condition_points,
    evaluate_on_curves,
    product_points,
)
from cad.formula import parse_polynomial
from cad.poly import Poly

fast = settings(max_examples=40, deadline=None)

rationals = st.fractions(min_value=-8, max_value=8, max_denominator=12)
horizons = st.sampled_from([Fraction(1), Fraction(2), Fraction(1, 3), Fraction(10), Fraction(7, 4)])
points = st.lists(rationals, min_size=1, max_size=7)
unit = st.fractions(min_value=0, max_value=1, max_denominator=50)


# ---------------------------------------------------------------------------- independent reference
def power_coefficients(cps: list[Fraction], T: Fraction) -> list[Fraction]:
    """Coefficients in t of sum_j c_j binom(N,j) (1 - t/T)^(N-j) (t/T)^j, expanded by the binomial theorem."""
    n = len(cps) - 1
    out = [Fraction(0)] * (n + 1)
    for j, c in enumerate(cps):
        for i in range(n - j + 1):
            # binom(N,j) tau^j binom(N-j,i) (-tau)^i
            out[j + i] += c * comb(n, j) * comb(n - j, i) * (-1) ** i / T ** (j + i)
    return out


def horner(coeffs: list[Fraction], t: Fraction) -> Fraction:
    v = Fraction(0)
    for c in reversed(coeffs):
        v = v * t + c
    return v


def poly_mul(a: list[Fraction], b: list[Fraction]) -> list[Fraction]:
    out = [Fraction(0)] * (len(a) + len(b) - 1)
    for i, x in enumerate(a):
        for j, y in enumerate(b):
            out[i + j] += x * y
    return out


def poly_diff(a: list[Fraction]) -> list[Fraction]:
    return [k * a[k] for k in range(1, len(a))] or [Fraction(0)]


def value(curve: BezierCurve, t: Fraction) -> Fraction:
    return curve.evaluate(t).constant_value()


def times(T: Fraction, u: Fraction) -> Fraction:
    return T * u


# ---------------------------------------------------------------------------- evaluation and bases
@fast
@given(points, horizons, unit)
def test_de_casteljau_matches_the_bernstein_sum_and_the_power_basis(cps, T, u):
    t = times(T, u)
    curve = BezierCurve(cps, T)
    explicit = sum((c * bernstein(j, len(cps) - 1, u) for j, c in enumerate(cps)), Fraction(0))
    assert value(curve, t) == explicit
    assert value(curve, t) == horner(power_coefficients(cps, T), t)
    assert curve(t) == curve.evaluate(t)


@fast
@given(points, horizons)
def test_to_monomial_is_the_power_expansion_and_from_monomial_inverts_it(cps, T):
    curve = BezierCurve(cps, T)
    assert [c.constant_value() for c in curve.to_monomial()] == power_coefficients(cps, T)
    back = BezierCurve.from_monomial(curve.to_monomial(), T, degree=curve.degree)
    assert back == curve


@fast
@given(st.lists(rationals, min_size=1, max_size=5), horizons, st.integers(0, 3))
def test_from_monomial_with_a_higher_degree_is_an_elevation(coeffs, T, extra):
    curve = BezierCurve.from_monomial(coeffs, T, degree=len(coeffs) - 1 + extra)
    assert curve.degree == len(coeffs) - 1 + extra
    for k in range(4):
        t = T * Fraction(k, 3)
        assert value(curve, t) == horner(coeffs, t)


def test_to_poly_in_the_time_variable():
    curve = BezierCurve([0, 1, 0], horizon=2)
    assert curve.to_poly() == parse_polynomial("t - t^2/2")


# ---------------------------------------------------------------------------- calculus
@fast
@given(points, horizons, st.integers(0, 8), unit)
def test_derivative_of_order_q_matches_the_power_basis(cps, T, q, u):
    curve = BezierCurve(cps, T)
    ref = power_coefficients(cps, T)
    for _ in range(q):
        ref = poly_diff(ref)
    d = curve.derivative(q)
    assert d.degree == max(len(cps) - 1 - q, 0)
    assert value(d, T * u) == horner(ref, T * u)


def test_derivative_control_points_follow_the_chapter_recursion():
    c = [Poly.var(f"c{j}") for j in range(5)]
    T = Fraction(3)
    first = BezierCurve(c, T).derivative().control_points
    assert list(first) == [Fraction(4) / T * (c[j + 1] - c[j]) for j in range(4)]
    second = BezierCurve(c, T).derivative(2).control_points
    assert list(second) == [Fraction(3) / T * (first[j + 1] - first[j]) for j in range(3)]


def test_quadrotor_second_derivative_polygon_is_the_chapters():
    a1, a2, a3 = (Poly.var(f"alpha{k}") for k in (1, 2, 3))
    x = BezierCurve([0, 0, 0, a1, a2, a3, 2, 2, 2], horizon=10)
    chapter = ["0", "14*alpha1/25", "(14*alpha2 - 28*alpha1)/25", "(14*alpha1 - 28*alpha2 + 14*alpha3)/25",
               "(14*alpha2 - 28*alpha3 + 28)/25", "(14*alpha3 - 28)/25", "0"]
    assert list(x.derivative(2).control_points) == [parse_polynomial(s) for s in chapter]


@fast
@given(points, horizons, rationals, unit)
def test_integral_is_an_antiderivative(cps, T, c0, u):
    curve = BezierCurve(cps, T)
    F = curve.integral(c0)
    assert F.degree == curve.degree + 1
    assert F.derivative() == curve
    ref = [Fraction(0)] + [a / (k + 1) for k, a in enumerate(power_coefficients(cps, T))]
    assert value(F, T * u) == c0 + horner(ref, T * u)
    assert curve.definite_integral().constant_value() == horner(ref, T)


# ---------------------------------------------------------------------------- degree elevation
@fast
@given(points, horizons, st.integers(0, 5), unit)
def test_elevation_keeps_the_curve(cps, T, r, u):
    curve = BezierCurve(cps, T)
    up = curve.elevate_degree(r)
    assert up.degree == curve.degree + r
    assert value(up, T * u) == value(curve, T * u)


def test_elevation_follows_the_chapter_formula():
    a, b, c = Poly.var("a"), Poly.var("b"), Poly.var("c")
    assert elevate_degree([a, b], 1) == [a, (a + b) / 2, b]
    # b_j = sum_i binom(2,i) binom(2,j-i)/binom(4,j) g_i
    assert elevate_degree([a, b, c], 2) == [a, (a + b) / 2, (a + 4 * b + c) / 6, (b + c) / 2, c]


def test_elevate_to_refuses_lowering():
    with pytest.raises(InvalidCurveError):
        BezierCurve([0, 1, 2]).elevate_to(1)


# ---------------------------------------------------------------------------- arithmetic
@fast
@given(points, points, horizons, unit)
def test_sum_and_difference_elevate_the_lower_degree(f, g, T, u):
    F, G = BezierCurve(f, T), BezierCurve(g, T)
    t = T * u
    s, d = F + G, F - G
    assert s.degree == d.degree == max(F.degree, G.degree)
    assert value(s, t) == value(F, t) + value(G, t)
    assert value(d, t) == value(F, t) - value(G, t)


@fast
@given(points, points, horizons, unit)
def test_product_matches_the_product_of_power_series(f, g, T, u):
    F, G = BezierCurve(f, T), BezierCurve(g, T)
    P = F * G
    assert P.degree == F.degree + G.degree
    ref = poly_mul(power_coefficients(f, T), power_coefficients(g, T))
    assert value(P, T * u) == horner(ref, T * u)
    assert [c.constant_value() for c in P.to_monomial()] == ref


def test_product_follows_the_chapter_formula():
    f = [Poly.var("f0"), Poly.var("f1")]
    g = [Poly.var("g0"), Poly.var("g1"), Poly.var("g2")]
    # m = 1, n = 2: binom(1,i) binom(2,j-i) / binom(3,j)
    expected = [f[0] * g[0], (2 * f[0] * g[1] + f[1] * g[0]) / 3, (f[0] * g[2] + 2 * f[1] * g[1]) / 3, f[1] * g[2]]
    assert product_points(f, g) == expected


@fast
@given(points, horizons, rationals, st.integers(0, 3), unit)
def test_scalar_multiple_shift_and_power(cps, T, k, e, u):
    F = BezierCurve(cps, T)
    t = T * u
    assert value(k * F, t) == k * value(F, t) == value(F * k, t)
    assert value(F + k, t) == value(F, t) + k == value(k + F, t)
    assert value(k - F, t) == k - value(F, t)
    assert value(-F, t) == -value(F, t)
    assert value(F ** e, t) == value(F, t) ** e
    assert (F ** e).degree == F.degree * e
    if k:
        assert value(F / k, t) == value(F, t) / k


@fast
@given(st.lists(st.lists(rationals, min_size=1, max_size=4), min_size=2, max_size=2), horizons, unit)
def test_symbolic_operations_commute_with_substitution(two, T, u):
    f, g = two
    names_f = [f"f{j}" for j in range(len(f))]
    names_g = [f"g{j}" for j in range(len(g))]
    F = BezierCurve([Poly.var(n) for n in names_f], T)
    G = BezierCurve([Poly.var(n) for n in names_g], T)
    values = dict(zip(names_f, f, strict=True)) | dict(zip(names_g, g, strict=True))
    Fn, Gn = BezierCurve(f, T), BezierCurve(g, T)
    for sym, num in [(F * G + F.derivative(), Fn * Gn + Fn.derivative()), (F ** 2 - G, Fn ** 2 - Gn)]:
        assert sym.substitute(values) == num
        assert sym.evaluate(T * u).substitute(values) == num.evaluate(T * u)


# ---------------------------------------------------------------------------- subdivision
@fast
@given(points, horizons, st.fractions(min_value=0, max_value=1, max_denominator=20).filter(lambda x: 0 < x < 1),
       unit)
def test_subdivision_pieces_reproduce_the_curve(cps, T, split, u):
    F = BezierCurve(cps, T)
    s = T * split
    left, right = F.subdivide(s)
    assert left.horizon == s and right.horizon == T - s
    assert value(left, s * u) == value(F, s * u)
    assert value(right, (T - s) * u) == value(F, s + (T - s) * u)
    assert left.control_points[-1] == right.control_points[0] == F.evaluate(s)


def test_subdivision_outside_the_horizon_is_refused():
    with pytest.raises(InvalidCurveError) as err:
        BezierCurve([0, 1], horizon=2).subdivide(2)
    assert err.value.value == 2


# ---------------------------------------------------------------------------- composition
def test_evaluate_on_curves_substitutes_curves_and_keeps_other_names():
    V = BezierCurve([0, Poly.var("a"), 1])
    dV = V.derivative()
    p = parse_polynomial("M*v1 + k*v0^2")
    u = evaluate_on_curves(p, {"v0": V, "v1": dV})
    assert u == Poly.var("M") * dV + Poly.var("k") * V * V
    assert evaluate_on_curves(Poly(), {"v0": V}).control_points == (Poly(),)


@fast
@given(points, horizons, unit)
def test_evaluate_on_curves_matches_pointwise_evaluation(cps, T, u):
    Y = BezierCurve(cps, T)
    p = parse_polynomial("3*y^3 - y*z + 1/2")
    Z = Y.derivative()
    c = evaluate_on_curves(p, {"y": Y, "z": Z})
    t = T * u
    y, z = value(Y, t), value(Z, t)
    assert value(c, t) == 3 * y ** 3 - y * z + Fraction(1, 2)


# ---------------------------------------------------------------------------- errors
@pytest.mark.parametrize("make, bad", [
    (lambda: BezierCurve([]), []),
    (lambda: BezierCurve([0.5]), 0.5),
    (lambda: BezierCurve([1], horizon=0), 0),
    (lambda: BezierCurve([1], horizon=Fraction(-1)), Fraction(-1)),
    (lambda: BezierCurve([0, 1]).derivative(-1), -1),
    (lambda: BezierCurve([0, 1]).elevate_degree(-2), -2),
    (lambda: BezierCurve([0, 1]) ** -1, -1),
    (lambda: BezierCurve([0, 1]).evaluate(0.5), 0.5),
    (lambda: BezierCurve.from_monomial([0, 0, 1], degree=1), 1),
    (lambda: de_casteljau([True], 0), True),
])
def test_invalid_input_is_a_value_error_carrying_the_value(make, bad):
    with pytest.raises(InvalidCurveError) as err:
        make()
    assert isinstance(err.value, ValueError) and isinstance(err.value, BezierError)
    assert err.value.value == bad


def test_curves_on_different_horizons_do_not_combine():
    with pytest.raises(IncompatibleCurvesError) as err:
        BezierCurve([0, 1], 1) + BezierCurve([0, 1], 2)
    assert isinstance(err.value, ValueError)
    with pytest.raises(IncompatibleCurvesError):
        BezierCurve([0, 1], 1) * BezierCurve([0, 1], 2)


def test_numeric_control_points_of_a_symbolic_curve_raise():
    with pytest.raises(NotNumericError) as err:
        BezierCurve([Poly.var("a")]).numeric_control_points()
    assert err.value.value == ["a"]


def test_doctests():
    assert doctest.testmod(bezier.curve).failed == 0


# ---------------------------------------------------------------------------- end conditions
@settings(max_examples=60, deadline=None)
@given(st.integers(1, 7), st.sampled_from([Fraction(1), Fraction(2), Fraction(3, 7)]), st.data())
def test_end_condition_points_give_the_derivatives_asked_for(n, T, data):
    # independent check: the derivative curves of the result, evaluated at both ends
    p = data.draw(st.integers(0, n + 1))
    q = data.draw(st.integers(0, n + 1 - p))
    values = st.fractions(min_value=-5, max_value=5, max_denominator=7)
    initial = data.draw(st.lists(values, min_size=p, max_size=p))
    final = data.draw(st.lists(values, min_size=q, max_size=q))
    cps = end_condition_points(n, T, initial, final)
    assert sum(c is None for c in cps) == n + 1 - p - q
    names = iter(Poly.var(f"c{j}") for j in range(n + 1))
    curve = BezierCurve([c if c is not None else next(names) for c in cps], horizon=T)
    for end, conditions in ((0, initial), (T, final)):
        for i, v in enumerate(conditions):
            y = curve.derivative(i) if i else curve
            assert y.evaluate(end) == Poly.const(v), (n, T, initial, final, i)


def test_end_condition_points_with_a_symbolic_horizon():
    T = Poly.var("T")
    cps = end_condition_points(3, T, [0, 1], [1])
    assert [str(c) for c in cps] == ["0", "1/3*T", "None", "1"]


def test_too_many_end_conditions_are_refused():
    with pytest.raises(InvalidCurveError):
        end_condition_points(2, 1, [0, 0], [1, 0])

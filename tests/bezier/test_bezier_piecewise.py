"""Derivative weights, linear conditions and piecewise curves, each against sympy's exact power basis."""

from __future__ import annotations

from fractions import Fraction
from math import comb, factorial

import pytest
import sympy
from hypothesis import given, settings
from hypothesis import strategies as st

from bezier.curve import BezierCurve, derivative_weights, end_condition_points
from bezier.errors import InconsistentConditionsError
from bezier.piecewise import (
    LinearCondition,
    PiecewiseCurve,
    common_breakpoints,
    continuity_conditions,
    derivative_condition,
    solve_conditions,
)
from cad.poly import Poly

t = sympy.Symbol("t")

# small rationals, biased to the corner cases 0, 1 and -1
rationals = st.one_of(st.sampled_from([Fraction(0), Fraction(1), Fraction(-1)]),
                      st.fractions(min_value=-5, max_value=5, max_denominator=7))
durations = st.one_of(st.just(Fraction(1)), st.fractions(min_value=Fraction(1, 4), max_value=4, max_denominator=5))


def sym(x: Fraction) -> sympy.Rational:
    return sympy.Rational(x.numerator, x.denominator)


def power_basis(cps: list[Fraction], duration: Fraction, start: Fraction = Fraction(0)) -> sympy.Expr:
    """sum_j c_j binom(N, j) (1 - u)^(N-j) u^j with u = (t - start)/D, expanded by sympy (no code of bezier/)."""
    n = len(cps) - 1
    u = (t - sym(start)) / sym(duration)
    return sympy.expand(sum(sym(c) * comb(n, j) * (1 - u) ** (n - j) * u ** j for j, c in enumerate(cps)))


def value(expr: sympy.Expr, order: int, at: Fraction) -> Fraction:
    v = sympy.diff(expr, t, order).subs(t, sym(at)) if order else expr.subs(t, sym(at))
    r = sympy.Rational(v)
    return Fraction(int(r.p), int(r.q))


@settings(max_examples=40)
@given(st.lists(rationals, min_size=1, max_size=7), st.integers(0, 7), st.sampled_from([0, 1, Fraction(1, 3)]),
       durations)
def test_derivative_weights_give_the_derivative(cps, order, tau, duration):
    w = derivative_weights(len(cps) - 1, order, tau)
    got = sum((wj * c for wj, c in zip(w, cps, strict=True)), Fraction(0)) / duration ** order
    assert got == value(power_basis(cps, duration), order, tau * duration)


def _old_end_condition_points(n, T, initial, final):
    # the formula end_condition_points had before it was written on derivative_weights
    cps = [None] * (n + 1)
    for i, v in enumerate(initial):
        target = Poly.const(v) * (Poly.const(T) ** i * Fraction(factorial(n - i), factorial(n)))
        cps[i] = target - sum(((-1) ** (i - k) * comb(i, k) * cps[k] for k in range(i)), Poly())
    for i, v in enumerate(final):
        target = Poly.const(v) * (Poly.const(T) ** i * Fraction(factorial(n - i), factorial(n)))
        rest = sum(((-1) ** k * comb(i, k) * cps[n - k] for k in range(i)), Poly())
        cps[n - i] = (target - rest) * (-1) ** i
    return cps


@settings(max_examples=40)
@given(st.integers(1, 8), durations, st.lists(rationals, max_size=4), st.lists(rationals, max_size=4))
def test_end_condition_points_unchanged(n, T, initial, final):
    if len(initial) + len(final) > n + 1:
        return
    assert end_condition_points(n, T, initial, final) == _old_end_condition_points(n, T, initial, final)


def test_end_condition_points_with_a_symbolic_horizon():
    T = Poly.var("T")
    got = end_condition_points(3, T, [0, 1], [1, 0])
    assert [str(c) for c in got] == ["0", "1/3*T", "1", "1"]


@settings(max_examples=40)
@given(st.integers(1, 5), st.integers(1, 5), durations, durations, st.data())
def test_continuity_conditions_join_two_segments(n, m, da, db, data):
    k = data.draw(st.integers(0, min(n, m)))
    left = [f"a{j}" for j in range(n + 1)]
    right = [f"b{j}" for j in range(m + 1)]
    sol = solve_conditions(right + left, continuity_conditions(left, da, right, db, k, "junction"))
    # the start points b_0..b_k are determined by the end of the left segment, the others are free
    assert sol.free == right[k + 1:] + left
    pt = {x: data.draw(rationals) for x in sol.free}
    a = [sol.values[x].evaluate(pt) for x in left]
    b = [sol.values[x].evaluate(pt) for x in right]
    ya, yb = power_basis(a, da), power_basis(b, db, da)
    for q in range(k + 1):
        assert value(ya, q, da) == value(yb, q, da), q


@settings(max_examples=40)
@given(st.integers(2, 6), durations, st.data())
def test_solved_conditions_hold(n, D, data):
    names = [f"c{j}" for j in range(n + 1)]
    conds = [derivative_condition(names, D, 0, 0, data.draw(rationals), "y(0)"),
             derivative_condition(names, D, 1, D, data.draw(rationals), "y'(D)")]
    t_mid = data.draw(st.sampled_from([D / 2, D / 3]))
    conds.append(derivative_condition(names, D, 0, t_mid, data.draw(rationals), "y(t)"))
    sol = solve_conditions(names, conds)
    assert len(sol.free) == n + 1 - 3 and not sol.residual
    pt = {x: data.draw(rationals) for x in sol.free}
    y = power_basis([sol.values[x].evaluate(pt) for x in names], D)
    assert value(y, 0, Fraction(0)) == conds[0].value.constant_value()
    assert value(y, 1, D) == conds[1].value.constant_value()
    assert value(y, 0, t_mid) == conds[2].value.constant_value()


def test_contradictory_conditions_name_the_condition():
    names = ["c0", "c1"]
    conds = [derivative_condition(names, 1, 0, 0, 0, "first"), derivative_condition(names, 1, 0, 1, 1, "second"),
             derivative_condition(names, 1, 1, Fraction(1, 2), 2, "third")]
    with pytest.raises(InconsistentConditionsError, match="third") as err:
        solve_conditions(names, conds)
    assert err.value.value == "third"


def test_redundant_conditions_are_dropped_and_parameter_conditions_kept():
    names = ["c0", "c1"]
    p = Poly.var("p")
    conds = [LinearCondition({"c0": Fraction(1)}, p, "a"), LinearCondition({"c0": Fraction(2)}, 2 * p, "b"),
             LinearCondition({"c0": Fraction(1)}, Poly.const(1), "c")]
    sol = solve_conditions(names, conds)
    assert str(sol.values["c0"]) == "p" and sol.free == ["c1"]
    assert [(str(q), label) for q, label in sol.residual] == [("-p + 1", "c")]


def test_prefer_picks_the_determined_unknown():
    cond = LinearCondition({"a": Fraction(1), "b": Fraction(1)}, Poly.const(1), "sum", frozenset({"b"}))
    sol = solve_conditions(["a", "b"], [cond])
    assert sol.free == ["a"] and str(sol.values["b"]) == "-a + 1"


@settings(max_examples=40)
@given(st.lists(st.tuples(st.lists(rationals, min_size=1, max_size=5), durations), min_size=1, max_size=3),
       st.data())
def test_piecewise_evaluation_and_pieces(raw, data):
    pc = PiecewiseCurve(BezierCurve(cps, d) for cps, d in raw)
    starts = [Fraction(0)]
    for _, d in raw:
        starts.append(starts[-1] + d)
    assert pc.breakpoints == starts and pc.horizon == starts[-1]
    exprs = [power_basis(cps, d, s) for (cps, d), s in zip(raw, starts, strict=False)]
    cut = pc.horizon * data.draw(st.integers(0, 12)) / 12
    cuts = sorted(set(starts) | {cut})
    for a, b, piece in zip(cuts, cuts[1:], pc.pieces(cuts), strict=False):
        s = max(i for i in range(len(raw)) if starts[i] <= a)  # the cuts hold every start: [a, b] is in segment s
        for x in (Fraction(0), (b - a) / 2, b - a):
            assert piece.evaluate(x).constant_value() == value(exprs[s], 0, a + x)
    x = pc.horizon * data.draw(st.integers(0, 12)) / 12
    for s in pc.segments_at(x):
        assert pc.evaluate(x, s).constant_value() == value(exprs[s], 0, x)


def test_common_breakpoints_union():
    a = PiecewiseCurve([BezierCurve([0, 1], 1), BezierCurve([1, 2], 2)])
    b = PiecewiseCurve([BezierCurve([0, 1], 2), BezierCurve([1, 2], 1)])
    assert common_breakpoints([a, b]) == [0, 1, 2, 3]

"""Control-polygon geometry: Greville abscissae, min-max box and the Nairn–Peters–Lutterkort envelope."""

from __future__ import annotations

import doctest
from fractions import Fraction

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import bezier.envelope
from bezier import (
    BezierCurve,
    InvalidCurveError,
    NotNumericError,
    bezier_envelope,
    control_polygon_value,
    greville_abscissae,
    min_max_box,
    nairn_peters_lutterkort_constant,
    polygon_distance_bound,
    second_differences,
)
from cad.poly import Poly

fast = settings(max_examples=60, deadline=None)
rationals = st.fractions(min_value=-10, max_value=10, max_denominator=9)
horizons = st.sampled_from([Fraction(1), Fraction(3), Fraction(1, 2), Fraction(10)])


def test_greville_abscissae_and_box():
    assert greville_abscissae(4, 2) == [0, Fraction(1, 2), 1, Fraction(3, 2), 2]
    assert greville_abscissae(0) == [0]
    # the end points count: the curve passes through them
    assert min_max_box([3, -1, 2, 5]) == (-1, 5)
    assert second_differences([0, 1, 4, 9]) == [2, 2]


def test_mu_is_floor_times_ceil_over_2n():
    expected = {0: 0, 1: 0, 2: Fraction(1, 4), 3: Fraction(1, 3), 4: Fraction(1, 2), 5: Fraction(3, 5),
                6: Fraction(3, 4), 7: Fraction(6, 7)}
    for n, mu in expected.items():
        assert nairn_peters_lutterkort_constant(n) == mu
        assert mu == Fraction((n // 2) * ((n + 1) // 2), 2 * n) if n else mu == 0


def test_control_polygon_interpolates_at_the_greville_abscissae():
    c = [Fraction(x) for x in (1, -2, 4, 0)]
    for j, t in enumerate(greville_abscissae(3)):
        assert control_polygon_value(c, t) == c[j]
    assert control_polygon_value(c, Fraction(1, 6)) == Fraction(-1, 2)


@fast
@given(st.lists(rationals, min_size=1, max_size=9), horizons,
       st.lists(st.fractions(min_value=0, max_value=1, max_denominator=60), min_size=1, max_size=8))
def test_random_curves_stay_inside_their_envelopes(cps, T, taus):
    curve = BezierCurve(cps, T)
    env = bezier_envelope(curve)
    n = curve.degree
    dense = [Fraction(k, 4 * max(n, 1)) for k in range(4 * max(n, 1) + 1)]
    for tau in taus + dense:
        t = T * tau
        f = curve.evaluate(t).constant_value()
        assert env.lower(t) <= f <= env.upper(t), (cps, t)
        assert env.contains(t, f)
        # the unpinned, unclipped bound of the theorem holds as well
        assert abs(f - env.polygon(t)) <= env.distance
        assert env.box[0] <= f <= env.box[1]


@fast
@given(st.sampled_from([2, 3]), rationals, rationals,
       st.fractions(min_value=-5, max_value=5, max_denominator=7).filter(lambda s: s != 0), horizons)
def test_the_distance_bound_is_attained_for_degrees_2_and_3(n, c0, c1, s, T):
    # a constant second difference s: the curve meets the offset polygon at the middle Greville abscissa
    cps = [c0, c1]
    while len(cps) < n + 1:
        cps.append(2 * cps[-1] - cps[-2] + s)
    curve = BezierCurve(cps, T)
    env = bezier_envelope(curve)
    assert env.distance == nairn_peters_lutterkort_constant(n) * abs(s)
    t = T * Fraction(1, 2) if n == 2 else T * Fraction(1, 3)
    f = curve.evaluate(t).constant_value()
    assert abs(f - env.polygon(t)) == env.distance
    assert f == (env.lower(t) if s < 0 else env.upper(t))


def test_the_envelope_is_pinned_at_the_ends_and_clipped_by_the_box():
    env = bezier_envelope([0, 4, 0, 4, 0], horizon=2)
    assert env.distance == nairn_peters_lutterkort_constant(4) * 8
    assert env.lower_points[0] == env.upper_points[0] == 0
    assert env.lower_points[-1] == env.upper_points[-1] == 0
    assert env.lower_points[1] == 4 - env.distance
    # the offset polygon goes below min c_j = 0 around t = 1, the clipped bound does not
    assert env.lower(1) == 0 and env.upper(Fraction(1, 2)) == 4
    d = env.to_dict()
    assert d["distance"] == "4" and d["lower"][0] == "0" and d["box"] == ["0", "4"]


def test_degree_zero_and_one_are_their_own_polygons():
    assert polygon_distance_bound([3]) == 0
    assert polygon_distance_bound([3, 5]) == 0
    env = bezier_envelope([3, 5])
    assert env.lower(Fraction(1, 2)) == env.upper(Fraction(1, 2)) == 4


def test_symbolic_or_malformed_control_points_are_refused():
    with pytest.raises(NotNumericError) as err:
        bezier_envelope(BezierCurve([Poly.var("a"), 1]))
    assert isinstance(err.value, ValueError)
    with pytest.raises(InvalidCurveError):
        bezier_envelope([0.5, 1])
    with pytest.raises(InvalidCurveError):
        bezier_envelope([0, 1]).lower(2)
    with pytest.raises(InvalidCurveError):
        greville_abscissae(-1)


def test_doctests():
    assert doctest.testmod(bezier.envelope).failed == 0

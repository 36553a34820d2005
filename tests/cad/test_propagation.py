"""cad.propagation: every point that satisfies the relations lies in the box they imply."""

from __future__ import annotations

import random
from fractions import Fraction

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cad.formula import Rel, atoms, parse_formula
from cad.poly import Poly
from cad.propagation import poly_range, propagate_bounds


def _rels(text: str) -> list[Rel]:
    return list(atoms(parse_formula(text)))


def _holds(r: Rel, point: dict[str, Fraction]) -> bool:
    v = r.poly.evaluate(point)
    return {"<": v < 0, "<=": v <= 0, ">": v > 0, ">=": v >= 0, "=": v == 0, "!=": v != 0}[r.op]


def _inside(point: dict[str, Fraction], box: dict) -> bool:
    return all((lo is None or point[v] >= lo) and (hi is None or point[v] <= hi) for v, (lo, hi) in box.items())


def test_a_speed_bound_bounds_every_control_point():
    # uni_deg4_free3 of the benchmarks' unicycle: the LP of its linear relations bounds x_2 above only
    text = ("4*x_2 - 1 <= 4 and 48/5*x_2^2 + 48/5*y_2^2 - 32/5*x_2 + 8/5*x_3 + 3/5 <= 4 and "
            "-4*y_2 + 3 <= 4 and 48/5*x_2^2 - 128/5*x_2*x_3 + 48/5*x_3^2 + 48/5*y_2^2 + 32/5*x_2 + 8/5*x_3"
            " - 64/5*y_2 + 19/5 <= 4 and 16*x_3^2 - 32*x_3 + 16 <= 4")
    box = propagate_bounds(_rels(text))
    assert set(box) == {"x_2", "x_3", "y_2"} and all(lo is not None and hi is not None for lo, hi in box.values())
    assert box["x_3"][0] <= Fraction(1, 2) and box["x_3"][1] >= Fraction(3, 2)  # 16 (x_3 - 1)^2 <= 4
    assert box["y_2"][0] <= Fraction(-1, 4)  # -4 y_2 + 3 <= 4


def test_ranges_with_infinite_ends():
    x, y = Poly.var("x"), Poly.var("y")
    assert poly_range(x * y, {"x": (Fraction(0), Fraction(0))}) == (0, 0)  # 0 times anything
    assert poly_range(x ** 2, {"x": (Fraction(-3), None)}) == (0, None)
    assert poly_range(x ** 2, {"x": (None, Fraction(-3))}) == (9, None)
    assert poly_range(x ** 3 - y, {"x": (None, Fraction(2)), "y": (Fraction(1), None)}) == (None, 7)
    assert poly_range(Poly.const(5), {}) == (5, 5)


def test_linear_bounds_on_both_sides_of_a_coefficient_sign():
    # (1 + y^2) x <= 3 - y with y in [0, 1]: x <= 3; -(2 + y) x <= y - 1 ... : x >= (1 - y) / (2 + y) >= 0
    box = propagate_bounds(_rels("(1 + y^2)*x <= 3 - y and -(2 + y)*x <= y - 1 and 0 <= y and y <= 1"),
                           {"y": (Fraction(0), Fraction(1))})
    assert box["x"][1] == 3 and box["x"][0] == 0


def test_nothing_is_invented_without_bounds():
    assert propagate_bounds(_rels("x*y < 1 and x^3 - y > 0")) == {}
    assert propagate_bounds(_rels("x^2 - y^2 <= 1")) == {}  # a hyperbola's band: unbounded


_VARS = ["x", "y", "z"]
_term = st.tuples(st.integers(-3, 3), st.integers(0, 2), st.integers(0, 2), st.integers(0, 2))


def _poly(terms: list[tuple[int, int, int, int]]) -> Poly:
    p = Poly()
    for c, i, j, k in terms:
        p = p + c * Poly.var("x") ** i * Poly.var("y") ** j * Poly.var("z") ** k
    return p


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.lists(_term, min_size=1, max_size=5), st.sampled_from(["<", "<=", ">=", "=", "!="]),
                          st.integers(0, 3)), min_size=1, max_size=5),
       st.lists(st.tuples(st.sampled_from(_VARS), st.integers(0, 4)), max_size=3),
       st.integers(0, 10**6))
def test_no_point_of_the_set_lies_outside(raw, given_bounds, seed):
    rng = random.Random(seed)
    center = {v: Fraction(rng.randint(-6, 6), rng.choice([1, 2])) for v in _VARS}
    # each relation holds at the center (with a margin for the inequalities), so that the set is not empty
    rels = []
    for terms, op, margin in raw:
        q = _poly(terms)
        q = q - q.evaluate(center)
        rels.append(Rel(q - margin if op in ("<", "<=") else (q + margin if op == ">=" else q), op))
    rels += [Rel(Poly.var(v) - center[v] + w, ">=") for v, w in given_bounds]
    rels += [Rel(Poly.var(v) - center[v] - w, "<=") for v, w in given_bounds]
    start = {v: (center[v] - w, center[v] + w) for v, w in given_bounds}
    box = propagate_bounds(rels, start)
    # the center, and points around it at several scales, biased to where the relations' boundaries pass
    points = [center] + [{v: center[v] + Fraction(rng.randint(-8, 8), rng.choice([1, 2, 4, 16])) for v in _VARS}
                         for _ in range(400)]
    for point in points:
        if all(_holds(r, point) for r in rels):
            assert _inside(point, box), (point, box)

"""Preprocessing: relations implied by the bounding box of the linear ones are dropped, soundly.

Checked two ways: the simplified conjunction must agree with the input at random and corner points
(exact evaluation), and a relation declared to hold on a box must hold at every sampled box point.
"""

from __future__ import annotations

import random
from fractions import Fraction
from itertools import product

from hypothesis import given, settings
from hypothesis import strategies as st

from cad.formula import And, Rel, evaluate_at, parse_formula
from cad.poly import Poly
from cad.preprocess import holds_on_box, linear_bounding_box, sign_on_box, simplify

F = Fraction
VEHICLE_3D = ("0 < 4*a1 < 10 and 0 < a1 + 3*a2/2 < 10 and 0 < 4*a1^2/7 - 5*a1/7 + 12*a2/7 + 3*a3/7 < 10 and "
              "0 < 6*a1*a2/7 - 10*a1/7 + 15*a2/14 + a3 + 1/14 < 10 and "
              "0 < 16*a1*a3/35 - 10*a1/7 + 18*a2^2/35 + 10*a3/7 + 2/7 < 10 and "
              "0 < -6*a1/7 + 6*a2*a3/7 - 15*a2/14 + 10*a3/7 + 5/7 < 10 and "
              "0 < -3*a1/7 - 9*a2/7 + 4*a3^2/7 + 5*a3/7 + 10/7 < 10 and 0 < 5/2 - 3*a2/2 < 10 and "
              "0 < 5 - 4*a3 < 10")


def _rels(f):
    return list(f.args) if isinstance(f, And) else [f]


def test_vehicle_bounding_box_is_exact():
    box = linear_bounding_box(_rels(simplify(parse_formula(VEHICLE_3D), set())))
    assert box == {"a1": (F(0), F(5, 2)), "a2": (F(-5, 3), F(5, 3)), "a3": (F(-5, 4), F(5, 4))}


def test_the_bounding_box_is_remembered_without_sharing_its_dict():
    # the box of one matrix is asked for several times per decomposition and computed once; a caller
    # changing the dict it got changes nobody else's
    rels = _rels(simplify(parse_formula(VEHICLE_3D), set()))
    first = linear_bounding_box(rels)
    first["a1"] = (F(-100), F(100))
    del first["a2"]
    assert linear_bounding_box(rels) == {"a1": (F(0), F(5, 2)), "a2": (F(-5, 3), F(5, 3)), "a3": (F(-5, 4), F(5, 4))}
    assert linear_bounding_box(list(reversed(rels))) == linear_bounding_box(rels)  # a different key, the same box


def test_vehicle_upper_bounds_are_dropped_and_meaning_kept():
    f = parse_formula(VEHICLE_3D)
    g = simplify(f, set())
    kept = _rels(g)
    # the five nonlinear "u < 10" relations hold on the box of the linear ones; the lower ones do not
    assert len(kept) == 11
    assert sum(1 for r in kept if r.poly.degree() > 1) == 5
    rng = random.Random(7)
    for _ in range(300):
        pt = {"a1": F(rng.randint(-10, 110), 40), "a2": F(rng.randint(-80, 80), 45),
              "a3": F(rng.randint(-60, 60), 45)}
        assert evaluate_at(f, pt) == evaluate_at(g, pt)


def test_holds_on_box_examples():
    unit = {"x": (F(0), F(1)), "y": (F(-1), F(1))}
    assert holds_on_box(parse_formula("x*y - 2 < 0"), unit)
    assert holds_on_box(parse_formula("x^2 + y^2 + 1 > 0"), unit)
    assert holds_on_box(parse_formula("x^2 + y^2 >= 0"), unit)
    assert not holds_on_box(parse_formula("x^2 + y^2 > 0"), unit)      # zero at the origin
    assert not holds_on_box(parse_formula("x - 1/2 > 0"), unit)
    assert not holds_on_box(parse_formula("x*y + z > 0"), unit)        # z is not bounded
    assert not holds_on_box(parse_formula("x*y != 3"), unit)           # only <, <=, >, >=


_COEF = st.integers(-6, 6)


def _box_points(box: dict, seed: int) -> list[dict]:
    """The corners of a box with integer corners, and 40 random points of it on the grid of eighths."""
    rng = random.Random(seed)
    (xl, xh), (yl, yh) = box["x"], box["y"]
    pts = [dict(zip("xy", c, strict=True)) for c in product(box["x"], box["y"])]
    pts += [{"x": xl + F(rng.randint(0, int(8 * (xh - xl))), 8), "y": yl + F(rng.randint(0, int(8 * (yh - yl))), 8)}
            for _ in range(40)]
    return pts


@settings(max_examples=150, deadline=None)
@given(st.lists(st.tuples(_COEF, st.integers(0, 2), st.integers(0, 2)), min_size=1, max_size=6),
       st.sampled_from(["<", "<=", ">", ">="]),
       st.tuples(st.integers(-4, 3), st.integers(1, 4), st.integers(-4, 3), st.integers(1, 4)),
       st.integers(0, 10**6))
def test_holds_on_box_is_sound(terms, op, box_ints, seed):
    x, y = Poly.var("x"), Poly.var("y")
    p = Poly.const(0)
    for c, i, j in terms:
        p = p + Poly.const(c) * x ** i * y ** j
    rel = Rel(p, op)
    xl, xw, yl, yw = box_ints
    box = {"x": (F(xl), F(xl + xw)), "y": (F(yl), F(yl + yw))}
    if not holds_on_box(rel, box):
        return
    for pt in _box_points(box, seed):
        assert evaluate_at(rel, pt), (str(p), op, box, pt)


def _one_sided_test(p: Poly, sign: int, box: dict, splits: int = 16) -> bool:
    """The one-sign Bernstein test as it was before signs_on_box (an independent oracle): sign*p > 0 on the box."""
    from cad.bernstein import bernstein_coefficients, coefficient_range, split_tensor

    vs = sorted(p.variables())
    todo = [bernstein_coefficients(p * Poly.const(sign), box, vs)]
    while todo:
        t = todo.pop()
        if coefficient_range(t)[0] > 0:
            continue
        if splits == 0:
            return False
        splits -= 1
        widest = max(range(len(vs)), key=lambda i: t.box[i][1] - t.box[i][0])
        todo.extend(split_tensor(t, vs[widest]))
    return True


@settings(max_examples=150, deadline=None)
@given(st.lists(st.tuples(_COEF, st.integers(0, 3), st.integers(0, 2)), min_size=1, max_size=6),
       st.tuples(st.integers(-4, 3), st.integers(1, 4), st.integers(-4, 3), st.integers(1, 4)),
       st.integers(0, 10**6))
def test_sign_on_box_is_both_strict_tests_in_one(terms, box_ints, seed):
    # one subdivision for both signs (a piece that proves one refutes the other) answers what the two
    # separate tests answered, and its sign holds strictly at the box's corners and at random points
    x, y = Poly.var("x"), Poly.var("y")
    p = Poly.const(0)
    for c, i, j in terms:
        p = p + Poly.const(c) * x ** i * y ** j
    xl, xw, yl, yw = box_ints
    box = {"x": (F(xl), F(xl + xw)), "y": (F(yl), F(yl + yw))}
    s = sign_on_box(p, box)
    assert s == (1 if holds_on_box(Rel(p, ">"), box) else -1 if holds_on_box(Rel(p, "<"), box) else 0)
    if p.variables():
        assert s == (1 if _one_sided_test(p, 1, box) else -1 if _one_sided_test(p, -1, box) else 0)
    if s == 0:
        return
    for pt in _box_points(box, seed):
        assert evaluate_at(Rel(p, ">" if s > 0 else "<"), pt), (str(p), box, pt)


@settings(max_examples=80, deadline=None)
@given(st.lists(st.tuples(_COEF, _COEF, _COEF), min_size=2, max_size=5),
       st.lists(st.tuples(_COEF, _COEF, _COEF, _COEF, st.sampled_from(["<", ">", "<=", ">="])),
                min_size=1, max_size=3),
       st.integers(0, 10**6))
def test_simplified_conjunction_is_equivalent(linear, quadratic, seed):
    x, y = Poly.var("x"), Poly.var("y")
    rels = [Rel(Poly.const(a) * x + Poly.const(b) * y + Poly.const(c), "<") for a, b, c in linear]
    rels += [Rel(x * x * Poly.const(a) + x * y * Poly.const(b) + Poly.const(c) * y + Poly.const(d), op)
             for a, b, c, d, op in quadratic]
    rels += [Rel(x - Poly.const(3), "<"), Rel(x + Poly.const(3), ">"), Rel(y - Poly.const(2), "<="),
             Rel(y + Poly.const(2), ">=")]
    f = And(tuple(rels))
    g = simplify(f, {"x", "y"})
    rng = random.Random(seed)
    for _ in range(60):
        pt = {"x": F(rng.randint(-28, 28), 8), "y": F(rng.randint(-20, 20), 8)}
        assert evaluate_at(f, pt) == evaluate_at(g, pt)


"""Affine cuts (cad.cuts) and the cuts of undecided boxes in cad.boxes.approximate.

The cube's volume below a plane is computed a second way (slicing: the volume of the slices is a
polynomial between the breakpoints, interpolated at rational points and integrated exactly); the
planes enclose the polynomial at random rational points; the cuts' inner parts hold the formula at
random rational points of them, and every feasible point satisfies the outer halfspaces.
"""

from __future__ import annotations

import random
from fractions import Fraction
from itertools import product

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cad.bernstein import axis_layout, bernstein_coefficients
from cad.boxes import BoxLimits, approximate
from cad.cuts import affine_enclosure, halfspace_fraction, halfspace_units
from cad.formula import evaluate_at, parse_formula, parse_polynomial

F = Fraction


# ---------------------------------------------------------------------------- a second volume
def _interval_measure(g: Fraction, c: Fraction, strict: bool) -> Fraction:
    """Length of {s in [0, 1]: g s + c > 0 (or >= 0)}."""
    if g == 0:
        return F(1) if (c > 0 or (c == 0 and not strict)) else F(0)
    root = -c / g
    inside = (max(F(0), min(F(1), root)), F(1)) if g > 0 else (F(0), max(F(0), min(F(1), root)))
    return inside[1] - inside[0]


def _integrate_interpolated(f, a: Fraction, b: Fraction, degree: int) -> Fraction:
    """The integral over [a, b] of the polynomial of degree <= ``degree`` that agrees with f on [a, b]."""
    xs = [a + (b - a) * F(i + 1, degree + 2) for i in range(degree + 1)]  # interior points
    ys = [f(x) for x in xs]
    total = F(0)
    for i, xi in enumerate(xs):
        # integral of the Lagrange basis polynomial l_i over [a, b], by its power coefficients
        coeffs = [F(1)]
        den = F(1)
        for j, xj in enumerate(xs):
            if j != i:
                coeffs = [F(0)] + coeffs  # times x
                for k in range(len(coeffs) - 1):
                    coeffs[k] -= xj * coeffs[k + 1]
                den *= xi - xj
        integral = sum(c * (b ** (k + 1) - a ** (k + 1)) / (k + 1) for k, c in enumerate(coeffs))
        total += ys[i] * integral / den
    return total


def sliced_volume(g: tuple[int, ...], c: int, strict: bool) -> Fraction:
    """vol{s in [0, 1]^n : g.s + c (>|>=) 0} by slicing along the last axis."""
    if len(g) == 1:
        return _interval_measure(F(g[0]), F(c), strict)
    head, last = g[:-1], g[-1]
    if last == 0:
        return sliced_volume(head, c, strict)
    # the slice's volume is a polynomial of degree < n in z between the z where the plane meets a
    # corner of the (n - 1)-cube
    breaks = {F(0), F(1)}
    for corner in product((0, 1), repeat=len(head)):
        z = -F(c + sum(a * x for a, x in zip(head, corner, strict=True)), last)
        if 0 < z < 1:
            breaks.add(z)
    pts = sorted(breaks)
    total = F(0)
    for a, b in zip(pts, pts[1:], strict=False):
        total += _integrate_interpolated(lambda z: _sliced_volume_q(head, c + last * z, strict), a, b, len(head))
    return total


def _sliced_volume_q(g: tuple[int, ...], c: Fraction, strict: bool) -> Fraction:
    den = c.denominator
    # scale by the constant's denominator: the set does not change
    return sliced_volume(tuple(a * den for a in g), c.numerator, strict)


weights = st.integers(-6, 6)


@settings(max_examples=150, deadline=None)
@given(st.lists(weights, min_size=1, max_size=4), st.integers(-15, 15), st.booleans())
def test_halfspace_fraction_against_slicing(g: list[int], c: int, strict: bool) -> None:
    assert halfspace_fraction(tuple(g), c, strict) == sliced_volume(tuple(g), c, strict)


def test_halfspace_fraction_corner_cases() -> None:
    assert halfspace_fraction((), 0, False) == 1 and halfspace_fraction((), 0, True) == 0
    assert halfspace_fraction((0, 0), -1, False) == 0 and halfspace_fraction((0, 0), 2, True) == 1
    # the plane through one corner, the opposite corner, and the diagonal of a square
    assert halfspace_fraction((-1, -1), 0, False) == 0 and halfspace_fraction((1, 1), 0, True) == 1
    assert halfspace_fraction((1, -1), 0, False) == F(1, 2)
    # x1 + x2 + x3 <= 1: the corner simplex, 1/6
    assert halfspace_fraction((-1, -1, -1), 1, False) == F(1, 6)
    # g.s ranges over [-3, 7]: nondecreasing in c from 0 (c = -8) to 1 (c = 8)
    values = [halfspace_fraction((1, 2, -3, 4), c, False) for c in range(-8, 9)]
    assert values == sorted(values) and values[0] == 0 and values[1] == 0 and values[-1] == 1 and 0 < values[8] < 1


@settings(max_examples=100, deadline=None)
@given(st.lists(weights, min_size=1, max_size=5), st.integers(-20, 20), st.booleans(), st.integers(1, 70))
def test_halfspace_units_round_outwards(g: list[int], c: int, strict: bool, bits: int) -> None:
    exact = halfspace_fraction(tuple(g), c, strict)
    down = halfspace_units(tuple(g), c, strict, bits, True)
    up = halfspace_units(tuple(g), c, strict, bits, False)
    assert F(down, 1 << bits) <= exact <= F(up, 1 << bits)
    assert up - down <= 1 and (up == down) == ((exact * (1 << bits)).denominator == 1)


# ---------------------------------------------------------------------------- the enclosing planes
def _bernstein_value(coeffs: tuple[int, ...], degrees: tuple[int, ...], s: list[Fraction]) -> Fraction:
    from math import comb
    total = F(0)
    for idx, c in zip(product(*(range(d + 1) for d in degrees)), coeffs, strict=True):
        w = F(c)
        for i, d, x in zip(idx, degrees, s, strict=True):
            w *= comb(d, i) * x ** i * (1 - x) ** (d - i)
        total += w
    return total


polys = st.sampled_from(["x^2 + y^2 - 1", "x*y - 3*x + 1/2", "2*x - 3*y + 1", "x^3 - y*z + z^2", "x^2*y^2*z - x*z + 2",
                         "(x - y)^4 - z", "x - 1/3"])


@settings(max_examples=60, deadline=None)
@given(polys, st.lists(st.tuples(st.integers(-6, 6), st.integers(1, 5)), min_size=3, max_size=3),
       st.randoms(use_true_random=False))
def test_affine_enclosure_encloses(text: str, ends: list[tuple[int, int]], rnd: random.Random) -> None:
    p = parse_polynomial(text)
    names = sorted(p.variables())
    box = {v: (F(lo, 2), F(lo, 2) + F(w, 3)) for v, (lo, w) in zip(["x", "y", "z"], ends, strict=True)}
    t = bernstein_coefficients(p, box, names)
    layouts = [(a, axis_layout(t.shape, a)) for a, d in enumerate(t.degrees) if d]
    g, lo, hi, q = affine_enclosure(list(t.coeffs), layouts, len(names))
    assert q > 0 and lo <= hi and len(g) == len(names)
    if p.degree() <= 1:
        assert lo == hi  # an affine polynomial is its own plane
    corners = [list(map(F, c)) for c in product((0, 1), repeat=len(names))]
    for s in corners + [[F(rnd.randint(0, 64), 64) for _ in names] for _ in range(12)]:
        value = q * _bernstein_value(t.coeffs, t.degrees, s)
        plane = sum((a * x for a, x in zip(g, s, strict=True)), F(0))
        assert plane + lo <= value <= plane + hi
        # the same value from the polynomial itself, at the box's point
        x = {v: box[v][0] + (box[v][1] - box[v][0]) * si for v, si in zip(names, s, strict=True)}
        assert value == q * p.evaluate(x) / t.scale


def test_affine_enclosure_gap_shrinks_quadratically() -> None:
    # on a box of half the width the remainder of a quadratic is a quarter: the gap too
    p = parse_polynomial("x^2 + 3*x*y - y^2 + x")
    gaps = []
    for w in (F(1), F(1, 2), F(1, 4)):
        t = bernstein_coefficients(p, {"x": (F(1, 3), F(1, 3) + w), "y": (F(-1), F(-1) + w)}, ["x", "y"])
        g, lo, hi, q = affine_enclosure(list(t.coeffs), [(a, axis_layout(t.shape, a)) for a in range(2)], 2)
        gaps.append(F(hi - lo, q) * t.scale)
    assert gaps[1] == gaps[0] / 4 and gaps[2] == gaps[1] / 4


# ---------------------------------------------------------------------------- cuts of approximate
def _point_in(box: dict, rnd: random.Random, names: list[str]) -> dict[str, Fraction]:
    pt = {}
    for v in names:
        lo, hi = F(box[v][0]), F(box[v][1])
        pick = rnd.random()
        pt[v] = lo if pick < 0.1 else hi if pick < 0.2 else lo + (hi - lo) * F(rnd.randint(0, 256), 256)
    return pt


def _holds(halfspaces: list[dict], pt: dict[str, Fraction]) -> bool:
    for h in halfspaces:
        v = F(h["constant"]) + sum((F(c) * pt[x] for x, c in h["coefficients"].items()), F(0))
        if not (v > 0 if h["relation"] == ">" else v >= 0):
            return False
    return True


CUT_CASES = [
    ("x^2 + y^2 < 1", {"x": ("-1", "1"), "y": ("-1", "1")}, 6),
    ("x^2 + y^2 <= 1 and y >= x^3 - 1/2", {"x": ("-1", "1"), "y": ("-1", "1")}, 6),
    ("x*y > 1/4 or x + y < -1/2", {"x": ("-1", "1"), "y": ("-1", "1")}, 6),
    ("x^2 + y^2 + z^2 < 1 and x + y - z > -1/2", {"x": ("-1", "1"), "y": ("-1", "1"), "z": ("-1", "1")}, 9),
    ("x^2 - y != 0 and x < 1/2", {"x": ("-1", "1"), "y": ("0", "1")}, 5),
    ("x^2 + y^2 = 1 or x > 1/3", {"x": ("-1", "1"), "y": ("-1", "1")}, 5),
]


@pytest.mark.parametrize("order", ["mixed", "gap"])
@pytest.mark.parametrize("formula,box,depth", CUT_CASES)
def test_cuts_are_sound(formula: str, box: dict, depth: int, order: str) -> None:
    rnd = random.Random(formula)
    out = approximate(formula, box, BoxLimits(max_depth=depth), order=order)
    f = parse_formula(formula)
    names = out["variables"]
    checked_inner = checked_outer = 0
    for cut in out["cuts"]:
        b = out["undecided"][cut["undecided"]]
        for _ in range(60):
            pt = _point_in(b, rnd, names)
            if cut["inner"] is not None and _holds(cut["inner"], pt):
                assert evaluate_at(f, pt), (formula, cut, pt)
                checked_inner += 1
            if evaluate_at(f, pt):
                assert _holds(cut["outer"], pt), (formula, cut, pt)
                checked_outer += 1
    assert checked_inner and checked_outer
    vol = out["volume"]
    # the cuts only tighten the boxes' bounds
    assert F(vol["inner"]) <= F(vol["cut"]["inner"]) <= F(vol["cut"]["outer"]) <= F(vol["outer"])
    assert vol["cut"]["boxes"] == len(out["cuts"])


def test_cut_volumes_bracket_the_disk() -> None:
    out = approximate("x^2 + y^2 < 1", {"x": ("-1", "1"), "y": ("-1", "1")}, BoxLimits(max_depth=8))
    cut = out["volume"]["cut"]
    # 333/106 < pi < 355/113; the boxes alone give 43/16 and 7/2 at this depth
    assert F(cut["inner"]) < F(333, 106) and F(cut["outer"]) > F(355, 113)
    assert F(cut["ratio"]) > F(97, 100) > F(out["volume"]["ratio"])


def test_cut_of_a_halfplane_is_exact() -> None:
    # an affine atom's planes coincide: inner and outer are the exact area
    out = approximate("x + 2*y < 2", {"x": ("0", "1"), "y": ("0", "1")}, BoxLimits(max_depth=2))
    assert out["volume"]["cut"]["inner"] == out["volume"]["cut"]["outer"] == "3/4"


@pytest.mark.parametrize("formula,cuts", [("forall y: x^2 + y^2 < 3/2", True), ("exists y: x^2 + y^2 < 1", False),
                                          ("x^2 + y^2 < 1", False)])
def test_no_cuts_for_universal_formulas_or_when_off(formula: str, cuts: bool) -> None:
    out = approximate(formula, {"x": ("-1", "1"), "y": ("-1", "1")}, BoxLimits(max_depth=6), cuts=cuts)
    assert out["cuts"] == [] and out["volume"]["cut"]["boxes"] == 0 and out["undecided"]
    assert out["volume"]["cut"]["inner"] == out["volume"]["inner"]
    assert out["volume"]["cut"]["outer"] == out["volume"]["outer"]


@pytest.mark.parametrize("depth", [1, 2, 3, 5])
def test_cut_volumes_bracket_a_polygon(depth: int) -> None:
    # the triangle x, y >= 0, x + y <= 1 has area 1/2; and with a corner cut off by x - y < 3/4, 1/2 - 1/64
    square = {"x": ("-1", "1"), "y": ("-1", "1")}
    tri = approximate("x >= 0 and y >= 0 and x + y <= 1", square, BoxLimits(max_depth=depth))
    assert F(tri["volume"]["cut"]["inner"]) <= F(1, 2) <= F(tri["volume"]["cut"]["outer"])
    cut = approximate("x >= 0 and y >= 0 and x + y <= 1 and x - y < 3/4", square, BoxLimits(max_depth=depth))
    area = F(1, 2) - F(1, 64)
    assert F(cut["volume"]["cut"]["inner"]) <= area <= F(cut["volume"]["cut"]["outer"])


def test_cut_volumes_round_outwards() -> None:
    # 3x + y < 1 covers 1/6 of the unit square: not a dyadic fraction, so the rounded volumes differ
    out = approximate("3*x + y < 1", {"x": ("0", "1"), "y": ("0", "1")}, BoxLimits(max_depth=1))
    inner, outer = F(out["volume"]["cut"]["inner"]), F(out["volume"]["cut"]["outer"])
    assert inner < F(1, 6) < outer and outer - inner < F(1, 1 << 60)


def test_affine_enclosure_wants_row_major_layouts() -> None:
    t = bernstein_coefficients(parse_polynomial("x^2 + x*y"), {"x": (F(0), F(1)), "y": (F(0), F(1))}, ["x", "y"])
    layouts = [(a, axis_layout(t.shape, a)) for a in range(2)]
    affine_enclosure(list(t.coeffs), layouts, 2)
    with pytest.raises(ValueError, match="row-major"):
        affine_enclosure(list(t.coeffs), layouts[::-1], 2)


def test_planes_of_slope_zero_that_hold_everywhere_are_left_out() -> None:
    # regression (review): x^2 - 1/4 has mean slope 0 along x on [-1, 1], so its outer plane was the
    # constant 1 > 0, written out as a halfspace without coefficients
    out = approximate("x^2 - 1/4 < 0 and y > 0", {"x": ("-1", "1"), "y": ("-1", "1")}, BoxLimits(max_depth=0))
    assert out["cuts"], out
    for cut in out["cuts"]:
        for h in (cut["inner"] or []) + cut["outer"]:
            assert h["coefficients"], cut
    assert F(out["volume"]["cut"]["outer"]) <= 2  # y > 0 still halves the box


def test_no_cuts_beyond_max_cut_axes() -> None:
    from cad.cuts import MAX_CUT_AXES

    names = [f"x{i}" for i in range(MAX_CUT_AXES + 1)]
    out = approximate(" + ".join(names) + " < 1/3", {v: ("-1", "1") for v in names}, BoxLimits(max_depth=3))
    assert out["undecided"] and out["cuts"] == []
    fewer = approximate(" + ".join(names[:-1]) + " < 1/3", {v: ("-1", "1") for v in names[:-1]}, BoxLimits(max_depth=3))
    assert fewer["cuts"]


def test_gap_order_refines_the_largest_gap_first() -> None:
    # with the same number of boxes written out, the gap order leaves a smaller gap than breadth first
    # (the disk's boundary boxes all have the same gap at one depth; a thin ellipse's do not). No time
    # budget: both runs end on the count of boxes written out (300 each), so no clock takes part
    formula, box = "x^2 + 40*y^2 < 1 and x + y < 1/2", {"x": ("-1", "1"), "y": ("-1", "1")}
    gap = approximate(formula, box, BoxLimits(max_depth=30, max_boxes=10 ** 6, max_output=300), order="gap")
    breadth = approximate(formula, box, BoxLimits(max_depth=30, max_boxes=10 ** 6, max_output=300), order="breadth")
    assert all(r["limits"]["time_budget"] is None and len(r["inner"]) + len(r["undecided"]) == 300
               for r in (gap, breadth))
    # the exact volume between the certified inner and outer parts, of the same 300 boxes each
    unresolved_gap = F(gap["volume"]["cut"]["outer"]) - F(gap["volume"]["cut"]["inner"])
    unresolved_breadth = F(breadth["volume"]["cut"]["outer"]) - F(breadth["volume"]["cut"]["inner"])
    assert unresolved_gap < unresolved_breadth
    # without cuts (a quantified formula) the gap order is breadth first
    q = "exists y: x^2 + y^2 < 1"
    a, b = (approximate(q, box, BoxLimits(max_depth=6), order=o) for o in ("gap", "breadth"))
    assert all(a[k] == b[k] for k in ("inner", "undecided", "volume", "boxes_examined"))


SLICE_CASES = [
    ("exists y: x^2 + y^2 < 1 and y > x/2", "x^2 + y^2 < 1 and y > x/2", {"x": ("-1", "1"), "y": ("-1", "1")}, 6),
    ("exists y: x*y > 1/3 and x + y < 3/2 or y^2 < x - 1/2", "x*y > 1/3 and x + y < 3/2 or y^2 < x - 1/2",
     {"x": ("-1", "2"), "y": ("-2", "2")}, 6),
    ("exists y, z: x1^2 + y^2 + z^2 < 1 and x2 - y*z > 0 and z < x1",
     "x1^2 + y^2 + z^2 < 1 and x2 - y*z > 0 and z < x1",
     {"x1": ("-1", "1"), "x2": ("-1/3", "1/2"), "y": ("-1", "1"), "z": ("-1", "1")}, 6),
]


@pytest.mark.parametrize("formula,matrix,box,depth", SLICE_CASES)
def test_slice_cuts_of_projections_hold_at_their_witness(formula: str, matrix: str, box: dict, depth: int) -> None:
    # the matrix itself holds at (x, witness) for every point x of a cut's inner part: a stronger check
    # than the projection's membership
    rnd = random.Random(formula)
    out = approximate(formula, box, BoxLimits(max_depth=depth, max_boxes=5000))
    m = parse_formula(matrix)
    names = out["variables"]
    assert out["cuts"] and all(c["outer"] == [] and set(c["witness"]) == set(out["quantified"]) for c in out["cuts"])
    checked = 0
    for cut in out["cuts"]:
        b = out["undecided"][cut["undecided"]]
        witness = {v: F(x) for v, x in cut["witness"].items()}
        assert all(F(box[v][0]) <= x <= F(box[v][1]) for v, x in witness.items())
        for _ in range(40):
            pt = _point_in(b, rnd, names)
            if _holds(cut["inner"], pt):
                assert evaluate_at(m, {**pt, **witness}), (formula, cut, pt)
                checked += 1
    assert checked
    vol = out["volume"]
    assert F(vol["inner"]) < F(vol["cut"]["inner"]) <= F(vol["cut"]["outer"]) == F(vol["outer"])


WITNESS_CASES = [
    ("exists y: x^2 + y^2 < 1 and y > x/2", "x^2 + y^2 < 1 and y > x/2", {"x": ("-1", "1"), "y": ("-1", "1")}, 6),
    ("exists y, z: x1^2 + y^2 + z^2 < 1 and x2 - y*z > 0 and z < x1",
     "x1^2 + y^2 + z^2 < 1 and x2 - y*z > 0 and z < x1",
     {"x1": ("-1", "1"), "x2": ("-1/3", "1/2"), "y": ("-1", "1"), "z": ("-1", "1")}, 6),
    ("exists y: y^2 = x and y > -1/2", "y^2 = x and y > -1/2", {"x": ("0", "1"), "y": ("-2", "2")}, 6),
    # non-dyadic quantified bounds, and the sign-change rule of one equation (the whole box, some point)
    ("exists y1: -x1*y1 + 3/7 = 0", "-x1*y1 + 3/7 = 0", {"x1": ("-5/2", "4"), "y1": ("-5/3", "-1/2")}, 6),
    ("exists y: x*y > 1/3 and y < 2/3", "x*y > 1/3 and y < 2/3", {"x": ("1/3", "3"), "y": ("-3/7", "1")}, 7),
]


@pytest.mark.parametrize("formula,matrix,box,depth", WITNESS_CASES)
def test_inner_boxes_of_projections_have_their_witness_box(formula: str, matrix: str, box: dict, depth: int) -> None:
    # every=True: the matrix holds on the whole inner box times the witness box, checked at random
    # rational points of both; every=False (an equation's sign certificate): some point of the witness
    # box completes each point of the inner box, checked by the CAD at the inner box's centre
    from cad.qe import qe

    rnd = random.Random(formula)
    out = approximate(formula, box, BoxLimits(max_depth=depth, max_boxes=5000))
    m = parse_formula(matrix)
    # every inner box has its witness, once
    assert out["witnesses"] and sorted(w["inner"] for w in out["witnesses"]) == list(range(len(out["inner"])))
    kinds = set()
    for w in out["witnesses"]:
        b = out["inner"][w["inner"]]
        kinds.add(w["every"])
        assert all(F(box[v][0]) <= F(lo) < F(hi) <= F(box[v][1]) for v, (lo, hi) in w["box"].items())
        if w["every"]:
            for _ in range(15):
                pt = {**_point_in(b, rnd, out["variables"]), **_point_in(w["box"], rnd, list(w["box"]))}
                assert evaluate_at(m, pt), (formula, w, pt)
        else:
            centre = {v: (F(b[v][0]) + F(b[v][1])) / 2 for v in out["variables"]}
            bounds = " and ".join(f"{lo} <= {v} and {v} <= {hi}" for v, (lo, hi) in w["box"].items())
            fixed = " and ".join(f"{v} = {c}" for v, c in centre.items())
            names = ", ".join([*out["variables"], *w["box"]])
            sentence = f"exists {names}: {fixed} and {bounds} and ({matrix})"
            assert qe(sentence).truth is True, (formula, w)
    assert kinds == ({False} if "=" in matrix.replace("<=", "").replace(">=", "") else {True})
    assert out["stats"]["sign_change_certificates"] == 0 or "y1" in out["quantified"]


def test_no_witnesses_without_quantifiers_or_for_universal_ones() -> None:
    assert approximate("x^2 + y^2 < 1", {"x": ("-1", "1"), "y": ("-1", "1")}, BoxLimits(max_depth=5))["witnesses"] == []
    forall = approximate("forall y: x^2 + y^2 < 3/2", {"x": ("-1", "1"), "y": ("-1", "1")}, BoxLimits(max_depth=5))
    assert forall["inner"] and forall["witnesses"] == []
    # forall y: p != 0 is decided by the sign rule of p = 0 in the complement: still no witness
    ne = approximate("forall y: x*y - 1/3 != 0", {"x": ("1", "2"), "y": ("-1", "1")}, BoxLimits(max_depth=5))
    assert ne["witnesses"] == []
    # a matrix true everywhere: the whole quantified box, every point
    true = approximate("exists y: x^2 + y^2 < 5", {"x": ("-1", "1"), "y": ("-1", "1")}, BoxLimits(max_depth=5))
    whole = {"box": {"y": ["-1", "1"]}, "every": True}
    assert true["witnesses"] == [{"inner": i, **whole} for i in range(len(true["inner"]))]

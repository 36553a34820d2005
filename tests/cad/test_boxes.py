"""Certified box approximation (cad.boxes) and the exact Bernstein layer (cad.bernstein).

Soundness is checked exactly: inner boxes must satisfy the formula at their corners and at random
rational interior points, and random feasible points must lie in the outer approximation.
"""

from __future__ import annotations

import json
import random
import time
from fractions import Fraction
from itertools import pairwise
from math import gcd
from pathlib import Path

import pytest
from flint import fmpq, fmpq_poly, fmpz_poly
from hypothesis import given, settings
from hypothesis import strategies as st

from cad.bernstein import (
    bernstein_coefficients,
    bernstein_to_poly,
    coefficient_range,
    corner_coefficients,
    evaluate_bernstein,
    split_tensor,
    true_coefficients,
)
from cad.boxes import BoxLimits, approximate, box_volume, certify_box, split_box
from cad.errors import FormulaSyntaxError, InvalidInputError, NotSupportedError
from cad.formula import And, Quantified, Rel, atoms, evaluate_at, parse_formula
from cad.poly import Poly
from cad.qe import qe
from models.scenarios import quadrotor_formula

ROOT = Path(__file__).resolve().parents[2]

PROBLEMS_PATH = ROOT / "benchmarks" / "problems.json"
# bounds for quantified variables the benchmark file leaves unbounded (the search needs a box for them)
QUANTIFIED_BOUNDS = {"quadratic_forall": {"x": ("-4", "4")}, "quadratic_exists": {"x": ("-4", "4")},
                     "vehicle_deg4_project": {"a3": ("-3/2", "5/2")}}
F = Fraction


# ---------------------------------------------------------------------------- helpers
def load_problems() -> list[dict]:
    """The repository's copy of the benchmark set: a missing file is a failure (FileNotFoundError)."""
    return json.loads(PROBLEMS_PATH.read_text())


def problem(name: str) -> dict:
    for p in load_problems():
        if p["name"] == name:
            return p
    raise AssertionError(f"problem {name} not in {PROBLEMS_PATH}")


def exact_box(box: dict) -> dict[str, tuple[Fraction, Fraction]]:
    # JSON numbers are decimals as written: -0.8 means -4/5
    return {v: (F(str(lo)), F(str(hi))) for v, (lo, hi) in box.items()}


def problem_box(p: dict) -> dict[str, tuple[Fraction, Fraction]]:
    box = exact_box(p["box"])
    for v, (lo, hi) in QUANTIFIED_BOUNDS.get(p["name"], {}).items():
        box[v] = (F(lo), F(hi))
    return box


def result_boxes(out: dict, key: str) -> list[dict[str, tuple[Fraction, Fraction]]]:
    return [{v: (F(b[v][0]), F(b[v][1])) for v in b if v != "approx"} for b in out[key]]


def corners(box: dict) -> list[dict[str, Fraction]]:
    pts = [{}]
    for v, (lo, hi) in box.items():
        pts = [dict(p, **{v: x}) for p in pts for x in (lo, hi)]
    return pts


def random_point(box: dict, rng: random.Random, den: int = 1009) -> dict[str, Fraction]:
    return {v: lo + (hi - lo) * F(rng.randint(0, den), den) for v, (lo, hi) in box.items()}


def contains(box: dict, point: dict) -> bool:
    return all(lo <= point[v] <= hi for v, (lo, hi) in box.items())


def univariate(p: Poly, y: str, point: dict[str, Fraction]) -> fmpz_poly:
    """p(point, y) as a primitive integer polynomial in y (same sign as p, up to a positive factor)."""
    coeffs = p.coefficients(y)
    top = max(coeffs)
    vals = [coeffs[k].evaluate(point) if k in coeffs else F(0) for k in range(top + 1)]
    return primitive(fmpq_poly([fmpq(c.numerator, c.denominator) for c in vals]).numer())


def primitive(q: fmpz_poly) -> fmpz_poly:
    """q divided by its (positive) content: Sturm sequences stay small and signs are unchanged."""
    c = q.content()
    return fmpz_poly([x // c for x in q.coeffs()]) if c > 1 else q


def closed_root_count(seq: list[fmpz_poly], a: Fraction, b: Fraction) -> int:
    """Distinct roots of seq[0] in [a, b] by Sturm's theorem."""
    def changes(x: Fraction) -> int:
        xq = fmpq(x.numerator, x.denominator)
        signs = [s for s in (q(xq) for q in seq) if s != 0]
        return sum(1 for u, w in pairwise(signs) if (u > 0) != (w > 0))
    at_a = seq[0](fmpq(a.numerator, a.denominator)) == 0
    return changes(a) - changes(b) + (1 if at_a else 0)


def sample_points(polys: list[fmpz_poly], lo: Fraction, hi: Fraction) -> list[Fraction]:
    """Rationals of [lo, hi] meeting every open interval between consecutive roots of the polys."""
    prod_ = fmpz_poly([1])
    for q in polys:
        if q.degree() > 0:
            prod_ *= q
    if prod_.degree() <= 0:
        return [lo, hi]
    sq = primitive(divmod(prod_, prod_.gcd(prod_.derivative()))[0])
    # Sturm sequence with pseudo-remainders scaled by positive factors only (signs are what count)
    seq = [sq, primitive(sq.derivative())]
    while seq[-1].degree() > 0:
        a, b = seq[-2], seq[-1]
        lead = b.coeffs()[-1]
        scale = abs(lead) ** (a.degree() - b.degree() + 1)
        r = -divmod(a * scale, b)[1]
        if r == 0:
            break
        seq.append(primitive(r))
    # bisect until every closed piece holds at most one root: then some endpoint separates any two roots
    points = {lo, hi}
    stack = [(lo, hi)]
    while stack:
        a, b = stack.pop()
        if closed_root_count(seq, a, b) > 1:
            m = (a + b) / 2
            points.add(m)
            stack += [(a, m), (m, b)]
    return sorted(points)


def holds_exists_strict(matrix, y: str, lo: Fraction, hi: Fraction, point: dict) -> bool:
    """exists y in [lo, hi]: matrix, for a conjunction of strict inequalities (an open set in y)."""
    polys = [univariate(r.poly, y, point) for r in atoms(matrix)]
    return any(evaluate_at(matrix, dict(point, **{y: s})) for s in sample_points(polys, lo, hi))


def holds_quadratic_forall(point: dict, lo: Fraction, hi: Fraction) -> bool:
    """forall x in [lo, hi]: x^2 + b x + c > 0 (convex: test the clipped vertex)."""
    b, c = point["b"], point["c"]
    x = min(max(-b / 2, lo), hi)
    return x * x + b * x + c > 0


def holds_quadratic_exists(point: dict, lo: Fraction, hi: Fraction) -> bool:
    """exists x in [lo, hi]: a x^2 + b x + c = 0, decided with rational arithmetic."""
    a, b, c = point["a"], point["b"], point["c"]
    q = lambda x: a * x * x + b * x + c  # noqa: E731
    if a == 0:
        return lo <= -c / b <= hi if b != 0 else c == 0
    if q(lo) * q(hi) <= 0:
        return True
    vertex = -b / (2 * a)
    return b * b - 4 * a * c >= 0 and lo <= vertex <= hi and a * q(lo) > 0


def membership(p: dict):
    """Exact membership test for the (possibly quantified) set of a benchmark problem."""
    f = parse_formula(p["formula"])
    box = problem_box(p)
    if not isinstance(f, Quantified):
        return lambda pt: evaluate_at(f, pt)
    y = f.variables[0]
    lo, hi = box[y]
    if p["name"] == "quadratic_forall":
        return lambda pt: holds_quadratic_forall(pt, lo, hi)
    if p["name"] == "quadratic_exists":
        return lambda pt: holds_quadratic_exists(pt, lo, hi)
    return lambda pt: holds_exists_strict(f.body, y, lo, hi, pt)


def check_soundness(out: dict, box: dict, holds, rng: random.Random, interior: int = 2, samples: int = 300,
                    max_inner: int = 400) -> None:
    free = {v: box[v] for v in out["variables"]}
    inner = result_boxes(out, "inner")
    undecided = result_boxes(out, "undecided")
    for b in rng.sample(inner, min(len(inner), max_inner)):
        for pt in corners(b) + [random_point(b, rng) for _ in range(interior)]:
            assert holds(pt), f"inner box {b} contains the infeasible point {pt}"
    outer = inner + undecided
    for _ in range(samples):
        pt = random_point(free, rng)
        if holds(pt):
            assert any(contains(b, pt) for b in outer), f"feasible point {pt} outside the outer approximation"
    # exact volumes agree with the boxes
    assert sum((box_volume(b) for b in inner), F(0)) == F(out["volume"]["inner"])
    assert sum((box_volume(b) for b in undecided), F(0)) == F(out["volume"]["undecided"])


def homogenized(p: Poly, names: list[str]) -> tuple[list[tuple[int, tuple[int, ...]]], int]:
    """Integer terms of q^deg * lcm * p(X/q) for fast exact grid evaluation."""
    deg = p.degree()
    den = 1
    for c in p.terms.values():
        den = den * c.denominator // gcd(den, c.denominator)
    terms = []
    for mono, c in p.terms.items():
        e = dict(mono)
        terms.append((int(c * den), tuple(e.get(v, 0) for v in names)))
    return terms, deg


def is_conjunction(f) -> bool:
    return isinstance(f, Rel) or (isinstance(f, And) and all(is_conjunction(a) for a in f.args))


def grid_count(formula: str, box: dict, n: int) -> tuple[int, list[tuple[Fraction, Fraction]]]:
    """Feasible cell centres of an n x n grid (exact integer arithmetic) and the feasible points."""
    f = parse_formula(formula)
    assert is_conjunction(f), "grid counting reads the formula as a conjunction of its atoms"
    names = list(box)
    (x0, x1), (y0, y1) = box[names[0]], box[names[1]]
    rels = [(homogenized(r.poly, names), r.op) for r in atoms(f)]
    # centre (i + 1/2)/n scaled: x = (x0 * 2n + (2i + 1)(x1 - x0)) / (2n); use a common denominator Q
    Q = 2 * n * x0.denominator * x1.denominator * y0.denominator * y1.denominator
    feasible = []
    for i in range(n):
        X = int((x0 + (x1 - x0) * F(2 * i + 1, 2 * n)) * Q)
        for j in range(n):
            Y = int((y0 + (y1 - y0) * F(2 * j + 1, 2 * n)) * Q)
            ok = True
            for (terms, deg), op in rels:
                v = sum(c * X ** e[0] * Y ** e[1] * Q ** (deg - e[0] - e[1]) for c, e in terms)
                if not ((v > 0) if op == ">" else (v >= 0) if op == ">=" else (v < 0) if op == "<"
                        else (v <= 0) if op == "<=" else (v == 0) if op == "=" else (v != 0)):
                    ok = False
                    break
            if ok:
                feasible.append((F(X, Q), F(Y, Q)))
    return len(feasible), feasible


# ---------------------------------------------------------------------------- Bernstein properties
small_coeff = st.fractions(min_value=-5, max_value=5, max_denominator=6)
variables_st = st.lists(st.sampled_from(["x", "y", "z"]), min_size=1, max_size=3, unique=True)


@st.composite
def poly_and_box(draw):
    names = draw(variables_st)
    terms = {}
    for _ in range(draw(st.integers(1, 5))):
        mono = tuple(sorted((v, e) for v in names if (e := draw(st.integers(0, 3)))))
        terms[mono] = draw(small_coeff)
    p = Poly(terms)
    box = {}
    for v in names:
        lo = draw(st.fractions(min_value=-3, max_value=3, max_denominator=7))
        w = draw(st.fractions(min_value=F(1, 7), max_value=4, max_denominator=7))
        box[v] = (lo, lo + w)
    return p, box, names


def points_in(box: dict, data, count: int = 3) -> list[dict[str, Fraction]]:
    pts = []
    for _ in range(count):
        pts.append({v: lo + (hi - lo) * data.draw(st.fractions(min_value=0, max_value=1, max_denominator=50))
                    for v, (lo, hi) in box.items()})
    return pts


@settings(max_examples=60, deadline=None)
@given(poly_and_box())
def test_corner_coefficients_are_exact_values(pb):
    p, box, names = pb
    t = bernstein_coefficients(p, box, names)
    for corner, value in corner_coefficients(t).items():
        assert value == p.evaluate(dict(zip(t.variables, corner, strict=True)))


@settings(max_examples=60, deadline=None)
@given(poly_and_box(), st.data())
def test_coefficients_enclose_the_range(pb, data):
    p, box, names = pb
    t = bernstein_coefficients(p, box, names)
    lo, hi = coefficient_range(t)
    assert lo == min(true_coefficients(t)) and hi == max(true_coefficients(t))
    for pt in points_in(box, data):
        v = p.evaluate(pt)
        assert lo <= v <= hi
        assert evaluate_bernstein(t, pt) == v


@settings(max_examples=60, deadline=None)
@given(poly_and_box(), st.data())
def test_splitting_preserves_the_polynomial(pb, data):
    p, box, names = pb
    t = bernstein_coefficients(p, box, names)
    assert bernstein_to_poly(t) == p
    var = data.draw(st.sampled_from(names))
    left, right = split_tensor(t, var)
    halves = split_box(box, var)
    for half, hbox in zip((left, right), halves, strict=True):
        assert dict(zip(half.variables, half.box, strict=True)) == hbox
        assert bernstein_to_poly(half) == p
        direct = bernstein_coefficients(p, hbox, names)
        assert true_coefficients(half) == true_coefficients(direct)
        for pt in points_in(hbox, data, 2):
            assert evaluate_bernstein(half, pt) == p.evaluate(pt)
    # nested split: de Casteljau twice equals the direct expansion on the quarter box
    var2 = data.draw(st.sampled_from(names))
    quarter = split_tensor(left, var2)[1]
    qbox = split_box(halves[0], var2)[1]
    assert true_coefficients(quarter) == true_coefficients(bernstein_coefficients(p, qbox, names))


@settings(max_examples=60, deadline=None)
@given(poly_and_box(), st.sampled_from(["<", "<=", ">", ">=", "=", "!="]), st.data())
def test_certify_box_is_sound(pb, op, data):
    p, box, names = pb
    text = f"{p} {op} 0"
    f = parse_formula(text)
    verdict = certify_box(text, box)
    if verdict is None:
        return
    for pt in corners(box) + points_in(box, data):
        assert evaluate_at(f, pt) == verdict


def test_bernstein_of_a_known_polynomial():
    x = Poly.var("x")
    t = bernstein_coefficients(x * x - 1, {"x": (F(-1), F(2))})
    assert true_coefficients(t) == [F(0), F(-3), F(3)]
    assert coefficient_range(t) == (F(-3), F(3))
    left, right = split_tensor(t, "x")
    assert true_coefficients(left) == [F(0), F(-3, 2), F(-3, 4)]
    assert left.box == ((F(-1), F(1, 2)),)


# ---------------------------------------------------------------------------- soundness on the benchmarks
def benchmark_names(quantified: bool) -> list[str]:
    """Names of the benchmark problems with (or without) quantifiers, read when the tests are collected
    (a missing file is a collection error)."""
    return [p["name"] for p in load_problems() if isinstance(parse_formula(p["formula"]), Quantified) == quantified]


# depth per problem: enough for a non-empty inner set, small enough for a fast test (default 13)
SOUNDNESS_DEPTH = {"dabbene_henrion_2d": 14, "vehicle_chapter_deg3_2d": 14, "quadratic_forall": 12,
                   "quadratic_exists": 10, "vehicle_deg4_project": 11}


@pytest.mark.parametrize("name", benchmark_names(quantified=False))
def test_soundness_quantifier_free_problems(name):
    p = problem(name)
    box = problem_box(p)
    out = approximate(p["formula"], box, BoxLimits(max_depth=SOUNDNESS_DEPTH.get(name, 13), max_boxes=40000))
    assert out["inner"], "expected a non-empty inner approximation"
    assert out["quantified"] == [] and out["variables"] == list(box)
    check_soundness(out, box, membership(p), random.Random(name))


@pytest.mark.parametrize("name", benchmark_names(quantified=True))
def test_soundness_quantified_problems(name):
    # a quantified problem added to the benchmark set needs bounds for its quantified variables here
    assert name in QUANTIFIED_BOUNDS, f"no bounds for the quantified variables of {name} in QUANTIFIED_BOUNDS"
    p = problem(name)
    box = problem_box(p)
    out = approximate(p["formula"], box, BoxLimits(max_depth=SOUNDNESS_DEPTH.get(name, 11), max_boxes=20000))
    assert out["quantified"] and set(out["variables"]) == set(p["variables"])
    assert out["inner"], "expected a non-empty inner approximation of the projection"
    check_soundness(out, box, membership(p), random.Random(name), interior=1, samples=120, max_inner=60)


@pytest.mark.parametrize("name", ["dabbene_henrion_2d", "vehicle_chapter_deg3_2d"])
def test_agrees_with_the_cad_cells(name):
    p = problem(name)
    box = problem_box(p)
    res = qe(p["formula"], variables=p["variables"])  # no budget: both are solved in well under a second
    out = approximate(p["formula"], box, BoxLimits(max_depth=12))
    rng = random.Random(name)
    inner_points = [pt for b in result_boxes(out, "inner") for pt in corners(b) + [random_point(b, rng)]]
    assert all(res.contains(inner_points)), "an inner box point is outside the CAD solution set"
    samples = [random_point(box, rng) for _ in range(300)]
    outer = result_boxes(out, "inner") + result_boxes(out, "undecided")
    for pt, inside in zip(samples, res.contains(samples), strict=True):
        if inside:
            assert any(contains(b, pt) for b in outer), f"CAD point {pt} outside the outer approximation"


def test_equation_projection_uses_sign_changes():
    # exists x in [-4, 4]: a x^2 + b x + c = 0 is never true on a full box: inner boxes come from
    # sign changes of the polynomial between quantified pieces (intermediate values) and Miranda faces
    p = problem("quadratic_exists")
    out = approximate(p["formula"], problem_box(p), BoxLimits(max_depth=8, max_boxes=4000))
    stats = out["stats"]
    assert out["inner"] and stats["miranda_certificates"] + stats["sign_change_certificates"] == len(out["inner"])
    two = approximate("exists u, v: u - x = 0 and v^2 - y = 0", {"x": (0, 1), "y": (F(1, 4), 1),
                                                                 "u": (-1, 2), "v": (0, 2)}, BoxLimits(max_depth=6))
    assert two["stats"]["miranda_certificates"] > 0 and F(two["volume"]["ratio"]) == 1


def test_boxes_are_disjoint_and_inside_the_box():
    p = problem("dabbene_henrion_2d")
    box = problem_box(p)
    out = approximate(p["formula"], box, BoxLimits(max_depth=9))
    boxes = result_boxes(out, "inner") + result_boxes(out, "undecided")
    for b in boxes:
        assert all(box[v][0] <= lo < hi <= box[v][1] for v, (lo, hi) in b.items())
    for i, b in enumerate(boxes):
        for c in boxes[i + 1:]:
            assert any(b[v][1] <= c[v][0] or c[v][1] <= b[v][0] for v in b), f"{b} overlaps {c}"
    assert F(out["volume"]["inner"]) + F(out["volume"]["undecided"]) <= box_volume(box)
    assert out["volume"]["approx"]["ratio"] == pytest.approx(float(F(out["volume"]["ratio"])))
    # vertex test: boxes whose corners disagree certainly meet the boundary
    assert 0 < out["stats"]["undecided_proven_mixed"] <= out["stats"]["undecided_boxes"] == len(out["undecided"])
    # without a budget the vertex test sees every undecided box; the first inner box's time is recorded,
    # and a certified-empty set has none
    assert out["stats"]["undecided_checked_mixed"] == len(out["undecided"])
    assert isinstance(out["stats"]["first_inner_seconds"], float)
    empty = approximate("x^2 + y^2 < -1", {"x": (0, 1), "y": (0, 1)}, BoxLimits(max_depth=4))
    assert not empty["inner"] and empty["stats"]["first_inner_seconds"] is None
    first = out["inner"][0]
    for v in box:
        assert first["approx"][v] == [float(F(first[v][0])), float(F(first[v][1]))]


# ---------------------------------------------------------------------------- convergence
@pytest.mark.parametrize("name", ["dabbene_henrion_2d", "vehicle_chapter_deg3_2d"])
def test_convergence_to_the_exact_area(name):
    p = problem(name)
    box = problem_box(p)
    n = 160
    count, feasible = grid_count(p["formula"], box, n)
    f = parse_formula(p["formula"])
    names = list(box)
    assert all(evaluate_at(f, {names[0]: x, names[1]: y}) for x, y in feasible[::97])
    cell = box_volume(box) / (n * n)
    estimate = count * cell
    ratios, inners, outs = [], [], []
    for depth in range(8, 23, 2):
        out = approximate(p["formula"], box, BoxLimits(max_depth=depth, max_boxes=10 ** 6))
        assert out["stopped_by"] in ("max_depth", "complete")
        ratios.append(F(out["volume"]["ratio"]))
        inners.append(F(out["volume"]["inner"]))
        outs.append(F(out["volume"]["outer"]))
        if ratios[-1] > F(95, 100):
            break
    assert ratios == sorted(ratios) and inners == sorted(inners) and outs == sorted(outs, reverse=True)
    assert ratios[-1] > F(95, 100), f"ratio only reached {float(ratios[-1])}"
    # exact counting on the grid: inner points are feasible, feasible points are in the outer set
    inner_boxes, undecided = result_boxes(out, "inner"), result_boxes(out, "undecided")
    in_inner = 0
    for x, y in feasible:
        pt = {names[0]: x, names[1]: y}
        hit = any(contains(b, pt) for b in inner_boxes)
        in_inner += hit
        assert hit or any(contains(b, pt) for b in undecided)
    assert in_inner > 0.93 * count
    # the certified area approaches the sampled area (grid error ~ perimeter * cell side)
    assert inners[-1] <= estimate * F(102, 100)
    assert inners[-1] >= estimate * F(93, 100)
    assert abs(inners[-1] - estimate) < abs(inners[0] - estimate)


def test_ratio_same_for_both_orders_and_split_rules_converge():
    p = problem("vehicle_chapter_deg3_2d")
    box = problem_box(p)
    a = approximate(p["formula"], box, BoxLimits(max_depth=12), order="breadth")
    b = approximate(p["formula"], box, BoxLimits(max_depth=12), order="mixed")
    assert a["volume"] == b["volume"] and a["boxes_examined"] == b["boxes_examined"]
    c = approximate(p["formula"], box, BoxLimits(max_depth=16), split="widest")
    assert F(c["volume"]["ratio"]) > F(9, 10)


# ---------------------------------------------------------------------------- Boolean structure, relations
BOX2 = {"x": (F(-2), F(2)), "y": (F(-2), F(2))}


@pytest.mark.parametrize("text", [
    "x^2 + y^2 < 1 or (x > 1 and y < -1/2)",
    "not (x*y > 1/4) and x^2 + y^2 <= 3",
    "x > 0 implies y^2 < x",
    "(x + y > 0) iff (x - y^3 < 1/2)",
    "x^2 - y != 0 and 4 - x^2 - y^2 >= 0",
    "true and x^3 - x*y > -1",
])
def test_boolean_combinations_are_sound(text):
    out = approximate(text, BOX2, BoxLimits(max_depth=11))
    f = parse_formula(text)
    assert out["inner"]
    check_soundness(out, BOX2, lambda pt: evaluate_at(f, pt), random.Random(text), samples=200)


def test_equations_are_never_inner_but_covered():
    out = approximate("x^2 + y^2 = 1", BOX2, BoxLimits(max_depth=12))
    assert out["inner"] == [] and out["undecided"]
    undecided = result_boxes(out, "undecided")
    for pt in [(F(3, 5), F(4, 5)), (F(-4, 5), F(3, 5)), (F(1), F(0)), (F(5, 13), F(-12, 13))]:
        assert any(contains(b, {"x": pt[0], "y": pt[1]}) for b in undecided)
    assert F(out["volume"]["undecided"]) < F(1)
    ne = approximate("x^2 + y^2 != 1", BOX2, BoxLimits(max_depth=10))
    assert F(ne["volume"]["ratio"]) > F(9, 10)


def test_trivial_formulas():
    out = approximate("x^2 + 2 > 0", {"x": ("-1", "1")})
    assert out["stopped_by"] == "complete" and out["volume"]["ratio"] == "1"
    assert out["inner"] == [{"x": ["-1", "1"], "approx": {"x": [-1.0, 1.0]}}]
    none = approximate("x^2 + y^2 < -1", {"x": ("-1", "1"), "y": ("0", "1/3")})
    assert none["inner"] == [] and none["undecided"] == [] and none["volume"]["inner"] == "0"
    assert approximate("false", {"x": (0, 1)})["volume"]["outer"] == "0"
    # a box variable absent from the formula is a free dimension
    extra = approximate("x >= 1/2", {"x": ("0", "1"), "z": ("0", "3")}, BoxLimits(max_depth=3))
    assert extra["volume"]["inner"] == "3/2" and extra["variables"] == ["x", "z"]


def test_forall_and_exists_in_boolean_positions():
    box = {"u": (F(-2), F(2)), "y": (F(-1), F(1))}
    out = approximate("u > 0 and exists y: y^2 < u - 1", box, BoxLimits(max_depth=10))
    inner = result_boxes(out, "inner")
    assert inner and all(b["u"][0] >= 1 for b in inner)  # exists y in [-1, 1]: y^2 < u - 1  iff  u > 1
    assert out["quantified"] == ["y"] and out["quantifier"] == "exists"
    forall = approximate("forall y: y^2 < u", box, BoxLimits(max_depth=10))
    assert forall["quantifier"] == "forall"
    assert all(b["u"][0] > 1 for b in result_boxes(forall, "inner"))
    assert any(contains(b, {"u": F(3, 2)}) for b in result_boxes(forall, "inner"))
    # the negation of an existential is universal
    neg = approximate("not exists y: y^2 >= u", box, BoxLimits(max_depth=10))
    assert neg["quantifier"] == "forall" and neg["volume"] == forall["volume"]


# ---------------------------------------------------------------------------- limits, progress, errors
def test_limits_stop_refinement_and_are_reported():
    p = problem("dabbene_henrion_2d")
    box = problem_box(p)
    out = approximate(p["formula"], box, BoxLimits(max_depth=30, max_boxes=500))
    assert out["stopped_by"] == "max_boxes" and out["boxes_examined"] <= 502
    assert out["stats"]["boxes_decided"] > 0 and out["stats"]["boxes_decided_per_second"] > 0
    for cap in (1, 2, 37, 300):
        # at most max_output boxes are written out, and the search stops as soon as one more could not be
        few = approximate(p["formula"], box, BoxLimits(max_depth=30, max_boxes=10 ** 6, max_output=cap))
        written = len(few["inner"]) + len(few["undecided"])
        assert few["stopped_by"] == "max_output" and written == cap and few["limits"]["max_output"] == cap
    tol = approximate(p["formula"], box, BoxLimits(max_depth=30, max_boxes=10 ** 6, tolerance=F(1, 20)))
    assert tol["stopped_by"] == "tolerance"
    assert F(tol["volume"]["undecided"]) <= F(1, 20) * F(tol["volume"]["box"])
    # without its time budget this search runs for hours; the stop is measured in CPU time, which a loaded
    # machine does not inflate (the budget itself is wall-clock, so a loaded machine only stops it sooner)
    calls = []
    cpu = time.process_time()
    timed = approximate(p["formula"], box, BoxLimits(max_depth=60, max_boxes=10 ** 9), progress=calls.append,
                        time_budget=0.3)
    assert timed["stopped_by"] == "time_budget"
    assert time.process_time() - cpu < 30
    assert calls and set(calls[-1]) >= {"boxes_decided", "inner_volume", "undecided_volume", "elapsed"}
    assert calls[-1]["inner_volume"] == pytest.approx(timed["volume"]["approx"]["inner"])


class _FakeClock:
    """A clock that advances by ``tick`` per reading; the test charges ``cost`` more per output box made,
    so that the time the output takes is part of the run, in the clock's own units and not the machine's."""

    def __init__(self, tick: float, cost: float):
        self.now, self.tick, self.cost = 0.0, tick, cost

    def perf_counter(self) -> float:
        self.now += self.tick
        return self.now


@pytest.mark.parametrize("order", ["mixed", "breadth"])
def test_time_budget_covers_the_output(monkeypatch, order):
    # the output of the undecided boxes, built after the search stops, used to come on top of the budget
    # (13 s over a 40 s budget for 50,000 boxes in 4 dimensions); the search now stops early enough
    # for it, at the cost per box it measured on the inner boxes
    import cad.boxes as boxes_module

    clock = _FakeClock(tick=1e-4, cost=1e-3)
    monkeypatch.setattr(boxes_module, "time", clock)
    node_box = boxes_module._Search._node_box

    def costly(self, node):
        clock.now += clock.cost
        return node_box(self, node)

    monkeypatch.setattr(boxes_module._Search, "_node_box", costly)
    p = problem("dabbene_henrion_2d")
    budget = 1.0
    out = approximate(p["formula"], problem_box(p), BoxLimits(max_depth=60, max_boxes=10 ** 9), time_budget=budget,
                      order=order)
    assert out["stopped_by"] == "time_budget"
    # the output is large against the budget: without the reserve the run would end a third past it
    assert len(out["undecided"]) * clock.cost > budget / 3
    assert clock.now <= budget
    # the reserve left no time for the vertex statistic: it looked at the clock once and stopped
    assert out["stats"]["undecided_checked_mixed"] == 0


@pytest.mark.parametrize("formula,box,error", [
    ("x + y > 0", {"x": (0, 1)}, InvalidInputError),
    ("x > 0", {"x": (1, 1)}, InvalidInputError),
    ("x > 0", {"x": ("2", "1/2")}, InvalidInputError),
    ("x > 0", {"x": ("a", "1")}, InvalidInputError),
    ("x > 0", {"x": (0, float("inf"))}, InvalidInputError),
    ("exists y: x > y", {"x": (0, 1)}, InvalidInputError),
    ("forall y: exists z: y < z", {"y": (0, 1), "z": (0, 1)}, NotSupportedError),
    ("x > 0 and exists x: x < 1", {"x": (0, 1)}, NotSupportedError),
    ("approx > 0", {"approx": (0, 1)}, InvalidInputError),
    ("x >", {"x": (0, 1)}, FormulaSyntaxError),
])
def test_invalid_inputs(formula, box, error):
    with pytest.raises(error):
        approximate(formula, box)


def test_invalid_options():
    with pytest.raises(InvalidInputError):
        approximate("x > 0", {"x": (0, 1)}, BoxLimits(max_depth=-1))
    with pytest.raises(InvalidInputError):
        approximate("x > 0", {"x": (0, 1)}, BoxLimits(tolerance=F(3, 2)))
    with pytest.raises(InvalidInputError):
        approximate("x > 0", {"x": (0, 1)}, split="random")
    with pytest.raises(InvalidInputError):
        approximate("x > 0", {"x": (0, 1)}, time_budget=0)


def test_box_values_are_exact():
    out = approximate("x < 1/2", {"x": [-0.8, "5/8"]}, BoxLimits(max_depth=3))
    assert F(out["volume"]["box"]) == F(5, 8) + F(4, 5)
    first = out["inner"][0]
    assert first["x"][0] == "-4/5" and first["approx"]["x"][0] == -0.8  # the decimal -0.8 is -4/5
    assert F(first["x"][1]) == F(-4, 5) + (F(5, 8) + F(4, 5)) / 2  # the first cut is the exact midpoint


# ---------------------------------------------------------------------------- scale
@pytest.mark.slow
def test_quadrotor_five_free_control_points():
    # bounded by max_boxes, not by a clock: the same boxes on every machine (about 7 s on 2 cores)
    formula, box = quadrotor_formula(5)
    out = approximate(formula, box, BoxLimits(max_depth=60, max_boxes=12000))
    assert out["stopped_by"] in ("max_boxes", "max_depth", "complete")
    assert out["inner"], "no certified inner box for the 5-point quadrotor problem"
    assert len(out["variables"]) == 5 and out["stats"]["polynomials"] > 30
    f = parse_formula(formula)
    rng = random.Random(5)
    for b in rng.sample(result_boxes(out, "inner"), min(40, len(out["inner"]))):
        for pt in corners(b) + [random_point(b, rng) for _ in range(3)]:
            assert evaluate_at(f, pt)


def test_a_quantified_axis_at_an_equations_face_is_not_halved_without_end():
    # regression (review): y2 = -1 holds only on the face y2 = -1 of the quantified box, so one half of
    # each split piece is false and the piece count never grew; the depth limit was checked on the
    # shallowest quantified axis (y1, never split), and y2 was halved until its width overflowed a float
    out = approximate("exists y1, y2: x1 - y1 >= 0 and y2 = -1", {"x1": ("0", "1"), "y1": ("0", "1"),
                                                                   "y2": ("-1", "1/2")}, BoxLimits(max_depth=6))
    assert out["stopped_by"] == "max_depth" and F(out["volume"]["outer"]) == 1
    assert F(out["volume"]["inner"]) > F(9, 10)  # every x1 in [0, 1] has y1 = 0, y2 = -1

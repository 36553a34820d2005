"""Gauss elimination by linear equations: exists v: (a*v + b = 0 and phi) is phi[v := -b/a] when a
never vanishes (and dually under forall).

The eliminated formula is compared with the quantified one at random rational points by z3 (no
CAD involved), and the engine's sets with z3 as well.
"""

from __future__ import annotations

import sys
from fractions import Fraction
from pathlib import Path

import pytest
from hypothesis import HealthCheck, event, given, reject, settings
from hypothesis import strategies as st

sys.path.insert(0, str(Path(__file__).resolve().parent))

from oracle import assert_same_set, decide, grid_points  # noqa: E402

from cad.errors import BudgetExceededError  # noqa: E402
from cad.formula import And, Rel, evaluate_at, parse_formula, parse_polynomial, to_text  # noqa: E402
from cad.gauss import eliminate_linear  # noqa: E402
from cad.preprocess import prenex, to_nnf  # noqa: E402
from cad.qe import qe  # noqa: E402

F = Fraction


def _eliminate(text: str):
    blocks, matrix = prenex(to_nnf(parse_formula(text)))
    return eliminate_linear(blocks, matrix)


def _agrees_with_z3(text: str, free: list[str], seed: int, n: int = 40) -> None:
    """The eliminated sentence, evaluated exactly, against z3 on the quantified one."""
    blocks, matrix, gone = _eliminate(text)
    assert gone, text
    f = parse_formula(text)
    for pt in grid_points(free, n, seed):
        want = decide(f, pt)
        if want is None:
            continue
        if blocks:
            got = decide(parse_formula(" ".join(f"{k} {', '.join(vs)}:" for k, vs in blocks) + " " +
                                       to_text(matrix)), pt)
        else:
            got = evaluate_at(matrix, dict(pt))
        assert got in (None, want), (text, pt, got, want)


def test_an_equation_with_a_constant_coefficient():
    blocks, matrix, gone = _eliminate("exists x: 2*x - y = 0 and x^2 < 1")
    assert (blocks, gone) == ([], ["x"])
    assert evaluate_at(matrix, {"y": F(1)}) and not evaluate_at(matrix, {"y": F(2)})


def test_a_negative_coefficient_reverses_relations_of_odd_degree():
    # the parser scales 3*x - y = 0 to a positive leading coefficient: build -3*x + y = 0 by hand.
    # x = y/3: x^3 > 1 becomes (-3)^3 * ((y/3)^3 - 1) = 27 - y^3, reversed (a < 0, degree 3): 27 - y^3 < 0;
    # x^2 < 4 becomes 9 * (y^2/9 - 4) = y^2 - 36 < 0, kept (degree 2)
    equation = Rel(parse_polynomial("-3*x + y"), "=")
    cubic, square = Rel(parse_polynomial("x^3 - 1"), ">"), Rel(parse_polynomial("x^2 - 4"), "<")
    blocks, matrix, gone = eliminate_linear([("exists", ["x"])], And((equation, cubic, square)))
    assert (blocks, gone) == ([], ["x"])
    assert [evaluate_at(matrix, {"y": F(k)}) for k in range(-7, 8)] == [3 < k < 6 for k in range(-7, 8)]


def test_a_coefficient_that_never_vanishes():
    # the complex product of the chapter-free benchmark edge_square_product: x1^2 + 1 > 0 everywhere
    text = "exists x1, x2: y = x1*(x1*x2 - x) + x2 and 0 <= x1 <= 2 and 2 <= x2 <= 4 and -1 <= x1*x2 - x <= 1"
    blocks, matrix, gone = _eliminate(text)
    assert gone == ["x2"] and blocks == [("exists", ["x1"])]
    _agrees_with_z3(text, ["x", "y"], 2, n=25)


def test_a_coefficient_that_may_vanish_is_not_used():
    for text in ("exists x: y*x - 1 = 0 and x > 0", "exists x: (y^2 - 1)*x + 1 = 0 and x > 0",
                 "exists x: (y^2 - z^2 + 1)*x = 1 and x > 0", "exists x: x^2 - y = 0 and x > 0"):
        blocks, matrix, gone = _eliminate(text)
        assert gone == [], text


def test_the_dual_under_forall():
    text = "forall x: x - y != 0 or x^3 > 1"
    blocks, matrix, gone = _eliminate(text)
    assert (blocks, gone) == ([], ["x"])
    _agrees_with_z3(text, ["y"], 3)
    # an equation under forall is no pivot
    assert _eliminate("forall x: x - y = 0 or x > 1")[2] == []


def test_only_the_innermost_block_and_a_chain_of_equations():
    text = "forall b: exists c, d: c - a - b = 0 and d - 2*c = 0 and d*b > a"
    blocks, matrix, gone = _eliminate(text)
    assert sorted(gone) == ["c", "d"] and blocks == [("forall", ["b"])]
    # by hand: d = 2*(a + b), so 2*b^2 + 2*a*b - a > 0 for every b: discriminant 4*a^2 + 8*a < 0
    res = qe(text, variables=["a"], options={"time_budget": 600})
    assert res.stats["eliminated_by_equations"] == gone
    pts = [{"a": F(k, 4)} for k in range(-12, 5)]
    assert res.contains(pts) == [F(-2) < p["a"] < 0 for p in pts]


def test_the_pivot_has_the_fewest_terms():
    _, matrix, gone = _eliminate("exists x, y: x + y + z + w = 0 and y - 2*z = 0 and x*y > 1")
    assert gone[0] == "y"


def test_the_engine_reports_what_it_eliminated_and_agrees_with_z3():
    text = "exists x1, x2: y = x1*(x1*x2 - x) + x2 and 0 <= x1 <= 2 and 2 <= x2 <= 4 and -1 <= x1*x2 - x <= 1"
    res = qe(text, variables=["x", "y"], options={"time_budget": 600})
    assert res.stats["eliminated_by_equations"] == ["x2"]
    assert "x2" not in res.stats["variable_order"]
    pts = grid_points(["x", "y"], 30, 4) + [{"x": F(0), "y": F(3)}, {"x": F(-1), "y": F(5)}]
    assert_same_set(parse_formula(text), [res], pts)


_coefficient = st.sampled_from(["1", "-2", "1/3", "y^2 + 1", "-(z^2 + 2)", "y^2*z^2 + 3", "-1 - y^4"])
_term = st.sampled_from(["y", "z", "y*z", "y^2 - z", "1", "-3", "z^3"])
_relation = st.sampled_from(["x > {}", "x^2 < {}", "x*y >= {}", "x^3 - x <= {}", "x^2 - {} != 0", "x + z = {}"])


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_coefficient, _term, st.lists(st.tuples(_relation, _term), min_size=1, max_size=3), st.booleans(),
       st.integers(0, 10**6))
def test_random_eliminations_agree_with_z3(a, b, rels, universal, seed):
    others = [r.format(f"({t})") for r, t in rels]
    if universal:
        text = f"forall x: ({a})*x + ({b}) != 0 or " + " or ".join(others)
    else:
        text = f"exists x: ({a})*x + ({b}) = 0 and " + " and ".join(others)
    event("forall" if universal else "exists")
    _agrees_with_z3(text, ["y", "z"], seed, n=10)
    try:
        res = qe(text, variables=["y", "z"], options={"time_budget": 5.0})
    except BudgetExceededError:
        reject()
    assert_same_set(parse_formula(text), [res], grid_points(["y", "z"], 10, seed))


@pytest.mark.parametrize("a, used", [("3", True), ("-1/2", True), ("y^2 + 1", True), ("-y^2*z^4 - 2", True),
                                     ("y^2 - 1", False), ("y + 1", False), ("y^2", False), ("y^2 + z^2", False)])
def test_a_coefficient_is_used_when_its_terms_fix_its_sign(a, used):
    assert _eliminate(f"exists x: ({a})*x + 1 = 0 and x > 0")[2] == (["x"] if used else [])


# ---------------------------------------------------------------------------- a sign fixed by the context
@pytest.mark.parametrize("text, used", [
    ("exists x: y > 0 and y*x - 1 = 0 and x^2 < 4*z", True),
    ("exists x: y < 0 and y*x - 1 = 0 and x^3 < z", True),               # a < 0: odd degrees reversed
    ("exists x: y != 0 and y^2*x - z = 0 and x > 1", True),               # an even power of y != 0
    ("exists x: y != 0 and y*x - z = 0 and x > 1", False),                # y's sign unknown, odd power
    ("exists x: y^2 > 1 and y*x - z = 0 and x > 1", False),               # y^2 > 1 does not fix y's sign
    ("exists x: (y > 0 or z > 0) and y*x - z = 0 and x > 1", False),      # not a conjunct
    ("exists x: y - x > 0 and y*x - z = 0 and x > 1", False),             # the context must not mention x
    ("forall x: y > 0 and (y*x - z != 0 or x^2 <= 1)", True),
    ("forall x: y > 0 and (y*x - z != 0 or x^2 <= 1) and (x > z or x < 1)", False),  # two conjuncts with x
    # a disjunct without x fixes signs by its negation (forall x: (D or psi) is D or forall x: psi)
    ("forall x: y <= 0 or y*x - z != 0 or x^2 <= 1", True),              # not (y <= 0): y > 0
    ("forall x: y >= 0 or y*x - z != 0 or x^3 <= z", True),              # y < 0: odd degrees reversed
    ("forall x: z > 0 and (y <= 0 or y*x - z != 0 or x^2 <= z)", True),  # with a conjunct of the context
    ("forall x: y < 0 or y*x - z != 0 or x^2 <= 1", False),               # not (y < 0) leaves y = 0
    ("forall x: y = 0 or y^2*x - z != 0 or x > 1", True),                 # y != 0: an even power
    ("forall x: y = 0 or y*x - z != 0 or x > 1", False),                  # y != 0, an odd power
    ("exists x: y <= 0 and y*x - z = 0 and x > 1", False),                # exists: a conjunct is no disjunct
])
def test_a_coefficient_whose_sign_the_other_conjuncts_fix(text: str, used: bool):
    blocks, matrix, gone = _eliminate(text)
    assert gone == (["x"] if used else []), (text, to_text(matrix))
    if used:
        _agrees_with_z3(text, ["y", "z"], 7, n=40)


def test_a_variable_of_even_powers_is_halved_for_an_equation():
    text = "forall x, y: a > 0 and b > 0 and (b^2*(x - c)^2 + a^2*y^2 - a^2*b^2 = 0 implies x^2 + y^2 - 1 <= 0)"
    blocks, matrix, gone = _eliminate(text)
    assert gone == ["y"] and blocks == [("forall", ["x"])]
    _agrees_with_z3(text, ["a", "b", "c"], 8, n=30)
    # exists: w = y^2 >= 0 stays as a relation of what eliminates it
    text = "exists y: y^2 - x = 0 and y^4 < 4*z"
    blocks, matrix, gone = _eliminate(text)
    assert (blocks, gone) == ([], ["y"])
    _agrees_with_z3(text, ["x", "z"], 9)
    # odd powers, or no equation once halved: nothing is done
    for text in ("exists y: y^2 - x = 0 and y^3 < z", "exists y: y^4 - x*y^2 + 1 < 0"):
        assert _eliminate(text)[2] == [], text


def test_the_ellipse_inside_the_disc_with_and_without_elimination():
    text = "forall x, y: a > 0 and b > 0 and (b^2*(x - c)^2 + a^2*y^2 - a^2*b^2 = 0 implies x^2 + y^2 - 1 <= 0)"
    res = qe(text, variables=["a", "b", "c"], options={"time_budget": 600})
    assert res.stats["eliminated_by_equations"] == ["y"]
    plain = qe(text, variables=["a", "b", "c"], options={"time_budget": 600, "simplify": False})
    pts = grid_points(["a", "b", "c"], 60, 10) + [{"a": F(1, 2), "b": F(1, 2), "c": F(k, 4)} for k in range(-3, 4)]
    assert_same_set(parse_formula(text), [res, plain], pts)


def test_a_sign_is_not_forgotten_for_a_weaker_fact():
    # regression: "y != 0" after "y > 0" overwrote the sign, and y*x - 1 = 0 was not used
    for text in ("exists x: y > 0 and y != 0 and y*x - 1 = 0 and x < z",
                 "exists x: y != 0 and y > 0 and y*x - 1 = 0 and x < z"):
        assert _eliminate(text)[2] == ["x"], text
        _agrees_with_z3(text, ["y", "z"], 12, n=30)


def test_qepcad_app_forall_bx_eliminates_b_where_a_disjunct_fixes_its_coefficient():
    # QEPCAD B's application test 3: forall b, x with the disjuncts y0 <= 0 and 2*b*y0 - x0^2 - y0^2 + 1 != 0;
    # where y0 > 0 the second is linear in b with a positive coefficient. Its recorded answer:
    # x0 /= 0 or y0 <= 0
    text = ("forall b, x: b^2 - 2*b*y0 + x0^2 + y0^2 <= 0 or b*x^2 - 2*b*x*x0 + b*x0^2 - x^2*y0 + x*x0*y0 < 0 "
            "or 2*b*y0 - x0^2 - y0^2 + 1 != 0 or x^2 - 2*x*x0 < 0 or y0 <= 0 "
            "or (2*b*x*y0 - 2*b*x0*y0 + x^2*x0 - 2*x*x0^2 - 2*x*y0^2 + x0^3 + x0*y0^2 != 0 and x0 != 0)")
    res = qe(text, variables=["x0", "y0"], options={"time_budget": 600})
    assert res.stats["eliminated_by_equations"] == ["b"]
    plain = qe(text, variables=["x0", "y0"], options={"time_budget": 600, "simplify": False})
    pts = grid_points(["x0", "y0"], 40, 13) + [{"x0": F(0), "y0": F(k, 2)} for k in range(-3, 4)]
    assert_same_set(parse_formula("x0 != 0 or y0 <= 0"), [res, plain], pts)

"""Contract test of the projection operators: McCallum's reduced projection (checked during lifting,
with Lazard's as the fallback) and Lazard's describe the same set.

Every operator in ``cad.projection.OPERATORS`` is run on the same random formulas (three or four
free variables, or two and a quantified one, degree <= 2, so that leading coefficients vanish on
curves and surfaces and coefficients vanish together); membership of both results is compared with each other and,
for quantifier-free formulas, with direct exact evaluation, at random rational points biased to
corners and small denominators, at rational points on the relations' zero sets, and at the
rational sample points of both results' cells.
"""

from __future__ import annotations

import random
import sys
from fractions import Fraction
from pathlib import Path

import pytest
from flint import fmpq_mpoly_ctx
from hypothesis import HealthCheck, event, given, reject, settings
from hypothesis import strategies as st

sys.path.insert(0, str(Path(__file__).resolve().parent))

from oracle import Algebraic, random_points, sample_of  # noqa: E402

import cad.lifting as lifting  # noqa: E402
from cad.errors import BudgetExceededError  # noqa: E402
from cad.flintbridge import coefficients_in, degree_in  # noqa: E402
from cad.formula import Quantified, atoms, evaluate_at, parse_formula  # noqa: E402
from cad.projection import OPERATORS, invariance_degrees  # noqa: E402
from cad.qe import QeResult, qe  # noqa: E402

F = Fraction
BUDGET = 5.0
RELS = ["<", "<=", ">", ">=", "=", "!="]


@st.composite
def polynomials(draw, names: list[str]) -> str:
    """Degree <= 2 in ``names``, small integer coefficients; products with the last variable are
    frequent, so that its leading coefficient is a polynomial in the others."""
    last = names[-1]
    monos = [""] + names + [f"{a}*{b}" if a != b else f"{a}^2" for i, a in enumerate(names) for b in names[i:]]
    monos += [f"{a}*{last}" for a in names[:-1]] * 2
    chosen = draw(st.lists(st.sampled_from(monos), min_size=1, max_size=4, unique=True))
    return " + ".join(f"({draw(st.sampled_from([1, -1, 2, -3]))})" + (f"*{m}" if m else "") for m in chosen)


@st.composite
def matrices(draw, names: list[str], depth: int = 2) -> str:
    if depth == 0 or draw(st.integers(0, 2)) == 0:
        return f"{draw(polynomials(names))} {draw(st.sampled_from(RELS))} 0"
    kind = draw(st.sampled_from(["and", "or"]))
    parts = draw(st.lists(matrices(names, depth - 1), min_size=2, max_size=3))
    return "(" + f" {kind} ".join(f"({p})" for p in parts) + ")"


@st.composite
def problems(draw) -> tuple[str, list[str]]:
    kind = draw(st.integers(0, 4))
    if kind == 0:  # four variables: factors below the top level, nullification over points and curves
        return draw(matrices(["x", "y", "z", "w"], depth=1)), ["x", "y", "z", "w"]
    if kind <= 2:
        return draw(matrices(["x", "y", "z"])), ["x", "y", "z"]
    q = draw(st.sampled_from(["exists", "forall"]))
    return f"{q} z: {draw(matrices(['x', 'y', 'z']))}", ["x", "y"]


def _solve(text: str, free: list[str], operator: str) -> QeResult:
    try:
        return qe(text, variables=free, options={"projection": operator, "time_budget": BUDGET})
    except BudgetExceededError:
        event("rejected: over the time budget")
        reject()
        raise  # unreachable: reject() raises


def _points(text: str, free: list[str], results: list[QeResult], seed: int) -> list[dict[str, Fraction]]:
    rng = random.Random(seed)
    extra = []
    for a in atoms(parse_formula(text)):
        for v in free:
            if a.poly.degree(v) == 1 and a.poly.variables() <= set(free):
                cs = a.poly.coefficients(v)
                for _ in range(3):
                    pt = {w: F(rng.randint(-4, 4), rng.choice((1, 2))) for w in free if w != v}
                    c1 = cs[1].evaluate(pt)
                    if c1:
                        pt[v] = -(cs[0].evaluate(pt) if 0 in cs else F(0)) / c1
                        extra.append(pt)
                break
    samples = [s for r in results for s in map(sample_of, r.cells)
               if not any(isinstance(x, Algebraic) for x in s.values())]
    return random_points({v: (F(-3), F(3)) for v in free}, 25, seed=seed, extra=extra[:12]) + samples


@pytest.mark.slow  # 15-45 s per operator on 2 cores (each formula is solved twice; draws differ between runs)
@pytest.mark.parametrize("operator", [*(op for op in OPERATORS if op != "lazard"), "auto"])
@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(problems(), st.integers(0, 10**6))
def test_operators_describe_the_same_set(operator, problem, seed):
    text, free = problem
    ref = _solve(text, free, "lazard")
    got = _solve(text, free, operator)
    event(f"projection used: {got.stats.get('projection')}")
    pts = _points(text, free, [ref, got], seed)
    want = ref.contains(pts)
    assert got.contains(pts) == want, text
    assert got.empty == ref.empty, text
    if not isinstance(parse_formula(text), Quantified):
        f = parse_formula(text)
        assert want == [evaluate_at(f, p) for p in pts], text


def test_a_leading_coefficient_vanishing_on_a_curve_keeps_the_next_coefficient():
    # lc_z = x - y vanishes on the section x = y, a cell of dimension 1 that is lifted: the next
    # coefficient (1) is kept, so z + ... stays degree-invariant there and no fallback is needed
    text = "(x - y)*z + 1 > 0 and z > 0"
    res = qe(text, variables=["x", "y", "z"], options={"projection": "mccallum"})
    assert res.stats["projection"] == "mccallum" and "recomputed" not in res.stats
    ref = qe(text, variables=["x", "y", "z"], options={"projection": "lazard"})
    pts = random_points({v: (F(-2), F(2)) for v in "xyz"}, 60, seed=3, extra=[{"x": F(1), "y": F(1), "z": F(5)}])
    assert res.contains(pts) == ref.contains(pts) == [evaluate_at(parse_formula(text), p) for p in pts]


def test_invariance_degrees_follow_qepcads_rule():
    ctx = fmpq_mpoly_ctx.get(("x", "y", "z"), "lex")
    x, y, z = ctx.gens()
    co = coefficients_in((x - y) * z**2 + x * z + 1, 2)
    assert invariance_degrees(co, lambda c: True) == [2, 1, 0]   # x - y, then x, then the constant
    assert invariance_degrees(co, lambda c: False) == [2]         # x - y has no zero where cells matter
    assert invariance_degrees(co, None) == [2]                    # Brown: leading coefficient only
    assert invariance_degrees(coefficients_in(3 * z**2 + x, 2), lambda c: True) == [2]


def test_a_degree_drop_below_the_kept_coefficients_is_refused(monkeypatch):
    # were only the leading coefficient kept, the cell x = y would break McCallum's hypothesis:
    # the lifting must notice it and the engine recompute with Lazard's projection
    monkeypatch.setattr(lifting.Lifter, "_floor", lambda self, k, fac: degree_in(fac.poly, k - 1))
    res = qe("(x - y)*z + 1 > 0 and z > 0", variables=["x", "y", "z"], options={"projection": "mccallum"})
    assert res.stats["projection"] == "lazard"
    assert "drops degree" in res.stats["recomputed"][0]
    assert res.contains([{"x": 1, "y": 1, "z": 5}, {"x": 1, "y": 2, "z": 5}]) == [True, False]


def test_a_factor_nullified_over_a_point_below_the_top_is_delineated_by_a_derivative():
    # over (a, b) = (0, 0) a factor of level c vanishes identically: a first-order derivative takes its place
    res = qe("exists x: a*x^2 + b*x + c = 0", variables=["a", "b", "c"], options={"projection": "mccallum"})
    assert res.stats["projection"] == "mccallum" and "recomputed" not in res.stats
    assert res.contains([{"a": 0, "b": 0, "c": 0}, {"a": 0, "b": 0, "c": 1}, {"a": 1, "b": 0, "c": 1}]) == \
        [True, False, False]


def test_a_top_level_factor_nullified_on_a_curve_falls_back_to_lazard():
    # the coefficients x and y - z^2 + 1 of w vanish together on a curve of (x, y, z)-space
    text = "x*w + y - z^2 + 1 > 0"
    res = qe(text, variables=["x", "y", "z", "w"], options={"projection": "mccallum"})
    assert res.stats["projection"] == "lazard"
    assert "vanishes identically" in res.stats["recomputed"][0]
    pts = random_points({v: (F(-2), F(2)) for v in "xyzw"}, 60, seed=7,
                        extra=[{"x": F(0), "y": F(3), "z": F(2), "w": F(1)},
                               {"x": F(0), "y": F(4), "z": F(2), "w": F(0)}])
    assert res.contains(pts) == [evaluate_at(parse_formula(text), p) for p in pts]


def test_well_oriented_input_keeps_the_reduced_projection_and_has_fewer_factors():
    text = "0 < x^2 + y^2 + z^2 - 1 < 3 and x*y*z > 0"
    red = qe(text, variables=["x", "y", "z"], options={"projection": "mccallum"})
    full = qe(text, variables=["x", "y", "z"], options={"projection": "lazard"})
    assert red.stats["projection"] == "mccallum" and "recomputed" not in red.stats
    assert red.stats["projection_factors"] <= full.stats["projection_factors"]
    pts = random_points({v: (F(-2), F(2)) for v in "xyz"}, 80, seed=5)
    assert red.contains(pts) == full.contains(pts)


def test_auto_lifts_the_smaller_projection():
    res = qe("0 < x^2 + y^2 + z^2 - 1 < 3 and x*y*z > 0", variables=["x", "y", "z"])
    sotd = res.stats["projection_sotd"]
    assert res.stats["projection"] == min(sotd, key=lambda op: (sotd[op], op != "mccallum"))


def test_multi_indices_have_the_given_total():
    assert lifting._multi_indices(2, 2) == [(2, 0), (1, 1), (0, 2)]
    assert all(sum(a) == 3 and len(a) == 3 for a in lifting._multi_indices(3, 3))
    assert len(lifting._multi_indices(3, 3)) == 10


def test_an_unknown_operator_is_refused():
    from cad.errors import InvalidInputError

    with pytest.raises(InvalidInputError):
        qe("x > 0", options={"projection": "collins"})


@pytest.mark.parametrize("text, variables", [
    ("x^2 + y^2 < 2 and y^3 - x*y + 1/3 > 0 and x*y*z + z^2 < 1", ["x", "y", "z"]),
    ("exists z: z^2 = x^2 + y^2 - 1 and y^2 < 2*x", ["x", "y"]),
])
def test_field_signs_from_roots_agree_with_evaluation(monkeypatch, text, variables):
    # over a number field, signs on a stack come from the roots of square-free residues; forcing every
    # residue through exact evaluation at each sample must describe the same set
    fast = qe(text, variables=variables)
    real = lifting._norm_factors
    monkeypatch.setattr(lifting, "_norm_factors", lambda N: (real(N)[0], False))
    slow = qe(text, variables=variables)
    assert [c["conditions"] for c in fast.cells] == [c["conditions"] for c in slow.cells]
    assert fast.formula == slow.formula

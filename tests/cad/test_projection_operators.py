"""Contract test of the projection operators: McCallum's reduced projection (checked during lifting,
with Lazard's as the fallback) and Lazard's describe the same set.

Every operator in ``cad.projection.OPERATORS`` is run on the same random formulas (three free
variables, or two and a quantified one, degree <= 2, so that leading coefficients vanish on curves
and surfaces and force the fallback); membership of both results is compared with each other and,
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
from hypothesis import HealthCheck, event, given, reject, settings
from hypothesis import strategies as st

sys.path.insert(0, str(Path(__file__).resolve().parent))

from oracle import Algebraic, random_points, sample_of  # noqa: E402

from cad.errors import BudgetExceededError  # noqa: E402
from cad.formula import Quantified, atoms, evaluate_at, parse_formula  # noqa: E402
from cad.projection import OPERATORS  # noqa: E402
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
    if draw(st.booleans()):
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


@pytest.mark.parametrize("operator", [op for op in OPERATORS if op != "lazard"])
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(problems(), st.integers(0, 10**6))
def test_operators_describe_the_same_set(operator, problem, seed):
    text, free = problem
    ref = _solve(text, free, "lazard")
    got = _solve(text, free, operator)
    if got.stats.get("recomputed"):
        event("fell back to Lazard's projection")
    pts = _points(text, free, [ref, got], seed)
    want = ref.contains(pts)
    assert got.contains(pts) == want, text
    assert got.empty == ref.empty, text
    if not isinstance(parse_formula(text), Quantified):
        f = parse_formula(text)
        assert want == [evaluate_at(f, p) for p in pts], text


def test_a_leading_coefficient_vanishing_on_a_curve_falls_back_to_lazard():
    # lc_z = x - y vanishes on the section x = y, a cell of dimension 1 that is lifted
    text = "(x - y)*z + 1 > 0 and z > 0"
    res = qe(text, variables=["x", "y", "z"])
    assert res.stats["projection"] == "lazard"
    assert "drops degree" in res.stats["recomputed"][0]
    ref = qe(text, variables=["x", "y", "z"], options={"projection": "lazard"})
    pts = random_points({v: (F(-2), F(2)) for v in "xyz"}, 60, seed=3, extra=[{"x": F(1), "y": F(1), "z": F(5)}])
    assert res.contains(pts) == ref.contains(pts) == [evaluate_at(parse_formula(text), p) for p in pts]


def test_a_factor_nullified_over_a_point_below_the_top_falls_back_to_lazard():
    res = qe("exists x: a*x^2 + b*x + c = 0", variables=["a", "b", "c"])
    assert "vanishes identically" in res.stats["recomputed"][0]
    assert res.contains([{"a": 0, "b": 0, "c": 0}, {"a": 0, "b": 0, "c": 1}, {"a": 1, "b": 0, "c": 1}]) == \
        [True, False, False]


def test_well_oriented_input_keeps_the_reduced_projection_and_has_fewer_factors():
    text = "0 < x^2 + y^2 + z^2 - 1 < 3 and x*y*z > 0"
    red = qe(text, variables=["x", "y", "z"])
    full = qe(text, variables=["x", "y", "z"], options={"projection": "lazard"})
    assert red.stats["projection"] == "mccallum" and "recomputed" not in red.stats
    assert red.stats["projection_factors"] <= full.stats["projection_factors"]
    pts = random_points({v: (F(-2), F(2)) for v in "xyz"}, 80, seed=5)
    assert red.contains(pts) == full.contains(pts)


def test_an_unknown_operator_is_refused():
    from cad.errors import InvalidInputError

    with pytest.raises(InvalidInputError):
        qe("x > 0", options={"projection": "collins"})

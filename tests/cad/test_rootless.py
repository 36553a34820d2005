"""cad.rootless: the top level's factors without a real root (on the line, or between constant bounds), read off
the signs below, against a direct count of real roots at rational points; and partial CAD evaluation with and
without the stacks they decide."""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

from flint import fmpq
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from cad.errors import BudgetExceededError
from cad.flintbridge import coefficients_in, make_context, substitute_rationals, to_univariate, univariate_factors
from cad.formula import parse_formula
from cad.lifting import Lifter
from cad.preprocess import prenex, to_nnf
from cad.projection import ProjectionSet, project
from cad.qe import qe
from cad.rootless import RootlessFactors

F = Fraction


@dataclass
class _Cell:
    signs: list[int]


def _pset(text: str, order: list[str]) -> ProjectionSet:
    _, matrix = prenex(to_nnf(parse_formula(text)))
    pset, _ = ProjectionSet.of_atoms(matrix, make_context(order), len(order))
    return project(pset)


def _path(pset: ProjectionSet, point: list[Fraction]) -> list[_Cell]:
    """The signs of every factor of levels 1..n-1 at the rational point, as a CAD path records them."""
    vals = [fmpq(v.numerator, v.denominator) for v in point] + [fmpq(0)]
    out = []
    for k in range(1, pset.n):
        signs = []
        for fac in pset.levels[k]:
            v = fac.poly(*vals)
            signs.append((v > 0) - (v < 0))
        out.append(_Cell(signs))
    return out


def _real_roots(f, point: list[Fraction], n: int) -> int | None:
    """The number of real roots of f(point, x_n) (None when f vanishes identically there)."""
    g = substitute_rationals(f, {i: fmpq(v.numerator, v.denominator) for i, v in enumerate(point)})
    u = to_univariate(g, n - 1)
    if u.is_zero():
        return None
    from cad.algebraic import real_roots

    return sum(len(real_roots(h)) for h in univariate_factors(u))


_coef = st.integers(-3, 3)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(_coef, _coef, _coef, _coef), min_size=1, max_size=3),
       st.lists(st.tuples(st.fractions(-3, 3, max_denominator=4), st.fractions(-3, 3, max_denominator=4)),
                min_size=1, max_size=6))
def test_rootless_quadratics_against_a_count_of_real_roots(quads, points):
    """At rational (x, y): a factor is given a sign exactly when it is a quadratic in z without a real
    root there, and the sign is its value's at z = 0 (any z would do)."""
    atoms = []
    for a, b, c, d in quads:
        # leading coefficients 1 or 1 + x^2 (never zero), discriminants in x and y, some of them squares
        lead = "1" if a % 2 else "(1 + x^2)"
        atoms.append(f"{lead}*z^2 + ({b})*x*z + ({c})*y + ({d}) > 0")
    text = "exists z: " + " and ".join(atoms)
    pset = _pset(text, ["x", "y", "z"])
    rootless = RootlessFactors(pset)
    for x, y in points:
        path = _path(pset, [x, y])
        got, between = rootless.signs(path)
        assert between == got  # no constant bounds were given: no more signs
        for fac in pset.levels[3]:
            count = _real_roots(fac.poly, [x, y], 3)
            quadratic = max(coefficients_in(fac.poly, 2)) == 2
            if fac.id in got:
                assert quadratic and count == 0
                v = fac.poly(fmpq(x.numerator, x.denominator), fmpq(y.numerator, y.denominator), fmpq(0))
                assert got[fac.id] == ((v > 0) - (v < 0)) != 0
            else:
                assert not quadratic or count != 0, (str(fac.poly), x, y)
        event(f"rootless factors: {len(got)}")


def test_no_sign_where_a_leading_coefficient_vanishes():
    """Over y = 0 the top-level factor y*z + 1 drops degree: the lifting must see that stack (McCallum's
    hypotheses are checked there), so no factor is given a sign, even the rootless z^2 + 1."""
    pset = _pset("exists z: z^2 + 1 > 0 and y*z + 1 > 0", ["x", "y", "z"])
    rootless = RootlessFactors(pset, (F(-1), F(1)))
    whole, between = rootless.signs(_path(pset, [F(1), F(1)]))
    assert whole and between  # z^2 + 1 is rootless everywhere; y*z + 1 = z + 1 > 0 on (-1, 1] only at its end
    assert rootless.signs(_path(pset, [F(1), F(0)])) == ({}, {})


def test_no_rule_when_a_leading_coefficient_is_not_a_projection_factor():
    """A leading coefficient whose factors the levels below do not hold (here dropped by hand) cannot
    vouch for the degree: nothing is given a sign."""
    pset = _pset("exists z: z^2 + 1 > 0 and (x + y)*z^2 + z + 1 > 0", ["x", "y", "z"])
    assert RootlessFactors(pset).rules
    key = "x + y"
    level, _ = pset.index.pop(key)
    assert level == 2
    assert RootlessFactors(pset).rules == [] and RootlessFactors(pset).leads == []
    assert RootlessFactors(pset, (F(0), F(1))).ends == []


def _roots_between(f, point: list[Fraction], n: int, lo: Fraction, hi: Fraction) -> int:
    """The number of real roots of f(point, x_n) in the closed interval [lo, hi], exactly."""
    from cad.algebraic import compare, real_roots

    g = substitute_rationals(f, {i: fmpq(v.numerator, v.denominator) for i, v in enumerate(point)})
    u = to_univariate(g, n - 1)
    return sum(1 for h in univariate_factors(u) for r in real_roots(h) if compare(r, lo) >= 0 and compare(r, hi) <= 0)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(_coef, _coef, _coef, _coef, st.booleans()), min_size=1, max_size=3),
       st.tuples(st.fractions(-2, 0, max_denominator=3), st.fractions(0, 2, max_denominator=3)),
       st.lists(st.tuples(st.fractions(-3, 3, max_denominator=4), st.fractions(-3, 3, max_denominator=4)),
                min_size=1, max_size=6))
def test_signs_between_the_bounds_against_exact_evaluation(quads, bounds, points):
    """Between constant bounds lo <= z <= hi: a factor given a sign s there (and not on the whole line) has
    no real root in [lo, hi] and the value s at lo, exactly; convex and concave quadratics and lines in z,
    some tangent to the bounds or vanishing at them."""
    lo, hi = bounds
    if lo == hi:
        hi = lo + 1
    atoms = [f"z - ({lo}) >= 0", f"z - ({hi}) <= 0"]
    for a, b, c, d, linear in quads:
        lead = ("1" if a % 2 else "(-1 - x^2)") if not linear else "0"
        atoms.append(f"{lead}*z^2 + ({b} + y)*z + ({c})*x + ({d}) > 0")
    pset = _pset("exists z: " + " and ".join(atoms), ["x", "y", "z"])
    rootless = RootlessFactors(pset, (lo, hi))
    for x, y in points:
        whole, between = rootless.signs(_path(pset, [x, y]))
        assert whole.items() <= between.items()
        for fac in pset.levels[3]:
            if fac.id in between and fac.id not in whole:
                assert _roots_between(fac.poly, [x, y], 3, lo, hi) == 0, (str(fac.poly), x, y, lo, hi)
                v = fac.poly(fmpq(x.numerator, x.denominator), fmpq(y.numerator, y.denominator),
                             fmpq(lo.numerator, lo.denominator))
                assert between[fac.id] == ((v > 0) - (v < 0)) != 0
        event(f"signs between the bounds only: {len(between) - len(whole)}")


# ---------------------------------------------------------------------------- two ways through qe
_poly = st.sampled_from(["z^2 + x*z + y", "z^2 - 2*x*z + y", "2*z^2 - x*z + 2 - y", "z^2 + y*z + x^2 + 1",
                         "3*z^2 - x", "z^2 + x^2 + y^2 - 1", "z - x", "z + y - 1", "x*z^2 + z + y"])
_op = st.sampled_from(["<", "<=", ">", ">=", "!=", "="])


def _without(monkeypatch, text: str, free: list[str]):
    with monkeypatch.context() as m:
        m.setattr(Lifter, "rootless_signs", lambda self, path: ({}, {}))
        return qe(text, variables=free, options={"time_budget": 20})


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                HealthCheck.function_scoped_fixture])
@given(st.lists(st.tuples(_poly, _op), min_size=2, max_size=4), st.sampled_from(["exists", "forall"]),
       st.sampled_from(["and", "or"]), st.booleans(),
       st.sampled_from([None, (">=", "<="), (">", "<"), (">=", "<")]))
def test_decided_leaf_stacks_change_no_answer(monkeypatch, parts, q, conn, two, bounded):
    """Two ways: the same cells and solution formula with the rootless stacks decided and with every leaf
    stack lifted (exists and forall, and/or, one or two free variables, with and without constant bounds
    of the quantified variable)."""
    free = ["x", "y"] if two else ["x"]
    body = f" {conn} ".join(f"{p} {op} 0" for p, op in parts)
    if not two:
        body = body.replace("y", "(x - 1/2)")
    if bounded:  # constant bounds of z in the top-level conjunction (signs between them)
        body = f"z {bounded[0]} -1 and z {bounded[1]} 2 and ({body})"
    text = f"{q} z: {body}"
    try:
        fast = qe(text, variables=free, options={"time_budget": 20})
        slow = _without(monkeypatch, text, free)
    except BudgetExceededError:
        event("over the time budget")
        return
    assert fast.cells == slow.cells and fast.formula == slow.formula, text
    decided = fast.stats.get("leaf_stacks_decided_by_rootless_factors", 0)
    assert "leaf_stacks_decided_by_rootless_factors" not in slow.stats
    event("stacks decided" if decided else "none decided")


def test_the_strip_decides_stacks_and_keeps_its_answer(monkeypatch):
    """QEPCAD B's strip (benchmarks/classic.json): quantified leaf stacks are decided by the rootless
    quadratics 2 x1^2 - x x1 + 2 - y and 4 x1^2 - x x1 + 4 - y and by the signs between 0 <= x1 <= 2,
    with the answer of full lifting."""
    text = ("exists x1: 0 <= x1 and x1 <= 2 and 2*(x1^2 + 1) <= y + x1*x and y + x1*x <= 4*(x1^2 + 1) and "
            "-(x1^2 + 1) <= x1*(y + x1*x) - x*(x1^2 + 1) and x1*(y + x1*x) - x*(x1^2 + 1) <= x1^2 + 1")
    fast = qe(text, variables=["x", "y"])
    slow = _without(monkeypatch, text, ["x", "y"])
    assert fast.stats["leaf_stacks_decided_by_rootless_factors"] > 0
    assert fast.cells == slow.cells and fast.formula == slow.formula
    assert fast.stats["cells_built"] < slow.stats["cells_built"]

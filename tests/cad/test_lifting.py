"""cad.lifting: stacks checked against independent computations.

Over rational points, the sections of a stack are the distinct real roots of the residues,
counted by Sturm sequences over Q (cad.sturm); over every point, the sign vector recorded for a
cell is the exact sign of each factor at its sample; and a leaf stack over an algebraic point
(certified root balls, cad.leaves) equals the stack built through norms (the inner path).
"""

from __future__ import annotations

from fractions import Fraction

import pytest
from flint import fmpq, fmpq_poly
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cad.algebraic import RealAlgebraic
from cad.flintbridge import canonical, make_context, to_flint, to_fmpq
from cad.formula import parse_polynomial
from cad.lifting import Cell, Lifter
from cad.projection import ProjectionSet, project
from cad.sturm import count_roots

_coef = st.integers(-3, 3)
# bivariate polynomials c_ij x^i y^j with 1 <= deg_y <= 3, biased to shared and tangent roots by
# building some of them as products
_terms = st.dictionaries(st.tuples(st.integers(0, 2), st.integers(0, 3)), _coef, min_size=2, max_size=6)


def _text(terms: dict[tuple[int, int], int]) -> str:
    return " + ".join(f"({c})*x^{i}*y^{j}" for (i, j), c in terms.items() if c) or "0"


def _pset(texts: list[str]) -> ProjectionSet | None:
    ctx = make_context(["x", "y"])
    pset = ProjectionSet(ctx, 2)
    for t in texts:
        g = to_flint(parse_polynomial(t), ctx)
        if g.is_zero() or g.is_constant():
            continue
        for h, _ in g.factor()[1]:
            if not h.is_constant():
                pset.add(canonical(h))
    if not pset.levels[2]:
        return None
    return project(pset)


def _exact_sign_at(fac_poly, x: Fraction, y: Fraction) -> int:
    """Sign of f(x, y) at a rational point, by exact substitution."""
    v = fac_poly.subs({"x": to_fmpq(x), "y": to_fmpq(y)})
    c = v.leading_coefficient() if not v.is_zero() else fmpq(0)
    return (c > 0) - (c < 0)


def _stacks(pset: ProjectionSet, leaf: bool) -> list[tuple[Cell, list[Cell]]]:
    lifter = Lifter(pset)
    root = Cell(0, None, None, "root")
    out = []
    for c1 in lifter.lift(root) or []:
        stack = lifter.lift(c1, (lambda signs, kind: True) if leaf else None)
        assert stack is not None
        out.append((c1, stack))
    return out


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(_terms, min_size=1, max_size=3), st.booleans())
def test_stacks_over_rational_points_have_the_sturm_number_of_sections(polys, square):
    texts = [_text(t) for t in polys]
    if square and len(texts) > 1:
        texts.append(f"({texts[0]})*({texts[1]})")  # shared roots across factors
    pset = _pset(texts)
    if pset is None:
        return
    for c1, stack in _stacks(pset, leaf=False):
        x = c1.coord
        if not isinstance(x, Fraction):
            continue
        # the distinct real roots of all residues: the square-free part of their product
        prod = fmpq_poly([1])
        for fac in pset.levels[2]:
            r = fac.poly.subs({"x": to_fmpq(x)})
            if r.is_zero():
                continue  # nullified over x: not a section
            coeffs = [fmpq(0)] * (r.degrees()[1] + 1)
            for (_, j), c in zip(r.monoms(), r.coeffs(), strict=True):
                coeffs[j] += c
            prod *= fmpq_poly(coeffs)
        sf = prod / prod.gcd(prod.derivative()) if prod.degree() > 0 else prod
        bound = Fraction(2) ** 64
        expected = count_roots(sf, -bound, bound) if sf.degree() > 0 else 0
        sections = [c for c in stack if c.kind == "section"]
        assert len(sections) == expected
        assert len(stack) == 2 * expected + 1
        for cell in stack:  # the recorded signs are the signs at the sample
            if isinstance(cell.coord, Fraction):
                assert cell.signs == [_exact_sign_at(f.poly, x, cell.coord) for f in pset.levels[2]]


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(_terms, min_size=1, max_size=3))
def test_leaf_stacks_over_algebraic_points_equal_the_stacks_through_norms(polys):
    pset = _pset([_text(t) for t in polys])
    if pset is None:
        return
    inner = _stacks(pset, leaf=False)
    leaves = _stacks(pset, leaf=True)
    assert [c1.coord for c1, _ in inner] == [c1.coord for c1, _ in leaves]
    for (c1, a), (_, b) in zip(inner, leaves, strict=True):
        assert [(c.kind, c.signs) for c in a] == [(c.kind, c.signs) for c in b], c1.coord


def test_a_circle_and_a_line_have_the_known_stacks():
    pset = _pset(["x^2 + y^2 - 1", "y - x"])
    assert pset is not None
    stacks = _stacks(pset, leaf=False)
    # level 1 (Lazard's projection): x = -1, 1 (discriminant), -1/sqrt(2), 1/sqrt(2) (resultant),
    # 0 (the line's trailing coefficient) -> 11 cells
    assert len(stacks) == 11
    counts = [sum(1 for c in st_ if c.kind == "section") for _, st_ in stacks]
    # sections over x: the line alone outside [-1, 1]; at x = +-1 the line and the circle's double
    # root; at x = +-1/sqrt(2) the line meets the circle; elsewhere inside, three
    assert counts == [1, 2, 3, 2, 3, 3, 3, 2, 3, 2, 1]
    assert any(isinstance(c1.coord, RealAlgebraic) for c1, _ in stacks)
    leaves = _stacks(pset, leaf=True)
    assert [[(c.kind, c.signs) for c in s_] for _, s_ in leaves] == [[(c.kind, c.signs) for c in s_]
                                                                      for _, s_ in stacks]


def test_open_existential_stacks_need_no_section_coordinates(monkeypatch):
    """Over an open set an exists-stack is decided by its sectors: its stacks over algebraic points
    come from root balls (no norms), and the answer is that of the norm-based stacks."""
    import cad.qe as qe_module

    text = "exists y, z: x^2 + y^2 + z^2 < 1 and z > x*y - 1/3 and 3*y^2 > x - 1/2 and z^2 < 2*x + 1"
    calls = {"inner": 0}
    real = Lifter._stack_over_field

    def spy(self, cell, K, known, keep, *args):
        if keep is None:
            calls["inner"] += 1
        return real(self, cell, K, known, keep, *args)

    monkeypatch.setattr(Lifter, "_stack_over_field", spy)
    by_balls = qe_module.qe(text, variables=["x"])
    assert calls["inner"] > 0  # the new path was taken

    def norms_only(self, cell, K, known, keep, *args):
        return False if keep is None else real(self, cell, K, known, keep, *args)

    monkeypatch.setattr(Lifter, "_stack_over_field", norms_only)
    by_norms = qe_module.qe(text, variables=["x"])
    assert by_balls.cells == by_norms.cells and by_balls.formula == by_norms.formula
    pts = [{"x": Fraction(i, 16)} for i in range(-24, 25)]
    assert by_balls.contains(pts) == by_norms.contains(pts)


def test_quantified_leaf_stacks_two_ways(monkeypatch):
    """Two ways: quantified leaf stacks as built (multiple roots from balls, no false leaves kept,
    leaf truths memoised by sign vector) against the same stacks treated as free ones (the norm
    path for a multiple root, every false leaf kept) with no memo: the same cells and formula, on
    sets whose leaf residues have double roots over number fields."""
    from cad import evaluation, leaves
    from cad.qe import qe

    cases = [
        ("exists z: z^2 - 2*x*z + y <= 0 and x^2 + y^2 <= 2 and z >= 0", ["x", "y"]),
        ("exists z: 0 <= z and z <= 2 and 2*(z^2 + 1) <= y + z*x and y + z*x <= 4*(z^2 + 1)", ["x", "y"]),
        ("forall z: z^2 + x*z + y >= 0 or 3*z^2 > x + 2", ["x", "y"]),
        # the memo's key must hold the signs below the top level (review: with one memo for all of them
        # this set came out as true, and its forall dual as false)
        ("exists z: z^3 + x > 3 and (x < 0 or z^2 < 1)", ["x"]),
        ("forall z: z^3 + x <= 3 or (x >= 0 and z^2 >= 1)", ["x"]),
    ]
    seen = {"multiple": 0}
    real_balls = leaves.ball_roots

    def counted(K, residues, check=None, split=False):
        roots = real_balls(K, residues, check, split)
        seen["multiple"] += sum(1 for r in roots or [] if r.multiplicity)
        return roots

    monkeypatch.setattr(leaves, "ball_roots", counted)
    fast = [qe(text, variables=v) for text, v in cases]
    assert seen["multiple"] > 0  # double roots came from balls
    monkeypatch.undo()
    real_lift = Lifter.lift

    def as_free(self, cell, keep=None, stop_at_true=False, stop_at_false=False, free=True, rootless=None):
        return real_lift(self, cell, keep, stop_at_true, stop_at_false, True, rootless)

    monkeypatch.setattr(Lifter, "lift", as_free)
    monkeypatch.setattr(evaluation.Matrix, "leaf_verdicts", lambda self, below: {})
    slow = [qe(text, variables=v) for text, v in cases]
    for a, b in zip(fast, slow, strict=True):
        assert a.cells == b.cells and a.formula == b.formula
        assert a.stats["cells_built"] == b.stats["cells_built"]


@settings(max_examples=40, deadline=None)
@given(st.lists(st.integers(-4, 4), min_size=2, max_size=4), st.lists(st.fractions(max_denominator=6), min_size=1,
                                                                     max_size=4))
def test_fixed_roots_two_ways(ys, xs):
    """Two ways: the residue and real roots of a factor of y alone, computed once (used), against its
    residue and roots at each rational x; on products of y - a (repeated and rational roots) with
    irreducible quadratics, and beside a factor of x and y (which has none)."""
    from cad.lifting import _rational_residue_by_coefficients

    text = "*".join(f"(y - ({a}))" for a in ys[:-1]) + f"*(y^2 - ({ys[-1]}))"
    pset = _pset([text, "x*y - 1"])
    assert pset is not None
    lifter = Lifter(pset)
    point_names = lifter.names
    for fac in pset.levels[2]:
        fixed = lifter._fixed_roots(2, fac)
        if fac.poly.degrees()[0] > 0:
            assert fixed is None
            continue
        assert fixed is not None
        R, (sign, found) = fixed
        for x in xs:
            R2, nu = _rational_residue_by_coefficients(lifter._coefficients(2, fac), fac.poly, point_names, [x],
                                                       [to_fmpq(x), fmpq(0)], 2)
            assert R2 == R and nu == (0,)
            assert lifter._rational_roots(R2) == (sign, found)


def test_cells_are_counted_once_a_stack_and_an_error_inside_one_stays_itself():
    """The cells a stack saw count when it is left (all of them, or up to the one a stop returns at);
    an exception inside a stack, the budget spent, propagates as itself (regression: a count in a
    ``finally`` replaced it by BudgetExceededError)."""
    import pytest

    from cad.budget import Budget
    from cad.errors import BudgetExceededError

    pset = _pset(["y^2 - x", "y - 1"])
    assert pset is not None
    lifter = Lifter(pset, Budget(cell_budget=10 ** 6))
    root = Cell(0, None, None, "root")
    base = lifter.lift(root)
    assert base is not None and lifter.cells == len(base)
    over = next(c for c in base if c.kind == "sector" and c.coords()[0] > 1)  # y^2 = x has two roots there
    full = lifter.lift(over)
    assert full is not None and lifter.cells == len(base) + len(full) == len(base) + 7
    seen = lifter.cells
    lifter.lift(over, lambda signs, kind: kind == "section", stop_at_true=True)  # returns at the 2nd cell
    assert lifter.cells == seen + 2
    assert lifter.lift(over, lambda signs, kind: kind == "sector", stop_at_false=True) is None  # the 2nd too
    assert lifter.cells == seen + 4
    spent = Budget(cell_budget=lifter.cells)  # spent: the next stack passes it
    spent.cells = lifter.cells
    lifter.budget = spent
    with pytest.raises(BudgetExceededError):
        lifter.lift(over, lambda signs, kind: False)

    def refuse(signs: list[int], kind: str) -> bool:
        raise KeyError("from keep")

    with pytest.raises(KeyError):
        lifter.lift(over, refuse)


def test_a_stack_without_sections_is_the_full_stacks_sectors():
    """Lifter(sections=False) (full_dimensional_only): the sectors of the full stack, each at its index
    among the sectors, with the same samples and signs, and counted as m + 1 cells."""
    pset = _pset(["y^2 - x", "y - 1", "y^3 - x*y + 1"])
    assert pset is not None
    root = Cell(0, None, None, "root")
    full, sectors = Lifter(pset), Lifter(pset, sections=False)
    counted = 0
    for c1 in full.lift(root) or []:
        if c1.kind != "sector":
            continue
        both = full.lift(c1)
        only = sectors.lift(c1)
        assert both is not None and only is not None
        expected = [c for c in both if c.kind == "sector"]
        assert len(only) == len(expected) == (len(both) + 1) // 2 > 1
        for i, (a, b) in enumerate(zip(only, expected, strict=True)):
            assert a.kind == "sector" and a.position == i and a.coord == b.coord and a.signs == b.signs
        counted += len(expected)
    assert sectors.cells == counted > 0


def test_a_stack_checks_the_deadline_before_each_costly_residue(monkeypatch):
    # regression: a 4-variable unicycle speed bound projected to 7,767 level-1 factors of degree up to
    # 168; their stack isolated roots for 260 s past a 120 s budget, which was checked once a stack.
    # The clock here is the number of isolations made: 1 s each, 10 factors, a 3 s budget.
    import types

    import cad.budget as budget_module
    import cad.lifting as lifting_module
    from cad.budget import Budget
    from cad.errors import BudgetExceededError

    made: list[int] = []
    real = lifting_module.univariate_factors_with_multiplicity

    def counted(R):
        made.append(R.degree())
        return real(R)

    monkeypatch.setattr(lifting_module, "univariate_factors_with_multiplicity", counted)
    monkeypatch.setattr(budget_module, "time", types.SimpleNamespace(monotonic=lambda: float(len(made))))
    ctx = make_context(["x"])
    pset = ProjectionSet(ctx, 1)
    for k in range(2, 12):
        pset.add(canonical(to_flint(parse_polynomial(f"x^3 - {k}*x + 1/{k}"), ctx)))
    assert len(pset.levels[1]) == 10
    with pytest.raises(BudgetExceededError, match="during lifting"):
        Lifter(pset, Budget(time_budget=3, start=0.0)).lift(Cell(0, None, None, "root"))
    assert len(made) == 4  # the fourth isolation ends past the deadline, and the fifth is not begun
    # no budget: the whole stack
    made.clear()
    assert len(Lifter(pset).lift(Cell(0, None, None, "root")) or []) >= 2 * 10 + 1 and len(made) == 10

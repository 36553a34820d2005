"""cad.estimate: the plane's meetings against the crossings counted exactly, and the budget guard."""

from __future__ import annotations

import random
from fractions import Fraction

import pytest
from hypothesis import given
from hypothesis import strategies as st

import cad.projection as projection
import cad.qe as qe_module
from cad.errors import BudgetExceededError
from cad.estimate import CELLS_MARGIN, breakpoints, plane_estimate, plane_guard, sample_abscissae
from cad.evaluation import Matrix
from cad.flintbridge import canonical, make_context, to_flint
from cad.formula import parse_formula, parse_polynomial
from cad.projection import BoxPruner, ProjectionSet


def _reversed_blocks(n: int, cuts: list[tuple[int, int]]) -> list[int]:
    seq = list(range(n))
    for i, j in cuts:
        lo, hi = min(i, j), max(i, j) + 1
        seq[lo:hi] = seq[lo:hi][::-1]
    return seq


@given(st.integers(1, 30), st.lists(st.tuples(st.integers(0, 29), st.integers(0, 29)), max_size=8))
def test_half_the_breakpoints_never_exceed_the_block_reversals_that_made_the_permutation(n, cuts):
    cuts = [(i % n, j % n) for i, j in cuts]
    seq = _reversed_blocks(n, cuts)
    assert (breakpoints(seq) + 1) // 2 <= sum(i != j for i, j in cuts)
    assert breakpoints(seq) == 0 or seq != list(range(n))
    # the ranks matter, not the values
    assert breakpoints([10 * v + 3 for v in seq]) == breakpoints(seq)


def test_sample_abscissae_lie_inside_and_increase():
    xs = sample_abscissae(Fraction(0), Fraction(2), 9)
    assert len(xs) == 9 and all(Fraction(0) < a < Fraction(2) for a in xs) and xs == sorted(xs)
    assert all(a.denominator > 18 for a in xs)  # off the simple fractions


def _lines(slopes_and_offsets, ctx):
    return [canonical(to_flint(parse_polynomial(f"y - ({a})*x - ({b})"), ctx)) for a, b in slopes_and_offsets]


def test_a_pencil_of_lines_meets_once_and_two_lines_once():
    ctx = make_context(["x", "y"])
    pencil = _lines([(k, -Fraction(k, 2)) for k in range(1, 9)], ctx)  # all through (1/2, 0)
    est = plane_estimate(pencil, Fraction(0), Fraction(1))
    assert est.meetings == 1 and est.least_roots == 8 and est.cells == 4 * 8
    two = _lines([(1, 0), (-1, Fraction(2, 3))], ctx)  # cross at x = 1/3
    assert plane_estimate(two, Fraction(0), Fraction(1)).meetings == 1
    assert plane_estimate(two, Fraction(1, 2), Fraction(1)).meetings == 0


def test_the_meetings_of_lines_in_general_position_bound_their_crossings_below():
    # two ways: the crossings counted exactly (pairs whose common point has its abscissa inside),
    # and the estimate from the lines' order at the sample abscissae
    rng = random.Random(7)
    ctx = make_context(["x", "y"])
    for _ in range(25):
        k = rng.randint(2, 12)
        lines = [(Fraction(rng.randint(-10**6, 10**6), rng.randint(1, 10**4)),
                  Fraction(rng.randint(-10**6, 10**6), rng.randint(1, 10**5))) for _ in range(k)]
        lo, hi = Fraction(rng.randint(-50, 0)), Fraction(rng.randint(1, 50))
        crossings = {(b2 - b1) / (a1 - a2) for i, (a1, b1) in enumerate(lines) for (a2, b2) in lines[i + 1:]
                     if a1 != a2 and lo < (b2 - b1) / (a1 - a2) < hi}
        est = plane_estimate(_lines(lines, ctx), lo, hi, abscissae=rng.choice([2, 5, 9, 17]))
        assert est.meetings <= len(crossings)
        # the plane over (lo, hi): sector columns with k roots, section columns with k - 1 (general position)
        e = len(crossings)
        assert est.cells <= (e + 1) * (2 * k + 1) + e * (2 * k - 1)
        assert est.least_roots == k


def test_dense_abscissae_find_every_crossing_of_lines_in_general_position():
    ctx = make_context(["x", "y"])
    lines = [(1, 0), (-1, Fraction(1, 2)), (3, -Fraction(7, 5)), (Fraction(1, 2), Fraction(1, 10))]
    crossings = {(b2 - b1) / (a1 - a2) for i, (a1, b1) in enumerate(lines) for (a2, b2) in lines[i + 1:]
                 if 0 < (b2 - b1) / (a1 - a2) < 1}
    assert plane_estimate(_lines(lines, ctx), Fraction(0), Fraction(1), abscissae=200).meetings == len(crossings)


def test_gaps_over_columns_the_atoms_of_level_one_decide_are_not_counted():
    # 9x^2 < 1 (not linear: the bounding box keeps 0 <= x <= 1) decides every column right of 1/3
    # false: the crossing at x = 1/2 is never lifted
    text = "exists z: 0 < x and x < 1 and 9*x^2 < 1 and y - x > 0 and y + x - 1 > 0 and z^2 < 1"
    matrix = parse_formula(text).body
    ctx = make_context(["x", "y", "z"])
    pset, atom_data = ProjectionSet.of_atoms(matrix, ctx, 3)
    guard = plane_guard(1, 2, 3, Matrix(matrix, atom_data), BoxPruner.of(matrix, {}))
    assert guard is not None
    guard(pset)  # no crossing inside x < 1/3: nothing over the budget of one cell
    wide = parse_formula(text.replace("9*x^2 < 1", "9*x^2 < 4")).body
    pset, atom_data = ProjectionSet.of_atoms(wide, ctx, 3)
    guard = plane_guard(1, 2, 3, Matrix(wide, atom_data), BoxPruner.of(wide, {}))
    assert guard is not None
    with pytest.raises(BudgetExceededError) as err:
        guard(pset)
    assert err.value.limit == "cell_budget" and err.value.phase == "projection"


def test_the_guard_applies_only_to_a_free_bounded_plane_below_the_last_level():
    m = parse_formula("0 < x and x < 1 and y > x and z > y")
    pset, atom_data = ProjectionSet.of_atoms(m, make_context(["x", "y", "z"]), 3)
    compiled, box = Matrix(m, atom_data), BoxPruner.of(m, {})
    assert box is not None
    assert plane_guard(None, 3, 3, compiled, box) is None
    assert plane_guard(10, 1, 3, compiled, box) is None  # y is quantified
    assert plane_guard(10, 2, 2, compiled, box) is None  # the plane is the last level
    assert plane_guard(10, 3, 3, compiled, None) is None  # no bound on x
    assert plane_guard(10, 3, 3, compiled, box) is not None


CROWDED = ("exists z: 0 < x and x < 1 and -1 < z and z < 1 and "
           + " and ".join(f"(y - {a}*x + {b}) * z^2 + {c} > 0" for a, b, c in
                          [(1, 0, 1), (-2, -1, 2), (3, 1, 3), (-5, -3, 1), (7, 2, 2), (-1, -1, 3)]))


def test_a_crowded_plane_stops_the_decomposition_before_its_resultants(monkeypatch):
    # regression: vehicle_deg5_project_2 spent its whole 150 s share in the plane's 61,425 resultants
    # and the order choice (now 4 s to the box fallback through the API)
    full = qe_module.qe(CROWDED, variables=["x", "y"])
    built = full.stats["cells_built"]
    levels: list[int] = []
    real = projection.lazard_projection

    def spy(polys, k, *args, **kwargs):
        levels.append(k)
        return real(polys, k, *args, **kwargs)

    monkeypatch.setattr(projection, "lazard_projection", spy)
    budget = 1000  # the estimate (6,716 cells) is above 4 times this, the decomposition builds 57,907
    with pytest.raises(BudgetExceededError) as err:
        qe_module.qe(CROWDED, variables=["x", "y"], options={"cell_budget": budget})
    assert 2 not in levels and 3 in levels
    assert str(err.value).startswith(f"cell_budget of {budget} cells would be exceeded: the 23 curves of the plane")
    assert err.value.limit == "cell_budget" and err.value.forecast and built > budget * CELLS_MARGIN
    # a budget the estimate fits lets it run
    assert qe_module.qe(CROWDED, variables=["x", "y"], options={"cell_budget": built}).stats["cells_built"] == built


def test_the_estimate_checks_the_budget_before_each_curve():
    ctx = make_context(["x", "y"])
    lines = _lines([(k, 0) for k in range(1, 6)], ctx)
    calls: list[int] = []

    def check() -> None:
        calls.append(1)
        if len(calls) == 7:
            raise BudgetExceededError("time_budget", 1.0)

    with pytest.raises(BudgetExceededError):
        plane_estimate(lines, Fraction(0), Fraction(1), check=check)
    assert len(calls) == 7  # the second abscissa's second curve: not after a whole abscissa


def test_a_gap_with_one_end_over_an_undecided_column_is_not_counted():
    # 9x^2 < 1 decides the columns right of 1/3; the crossing at x = 2/5 lies between the lifted sample
    # abscissa near 3/10 and the decided one near 1/2
    text = "exists z: 0 < x and x < 1 and 9*x^2 < 1 and y - x > 0 and y + x - 4/5 > 0 and z^2 < 1"
    matrix = parse_formula(text).body
    pset, atom_data = ProjectionSet.of_atoms(matrix, make_context(["x", "y", "z"]), 3)
    guard = plane_guard(1, 2, 3, Matrix(matrix, atom_data), BoxPruner.of(matrix, {}))
    assert guard is not None
    guard(pset)
    assert plane_estimate([f.poly for f in pset.levels[2]], Fraction(0), Fraction(1)).meetings == 1


def _mirrored_pairs(k: int) -> str:
    pairs = " and ".join(f"(y - {i} - x + 1/2)*(y - {i} + x - 1/2) > 0" for i in range(k))
    return f"exists z: 0 < x and x < 1 and z^2 < 1 + x and {pairs}"


def test_meetings_that_share_an_abscissa_count_once():
    # regression (review): k pairs of lines mirrored about x = 1/2 meet over that one abscissa; counted
    # one by one they made 1,760 cells of a plane of 399, and a budget the decomposition fits stopped it
    ctx = make_context(["x", "y"])
    lines = [canonical(to_flint(parse_polynomial(f"y - {i} {sign} x {'+' if sign == '-' else '-'} 1/2"), ctx))
             for i in range(20) for sign in "-+"]
    est = plane_estimate(lines, Fraction(0), Fraction(1))
    assert est.meetings == 1 and est.cells == 4 * 40
    built = qe_module.qe(_mirrored_pairs(20), variables=["x", "y"]).stats["cells_built"]
    assert qe_module.qe(_mirrored_pairs(20), variables=["x", "y"],
                        options={"cell_budget": built}).stats["cells_built"] == built


def test_lazards_crowded_plane_leaves_mccallums_that_fits():
    # regression (review): Lazard's projection, computed beside McCallum's under projection "auto", has
    # the trailing coefficients' curves too; over the budget it stopped a decomposition McCallum's fits
    text = ("exists z: 0 < x and x < 1 and z^3 + z + (y - x)*(y + 2*x - 1)*(y - 3*x + 1)*(y + x - 1/2) > 0 "
            "and z^2 < 1")
    free = qe_module.qe(text, variables=["x", "y"])
    assert free.stats["projection"] == "mccallum"
    built = free.stats["cells_built"]
    res = qe_module.qe(text, variables=["x", "y"], options={"cell_budget": built})
    assert res.stats["cells_built"] == built and res.stats["projection"] == "mccallum"



def test_only_lazards_projection_over_the_cell_budget_is_passed_over(monkeypatch):
    real = qe_module._projected
    crowded = {"lazard"}

    def projected(matrix, order, nfree, quant_kinds, ctx, extra, operator, *args):
        if operator in crowded:
            raise BudgetExceededError("cell_budget", 5, "cell_budget of 5 cells would be exceeded: ...", "projection",
                                      "...")
        return real(matrix, order, nfree, quant_kinds, ctx, extra, operator, *args)

    monkeypatch.setattr(qe_module, "_projected", projected)
    text = "exists z: x^2 + y^2 + z^2 < 1 and z > x*y"
    res = qe_module.qe(text, variables=["x", "y"])
    assert res.stats["projection"] == "mccallum" and "lazard" not in res.stats.get("projection_sotd", {})
    crowded.add("mccallum")  # McCallum's over the budget leaves nothing smaller: Lazard's is not tried
    with pytest.raises(BudgetExceededError) as err:
        qe_module.qe(text, variables=["x", "y"])
    assert str(err.value).startswith("cell_budget of 5 cells would be exceeded")
    crowded.discard("mccallum")
    with pytest.raises(BudgetExceededError):  # Lazard's alone, asked for
        qe_module.qe(text, variables=["x", "y"], options={"projection": "lazard"})


def test_a_limit_stops_the_estimate_at_the_gap_that_passes_it():
    # 14 lines in general position cross inside (0, 1): the gaps' cells add up in order, and the later
    # abscissae's roots are not computed once the limit is passed
    rng = random.Random(3)
    ctx = make_context(["x", "y"])
    lines = [(Fraction(rng.randint(-10**4, 10**4), 997), Fraction(rng.randint(-10**4, 10**4), 1009)) for _ in range(14)]
    full = plane_estimate(_lines(lines, ctx), Fraction(0), Fraction(1), abscissae=9)
    assert full.cells > 100
    assert plane_estimate(_lines(lines, ctx), Fraction(0), Fraction(1), abscissae=9, limit=full.cells) == full
    stopped = plane_estimate(_lines(lines, ctx), Fraction(0), Fraction(1), abscissae=9, limit=full.cells // 3)
    assert full.cells // 3 < stopped.cells <= full.cells and stopped.meetings <= full.meetings
    assert stopped.abscissae < full.abscissae


def test_an_order_the_search_found_crowded_is_not_projected_again(monkeypatch):
    # vehicle_deg5_project_2 through the API: both free orders' planes over the cell budget, so the
    # decomposition takes Brown's, which the search had projected already (0.7 s of 2.6 s projected again)
    import cad.ordering as ordering

    both = CROWDED + " and -10 < y and y < 10"  # each free order has a bounded first variable
    projected = _watch_projections(monkeypatch)
    with pytest.raises(BudgetExceededError) as memo:
        qe_module.qe(both, options={"cell_budget": 1000})
    assert projected == [] and memo.value.limit == "cell_budget" and memo.value.phase == "projection"
    # two ways: without the memo's word the decomposition projects that order and says the same
    monkeypatch.setattr(ordering.ProjectionMemo, "crowded", lambda self, *a: None)
    with pytest.raises(BudgetExceededError) as own:
        qe_module.qe(both, options={"cell_budget": 1000})
    assert len(projected) == 1 and str(own.value) == str(memo.value) and own.value.forecast == memo.value.forecast
    # an equational constraint can make the decomposition's projection smaller than the search's: no
    # shortcut then (here the search's plane is over the budget, the decomposition's is not: it lifts)
    monkeypatch.undo()
    projected = _watch_projections(monkeypatch)
    with pytest.raises(BudgetExceededError) as lifted:
        qe_module.qe(both + " and z^3 + x*z - y = 0", options={"cell_budget": 3000})
    assert projected and lifted.value.forecast is None


def test_a_forall_constraint_of_a_shared_disequation_keeps_the_decomposition_projecting(monkeypatch):
    # regression (review of 2269c41): under forall a disjunct E != 0 shared by every conjunct is an
    # equational constraint (the reduced projection); the search's full projection is not the decomposition's
    conjuncts = " and ".join(f"(z^3 + z - x != 0 or z - ({a})*y - ({b})*x - ({c}) > 0)" for a, b, c in
                             [(-2, "3/4", "-2/5"), (-1, "-5/4", "1/5"), (3, "1/4", "1/5"), (2, 0, "-1/5"),
                              ("-5/2", "1/4", "-1/2"), (1, 0, "2/5"), (3, "3/2", "-1/2")])
    text = f"-1 <= x and x <= 1 and -1 <= y and y <= 1 and (forall z: {conjuncts})"
    projected = _watch_projections(monkeypatch)
    with pytest.raises(BudgetExceededError):
        qe_module.qe(text, options={"cell_budget": 2000})
    assert projected


def _watch_projections(monkeypatch) -> list[list[str]]:
    """The orders the decomposition projects (cad.qe._projected), appended as they come."""
    projected: list[list[str]] = []
    real = qe_module._projected

    def spy(matrix, order, *args, **kwargs):
        projected.append(list(order))
        return real(matrix, order, *args, **kwargs)

    monkeypatch.setattr(qe_module, "_projected", spy)
    return projected

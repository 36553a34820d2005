"""cad.projection: the projection set's own pruning, and box pruning checked against the full projection."""

from __future__ import annotations

from fractions import Fraction

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import cad.qe as qe_module
from cad.flintbridge import canonical, make_context, to_flint
from cad.formula import parse_formula, parse_polynomial
from cad.projection import ProjectionSet, project
from tests.cad.oracle import decide


def test_drop_keeps_input_ids_and_renumbers_the_rest():
    ctx = make_context(["x", "y"])
    pset = ProjectionSet(ctx, 2)
    for text in ("x^2 + y^2 - 1", "y - x"):
        pset.add(canonical(to_flint(parse_polynomial(text), ctx)))
    project(pset)
    before = [str(f.poly) for f in pset.levels[1]]
    inputs = [f for f in pset.levels[1] if f.origin == "input"]
    gone = pset.drop(1, lambda f: "x^2" in str(f.poly))
    after = [str(f.poly) for f in pset.levels[1]]
    assert gone == len(before) - len(after)
    assert all(f.id == i for i, f in enumerate(pset.levels[1]))
    assert all(pset.index[str(f.poly)] == (1, f.id) for f in pset.levels[1])
    assert [f.id for f in inputs] == list(range(len(inputs)))


def test_box_pruning_checks_the_budget_before_each_test():
    # regression: the box tests of a level ran without a deadline check; vehicle_deg5_project_2 of
    # planner.json spent 33 s past a 40 s budget in the last level's tests (about a thousand
    # high-degree factors in V_1 tested by Bernstein coefficients) inside an order choice
    from cad.projection import BoxPruner

    ctx = make_context(["x", "y", "z"])
    pset = ProjectionSet(ctx, 3)
    for text in ("x^2 + y^2 + z^2 - 1", "z - x*y", "z - y^2 + 3*x"):
        pset.add(canonical(to_flint(parse_polynomial(text), ctx)))
    checks: list[int] = []
    tests_after: list[int] = []
    tested_levels: set[int] = set()

    class Counting(BoxPruner):
        def __call__(self, fac):
            tests_after.append(len(checks))
            tested_levels.add(fac.level)
            return super().__call__(fac)

    box = {v: (Fraction(-2), Fraction(2)) for v in ("x", "y", "z")}
    project(pset, check=lambda: checks.append(1), needless=Counting(box))
    assert tested_levels == {1, 2}, "derived factors of both lower levels are box-tested"
    # a check ran before every box test, and no two tests share one
    assert all(b > a for a, b in zip([0, *tests_after], tests_after, strict=False))

    class Spent(Exception):
        pass

    def spent() -> None:
        raise Spent

    assert any(f.origin != "input" for f in pset.levels[1])
    with pytest.raises(Spent):
        pset.drop(1, lambda f: True, spent)
    with pytest.raises(Spent):  # the monotone split's pruning of level 1 checks too
        pset.drop_rootless(Fraction(0), Fraction(1), spent)


_coef = st.sampled_from([1, -1, 2, -3])


@st.composite
def _boxed_formula(draw) -> str:
    """Two or three quadratic relations in x, y inside a small box (the box is what prunes)."""
    rels = []
    for _ in range(draw(st.integers(2, 3))):
        a, b, c, d, e = (draw(_coef) for _ in range(5))
        op = draw(st.sampled_from(["<", ">", "<=", ">="]))
        rels.append(f"{a}*x^2 + {b}*y^2 + {c}*x*y + {d}*x + {e} {op} 0")
    lo, hi = draw(st.sampled_from([(-1, 1), (0, 2), (-2, 3)]))
    return " and ".join(rels + [f"{lo} <= x <= {hi}", f"{lo} < y < {hi}"])


_PTS = [{"x": Fraction(i, 3), "y": Fraction(j, 3)} for i in range(-7, 10, 2) for j in range(-7, 10, 2)]


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_boxed_formula())
def test_box_pruning_keeps_the_set(text):
    pruned = qe_module.qe(text, variables=["x", "y"], options={"time_budget": 120})
    with pytest.MonkeyPatch.context() as m:
        m.setattr(qe_module.BoxPruner, "of", staticmethod(lambda *a: None))
        full = qe_module.qe(text, variables=["x", "y"], options={"time_budget": 120})
    assert pruned.contains(_PTS) == full.contains(_PTS)
    f = parse_formula(text)
    for p, g in zip(_PTS[::3], pruned.contains(_PTS[::3]), strict=True):
        assert decide(f, p) == g, (text, p)
    assert pruned.stats.get("projection_factors", 0) <= full.stats.get("projection_factors", 0)


@given(st.fractions(-3, 3, max_denominator=4), st.fractions(0, 3, max_denominator=4))
@settings(max_examples=25, deadline=None)
def test_drop_rootless_keeps_exactly_the_derived_factors_with_a_root_in_the_interval(lo, width):
    from cad.algebraic import compare, real_roots
    from cad.flintbridge import to_univariate, univariate_factors

    hi = lo + width
    ctx = make_context(["x", "y"])
    pset = ProjectionSet(ctx, 2)
    # level-1 factors with roots at +-1/2, +-sqrt(2), 3/2 and none (x^2 + 1), derived from these curves
    for text in ("y^2 - (x^2 - 2)", "y - (4*x^2 - 1)*(x^2 + 1)", "(2*x - 3)*y - 1", "x + 5"):
        pset.add(canonical(to_flint(parse_polynomial(text), ctx)))
    project(pset)
    before = list(pset.levels[1])

    def inside(fac):
        return any(compare(r, lo) >= 0 and compare(r, hi) <= 0
                   for h in univariate_factors(to_univariate(fac.poly, 0)) for r in real_roots(h))

    expected = [str(f.poly) for f in before if f.origin == "input" or inside(f)]
    gone = pset.drop_rootless(lo, hi)
    assert [str(f.poly) for f in pset.levels[1]] == expected
    assert gone == len(before) - len(expected)
    assert all(f.id == i and pset.index[str(f.poly)] == (1, i) for i, f in enumerate(pset.levels[1]))


def test_sotd_order_picks_the_smallest_projection_and_keeps_the_answer():
    from cad.ordering import projection_sotd

    text = "x^2 + y^2 + z^2 < 4 and x*y*z > -1 and z > x^2 - 2 and -2 < x < 2 and -2 < y < 2 and -2 < z < 2"
    chosen = qe_module.qe(text, options={"time_budget": 300})
    assert chosen.stats["heuristic"] in ("sotd", "brown (smallest sotd)")
    tried = {k: v for k, v in chosen.stats["order_candidates_sotd"].items() if isinstance(v, int)}
    order = ",".join(chosen.stats["variable_order"])
    assert tried[order] == min(tried.values())
    from cad.preprocess import simplify, to_nnf

    matrix = simplify(to_nnf(parse_formula(text)), {"x", "y", "z"})  # what qe projects
    assert projection_sotd(matrix, chosen.stats["variable_order"], None) == tried[order]
    given = qe_module.qe(text, variables=["z", "y", "x"], options={"time_budget": 300})
    pts = [{"x": Fraction(i, 2), "y": Fraction(j, 2), "z": Fraction(k, 3)}
           for i in range(-3, 4, 2) for j in range(-3, 4, 3) for k in range(-5, 6, 2)]
    assert chosen.contains(pts) == given.contains(pts)


def test_projection_sotd_stops_early_exactly_when_the_sum_exceeds_the_bound():
    from itertools import permutations

    from cad.ordering import projection_sotd
    from cad.preprocess import simplify, to_nnf

    text = "x^2 + y^2 + z^2 < 4 and x*y*z > -1 and z > x^2 - 2 and -2 < x < 2 and -2 < y < 2 and -2 < z < 2"
    matrix = simplify(to_nnf(parse_formula(text)), {"x", "y", "z"})
    for order in permutations(["x", "y", "z"]):
        full = projection_sotd(matrix, list(order), None)
        assert isinstance(full, int)
        # a bound below the sum stops the candidate (None); at or above it, the sum comes back unchanged
        for above in (0, full // 3, full - 1):
            assert projection_sotd(matrix, list(order), None, above=above) is None, (order, above)
        for above in (full, full + 1, 10 * full):
            assert projection_sotd(matrix, list(order), None, above=above) == full, (order, above)


def test_quantifier_blocks_are_ordered_by_brown_and_the_answer_stays():
    from cad.ordering import block_orders
    from cad.preprocess import prenex, simplify, to_nnf

    # the convexity of the unit square (classic.json): written with l last, projected best with l outermost
    body = ("(0 < x1 < 1 and 0 < y1 < 1 and 0 < x2 < 1 and 0 < y2 < 1 and 0 < l and l < 1) implies "
            "(0 < x1 + l*(-x1 + x2) < 1 and 0 < y1 + l*(-y1 + y2) < 1)")
    text = "forall x1, y1, x2, y2, l: " + body
    blocks, matrix = prenex(to_nnf(parse_formula(text)))
    ordered = block_orders(simplify(matrix, {"x1", "y1", "x2", "y2", "l"}), blocks)
    assert [k for k, _ in ordered] == ["forall"] and sorted(ordered[0][1]) == sorted(blocks[0][1])
    assert ordered[0][1][0] == "l"  # l occurs in the most terms: projected last
    res = qe_module.qe(text, options={"time_budget": 600})
    assert res.truth is True and res.stats["variable_order"] == ordered[0][1]
    # a false variant (l may reach 2) is still false in any written order
    bad = body.replace("l < 1)", "l < 2)")
    for prefix in ("forall x1, y1, x2, y2, l: ", "forall l, y2, x2, y1, x1: "):
        assert qe_module.qe(prefix + bad, options={"time_budget": 600}).truth is False
    # blocks of one variable and the kinds are untouched
    two = [("exists", ["c"]), ("forall", ["b", "a"])]
    davenport = "exists c: forall b, a: ((a = d and b = c) or (a = c and b = 1)) implies a^2 = b"
    _, m = prenex(to_nnf(parse_formula(davenport)))
    out = block_orders(m, two)
    assert out[0] == ("exists", ["c"]) and out[1][0] == "forall" and sorted(out[1][1]) == ["a", "b"]


def test_a_quantifier_block_takes_the_order_of_smallest_sotd(monkeypatch):
    """QEPCAD B's application test 3 (classic.json qepcad_app_forall_bx): Brown's order x, b of the block
    forall b, x projects a larger set than b, x; the block takes b, x, and the answer is the one of
    Brown's order."""
    import json
    from pathlib import Path

    from cad.ordering import block_sotd_orders, projection_sotd
    from cad.preprocess import prenex, simplify, to_nnf

    monkeypatch.setattr("cad.ordering.MIN_CANDIDATE_SECONDS", 1e9)  # no candidate cut by time on a busy machine
    # Gauss elimination removes b (its coefficient 2*y0 is positive where the disjunct y0 <= 0 is false):
    # kept here, the block of two stays
    monkeypatch.setattr(qe_module, "eliminate_linear", lambda blocks, matrix: (blocks, matrix, []))
    problems = json.loads((Path(__file__).resolve().parents[2] / "benchmarks" / "classic.json").read_text())
    text = next(p["formula"] for p in problems if p["name"] == "qepcad_app_forall_bx")
    res = qe_module.qe(text, variables=["x0", "y0"])
    tried = res.stats["quantified_order_candidates_sotd"]
    assert res.stats["variable_order"] == ["x0", "y0", "b", "x"] and tried["b,x"] < tried["x,b"]
    blocks, matrix = prenex(to_nnf(parse_formula(text)))
    matrix = simplify(matrix, {"x0", "y0", "b", "x"})
    for label, score in tried.items():
        assert projection_sotd(matrix, ["x0", "y0", *label.split(",")], None, innermost="forall") == score
    # the free order stays as given, and a block of one variable is left alone
    out, here = block_sotd_orders(matrix, ["x0", "y0"], [("forall", ["x", "b"])], None)
    assert out == [("forall", ["b", "x"])] and here == tried
    assert block_sotd_orders(matrix, ["x0", "y0"], [("forall", ["b"]), ("forall", ["x"])], None) == (
        [("forall", ["b"]), ("forall", ["x"])], {})
    monkeypatch.setattr(qe_module, "block_sotd_orders", lambda m, free, bl, deadline, memo=None, cells=None: (bl, {}))
    brown = qe_module.qe(text, variables=["x0", "y0"])
    assert brown.stats["variable_order"] == ["x0", "y0", "x", "b"]
    pts = [{"x0": Fraction(i, 3), "y0": Fraction(j, 2)} for i in range(-7, 8) for j in range(-5, 6)]
    assert res.contains(pts) == brown.contains(pts)
    assert res.stats["cells_built"] < brown.stats["cells_built"]


def test_order_choices_are_made_once_per_elimination(monkeypatch):
    """Brown's derivative augmentation projects the same matrix in every round: the rounds replay the first
    round's order candidates from the memo (the same orders, so the later rounds can inherit the earlier
    truth), and a block choice's reference, the free order's winner, is not projected twice."""
    from cad import ordering

    calls: list[tuple[str, ...]] = []
    real = ordering.projection_sotd

    def counted(matrix, order, *args, **kwargs):
        calls.append(tuple(order))
        return real(matrix, order, *args, **kwargs)

    monkeypatch.setattr(ordering, "projection_sotd", counted)
    res = qe_module.qe("forall x: x^4 + p*x^2 + q*x + r >= 0")
    assert res.stats["derivatives_added"] >= 1 and res.stats["free_cells_inherited"] > 0
    assert len(calls) == len(set(calls)) == len(res.stats["order_candidates_sotd"])
    # a quantifier block after the free order: its reference is the free order's winner, from the memo
    calls.clear()
    res = qe_module.qe("exists a, b: x*b - y*a > 0 and a^2 + b^2 < 1 and a*b > x")
    free_tried, blocks_tried = res.stats["order_candidates_sotd"], res.stats["quantified_order_candidates_sotd"]
    assert len(free_tried) == len(blocks_tried) == 2
    assert len(calls) == len(set(calls)) == 3
    memo = ordering.ProjectionMemo()
    matrix = parse_formula("x*b - y*a > 0 and a^2 + b^2 < 1")
    first = ordering.block_sotd_orders(matrix, ["x", "y"], [("exists", ["a", "b"])], None, memo)
    calls.clear()
    assert ordering.block_sotd_orders(matrix, ["x", "y"], [("exists", ["a", "b"])], None, memo) == first
    assert calls == []


# ---------------------------------------------------------------------------- pace of a level's resultants
@given(st.integers(min_value=0, max_value=4000))
def test_spread_order_is_a_permutation_whose_prefixes_sample_every_third(n):
    from cad.projection import spread_order

    order = list(spread_order(n))
    assert sorted(order) == list(range(n))
    if n >= 3:
        # the rate of the first resultants stands for the whole level only if they come from all of it
        assert {3 * i // n for i in order[:max(4, n // 10)]} == {0, 1, 2}


def test_resultants_come_out_in_pair_order_whatever_order_computes_them():
    from itertools import combinations

    from cad.flintbridge import resultant
    from cad.projection import lazard_projection

    ctx = make_context(["x", "y"])
    texts = ["x^2 + y^2 - 1", "y - x", "y^3 - x", "x*y - 2", "y^2 + x - 3", "2*y - x^2 + 1", "y + x^3"]
    polys = [canonical(to_flint(parse_polynomial(t), ctx)) for t in texts]
    seen: list[tuple[int, int]] = []
    out = lazard_projection(polys, 2, pace=lambda done, total: seen.append((done, total)))
    got = [str(p) for p, origin in out if origin.startswith("resultant")]
    assert got == [str(resultant(f, h, 1)) for f, h in combinations(polys, 2)]
    assert seen == [(i, 21) for i in range(22)]  # once before the resultants, then after each


class _Clock:
    """A clock that advances ``step`` seconds at each reading."""

    def __init__(self, step: float, start: float = 1000.0):
        self.now = start - step
        self.step = step

    def __call__(self) -> float:
        self.now += self.step
        return self.now


def test_pace_stops_a_level_predicted_to_overrun_and_names_the_numbers():
    from cad.errors import BudgetExceededError
    from cad.projection import FORECAST_AFTER_SECONDS, FORECAST_MARGIN, Pace

    clock = _Clock(1.0)
    pace = Pace(2, deadline=1100.0, clock=clock)  # reads 1000
    pace(0, 1000)  # 1001: the rate is measured from here, not from the pace's creation
    for done in range(1, int(FORECAST_AFTER_SECONDS)):
        pace(done, 1000)  # under FORECAST_AFTER_SECONDS spent: no forecast, however slow
    with pytest.raises(BudgetExceededError) as err:
        pace(int(FORECAST_AFTER_SECONDS), 1000)  # 1 s a resultant: 998 s more against 97 s left
    e = err.value
    assert e.limit == "time_budget" and e.phase == "projection"
    assert e.forecast is not None and "level 2 needs 1,000 resultants" in e.forecast
    assert "about 998 s more" in e.forecast and "with 97 s left" in e.forecast
    assert 998 > FORECAST_MARGIN * 97
    # the level's own share of the budget (qe names the caller's), and no value in the message
    assert e.value == 99.0 and str(e) == f"time_budget would be exceeded: {e.forecast}"


def test_pace_lets_a_level_that_fits_finish_and_stops_one_that_overruns_once_its_margin_is_gone():
    from cad.errors import BudgetExceededError
    from cad.projection import FORECAST_MARGIN, Pace

    total = 40
    # 1 s a resultant, the deadline after the last one: never stopped
    clock = _Clock(1.0)
    pace = Pace(3, deadline=1001.0 + total + 1, clock=clock)
    pace(0, total)
    for done in range(1, total + 1):
        pace(done, total)
    # the deadline halfway: after d resultants the rest needs total - d seconds with total / 2 - d left,
    # more than FORECAST_MARGIN times that once d > total / 4
    clock = _Clock(1.0)
    pace = Pace(3, deadline=1001.0 + total / 2, clock=clock)
    pace(0, total)
    stopped = None
    for done in range(1, total + 1):
        try:
            pace(done, total)
        except BudgetExceededError:
            stopped = done
            break
    assert stopped is not None and stopped > total // 4
    assert total - stopped > FORECAST_MARGIN * (total / 2 - stopped)
    assert not total - (stopped - 1) > FORECAST_MARGIN * (total / 2 - (stopped - 1))


def test_pace_leaves_an_overrun_to_the_budget_check():
    # past the deadline the rest is no forecast ("with 0 s left"): the budget's own check reports it
    from cad.projection import Pace

    clock = _Clock(10.0)
    pace = Pace(2, deadline=1015.0, clock=clock)
    pace(0, 100)  # 1010
    pace(1, 100)  # 1020: past the deadline, 990 s more needed, and no forecast
    assert clock.now == 1020.0


def test_a_forecast_reaches_the_caller_of_qe_with_its_reason(monkeypatch):
    # regression: the degree-4 vehicle with a symbolic torque bound spent its whole 300 s budget in
    # a projection level of 3.6 million resultants, then answered budget_exceeded; the level's rate
    # now stops it after FORECAST_AFTER_SECONDS (here a clock that runs 40 s a reading, independent
    # of the machine's speed)
    import cad.projection as projection
    from cad.errors import BudgetExceededError

    real = projection.Pace
    # the clock starts 100 s before the level's deadline, whenever the level starts
    monkeypatch.setattr(projection, "Pace",
                        lambda level, deadline: real(level, deadline, clock=_Clock(40.0, deadline - 100)))
    text = "exists z: x^2 + y^2 + z^2 < 1 and x*y*z > 1/10 and x + y + z < 1 and z^3 - x*y > 0"
    with pytest.raises(BudgetExceededError) as err:
        qe_module.qe(text, variables=["x", "y"], options={"time_budget": 100})
    assert str(err.value).startswith("time_budget of 100 s would be exceeded: the projection of level ")
    assert err.value.forecast is not None and err.value.value == 100
    # without a time budget the projection gets no deadline, so no pace, and the problem completes
    assert qe_module.qe(text, variables=["x", "y"]).cells is not None


def test_the_pair_filter_checks_the_deadline_before_any_resultant(monkeypatch):
    # regression: a level's pairs were all filtered (3.6 million on vehicle_deg4_symbolic_umax) before the
    # first deadline check
    import cad.projection as projection
    from cad.errors import BudgetExceededError
    from cad.projection import lazard_projection

    monkeypatch.setattr(projection, "PAIR_CHECK_STRIDE", 10)
    monkeypatch.setattr(projection, "resultant", lambda *a: pytest.fail("a resultant before the deadline check"))
    ctx = make_context(["x", "y"])
    polys = [canonical(to_flint(parse_polynomial(f"y - {k}*x - {k * k}"), ctx)) for k in range(1, 31)]  # 435 pairs
    filtered: list[int] = []
    checks: list[int] = []

    def check() -> None:
        checks.append(len(filtered))
        if len(checks) == 33:  # the polynomials' own loop checks 30 times, then the filter every 10 pairs
            raise BudgetExceededError("time_budget", 1.0)

    with pytest.raises(BudgetExceededError):
        lazard_projection(polys, 2, check=check, pair_filter=lambda k, f, h: filtered.append(1) or True)
    assert checks[30:] == [0, 10, 20] and len(filtered) == 20


def test_an_order_candidate_stopped_by_a_forecast_says_so(monkeypatch):
    import cad.ordering as ordering
    from cad.errors import BudgetExceededError

    def forecast(*args, **kwargs):
        raise BudgetExceededError("time_budget", 1.0, phase="projection",
                                  forecast="the projection of level 2 needs ...")

    matrix = parse_formula("x^2 + y^2 < 1")
    monkeypatch.setattr(ordering, "projection_sotd", forecast)
    assert ordering.smallest_projection(matrix, [["x", "y"]], ["x,y"], None) == (
        None, {"x,y": "predicted over the time budget"})
    # a later candidate: the reference keeps its sum
    calls: list[int] = []

    def second_forecasts(*args, **kwargs):
        calls.append(1)
        if len(calls) == 1:
            return 7
        return forecast()

    monkeypatch.setattr(ordering, "projection_sotd", second_forecasts)
    assert ordering.smallest_projection(matrix, [["x", "y"], ["y", "x"]], ["x,y", "y,x"], None) == (
        0, {"x,y": 7, "y,x": "predicted over its time share"})


def test_an_order_whose_plane_is_too_crowded_gives_way_to_the_next(monkeypatch):
    import cad.ordering as ordering
    from cad.errors import BudgetExceededError

    def crowded(matrix, order, *args, **kwargs):
        if order[0] == "x":
            raise BudgetExceededError("cell_budget", 10, phase="projection", forecast="the 9 curves ...")
        return 5

    matrix = parse_formula("x^2 + y^2 < 1")
    monkeypatch.setattr(ordering, "projection_sotd", crowded)
    # the reference over the cell budget: the next order is projected within the deadline alone, and wins
    assert ordering.smallest_projection(matrix, [["x", "y"], ["y", "x"]], ["x,y", "y,x"], None, cells=10) == (
        1, {"x,y": ordering.OVER_CELLS, "y,x": 5})
    # every order over it: none is chosen (the decomposition then stops in the reference's plane itself)
    monkeypatch.setattr(ordering, "projection_sotd", lambda *a, **k: crowded(["x"], ["x"]))
    assert ordering.smallest_projection(matrix, [["x", "y"], ["y", "x"]], ["x,y", "y,x"], None, cells=10) == (
        None, {"x,y": ordering.OVER_CELLS, "y,x": ordering.OVER_CELLS})
    memo = ordering.ProjectionMemo()
    assert ordering.smallest_projection(matrix, [["x", "y"]], ["x,y"], None, memo=memo, cells=10) == (
        None, {"x,y": ordering.OVER_CELLS})
    # the memo keeps that outcome: the reference is not projected again
    monkeypatch.setattr(ordering, "projection_sotd", lambda *a, **k: pytest.fail("projected again"))
    assert ordering.smallest_projection(matrix, [["x", "y"]], ["x,y"], None, memo=memo, cells=10) == (
        None, {"x,y": ordering.OVER_CELLS})



def test_after_an_order_over_the_cell_budget_the_next_gets_a_share_of_its_time(monkeypatch):
    import cad.ordering as ordering
    from cad.errors import BudgetExceededError

    caps: list[float | None] = []

    def crowded_then_slow(matrix, order, deadline, *args, **kwargs):
        caps.append(deadline)
        if order[0] == "x":
            raise BudgetExceededError("cell_budget", 10, phase="projection", forecast="the 9 curves ...")
        raise BudgetExceededError("time_budget", 0.0, "order candidate over its share of the time")

    matrix = parse_formula("x^2 + y^2 < 1")
    monkeypatch.setattr(ordering, "projection_sotd", crowded_then_slow)
    far = 10**9 + 0.0
    out = ordering.smallest_projection(matrix, [["x", "y"], ["y", "x"]], ["x,y", "y,x"], far, cells=10)
    assert out == (None, {"x,y": ordering.OVER_CELLS, "y,x": "over its time share"})
    assert caps[0] == far and caps[1] is not None and caps[1] < far  # a share, not the whole deadline
    # a block whose every order is over the cell budget keeps Brown's order, and so do the blocks outside it
    monkeypatch.setattr(ordering, "projection_sotd", lambda *a, **k: crowded_then_slow(matrix, ["x"], None))
    blocks = [("exists", ["a", "b"]), ("exists", ["c", "d"])]
    got, tried = ordering.block_sotd_orders(parse_formula("a*b*c*d*x > 0"), ["x"], blocks, None, cells=10)
    assert got == blocks and set(tried.values()) == {ordering.OVER_CELLS}


def test_the_deadline_is_checked_between_the_factorisations_of_a_level(monkeypatch):
    # regression: a level's resultants were all factored without a check (9 s past a 40 s budget on the
    # degree-5 vehicle with a symbolic torque bound); the check here fails once 3 have been factored
    import cad.projection as projection_module
    from cad.errors import BudgetExceededError

    factored: list[int] = []
    real = projection_module.irreducible_factors

    def counted(p):
        factored.append(1)
        return real(p)

    def check() -> None:
        if len(factored) >= 3:
            raise BudgetExceededError("time_budget", 1.0, "spent", "projection")

    monkeypatch.setattr(projection_module, "irreducible_factors", counted)
    ctx = make_context(["x", "y"])
    pset = ProjectionSet(ctx, 2)
    for t in ["y^2 + x*y - 1", "y^3 - x", "y^2 - x^2 - 2", "x*y^2 + y + 3"]:
        pset.add(canonical(to_flint(parse_polynomial(t), ctx)))
    with pytest.raises(BudgetExceededError):
        project(pset, check=check)
    assert len(factored) == 3
    factored.clear()
    project(pset)  # without a check every one of them (coefficients, discriminants, resultants)
    assert len(factored) > 10

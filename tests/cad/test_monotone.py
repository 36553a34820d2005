"""The split of a set monotone in its leading variable (cad.monotone) against the whole decomposition
and against direct evaluation of the input at exact points."""

from __future__ import annotations

import itertools
import random
from fractions import Fraction

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cad.errors import BudgetExceededError
from cad.formula import evaluate_at, parse_formula
from cad.monotone import MonotoneSplit, _threshold
from cad.preprocess import prenex, to_nnf
from cad.qe import qe

BOX = "0 < x and x < 1 and 0 < y and y < 1"


def _points(names: list[str], extra: dict[str, list[Fraction]], count: int, seed: int) -> list[dict]:
    """Points biased to corners: small-denominator rationals, the given values, and random ones."""
    rnd = random.Random(seed)
    simple = [Fraction(k, 4) for k in range(-4, 13)] + [Fraction(1, 3), Fraction(2, 3)]
    out = []
    for _ in range(count):
        p = {}
        for v in names:
            pool = simple + extra.get(v, [])
            p[v] = rnd.choice(pool) if rnd.random() < 0.7 else Fraction(rnd.randint(-40, 130), rnd.randint(1, 37))
        out.append(p)
    return out


def _agree(text: str, variables: list[str], cuts_at: list[Fraction], seed: int = 0) -> dict:
    split = qe(text, variables=variables)
    whole = qe(text, variables=variables, options={"monotone_split": False})
    f = parse_formula(text)
    pts = _points(variables, {variables[0]: cuts_at}, 300, seed)
    assert split.contains(pts) == whole.contains(pts)
    if "exists" not in text:  # quantifier-free: the input itself decides each point
        assert split.contains(pts) == [evaluate_at(f, p) for p in pts]
    if split.formula is not None:
        g = parse_formula(split.formula)
        assert [evaluate_at(g, p) for p in pts] == whole.contains(pts)
    return split.stats


def test_symbolic_upper_bound_matches_the_whole_decomposition():
    text = f"{BOX} and x^2 + y < p and x - y^2 + 1/2 < p and 2*p - x*y - 1 > 0"
    stats = _agree(text, ["p", "x", "y"], [Fraction(1, 2), Fraction(2), Fraction(3, 2)])
    info = stats["monotone_split"]
    assert info["used"] and info["grows_with"] == "+"
    # the slice stops changing once p exceeds the largest of the three bounds on the box (2)
    assert Fraction(info["constant_from"]) >= 2
    assert Fraction(info["constant_from"]) - 2 <= Fraction(1, 100)


def test_bound_from_below_grows_as_the_parameter_decreases():
    text = f"{BOX} and p < 2 - x^2 - y and p + x*y < 1"
    stats = _agree(text, ["p", "x", "y"], [Fraction(0), Fraction(-1), Fraction(1)], seed=1)
    info = stats["monotone_split"]
    assert info["used"] and info["grows_with"] == "-"
    assert Fraction(info["empty_through"]) >= 1  # p < 2 - x^2 - y <= 2 and p < 1 - x*y <= 1


def test_existential_block_keeps_the_split_exact():
    text = f"exists z: {BOX} and 0 < z and z < 1 and x + z^2 < p and y - z < p"
    stats = _agree(text, ["p", "x", "y"], [Fraction(0), Fraction(1), Fraction(2)], seed=2)
    assert stats["monotone_split"]["used"]


def test_empty_set_is_false():
    text = f"{BOX} and x + y < p and p < -1/2 + 0*x"  # the second bound has the other side: no split
    r = qe(f"{BOX} and x + y < p and x - y < p and x + y > 3", variables=["p", "x", "y"])
    assert r.empty and r.formula == "false"
    assert "monotone_split" not in qe(text, variables=["p", "x", "y"]).stats


def test_shapes_that_are_not_split():
    for text in (
        f"{BOX} and x < p and p < y + 2",          # bounds on both sides
        f"{BOX} and x*p < 1 and y < p",            # a coefficient that is not constant
        f"{BOX} and x < p^2 and y < p",            # not linear in p
        f"{BOX} and (x < p or y < p)",             # p under a disjunction
        f"forall z: {BOX} and x + z < p and y < p",  # a universal block
    ):
        blocks, matrix = prenex(to_nnf(parse_formula(text)))
        assert MonotoneSplit.of(matrix, blocks, "p") is None, text


def test_instantiation_on_both_sides_of_the_cut():
    text = f"{BOX} and x^2 + y < p and x - y^2 + 1/2 < p"
    r = qe(text, variables=["p", "x", "y"])
    hi = Fraction(r.stats["monotone_split"]["constant_from"])
    for value in (Fraction(1, 2), Fraction(1), hi, hi + 5):
        inst = r.instantiate({"p": value})
        f = parse_formula(text)
        pts = [{"x": Fraction(i, 7), "y": Fraction(j, 7)} for i, j in itertools.product(range(-1, 9), repeat=2)]
        assert inst.contains(pts) == [evaluate_at(f, {"p": value, **q}) for q in pts]


def test_threshold_brackets_a_monotone_predicate():
    for t in (Fraction(0), Fraction(-7, 3), Fraction(1000), Fraction(1, 1024)):
        a, b = _threshold(lambda c, t=t: c >= t)
        assert a < t <= b and b - a <= max(1, abs(a), abs(b)) / 1024
    assert _threshold(lambda c: True) is None and _threshold(lambda c: False) is None


@pytest.mark.parametrize("calls", [1, 2, 4, 6, 9])
def test_a_threshold_out_of_time_keeps_its_bracket(calls):
    # regression: a deadline in the bisection threw the whole split away; the bracket found so far is
    # as valid (pred false at its left end, true at its right), only wider
    t = Fraction(37, 3)
    seen: list[tuple[Fraction, bool]] = []

    def pred(c: Fraction) -> bool:
        if len(seen) == calls:
            raise BudgetExceededError("time_budget", 0, "out of time")
        seen.append((c, c >= t))
        return c >= t

    try:
        a, b = _threshold(pred)
    except BudgetExceededError:
        assert not any(v for _, v in seen) or all(v for _, v in seen)  # no bracket yet: nothing to keep
        return
    assert (a, False) in seen and (b, True) in seen and a < t <= b
    full = _threshold(lambda c: c >= t)
    assert full is not None and b - a >= full[1] - full[0]


coeff = st.integers(-3, 3)


@settings(max_examples=8, deadline=None)
@given(st.lists(st.tuples(coeff, coeff, coeff, coeff, coeff), min_size=2, max_size=3), st.integers(0, 10**6))
def test_random_bounds_against_direct_evaluation(rows, seed):
    """Random quadratic bounds c_k(x, y) < p on the unit box: membership equals the input's truth."""
    bounds = [f"{a}*x^2 + {b}*x*y + {c}*y + {d}*x + {e} < p" for a, b, c, d, e in rows]
    text = " and ".join([BOX, *bounds])
    r = qe(text, variables=["p", "x", "y"])
    f = parse_formula(text)
    pts = _points(["p", "x", "y"], {}, 150, seed)
    assert r.contains(pts) == [evaluate_at(f, p) for p in pts]
    if r.formula is not None:
        g = parse_formula(r.formula)
        assert [evaluate_at(g, p) for p in pts] == [evaluate_at(f, p) for p in pts]


def test_planner_speed_limit_is_split_and_exact():
    """benchmarks/planner.json's symbolic speed limit: cut where the set is empty (Vmax below 1, the
    final speed) and where it stops changing (Vmax = 2 bounds V_1 < 2 from above); cells and formula
    against the builder's formula at points biased to the cuts."""
    import json
    from pathlib import Path

    from models.builder import build_problem

    planner = json.loads((Path(__file__).resolve().parents[2] / "benchmarks" / "planner.json").read_text())
    request = next(p["request"] for p in planner if p["name"] == "vehicle_deg3_symbolic_vmax")
    prob = build_problem(request)
    r = qe(prob.formula, parameters=list(prob.parameters))
    info = r.stats["monotone_split"]
    assert info["used"] and Fraction(info["empty_through"]) < 1 <= Fraction(info["constant_from"]) <= 2
    f = parse_formula(str(prob.formula))
    g = parse_formula(r.formula)
    rnd = random.Random(9)
    near = [Fraction(1), Fraction(2), Fraction(4, 3), Fraction(1023, 1024), Fraction(2049, 1024)]
    pts = [{"Vmax": rnd.choice(near) if rnd.random() < 0.5 else Fraction(rnd.randint(0, 40), 16),
            "V_1": Fraction(rnd.randint(-4, 36), 16), "V_2": Fraction(rnd.randint(-20, 30), 16)} for _ in range(400)]
    want = [evaluate_at(f, p) for p in pts]
    assert any(want) and not all(want)
    assert r.contains(pts) == want
    assert [evaluate_at(g, p) for p in pts] == want


def test_the_order_is_chosen_between_the_cuts():
    """With no order given, a set split in its first parameter chooses the order of the rest on the
    decomposition between the cuts (where the parameter, and so the box, is bounded): the candidates'
    sotd are those of the formula between the cuts, and the result is the one of that order given."""
    import json
    from pathlib import Path

    from cad.monotone import MonotoneSplit
    from cad.ordering import sotd_order
    from cad.preprocess import prenex, simplify, to_nnf
    from models.builder import build_problem

    planner = json.loads((Path(__file__).resolve().parents[2] / "benchmarks" / "planner.json").read_text())
    prob = build_problem(next(p["request"] for p in planner if p["name"] == "vehicle_deg3_symbolic_vmax"))
    r = qe(prob.formula, parameters=list(prob.parameters))
    info = r.stats["monotone_split"]
    assert info["used"] and r.free_variables[0] == "Vmax"
    blocks, matrix = prenex(to_nnf(parse_formula(prob.formula)))
    matrix = simplify(matrix, {"Vmax", "V_1", "V_2"})
    split = MonotoneSplit.of(matrix, blocks, "Vmax")
    between = simplify(split.between(Fraction(info["empty_through"]), Fraction(info["constant_from"])),
                       {"Vmax", "V_1", "V_2"})
    _, _, tried = sotd_order(between, ["Vmax"], ["V_2", "V_1"], [], None)
    _, _, whole = sotd_order(matrix, ["Vmax"], ["V_2", "V_1"], [], None)
    assert r.stats["order_candidates_sotd"] == tried != whole
    given = qe(prob.formula, variables=r.free_variables[1:], parameters=list(prob.parameters))
    assert (given.cells, given.formula) == (r.cells, r.formula)


def test_a_free_variable_that_simplifying_removes_stays_free():
    # regression: the order chosen between the cuts knew only the variables left after simplifying, so
    # w (in a tautology) dropped out of the result's free variables
    r = qe("p >= x and p >= y and x^2 + y^2 <= 1 and (w >= 0 or w < 0)", parameters=["p"])
    assert r.stats["monotone_split"]["used"] and sorted(r.free_variables) == ["p", "w", "x", "y"]
    assert r.contains([{"p": "1", "x": "0", "y": "0", "w": "5"}, {"p": "-1", "x": "0", "y": "0", "w": "5"}]) \
        == [True, False]


def test_a_simple_threshold_is_closed_at_once():
    # a critical value of small denominator ends the search one sentence after the bisection meets it
    for t in (Fraction(6), Fraction(3, 2), Fraction(-5, 4)):
        calls: list[Fraction] = []

        def holds(c: Fraction, t: Fraction = t, calls: list[Fraction] = calls) -> bool:
            calls.append(c)
            return c >= t

        a, b = _threshold(holds)
        assert a < t <= b and b == t and b - a <= max(1, abs(a), abs(b)) / 1024
        assert len(calls) <= 12, (t, len(calls))
    # a threshold that is no simple number is still bracketed to the relative width
    a, b = _threshold(lambda c: c >= Fraction(1000, 7))
    assert a < Fraction(1000, 7) <= b and b - a <= max(1, abs(a), abs(b)) / 1024


def test_cuts_out_of_time_keep_a_valid_upper_cut():
    # the sentences run out after k of them: no cut before the upper cut's bracket exists, then an upper
    # cut alone (the lower one given up), then both; each cut is checked by its own sentence
    text = f"{BOX} and x^2 + y < p and x - y^2 + 1/2 < p and 2*p - x*y - 1 > 0"
    blocks, matrix = prenex(to_nnf(parse_formula(text)))
    split = MonotoneSplit.of(matrix, blocks, "p")
    assert split is not None

    def truth(sentence) -> bool:
        return bool(qe(sentence).truth)

    shapes = set()
    for k in range(0, 30, 3):
        calls = [0]

        def decide(sentence, deadline, k=k, calls=calls):
            if calls[0] == k:
                raise BudgetExceededError("time_budget", 0, "out of time")
            calls[0] += 1
            return truth(sentence)

        cuts = split.cuts(decide, None)
        if cuts is None:
            shapes.add("none")
            continue
        lo, hi = cuts
        assert not truth(split.violated_at(hi))  # the slice is Q's from hi on
        if lo is None:
            shapes.add("upper")
        else:
            shapes.add("both")
            assert not truth(split.nonempty_at(lo)) and lo < hi
    assert shapes == {"none", "upper", "both"}


def test_the_cuts_stop_when_their_sentences_would_not_fit_their_time():
    """On a simulated clock (no wall-clock time), against a deadline 100 units away: sentences of 1 unit
    each find the cuts of the unlimited search; sentences just under 100 / MIN_SENTENCES units stop the
    search after the first (MIN_SENTENCES more would not fit in what is left); and a sentence is given at
    most 1 / MIN_SENTENCES of the time left, so a longer one runs out and ends the search without a cut."""
    from cad.monotone import MIN_SENTENCES

    text = f"{BOX} and x^2 + y < p and x - y^2 + 1/2 < p and 2*p - x*y - 1 > 0"
    blocks, matrix = prenex(to_nnf(parse_formula(text)))
    split = MonotoneSplit.of(matrix, blocks, "p")
    assert split is not None
    unlimited = split.cuts(lambda s, d: bool(qe(s).truth), None)
    assert unlimited is not None

    reasons: list[str] = []

    def run(cost: float, deadline: float = 100.0) -> tuple[object, list[float]]:
        now = [0.0]
        given: list[float] = []
        reasons.clear()

        def decide(sentence, dl):
            given.append(dl - now[0])
            if now[0] + cost > dl:
                now[0] = dl
                raise BudgetExceededError("time_budget", dl, "out of time")
            now[0] += cost
            return bool(qe(sentence).truth)

        return split.cuts(decide, deadline, clock=lambda: now[0], stopped=reasons), given

    cheap, given = run(1.0)
    assert cheap == unlimited and len(given) > MIN_SENTENCES and reasons == []
    assert all(g <= 100.0 / MIN_SENTENCES for g in given)
    costly, given = run(100.0 / (MIN_SENTENCES + 0.5))  # within a sentence's share, but too many for the rest
    assert costly is None and len(given) == 1
    assert len(reasons) == 1 and reasons[0].startswith("upper cut:") and "more sentences at" in reasons[0]
    slow, given = run(3 * 100.0 / MIN_SENTENCES)
    assert slow is None and given == [pytest.approx(100.0 / MIN_SENTENCES)]
    assert reasons == ["upper cut: out of time"]

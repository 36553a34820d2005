"""Parameters placed after the other free variables (cad.ordering.trailing_parameters): the same set as
with them first and as the input evaluated exactly, and instantiation by a new decomposition against
instantiation by restriction."""

from __future__ import annotations

import json
import random
from fractions import Fraction
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import cad.ordering as ordering
from cad.errors import InvalidInputError
from cad.formula import evaluate_at, parse_formula
from cad.ordering import plane_pairs, trailing_parameters
from cad.preprocess import prenex, simplify, to_nnf
from cad.qe import qe

F = Fraction
PLANNER = json.loads((Path(__file__).resolve().parents[2] / "benchmarks" / "planner.json").read_text())


def _planner(name: str) -> tuple[str, list[str]]:
    from models.builder import build_problem

    prob = build_problem(next(p for p in PLANNER if p["name"] == name)["request"])
    return prob.formula, list(prob.parameters)


def _near_cells(res, rng: random.Random, count: int) -> list[dict[str, Fraction]]:
    """Rational points at and beside the cells' samples (the set's corners are where answers differ)."""
    out = []
    for _ in range(count):
        cell = rng.choice(res.cells)
        point = {}
        for e in cell["sample"]:
            x = F(e["approx"]).limit_denominator(64)
            point[e["var"]] = x + F(rng.choice([0, 0, 1, -1, 3, -3, 16, -16]), rng.choice([16, 64, 256]))
        out.append(point)
    return out


def _matrix(text: str, names: set[str]):
    _, m = prenex(to_nnf(parse_formula(text)))
    return simplify(m, names, None)


def test_symbolic_torque_bound_of_the_degree_4_vehicle_goes_last():
    """planner.json's vehicle_deg4_symbolic_umax: with Umax first the plane needs millions of resultants;
    last, the answer is exact, and membership agrees with the input at points beside every cell."""
    text, params = _planner("vehicle_deg4_symbolic_umax")
    res = qe(text, parameters=params)
    assert res.stats["parameters_last"] == ["Umax"] and res.free_variables[-1] == "Umax"
    assert res.parameters == [] and res.formula_status == "exact"
    probed = res.stats["plane_resultants_by_order"]
    lead = next(v for k, v in probed.items() if k.startswith("Umax"))
    assert lead > ordering.TRAIL_PAIRS
    f = parse_formula(text)
    g = parse_formula(res.formula)
    rng = random.Random(5)
    pts = _near_cells(res, rng, 300)
    inside = res.contains(pts)
    assert 30 < sum(inside) < 270
    for p, got in zip(pts, inside, strict=True):
        assert evaluate_at(f, p) == got == evaluate_at(g, p), p
    # instantiation decomposes the instance anew; each instance agrees with the input at Umax fixed
    for u in (F(3), F(9, 2), F(7)):
        inst = res.instantiate({"Umax": u})
        assert inst.free_variables == ["V_1", "V_2", "V_3"] and "decomposed_anew" in inst.stats
        sub = [{k: v for k, v in p.items() if k != "Umax"} for p in pts]
        for p, got in zip(sub, inst.contains(sub), strict=True):
            assert evaluate_at(f, {**p, "Umax": u}) == got, (u, p)
    with pytest.raises(InvalidInputError, match="trailing parameters"):
        res.instantiate({"V_2": 0})


def test_torque_and_speed_bounds_both_go_last():
    """vehicle_deg3_symbolic_umax_vmax: with both parameters first 33,930 resultants for the plane (its
    decomposition ran past 300 s); last, both trailing levels get extreme stacks, so both tails cost the
    same 10 and the given order stays."""
    text, params = _planner("vehicle_deg3_symbolic_umax_vmax")
    res = qe(text, parameters=params)
    assert res.stats["parameters_last"] == ["Umax", "Vmax"]
    probed = res.stats["plane_resultants_by_order"]
    assert probed["Umax,Vmax,V_1,V_2"] == 33_930
    assert probed["V_1,V_2,Umax,Vmax"] == probed["V_1,V_2,Vmax,Umax"] == 10
    f = parse_formula(text)
    rng = random.Random(8)
    pts = _near_cells(res, rng, 300)
    inside = res.contains(pts)
    assert 30 < sum(inside) < 270
    for p, got in zip(pts, inside, strict=True):
        assert evaluate_at(f, p) == got, p


def test_the_chapters_symbolic_torque_bound_stays_first():
    """The degree-3 vehicle's plane needs 406 resultants with Umax first: it leads, for instantiation by
    restriction (the chapter's re-evaluation with new numbers)."""
    text, params = _planner("vehicle_deg3_symbolic_umax")
    m = _matrix(text, {"Umax", "V_1", "V_2"})
    assert plane_pairs(m, ["Umax", "V_1", "V_2"], 30) == 406
    assert trailing_parameters(m, params, ["V_1", "V_2"], None) is None


def test_plane_pairs_counts_the_first_level_too_crowded():
    """A level above the plane with more pairs than TRAIL_PAIRS ends the probe with its own count."""
    text, _ = _planner("vehicle_deg4_symbolic_umax")
    m = _matrix(text, {"Umax", "V_1", "V_2", "V_3"})
    assert plane_pairs(m, ["Umax", "V_1", "V_3", "V_2"], 30) == 1_655_290  # 3,632,860 before cad.propagation
    assert plane_pairs(m, ["V_1", "V_3", "V_2", "Umax"], 30) == 171  # 276 before


def _force_trailing(monkeypatch) -> None:
    monkeypatch.setattr(ordering, "TRAIL_PAIRS", -1)
    monkeypatch.setattr(ordering, "TRAIL_GAIN", 0)


def test_position_first_keeps_the_parameters_leading(monkeypatch):
    _force_trailing(monkeypatch)
    text = "x^2 + y^2 < a and x > 0 and y - x < b"
    auto = qe(text, parameters=["a", "b"])
    first = qe(text, parameters=["a", "b"], options={"parameter_position": "first"})
    assert auto.free_variables[-2:] in (["a", "b"], ["b", "a"]) and auto.parameters == []
    assert first.free_variables[:2] == ["a", "b"] and "parameters_last" not in first.stats
    # a quantified formula keeps them first: its last levels are the quantified ones
    quantified = qe("exists z: z^2 < a - x", parameters=["a"])
    assert quantified.free_variables == ["a", "x"]


coefficients = st.integers(-3, 3)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.tuples(coefficients, coefficients, coefficients, coefficients, st.sampled_from(["<", "<="])),
                min_size=1, max_size=3),
       st.lists(st.tuples(st.integers(-4, 4), st.integers(-4, 4)), min_size=4, max_size=4))
def test_trailing_and_leading_orders_describe_one_set(monkeypatch, bounds, cuts):
    """Random conjunctions c_xx x^2 + c_xy x y + c_y y + c ~ p, one-sided in the parameter p (a symbolic
    bound), with p forced last and first: the same set at points of a grid, the input's truth there, and
    instantiation anew against instantiation by restriction."""
    _force_trailing(monkeypatch)
    atoms = [f"{a}*x^2 + {b}*x*y + {c}*y + {d} {op} p" for a, b, c, d, op in bounds]
    text = " and ".join(atoms + ["x^2 + y^2 < 9"])
    last = qe(text, parameters=["p"])
    first = qe(text, parameters=["p"], options={"parameter_position": "first"})
    assert last.free_variables[-1] == "p" and first.free_variables[0] == "p"
    f = parse_formula(text)
    grid = [{"x": F(i, 2), "y": F(j, 2), "p": F(k, 1)} for i in range(-6, 7, 3) for j in range(-6, 7, 3)
            for k in (-5, -1, 0, 2, 7)]
    grid += [{"x": F(a, 3), "y": F(b, 3), "p": F(a - b, 2)} for a, b in cuts]
    for p, a, b in zip(grid, last.contains(grid), first.contains(grid), strict=True):
        assert a == b == evaluate_at(f, p), p
    for value in (F(-1), F(5, 2)):
        anew = last.instantiate({"p": value})
        restricted = first.instantiate({"p": value})
        pts = [{"x": q["x"], "y": q["y"]} for q in grid]
        for q, a, b in zip(pts, anew.contains(pts), restricted.contains(pts), strict=True):
            assert a == b == evaluate_at(f, {**q, "p": value}), (value, q)


def test_instantiations_chain_as_with_the_parameters_first(monkeypatch):
    """Review finding: an instance at one trailing parameter lost the other (it could not be instantiated
    next), and so did a restriction at a leading variable; both chain now, keep the others last, and
    agree with the leading order's chain and the input."""
    _force_trailing(monkeypatch)
    text = "x^2 + y^2 < a and x > 0 and y < b"
    last = qe(text, parameters=["a", "b"])
    first = qe(text, parameters=["a", "b"], options={"parameter_position": "first"})
    assert last.stats["parameters_last"] == ["a", "b"] or last.stats["parameters_last"] == ["b", "a"]
    f = parse_formula(text)
    pts = [{"x": F(i, 3), "y": F(j, 3)} for i in range(-4, 5) for j in range(-4, 5)]
    one = last.instantiate({"b": 2})
    assert one.stats["parameters_last"] == ["a"] and one.free_variables[-1] == "a"
    both = one.instantiate({"a": 1})
    assert both.stats["instantiated"] == {"b": "2", "a": "1"}
    reference = first.instantiate({"a": 1}).instantiate({"b": 2})
    for p, got, want in zip(pts, both.contains(pts), reference.contains(pts), strict=True):
        assert got == want == evaluate_at(f, {**p, "a": F(1), "b": F(2)}), p
    # a restriction at the leading variable, then a trailing parameter: every value fixed so far counts
    lead = last.free_variables[0]
    other = "y" if lead == "x" else "x"
    restricted = last.instantiate({lead: F(1, 3)}).instantiate({"a": 1})
    assert restricted.stats["instantiated"] == {lead: "1/3", "a": "1"}
    col = [{other: F(j, 3), "b": F(k)} for j in range(-4, 5) for k in (-1, 0, 2)]
    for p, got in zip(col, restricted.contains(col), strict=True):
        assert got == evaluate_at(f, {**p, lead: F(1, 3), "a": F(1)}), p


def test_an_instance_is_decomposed_with_the_results_options_and_the_callers_budgets(monkeypatch):
    """Review finding: the new decomposition took default options (a full-dimensional result's instance
    claimed an exact formula) and no budget (the service's cell budget did not bound it)."""
    from cad.errors import BudgetExceededError

    _force_trailing(monkeypatch)
    text = "x^2 + y^2 < a and x > 0 and y < b"
    full = qe(text, parameters=["a", "b"], options={"full_dimensional_only": True})
    inst = full.instantiate({"a": 1, "b": F(1, 2)})
    assert inst.formula_status.startswith("exact on the full-dimensional cells only")
    plain = qe(text, parameters=["a", "b"], options={"solution_formula": False})
    assert plain.instantiate({"a": 1, "b": 2}).formula is None
    with pytest.raises(BudgetExceededError):
        plain.instantiate({"a": 1}, {"cell_budget": 2})


def test_leading_and_trailing_values_in_one_call(monkeypatch):
    """Values of leading variables and of trailing parameters together: a restriction, then a new
    decomposition, the same as the two calls in turn and as the input."""
    _force_trailing(monkeypatch)
    text = "x^2 + y^2 < a and x > 0 and y < b"
    last = qe(text, parameters=["a", "b"])
    lead = last.free_variables[0]
    other = "y" if lead == "x" else "x"
    both = last.instantiate({lead: F(1, 3), "a": 1})
    steps = last.instantiate({lead: F(1, 3)}).instantiate({"a": 1})
    f = parse_formula(text)
    pts = [{other: F(j, 3), "b": F(k)} for j in range(-4, 5) for k in (-1, 0, 2)]
    for p, got, want in zip(pts, both.contains(pts), steps.contains(pts), strict=True):
        assert got == want == evaluate_at(f, {**p, lead: F(1, 3), "a": F(1)}), p
    with pytest.raises(InvalidInputError):
        last.instantiate({other: 0, "a": 1})  # not a leading variable

"""cad.polyhedra: projections and cylindrical cells of polyhedra, checked against z3 and the CAD engine."""

from __future__ import annotations

import json
from fractions import Fraction
from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st

from cad.cells import contains
from cad.formula import atoms, parse_formula
from cad.polyhedra import Polyhedron
from cad.qe import qe
from models.builder import build_problem
from tests.cad.oracle import decide

PLANNER = json.loads((Path(__file__).resolve().parents[2] / "benchmarks" / "planner.json").read_text())

_c = st.sampled_from([0, 0, 1, -1, 2, -3, 5])
_op = st.sampled_from(["<", "<=", ">", ">=", "<=", "="])


@st.composite
def _linear_problem(draw) -> str:
    """exists z: a conjunction of linear relations in x, y, z (a box keeps it bounded sometimes)."""
    n = draw(st.integers(1, 6))
    parts = []
    for _ in range(n):
        a, b, c, d = draw(_c), draw(_c), draw(_c), draw(st.integers(-4, 4))
        parts.append(f"{a}*x + {b}*y + {c}*z + {d} {draw(_op)} 0")
    if draw(st.booleans()):
        parts.append("-3 <= x <= 3 and -3 <= y <= 3 and -3 <= z <= 3")
    return "exists z: " + " and ".join(parts)


_GRID = [Fraction(k, 2) for k in range(-8, 9)]


def _points() -> list[dict[str, Fraction]]:
    return [{"x": x, "y": y} for x in _GRID[::4] for y in _GRID[::4]] + [{"x": Fraction(1, 3), "y": Fraction(-5, 7)}]


@settings(max_examples=40, deadline=None)
@given(_linear_problem())
def test_polyhedral_cells_agree_with_z3(text):
    res = qe(text, variables=["x", "y"])
    assert res.stats.get("method") == "polyhedral" or res.formula in ("true", "false")
    f = parse_formula(text)
    pts = _points()
    got = res.contains(pts)
    formula = parse_formula(res.formula)
    for p, g in zip(pts, got, strict=True):
        truth = decide(f, p)
        assert truth is None or g == truth, (text, p, res.cells)
        assert decide(formula, p) == g, (text, p, res.formula)
    for cell in res.cells:  # the sample is in its own cell, and in the set
        s = {e["var"]: Fraction(e["exact"]) for e in cell["sample"]}
        assert res.contains([s]) == [True]
        assert decide(f, s) is not False


@settings(max_examples=15, deadline=None)
@given(_linear_problem())
def test_polyhedral_route_agrees_with_the_cad_engine(text):
    fast = qe(text, variables=["x", "y"])
    slow = qe(text, variables=["x", "y"], options={"simplify": False, "time_budget": 120})
    assert slow.stats.get("method") != "polyhedral"
    pts = _points()
    assert fast.contains(pts) == slow.contains(pts)


def test_a_single_point_has_dimension_zero():
    # the double integrator of issue 11 (T = 2, degree 4, rest to rest, |u| <= 2, |v| <= 1) has one
    # feasible control polygon: y_2 = 1/2
    req = {"model": "double_integrator", "horizon": "2",
           "flat_outputs": {"y": {"degree": 4, "initial": ["0", "0"], "final": ["1", "0"]}},
           "constraints": [{"signal": "u", "lower": "-2", "upper": "2"},
                           {"signal": "d(y, 1)", "lower": "-1", "upper": "1"}]}
    pr = build_problem(req)
    res = qe(pr.formula, variables=pr.free_variables)
    assert res.stats["method"] == "polyhedral"
    assert [c["dimension"] for c in res.cells] == [0]
    assert res.cells[0]["sample"][0]["exact"] == "1/2"
    assert res.contains([{"y_2": "1/2"}, {"y_2": "0.55"}]) == [True, False]


def test_an_empty_polyhedron_is_false_with_no_cells():
    res = qe("x > 0 and y > x and y < 0", variables=["x", "y"])
    assert res.cells == [] and res.formula == "false"
    res = qe("x >= 0 and x <= 0 and x < 0", variables=["x"])
    assert res.cells == [] and res.formula == "false"


def test_equations_pivot_on_the_last_variable():
    res = qe("x + y = 1 and 0 <= x <= 2", variables=["x", "y"])
    assert [c["dimension"] for c in res.cells] == [1]
    assert "equals" in res.cells[0]["conditions"][1]
    assert res.contains([{"x": 2, "y": -1}, {"x": 2, "y": 0}, {"x": 3, "y": -2}]) == [True, False, False]


def test_closed_formula_truth():
    assert qe("exists x, y: x + y > 3 and x < 1 and y < 2").truth is False
    assert qe("exists x, y: x + y > 2 and x < 1 and y < 2").truth is True


def test_instantiate_a_parameter_of_a_polyhedron():
    res = qe("exists z: 0 <= z <= p and x <= z and x >= 0", variables=["x"], parameters=["p"])
    inst = res.instantiate({"p": 2})
    assert inst.contains([{"x": 2}, {"x": "2.5"}, {"x": 0}]) == [True, False, True]


def test_quadrotor_scenario_1_and_the_projection_of_each_level():
    item = next(p for p in PLANNER if p["name"] == "quadrotor_x_scenario")
    pr = build_problem(item["request"])
    res = qe(pr.formula, variables=pr.variables)
    assert res.stats["method"] == "polyhedral" and len(res.cells) == 1
    f = parse_formula(pr.formula)
    P = Polyhedron.from_relations(atoms(f), pr.free_variables)
    # the cell's membership is the polyhedron's, at the sample, at vertices of a grid, and just outside
    cell = res.cells[0]
    s = [Fraction(e["exact"]) for e in cell["sample"]]
    assert P.contains(s)
    names = pr.free_variables
    pts = [dict(zip(names, [s[0] + dx, s[1] + dy, s[2] + dz], strict=True))
           for dx in (-4, 0, 4) for dy in (-4, 0, 4) for dz in (-4, 0, 4)]
    assert contains(res.cells, names, pts) == [P.contains([p[v] for v in names]) for p in pts]
    # each projection's cell is exact: the 2-D projection holds at the sample's first two coordinates
    Q = P.project(2)
    assert Q.contains(s[:2])


def test_instantiation_where_closed_ends_meet():
    """Regression (review): instantiating a polyhedral result at a value where a cell's closed interval
    closes to a point (y in [x, 1] at x = 1) looked for a sample strictly between equal ends forever;
    where an end is open there the cell has nothing left and is dropped."""
    from cad.formula import evaluate_at

    cases = [("0 <= x <= 1 and x <= y and y <= 1", ["x", "y"]),
             ("0 <= x <= 1 and x < y and y <= 1", ["x", "y"]),
             ("z >= x and z >= y and z <= (x+y)/2 + 1 and z <= 1 and w >= 0 and w >= x and w <= x and "
              "-2 < x < 2 and -2 < y < 2", ["x", "y", "z", "w"])]
    for text, names in cases:
        res = qe(text, variables=names)
        f = parse_formula(text)
        for x in (Fraction(1), Fraction(0), Fraction(1, 2), Fraction(-1)):
            inst = res.instantiate({"x": x})
            rest = names[1:]
            grid = [dict(zip(rest, p, strict=True)) for p in _grid(len(rest))]
            for p, got in zip(grid, inst.contains(grid), strict=True):
                assert got == evaluate_at(f, {**p, "x": x}), (text, x, p)
            for cell in inst.cells:
                sample = {e["var"]: Fraction(e["exact"]) for e in cell["sample"]}
                assert evaluate_at(f, {**sample, "x": x}), (text, x, cell)
    point = qe(cases[0][0], variables=["x", "y"]).instantiate({"x": 1})
    assert [c["dimension"] for c in point.cells] == [0]
    assert qe(cases[1][0], variables=["x", "y"]).instantiate({"x": 1}).cells == []


def _grid(n: int) -> list[tuple[Fraction, ...]]:
    axis = [Fraction(k, 2) for k in range(-5, 6)]
    out: list[tuple[Fraction, ...]] = [()]
    for _ in range(n):
        out = [p + (a,) for p in out for a in axis]
    return out

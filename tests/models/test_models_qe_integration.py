"""The builder's formulas handed to the CAD engine (cad.qe): the reference chapter's vehicle table."""

from __future__ import annotations

from fractions import Fraction

from bezier import BezierCurve
from cad.qe import QeOptions, qe
from models.builder import build_problem
from tests.cad.oracle import breakpoints


def vehicle_deg3(keep: list[str]) -> dict:
    return {"model": "vehicle_longitudinal", "parameters": {"M": "1", "r": "1", "Ca": "1"}, "horizon": "1",
            "flat_outputs": {"V": {"degree": 3, "initial": ["0"], "final": ["1"]}},
            "constraints": [{"signal": "u", "lower": "0", "upper": "10", "strict": True}],
            "keep": keep, "variables": keep}


def solve(req: dict):
    prob = build_problem(req)
    # the budget is a hang guard only: each problem takes well under a second
    return qe(prob.formula, variables=prob.variables, parameters=prob.parameters or None,
              options=QeOptions(time_budget=600))


def test_vehicle_degree_3_cells_reproduce_the_chapters_breakpoints():
    res = solve(vehicle_deg3(["V_1", "V_2"]))
    assert res.free_variables == ["V_1", "V_2"]
    # the cells' ends in V_1, and where the max of V_2's lower bounds passes from one to another
    found = breakpoints(res.cells, res.free_variables)
    expected = [0.0, 0.115563, 0.376808, 1.52983, 2.0]
    assert len(found) == len(expected), found
    for b, e in zip(found, expected, strict=True):
        assert abs(b - e) < 1e-5
    # the chapter's description: a2 < 4/3 throughout, -a1 < a2 on the first piece
    assert res.contains([{"V_1": "0.1", "V_2": "-0.09"}, {"V_1": "0.1", "V_2": "-0.11"},
                         {"V_1": "1", "V_2": "1.3"}, {"V_1": "1", "V_2": "1.34"}]) == [True, False, True, False]


def test_eliminating_v2_projects_onto_0_v1_2():
    res = solve(vehicle_deg3(["V_1"]))
    assert res.free_variables == ["V_1"]
    inside = res.contains([{"V_1": v} for v in ("-0.01", "0.01", "1", "1.99", "2", "2.5")])
    assert inside == [False, True, True, True, False, False]


def test_points_of_the_feasible_set_give_admissible_inputs():
    res = solve(vehicle_deg3(["V_1", "V_2"]))
    grid = [Fraction(k, 5) for k in range(-2, 12)]
    points = [{"V_1": a, "V_2": b} for a in grid for b in grid]
    flags = res.contains(points)
    assert sum(flags) > 10
    for p, ok in zip(points, flags, strict=True):
        if not ok:
            continue
        V = BezierCurve([0, p["V_1"], p["V_2"], 1])
        u = V.derivative() + V * V
        for k in range(11):
            assert 0 < u.evaluate(Fraction(k, 10)).constant_value() < 10

"""The trajectory requests flatcad's developers added to benchmarks/planner.json, solved from the request.

Each request goes through the builder and the engine with default options, as the benchmark runs it; the
set's membership and its formula must equal direct exact evaluation of the built formula at random
rational points (biased to corners, zeros and small denominators) of a box around the set. The others
of the file are checked where their features are (the monotone split, the polyhedral route, the service).
"""

from __future__ import annotations

import json
from fractions import Fraction
from pathlib import Path

import pytest

from cad.formula import atoms, evaluate_at, parse_formula
from cad.preprocess import linear_bounding_box
from cad.qe import QeOptions, qe
from models.builder import build_problem
from tests.cad.oracle import random_points

PLANNER = {p["name"]: p for p in json.loads(
    (Path(__file__).resolve().parents[2] / "benchmarks" / "planner.json").read_text())}

# the added requests, each solved in a few seconds at most (the two symbolic vehicle requests with their
# parameters placed last, see cad.ordering.trailing_parameters)
SOLVED = ["quadrotor_xz_tilt", "chain_jerk_deg7", "double_integrator_min_time", "vehicle_deg4_symbolic_umax",
          "vehicle_deg3_symbolic_umax_vmax", "double_integrator_deg6_symbolic_umax_vmax",
          "vehicle_deg3_symbolic_umin_umax", "vehicle_deg4_symbolic_umax_vmax", "unicycle_deg4_speed_3free",
          "unicycle_deg4_symbolic_speed"]


def test_the_added_requests_are_in_the_file():
    for name in [getattr(n, "values", [n])[0] for n in SOLVED]:
        assert PLANNER[name]["note"].startswith("added by flatcad"), name


@pytest.mark.parametrize("name", SOLVED)
def test_added_request_solved_as_built(name):
    prob = build_problem(PLANNER[name]["request"])
    variables = list(prob.parameters) + list(prob.variables) if prob.variables else None
    # the budget is a hang guard only
    res = qe(prob.formula, variables=variables, parameters=list(prob.parameters), options=QeOptions(time_budget=600))
    assert res.formula_status == "exact"
    f = parse_formula(prob.formula)
    # a box around the set: the linear relations' own where they bound a variable, widened, else [-3, 6]
    implied = linear_bounding_box([r for r in atoms(f) if r.poly.degree() <= 1])
    box = {}
    for v in res.free_variables:
        lo, hi = implied.get(v, (None, None))
        lo, hi = (Fraction(-3) if lo is None else lo), (Fraction(6) if hi is None else hi)
        box[v] = (lo - (hi - lo) / 8, hi + (hi - lo) / 8)
    # the rational samples of the cells (sections may have algebraic ones): points of the set
    samples = [{s["var"]: Fraction(s["exact"]) for s in c["sample"]} for c in res.cells
               if all("root" not in s["exact"] for s in c["sample"])]
    pts = random_points(box, 150, seed=len(name), extra=samples)
    expected = [evaluate_at(f, p) for p in pts]
    assert any(expected) and not all(expected), "the box must hold points of both kinds"
    assert res.contains(pts) == expected
    g = parse_formula(res.formula)
    assert [evaluate_at(g, p) for p in pts] == expected

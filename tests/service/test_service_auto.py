"""Method "auto" on the trajectory endpoint: exact when it fits, certified boxes otherwise (issue 9.6)."""

from __future__ import annotations

import json
import re
from fractions import Fraction
from pathlib import Path

from fastapi.testclient import TestClient

PLANNER = json.loads((Path(__file__).resolve().parents[2] / "benchmarks" / "planner.json").read_text())


def _planner(name: str) -> dict:
    return json.loads(json.dumps(next(p["request"] for p in PLANNER if p["name"] == name)))


def _answered(client: TestClient, req: dict) -> dict:
    """The trajectory endpoint's 200 answer to ``req``."""
    r = client.post("/v1/trajectories/feasible-set", json=req)
    assert r.status_code == 200, r.text
    return r.json()


def test_linear_planner_problems_are_exact_with_default_options(client: TestClient) -> None:
    for name in ("quadrotor_x_scenario", "double_integrator_deg6_3free", "quadrotor_xy_linear_6d"):
        r = client.post("/v1/trajectories/feasible-set", json=_planner(name))
        assert r.status_code == 200, (name, r.text)
        body = r.json()
        assert body["method"] == "auto" and body["exact"] is True, name
        qe = body["qe"]
        assert qe["stats"]["method"] == "polyhedral" and len(qe["cells"]) == 1 and not qe["empty"]
        # the cell's sample is a feasible control polygon: /contains agrees
        sample = {e["var"]: e["exact"] for e in qe["cells"][0]["sample"]}
        r = client.post(f"/v1/qe/{qe['id']}/contains", json={"points": [sample]})
        assert r.status_code == 200 and r.json()["contains"] == [True]


def test_auto_falls_back_to_certified_boxes_when_the_exact_route_stops(client: TestClient) -> None:
    # a budget far too small for the exact degree-5 problem (two control points eliminated): the
    # answer is boxes, marked inexact, with the reason; the box comes from the linear relations
    req = _planner("vehicle_deg5_project_2")
    req["options"] = {"time_budget": 0.5}
    body = _answered(client, req)
    assert body["exact"] is False and "time_budget" in body["exact_stopped"]
    assert body.get("qe") is None and body["boxes"]["variables"] == ["V_1", "V_2"]
    # a fallback is not stored as the feasible set: the next request tries the exact route again
    again = client.post("/v1/trajectories/feasible-set", json=req)
    assert again.status_code == 200 and again.json()["cached"] is False


def test_cad_only_reports_the_budget_instead_of_falling_back(client: TestClient) -> None:
    req = _planner("vehicle_deg5_project_2")
    req["method"] = "cad"
    req["options"] = {"time_budget": 0.5}
    r = client.post("/v1/trajectories/feasible-set", json=req)
    assert r.status_code == 422 and r.json()["error"]["code"] == "budget_exceeded"


def test_auto_without_a_possible_fallback_gives_the_exact_route_the_whole_budget(client: TestClient) -> None:
    # the symbolic torque bound Umax has no upper bound, nor the control points below it, that the boxes could
    # use: there is no fallback, so the exact route gets the whole budget (not half of it) and the answer
    # names both reasons
    # (the degree-4 vehicle of planner.json fits 4 s since the relations narrow its bounding box: degree 5,
    # whose projection alone takes more than 40 s)
    req = _planner("vehicle_deg4_symbolic_umax")
    req["flat_outputs"]["V"]["degree"] = 5
    req["options"] = {"time_budget": 4}  # far too small for this problem, far larger than the LP
    r = client.post("/v1/trajectories/feasible-set", json=req)
    assert r.status_code == 422, r.text
    err = r.json()["error"]
    assert err["code"] == "budget_exceeded" and err["detail"]["missing"] == ["Umax", "V_1", "V_2", "V_3", "V_4"]
    # the whole budget less the fallback box's LP (milliseconds), not half of it
    # (stopped at the deadline, or before it by a projection level's forecast)
    given = float(re.match(r"time_budget of ([0-9.]+) s (?:would be )?exceeded", err["message"]).group(1))
    assert 2 < given <= 4 and err["detail"]["limit"] == "time_budget"
    assert "certified boxes need bounds of" in err["message"]
    # with a box the fallback exists again, after half the budget
    req["box"] = {"Umax": ["0", "20"], **{f"V_{i}": ["-5", "5"] for i in (1, 2, 3, 4)}}
    r = client.post("/v1/trajectories/feasible-set", json=req)
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["exact"] is False and body["exact_stopped"].startswith("time_budget of 2 s exceeded")


def test_auto_gives_the_open_coverings_cells_of_a_strict_system_before_boxes(client: TestClient) -> None:
    """A strict system whose exact route stops (here a cell budget of 10): the exact full-dimensional cells
    by open coverings, under "full_dimensional" with their own id, and no boxes; they contain a random point
    off the exact answer's curves exactly when the exact answer (method cad, default budget) does."""
    import random

    req = _planner("vehicle_deg5_project_2")
    req["flat_outputs"]["V"]["degree"] = 4
    req["keep"] = ["V_1", "V_2"]
    r = client.post("/v1/trajectories/feasible-set", json={**req, "options": {"cell_budget": 10}})
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["exact"] is False and "cell_budget" in body["exact_stopped"] and body.get("boxes") is None
    cells = body["full_dimensional"]
    assert cells["formula"] is None and "full-dimensional" in cells["formula_status"] and cells["cells"]
    exact = client.post("/v1/trajectories/feasible-set", json={**req, "method": "cad"})  # (budgets: no part of ids)
    assert exact.status_code == 200 and exact.json()["exact"] is True, exact.text
    rng = random.Random(4)
    pts = [{"V_1": f"{rng.randint(-500, 2500)}/1009", "V_2": f"{rng.randint(-2000, 6000)}/1013"} for _ in range(80)]
    got = client.post(f"/v1/qe/{cells['id']}/contains", json={"points": pts}).json()["contains"]
    want = client.post(f"/v1/qe/{exact.json()['qe']['id']}/contains", json={"points": pts}).json()["contains"]
    assert got == want and any(got) and not all(got)


def test_a_planar_request_over_the_cell_budget_gets_certified_boxes(client: TestClient) -> None:
    # planner.json's unicycle_deg5_speed_acc (a custom model, 4 free control points): its plane is predicted
    # far over the default cell budget within a second, its relations are not all strict (no open
    # coverings), and its linear relations bound every control point: certified boxes
    req = _planner("unicycle_deg5_speed_acc")
    req["limits"] = {"max_boxes": 3000}
    body = _answered(client, req)
    assert body["exact"] is False and "cell_budget" in body["exact_stopped"] and "full_dimensional" not in body
    boxes = body["boxes"]
    assert set(boxes["variables"]) == {"x_2", "x_3", "y_2", "y_3"} and boxes["inner"]
    # two ways: each inner box's center and corners satisfy the built formula, evaluated exactly
    from itertools import product

    from cad.formula import evaluate_at, parse_formula

    f = parse_formula(body["formula"])
    for box in boxes["inner"][:20]:
        sides = {v: (Fraction(box[v][0]), Fraction(box[v][1])) for v in boxes["variables"]}
        points = [{v: (lo + hi) / 2 for v, (lo, hi) in sides.items()}]
        points += [dict(zip(sides, corner, strict=True)) for corner in product(*sides.values())]
        assert all(evaluate_at(f, p) for p in points), box

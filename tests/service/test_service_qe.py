"""POST /v1/qe, GET /v1/qe/{id}, /contains and /instantiate against the real engine."""

from __future__ import annotations

from fastapi.testclient import TestClient

from tests.cad.oracle import breakpoints
from tests.service.helpers import QUADRATIC, benchmark, error_of


def test_quadratic_closed_form_and_cells(client: TestClient) -> None:
    r = client.post("/v1/qe", json={"formula": QUADRATIC, "variables": ["b", "c"]})
    assert r.status_code == 200, r.text
    body = r.json()
    assert len(body["id"]) == 64
    assert body["free_variables"] == ["b", "c"]
    assert body["truth"] is None
    assert body["formula_status"] == "exact"
    assert body["formula"].replace(" ", "") in ("b^2-4*c<0", "-b^2+4*c>0", "4*c-b^2>0")
    assert isinstance(body["stats"], dict)
    assert body["cells"], body
    for cell in body["cells"]:
        assert [c["var"] for c in cell["conditions"]] == ["b", "c"]
        assert [s["var"] for s in cell["sample"]] == ["b", "c"]
        for cond in cell["conditions"]:
            assert "equals" in cond or {"lower", "upper", "lower_closed", "upper_closed"} <= set(cond)


def test_same_problem_written_differently_is_cached(client: TestClient) -> None:
    first = client.post("/v1/qe", json={"formula": "forall y: y^2 + p*y + q > 0", "variables": ["p", "q"]})
    assert first.status_code == 200, first.text
    # other spelling, operator aliases, parentheses, a time budget (which does not change the answer)
    again = client.post("/v1/qe", json={"formula": "forall y: (0 < q + p*y + y**2)", "variables": ["p", "q"],
                                        "options": {"time_budget": 30}})
    assert again.status_code == 200, again.text
    assert again.json()["id"] == first.json()["id"]
    assert again.json()["cached"] is True
    assert again.json()["cells"] == first.json()["cells"]
    # the variable order changes the decomposition, so it is another problem
    other = client.post("/v1/qe", json={"formula": "forall y: y^2 + p*y + q > 0", "variables": ["q", "p"]})
    assert other.status_code == 200, other.text
    assert other.json()["id"] != first.json()["id"]


def test_get_stored_result(client: TestClient) -> None:
    posted = client.post("/v1/qe", json={"formula": QUADRATIC, "variables": ["b", "c"]}).json()
    r = client.get(f"/v1/qe/{posted['id']}")
    assert r.status_code == 200
    got = r.json()
    assert got["cached"] is True
    assert {k: v for k, v in got.items() if k != "cached"} == {k: v for k, v in posted.items() if k != "cached"}


def test_closed_formula_has_a_truth_value(client: TestClient) -> None:
    r = client.post("/v1/qe", json={"formula": "exists x: x^2 = 2"})
    assert r.status_code == 200, r.text
    assert r.json()["truth"] is True
    assert r.json()["free_variables"] == []
    r = client.post("/v1/qe", json={"formula": "forall x: x^2 > 0"})
    assert r.json()["truth"] is False


def test_vehicle_problem(client: TestClient) -> None:
    p = benchmark("vehicle_chapter_deg3_2d")
    r = client.post("/v1/qe", json={"formula": p["formula"], "variables": p["variables"]})
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["free_variables"] == ["a1", "a2"]
    # the chapter's breakpoints in a1: the cells' ends, and where the max of a2's lower bounds changes
    found = {round(b, 4) for b in breakpoints(body["cells"], body["free_variables"])}
    assert found == {0.0, 0.1156, 0.3768, 1.5298, 2.0}, found
    pts = client.post(f"/v1/qe/{body['id']}/contains",
                      json={"points": [{"a1": 1, "a2": 1}, {"a1": 2.5, "a2": 0}, {"a1": "1/2", "a2": "1/2"}]})
    assert pts.status_code == 200, pts.text
    assert pts.json()["contains"][1] is False


def test_contains_reads_numbers_exactly(client: TestClient) -> None:
    posted = client.post("/v1/qe", json={"formula": "x > 0.1", "variables": ["x"]}).json()
    url = f"/v1/qe/{posted['id']}/contains"
    # raw JSON text: 0.1000000000000000000001 is a float 0.1 in Python, but exactly more than 1/10
    raw = '{"points": [{"x": 0.1}, {"x": 0.1000000000000000000001}, {"x": "1/10"}, {"x": "0.11"}, {"x": 1}]}'
    r = client.post(url, content=raw, headers={"content-type": "application/json"})
    assert r.status_code == 200, r.text
    assert r.json() == {"id": posted["id"], "contains": [False, True, False, True, True]}


def test_contains_errors(client: TestClient) -> None:
    posted = client.post("/v1/qe", json={"formula": QUADRATIC, "variables": ["b", "c"]}).json()
    url = f"/v1/qe/{posted['id']}/contains"
    r = client.post(url, json={"points": [{"b": 1}]})
    assert r.status_code == 422
    err = error_of(r)
    assert err["code"] == "bad_points" and err["detail"]["missing"] == ["c"] and err["detail"]["index"] == 0
    r = client.post(url, json={"points": [{"b": 1, "c": 1, "z": 0}]})
    assert error_of(r)["detail"]["unexpected"] == ["z"]
    r = client.post(url, json={"points": [{"b": "one", "c": 1}]})
    assert r.status_code == 422 and error_of(r)["code"] == "validation_error"
    r = client.post(url, content='{"points": [{"b": NaN, "c": 1}]}', headers={"content-type": "application/json"})
    assert r.status_code == 422 and error_of(r)["code"] == "validation_error"
    r = client.post(url, json={"points": [{"b": True, "c": 1}]})
    assert r.status_code == 422
    r = client.post(url, json={"points": []})
    assert r.status_code == 422


def test_instantiate_parameters(client: TestClient) -> None:
    posted = client.post("/v1/qe", json={"formula": QUADRATIC, "variables": ["c"], "parameters": ["b"]})
    assert posted.status_code == 200, posted.text
    pid = posted.json()["id"]
    r = client.post(f"/v1/qe/{pid}/instantiate", json={"values": {"b": "1/2"}})
    assert r.status_code == 200, r.text
    inst = r.json()
    assert inst["free_variables"] == ["c"]
    assert inst["id"] != pid and inst["cached"] is False
    # c > b^2/4 = 1/16, exactly
    pts = client.post(f"/v1/qe/{inst['id']}/contains", json={"points": [{"c": "1/16"}, {"c": 0.0625001}]})
    assert pts.status_code == 200, pts.text
    assert pts.json()["contains"] == [False, True]
    again = client.post(f"/v1/qe/{pid}/instantiate", json={"values": {"b": 0.5}})
    assert again.json()["id"] == inst["id"] and again.json()["cached"] is True
    bad = client.post(f"/v1/qe/{pid}/instantiate", json={"values": {"zz": 1}})
    assert bad.status_code == 422 and error_of(bad)["code"] == "bad_values"


def test_unknown_ids_are_404(client: TestClient) -> None:
    missing = "0" * 64
    for method, path, body in [("get", f"/v1/qe/{missing}", None),
                               ("post", f"/v1/qe/{missing}/contains", {"points": [{"x": 1}]}),
                               ("post", f"/v1/qe/{missing}/instantiate", {"values": {"x": 1}}),
                               ("get", f"/v1/approximate/{missing}", None),
                               ("get", f"/v1/trajectories/feasible-set/{missing}", None),
                               ("get", f"/v1/jobs/{missing}", None)]:
        r = client.request(method, path, json=body)
        assert r.status_code == 404, (path, r.text)
        assert error_of(r)["code"] == "not_found"


def test_instantiate_at_trailing_parameters_within_the_service_budgets(tmp_path) -> None:
    """A result whose parameters the order put last is instantiated by a new decomposition, which the
    service's cell budget bounds like any other (review finding: it ran without one)."""
    import json as _json
    from pathlib import Path as _Path

    from models.builder import build_problem
    from service.app import create_app
    from tests.service.helpers import make_settings

    planner = _json.loads((_Path(__file__).resolve().parents[2] / "benchmarks" / "planner.json").read_text())
    prob = build_problem(next(p for p in planner if p["name"] == "vehicle_deg3_symbolic_umax_vmax")["request"])
    # the set builds 230 cells, its instance at both parameters 88, at Umax alone 319 (counts, not times)
    with TestClient(create_app(make_settings(tmp_path, workers=1, cell_budget=300))) as c:
        posted = c.post("/v1/qe", json={"formula": prob.formula, "parameters": list(prob.parameters)})
        assert posted.status_code == 200, posted.text
        body = posted.json()
        assert body["parameters"] == [] and body["stats"]["parameters_last"] == ["Umax", "Vmax"]
        ok = c.post(f"/v1/qe/{body['id']}/instantiate", json={"values": {"Umax": "6", "Vmax": "2"}})
        assert ok.status_code == 200, ok.text
        assert ok.json()["free_variables"] == ["V_1", "V_2"] and "decomposed_anew" in ok.json()["stats"]
        over = c.post(f"/v1/qe/{body['id']}/instantiate", json={"values": {"Umax": "6"}})
        assert over.status_code == 422 and error_of(over)["code"] == "budget_exceeded", over.text

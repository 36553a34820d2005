"""Trajectory endpoints (builder + engine), models, and box approximations."""

from __future__ import annotations

import time
from fractions import Fraction
from math import comb
from typing import Any

import pytest
from fastapi.testclient import TestClient

from service import examples as ex
from tests.service.helpers import benchmark, error_of

POLL_TIMEOUT = 600.0  # a hang guard, far above what a loaded machine needs


def _wait(client: TestClient, url: str) -> dict[str, Any]:
    deadline = time.monotonic() + POLL_TIMEOUT
    while True:
        job: dict[str, Any] = client.get(url).json()
        if job["status"] in ("done", "failed") or time.monotonic() > deadline:
            return job
        time.sleep(0.05)


def test_models(client: TestClient) -> None:
    r = client.get("/v1/models")
    assert r.status_code == 200
    names = {m["name"] for m in r.json()["models"]}
    assert {"vehicle_longitudinal", "double_integrator", "chain_of_integrators", "quadrotor_simplified"} <= names
    r = client.get("/v1/models/quadrotor_simplified")
    assert r.status_code == 200
    params = {p["name"]: p for p in r.json()["parameters"]}
    assert Fraction(str(params["m"]["default"])) == Fraction("0.53")
    assert params["m"]["unit"] == "kg"
    r = client.get("/v1/models/no_such_model")
    assert r.status_code == 404 and error_of(r)["code"] == "unknown_model"


def test_feasible_set_vehicle_matches_the_benchmark(client: TestClient) -> None:
    r = client.post("/v1/trajectories/feasible-set", json=ex.TRAJECTORY_REQUEST)
    assert r.status_code == 200, r.text
    body = r.json()
    # (other tests may have posted the chapter's example before: cached or not, the answer is the same)
    assert body["method"] == "auto" and body["exact"] is True
    assert body["control_points"] == {"V": ["0", "V_1", "V_2", "1"]}
    assert len(body["signals"]["u"]) == 7
    qe = body["qe"]
    assert qe["free_variables"] == ["V_1", "V_2"]
    # the same set as the benchmark's system (a1, a2 renamed V_1, V_2), posted directly
    p = benchmark("vehicle_chapter_deg3_2d")
    direct = client.post("/v1/qe", json={"formula": p["formula"].replace("a1", "V_1").replace("a2", "V_2"),
                                         "variables": ["V_1", "V_2"]})
    assert direct.status_code == 200
    assert direct.json()["id"] == qe["id"] and direct.json()["cached"] is True
    # the nested result is a /v1/qe result with its own id
    pts = client.post(f"/v1/qe/{qe['id']}/contains", json={"points": [{"V_1": 1, "V_2": 1}, {"V_1": 3, "V_2": 0}]})
    assert pts.status_code == 200 and pts.json()["contains"] == [True, False]
    again = client.post("/v1/trajectories/feasible-set", json={**ex.TRAJECTORY_REQUEST, "options": {"time_budget": 20}})
    assert again.json()["cached"] is True and again.json()["id"] == body["id"]
    assert again.json()["qe"]["cached"] is True
    stored = client.get(f"/v1/trajectories/feasible-set/{body['id']}")
    assert stored.status_code == 200 and stored.json()["qe"]["id"] == qe["id"]


@pytest.mark.slow
def test_feasible_set_vehicle_degree_4_exact(client: TestClient) -> None:
    # the chapter's degree-4 problem with every inner control point free (QEPCAD B fails on it): tens of
    # seconds alone, over 60 s under load; the 240 s asked for are honoured (the test application's cap is
    # TEST_TIME_BUDGET)
    req = {"model": "vehicle_longitudinal", "parameters": {"M": "1", "r": "1", "Ca": "1"}, "horizon": "1",
           "flat_outputs": {"V": {"degree": 4, "initial": ["0"], "final": ["1"]}},
           "constraints": [{"signal": "u", "lower": "0", "upper": "10", "strict": True}],
           "method": "cad", "options": {"time_budget": 900}}  # exact or nothing: no box fallback here
    r = client.post("/v1/trajectories/feasible-set", json=req)
    assert r.status_code == 200, r.text
    qe = r.json()["qe"]
    assert sorted(qe["free_variables"]) == ["V_1", "V_2", "V_3"] and qe["formula_status"] == "exact"
    samples = [{s["var"]: s["exact"] for s in cell["sample"]} for cell in qe["cells"]
               if not any("root" in s["exact"] for s in cell["sample"])]  # rational sample points
    assert samples
    # the chapter's simulation choice V = (0, 2, 2.3, 1.3, 1) violates u > 0 (u_8 = 5 - 4*1.3 < 0)
    pts = client.post(f"/v1/qe/{qe['id']}/contains",
                      json={"points": samples + [{"V_1": "2", "V_2": "2.3", "V_3": "1.3"}]})
    assert pts.status_code == 200
    assert pts.json()["contains"] == [True] * len(samples) + [False]


def test_feasible_set_async(client: TestClient) -> None:
    req = {**ex.TRAJECTORY_REQUEST, "constraints": [{"signal": "u", "lower": "0", "upper": "8", "strict": True}],
           "async": True}
    r = client.post("/v1/trajectories/feasible-set", json=req)
    assert r.status_code == 202, r.text
    job = _wait(client, r.json()["url"])
    assert job["status"] == "done", job
    assert job["result_url"].startswith("/v1/trajectories/feasible-set/")
    assert client.get(job["result_url"]).json()["qe"]["free_variables"] == ["V_1", "V_2"]


def test_feasible_set_by_boxes(client: TestClient) -> None:
    req = {**ex.TRAJECTORY_REQUEST, "method": "boxes", "box": {"V_1": [-0.5, 2.5], "V_2": [-1.5, 2]},
           "limits": {"max_depth": 6}}
    r = client.post("/v1/trajectories/feasible-set", json=req)
    assert r.status_code == 200, r.text
    boxes = r.json()["boxes"]
    assert boxes["inner"], boxes
    # every inner box is feasible: check its corners exactly against the exact set
    qe = client.post("/v1/trajectories/feasible-set", json=ex.TRAJECTORY_REQUEST).json()["qe"]
    corners = [{"V_1": b["V_1"][i], "V_2": b["V_2"][j]} for b in boxes["inner"][:10] for i in (0, 1) for j in (0, 1)]
    inside = client.post(f"/v1/qe/{qe['id']}/contains", json={"points": corners}).json()["contains"]
    # corners of open-constraint boxes may touch the boundary; centres are strictly inside
    centres = [{"V_1": str((Fraction(b["V_1"][0]) + Fraction(b["V_1"][1])) / 2),
                "V_2": str((Fraction(b["V_2"][0]) + Fraction(b["V_2"][1])) / 2)} for b in boxes["inner"]]
    assert all(client.post(f"/v1/qe/{qe['id']}/contains", json={"points": centres}).json()["contains"])
    assert sum(inside) >= len(inside) // 2
    # limits the request leaves out are the service's caps, and at most TRAJECTORY_OUTPUT boxes are written
    from service.routes.trajectories import TRAJECTORY_OUTPUT
    from service.settings import Settings

    assert boxes["limits"]["max_depth"] == 6 and boxes["limits"]["max_output"] == TRAJECTORY_OUTPUT
    assert boxes["limits"]["max_boxes"] == Settings().max_boxes
    few = client.post("/v1/trajectories/feasible-set", json={**req, "limits": {"max_output": 40}}).json()["boxes"]
    assert few["stopped_by"] == "max_output" and len(few["inner"]) + len(few["undecided"]) == 40
    assert few["limits"]["max_depth"] == Settings().max_depth


def test_one_sided_and_symbolic_bounds_are_accepted_as_by_the_library(client: TestClient) -> None:
    # regression: the default method "auto" read every control-point bound as a box side and answered 422
    # for [null, "2"] although the shared request shape (and the library) accept a one-sided bound
    from models.api import feasible_set

    req = {**ex.TRAJECTORY_REQUEST, "flat_outputs": {"V": {**ex.TRAJECTORY_REQUEST["flat_outputs"]["V"],
                                                             "bounds": {"1": [None, "2"]}}}}
    r = client.post("/v1/trajectories/feasible-set", json=req)
    assert r.status_code == 200, r.text
    lib = feasible_set(req)
    assert r.json()["qe"]["cells"] == lib["qe"]["cells"] and r.json()["exact"] is lib["exact"] is True
    # certified boxes need two numeric sides: a one-sided bound leaves its point unbounded, and they say so
    boxes = client.post("/v1/trajectories/feasible-set", json={**req, "method": "boxes", "box": {"V_2": [-1, 2]}})
    assert boxes.status_code == 422 and "V_1" in error_of(boxes)["message"], boxes.text


def test_trajectory_input_errors(client: TestClient) -> None:
    r = client.post("/v1/trajectories/feasible-set", json={**ex.TRAJECTORY_REQUEST, "model": "no_such_model"})
    assert r.status_code == 404 and error_of(r)["code"] == "unknown_model"
    bad_signal = {**ex.TRAJECTORY_REQUEST, "constraints": [{"signal": "u +* 2", "lower": "0", "upper": "1"}]}
    r = client.post("/v1/trajectories/feasible-set", json=bad_signal)
    assert r.status_code == 422
    assert error_of(r)["code"] in ("formula_syntax", "invalid_model_input")
    r = client.post("/v1/trajectories/feasible-set", json={"model": "vehicle_longitudinal"})
    assert r.status_code == 422 and error_of(r)["code"] == "validation_error"


def _check(client: TestClient, points: list[Any]) -> dict[str, Any]:
    r = client.post("/v1/trajectories/check", json={**ex.CHECK_REQUEST, "control_points": {"V": points}})
    assert r.status_code == 200, r.text
    out: dict[str, Any] = r.json()
    return out


def test_check_trajectory(client: TestClient) -> None:
    # The chapter's simulated choice V = (0, 2, 2.3, 1.3, 1) on [0, 1]: u = V' + V^2 with
    # V' = 4 * sum of Bernstein differences; at t = 0, u = V'(0) = 4*(2 - 0) = 8 (inside 0 < u < 10).
    body = _check(client, ["0", "2", "2.3", "1.3", "1"])
    con = body["constraints"][0]
    assert con["signal"] == "u"
    assert abs(con["max"]["approx"] - 8.0) < 1e-9 or con["max"]["approx"] >= 8.0
    # independent sampling of u on a fine grid, exactly
    cps = [Fraction(x) for x in ("0", "2", "2.3", "1.3", "1")]

    def u(t: Fraction) -> Fraction:
        v = sum(comb(4, j) * t**j * (1 - t) ** (4 - j) * cps[j] for j in range(5))
        dv = sum(4 * comb(3, j) * t**j * (1 - t) ** (3 - j) * (cps[j + 1] - cps[j]) for j in range(4))
        return Fraction(dv + v * v)

    values = [u(Fraction(k, 400)) for k in range(401)]
    sampled_ok = all(0 < x < 10 for x in values)
    if not sampled_ok:
        assert body["satisfied"] is False and con["satisfied"] is False
    assert float(min(values)) >= con["min"]["approx"] - 1e-9
    assert float(max(values)) <= con["max"]["approx"] + 1e-9
    # a1 = 5.5 breaks the bound u < 10 at t = 0 (u(0) = 4*a1 = 22)
    bad = _check(client, ["0", 5.5, "2.3", "1.3", "1"])
    assert bad["satisfied"] is False and bad["constraints"][0]["satisfied"] is False


def test_approximate(client: TestClient) -> None:
    p = benchmark("dabbene_henrion_2d")
    req = {"formula": p["formula"], "box": {"x1": [-0.8, 0.6], "x2": [-0.6, 1.0]}, "limits": {"max_depth": 5}}
    r = client.post("/v1/approximate", json=req)
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["inner"] and body["cached"] is False
    # bounds are exact: -0.8 was read as -4/5, not as the float nearest to it
    xs = {Fraction(b["x1"][0]) for b in body["inner"] + body["undecided"]}
    assert min(xs) == Fraction(-4, 5)
    again = client.post("/v1/approximate", json={**req, "box": {"x2": ["-3/5", "1"], "x1": ["-4/5", "3/5"]}})
    assert again.json()["cached"] is True and again.json()["id"] == body["id"]
    assert client.get(f"/v1/approximate/{body['id']}").status_code == 200
    r = client.post("/v1/approximate", json={**req, "box": {"x1": [0, 1]}})
    assert r.status_code == 422
    # the search's options: the defaults said aloud are the same request; others are other answers
    said = client.post("/v1/approximate", json={**req, "cuts": True, "order": "mixed"}).json()
    assert body["cuts"] and said["id"] == body["id"]
    uncut = client.post("/v1/approximate", json={**req, "cuts": False}).json()
    assert uncut["id"] != body["id"] and uncut["cuts"] == [] and uncut["volume"]["cut"]["boxes"] == 0
    assert uncut["inner"] == body["inner"] and uncut["undecided"] == body["undecided"]
    gap = client.post("/v1/approximate", json={**req, "order": "gap"}).json()
    assert gap["id"] not in (body["id"], uncut["id"]) and gap["cuts"]
    # the gap order without cuts is breadth first: the same request
    assert client.post("/v1/approximate", json={**req, "order": "gap", "cuts": False}).json()["id"] == \
        client.post("/v1/approximate", json={**req, "order": "breadth", "cuts": False}).json()["id"]
    bad = client.post("/v1/approximate", json={**req, "order": "deepest"})
    assert bad.status_code == 422 and "order" in bad.text


def test_approximate_async(client: TestClient) -> None:
    req = {"formula": "x^2 + y^2 < 1", "box": {"x": [-1, 1], "y": [-1, 1]}, "limits": {"max_depth": 6},
           "async": True}
    r = client.post("/v1/approximate", json=req)
    assert r.status_code == 202
    job = _wait(client, r.json()["url"])
    assert job["status"] == "done", job
    assert client.get(job["result_url"]).json()["inner"]

"""Faults of the service are 500 with an error id (traceback in the server log), storage faults 503,
client errors 4xx; unknown request keys are named; nothing of the server's layout leaks (issue 10, item 6)."""

from __future__ import annotations

import asyncio
import logging
import re
import sqlite3
from typing import Any

import pytest
from fastapi.testclient import TestClient

from bezier.errors import InvalidCurveError
from cad.errors import InvalidInputError
from models.errors import InvalidProblemError
from service import examples as ex
from service.errors import ServiceError, describe
from service.settings import Settings
from service.store import SqliteStore
from service.workers import WorkerPool
from tests.service.helpers import QUADRATIC, TEST_WORKER_START_TIMEOUT, error_of

ERROR_ID = re.compile(r"^[0-9a-f]{32}$")


def _internal(r: Any) -> str:
    assert r.status_code == 500, r.text
    err = error_of(r)
    assert err["code"] == "internal_error"
    error_id = err["detail"]["error_id"]
    assert ERROR_ID.match(error_id) and error_id in err["message"]
    assert "simulated" not in r.text  # the details are for the server log only
    return str(error_id)


# a ValueError not raised as one of the request's errors is a bug of ours too, no client error
@pytest.mark.parametrize("exc", [RuntimeError, ValueError])
def test_a_bug_in_a_route_is_a_500_with_an_error_id(client: TestClient, monkeypatch: pytest.MonkeyPatch,
                                                    caplog: pytest.LogCaptureFixture, exc: type[Exception]) -> None:
    import service.routes.qe as qe_routes

    def broken(*args: object, **kwargs: object) -> None:
        raise exc("simulated bug")

    monkeypatch.setattr(qe_routes, "qe_plan", broken)
    with caplog.at_level(logging.ERROR, logger="flatcad"):
        error_id = _internal(client.post("/v1/qe", json={"formula": QUADRATIC}))
    logged = [rec.getMessage() for rec in caplog.records if error_id in rec.getMessage()]
    assert len(logged) == 1 and f"{exc.__name__}: simulated bug" in logged[0] and "Traceback" in logged[0]


def test_a_bug_in_a_worker_is_a_500_logged_by_the_server(caplog: pytest.LogCaptureFixture) -> None:
    async def scenario() -> ServiceError:
        pool = WorkerPool(1, "spawn", start_timeout=TEST_WORKER_START_TIMEOUT)
        await pool.start()
        try:
            with pytest.raises(ServiceError) as info:
                await pool.run("tests.service.tasks:fault_task", {}, budget=600)
            # the worker survives its task's exception
            assert pool.replaced == 0
            return info.value
        finally:
            await pool.close()

    with caplog.at_level(logging.ERROR, logger="flatcad"):
        err = asyncio.run(scenario())
    assert err.status == 500 and err.code == "internal_error"
    error_id = err.detail["error_id"]
    assert ERROR_ID.match(error_id) and set(err.detail) == {"error_id"}
    logged = [rec.getMessage() for rec in caplog.records if error_id in rec.getMessage()]
    assert len(logged) == 1 and "RuntimeError: simulated engine bug" in logged[0]


def test_storage_faults_are_503(client: TestClient, monkeypatch: pytest.MonkeyPatch,
                                caplog: pytest.LogCaptureFixture) -> None:
    def full(self: SqliteStore, *args: object) -> None:
        raise sqlite3.OperationalError("database or disk is full")

    monkeypatch.setattr(SqliteStore, "get", full)
    with caplog.at_level(logging.WARNING, logger="flatcad"):
        r = client.get("/v1/qe/" + "0" * 64)
    assert r.status_code == 503, r.text
    err = error_of(r)
    assert err["code"] == "storage_unavailable" and err["detail"]["exception"] == "OperationalError"
    assert any("database or disk is full" in rec.getMessage() for rec in caplog.records)


def test_classification() -> None:
    overflow = describe(OverflowError("integer division result too large for a float"), log_faults=False)
    assert overflow.status == 500 and overflow.code == "internal_error"
    assert describe(KeyError("x"), log_faults=False).status == 500
    assert describe(sqlite3.DatabaseError("file is not a database"), log_faults=False).status == 503
    assert describe(ValueError("bad value"), log_faults=False).status == 500
    assert describe(TypeError("bad type"), log_faults=False).status == 500
    # the request's problems have types of their own
    assert describe(InvalidInputError("bad value"), log_faults=False).status == 422
    assert describe(InvalidCurveError("no control points"), log_faults=False).status == 422
    assert describe(InvalidProblemError("bad signal", "constraints.0.signal"), log_faults=False).status == 422
    # the traceback travels from a worker with the error, and is logged once
    err = describe(RuntimeError("x"), log_faults=False)
    again = ServiceError.from_dict(err.to_dict())
    assert again.traceback is not None and "RuntimeError" in again.traceback
    assert "traceback" not in str(again.detail)


def test_client_errors_stay_4xx(client: TestClient) -> None:
    assert client.post("/v1/qe", json={"formula": "x >"}).status_code == 422
    assert client.get("/v1/qe/" + "0" * 64).status_code == 404
    assert client.post("/v1/qe", content=b"[" * 50_000, headers={"content-type": "application/json"}).status_code == 422


# ---------------------------------------------------------------------------- unknown keys
@pytest.mark.parametrize(("path", "body", "key"), [
    ("/v1/trajectories/feasible-set", {**ex.TRAJECTORY_REQUEST, "optoins": {"time_budget": 1}}, "optoins"),
    ("/v1/trajectories/feasible-set", {**ex.TRAJECTORY_REQUEST, "metod": "boxes"}, "metod"),
    ("/v1/trajectories/check", {**ex.CHECK_REQUEST, "sample_cout": 3}, "sample_cout"),
    ("/v1/trajectories/feasible-set", {**ex.TRAJECTORY_REQUEST, "flat_outputs": {
        "V": {"degree": 3, "initial": ["0"], "final": ["1"], "bound": {}}}}, "bound"),
    ("/v1/trajectories/feasible-set", {**ex.TRAJECTORY_REQUEST, "constraints": [
        {"signal": "u", "lower": "0", "uper": "10"}]}, "uper"),
    ("/v1/qe", {"formula": "x > 0", "variable": ["x"]}, "variable"),
    ("/v1/approximate", {**ex.APPROXIMATE_REQUEST, "limit": {}}, "limit"),
])
def test_unknown_keys_are_named(client: TestClient, path: str, body: dict[str, Any], key: str) -> None:
    r = client.post(path, json=body)
    assert r.status_code == 422, r.text
    err = error_of(r)
    assert err["code"] == "validation_error"
    assert key in err["message"] and err["detail"]["errors"][0]["loc"][-1] == key


def test_declared_trajectory_keys_are_accepted(client: TestClient) -> None:
    r = client.post("/v1/trajectories/check", json={**ex.CHECK_REQUEST, "sample_count": 3})
    assert r.status_code == 200, r.text
    assert len(r.json()["samples"]["t"]) == 3


# ---------------------------------------------------------------------------- nothing leaks
def test_health_shows_the_cache_file_name_only(client: TestClient, settings: Settings) -> None:
    store = client.get("/healthz").json()["store"]
    assert store["path"] == settings.cache_path.name
    assert str(settings.cache_path.parent) not in client.get("/healthz").text


def test_no_redirect_reflects_the_host_header(client: TestClient) -> None:
    for path in ("/v1/models/", "/v1/qe/", "/healthz/"):
        r = client.get(path, headers={"host": "attacker.example"}, follow_redirects=False)
        assert r.status_code == 404, (path, r.status_code)
        assert "location" not in r.headers and "attacker" not in r.text


@pytest.mark.parametrize("path", ["/v1/trajectories/check", "/v1/trajectories/feasible-set",
                                  "/v1/trajectories/plot"])
@pytest.mark.parametrize("body, content_type", [(b"", "application/json"), (b"{bad", "text/plain"),
                                                (b"\xff\xfe", "application/octet-stream")])
def test_an_empty_or_non_json_body_is_a_422(client: TestClient, path: str, body: bytes, content_type: str) -> None:
    # regression: the exact-number body dependency let JSONDecodeError escape as a 500 when FastAPI
    # had not parsed the body itself (empty, or not declared JSON)
    resp = client.post(path, content=body, headers={"content-type": content_type})
    assert resp.status_code == 422, resp.text
    assert error_of(resp)["code"] == "validation_error"


def test_a_feasible_set_box_that_is_not_a_pair_is_a_422(client: TestClient) -> None:
    # regression: a box entry of three numbers reached the planner's unpacking and became a 500
    body = {"model": "double_integrator", "horizon": "2", "method": "boxes",
            "flat_outputs": {"y": {"degree": 4, "initial": ["0", "0"], "final": ["1", "0"]}},
            "constraints": [{"signal": "u", "lower": "-3", "upper": "3"}], "keep": ["y_2"],
            "box": {"y_2": [0, 1, 2]}}
    resp = client.post("/v1/trajectories/feasible-set", json=body)
    assert resp.status_code == 422, resp.text
    assert [e["loc"] for e in error_of(resp)["detail"]["errors"]] == [["body", "box", "y_2"]]

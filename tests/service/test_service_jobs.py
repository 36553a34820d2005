"""Asynchronous jobs: 202 with a job URL, progress while running, the result in the cache.

The polling deadlines are hang guards only, far above what a loaded machine needs; no test asserts how
fast an answer comes.
"""

from __future__ import annotations

import time
from typing import Any

import pytest
from fastapi.testclient import TestClient

from tests.service.helpers import VEHICLE_2D, error_of, hard_problem

POLL_TIMEOUT = 600.0


def _wait(client: TestClient, url: str, timeout: float = POLL_TIMEOUT) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    seen = []
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        r = client.get(url)
        assert r.status_code == 200, r.text
        job = r.json()
        seen.append(job)
        if job["status"] in ("done", "failed"):
            return job, seen
        time.sleep(0.05)
    raise AssertionError(f"job did not finish: {seen[-1]}")


def test_async_job_flow(client: TestClient) -> None:
    # a variable order of its own, so that no other test has cached this problem
    body = {"formula": VEHICLE_2D, "variables": ["a2", "a1"], "async": True}
    r = client.post("/v1/qe", json=body)
    assert r.status_code == 202, r.text
    accepted = r.json()
    assert set(accepted) == {"job_id", "status", "url"}
    assert accepted["url"] == f"/v1/jobs/{accepted['job_id']}"
    assert r.headers["location"] == accepted["url"]
    job, seen = _wait(client, accepted["url"])
    assert job["status"] == "done", job
    assert job["error"] is None
    assert set(job["progress"]) >= {"level", "cells", "elapsed"}
    assert job["progress"]["elapsed"] > 0
    phases = {s["phase"] for s in seen}
    assert phases & {"projection", "lifting", "formula", "done"}
    result = client.get(job["result_url"])
    assert result.status_code == 200
    assert result.json()["id"] == job["result_id"]
    assert result.json()["free_variables"] == ["a2", "a1"]
    # the result landed in the cache like any other
    sync = client.post("/v1/qe", json={**body, "async": False})
    assert sync.json()["cached"] is True and sync.json()["id"] == job["result_id"]


def test_async_job_failure_is_reported(client: TestClient) -> None:
    hard = hard_problem()
    r = client.post("/v1/qe", json={"formula": hard["formula"], "variables": hard["variables"],
                                    "options": {"time_budget": 0.2}, "async": True})
    assert r.status_code == 202
    job, _ = _wait(client, r.json()["url"])
    assert job["status"] == "failed"
    assert job["error"]["code"] == "budget_exceeded"
    assert job["result_url"] is None


def test_async_on_a_cached_problem_is_done_at_once(client: TestClient) -> None:
    body = {"formula": "forall x: x^2 + b*x + c > 0", "variables": ["b", "c"]}
    client.post("/v1/qe", json=body)
    r = client.post("/v1/qe", json={**body, "async": True})
    job, _ = _wait(client, r.json()["url"])
    assert job["status"] == "done"


def test_unknown_job(client: TestClient) -> None:
    r = client.get("/v1/jobs/does-not-exist")
    assert r.status_code == 404 and error_of(r)["code"] == "not_found"


@pytest.mark.slow  # the computation runs for its 10 s budget
def test_a_running_computation_blocks_neither_health_nor_cached_reads(client: TestClient) -> None:
    # No clock: health and the cached read are answered while the computation still runs, which shows that
    # they did not wait for it (the job is still "running" after both answers).  The budget only has to
    # outlast two GETs; the computation (hard_problem) then runs out of it.
    cached = client.post("/v1/qe", json={"formula": "forall x: x^2 + b*x + c > 0", "variables": ["b", "c"]})
    hard = hard_problem()
    r = client.post("/v1/qe", json={"formula": hard["formula"], "variables": hard["variables"],
                                    "options": {"time_budget": 10}, "async": True})
    url = r.json()["url"]
    deadline = time.monotonic() + POLL_TIMEOUT
    while client.get(url).json()["status"] == "queued" and time.monotonic() < deadline:
        time.sleep(0.02)
    assert client.get("/healthz").status_code == 200
    assert client.get(f"/v1/qe/{cached.json()['id']}").status_code == 200
    assert client.get(url).json()["status"] == "running"
    job, _ = _wait(client, url)
    assert job["status"] == "failed" and job["error"]["code"] == "budget_exceeded", job

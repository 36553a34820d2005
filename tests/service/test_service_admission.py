"""Admission control and the worker supervisor (issue 10): a bounded queue in front of the pool (503
overloaded with Retry-After beyond it), queue time counted in the budget, truthful job states, a client
that goes away cancels its computation, dead idle workers are replaced before they are needed.

No test asserts how fast anything is: the workers are kept busy by tasks that sleep far longer than any
test runs (and are cancelled at the end), and every wait is a bounded loop on a state, not on a clock.
"""

from __future__ import annotations

import asyncio
import json
import os
import signal
import time
from collections.abc import Callable, Iterator
from concurrent.futures import Future
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from service.app import create_app
from service.compute import Computations
from service.errors import ServiceError
from service.workers import WorkerPool
from tests.service.helpers import QUADRATIC, TEST_WORKER_START_TIMEOUT, error_of, hard_problem, make_settings

SLEEP = "tests.service.tasks:sleep_task"
# Hang guard of every wait below: far above what a loaded machine needs; nothing asserts a duration.
WAIT = 600.0
# A task that outlives any test (it is cancelled, or its worker killed, at the end).
FOREVER = {"seconds": 3600}


def wait_for(condition: Callable[[], bool], what: str, timeout: float = WAIT) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return
        time.sleep(0.02)
    raise AssertionError(f"timed out waiting for {what}")


def compute_of(client: TestClient) -> Computations:
    compute: Computations = client.app_state["compute"]  # the lifespan state
    return compute


def occupy(client: TestClient, seconds: float = 3600) -> Future[str]:
    """Run a sleeping task in the application's pool, from its own event loop."""
    assert client.portal is not None
    pool = compute_of(client).pool
    fut: Future[str] = client.portal.start_task_soon(pool.run, SLEEP, {"seconds": seconds}, 7200.0)
    return fut


def release(client: TestClient, *futures: Future[str]) -> None:
    """Cancel occupying tasks: their workers are killed and replaced."""
    for f in futures:
        f.cancel()


@pytest.fixture()
def small(tmp_path: Path) -> Iterator[TestClient]:
    """One worker, a queue of one."""
    settings = make_settings(tmp_path, workers=1, max_queue=1)
    with TestClient(create_app(settings)) as c:
        yield c


# ---------------------------------------------------------------------------- the pool itself
def test_pool_queue_is_bounded_and_queue_time_counts() -> None:
    async def scenario() -> None:
        pool = WorkerPool(1, "spawn", start_timeout=TEST_WORKER_START_TIMEOUT, max_queue=1)
        await pool.start()
        try:
            await pool.run(SLEEP, {"seconds": 0.01}, budget=7200)  # the worker is ready
            busy = asyncio.create_task(pool.run(SLEEP, FOREVER, budget=7200))
            while pool.busy < 1:
                await asyncio.sleep(0.01)
            started: list[bool] = []
            queued = asyncio.create_task(pool.run(SLEEP, {"seconds": 0.01}, budget=7200,
                                                  on_start=lambda: started.append(True)))
            while pool.queued < 1:
                await asyncio.sleep(0.01)
            assert pool.stats()["queued"] == 1 and not started
            # the queue is full: refused at once, with a hint when to come back
            with pytest.raises(ServiceError) as info:
                await pool.run(SLEEP, {"seconds": 0.01}, budget=7200)
            err = info.value
            assert err.status == 503 and err.code == "overloaded"
            assert err.headers is not None and int(err.headers["Retry-After"]) >= 1
            assert err.detail["max_queue"] == 1 and err.detail["queued"] == 1
            assert pool.stats()["rejected"] == 1
            # cancelling the running task kills its worker; the queued task gets the replacement
            busy.cancel()
            with pytest.raises(asyncio.CancelledError):
                await busy
            assert json.loads(await queued)["pid"] > 0
            assert started == [True]
            assert pool.replaced == 1
            # a budget that runs out in the queue is budget_exceeded, with the time spent queued
            busy = asyncio.create_task(pool.run(SLEEP, FOREVER, budget=7200))
            while pool.busy < 1:
                await asyncio.sleep(0.01)
            with pytest.raises(ServiceError) as info:
                await pool.run(SLEEP, {"seconds": 0.01}, budget=0.2)
            assert info.value.code == "budget_exceeded" and info.value.status == 422
            assert info.value.detail["limit"] == "time_budget" and info.value.detail["value"] == 0.2
            assert info.value.detail["queued_seconds"] >= 0.2
            assert not busy.done()  # it gave up in the queue, it did not wait for the worker
            assert pool.queued == 0
            busy.cancel()
        finally:
            await pool.close()

    asyncio.run(scenario())


def test_pool_cancelled_waiter_leaves_the_queue() -> None:
    async def scenario() -> None:
        pool = WorkerPool(1, "spawn", start_timeout=TEST_WORKER_START_TIMEOUT, max_queue=2)
        await pool.start()
        try:
            busy = asyncio.create_task(pool.run(SLEEP, FOREVER, budget=7200))
            while pool.busy < 1:
                await asyncio.sleep(0.01)
            waiting = asyncio.create_task(pool.run(SLEEP, {"seconds": 0.01}, budget=7200))
            while pool.queued < 1:
                await asyncio.sleep(0.01)
            waiting.cancel()
            with pytest.raises(asyncio.CancelledError):
                await waiting
            assert pool.queued == 0 and pool.replaced == 0  # nothing had started: no worker killed
            busy.cancel()
            with pytest.raises(asyncio.CancelledError):
                await busy
            assert json.loads(await pool.run(SLEEP, {"seconds": 0.01}, budget=7200))["pid"] > 0
        finally:
            await pool.close()

    asyncio.run(scenario())


def test_supervisor_replaces_dead_idle_workers() -> None:
    async def scenario() -> None:
        # the supervisor checks rarely: this test drives it by hand
        pool = WorkerPool(2, "spawn", start_timeout=TEST_WORKER_START_TIMEOUT, check_interval=3600)
        await pool.start()
        try:
            await pool.run(SLEEP, {"seconds": 0.01}, budget=7200)  # one worker is ready
            for pid in pool.pids():
                os.kill(pid, signal.SIGKILL)
            deadline = time.monotonic() + WAIT
            while pool.stats()["alive"] > 0 and time.monotonic() < deadline:
                await asyncio.sleep(0.02)
            assert pool.stats()["alive"] == 0 and pool.degraded()
            assert await pool.check() == 2
            assert pool.stats()["alive"] == 2 and pool.replaced == 2 and not pool.degraded()
            assert json.loads(await pool.run(SLEEP, {"seconds": 0.01}, budget=7200))["pid"] in pool.pids()
        finally:
            await pool.close()

    asyncio.run(scenario())


# ---------------------------------------------------------------------------- over HTTP
def test_full_queue_is_503_with_retry_after(small: TestClient) -> None:
    cached = small.post("/v1/qe", json={"formula": QUADRATIC, "variables": ["b", "c"]})
    assert cached.status_code == 200
    running, waiting = occupy(small), None
    try:
        wait_for(lambda: small.get("/healthz").json()["workers"]["busy"] == 1, "the worker to be busy")
        waiting = occupy(small)
        wait_for(lambda: small.get("/healthz").json()["workers"]["queued"] == 1, "a queued task")
        health = small.get("/healthz").json()
        assert health["workers"]["max_queue"] == 1
        for body in ({"formula": "x^2 + y^2 < 1"}, {"formula": "x^2 + y^2 < 2", "async": True}):
            r = small.post("/v1/qe", json=body)
            assert r.status_code == 503, r.text
            err = error_of(r)
            assert err["code"] == "overloaded" and err["detail"]["max_queue"] == 1
            assert int(r.headers["retry-after"]) >= 1
        r = small.post(f"/v1/qe/{cached.json()['id']}/contains", json={"points": [{"b": 0, "c": 1}]})
        assert r.status_code == 503 and error_of(r)["code"] == "overloaded"
        # cached answers need no worker
        again = small.post("/v1/qe", json={"formula": QUADRATIC, "variables": ["b", "c"]})
        assert again.status_code == 200 and again.json()["cached"] is True
        assert small.get(f"/v1/qe/{cached.json()['id']}").status_code == 200
    finally:
        release(small, running, *([waiting] if waiting else []))
    wait_for(lambda: small.get("/healthz").json()["workers"]["queued"] == 0, "the queue to drain")
    r = small.post("/v1/qe", json={"formula": "x^2 + y^2 < 1"})
    assert r.status_code == 200, r.text


def test_queue_time_counts_against_the_budget(small: TestClient) -> None:
    running = occupy(small)
    try:
        wait_for(lambda: small.get("/healthz").json()["workers"]["busy"] == 1, "the worker to be busy")
        r = small.post("/v1/qe", json={"formula": "x^3 - 2*x + y > 0", "options": {"time_budget": 0.3}})
        assert r.status_code == 422, r.text
        err = error_of(r)
        assert err["code"] == "budget_exceeded" and err["detail"]["limit"] == "time_budget"
        assert err["detail"]["value"] == 0.3 and err["detail"]["queued_seconds"] >= 0.3
        assert not running.done()  # it ran out in the queue
    finally:
        release(small, running)


def test_a_queued_job_says_queued(small: TestClient) -> None:
    running = occupy(small)
    try:
        wait_for(lambda: small.get("/healthz").json()["workers"]["busy"] == 1, "the worker to be busy")
        r = small.post("/v1/qe", json={"formula": "x^2 + y^3 < 1", "async": True})
        assert r.status_code == 202, r.text
        assert r.json()["status"] == "queued"
        url = r.json()["url"]
        wait_for(lambda: small.get("/healthz").json()["workers"]["queued"] == 1, "the job to wait for a worker")
        job = small.get(url).json()
        assert job["status"] == "queued", job
    finally:
        release(small, running)
    seen: list[str] = []

    def finished() -> bool:
        seen.append(small.get(url).json()["status"])
        return seen[-1] in ("done", "failed")

    wait_for(finished, "the job to finish")
    assert seen[-1] == "done", small.get(url).json()
    assert set(seen) <= {"queued", "running", "done"}


def test_contains_and_instantiate_run_in_workers(small: TestClient) -> None:
    made = small.post("/v1/qe", json={"formula": QUADRATIC, "parameters": ["b"], "variables": ["c"]})
    assert made.status_code == 200
    id = made.json()["id"]
    before = small.get("/healthz").json()["workers"]["tasks_started"]
    r = small.post(f"/v1/qe/{id}/contains", json={"points": [{"b": 0, "c": 1}, {"b": 3, "c": "1/2"}]})
    assert r.status_code == 200 and r.json()["contains"] == [True, False]
    r = small.post(f"/v1/qe/{id}/contains", json={"points": [{"b": 0}]})
    assert r.status_code == 422 and error_of(r)["code"] == "bad_points"
    assert error_of(r)["detail"]["missing"] == ["c"]
    inst = small.post(f"/v1/qe/{id}/instantiate", json={"values": {"b": "1/2"}})
    assert inst.status_code == 200 and inst.json()["free_variables"] == ["c"], inst.text
    r = small.post(f"/v1/qe/{id}/instantiate", json={"values": {"z": 1}})
    assert r.status_code == 422 and error_of(r)["code"] == "bad_values"
    assert small.get("/healthz").json()["workers"]["tasks_started"] - before == 4
    # the instance is stored: asking again computes nothing
    again = small.post(f"/v1/qe/{id}/instantiate", json={"values": {"b": "0.5"}})
    assert again.json()["cached"] is True and again.json()["id"] == inst.json()["id"]
    assert small.get("/healthz").json()["workers"]["tasks_started"] - before == 4


def test_a_repeated_body_is_answered_without_parsing(small: TestClient, monkeypatch: pytest.MonkeyPatch) -> None:
    import service.routes.qe as qe_routes

    planned: list[str] = []
    original = qe_routes.qe_plan

    def counting(formula: str, *args: Any, **kwargs: Any) -> Any:
        planned.append(formula)
        return original(formula, *args, **kwargs)

    monkeypatch.setattr(qe_routes, "qe_plan", counting)
    body = {"formula": "forall x: x^2 + b*x + c > 0", "variables": ["c", "b"]}
    first = small.post("/v1/qe", json=body)
    assert first.status_code == 200 and len(planned) == 1
    again = small.post("/v1/qe", json=body)
    assert again.status_code == 200 and again.json()["cached"] is True
    assert again.json()["id"] == first.json()["id"] and again.json()["cells"] == first.json()["cells"]
    assert len(planned) == 1  # the same bytes: not parsed again
    # the same problem in other bytes is parsed, and found in the store under the same id
    other = small.post("/v1/qe", json={**body, "formula": "forall x: x**2 + x*b + c > 0"})
    assert other.json()["cached"] is True and other.json()["id"] == first.json()["id"] and len(planned) == 2
    # an async request is always planned (it answers with a job)
    assert small.post("/v1/qe", json={**body, "async": True}).status_code == 202 and len(planned) == 3


# ---------------------------------------------------------------------------- clients that go away
def _post_then_disconnect(client: TestClient, path: str, body: dict[str, Any],
                          until: Callable[[], bool]) -> list[dict[str, Any]]:
    """Send a POST straight to the application, disconnect once ``until()`` holds, return what it sent."""
    assert client.portal is not None
    raw = json.dumps(body).encode()
    scope = {"type": "http", "asgi": {"version": "3.0"}, "http_version": "1.1", "method": "POST",
             "scheme": "http", "path": path, "raw_path": path.encode(), "root_path": "", "query_string": b"",
             "headers": [(b"host", b"testserver"), (b"content-type", b"application/json"),
                         (b"content-length", str(len(raw)).encode())],
             "client": ("127.0.0.1", 50000), "server": ("testserver", 80), "state": dict(client.app_state)}
    sent: list[dict[str, Any]] = []
    gone = {"flag": False}

    async def receive() -> dict[str, Any]:
        if not gone.get("body_sent"):
            gone["body_sent"] = True
            return {"type": "http.request", "body": raw, "more_body": False}
        while not gone["flag"]:
            await asyncio.sleep(0.01)
        return {"type": "http.disconnect"}

    async def send(message: dict[str, Any]) -> None:
        sent.append(message)

    done = client.portal.start_task_soon(client.app, scope, receive, send)
    wait_for(until, "the request to reach its computation")
    gone["flag"] = True
    done.result(timeout=WAIT)
    return sent


def test_a_client_that_leaves_cancels_its_computation(small: TestClient) -> None:
    pool = compute_of(small).pool
    small.post("/v1/qe", json={"formula": "x > 0"})  # the worker is ready
    before = pool.stats()
    hard = hard_problem()
    body = {"formula": hard["formula"], "variables": hard["variables"], "options": {"time_budget": 3600}}
    sent = _post_then_disconnect(small, "/v1/qe", body,
                                 lambda: pool.stats()["tasks_started"] > before["tasks_started"])
    assert not sent  # nobody to answer
    # its worker was killed and replaced, not left computing for nobody
    wait_for(lambda: pool.replaced > before["replaced"] and pool.busy == 0, "the worker to be replaced")
    r = small.post("/v1/qe", json={"formula": "x > 1"})
    assert r.status_code == 200, r.text


def test_a_client_that_leaves_the_queue_frees_its_place(small: TestClient) -> None:
    pool = compute_of(small).pool
    running = occupy(small)
    try:
        wait_for(lambda: pool.busy == 1, "the worker to be busy")
        before = pool.stats()
        sent = _post_then_disconnect(small, "/v1/qe", {"formula": "x^5 + y > 0"}, lambda: pool.queued == 1)
        assert not sent
        wait_for(lambda: pool.queued == 0, "the queue to empty")
        assert pool.replaced == before["replaced"] and pool.tasks_started == before["tasks_started"]
    finally:
        release(small, running)


# ---------------------------------------------------------------------------- dead workers
def _kill_all(client: TestClient) -> list[int]:
    pids = compute_of(client).pool.pids()
    for pid in pids:
        os.kill(pid, signal.SIGKILL)
    return pids


def test_dead_idle_workers_do_not_fail_requests(tmp_path: Path) -> None:
    # no supervisor in time: the request itself finds its worker dead and replaces it
    settings = make_settings(tmp_path, workers=2, worker_check_interval=3600)
    with TestClient(create_app(settings)) as c:
        assert c.post("/v1/qe", json={"formula": "x > 0"}).status_code == 200
        assert c.get("/healthz").json()["status"] == "ok"
        _kill_all(c)
        wait_for(lambda: c.get("/healthz").json()["workers"]["alive"] == 0, "the workers to die")
        health = c.get("/healthz").json()
        assert health["status"] == "degraded" and any("workers" in r for r in health["reasons"]), health
        for formula in ("x > 1", "x > 2", "x > 3"):
            r = c.post("/v1/qe", json={"formula": formula})
            assert r.status_code == 200, r.text
        assert c.get("/healthz").json()["workers"]["replaced"] >= 1


def test_supervisor_replaces_killed_workers_before_they_are_needed(tmp_path: Path) -> None:
    settings = make_settings(tmp_path, workers=2)
    with TestClient(create_app(settings)) as c:
        old = set(_kill_all(c))
        pool = compute_of(c).pool

        def recovered() -> bool:
            h = c.get("/healthz").json()
            return bool(h["status"] == "ok" and h["workers"]["alive"] == 2 and not old & set(pool.pids()))

        wait_for(recovered, "the supervisor to replace both workers")
        health = c.get("/healthz").json()
        assert health["workers"]["replaced"] == 2 and health["reasons"] == []
        assert health["workers"]["tasks_started"] == 0  # no request was needed
        assert c.post("/v1/qe", json={"formula": "x > 0"}).status_code == 200

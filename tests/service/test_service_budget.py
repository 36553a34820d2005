"""Time budgets: the engine's own stop, the hard kill of a worker, and its replacement.

Only the safe direction is asserted: a tiny budget on a problem that needs seconds (or a task that sleeps a
minute) must end in ``budget_exceeded``; no test needs the machine to be fast, so nothing here asserts how
soon an answer arrives.
"""

from __future__ import annotations

import asyncio
from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from service.app import create_app
from service.errors import ServiceError
from service.workers import WorkerPool
from tests.service.helpers import QUADRATIC, TEST_WORKER_START_TIMEOUT, error_of, hard_problem, make_settings


@pytest.fixture(scope="module")
def tight(tmp_path_factory: pytest.TempPathFactory) -> Iterator[TestClient]:
    # no grace: whichever comes first, the engine's budget check or the kill, stops the computation
    # (the budget cap stays generous: the requests that must be stopped ask for a small budget themselves)
    settings = make_settings(tmp_path_factory.mktemp("budget"), workers=1, kill_grace=0.0)
    with TestClient(create_app(settings)) as c:
        yield c


def test_budget_overrun_then_next_request_works(tight: TestClient) -> None:
    hard = hard_problem()
    r = tight.post("/v1/qe", json={"formula": hard["formula"], "variables": hard["variables"],
                                   "options": {"time_budget": 0.3}})
    assert r.status_code == 422, r.text
    err = error_of(r)
    assert err["code"] == "budget_exceeded"
    assert err["detail"]["limit"] == "time_budget"
    # the only worker was stopped or killed; the next computation still gets one
    r = tight.post("/v1/qe", json={"formula": QUADRATIC, "variables": ["b", "c"]})
    assert r.status_code == 200, r.text
    health = tight.get("/healthz").json()
    assert health["workers"]["alive"] == health["workers"]["size"] == 1
    # a budget failure is not cached: the same problem is computed again, not served an error
    r = tight.post("/v1/qe", json={"formula": hard["formula"], "variables": hard["variables"],
                                   "options": {"time_budget": 0.3}})
    assert r.status_code == 422 and error_of(r)["code"] == "budget_exceeded"


def test_time_budget_is_capped_by_the_setting(tmp_path: Path) -> None:
    settings = make_settings(tmp_path, workers=1, kill_grace=0.0, time_budget=0.3)
    hard = hard_problem()
    with TestClient(create_app(settings)) as c:
        r = c.post("/v1/qe", json={"formula": hard["formula"], "variables": hard["variables"],
                                   "options": {"time_budget": 3600}})
        assert r.status_code == 422
        assert error_of(r)["detail"]["value"] == pytest.approx(0.3)


def test_pool_kills_and_replaces_a_worker_stuck_in_native_code() -> None:
    async def scenario() -> None:
        pool = WorkerPool(1, "spawn", start_timeout=TEST_WORKER_START_TIMEOUT, kill_grace=0.1)
        await pool.start()
        try:
            # progress is relayed (on a task that finishes, so that no deadline races the first message)
            seen: list[dict[str, object]] = []
            first = await pool.run("tests.service.tasks:sleep_task", {"seconds": 0.01, "steps": 2}, budget=600,
                                   progress=seen.append)
            assert seen and seen[0]["phase"] == "sleeping"  # (the worker forwards a few reports per second)
            with pytest.raises(ServiceError) as info:
                await pool.run("tests.service.tasks:sleep_task", {"seconds": 60}, budget=0.3)
            assert info.value.code == "budget_exceeded"
            assert info.value.detail["worker_replaced"] is True
            assert pool.replaced == 1
            after = await pool.run("tests.service.tasks:sleep_task", {"seconds": 0.01}, budget=600)
            assert after != first  # another process answered
            with pytest.raises(ServiceError) as info:
                await pool.run("tests.service.tasks:crash_task", {}, budget=600)
            assert info.value.code == "computation_failed" and info.value.status == 422
            assert pool.replaced == 2
            assert await pool.run("tests.service.tasks:sleep_task", {"seconds": 0.01}, budget=600)
            assert pool.stats()["alive"] == 1
        finally:
            await pool.close()

    asyncio.run(scenario())

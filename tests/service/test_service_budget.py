"""Time budgets: the engine's own stop, the hard kill of a worker, and its replacement."""

from __future__ import annotations

import asyncio
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from service.app import create_app
from service.errors import ServiceError
from service.workers import WorkerPool
from tests.service.helpers import QUADRATIC, benchmark, error_of, make_settings


@pytest.fixture(scope="module")
def tight(tmp_path_factory: pytest.TempPathFactory) -> Iterator[TestClient]:
    # no grace: whichever comes first, the engine's budget check or the kill, stops the computation
    settings = make_settings(tmp_path_factory.mktemp("budget"), workers=1, kill_grace=0.0, time_budget=30)
    with TestClient(create_app(settings)) as c:
        yield c


def test_budget_overrun_then_next_request_works(tight: TestClient) -> None:
    hard = benchmark("vehicle_chapter_3d")
    t0 = time.monotonic()
    r = tight.post("/v1/qe", json={"formula": hard["formula"], "variables": hard["variables"],
                                   "options": {"time_budget": 0.3}})
    elapsed = time.monotonic() - t0
    assert r.status_code == 422, r.text
    err = error_of(r)
    assert err["code"] == "budget_exceeded"
    assert err["detail"]["limit"] == "time_budget"
    assert elapsed < 15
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
    hard = benchmark("vehicle_chapter_3d")
    with TestClient(create_app(settings)) as c:
        r = c.post("/v1/qe", json={"formula": hard["formula"], "variables": hard["variables"],
                                   "options": {"time_budget": 3600}})
        assert r.status_code == 422
        assert error_of(r)["detail"]["value"] == pytest.approx(0.3)


def test_pool_kills_and_replaces_a_worker_stuck_in_native_code() -> None:
    async def scenario() -> None:
        pool = WorkerPool(1, "spawn", start_timeout=60, kill_grace=0.1)
        await pool.start()
        try:
            first = await pool.run("tests.service.tasks:sleep_task", {"seconds": 0.01}, budget=30)
            seen: list[dict[str, object]] = []
            with pytest.raises(ServiceError) as info:
                await pool.run("tests.service.tasks:sleep_task", {"seconds": 60}, budget=0.3,
                               progress=seen.append)
            assert info.value.code == "budget_exceeded"
            assert info.value.detail["worker_replaced"] is True
            assert seen and seen[0]["phase"] == "sleeping"
            assert pool.replaced == 1
            after = await pool.run("tests.service.tasks:sleep_task", {"seconds": 0.01}, budget=30)
            assert after != first  # another process answered
            with pytest.raises(ServiceError) as info:
                await pool.run("tests.service.tasks:crash_task", {}, budget=30)
            assert info.value.code == "computation_failed" and info.value.status == 422
            assert pool.replaced == 2
            assert await pool.run("tests.service.tasks:sleep_task", {"seconds": 0.01}, budget=30)
            assert pool.stats()["alive"] == 1
        finally:
            await pool.close()

    asyncio.run(scenario())

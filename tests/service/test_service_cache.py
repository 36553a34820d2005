"""The persistent cache: canonical ids, SQLite store, restart, concurrent identical requests."""

from __future__ import annotations

import sqlite3
import threading
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from fastapi.testclient import TestClient

from cad.formula import parse_formula
from service.app import create_app
from service.ids import canonical_formula_text
from service.store import SqliteStore
from tests.service.helpers import VEHICLE_2D, make_settings


def test_canonical_text_ignores_spelling() -> None:
    same = ["forall x: x^2 + b*x + c > 0", "forall x: (0 < c + b*x + x**2)", "forall x: !(x^2 + b*x + c <= 0)",
            "forall x: 2*x^2 + 2*b*x + 2*c > 0"]
    assert len({canonical_formula_text(parse_formula(t)) for t in same}) == 1
    assert canonical_formula_text(parse_formula("a > 0 & b > 0")) == canonical_formula_text(
        parse_formula("b > 0 and a > 0 and a > 0"))
    assert canonical_formula_text(parse_formula("exists x: exists y: x*y > z")) == canonical_formula_text(
        parse_formula("exists y, x: x*y > z"))
    assert canonical_formula_text(parse_formula("x > 0")) != canonical_formula_text(parse_formula("x >= 0"))
    # the canonical text is itself valid input
    text = canonical_formula_text(parse_formula(VEHICLE_2D))
    assert canonical_formula_text(parse_formula(text)) == text


def test_store_round_trip_wal_and_threads(tmp_path: Path) -> None:
    path = tmp_path / "s.sqlite3"
    store = SqliteStore(path)
    mode = sqlite3.connect(path).execute("PRAGMA journal_mode").fetchone()[0]
    assert mode.lower() == "wal"

    def writer(i: int) -> None:
        for j in range(20):
            store.put(f"id-{i}-{j}", "qe", "{}", f'{{"n": {j}}}')

    threads = [threading.Thread(target=writer, args=(i,)) for i in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert store.count() == 120
    store.put("id-0-0", "qe", "{}", '{"n": "other"}')  # first writer wins
    got = store.get("id-0-0")
    assert got is not None and got.result_json == '{"n": 0}' and got.kind == "qe"
    assert store.get("missing") is None
    store.close()
    reopened = SqliteStore(path)
    assert reopened.count() == 120
    reopened.close()


def test_results_survive_a_restart(tmp_path: Path) -> None:
    settings = make_settings(tmp_path, workers=1)
    with TestClient(create_app(settings)) as c:
        first = c.post("/v1/qe", json={"formula": "forall x: x^2 + b*x + c > 0", "variables": ["b", "c"]})
        assert first.status_code == 200 and first.json()["cached"] is False
    with TestClient(create_app(settings)) as c:
        again = c.post("/v1/qe", json={"formula": "forall x: c + x*b + x**2 > 0", "variables": ["b", "c"]})
        assert again.status_code == 200
        assert again.json()["cached"] is True and again.json()["id"] == first.json()["id"]
        assert c.get(f"/v1/qe/{first.json()['id']}").status_code == 200
        assert c.get("/healthz").json()["workers"]["tasks_started"] == 0


def test_concurrent_identical_requests_compute_once(tmp_path: Path) -> None:
    settings = make_settings(tmp_path, workers=2)
    with TestClient(create_app(settings)) as c:
        c.post("/v1/qe", json={"formula": "x > 0"})  # warm a worker up
        before = c.get("/healthz").json()["workers"]["tasks_started"]
        body = {"formula": VEHICLE_2D, "variables": ["a1", "a2"]}
        with ThreadPoolExecutor(6) as ex:
            responses = list(ex.map(lambda _: c.post("/v1/qe", json=body), range(6)))
        assert all(r.status_code == 200 for r in responses), [r.text for r in responses]
        assert len({r.json()["id"] for r in responses}) == 1
        after = c.get("/healthz").json()["workers"]["tasks_started"]
        assert after - before == 1


def test_a_store_read_that_spans_a_finished_computation_is_repeated(tmp_path: Path) -> None:
    """Regression (test_concurrent_identical_requests_compute_once failed now and then): request B read the
    store (a miss) while request A's computation of the same plan stored its result and left the in-flight
    table; B then found neither and computed the plan again. B reads the store once more instead."""
    import asyncio

    from service.compute import Computations, Plan

    class Pool:
        runs = 0

        async def run(self, task, payload, budget, report, started):
            Pool.runs += 1
            return '{"answer": 1}'

    comp = Computations(make_settings(tmp_path, workers=1), SqliteStore(tmp_path / "r.sqlite3"), Pool())  # type: ignore[arg-type]
    plan = Plan("qe", "p" * 64, "canonical", "qe", {}, 10.0)
    real_lookup = comp.lookup

    async def scenario() -> list[tuple[str, bool]]:
        a_done = asyncio.Event()
        reads = 0

        async def lookup(id: str):  # B's first read misses, and returns only after A is done
            nonlocal reads
            reads += 1
            if reads == 2:
                await a_done.wait()
                return None
            return await real_lookup(id)

        comp.lookup = lookup  # type: ignore[method-assign]
        a = asyncio.create_task(comp.result(plan))
        await asyncio.sleep(0)  # A is reading the store (in a thread): B reads it too before A starts
        b = asyncio.create_task(comp.result(plan))
        first = await a
        await asyncio.sleep(0.05)  # A's task has left the in-flight table
        a_done.set()
        return [first, await b]

    (text_a, cached_a), (text_b, cached_b) = asyncio.run(scenario())
    assert Pool.runs == 1 and text_a == text_b and (cached_a, cached_b) == (False, True)


def test_a_stored_answer_is_served_while_the_plan_runs_under_another_budget(tmp_path: Path) -> None:
    """The store is read before the in-flight table: a request is not made to wait for a run of its plan
    (which may still run out of its budget) when a run under another budget has stored the answer."""
    import asyncio

    from service.compute import Computations, Plan

    class Pool:
        async def run(self, task, payload, budget, report, started):
            await asyncio.Event().wait()  # never finishes
            return ""

    comp = Computations(make_settings(tmp_path, workers=1), SqliteStore(tmp_path / "r.sqlite3"), Pool())  # type: ignore[arg-type]
    slow = Plan("qe", "q" * 64, "canonical", "qe", {}, 10.0)

    async def scenario() -> tuple[str, bool]:
        running = asyncio.create_task(comp.result(slow))
        await asyncio.sleep(0.05)  # the budget-10 run is in flight
        await comp.put("qe", slow.id, "canonical", '{"answer": 2}')  # a budget-20 run's answer, stored
        got = await asyncio.wait_for(comp.result(slow), 5)
        running.cancel()
        return got

    assert asyncio.run(scenario()) == ('{"answer": 2}', True)

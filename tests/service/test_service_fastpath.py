"""The fast path of cached qe answers (service.fastpath): the same bytes as the ordinary path, the store's
checksum semantics kept (a changed or edited file drops the memory), bounded memory, and /healthz's count."""

from __future__ import annotations

import json
import logging
import sqlite3
from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from service import compute as compute_module
from service.app import create_app
from service.fastpath import ITEM_SHARE, FastPathMiddleware, ResponseMemory
from service.schemas import Health
from service.store import SqliteStore, checksum
from tests.service.helpers import QUADRATIC, error_of, make_settings

BODY = {"formula": QUADRATIC, "variables": ["b", "c"]}
RAW = json.dumps(BODY).encode()
JSON = {"content-type": "application/json"}


@pytest.fixture()
def client(tmp_path: Path) -> Iterator[TestClient]:
    with TestClient(create_app(make_settings(tmp_path, workers=1))) as c:
        yield c


def _memory(client: TestClient) -> ResponseMemory:
    memory: ResponseMemory = client.app_state["compute"].memory
    return memory


def _answer(r: object) -> tuple[int, bytes, str | None, str | None]:
    return (r.status_code, r.content, r.headers.get("content-type"), r.headers.get("content-length"))  # type: ignore[attr-defined]


def test_answers_from_memory_are_the_ordinary_paths_bytes(client: TestClient) -> None:
    memory = _memory(client)
    first = client.post("/v1/qe", content=RAW, headers=JSON)
    assert first.status_code == 200 and first.json()["cached"] is False
    id = first.json()["id"]
    # the first repeat goes the ordinary way (nothing in memory yet) and leaves its answer there
    ordinary_post = client.post("/v1/qe", content=RAW, headers=JSON)
    assert ordinary_post.json()["cached"] is True and memory.hits == 0 and len(memory) == 1
    fast_post = client.post("/v1/qe", content=RAW, headers=JSON)
    assert memory.hits == 1
    assert _answer(fast_post) == _answer(ordinary_post)
    fast_get = client.get(f"/v1/qe/{id}")
    assert memory.hits == 2
    memory.clear()
    ordinary_get = client.get(f"/v1/qe/{id}")
    assert memory.hits == 2  # not from memory
    assert _answer(fast_get) == _answer(ordinary_get)
    # a cached POST and a GET of the same result are the same answer
    assert fast_get.content == fast_post.content
    assert json.loads(fast_get.content) == {"id": id, "cached": True, **json.loads(_stored_text(client, id))}


def _stored_text(client: TestClient, id: str) -> str:
    stored = client.app_state["compute"].store.get(id)
    assert stored is not None
    text: str = stored.result_json
    return text


def test_a_repeated_body_is_recognised_with_its_media_type_only(client: TestClient) -> None:
    memory = _memory(client)
    client.post("/v1/qe", content=RAW, headers=JSON)
    client.post("/v1/qe", content=RAW, headers=JSON)  # into memory
    hits = memory.hits
    # the same bytes sent as text are not JSON to the route: its answer, not the cached one
    r = client.post("/v1/qe", content=RAW, headers={"content-type": "text/plain"})
    assert r.status_code == 422 and error_of(r)["code"] == "validation_error"
    assert memory.hits == hits
    # other bytes for the same problem: parsed, then answered from the store (and the same id)
    other = client.post("/v1/qe", json={**BODY, "variables": ["b", "c"], "options": {}})
    assert other.status_code == 200 and other.json()["cached"] is True and memory.hits == hits
    # an async request is never answered from memory: it is a job
    job = client.post("/v1/qe", json={**BODY, "async": True})
    assert job.status_code == 202 and memory.hits == hits


def test_an_edited_result_is_not_served_from_memory(client: TestClient, tmp_path: Path,
                                                    caplog: pytest.LogCaptureFixture) -> None:
    memory = _memory(client)
    id = client.post("/v1/qe", json=BODY).json()["id"]
    client.get(f"/v1/qe/{id}")
    assert client.get(f"/v1/qe/{id}").status_code == 200 and memory.hits == 1
    # someone edits the stored answer behind the service's back: its checksum no longer matches
    with sqlite3.connect(tmp_path / "cache.sqlite3") as db:
        db.execute("UPDATE results SET result = replace(result, 'b^2 - 4*c < 0', 'b^2 - 4*c > 0') WHERE id = ?",
                   (id,))
    with caplog.at_level(logging.ERROR, logger="flatcad"):
        assert client.get(f"/v1/qe/{id}").status_code == 404  # the memory copy was dropped, the store checked
        assert client.post("/v1/qe", content=json.dumps(BODY).encode(), headers=JSON).json()["cached"] is False
    assert any("checksum" in rec.getMessage() and id in rec.getMessage() for rec in caplog.records)
    assert memory.hits == 1 and memory.drops >= 1
    stored = client.get(f"/v1/qe/{id}")
    assert stored.status_code == 200 and stored.json()["formula"] == "b^2 - 4*c < 0"


def test_a_result_replaced_by_another_process_is_served_new(client: TestClient, tmp_path: Path) -> None:
    """A valid change (text and checksum) committed by another connection: the memory copy is not served."""
    memory = _memory(client)
    id = client.post("/v1/qe", json=BODY).json()["id"]
    client.get(f"/v1/qe/{id}")
    assert client.get(f"/v1/qe/{id}").json()["formula"] == "b^2 - 4*c < 0" and memory.hits == 1
    text = _stored_text(client, id).replace("b^2 - 4*c < 0", "replaced")
    with sqlite3.connect(tmp_path / "cache.sqlite3") as db:
        db.execute("UPDATE results SET result = ?, checksum = ? WHERE id = ?", (text, checksum(text), id))
    assert client.get(f"/v1/qe/{id}").json()["formula"] == "replaced"
    assert memory.hits == 1
    assert client.get(f"/v1/qe/{id}").json()["formula"] == "replaced" and memory.hits == 2


def test_no_memory_setting_keeps_the_ordinary_path(tmp_path: Path) -> None:
    with TestClient(create_app(make_settings(tmp_path, workers=1, response_memory_bytes=0))) as c:
        id = c.post("/v1/qe", json=BODY).json()["id"]
        answers = [c.get(f"/v1/qe/{id}").content for _ in range(3)]
        assert len(set(answers)) == 1 and c.post("/v1/qe", json=BODY).content == answers[0]
        memory = _memory(c)
        assert len(memory) == 0 and memory.hits == 0


def test_healthz_from_the_fast_path_is_the_routes_answer(tmp_path: Path) -> None:
    # the fast path answers /healthz before routing; the route (response_model Health) says the same
    settings = make_settings(tmp_path, workers=1)
    fast_app, plain_app = create_app(settings), create_app(settings)
    plain_app.user_middleware = [m for m in plain_app.user_middleware if m.cls is not FastPathMiddleware]
    # without its route the fast application can only answer from the middleware
    fast_app.router.routes = [r for r in fast_app.router.routes if getattr(r, "path", None) != "/healthz"]
    with TestClient(fast_app) as fast:
        assert fast.post("/v1/qe", json=BODY).status_code == 200
        a = fast.get("/healthz")
    with TestClient(plain_app) as plain:
        b = plain.get("/healthz")
    assert a.status_code == b.status_code == 200
    assert a.headers["content-type"] == b.headers["content-type"] == "application/json"
    ja, jb = a.json(), b.json()
    assert Health.model_validate(ja).model_dump(mode="json") == ja  # nothing the schema would drop or change
    for body in (ja, jb):  # the pool's counters move between the two applications
        body["workers"] = sorted(body["workers"])
    assert ja == jb and ja["store"]["results"] == 1


def test_healthz_counts_every_commit(client: TestClient, tmp_path: Path) -> None:
    """The count is reused only while the file is unchanged: new results, ours or another process's, show."""
    assert client.get("/healthz").json()["store"]["results"] == 0
    client.post("/v1/qe", json=BODY)
    assert client.get("/healthz").json()["store"]["results"] == 1
    assert client.get("/healthz").json()["store"]["results"] == 1
    with sqlite3.connect(tmp_path / "cache.sqlite3") as db:
        db.execute("INSERT INTO results (id, kind, request, result, created, checksum) VALUES "
                   "('x', 'qe', '{}', '{}', 0, ?)", (checksum("{}"),))
    assert client.get("/healthz").json()["store"]["results"] == 2


def test_healthz_does_not_count_again_after_a_commit_of_jobs_only(client: TestClient, tmp_path: Path,
                                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    """A job's progress commits twice a second: the reused count survives them (no thread hop per probe)."""
    client.post("/v1/qe", json=BODY)
    assert client.get("/healthz").json()["store"]["results"] == 1
    counted: list[int] = []
    real = SqliteStore.count

    def counting(self: SqliteStore) -> int:
        counted.append(1)
        return real(self)

    monkeypatch.setattr(SqliteStore, "count", counting)
    with sqlite3.connect(tmp_path / "cache.sqlite3") as db:
        db.execute("INSERT INTO jobs (id, record, updated) VALUES ('j', '{}', 0)")  # touches no result
    assert client.get("/healthz").json()["store"]["results"] == 1 and counted == []
    with sqlite3.connect(tmp_path / "cache.sqlite3") as db:
        db.execute("INSERT INTO results (id, kind, request, result, created, checksum) VALUES "
                   "('x', 'qe', '{}', '{}', 0, ?)", (checksum("{}"),))
    assert client.get("/healthz").json()["store"]["results"] == 2 and counted == [1]


def _malformed(self: SqliteStore) -> int:
    raise sqlite3.DatabaseError("database disk image is malformed")


def test_healthz_notices_an_unreadable_store_without_a_commit(client: TestClient,
                                                              monkeypatch: pytest.MonkeyPatch) -> None:
    """A reused count is taken again in the background when old (here: at once), so a file that fails
    without any commit (a damaged page) is reported, and healthy again once it reads."""
    assert client.get("/healthz").json()["status"] == "ok"
    monkeypatch.setattr(compute_module, "COUNT_REFRESH_SECONDS", 0.0)
    monkeypatch.setattr(SqliteStore, "count", _malformed)
    for _ in range(500):  # a hang guard, not a timing: each probe lets the background count run
        health = client.get("/healthz").json()
        if health["status"] == "degraded":
            break
    assert health["status"] == "degraded", health
    assert health["store"]["results"] is None and any("malformed" in r for r in health["reasons"])
    monkeypatch.undo()
    health = client.get("/healthz").json()
    assert health["status"] == "ok" and health["store"]["results"] == 0


# -- ResponseMemory on its own, over a real store

def _store(tmp_path: Path) -> SqliteStore:
    return SqliteStore(tmp_path / "m.sqlite3")


def test_memory_stays_within_its_bound_and_drops_least_recent_first(tmp_path: Path) -> None:
    store = _store(tmp_path)
    memory = ResponseMemory(store, max_bytes=8_000)
    v = memory.version()
    assert v is not None
    for i in range(100):
        assert memory.put(f"id{i}", "qe", bytes(600), v)
        assert memory.size <= 8_000
        if i == 5:
            assert memory.get("id0", "qe") is not None  # id0 is now the most recent of the first ones
    assert memory.size == sum(len(memory.get(k, "qe") or b"") for k in memory.ids())
    assert len(memory) == 8_000 // 600
    assert memory.get("id99", "qe") is not None and memory.get("id1", "qe") is None
    assert memory.get("id0", "qe") is None  # used once, long ago: gone too
    # an answer too large for its share is not kept, and a kind must match
    assert not memory.put("big", "qe", bytes(8_000 // ITEM_SHARE + 1), v)
    assert memory.get("id99", "feasible_set") is None
    store.close()


def test_memory_keeps_nothing_read_across_a_commit(tmp_path: Path) -> None:
    store = _store(tmp_path)
    memory = ResponseMemory(store, max_bytes=1_000_000)
    before = memory.version()
    store.put("a", "qe", "{}", '{"n":1}')  # a commit (from this thread's connection: another connection)
    assert memory.version() != before
    assert not memory.put("a", "qe", b"{}", before)  # read before the commit: maybe stale, not kept
    now = memory.version()
    assert memory.put("a", "qe", b"{}", now) and memory.get("a", "qe") == b"{}"
    store.put("b", "qe", "{}", '{"n":2}')
    assert memory.get("a", "qe") is None and len(memory) == 0  # a change of results drops everything
    store.close()


def test_a_commit_to_jobs_alone_keeps_the_memory(tmp_path: Path) -> None:
    # regression: job progress (committed twice a second while a job runs) emptied the memory
    store = _store(tmp_path)
    store.put("a", "qe", "{}", '{"n":1}')
    memory = ResponseMemory(store, max_bytes=1_000_000)
    v = memory.version()
    assert memory.put("a", "qe", b"{}", v)
    dv = store.data_version()
    for i in range(3):
        store.put_job({"job_id": "j", "kind": "qe", "status": "running", "progress": {"cells": i}})
    assert store.data_version() != dv  # the file did change
    assert memory.get("a", "qe") == b"{}" and memory.drops == 0
    other = sqlite3.connect(tmp_path / "m.sqlite3")
    with other:  # a result edited by another program: the triggers raise the generation
        other.execute("UPDATE results SET result = ? WHERE id = 'a'", ('{"n":2}',))
    other.close()
    assert memory.get("a", "qe") is None and memory.drops == 1
    store.close()


def test_the_results_generation_counts_every_change_of_results_only(tmp_path: Path) -> None:
    store = _store(tmp_path)
    seen = [store.results_version()]
    conn = sqlite3.connect(tmp_path / "m.sqlite3")
    for sql in ("INSERT INTO results (id, kind, request, result, created) VALUES ('x', 'qe', '{}', '{}', 0)",
                "UPDATE results SET kind = 'qe' WHERE id = 'x'",
                "DELETE FROM results WHERE id = 'x'",
                "INSERT INTO jobs (id, record, updated) VALUES ('j', '{}', 0)"):
        with conn:
            conn.execute(sql)
        seen.append(store.results_version())
    assert [v[0] for v in seen if v] == ["generation"] * 5
    counts = [v[1] for v in seen if v]
    assert counts[1:4] == [counts[0] + 1, counts[0] + 2, counts[0] + 3] and counts[4] == counts[3]
    # a file without the counter (an older release's, opened read-only) falls back to the data version
    with conn:
        conn.execute("DROP TABLE results_generation")
    conn.close()
    token = store.results_version()
    assert token is not None and token[0] == "data_version"
    store.close()


def test_memory_refuses_a_second_thread(tmp_path: Path) -> None:
    """data_version numbers are per connection (per thread here): another thread's number must never be
    compared with the memory's, so the memory is not used there, and what it holds stays."""
    import threading

    store = _store(tmp_path)
    memory = ResponseMemory(store, max_bytes=1_000_000)
    v = memory.version()
    assert memory.put("a", "qe", b"{}", v)
    seen: dict[str, object] = {}

    def elsewhere() -> None:
        seen["version"] = memory.version()
        seen["get"] = memory.get("a", "qe")
        seen["put"] = memory.put("b", "qe", b"{}", v)

    t = threading.Thread(target=elsewhere)
    t.start()
    t.join()
    assert seen == {"version": None, "get": None, "put": False}
    assert memory.get("a", "qe") == b"{}" and len(memory) == 1
    store.close()


def test_memory_is_not_used_when_the_file_cannot_tell_its_version(tmp_path: Path) -> None:
    store = _store(tmp_path)
    store.put("a", "qe", "{}", '{"n":1}')
    store.close()
    immutable = SqliteStore(tmp_path / "m.sqlite3", access="immutable")
    assert immutable.read_only and immutable.get("a") is not None
    assert immutable.data_version() is None
    memory = ResponseMemory(immutable, max_bytes=1_000_000)
    assert memory.version() is None and not memory.put("a", "qe", b"{}", memory.version())
    assert memory.get("a", "qe") is None
    immutable.close()
    off = ResponseMemory(_store(tmp_path), max_bytes=0)
    assert not off.enabled and off.version() is None


def test_health_now_is_the_probes_answer_while_the_count_is_known(client: TestClient) -> None:
    """Computations.health_now (what service.protocol answers with) is the body of /healthz, and None
    whenever that body would need the store (never counted, or a result written since)."""
    compute = client.app_state["compute"]
    assert client.portal.call(compute.health_now) is None  # type: ignore[union-attr]
    probe = client.get("/healthz").json()
    now = client.portal.call(compute.health_now)  # type: ignore[union-attr]
    assert now is not None
    for body in (probe, now):  # the pool's counters move between the two
        body["workers"] = sorted(body["workers"])
    assert now == probe
    assert client.post("/v1/qe", json=BODY).status_code == 200  # a commit: the count must be taken again
    assert client.portal.call(compute.health_now) is None  # type: ignore[union-attr]

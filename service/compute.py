"""Orchestration of computations: cache first, one computation per problem, async jobs.

Every computing route describes its work as a :class:`Plan` (id, canonical request, worker
task, payload, budget).  :meth:`Computations.result` serves it from the store, joins an
identical computation already running in this process, or runs it in the worker pool and
stores the result.  Other server processes find the result in the shared store.

The store may fail: a result that cannot be stored is still returned (uncached) and ``/healthz``
reports the store degraded; a failed read while looking for a cached result is a miss.  A
computation runs as its own task, shared by every request waiting for it, and is cancelled
(its worker killed) when the last of them goes away: :class:`CancelOnDisconnectMiddleware`
cancels the request of a client that disconnected.
"""

from __future__ import annotations

import asyncio
import hashlib
import logging
import time
import uuid
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Any, Awaitable, Callable

import anyio.to_thread
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from service.engine import ProgressSink
from service.errors import describe, not_found
from service.fastpath import ResponseMemory, cached_body
from service.settings import Settings
from service.store import STORAGE_ERRORS, SqliteStore, StoredResult
from service.version import VERSION
from service.workers import WorkerPool

log = logging.getLogger("flatcad.compute")

# Job records are mirrored to the store at most this often while running (plus on every
# status change), so that other server processes can report progress too.
JOB_SYNC_INTERVAL = 0.5

# Key of the report a progress sink gets when a worker takes the task (a job is then "running").
STARTED = "worker_started"

# /healthz's result count, reused while the file is unchanged, is taken again in the background when older.
COUNT_REFRESH_SECONDS = 1.0

# Raw request bodies remembered with the id they map to (the fast path of repeated POSTs).
BODY_MEMORY_ITEMS = 10_000


@dataclass
class Plan:
    kind: str  # 'qe', 'approximate', 'feasible_set'
    id: str
    canonical: str
    task: str
    payload: dict[str, Any]
    budget: float


@dataclass
class _Inflight:
    """One computation in this process, shared by every request waiting for it."""

    task: asyncio.Task[str] | None = None
    sinks: list[ProgressSink] = field(default_factory=list)
    last: dict[str, Any] | None = None
    started: bool = False
    waiters: int = 0

    def report(self, data: dict[str, Any]) -> None:
        self.last = data
        for sink in list(self.sinks):
            sink(data)

    def worker_started(self) -> None:
        self.started = True
        for sink in list(self.sinks):
            sink({STARTED: True})

    def join(self, sink: ProgressSink | None) -> None:
        self.waiters += 1
        if sink is None:
            return
        self.sinks.append(sink)
        if self.started:
            sink({STARTED: True})
        if self.last is not None:
            sink(self.last)

    def leave(self, sink: ProgressSink | None) -> None:
        self.waiters -= 1
        if sink is not None and sink in self.sinks:
            self.sinks.remove(sink)


@dataclass
class Job:
    job_id: str
    kind: str
    status: str = "queued"
    phase: str | None = None
    progress: dict[str, Any] = field(default_factory=lambda: {"level": None, "cells": None, "elapsed": 0.0})
    result_id: str | None = None
    result_url: str | None = None
    error: dict[str, Any] | None = None
    created: float = field(default_factory=time.time)
    started: float = field(default_factory=time.monotonic)
    synced: float = 0.0

    def record(self) -> dict[str, Any]:
        progress = dict(self.progress)
        if self.status in ("queued", "running"):
            progress["elapsed"] = round(time.monotonic() - self.started, 3)
        return {"job_id": self.job_id, "kind": self.kind, "status": self.status, "phase": self.phase,
                "progress": progress, "result_id": self.result_id, "result_url": self.result_url,
                "error": self.error, "created": self.created}


FINISHED_MEMORY = 4096  # plan ids whose finished computations are counted (a store read outlasts far fewer)


class Computations:
    def __init__(self, settings: Settings, store: SqliteStore, pool: WorkerPool):
        self.settings = settings
        self.store = store
        self.pool = pool
        self._inflight: dict[tuple[str, float], _Inflight] = {}
        # computations per plan id that left _inflight, for the latest FINISHED_MEMORY ids (see result)
        self._finished: OrderedDict[str, int] = OrderedDict()
        self._jobs: dict[str, Job] = {}
        self._tasks: set[asyncio.Task[None]] = set()
        self._bodies: OrderedDict[bytes, str] = OrderedDict()
        self.memory = ResponseMemory(store, settings.response_memory_bytes)
        # (results version, results, monotonic time) of the last count
        self._count: tuple[tuple[str, int], int, float] | None = None
        self._recount: asyncio.Task[None] | None = None
        try:
            n = store.interrupted_jobs()
        except STORAGE_ERRORS as exc:
            log.warning("could not mark interrupted jobs: %s", exc)
            store.status.failure("jobs", exc)
        else:
            if n:
                log.warning("%d job(s) left queued or running by a previous run are marked failed", n)

    # -- store access (off the event loop: a busy SQLite lock may wait)
    async def get(self, id: str) -> StoredResult | None:
        """The stored result; a failure of the store raises (503 storage_unavailable).

        A qe result read (and so checksum-verified) here is kept in :attr:`memory` as the bytes of its
        cached answer, for the fast path (service.fastpath).
        """
        read_at = self.memory.version()
        try:
            stored = await anyio.to_thread.run_sync(self.store.get, id)
        except STORAGE_ERRORS as exc:
            self.store.status.failure("read", exc)
            raise
        self.store.status.success("read")
        # (a result too large for its share of the memory is not even encoded)
        if stored is not None and stored.kind == "qe" and read_at is not None \
                and len(stored.result_json) < self.memory.max_item_bytes:
            self.memory.put(id, stored.kind, cached_body(id, stored.result_json), read_at)
        return stored

    async def lookup(self, id: str) -> StoredResult | None:
        """The stored result, or None, also when the store fails (then the result is recomputed)."""
        try:
            return await self.get(id)
        except STORAGE_ERRORS as exc:
            log.warning("store read of %s failed (%s: %s): computing it instead", id, type(exc).__name__, exc)
            return None

    async def require(self, id: str, kind: str, what: str) -> StoredResult:
        stored = await self.get(id)
        if stored is None or stored.kind != kind:
            raise not_found(what, id)
        return stored

    async def result_count(self) -> int:
        """How many results the store holds (for /healthz); a failure of the store raises.

        Counted in a thread, unless the last count is known to be still the count (_known_count; under
        load a thread hop costs a probe several passes of the event loop).
        """
        version, known = self._known_count()
        return known if known is not None else await self._count_now(version)

    def _known_count(self) -> tuple[tuple[str, int] | None, int | None]:
        """(the store's results version, the results count known without counting or None).

        The count is known while the store's results version is still the one of the last count and no read has
        failed since: then no result was written (a job's progress commits leave it), and the last count
        is still the count. A count older than COUNT_REFRESH_SECONDS is then taken again in the
        background, so that a file that became unreadable without a commit (a damaged page) is still
        reported within about that time: its failure is recorded, and the next probe counts itself.
        """
        try:
            version = self.store.results_version()
        except STORAGE_ERRORS:
            version = None
        memo = self._count
        if (version is None or memo is None or memo[0] != version or self.store.status.failed("read")):
            return version, None
        if time.monotonic() - memo[2] > COUNT_REFRESH_SECONDS and (self._recount is None or self._recount.done()):
            self._recount = asyncio.get_running_loop().create_task(self._refresh_count(version))
            self._tasks.add(self._recount)
            self._recount.add_done_callback(self._tasks.discard)
        return version, memo[1]

    async def _count_now(self, version: tuple[str, int] | None) -> int:
        n = await anyio.to_thread.run_sync(self.store.count)
        self.store.status.success("read")
        # the version read before counting: a commit during the count makes the next probe count again
        self._count = (version, n, time.monotonic()) if version is not None else None
        return n

    async def _refresh_count(self, version: tuple[str, int]) -> None:
        try:
            await self._count_now(version)
        except STORAGE_ERRORS as exc:
            log.warning("store count failed (%s: %s)", type(exc).__name__, exc)
            self.store.status.failure("read", exc)
            self._count = None

    async def put(self, plan_kind: str, id: str, canonical: str, text: str) -> bool:
        """Store a result; False if the store failed (the caller still has the result to return)."""
        try:
            await anyio.to_thread.run_sync(self.store.put, id, plan_kind, canonical, text)
        except STORAGE_ERRORS as exc:
            log.warning("result %s could not be stored (%s: %s): returned uncached", id, type(exc).__name__, exc)
            self.store.status.failure("write", exc)
            return False
        self.store.status.success("write")
        return True

    # -- the fast path of repeated bodies
    @staticmethod
    def _body_key(route: str, raw: bytes, content_type: bytes) -> bytes:
        return hashlib.sha256(route.encode() + b"\0" + content_type + b"\0" + raw).digest()

    def body_id(self, route: str, raw: bytes, content_type: bytes) -> str | None:
        """The result id a request body of ``route`` mapped to before (the same bytes with the same
        ``Content-Type`` header are the same valid request), so that a repeat is answered without
        parsing it again."""
        key = self._body_key(route, raw, content_type)
        id = self._bodies.get(key)
        if id is not None:
            self._bodies.move_to_end(key)
        return id

    def remember_body(self, route: str, raw: bytes, content_type: bytes, id: str) -> None:
        """Only for a body that passed the route's validation (and is not an async request)."""
        self._bodies[self._body_key(route, raw, content_type)] = id
        while len(self._bodies) > BODY_MEMORY_ITEMS:
            self._bodies.popitem(last=False)

    # -- one computation
    async def result(self, plan: Plan, progress: ProgressSink | None = None) -> tuple[str, bool]:
        """(result JSON text, cached?) for the plan."""
        key = (plan.id, plan.budget)
        while True:
            # a computation stores its result before it leaves _inflight: if one of this plan's (under any
            # budget) finished while the store was read (a miss), its result may be stored by now
            finished = self._finished.get(plan.id, 0)
            stored = await self.lookup(plan.id)
            if stored is not None:
                return stored.result_json, True
            entry = self._inflight.get(key)
            if entry is not None or self._finished.get(plan.id, 0) == finished:
                break
        if entry is None:
            entry = self._start(plan, key)
        task = entry.task
        assert task is not None
        entry.join(progress)
        try:
            text = await asyncio.shield(task)
        except asyncio.CancelledError:
            me = asyncio.current_task()
            if me is not None and me.cancelling():
                # this request was cancelled (its client went away): the computation stops when
                # nobody waits for it any more
                entry.leave(progress)
                if entry.waiters <= 0 and not task.done():
                    task.cancel()
                raise
            entry.leave(progress)
            raise describe(asyncio.CancelledError()) from None  # the computation was cancelled (stopping)
        except BaseException:
            entry.leave(progress)
            raise
        entry.leave(progress)
        return text, False

    def _start(self, plan: Plan, key: tuple[str, float]) -> _Inflight:
        """A new shared computation of the plan, in _inflight until its task is done."""
        entry = _Inflight()
        entry.task = asyncio.get_running_loop().create_task(self._compute(plan, entry))
        self._inflight[key] = entry

        def done(task: asyncio.Task[str], entry: _Inflight = entry) -> None:
            if self._inflight.get(key) is entry:
                del self._inflight[key]
            self._finished[plan.id] = self._finished.get(plan.id, 0) + 1
            self._finished.move_to_end(plan.id)
            while len(self._finished) > FINISHED_MEMORY:
                self._finished.popitem(last=False)
            if not task.cancelled():
                task.exception()  # retrieved: nobody may be left to await it

        entry.task.add_done_callback(done)
        return entry

    async def _compute(self, plan: Plan, entry: _Inflight) -> str:
        text = await self.pool.run(plan.task, plan.payload, plan.budget, entry.report, entry.worker_started)
        await self.put(plan.kind, plan.id, plan.canonical, text)
        return text

    async def run_task(self, task: str, payload: dict[str, Any], budget: float,
                       progress: ProgressSink | None = None) -> str:
        """Uncached worker call (building and checking trajectories, membership, instantiation)."""

        def started() -> None:
            if progress is not None:
                progress({STARTED: True})

        return await self.pool.run(task, payload, budget, progress, started)

    # -- async jobs
    def start_job(self, kind: str, work: Callable[[ProgressSink], Awaitable[tuple[str, str]]]) -> Job:
        """Run ``work`` in the background; it returns (result_id, result_url).

        A job is refused (503 overloaded) when the pool's queue is already full: it would fail anyway.
        """
        self.pool.check_admission()
        job = Job(job_id=uuid.uuid4().hex, kind=kind)
        self._jobs[job.job_id] = job
        self._sync(job, force=True)

        def sink(data: dict[str, Any]) -> None:
            if data.get(STARTED):
                if job.status == "queued":
                    job.status = "running"
                    self._sync(job, force=True)
                data = {k: v for k, v in data.items() if k != STARTED}
                if not data:
                    return
            job.phase = data.get("phase", job.phase)
            for k in ("level", "cells", "elapsed"):
                if k in data:
                    job.progress[k] = data[k]
            for k, v in data.items():
                if k not in ("phase",) and k not in job.progress:
                    job.progress[k] = v
            self._sync(job)

        async def runner() -> None:
            try:
                job.result_id, job.result_url = await work(sink)
                job.status = "done"
                job.phase = "done"
            except asyncio.CancelledError:
                job.status = "failed"
                job.error = {"code": "cancelled", "message": "the service stopped", "detail": {}}
                raise
            except BaseException as exc:  # noqa: BLE001 - a job records its failure instead of raising
                err = describe(exc)
                job.status = "failed"
                job.error = {"code": err.code, "message": err.message, "detail": err.detail}
            finally:
                job.progress["elapsed"] = round(time.monotonic() - job.started, 3)
                await anyio.to_thread.run_sync(lambda: self._sync(job, force=True))

        task = asyncio.get_running_loop().create_task(runner())
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)
        return job

    def _sync(self, job: Job, force: bool = False) -> None:
        now = time.monotonic()
        if not force and now - job.synced < JOB_SYNC_INTERVAL:
            return
        job.synced = now
        try:
            self.store.put_job(job.record())
        except Exception as exc:  # noqa: BLE001 - progress mirroring is best effort; the job goes on
            log.warning("could not record job %s: %s: %s", job.job_id, type(exc).__name__, exc)
            self.store.status.failure("jobs", exc)
        else:
            self.store.status.success("jobs")

    async def job(self, job_id: str) -> dict[str, Any]:
        job = self._jobs.get(job_id)
        if job is not None:
            return job.record()
        rec = await anyio.to_thread.run_sync(self.store.get_job, job_id)
        if rec is None:
            raise not_found("job", job_id)
        return rec

    # -- health
    def health(self) -> tuple[str, list[str]]:
        """("ok" or "degraded", the reasons)."""
        reasons = self.pool.degraded() + self.store.status.reasons()
        return ("degraded" if reasons else "ok"), reasons

    async def health_report(self) -> dict[str, Any]:
        """The body of ``GET /healthz`` (service.schemas.Health): status and reasons, the pool, the store."""
        results: int | None
        try:
            results = await self.result_count()
        except STORAGE_ERRORS as exc:
            self.store.status.failure("read", exc)
            results = None
        return self._health_body(results)

    def health_now(self) -> dict[str, Any] | None:
        """The body of ``GET /healthz`` when it needs no thread (the results count is known), else None."""
        results = self._known_count()[1]
        return None if results is None else self._health_body(results)

    def _health_body(self, results: int | None) -> dict[str, Any]:
        status, reasons = self.health()
        # the file name only: the absolute path tells a client about the server's file system
        return {"status": status, "reasons": reasons, "version": VERSION, "workers": self.pool.stats(),
                "store": {"path": self.settings.cache_path.name, "results": results, **self.store.status.report()}}

    async def close(self) -> None:
        for task in list(self._tasks):
            task.cancel()
        for entry in list(self._inflight.values()):
            if entry.task is not None:
                entry.task.cancel()
        await self.pool.close()


class CancelOnDisconnectMiddleware:
    """Cancel the handling of a request whose client disconnected before the response started.

    Once the request body has been read, this middleware listens for ``http.disconnect`` itself
    (and hands it to the application if it asks); the application task is cancelled when it comes
    first, so a computation nobody waits for is stopped and its worker freed (see
    :meth:`Computations.result` and :meth:`WorkerPool.run`).  Requests whose body the application
    never reads (GET) are cheap and left alone.
    """

    def __init__(self, app: ASGIApp):
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or scope.get("method") in ("GET", "HEAD", "OPTIONS"):
            await self.app(scope, receive, send)
            return
        loop = asyncio.get_running_loop()
        disconnected: asyncio.Future[Message] = loop.create_future()
        watcher: asyncio.Task[None] | None = None
        body_done = False
        response_started = False
        app_task: asyncio.Task[None] | None = None

        async def watch() -> None:
            message = await receive()
            if message["type"] == "http.disconnect":
                if not disconnected.done():
                    disconnected.set_result(message)
                if not response_started and app_task is not None and not app_task.done():
                    log.info("client disconnected: cancelling %s %s", scope.get("method"), scope.get("path"))
                    app_task.cancel()
            elif not disconnected.done():  # nothing else may come after the body; pass it on
                disconnected.set_result(message)

        async def _receive() -> Message:
            nonlocal body_done, watcher
            if body_done:
                return await asyncio.shield(disconnected)
            message = await receive()
            if message["type"] == "http.request" and not message.get("more_body", False):
                body_done = True
                watcher = loop.create_task(watch())
            return message

        async def _send(message: Message) -> None:
            nonlocal response_started
            if message["type"] == "http.response.start":
                response_started = True
            await send(message)

        async def run_app() -> None:
            await self.app(scope, _receive, _send)

        app_task = loop.create_task(run_app())
        try:
            await asyncio.shield(app_task)
        except asyncio.CancelledError:
            if not app_task.done():  # we were cancelled ourselves (server shutdown)
                app_task.cancel()
                raise
            if not app_task.cancelled():
                raise
            # the application was cancelled because its client went away: nobody to answer
        finally:
            if watcher is not None and not watcher.done():
                watcher.cancel()

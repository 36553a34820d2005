"""Orchestration of computations: cache first, one computation per problem, async jobs.

Every computing route describes its work as a :class:`Plan` (id, canonical request, worker
task, payload, budget).  :meth:`Computations.result` serves it from the store, joins an
identical computation already running in this process, or runs it in the worker pool and
stores the result.  Other server processes find the result in the shared store.
"""

from __future__ import annotations

import asyncio
import logging
import threading
import time
import uuid
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Any, Awaitable, Callable

import anyio.to_thread

from service.errors import describe, not_found
from service.settings import Settings
from service.store import SqliteStore, StoredResult
from service.workers import ProgressSink, WorkerPool

log = logging.getLogger("flatcad.compute")

# Job records are mirrored to the store at most this often while running (plus on every
# status change), so that other server processes can report progress too.
JOB_SYNC_INTERVAL = 0.5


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
    future: asyncio.Future[str]
    sinks: list[ProgressSink] = field(default_factory=list)
    last: dict[str, Any] | None = None

    def report(self, data: dict[str, Any]) -> None:
        self.last = data
        for sink in list(self.sinks):
            sink(data)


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


class Computations:
    def __init__(self, settings: Settings, store: SqliteStore, pool: WorkerPool):
        self.settings = settings
        self.store = store
        self.pool = pool
        self._inflight: dict[tuple[str, float], _Inflight] = {}
        self._jobs: dict[str, Job] = {}
        self._tasks: set[asyncio.Task[None]] = set()
        self._decoded: OrderedDict[str, Any] = OrderedDict()
        self._decoded_lock = threading.Lock()

    # -- store access (off the event loop: a busy SQLite lock may wait)
    async def get(self, id: str) -> StoredResult | None:
        return await anyio.to_thread.run_sync(self.store.get, id)

    async def require(self, id: str, kind: str, what: str) -> StoredResult:
        stored = await self.get(id)
        if stored is None or stored.kind != kind:
            raise not_found(what, id)
        return stored

    async def put(self, plan_kind: str, id: str, canonical: str, text: str) -> None:
        await anyio.to_thread.run_sync(self.store.put, id, plan_kind, canonical, text)

    def decoded(self, id: str, build: Callable[[], Any]) -> Any:
        """Per-process memo of rebuilt engine objects (QeResult.from_dict is not free)."""
        with self._decoded_lock:
            if id in self._decoded:
                self._decoded.move_to_end(id)
                return self._decoded[id]
        obj = build()
        with self._decoded_lock:
            self._decoded[id] = obj
            while len(self._decoded) > self.settings.result_memory_items:
                self._decoded.popitem(last=False)
        return obj

    # -- one computation
    async def result(self, plan: Plan, progress: ProgressSink | None = None) -> tuple[str, bool]:
        """(result JSON text, cached?) for the plan."""
        stored = await self.get(plan.id)
        if stored is not None:
            return stored.result_json, True
        key = (plan.id, plan.budget)
        entry = self._inflight.get(key)
        if entry is not None:
            if progress is not None:
                entry.sinks.append(progress)
                if entry.last is not None:
                    progress(entry.last)
            return await asyncio.shield(entry.future), False
        loop = asyncio.get_running_loop()
        entry = _Inflight(loop.create_future())
        if progress is not None:
            entry.sinks.append(progress)
        self._inflight[key] = entry
        try:
            text = await self.pool.run(plan.task, plan.payload, plan.budget, entry.report)
            await self.put(plan.kind, plan.id, plan.canonical, text)
        except BaseException as exc:
            entry.future.set_exception(exc if isinstance(exc, Exception) else describe(exc))
            # waiters read the exception; avoid "exception was never retrieved" when none
            entry.future.exception()
            raise
        else:
            entry.future.set_result(text)
        finally:
            self._inflight.pop(key, None)
        return text, False

    async def run_task(self, task: str, payload: dict[str, Any], budget: float,
                       progress: ProgressSink | None = None) -> str:
        """Uncached worker call (building and checking trajectories)."""
        return await self.pool.run(task, payload, budget, progress)

    # -- async jobs
    def start_job(self, kind: str, work: Callable[[ProgressSink], Awaitable[tuple[str, str]]]) -> Job:
        """Run ``work`` in the background; it returns (result_id, result_url)."""
        job = Job(job_id=uuid.uuid4().hex, kind=kind)
        self._jobs[job.job_id] = job
        self._sync(job, force=True)

        def sink(data: dict[str, Any]) -> None:
            job.status = "running"
            job.phase = data.get("phase", job.phase)
            for k in ("level", "cells", "elapsed"):
                if k in data:
                    job.progress[k] = data[k]
            for k, v in data.items():
                if k not in ("phase",) and k not in job.progress:
                    job.progress[k] = v
            self._sync(job)

        async def runner() -> None:
            job.status = "running"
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
        except Exception:  # noqa: BLE001 - progress mirroring is best effort; the job goes on
            log.exception("could not record job %s", job.job_id)

    async def job(self, job_id: str) -> dict[str, Any]:
        job = self._jobs.get(job_id)
        if job is not None:
            return job.record()
        rec = await anyio.to_thread.run_sync(self.store.get_job, job_id)
        if rec is None:
            raise not_found("job", job_id)
        return rec

    async def close(self) -> None:
        for task in list(self._tasks):
            task.cancel()
        await self.pool.close()


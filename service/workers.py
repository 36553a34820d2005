"""Computation worker processes with a hard time budget.

CAD calls are CPU-bound and may run far longer than asked (a single resultant inside
flint cannot be interrupted), so they run in separate processes: the event loop stays
free for ``/healthz`` and cached reads, and a computation that overruns its budget is
stopped by killing its process, which is then replaced by a fresh one.

Each worker has its own Pipe rather than sharing a multiprocessing Queue with the others:
killing a process that holds a shared queue's lock can wedge the queue for everybody,
while a killed worker's pipe is simply discarded with it.  Progress reports from the
engine's ``progress`` callback travel on the same pipe.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import contextlib
import importlib
import logging
import math
import multiprocessing
import multiprocessing.connection
import os
import signal
import sys
import threading
import time
from collections import deque
from typing import Any, Callable, Iterator

import anyio.to_thread

from cad.formula import ParseLimits
from models.values import json_ready
from service import engine
from service.engine import TASKS, ProgressSink, Task
from service.errors import ServiceError, describe, log_fault

log = logging.getLogger("flatcad.workers")

# Engines may call progress() very often; the parent only needs a few updates per second.
PROGRESS_INTERVAL = 0.2


def _resolve(name: str) -> Task:
    if name in TASKS:
        return TASKS[name]
    # "package.module:function" lets operators (and the tests) run their own task in the pool;
    # task names never come from request data.
    module, _, attr = name.partition(":")
    fn: Task = getattr(importlib.import_module(module), attr)
    return fn


class _Progress:
    """The engine's progress callback inside a worker: forwards a few reports per second."""

    def __init__(self, conn: multiprocessing.connection.Connection, task_id: str):
        self.conn = conn
        self.task_id = task_id
        self.last = 0.0
        self.phase: object = None

    def __call__(self, report: dict[str, Any]) -> None:
        now = time.monotonic()
        phase = report.get("phase")
        # always forward a change of phase; otherwise at most one report per interval
        if now - self.last < PROGRESS_INTERVAL and phase == self.phase:
            return
        self.last, self.phase = now, phase
        try:
            self.conn.send(("progress", self.task_id, json_ready(report)))
        except (OSError, ValueError):
            pass


def _worker_main(conn: multiprocessing.connection.Connection, limits: ParseLimits | None = None,
                 decoded_items: int = 64) -> None:
    engine.configure(limits, decoded_items)
    # Ctrl-C reaches the whole process group; the server decides when workers stop.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # Import the engine before saying ready, so the first task's budget is not spent importing.
    for mod in ("cad.formula", "cad.qe", "cad.boxes", "models.builder", "models.check"):
        try:
            importlib.import_module(mod)
        except Exception:  # noqa: BLE001 - a missing optional package only fails its own tasks
            pass
    conn.send(("ready", os.getpid(), None))
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return
        if msg is None:
            return
        task_id, name, payload = msg
        try:
            text = _resolve(name)(payload, _Progress(conn, task_id))
            conn.send(("done", task_id, text))
        except BaseException as exc:  # noqa: BLE001 - every failure goes back to the parent as data
            # the server logs a fault of ours with its traceback, under the error id the client gets
            err = describe(exc, log_faults=False)
            conn.send(("error", task_id, err.to_dict()))


# ---------------------------------------------------------------------------- the pool (parent side)
_MAIN_LOCK = threading.Lock()


@contextlib.contextmanager
def _main_hidden() -> Iterator[None]:
    """Start children without re-running the parent's ``__main__``.

    spawn/forkserver children normally import the parent's main script again; the tasks live
    in importable modules, and a main script without an ``if __name__ == "__main__"`` guard
    (or one read from stdin) would otherwise break or re-run in every worker.
    """
    main = sys.modules.get("__main__")
    if main is None:
        yield
        return
    saved: dict[str, Any] = {k: main.__dict__[k] for k in ("__file__", "__spec__") if k in main.__dict__}
    with _MAIN_LOCK:
        main.__dict__.pop("__file__", None)
        main.__dict__["__spec__"] = None
        try:
            yield
        finally:
            main.__dict__.pop("__spec__", None)
            main.__dict__.update(saved)


class _Worker:
    def __init__(self, ctx: Any, limits: ParseLimits | None = None, decoded_items: int = 64):
        parent, child = ctx.Pipe(duplex=True)
        self.conn: multiprocessing.connection.Connection = parent
        self.process = ctx.Process(target=_worker_main, args=(child, limits, decoded_items), daemon=True,
                                   name="flatcad-worker")
        with _main_hidden():
            self.process.start()
        child.close()
        self.ready = False
        self.pid = self.process.pid

    def alive(self) -> bool:
        try:
            return bool(self.process.is_alive())
        except (OSError, ValueError, AssertionError):
            return False

    def kill(self) -> None:
        try:
            if self.process.is_alive():
                self.process.kill()
            self.process.join(timeout=5)
        except (OSError, ValueError, AssertionError):
            pass
        try:
            self.conn.close()
        except OSError:
            pass

    def stop(self) -> None:
        try:
            self.conn.send(None)
            self.process.join(timeout=1)
        except (OSError, ValueError, AssertionError):
            pass
        self.kill()


# A wait for a worker shorter than this does not lower the engine's own time budget (the kill
# deadline always counts it).
QUEUE_WAIT_NEGLIGIBLE = 0.05


def overloaded(queued: int, max_queue: int, retry_after: int) -> ServiceError:
    """503 with a Retry-After header: every worker is busy and the queue in front of them is full."""
    return ServiceError(503, "overloaded",
                        f"every worker is busy and {queued} computations are already waiting (the limit, "
                        f"FLATCAD_MAX_QUEUE, is {max_queue}); retry in about {retry_after} s",
                        {"queued": queued, "max_queue": max_queue, "retry_after": retry_after},
                        headers={"Retry-After": str(retry_after)})


class WorkerPool:
    """A fixed number of worker processes behind a bounded queue.

    ``run`` hands a task to an idle worker, or waits for one in a queue of at most ``max_queue``
    tasks (beyond it: 503 ``overloaded`` with ``Retry-After``).  The time a task waits counts
    against its budget.  A supervisor replaces workers that died while idle (``kill -9``, the OOM
    killer) every ``check_interval`` seconds, and ``run`` checks the worker it is handed too, so a
    dead idle worker never fails a request.  A task whose caller is cancelled (a client that went
    away) is abandoned: a worker computing it is killed and replaced.
    """

    def __init__(self, size: int, start_method: str = "spawn", start_timeout: float = 60.0, kill_grace: float = 2.0,
                 parse_limits: ParseLimits | None = None, max_queue: int | None = None,
                 check_interval: float = 0.5, decoded_items: int = 64):
        self.size = size
        self.max_queue = 4 * size if max_queue is None else max_queue
        self._parse_limits = parse_limits if parse_limits is not None else ParseLimits()
        self._decoded_items = decoded_items
        self._ctx = multiprocessing.get_context(start_method)
        self._start_timeout = start_timeout
        self._kill_grace = kill_grace
        self._check_interval = check_interval
        self._idle: deque[_Worker] = deque()
        self._waiters: deque[asyncio.Future[_Worker]] = deque()
        self._all: set[_Worker] = set()
        self._lock = threading.Lock()
        self._started = False
        self._closing = False
        self._supervisor: asyncio.Task[None] | None = None
        self._background: set[asyncio.Task[None]] = set()
        self._executor: concurrent.futures.ThreadPoolExecutor | None = None
        self._spawning = 0
        self.busy = 0
        self.tasks_started = 0
        self.replaced = 0
        self.rejected = 0
        self._mean_seconds = 1.0  # moving mean of task durations, for Retry-After

    async def start(self) -> None:
        # the threads that drive the workers (one per busy worker, a few spare for stragglers)
        self._executor = concurrent.futures.ThreadPoolExecutor(self.size + 4, thread_name_prefix="flatcad-drive")
        for _ in range(self.size):
            self._idle.append(await anyio.to_thread.run_sync(self._spawn))
        self._started = True
        if self._check_interval > 0:
            self._supervisor = asyncio.get_running_loop().create_task(self._supervise())

    def _spawn(self) -> _Worker:
        w = _Worker(self._ctx, self._parse_limits, self._decoded_items)
        with self._lock:
            self._all.add(w)
        return w

    def _discard(self, worker: _Worker) -> None:
        worker.kill()
        with self._lock:
            self._all.discard(worker)

    # -- statistics
    @property
    def queued(self) -> int:
        return sum(1 for f in self._waiters if not f.done())

    def stats(self) -> dict[str, Any]:
        with self._lock:
            workers = list(self._all)
        alive = sum(1 for w in workers if w.alive())
        return {"size": self.size, "alive": alive, "busy": self.busy, "idle": len(self._idle),
                "starting": sum(1 for w in workers if not w.ready and w.alive()),
                "queued": self.queued, "max_queue": self.max_queue, "tasks_started": self.tasks_started,
                "replaced": self.replaced, "rejected": self.rejected}

    def pids(self) -> list[int]:
        """Process ids of the workers (operators' tools and the tests' kill -9)."""
        with self._lock:
            return [w.pid for w in self._all if w.pid is not None]

    def degraded(self) -> list[str]:
        """Reasons the pool is not at full strength (empty when it is)."""
        alive = self.stats()["alive"]
        if alive < self.size:
            return [f"{self.size - alive} of {self.size} workers are not running (being replaced)"]
        return []

    def retry_after(self) -> int:
        """Seconds a rejected client should wait: the queue's expected drain time, within [1, 300]."""
        estimate = self._mean_seconds * (self.queued + 1) / max(1, self.size)
        return int(min(300, max(1, math.ceil(estimate))))

    def check_admission(self) -> None:
        """Raise ``overloaded`` if a new task could neither start now nor wait in the queue."""
        if self._closing or not self._started:
            raise ServiceError(503, "unavailable", "the service is not accepting computations")
        if not self._idle and self.queued >= self.max_queue:
            self.rejected += 1
            raise overloaded(self.queued, self.max_queue, self.retry_after())

    # -- handing workers out
    def _hand(self, worker: _Worker) -> None:
        """A free worker goes to the first waiting task, else back to the idle workers."""
        while self._waiters:
            fut = self._waiters.popleft()
            if not fut.done():
                fut.set_result(worker)
                return
        self._idle.append(worker)

    async def _acquire(self, budget: float, queued_at: float) -> _Worker:
        self.check_admission()
        if self._idle and not self.queued:
            return self._idle.popleft()
        fut: asyncio.Future[_Worker] = asyncio.get_running_loop().create_future()
        self._waiters.append(fut)
        remaining = budget - (time.monotonic() - queued_at)
        try:
            async with asyncio.timeout(max(0.0, remaining)):
                return await fut
        except BaseException as exc:
            if fut.done() and not fut.cancelled() and fut.exception() is None:
                self._hand(fut.result())  # handed a worker just as we gave up: pass it on
            fut.cancel()
            with contextlib.suppress(ValueError):
                self._waiters.remove(fut)
            if isinstance(exc, TimeoutError):
                waited = time.monotonic() - queued_at
                raise ServiceError(422, "budget_exceeded",
                                   f"time_budget of {budget:g} s ran out while waiting for a worker "
                                   f"(all {self.size} busy)",
                                   {"limit": "time_budget", "value": budget, "queued_seconds": round(waited, 3)}
                                   ) from None
            raise

    async def _usable(self, worker: _Worker) -> _Worker:
        """The worker, or a fresh one in its place if it died while idle."""
        if worker.alive():
            return worker
        log.warning("worker %s died while idle (exit code %s): replacing it", worker.pid, worker.process.exitcode)
        self.replaced += 1

        def replace() -> _Worker:
            self._discard(worker)
            return self._spawn()

        self._spawning += 1
        future = asyncio.ensure_future(anyio.to_thread.run_sync(replace))
        future.add_done_callback(lambda _: setattr(self, "_spawning", self._spawning - 1))
        try:
            return await asyncio.shield(future)
        except asyncio.CancelledError:
            self._in_background(self._hand_when_started(future))
            raise

    async def _hand_when_started(self, future: asyncio.Future[_Worker]) -> None:
        try:
            fresh = await future
        except Exception:  # noqa: BLE001 - the supervisor starts a missing worker
            return
        if self._closing:
            await anyio.to_thread.run_sync(fresh.stop)
        else:
            self._hand(fresh)

    async def _release(self, worker: _Worker, dead: bool) -> None:
        if not dead:
            if self._closing:
                await anyio.to_thread.run_sync(worker.stop)
            else:
                self._hand(worker)
            return
        await anyio.to_thread.run_sync(self._discard, worker)
        if self._closing:
            return
        self.replaced += 1
        self._spawning += 1
        try:
            fresh = await anyio.to_thread.run_sync(self._spawn)
        except Exception:  # noqa: BLE001 - the supervisor tries again
            log.exception("could not start a replacement worker")
            return
        finally:
            self._spawning -= 1
        if self._closing:
            await anyio.to_thread.run_sync(fresh.stop)
        else:
            self._hand(fresh)

    async def run(self, name: str, payload: dict[str, Any], budget: float,
                  progress: ProgressSink | None = None, on_start: Callable[[], None] | None = None) -> str:
        """Run task ``name`` and return its JSON text; raise ServiceError on any failure.

        ``budget`` counts from this call: time spent waiting for a worker is part of it (the task
        gets what is left).  ``on_start`` is called when a worker takes the task.
        """
        if self._executor is None or self._closing:
            raise ServiceError(503, "unavailable", "the service is not accepting computations")
        queued_at = time.monotonic()
        worker = await self._acquire(budget, queued_at)
        self.busy += 1
        handed = True
        try:
            try:
                worker = await self._usable(worker)
            except BaseException:
                handed = False
                raise
            remaining = budget - (time.monotonic() - queued_at)
            if remaining <= 0:
                raise ServiceError(422, "budget_exceeded",
                                   f"time_budget of {budget:g} s ran out while waiting for a worker",
                                   {"limit": "time_budget", "value": budget,
                                    "queued_seconds": round(time.monotonic() - queued_at, 3)})
            if on_start is not None:
                try:
                    on_start()
                except Exception:  # noqa: BLE001 - status display must never fail a computation
                    log.exception("on_start callback failed")
            cancel = threading.Event()
            started = time.monotonic()
            # the engine's own budget is what is left, unless the wait was negligible
            sent = remaining if budget - remaining > QUEUE_WAIT_NEGLIGIBLE else budget
            future = asyncio.wrap_future(self._executor.submit(
                self._drive, worker, name, _with_budget(payload, sent), remaining, progress, cancel))
            try:
                result, dead = await asyncio.shield(future)
            except asyncio.CancelledError:
                # the caller is gone: stop the task (the driving thread kills the worker within a poll
                # interval) and replace the worker in the background
                cancel.set()
                handed = False
                self._in_background(self._after_cancel(future, worker))
                raise
            elapsed = time.monotonic() - started
            self._mean_seconds = 0.8 * self._mean_seconds + 0.2 * elapsed
            handed = False
            await self._release(worker, dead)
        except BaseException:
            if handed:
                await self._release(worker, False)
            raise
        finally:
            self.busy -= 1
        if isinstance(result, ServiceError):
            if result.code == "budget_exceeded" and result.detail.get("limit") == "time_budget" and sent != budget:
                # the budget the client gave, not what was left of it after the queue
                for given in (f"{sent} s", f"{sent:g} s", f"{remaining:g} s"):
                    result.message = result.message.replace(given, f"{budget:g} s")
                result.message += f" ({budget - remaining:.3f} s of it waiting for a worker)"
                result.detail["queued_seconds"] = round(budget - remaining, 3)
            if result.code == "budget_exceeded" and result.detail.get("limit") == "time_budget":
                result.detail["value"] = budget
            raise result
        return result

    async def _after_cancel(self, future: asyncio.Future[tuple[str | ServiceError, bool]], worker: _Worker) -> None:
        try:
            _, dead = await future
        except BaseException:  # noqa: BLE001 - the driving thread itself failed: do not reuse the worker
            dead = True
        await self._release(worker, dead)

    def _in_background(self, coro: Any) -> None:
        task = asyncio.get_running_loop().create_task(coro)
        self._background.add(task)
        task.add_done_callback(self._background.discard)

    # -- the supervisor
    async def _supervise(self) -> None:
        while not self._closing:
            try:
                await asyncio.sleep(self._check_interval)
                await self.check()
            except asyncio.CancelledError:
                raise
            except Exception:  # noqa: BLE001 - the supervisor must outlive any one failure
                log.exception("worker supervisor failed; retrying")

    async def check(self) -> int:
        """Replace idle workers that died, notice new ones that are ready, start missing ones.

        Returns how many workers were started.  Only idle workers are touched: no thread uses them.
        """
        started = 0
        for w in list(self._idle):
            if self._closing:
                return started
            if w not in self._idle:
                continue  # handed out meanwhile (while this loop awaited): a thread may use it now
            if w.alive() and not w.ready:
                try:
                    if w.conn.poll(0):
                        kind, _, _ = w.conn.recv()
                        w.ready = kind == "ready"
                except (EOFError, OSError):
                    w.kill()
            if w.alive():
                continue
            with contextlib.suppress(ValueError):
                self._idle.remove(w)
            log.warning("worker %s died while idle (exit code %s): replacing it", w.pid, w.process.exitcode)
            await anyio.to_thread.run_sync(self._discard, w)
            self.replaced += 1
            fresh = await anyio.to_thread.run_sync(self._spawn)
            started += 1
            if self._closing:
                await anyio.to_thread.run_sync(fresh.stop)
                return started
            self._hand(fresh)
        # workers lost without a replacement (a spawn that failed)
        with self._lock:
            missing = self.size - len(self._all) - self._spawning
        for _ in range(max(0, missing)):
            if self._closing:
                break
            fresh = await anyio.to_thread.run_sync(self._spawn)
            started += 1
            self._hand(fresh)
        return started

    # -- driving one task (in a thread)
    def _await_ready(self, worker: _Worker, cancel: threading.Event) -> ServiceError | None:
        if worker.ready:
            return None
        deadline = time.monotonic() + self._start_timeout
        while time.monotonic() < deadline and not self._closing and not cancel.is_set():
            try:
                if worker.conn.poll(0.25):
                    kind, _, _ = worker.conn.recv()
                    if kind == "ready":
                        worker.ready = True
                        return None
            except (EOFError, OSError):
                break
        if cancel.is_set():
            return ServiceError(503, "cancelled", "the computation was cancelled")
        return ServiceError(503, "worker_unavailable", "a computation worker failed to start",
                            {"start_timeout": self._start_timeout})

    def _drive(self, worker: _Worker, name: str, payload: dict[str, Any], budget: float,
               progress: ProgressSink | None, cancel: threading.Event) -> tuple[str | ServiceError, bool]:
        """Blocking: send the task, relay progress, enforce the deadline. Returns (result, worker_dead)."""
        err = self._await_ready(worker, cancel)
        if err is not None:
            # a worker still starting is fine to keep if only the caller went away
            return err, not (cancel.is_set() and worker.alive())
        with self._lock:
            task_id = f"{os.getpid()}-{self.tasks_started}"
            self.tasks_started += 1
        started = time.monotonic()
        deadline = started + budget + self._kill_grace
        try:
            worker.conn.send((task_id, name, payload))
        except (OSError, ValueError) as exc:
            return ServiceError(503, "worker_unavailable", f"could not reach a worker: {exc}"), True
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                log.warning("task %s (%s) exceeded %.3f s: killing worker %s", task_id, name, budget, worker.pid)
                return ServiceError(422, "budget_exceeded",
                                    f"time_budget of {budget:g} s exceeded; the computation was stopped",
                                    {"limit": "time_budget", "value": budget, "worker_replaced": True}), True
            if cancel.is_set():
                log.info("task %s (%s) abandoned by its caller: killing worker %s", task_id, name, worker.pid)
                return ServiceError(503, "cancelled", "the computation was cancelled"), True
            try:
                if not worker.conn.poll(min(remaining, 0.25)):
                    if self._closing:
                        return ServiceError(503, "unavailable", "the service is shutting down"), True
                    continue
                kind, tid, data = worker.conn.recv()
            except (EOFError, OSError):
                if self._closing:
                    return ServiceError(503, "unavailable", "the service is shutting down"), True
                code = worker.process.exitcode
                worker.process.join(timeout=1)
                return ServiceError(422, "computation_failed",
                                    "the worker computing this request stopped unexpectedly "
                                    "(often: it ran out of memory); it has been replaced",
                                    {"exitcode": worker.process.exitcode if code is None else code}), True
            if tid != task_id:
                continue
            if kind == "progress":
                if progress is not None:
                    try:
                        progress(data)
                    except Exception:  # noqa: BLE001 - progress display must never fail a computation
                        log.exception("progress sink failed")
            elif kind == "done":
                return data, False
            elif kind == "error":
                err = ServiceError.from_dict(data)
                log_fault(err, f"task {name} ({task_id}) in worker {worker.pid}")
                return err, False

    async def close(self) -> None:
        self._closing = True
        if self._supervisor is not None:
            self._supervisor.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._supervisor
        while self._waiters:
            fut = self._waiters.popleft()
            if not fut.done():
                fut.set_exception(ServiceError(503, "unavailable", "the service is shutting down"))
        with self._lock:
            workers = list(self._all)
            self._all.clear()
        self._idle.clear()
        for w in workers:
            await anyio.to_thread.run_sync(w.stop)
        executor = self._executor
        if executor is not None:
            # the driving threads see _closing within a poll interval
            await anyio.to_thread.run_sync(executor.shutdown)


def _with_budget(payload: dict[str, Any], seconds: float) -> dict[str, Any]:
    """The payload with the engine's own time budget lowered to what is left after the queue.

    Tasks read it from ``time_budget`` or ``options.time_budget`` (whichever the payload has); the
    pool kills a worker that has not stopped by itself ``kill_grace`` seconds after it anyway.
    """
    out = payload
    if isinstance(payload.get("time_budget"), (int, float)) and payload["time_budget"] > seconds:
        out = {**out, "time_budget": seconds}
    opts = payload.get("options")
    if isinstance(opts, dict) and isinstance(opts.get("time_budget"), (int, float)) and opts["time_budget"] > seconds:
        out = {**out, "options": {**opts, "time_budget": seconds}}
    return out

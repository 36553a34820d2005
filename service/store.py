"""Persistent store of computed results and job records.

The service only talks to the two small protocols below, so a shared store (Redis,
PostgreSQL) can replace SQLite to serve several machines without touching the routes.
"""

from __future__ import annotations

import json
import sqlite3
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol


@dataclass(frozen=True)
class StoredResult:
    id: str
    kind: str
    request_canonical: str
    result_json: str
    created: float


class ResultStore(Protocol):
    """Write-once map from a problem id to its JSON result."""

    def get(self, id: str) -> StoredResult | None: ...

    def put(self, id: str, kind: str, request_canonical: str, result_json: str) -> None: ...


class JobStore(Protocol):
    """Job records, so that any server process can answer ``GET /v1/jobs/{id}``."""

    def put_job(self, job: dict[str, Any]) -> None: ...

    def get_job(self, job_id: str) -> dict[str, Any] | None: ...


_SCHEMA = """
CREATE TABLE IF NOT EXISTS results (
    id TEXT PRIMARY KEY,
    kind TEXT NOT NULL,
    request TEXT NOT NULL,
    result TEXT NOT NULL,
    created REAL NOT NULL
);
CREATE TABLE IF NOT EXISTS jobs (
    id TEXT PRIMARY KEY,
    record TEXT NOT NULL,
    updated REAL NOT NULL
);
"""


class SqliteStore:
    """ResultStore and JobStore on one SQLite file (stdlib sqlite3, WAL mode).

    One connection per thread: sqlite3 connections must not be shared across threads
    without locking, and WAL lets readers in every thread and every uvicorn worker process
    proceed while one writer commits.  ``busy_timeout`` makes concurrent writers from other
    processes wait for the lock instead of failing.
    """

    def __init__(self, path: str | Path, busy_timeout_ms: int = 10_000):
        self.path = str(path)
        self._busy_timeout_ms = busy_timeout_ms
        self._local = threading.local()
        self._all: list[sqlite3.Connection] = []
        self._lock = threading.Lock()
        if self.path != ":memory:":
            Path(self.path).expanduser().parent.mkdir(parents=True, exist_ok=True)
        conn = self._conn()
        # journal_mode is persistent in the file, so one switch is enough for all processes
        conn.execute("PRAGMA journal_mode=WAL")
        conn.executescript(_SCHEMA)

    def _conn(self) -> sqlite3.Connection:
        conn: sqlite3.Connection | None = getattr(self._local, "conn", None)
        if conn is None:
            conn = sqlite3.connect(self.path, timeout=self._busy_timeout_ms / 1000, isolation_level=None,
                                   check_same_thread=False)
            conn.execute(f"PRAGMA busy_timeout={int(self._busy_timeout_ms)}")
            # NORMAL is durable across application crashes in WAL mode; only a power loss can
            # drop the last commits, and results can always be recomputed.
            conn.execute("PRAGMA synchronous=NORMAL")
            self._local.conn = conn
            with self._lock:
                self._all.append(conn)
        return conn

    # -- results
    def get(self, id: str) -> StoredResult | None:
        row = self._conn().execute(
            "SELECT id, kind, request, result, created FROM results WHERE id = ?", (id,)
        ).fetchone()
        return StoredResult(*row) if row else None

    def put(self, id: str, kind: str, request_canonical: str, result_json: str) -> None:
        # Results are a deterministic function of the id, so the first writer wins and a
        # concurrent duplicate from another process is simply ignored.
        self._conn().execute(
            "INSERT OR IGNORE INTO results (id, kind, request, result, created) VALUES (?, ?, ?, ?, ?)",
            (id, kind, request_canonical, result_json, time.time()),
        )

    def count(self) -> int:
        return int(self._conn().execute("SELECT COUNT(*) FROM results").fetchone()[0])

    # -- jobs
    def put_job(self, job: dict[str, Any]) -> None:
        self._conn().execute(
            "INSERT OR REPLACE INTO jobs (id, record, updated) VALUES (?, ?, ?)",
            (job["job_id"], json.dumps(job, separators=(",", ":")), time.time()),
        )

    def get_job(self, job_id: str) -> dict[str, Any] | None:
        row = self._conn().execute("SELECT record FROM jobs WHERE id = ?", (job_id,)).fetchone()
        return json.loads(row[0]) if row else None

    def close(self) -> None:
        with self._lock:
            for conn in self._all:
                try:
                    conn.close()
                except sqlite3.Error:
                    pass
            self._all.clear()
        self._local = threading.local()

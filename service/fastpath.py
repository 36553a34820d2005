"""The fast path of cached answers, ``GET /v1/qe/{id}`` and a repeated ``POST /v1/qe``, and of ``GET /healthz``.

A cached qe answer is the same bytes every time: ``{"id": ..., "cached": true, ...result}``.
:class:`ResponseMemory` keeps those bytes for the results read recently (bounded in bytes, least
recently used first out), and :class:`FastPathMiddleware` answers the two routes from it before the
framework's routing, validation and dependencies run, and without a thread or a SQLite read.

Why a memory copy never serves what the store would not (the checksum semantics of
:class:`service.store.SqliteStore`):

* an answer enters the memory only from a read of the store that passed its checksum;
* every hit first asks SQLite for the file's ``PRAGMA data_version`` on a connection of its own,
  which changes whenever any connection (another thread, another server process, an editor)
  commits anything to the file; after such a change it reads the results table's generation, a
  counter that triggers raise in every transaction that inserts, updates or deletes a result
  (:meth:`service.store.SqliteStore.results_version`). When that changed the whole memory is
  dropped, so the next request reads the store again, and an edited or damaged result fails its
  checksum there as before (logged, removed, never served, recomputed by the next POST); a commit
  to the jobs table alone (a job's progress, twice a second while one runs) leaves the memory;
* an answer read while a commit came in between is not kept (its version is checked again after the
  read);
* when the version cannot be read (the store is empty, opened immutable, or SQLite fails) the memory
  is not used at all, and the request takes the ordinary path (a failing store is still 503).

The repeated POST is recognised by the sha256 of its route, ``Content-Type`` and raw body bytes
(:meth:`service.compute.Computations.body_id`), remembered only after the same bytes passed the
request's validation once and were not an ``"async"`` request: the same bytes with the same media
type validate the same way, so the fast path answers exactly what the ordinary path would.
"""

from __future__ import annotations

import json
import logging
import threading
from collections import OrderedDict
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from starlette.types import ASGIApp, Message, Receive, Scope, Send

from service.responses import with_fields
from service.store import STORAGE_ERRORS, SqliteStore

if TYPE_CHECKING:
    from service.compute import Computations

log = logging.getLogger("flatcad.fastpath")

HEALTH = "/healthz"
QE_PREFIX = "/v1/qe/"
QE_POST = "/v1/qe"
MAX_ID_LENGTH = 128  # as the route's path parameter (service.routes.qe.ResultId)
# An answer larger than this share of the memory's bound is not kept (it would push out many others).
ITEM_SHARE = 8

_JSON = b"application/json"


def cached_body(id: str, result_json: str) -> bytes:
    """The body of a cached qe answer, as :func:`service.responses.result_response` builds it."""
    return with_fields({"id": id, "cached": True}, result_json).encode("utf-8")


@dataclass(frozen=True)
class _Entry:
    kind: str
    body: bytes


class ResponseMemory:
    """Cached answers' bytes by result id, at most ``max_bytes`` of them, valid while the store's file
    is unchanged (see the module's docstring). The first thread to use it owns it (the event loop's); others are
    refused."""

    def __init__(self, store: SqliteStore, max_bytes: int):
        self.store = store
        self.max_bytes = max_bytes
        self.max_item_bytes = max_bytes // ITEM_SHARE
        self._entries: OrderedDict[str, _Entry] = OrderedDict()
        self._bytes = 0
        self._version: tuple[str, int] | None = None  # the store's results version the entries were read at
        # data_version numbers are per connection, and the probe connection is per thread: numbers
        # from two threads must never be compared, so the first thread to use the memory owns it
        self._thread: int | None = None
        self.hits = 0
        self.drops = 0  # times the whole memory was dropped because the results changed

    @property
    def enabled(self) -> bool:
        return self.max_bytes > 0

    def __len__(self) -> int:
        return len(self._entries)

    def ids(self) -> list[str]:
        """The ids of the answers held, least recently used first."""
        return list(self._entries)

    @property
    def size(self) -> int:
        """Bytes of the answers held."""
        return self._bytes

    def version(self) -> tuple[str, int] | None:
        """The store's current results version (None: unknown, the memory is not to be used; also on a
        thread other than the memory's own)."""
        if not self.enabled:
            return None
        me = threading.get_ident()
        if self._thread is None:
            self._thread = me
        elif me != self._thread:
            log.warning("response memory used from a second thread: not used there")
            return None
        try:
            return self.store.results_version()
        except STORAGE_ERRORS as exc:
            log.debug("data_version unavailable (%s): memory not used", exc)
            return None

    def _sync(self, version: tuple[str, int] | None) -> bool:
        """Drop everything if the file changed since the entries were read; False if the version is unknown."""
        if version is None:
            if self._entries:
                self.clear()
            self._version = None
            return False
        if version != self._version:
            if self._entries:
                self.drops += 1
                self.clear()
            self._version = version
        return True

    def get(self, id: str, kind: str) -> bytes | None:
        if not self._entries:
            return None  # (nothing to serve: no need to ask for the version)
        version = self.version()
        if version is None and threading.get_ident() != self._thread:
            return None  # another thread: its version is no answer about this memory's entries
        if not self._sync(version):
            return None
        entry = self._entries.get(id)
        if entry is None or entry.kind != kind:
            return None
        self._entries.move_to_end(id)
        self.hits += 1
        return entry.body

    def put(self, id: str, kind: str, body: bytes, read_at: tuple[str, int] | None) -> bool:
        """Keep ``body``, read (and checksum-verified) from the store after ``read_at`` = :meth:`version`
        was taken; nothing is kept if the file changed since then, or the body is too large."""
        if read_at is None or len(body) > self.max_item_bytes:
            return False
        version = self.version()
        if version is None and threading.get_ident() != self._thread:
            return False
        if not self._sync(version) or self._version != read_at:
            return False  # a commit came in while it was read: it may already be stale
        old = self._entries.pop(id, None)
        if old is not None:
            self._bytes -= len(old.body)
        self._entries[id] = _Entry(kind, body)
        self._bytes += len(body)
        while self._bytes > self.max_bytes:
            _, dropped = self._entries.popitem(last=False)
            self._bytes -= len(dropped.body)
        return True

    def clear(self) -> None:
        self._entries.clear()
        self._bytes = 0


def _content_type(scope: Scope) -> bytes:
    for name, value in scope.get("headers", ()):
        if name == b"content-type":
            return bytes(value)
    return b""


def json_body(content: Any) -> bytes:
    """JSON bytes as starlette's JSONResponse renders them."""
    return json.dumps(content, ensure_ascii=False, allow_nan=False, indent=None, separators=(",", ":")).encode("utf-8")


async def send_json(send: Send, body: bytes) -> None:
    """A 200 response of JSON bytes, with the headers a route's JSONResponse has."""
    # the headers of starlette's Response(media_type="application/json"), in its order
    await send({"type": "http.response.start", "status": 200,
                "headers": [(b"content-length", str(len(body)).encode("latin-1")), (b"content-type", _JSON)]})
    await send({"type": "http.response.body", "body": body})


class FastPathMiddleware:
    """Answers cached ``GET /v1/qe/{id}`` and repeated cached ``POST /v1/qe`` from :class:`ResponseMemory`,
    and ``GET /healthz`` (Computations.health_report); everything else, and every miss, goes on to the
    application unchanged.

    It sits inside the body size limit (a POST body here was size-checked and is complete) and the
    catch-all (a fault here is a 500 with an error id like any other).
    """

    def __init__(self, app: ASGIApp):
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        method = scope["method"]
        path: str = scope["path"]
        compute: Computations | None = (scope.get("state") or {}).get("compute")
        if compute is not None and method == "GET" and path == HEALTH:
            # without the framework's routing and dependencies: about 0.05 ms of work instead of 1 ms, so
            # that probes cost a loaded server no more than its cached reads
            await send_json(send, json_body(await compute.health_report()))
            return
        if compute is None or not compute.memory.enabled:
            await self.app(scope, receive, send)
            return
        if method == "GET" and path.startswith(QE_PREFIX):
            id = path[len(QE_PREFIX):]
            if 0 < len(id) <= MAX_ID_LENGTH and "/" not in id:
                body = compute.memory.get(id, "qe")
                if body is not None:
                    await send_json(send, body)
                    return
            await self.app(scope, receive, send)
            return
        if method == "POST" and path == QE_POST:
            await self._post(compute, scope, receive, send)
            return
        await self.app(scope, receive, send)

    async def _post(self, compute: Computations, scope: Scope, receive: Receive, send: Send) -> None:
        messages: list[Message] = []
        chunks: list[bytes] = []
        while True:
            message = await receive()
            messages.append(message)
            if message["type"] != "http.request":
                break  # a disconnect: the application sees it as it would have
            chunks.append(message.get("body", b""))
            if not message.get("more_body", False):
                known = compute.body_id("qe", b"".join(chunks), _content_type(scope))
                if known is not None:
                    body = compute.memory.get(known, "qe")
                    if body is not None:
                        await send_json(send, body)
                        return
                break
        replay = iter(messages)

        async def replayed() -> Message:
            message = next(replay, None)
            return message if message is not None else await receive()

        await self.app(scope, replayed, send)

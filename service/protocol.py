"""The HTTP protocol flatcad is served with: uvicorn's httptools protocol, answering ``GET /healthz`` while
the request is parsed.

Under a saturating load a request is read in one pass of the event loop and its ASGI task runs in
the next, after the tasks of all the requests read before it (at 64 busy connections about 64 x 0.2
ms a pass): a probe answered while its headers are parsed waits only for the first of the two. The
answer goes through uvicorn's own response cycle (its headers, keep-alive and access log) with the
fast path's body and headers (service.fastpath). When the body would need a thread (the results
count is not known), the probe was pipelined behind another request, or the connection cannot take
the write at once, the request goes to the application like any other.

Serve with ``uvicorn service.app:app --http service.protocol:ProbeFirstProtocol`` (the README's
command; ``flatcad serve`` does the same); without it the application answers the probes itself.
"""

from __future__ import annotations

import logging
from typing import Any

from uvicorn.protocols.http.httptools_impl import HttpToolsProtocol, RequestResponseCycle

from service.fastpath import HEALTH, json_body, send_json

__all__ = ["ProbeFirstProtocol"]

log = logging.getLogger("flatcad.protocol")


class ProbeFirstProtocol(HttpToolsProtocol):
    """uvicorn's httptools protocol with ``GET /healthz`` answered in ``data_received`` when it can be."""

    _parsing = False  # in on_headers_complete: a request just parsed, not one started from the pipeline

    def on_message_begin(self) -> None:
        # a probe answered here armed the keep-alive timer (on_response_complete); a request that follows
        # in the same data must not run under it (uvicorn disarms it only when data arrives)
        self._unset_keepalive_if_required()
        super().on_message_begin()

    def on_headers_complete(self) -> None:
        self._parsing = True
        try:
            super().on_headers_complete()
        finally:
            self._parsing = False

    def _start_asgi_task(self, cycle: RequestResponseCycle, app: Any) -> None:
        if self._parsing and self._answer_probe(cycle):
            return
        super()._start_asgi_task(cycle, app)

    def _answer_probe(self, cycle: RequestResponseCycle) -> bool:
        """Send the probe's answer now if it is one and can be: True when sent.

        Pipelined probes (started when the response before them completes) take the usual task, so that
        answers never nest. The write buffer must be empty: the few hundred bytes then stay below the
        high-water mark, so writing is never paused in between and the cycle's send, which awaits only
        the flow's drain, runs to its end in this call.
        """
        scope = cycle.scope
        if scope["method"] != "GET" or scope["path"] != HEALTH or self.flow.write_paused \
                or self.transport.is_closing() or self.transport.get_write_buffer_size():
            return False
        compute = self.app_state.get("compute")
        try:
            report = compute.health_now() if compute is not None else None
        except Exception:  # noqa: BLE001 - the application answers instead, with its own error handling
            log.exception("the probe's fast answer failed; the application answers it")
            report = None
        if report is None:
            return False
        step = send_json(cycle.send, json_body(report))  # type: ignore[arg-type]
        try:
            step.send(None)
        except StopIteration:
            return True
        step.close()  # cannot happen (above); a half-written answer must not be followed by another
        self.transport.close()
        log.error("uvicorn's response cycle suspended while answering a probe: connection closed")
        return True

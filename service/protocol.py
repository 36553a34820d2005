"""The HTTP protocol flatcad is served with: uvicorn's httptools protocol, answering ``GET /healthz`` while
the request is parsed.

Under a saturating load every request's ASGI task waits for a pass of the event loop over the tasks
of all the others (at 64 busy connections about 64 x 0.2 ms), after waiting for the pass in which it
was read: a probe answered when its headers are parsed waits only for the second. The answer goes
through uvicorn's own response cycle (its headers, keep-alive and access log) with the fast path's
body and headers (service.fastpath); when the body needs I/O (the results count is not known), or
the connection cannot take a write now, the request goes to the application like any other.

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

    def _start_asgi_task(self, cycle: RequestResponseCycle, app: Any) -> None:
        scope = cycle.scope
        if scope["method"] == "GET" and scope["path"] == HEALTH and not self.flow.write_paused:
            compute = self.app_state.get("compute")
            try:
                report = compute.health_now() if compute is not None else None
            except Exception:  # noqa: BLE001 - the application answers instead, with its own error handling
                log.exception("the probe's fast answer failed; the application answers it")
                report = None
            if report is not None:
                # the cycle's send awaits only the flow's drain, which is not needed with writing not
                # paused: the coroutine runs to its end in this call and needs no task
                step = send_json(cycle.send, json_body(report))  # type: ignore[arg-type]
                try:
                    step.send(None)
                except StopIteration:
                    return
                step.close()
                raise RuntimeError("uvicorn's response cycle suspended while answering a probe")
        super()._start_asgi_task(cycle, app)
